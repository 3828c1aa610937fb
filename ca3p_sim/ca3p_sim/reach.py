"""Reachability of a scene's workspace by the UR5 with the vertical rod (pure numpy).

The rod tip must reach every point of the workspace at the pushing height and at the lift height
(``LIFT_CLEARANCE`` above the tallest body), with the rod vertical, inside the joint limits and
away from singularities (smallest singular value of the 5-row task Jacobian at least
``MIN_MARGIN``).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import motion, ur5

LIFT_CLEARANCE = 0.08  # m above the tallest body
MIN_MARGIN = 0.05  # smallest singular value of the task Jacobian accepted
GRID = 7  # points per workspace side


class ReachError(ValueError):
    """A workspace point the arm cannot reach with margin; the message names it."""


def check_points(scene) -> np.ndarray:
    """(N, 3) rod-tip points to check: a grid over the workspace at two heights."""
    z_low = motion.MotionLimits().tip_z_min + 0.005
    z_high = max(b.height for b in scene.bodies) + LIFT_CLEARANCE
    xs = np.linspace(*scene.workspace_x, GRID)
    ys = np.linspace(*scene.workspace_y, GRID)
    pts = [(x, y, z) for z in (z_low, z_high) for y in ys for x in xs]
    return np.array(pts)


def check_reachable(scene, base_pose, rod_length: float) -> None:
    """Raise :class:`ReachError` naming the first workspace point the arm cannot reach with margin."""
    pts = check_points(scene)
    bad = _first_unreachable(tuple(float(v) for v in base_pose), float(rod_length),
                             tuple(map(tuple, np.round(pts, 9))))
    if bad is not None:
        p, res, margin, why = bad
        raise ReachError(
            f"scene {scene.name!r}: the UR5 at base pose {tuple(round(v, 4) for v in base_pose)} cannot reach "
            f"rod-tip point ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m of the workspace x {scene.workspace_x}, "
            f"y {scene.workspace_y} with the rod vertical: {why} (IK residual {res:.1e}, singularity margin "
            f"{margin:.3f}, needed >= {MIN_MARGIN}); move robot.base_pose (scene file or tabletop.yaml) closer")


@lru_cache(maxsize=64)
def _first_unreachable(base_pose, rod_length, pts):
    t = ur5.base_transform(base_pose)
    q = None
    for p in pts:
        seed = motion.rest_posture(base_pose, p)
        best = None
        for s in ([q] if q is not None else []) + [seed]:
            qs, res = motion.solve_ik(p, s, rod_length, t, q_rest=seed)
            margin = motion.singularity_margin(qs, rod_length)
            inside = bool(np.all(qs >= ur5.Q_MIN) and np.all(qs <= ur5.Q_MAX))
            if best is None or (res < 1e-5 and inside and margin > best[2]):
                best = (qs, res, margin, inside)
        qs, res, margin, inside = best
        if res > 1e-5:
            return p, res, margin, "out of reach"
        if not inside:
            return p, res, margin, "outside the joint limits"
        if margin < MIN_MARGIN:
            return p, res, margin, "too close to a singularity"
        q = qs
    return None
