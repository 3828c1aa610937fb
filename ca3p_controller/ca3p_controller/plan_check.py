"""Checks a plan must pass before the controller executes it; pure (no ROS).

:func:`check_control_sequence` checks the plan's fields on their own (times, faces, bounds) and names the
bad one in the control sequence's own words (``points[3].time_from_start``, ``points[2].f_n``: the
``JointTrajectory`` point and column, see :mod:`ca3p_msgs_py.codecs.plan_msgs`); :func:`check_plan` checks it
against the run (the plan id asked for, a start near the current target pose). Both raise
:class:`PlanRejected`. Units SI; poses are scene body-frame poses in ``world``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.mechanics import PushedBody
from ca3p_msgs_py.plan import Plan

if TYPE_CHECKING:  # only for the annotation: executor imports this module
    from .executor import ExecutorConfig

#: m/s: largest ``|f_n|``, ``|f_t|``, ``|slide_rate|`` accepted. A bound against garbage, not physics: the
#: planner's own limits are 0.3 and 0.15 m/s, and the re-timing scales every input to the push speed anyway.
MAX_INPUT = 10.0
#: m: largest ``|x|``, ``|y|`` of a pose or rod position accepted (a tabletop spans about a metre).
MAX_COORDINATE = 100.0
#: m a contact offset may lie beyond its face's half length (the rounding of a decoded value).
OFFSET_SLACK = 1e-6


class PlanRejected(ValueError):
    """The controller refuses a plan: a malformed control sequence, not the plan it asked for, or a start far
    from the current state."""


def _bounded(where: str, name: str, value: float, bound: float, unit: str) -> None:
    if not math.isfinite(value):
        raise PlanRejected(f"{where}.{name} = {value:g} is not finite")
    if abs(value) > bound:
        raise PlanRejected(f"{where}.{name} = {value:g} {unit} is too large (|{name}| <= {bound:g} {unit})")


def check_control_sequence(plan: Plan, body: PushedBody) -> None:
    """Raise :class:`PlanRejected` naming the first bad field of ``plan`` as a control sequence for ``body``.

    Checked: at least one point; ``time_from_start`` not negative and increasing from point to point;
    ``face`` one of the body's faces; every value finite; ``x``, ``y``, ``rod_x``, ``rod_y`` and the
    obstacles' ``x``, ``y`` within :data:`MAX_COORDINATE` m; ``f_n``, ``f_t``, ``slide_rate`` within
    :data:`MAX_INPUT` m/s; ``contact_offset`` on its face (``|s|`` at most the face's half length).
    A plan with one point is well formed (it says the target is where the goal is); executing needs two.
    """
    if not plan.steps:
        raise PlanRejected("points: the control sequence has no points")
    previous = None
    for i, step in enumerate(plan.steps):
        where = f"points[{i}]"
        t = float(step.t)
        if not math.isfinite(t) or t < 0.0:
            raise PlanRejected(f"{where}.time_from_start = {t:g} s is negative or not finite")
        if previous is not None and t <= previous:
            raise PlanRejected(f"{where}.time_from_start = {t:g} s does not increase "
                               f"(points[{i - 1}] is at {previous:g} s)")
        previous = t
        face = step.face
        if not isinstance(face, int | np.integer) or not 0 <= int(face) < body.n_faces:
            raise PlanRejected(f"{where}.face = {face!r} is not a face of the target (0..{body.n_faces - 1})")
        x, y, theta = (float(v) for v in step.pose)
        for name, value in (("x", x), ("y", y), ("rod_x", float(step.rod[0])), ("rod_y", float(step.rod[1]))):
            _bounded(where, name, value, MAX_COORDINATE, "m")
        if not math.isfinite(theta):
            raise PlanRejected(f"{where}.theta = {theta:g} is not finite")
        for name, value in (("f_n", step.f_n), ("f_t", step.f_t), ("slide_rate", step.slide_rate)):
            _bounded(where, name, float(value), MAX_INPUT, "m/s")
        half = float(body.faces[int(face)].half_length)
        s = float(step.contact_offset)
        if not math.isfinite(s):
            raise PlanRejected(f"{where}.contact_offset = {s:g} is not finite")
        if abs(s) > half + OFFSET_SLACK:
            raise PlanRejected(f"{where}.contact_offset = {s:g} m is off face {face} (|s| <= {half:g} m)")
        for obstacle, pose in step.obstacles.items():
            for column, value in zip(("x", "y"), pose[:2], strict=True):
                _bounded(where, f"{obstacle}/{column}", float(value), MAX_COORDINATE, "m")
            if not math.isfinite(float(pose[2])):
                raise PlanRejected(f"{where}.{obstacle}/theta = {float(pose[2]):g} is not finite")


def check_plan(plan: Plan, expected_plan_id: int | None, target_pose, cfg: ExecutorConfig) -> None:
    """Raise :class:`PlanRejected` unless ``plan`` is the one asked for, has steps to execute and starts near
    ``target_pose`` (within ``cfg.start_position_tolerance`` m / ``cfg.start_angle_tolerance`` rad)."""
    if expected_plan_id is not None and int(plan.plan_id) != int(expected_plan_id):
        raise PlanRejected(f"plan_id {plan.plan_id} is not the requested plan {expected_plan_id}")
    if len(plan.steps) < 2:
        raise PlanRejected(f"plan has {len(plan.steps)} steps; nothing to execute")
    p = np.asarray(target_pose, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise PlanRejected(f"current target pose must be 3 finite numbers, got {target_pose!r}")
    s0 = np.asarray(plan.steps[0].pose, float)
    dp, da = float(np.hypot(*(p[:2] - s0[:2]))), abs(float(wrap_angle(p[2] - s0[2])))
    if dp > cfg.start_position_tolerance or da > cfg.start_angle_tolerance:
        raise PlanRejected(f"plan starts at {s0.round(4).tolist()}, {dp:.3f} m / {da:.3f} rad from the current "
                           f"target pose {p.round(4).tolist()} (tolerance {cfg.start_position_tolerance} m / "
                           f"{cfg.start_angle_tolerance} rad)")
