"""Nominal trajectories for the MPC: a plan's face segments, re-timed to the controller's push speed.

A **segment** is a run of consecutive plan steps with the same face. Quasi-statically, scaling every input
of a step by ``alpha`` and its duration by ``1 / alpha`` traces the same path, so each step is re-timed so
that the rod moves at ``push_speed`` (m/s, world): ``alpha_k = push_speed / |v_rod,k|`` with ``v_rod`` the
pusher velocity of the step's input (:meth:`PushedBody.pusher_velocity`). States are the centroid-frame
pose ``(x, y, theta)`` (theta unwrapped along the segment) and the contact offset ``s``; between plan steps
states are interpolated linearly and inputs held (zero-order hold). Beyond its end a segment holds its last
state with zero input.

**Arrival.** The plan's last segment ends at the goal (within the planning tolerance). There the push slows down
(:func:`arrival_speeds`): within ``arrival_distance`` of rod travel from the segment's end the rod speed falls
linearly with the travel left, from ``push_speed`` to ``arrival_speed`` at the end, so that the target does not
run past the goal between two camera frames that the controller judges it by.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ca3p_msgs_py.mechanics import STEP_TIME, PushedBody
from ca3p_msgs_py.plan import Plan, PlanStep

#: Rod speeds below this (m/s) count as "no motion": such a step keeps its plan duration and zero input.
_MIN_SPEED = 1e-9


def _contact_mode(slide_rate: float) -> str:
    return "stick" if slide_rate == 0.0 else ("slide_down" if slide_rate > 0 else "slide_up")


@dataclass
class Segment:
    """One face segment re-timed. ``t`` (M,) s from the segment start; ``x`` (M, 4); ``u`` (M-1, 3).

    ``steps`` = the plan step indices ``[first, last]`` whose poses are ``x`` (the last is the next
    segment's first step, or the plan's last step); ``obstacles`` = predicted obstacle poses at those steps.
    """

    index: int
    face: int
    steps: tuple[int, int]
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    obstacles: dict

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def start(self) -> np.ndarray:
        return self.x[0]

    @property
    def end(self) -> np.ndarray:
        return self.x[-1]

    def state_at(self, t) -> np.ndarray:
        """Nominal state(s) at segment time(s) ``t`` (s), shape ``(..., 4)``; clamped to the ends."""
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        return np.stack([np.interp(t, self.t, self.x[:, j]) for j in range(4)], -1)

    def sample(self, t0: float, dt: float, n: int):
        """Horizon for the MPC: states at ``t0 + k dt`` (k = 0..n), inputs for k = 0..n-1, modes."""
        tk = t0 + dt * np.arange(n + 1)
        xs = self.state_at(tk)
        idx = np.searchsorted(self.t, tk[:-1], side="right") - 1
        inside = (idx >= 0) & (idx < len(self.u)) & (tk[:-1] < self.duration)
        us = np.where(inside[:, None], self.u[np.clip(idx, 0, len(self.u) - 1)], 0.0)
        modes = [_contact_mode(float(r)) for r in us[:, 2]]
        return xs, us, modes

    def obstacle_poses_at(self, t: float) -> dict:
        """Predicted pose of every obstacle at segment time ``t`` (interpolated between plan steps)."""
        out = {}
        tt = float(np.clip(t, 0.0, self.duration))
        for name, poses in self.obstacles.items():
            p = np.asarray(poses, float)
            out[name] = np.array([np.interp(tt, self.t, p[:, j]) for j in range(3)])
        return out


def arrival_speeds(left, push_speed: float, distance: float, speed: float) -> np.ndarray:
    """Rod speed (m/s) with ``left`` (m, array) of rod travel to the end of the plan's last segment: ``push_speed``
    from ``distance`` m out, falling linearly to ``speed`` at the end (never above ``push_speed``; ``distance`` 0:
    ``push_speed`` throughout)."""
    left = np.maximum(np.asarray(left, float), 0.0)
    if distance <= 0.0:
        return np.full(left.shape, float(push_speed))
    end = min(float(speed), float(push_speed))
    return end + (float(push_speed) - end) * np.minimum(left / distance, 1.0)


def segments_from_plan(plan: Plan, body: PushedBody, push_speed: float = 0.05,
                       arrival: tuple[float, float] = (0.0, 0.0)) -> list[Segment]:
    """Split ``plan`` into face segments and re-time them to ``push_speed`` (m/s of the rod); the last one slows
    down to its end by ``arrival`` = (``arrival_distance`` m, ``arrival_speed`` m/s) (:func:`arrival_speeds`)."""
    if not (push_speed > 0.0 and np.isfinite(push_speed)):
        raise ValueError(f"push_speed must be positive and finite, got {push_speed!r}")
    distance, speed = (float(v) for v in arrival)
    if not (np.isfinite(distance) and distance >= 0.0 and (distance == 0.0 or (np.isfinite(speed) and speed > 0.0))):
        raise ValueError(f"arrival must be (distance >= 0 m, speed > 0 m/s), got {arrival!r}")
    steps = plan.steps
    if len(steps) < 2:
        raise ValueError(f"plan has {len(steps)} steps; a plan to execute needs at least 2")
    bounds, start = [], 0
    for k in range(1, len(steps)):
        if steps[k].face != steps[start].face:
            bounds.append((start, k))
            start = k
    bounds.append((start, len(steps) - 1))
    segments = []
    for i, (a, b) in enumerate(bounds):
        if b <= a:
            continue
        last = b == len(steps) - 1
        segments.append(_retime(i, steps, a, b, body, push_speed, plan.step_time or STEP_TIME,
                                (distance, speed) if last else (0.0, 0.0)))
    for j, seg in enumerate(segments):
        seg.index = j
    return segments


def _retime(index: int, steps: list[PlanStep], a: int, b: int, body: PushedBody, speed: float, tau: float,
            arrival: tuple[float, float]) -> Segment:
    face = steps[a].face
    poses = np.array([steps[k].pose for k in range(a, b + 1)], float)
    cp = body.centroid_pose(poses)
    cp[:, 2] = np.unwrap(cp[:, 2])
    s = np.array([steps[k].contact_offset for k in range(a, b)] + [np.nan])
    u = np.array([[steps[k].f_n, steps[k].f_t, steps[k].slide_rate] for k in range(a, b)], float)
    # the contact offset at the end of the segment: the last input's offset advanced by its slide rate
    s[-1] = s[-2] + tau * u[-1, 2]
    v = np.linalg.norm(body.pusher_velocity(face, s[:-1], u[:, 0], u[:, 1], u[:, 2]), axis=-1)
    travel = v * tau  # m of rod travel of each step
    left = np.cumsum(travel[::-1])[::-1] - 0.5 * travel  # m of travel left from each step's middle to the end
    speed = arrival_speeds(left, speed, *arrival)
    alpha = np.where(v > _MIN_SPEED, speed / np.maximum(v, _MIN_SPEED), 0.0)
    dur = np.where(v > _MIN_SPEED, tau / np.maximum(alpha, 1e-300), tau)
    t = np.concatenate([[0.0], np.cumsum(dur)])
    x = np.column_stack([cp, s])
    names = list(steps[a].obstacles)
    obstacles = {n: np.array([steps[k].obstacles.get(n, steps[a].obstacles[n]) for k in range(a, b + 1)])
                 for n in names}
    for n in names:
        obstacles[n][:, 2] = np.unwrap(obstacles[n][:, 2])
    return Segment(index, face, (a, b), t, x, u * alpha[:, None], obstacles)


def plan_from_inputs(body: PushedBody, pose, face: int, s0: float, inputs, step_time: float = STEP_TIME,
                     plan_id: int = 1, scene: str = "bench") -> Plan:
    """A single-face plan from a start ``pose`` (scene body frame) and inputs (K, 3) via the model's rollout.

    Used for straight and curved nominals in the benchmark and the tests; every step sticks unless its
    ``slide_rate`` is non-zero (then pass ``f_t`` on the cone edge).
    """
    inputs = np.atleast_2d(np.asarray(inputs, float))
    pose = np.asarray(pose, float)
    s = float(s0)
    steps = []
    for k, (fn, ft, sr) in enumerate(inputs):
        rod = body.rod_position(pose, face, s)
        steps.append(PlanStep(t=k * step_time, pose=tuple(float(v) for v in pose), face=face, contact_offset=s,
                              rod=(float(rod[0]), float(rod[1])), f_n=float(fn), f_t=float(ft), slide_rate=float(sr)))
        pose, s = body.rollout(pose, face, s, fn, ft, sr, dt=step_time)
        pose, s = np.asarray(pose, float), float(s)
    rod = body.rod_position(pose, face, s)
    steps.append(PlanStep(t=len(inputs) * step_time, pose=tuple(float(v) for v in pose), face=face,
                          contact_offset=s, rod=(float(rod[0]), float(rod[1]))))
    return Plan(scene=scene, planner="ca3p", steps=steps, step_time=step_time, plan_id=plan_id)
