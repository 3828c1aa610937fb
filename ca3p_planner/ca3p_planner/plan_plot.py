"""PNGs of a plan (the slider's centre path, its footprints, rod contacts and the obstacles' motion) and of a
search tree (every node's target position, coloured by contact with an obstacle).

Uses :mod:`ca3p_msgs_py.plotting` (matplotlib, Agg backend) for the scene; world frame, metres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from ca3p_msgs_py.plan import Plan
from ca3p_msgs_py.plotting import draw_body, draw_scene, plt
from ca3p_msgs_py.scene import Scene

from .tree import Tree


def save_plan_png(plan: Plan, scene: Scene, path, footprints: int = 8) -> Path:
    """Draw ``plan`` over ``scene`` (bodies at their start poses) and write a PNG to ``path``.

    Red line: the target's centre path; dotted red outlines: ``footprints`` intermediate footprints;
    black dots: rod positions, crosses where the face switches; blue lines and dashed outlines: each
    moved obstacle's path and final footprint.
    """
    fig, ax = plt.subplots(figsize=(6, 6), dpi=120)
    draw_scene(ax, scene, labels=True)
    steps = plan.steps
    xy = np.array([s.pose[:2] for s in steps])
    ax.plot(xy[:, 0], xy[:, 1], "-", color="#d62728", lw=1.5, label="target centre")
    for k in np.linspace(0, len(steps) - 1, min(footprints, len(steps))).astype(int)[1:]:
        draw_body(ax, scene.target, steps[k].pose, alpha=0.35, dashed=True)
    rods = np.array([s.rod for s in steps])
    ax.plot(rods[:, 0], rods[:, 1], ".", color="k", ms=2, label="rod")
    sw = np.array([s.rod for s in steps if s.face_switch]).reshape(-1, 2)
    if len(sw):
        ax.plot(sw[:, 0], sw[:, 1], "x", color="k", ms=6, label="face switch")
    for name in plan.obstacle_names:
        p = np.array([s.obstacles[name] for s in steps])
        if np.hypot(*(p[-1, :2] - p[0, :2])) > 1e-3 or np.abs(p[:, :2] - p[0, :2]).max() > 1e-3:
            ax.plot(p[:, 0], p[:, 1], "-", color="#1f77b4", lw=1.0)
            draw_body(ax, scene.body(name), p[-1], alpha=0.8, dashed=True)
    st = plan.stats
    ax.set_title(f"{plan.scene} / {plan.planner}: {len(steps)} steps, {plan.path_length:.3f} m, "
                 f"{plan.face_switches} switches, {st.get('planning_time_s', float('nan')):.2f} s", fontsize=8)
    ax.legend(loc="lower right", fontsize=6)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def save_tree_png(tree: Tree, scene: Scene, path, plan: Plan | None = None, title: str = "") -> Path:
    """Draw a search ``tree`` over ``scene`` (bodies at their start poses) and write a PNG to ``path``.

    Grey lines: the edges (target centre, parent to child); dots: the nodes, red where the target touches an
    obstacle, blue where it is free; red line: ``plan``'s centre path when given.
    """
    n = tree.n
    fig, ax = plt.subplots(figsize=(6, 6), dpi=120)
    draw_scene(ax, scene, labels=True)
    xy, parent = tree.pose[:n, :2], tree.parent[:n]
    child = np.flatnonzero(parent >= 0)
    segments = np.stack([xy[parent[child]], xy[child]], axis=1)  # (edges, 2 ends, xy)
    lines = np.full((len(child) * 3, 2), np.nan)
    lines[0::3], lines[1::3] = segments[:, 0], segments[:, 1]
    ax.plot(lines[:, 0], lines[:, 1], "-", color="0.45", lw=0.4)
    touching = tree.touching[:n]
    ax.plot(xy[~touching, 0], xy[~touching, 1], ".", color="#1f77b4", ms=2.5, label="node, target free")
    ax.plot(xy[touching, 0], xy[touching, 1], ".", color="#d62728", ms=2.5, label="node, target touches an obstacle")
    if plan is not None:
        p = np.array([s.pose[:2] for s in plan.steps])
        ax.plot(p[:, 0], p[:, 1], "-", color="k", lw=1.5, label="plan")
    ax.set_title(title or f"{scene.name}: search tree, {n} nodes", fontsize=8)
    ax.legend(loc="lower right", fontsize=6)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
