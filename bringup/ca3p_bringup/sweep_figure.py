"""``sweep.png`` of ``ca3p-sweep``: successes per scene and the successful runs' time to goal (pure: no rclpy)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .sweep import RunRecord


def write_figure(records: list[RunRecord], path: Path, order: list[str] | None = None) -> None:
    """``sweep.png``: successes/runs per scene (bars) and time to goal (sim s) of the successful runs (boxes,
    every run a dot); scenes in :func:`scene_rows` order."""
    from ca3p_msgs_py.plotting import plt

    from .sweep import scene_rows

    rows = scene_rows(records, order)
    names = [r["scene"] for r in rows]
    fig, (ax_ok, ax_t) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    frac = [r["successes"] / r["runs"] for r in rows]
    ax_ok.bar(range(len(rows)), frac, color=["#2ca02c" if f == 1 else "#d62728" for f in frac], alpha=0.7)
    for i, r in enumerate(rows):
        ax_ok.text(i, frac[i] + 0.02, f"{r['successes']}/{r['runs']}", ha="center", va="bottom", fontsize=8)
    ax_ok.set_ylim(0, 1.15)
    ax_ok.set_ylabel("runs that reached the goal (fraction)")
    times = [[r.time_to_goal_s for r in records if r.scene == n and r.success and r.time_to_goal_s is not None]
             for n in names]
    with_t = [i for i, t in enumerate(times) if t]
    if with_t:
        bp = ax_t.boxplot([times[i] for i in with_t], positions=with_t, widths=0.6, patch_artist=True,
                          manage_ticks=False)
        for box in bp["boxes"]:
            box.set_facecolor("#1f77b4")
            box.set_alpha(0.5)
        for i in with_t:
            ax_t.plot([i] * len(times[i]), times[i], ".", color="k", ms=4)
    for i, t in enumerate(times):
        if not t:
            ax_t.text(i, 0.5, "no success", ha="center", va="center", fontsize=8, color="#d62728",
                      transform=ax_t.get_xaxis_transform())
    ax_t.set_ylabel("time to goal (sim s, successful runs)")
    ax_t.set_ylim(bottom=0)
    for ax in (ax_ok, ax_t):
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels([n.replace("paper_", "") for n in names], fontsize=8)
        ax.set_xlim(-0.6, len(names) - 0.4)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"closed-loop sweep: {sum(r['successes'] for r in rows)}/{len(records)} runs reached the goal",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
