"""Arriving at the goal: how far a pose is from it, and what to do when a plan has ended there (pure, no ROS).

When a plan ends, the run supervisor takes a fresh target pose with the rod stopped and out of the camera's
view, and :func:`judge_arrival` decides: within the execution tolerance the run has succeeded; near the goal
(within ``near_goal_radius``) but outside it, a lateral error the last push could not remove is left, so a short
*correcting* plan is asked for from that pose, with a tight goal tolerance, rather than a full replan; farther
out, a full replan. Corrections are bounded (``max_corrections``) and each must bring the target closer than the
pose the previous one started from, else the run ends with ``goal_not_reached`` and the reason.
Poses are (x, y, theta) in ``world``, m and rad.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from ca3p_msgs_py.geometry import wrap_angle


class Verdict(enum.StrEnum):
    """What a run does after a plan has ended (:func:`judge_arrival`)."""

    SUCCESS = "success"  # within the execution tolerance
    CORRECT = "correct"  # near the goal: a short correcting plan
    REPLAN = "replan"  # far from the goal: a full replan
    GIVE_UP = "goal_not_reached"  # near the goal, but the corrections are used up or made no progress


@dataclass(frozen=True)
class Arrival:
    """A verdict, the errors it was taken on (m, rad) and why, in words."""

    verdict: Verdict
    position_error: float
    angle_error: float
    reason: str


def goal_error(pose, goal) -> tuple[float, float]:
    """Distance (m) and absolute angle difference (rad) of ``pose`` from ``goal``."""
    p, g = np.asarray(pose, float), np.asarray(goal, float)
    return float(np.hypot(*(p[:2] - g[:2]))), abs(float(wrap_angle(p[2] - g[2])))


def within(pose, goal, tolerance: tuple[float, float], fraction: float = 1.0) -> bool:
    """True when ``pose`` is within ``fraction`` x ``tolerance`` (position m, angle rad) of ``goal``."""
    dp, da = goal_error(pose, goal)
    return dp <= fraction * tolerance[0] and da <= fraction * tolerance[1]


def describe_miss(position_error: float, angle_error: float, tolerance: tuple[float, float]) -> str:
    """``"0.012 m / 0.010 rad from the goal (tolerance 0.01 m / 0.1 rad)"``."""
    return (f"{position_error:.3f} m / {angle_error:.3f} rad from the goal "
            f"(tolerance {tolerance[0]} m / {tolerance[1]} rad)")


def judge_arrival(pose, goal, tolerance: tuple[float, float], near_goal_radius: float, corrections: int,
                  max_corrections: int, previous_error: float | None = None) -> Arrival:
    """The verdict on ``pose``, a fresh target pose taken with the rod stopped after a plan ended.

    ``tolerance`` (position m, angle rad) is the execution tolerance; ``corrections`` the correcting plans this run
    has asked for so far; ``previous_error`` (m) the distance to the goal the last correction started from (None:
    no correction yet). Near the goal means within ``near_goal_radius`` m (and not within the tolerance);
    ``max_corrections`` 0 turns corrections off (a replan instead).
    """
    dp, da = goal_error(pose, goal)
    miss = describe_miss(dp, da, tolerance)
    if dp <= tolerance[0] and da <= tolerance[1]:
        return Arrival(Verdict.SUCCESS, dp, da, f"the target is {dp:.3f} m / {da:.3f} rad from the goal, within the "
                                                f"execution tolerance ({tolerance[0]} m / {tolerance[1]} rad)")
    if dp > near_goal_radius or max_corrections <= 0:
        why = f"beyond the near-goal radius {near_goal_radius} m" if max_corrections > 0 else "no corrections"
        return Arrival(Verdict.REPLAN, dp, da, f"the target is {miss} ({why})")
    if previous_error is not None and dp >= previous_error:
        return Arrival(Verdict.GIVE_UP, dp, da, f"the target is {miss}: correction {corrections} made no progress "
                                                f"(it started {previous_error:.3f} m from the goal)")
    if corrections >= max_corrections:
        return Arrival(Verdict.GIVE_UP, dp, da, f"the target is {miss} after {corrections} correcting plans "
                                                f"(max_corrections {max_corrections})")
    return Arrival(Verdict.CORRECT, dp, da, f"the target is {miss}, within the near-goal radius {near_goal_radius} "
                                            f"m: asking for a correcting plan ({corrections + 1}/{max_corrections})")


def path_length(plan) -> float:
    """Length (m) of the path of the target's pose through ``plan``'s steps (the correcting plan's horizon)."""
    xy = np.array([s.pose[:2] for s in plan.steps], float).reshape(-1, 2)
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0
