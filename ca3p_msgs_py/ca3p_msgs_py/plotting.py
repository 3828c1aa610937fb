"""Top-down pictures of scenes (matplotlib, Agg backend): one drawing helper for every package."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from .scene import FIXED, MOVABLE, TARGET, Scene  # noqa: E402

COLOURS = {TARGET: "#d62728", MOVABLE: "#1f77b4", FIXED: "#555555"}


def draw_body(ax, body, pose=None, alpha: float = 0.6, dashed: bool = False, label: str | None = None):
    """Draw one body's footprint at ``pose`` (default: its own)."""
    poly = body.polygon(pose)
    ax.add_patch(PolygonPatch(poly, closed=True, facecolor=COLOURS[body.kind] if not dashed else "none",
                              edgecolor=COLOURS[body.kind], alpha=alpha, linestyle="--" if dashed else "-",
                              hatch="xx" if body.kind == FIXED and not dashed else None, lw=1.2, label=label))


def draw_scene(ax, scene: Scene, poses: dict | None = None, goal: bool = True, labels: bool = True):
    """Draw the workspace, every body (at ``poses`` where given) and the goal footprint."""
    poses = poses or {}
    (x0, x1), (y0, y1) = scene.workspace_x, scene.workspace_y
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="k", lw=1.0, linestyle=":"))
    for b in scene.bodies:
        draw_body(ax, b, poses.get(b.name))
        if labels:
            c = b.centroid_world(poses.get(b.name))
            ax.text(c[0], c[1], b.name, ha="center", va="center", fontsize=7)
    if goal:
        draw_body(ax, scene.target, scene.goal.pose, alpha=0.9, dashed=True)
    ax.set_xlim(x0 - 0.03, x1 + 0.03)
    ax.set_ylim(y0 - 0.03, y1 + 0.03)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, world)")
    ax.set_ylabel("y (m, world)")


def save_scene_png(scene: Scene, path, title: str | None = None) -> None:
    fig, ax = plt.subplots(figsize=(5, 5), dpi=120)
    draw_scene(ax, scene)
    ax.set_title(title or f"{scene.name}: solid start, dashed goal", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
