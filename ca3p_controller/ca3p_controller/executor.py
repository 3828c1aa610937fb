"""Execution of a whole plan: a pure state machine the controller node drives with ``tick``.

Phases (:class:`Phase`): ``approach`` (free motion of the rod to a pre-contact point ``standoff`` short of the
first contact, lifted over the bodies unless it is low, close and the straight path keeps the rod clear of the
target footprint), ``contact`` (slow motion along the face's inward normal until the rod touches), ``push`` (MPC
tracking of the face segment's re-timed nominal; after its duration the MPC holds the end state until the target
is within ``end_tolerance`` / ``end_angle_tolerance``, at most ``settle_time``, or until the MPC holds the rod
still for ``stall_time`` (no push brings the target closer); then it ends within the ``end_fail_*`` (after the
settle time) or the replan thresholds (stalled), else fails with ``tracking_error``), ``switch`` (a short
diagonal retreat up and back, lift above the bodies, move over the next face's pre-contact point, lower; then
``contact`` and ``push`` again), ``retreat`` (final retreat and lift), ``done``; ``failed`` with an explicit
:class:`Failure` and ``replan_needed``. A rod that does not move while commanded (free motion and the slow
approach) fails with ``blocked`` after ``stuck_time``.
Speeds: ``free_speed`` in free motion, ``approach_speed`` while closing in, ``push_speed`` along the re-timed nominal
(falling to ``arrival_speed`` over the last ``arrival_distance`` of the plan), ``contact_speed_limit`` while pushing;
every command's 3-D speed is clamped to ``free_speed``, and to ``contact_speed_limit`` while pushing.

World frame, SI; rod commands are the rod tip's velocity (x, y, z) in ``world``. No ROS in here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from ca3p_msgs_py.geometry import transform, wrap_angle
from ca3p_msgs_py.mechanics import ROD_RADIUS, PushedBody
from ca3p_msgs_py.plan import Plan

from .estimator import StateEstimator
from .execution_types import Command, Failure, Measurement, Phase
from .mpc import FamilyMPC, MPCConfig
from .mpc_model import rod_velocity_world
from .plan_check import PlanRejected, check_control_sequence, check_plan
from .retime import Segment, segments_from_plan
from .rod_motion import clamp_speed, follow_waypoints, over_waypoints, retreat_waypoints, segment_polygon_distance

__all__ = ["Command", "ExecutorConfig", "Failure", "Measurement", "Phase", "PlanExecutor", "PlanRejected",
           "check_plan"]

#: a segment's start error times this is its replan threshold for ``tracking_grace``: a plan accepted with a start
#: error near or past the thresholds (``start_angle_tolerance`` exceeds ``max_angle_error``) gets room to close it
START_ERROR_MARGIN = 1.25
#: candidate times of the nearest-nominal-point search (``max_lag`` = 1.5 s: one per ~0.05 s)
NEAREST_SAMPLES = 32
#: m/s along the face: while settling (the nominal at its end), the rod keeps pressing into the face only while
#: the MPC moves it faster than this along the face; slower it holds still instead of creeping into the target
SETTLE_SLIDE_SPEED = 0.002
#: free motion counts as blocked only when the commanded travel exceeds this many ``stuck_distance`` (a rod
#: commanded to hold still is not blocked)
BLOCKED_TRAVEL_FACTOR = 2.0


@dataclass
class ExecutorConfig:
    """Execution settings (SI). Replan thresholds: ``max_position_error`` / ``max_angle_error`` (raised to
    :data:`START_ERROR_MARGIN` x a segment's start error for ``tracking_grace`` s), contact loss
    (``contact_loss_gap`` for ``contact_loss_time``, or the rod beyond the face end), ``max_obstacle_deviation``,
    ``stale_time``."""

    push_speed: float = 0.05  #: m/s, rod speed of the re-timed nominal
    #: m of rod travel before the plan's end over which the push slows down to ``arrival_speed`` (the goal check
    #: then sees a slow target); 0: no slowing down
    arrival_distance: float = 0.02
    #: m/s at the plan's end: a camera frame 0.2 s old (10 Hz, one frame late) is then at most 2 mm behind the target
    arrival_speed: float = 0.01
    contact_speed_limit: float = 0.075  #: m/s, rod speed limit while pushing (1.5 x push speed)
    free_speed: float = 0.1  #: m/s, free motion
    approach_speed: float = 0.01  #: m/s, closing in on a face
    control_period: float = 0.04  #: s (25 Hz)
    standoff: float = 0.004  #: m short of the contact where free motion ends
    direct_radius: float = 0.03  #: m; a low rod this close to the pre-contact point goes straight there
    direct_margin: float = 0.002  #: m beyond the rod radius the straight shortcut keeps from the target footprint
    touch_gap: float = 0.001  #: m; estimated gap at or below which the rod touches
    contact_travel: float = 0.012  #: m; slow approach longer than this without touching fails
    push_height: float = 0.02  #: m, rod tip height while pushing
    clearance: float = 0.03  #: m above the tallest body while moving over them
    retreat_distance: float = 0.005  #: m back along the face normal while lifting off a face (diagonal)
    retreat_lift: float = 0.01  #: m above the object height where the diagonal retreat ends (then straight up)
    #: s; commanded motion (free, or the slow approach) that moves the rod less than ``stuck_distance`` fails with
    #: ``blocked``: the controller's one "rod blocked" watchdog (the supervisor replans on it)
    stuck_time: float = 2.0
    stuck_distance: float = 0.002  #: m
    press_speed: float = 0.001  #: m/s, least rod speed into the face while the nominal pushes
    press_slope: float = 0.07  #: extra speed into the face per m/s along it (covers a 4 deg angle error)
    waypoint_tol: float = 5e-4  #: m
    max_position_error: float = 0.02  #: m
    max_angle_error: float = 0.2  #: rad
    tracking_grace: float = 2.0  #: s; a segment's start error (x START_ERROR_MARGIN) raises the thresholds this long
    contact_loss_gap: float = 0.004  #: m
    contact_loss_time: float = 0.3  #: s
    max_obstacle_deviation: float = 0.03  #: m
    #: s without a camera frame while pushing: the model carries the estimate this long (the rod hides the
    #: target's marker while it pushes a face on the camera's side, in the sim for 1.5-3.4 s at a time), then the
    #: push fails with ``stale_perception``
    stale_time: float = 3.0
    settle_time: float = 3.0  #: s after a segment's nominal end tracking its end state (MPC) at most
    #: s: tracking errors are measured to the nominal point nearest to the target at most this far behind the
    #: re-timed nominal's clock (a push that falls behind the clock is not off its path; the MPC still tracks
    #: the clock's nominal); 0: to the clock's nominal (strict trajectory tracking)
    max_lag: float = 1.5
    angle_weight: float = 0.07  #: m/rad, angle weight of the nearest-nominal-point search (half the diagonal)
    end_tolerance: float = 0.002  #: m to the segment's end that ends a segment (after its duration)
    end_angle_tolerance: float = 0.015  #: rad to the segment's end that ends a segment (with ``end_tolerance``)
    end_fail_position: float = 0.005  #: m; farther than this from the end after the settle time fails
    end_fail_angle: float = 0.05  #: rad; likewise
    #: s: while settling, an MPC that holds the rod (nearly) still this long has found no push that brings the
    #: target closer to the end (it is past the end along the push, or only off to the side): the segment ends
    #: there, an error within the replan thresholds (``max_position_error`` / ``max_angle_error``) left to the
    #: next segment (or the goal check) as it would be mid-push
    stall_time: float = 1.0
    stall_speed: float = 5e-4  #: m/s in the plane; slower commands count as holding still
    #: m, plan start vs current target pose; well above the planner's START_OVERLAP (5 mm: a start pushed out of a
    #: fixed block), so such a plan is executed
    start_position_tolerance: float = 0.02
    start_angle_tolerance: float = 0.3  #: rad
    mpc: MPCConfig = field(default_factory=MPCConfig)


class PlanExecutor:
    """Executes one plan. ``start`` once, then ``tick`` at the control rate until done or failed."""

    def __init__(self, body: PushedBody, plan: Plan, object_height: float, config: ExecutorConfig | None = None,
                 expected_plan_id: int | None = None, mpc: FamilyMPC | None = None):
        self.body, self.plan, self.cfg = body, plan, config or ExecutorConfig()
        self.expected_plan_id = expected_plan_id
        check_control_sequence(plan, body)  # raises PlanRejected naming the field
        self.segments: list[Segment] = segments_from_plan(plan, body, self.cfg.push_speed,
                                                          (self.cfg.arrival_distance, self.cfg.arrival_speed))
        self.mpc = mpc or FamilyMPC(body, self.cfg.mpc)
        self.estimator = StateEstimator(body)
        self.safe_height = float(object_height) + self.cfg.clearance
        self.object_height = float(object_height)
        self.phase = Phase.APPROACH
        self.segment = 0
        self.failure: Failure | None = None
        self._wps: list[tuple[np.ndarray, float]] = []
        self._t_seg = 0.0
        self._tau_ref = 0.0  # s: segment time of the nominal point nearest to the target (path following)
        self._tau_mpc = 0.0  # s: segment time of the nominal the MPC tracks
        self._settle_since: float | None = None  # sim s the reference reached the segment's end
        self._still_since: float | None = None  # sim s since which the MPC holds the rod still while settling
        self._lost_since: float | None = None
        self._contact_start: np.ndarray | None = None
        self._start_err = (0.0, 0.0)
        self._started = False
        self._progress: tuple | None = None  # (phase, sim s, rod, commanded travel m) of the last progress

    # -- set-up ---------------------------------------------------------------------------------
    def start(self, t: float, target_pose, rod) -> None:
        """Check the plan against the current target pose (raises :class:`PlanRejected`) and begin."""
        check_plan(self.plan, self.expected_plan_id, target_pose, self.cfg)
        self.estimator.reset(t, target_pose, rod, self.object_height)
        self._approach_waypoints(np.asarray(rod, float), np.asarray(target_pose, float), switch=False)
        self.phase, self.segment, self._started = Phase.APPROACH, 0, True

    def _face_geometry(self, pose, seg: Segment):
        face = seg.face
        lim = float(self.body.offset_limit(face))
        s = float(np.clip(seg.x[0, 3], -lim, lim))
        return self.body.rod_position(pose, face, s), self._normal_world(pose, face)

    def _normal_world(self, pose, face: int) -> np.ndarray:
        """Inward unit normal (2,) in ``world`` of ``face`` of the target at ``pose`` (x, y, theta)."""
        n = self.body.faces[face].normal_in
        c, sn = np.cos(pose[2]), np.sin(pose[2])
        return np.array([c * n[0] - sn * n[1], sn * n[0] + c * n[1]])

    def _approach_waypoints(self, rod, pose, switch: bool):
        cfg = self.cfg
        seg = self.segments[self.segment]
        contact_rod, n_w = self._face_geometry(pose, seg)
        pre = np.array([*(contact_rod - cfg.standoff * n_w), cfg.push_height])
        low = rod[2] < self.object_height
        direct = (low and np.linalg.norm(rod[:2] - pre[:2]) <= cfg.direct_radius
                  and self._clear_of_target(rod[:2], pre[:2], pose))
        self._wps = over_waypoints(rod, pre, self.safe_height, cfg.free_speed, lift=switch or not direct)
        self.estimator.set_face(None)

    def _clear_of_target(self, a, b, pose) -> bool:
        """True when the rod (disc) moving straight from ``a`` to ``b`` (world xy, m) keeps ``direct_margin``
        clear of the target footprint at scene body-frame ``pose``."""
        poly = transform(self.body.vertices, self.body.centroid_pose(pose))
        return segment_polygon_distance(a, b, poly) >= ROD_RADIUS + self.cfg.direct_margin

    def _retreat_waypoints(self, rod, pose, face: int):
        """Off ``face``: ``retreat_distance`` back diagonally up to ``retreat_lift`` above the object, then up."""
        cfg = self.cfg
        self._wps = retreat_waypoints(rod, self._normal_world(pose, face), cfg.retreat_distance,
                                      self.object_height + cfg.retreat_lift, self.safe_height, cfg.free_speed)
        self.estimator.set_face(None)

    def _follow(self, rod) -> np.ndarray | None:
        """Velocity towards the next waypoint (None once the list is done)."""
        return follow_waypoints(self._wps, rod, self.cfg.waypoint_tol, self.cfg.control_period)

    # -- tick -----------------------------------------------------------------------------------
    def tick(self, t: float, measurement: Measurement) -> Command:
        """One control tick at sim time ``t`` (s); returns the rod command and the report."""
        if not self._started:
            raise RuntimeError("PlanExecutor.tick before start")
        t0 = time.perf_counter()
        rod = np.asarray(measurement.rod, float).reshape(3)
        est = self.estimator.update(t, rod, measurement.frames)
        cmd = Command(t=float(t), velocity=np.zeros(3), phase=self.phase, segment=self.segment)
        if self.phase in (Phase.DONE, Phase.FAILED):
            cmd.failure, cmd.replan_needed = self.failure, self.phase is Phase.FAILED
        elif self.phase in (Phase.APPROACH, Phase.SWITCH):
            v = self._follow(rod)
            if v is None:
                self.phase = Phase.CONTACT
                self.estimator.set_face(self.segments[self.segment].face)
                self._contact_start = rod.copy()
                v = np.zeros(3)
            cmd.velocity = v
        elif self.phase is Phase.CONTACT:
            self._tick_contact(t, rod, est, cmd)
        elif self.phase is Phase.PUSH:
            self._tick_push(t, rod, est, measurement, cmd)
        elif self.phase is Phase.RETREAT:
            v = self._follow(rod)
            if v is None:
                self.phase, v = Phase.DONE, np.zeros(3)
            cmd.velocity = v
        if self.phase in (Phase.APPROACH, Phase.SWITCH, Phase.CONTACT, Phase.RETREAT):
            self._check_progress(float(t), rod, cmd)
        # the 3-D speed limit, whatever produced the command (a height correction adds to the motion in the plane)
        pushing = self.phase is Phase.PUSH
        cmd.velocity = clamp_speed(cmd.velocity, min(self.cfg.free_speed, self.cfg.contact_speed_limit)
                                   if pushing else self.cfg.free_speed)
        cmd.phase, cmd.segment = self.phase, self.segment
        cmd.compute_time = time.perf_counter() - t0
        cmd.missed_deadline = cmd.compute_time > self.cfg.control_period
        return cmd

    def _check_progress(self, t: float, rod, cmd: Command) -> None:
        """Fail with :attr:`Failure.BLOCKED` when the rod, commanded to move, stays within ``stuck_distance``
        of where it was ``stuck_time`` ago in this phase (a body in the way, an unreachable waypoint)."""
        cfg = self.cfg
        p = self._progress
        if p is None or p[0] is not self.phase or float(np.linalg.norm(rod - p[2])) > cfg.stuck_distance:
            self._progress = (self.phase, t, rod.copy(), 0.0)
            return
        travel = p[3] + float(np.linalg.norm(cmd.velocity)) * cfg.control_period
        self._progress = (p[0], p[1], p[2], travel)
        if t - p[1] >= cfg.stuck_time and travel > BLOCKED_TRAVEL_FACTOR * cfg.stuck_distance:
            self._fail(cmd, Failure.BLOCKED, f"rod blocked in {p[0]}: moved less than {cfg.stuck_distance * 1e3:.0f} "
                       f"mm in {t - p[1]:.2f} s while commanded {travel * 1e3:.0f} mm")

    def _fail(self, cmd: Command, failure: Failure, message: str):
        self.phase, self.failure = Phase.FAILED, failure
        cmd.velocity = np.zeros(3)
        cmd.failure, cmd.replan_needed, cmd.message = failure, True, message

    def _hold_height(self, rod) -> float:
        """Vertical speed (m/s) that brings the rod tip back to the push height, within the free speed."""
        vz = (self.cfg.push_height - rod[2]) / self.cfg.control_period
        return float(np.clip(vz, -self.cfg.free_speed, self.cfg.free_speed))

    def _tick_contact(self, t, rod, est, cmd):
        cfg = self.cfg
        seg = self.segments[self.segment]
        cmd.gap, cmd.contact_offset = est.gap, est.s
        if est.gap <= cfg.touch_gap:
            self.phase, self._t_seg = Phase.PUSH, float(t)
            self._tau_ref, self._tau_mpc, self._settle_since, self._still_since = 0.0, 0.0, None, None
            self._lost_since = None
            self.mpc.reset()
            x = self.estimator.mpc_state(est)
            nom = seg.state_at(0.0)
            self._start_err = (float(np.hypot(*(x[:2] - nom[:2]))), abs(float(wrap_angle(x[2] - nom[2]))))
            return
        if np.linalg.norm(rod[:2] - self._contact_start[:2]) > cfg.contact_travel:
            self._fail(cmd, Failure.NO_CONTACT, f"no contact with face {seg.face} after {cfg.contact_travel} m")
            return
        _, n_w = self._face_geometry(est.pose, seg)
        cmd.velocity = np.array([*(cfg.approach_speed * n_w), self._hold_height(rod)])

    def _reference_time(self, seg: Segment, x, tau_clock: float) -> float:
        """Segment time of the nominal point nearest to the state ``x`` between the last one and the clock
        ``tau_clock``, at most ``max_lag`` s behind the clock (the clock itself when ``max_lag`` is 0)."""
        cfg = self.cfg
        hi = min(tau_clock, seg.duration)
        lo = min(max(self._tau_ref, tau_clock - cfg.max_lag), hi)
        if cfg.max_lag <= 0.0 or hi <= lo:
            return hi if cfg.max_lag <= 0.0 else max(lo, self._tau_ref)
        cand = np.linspace(lo, hi, NEAREST_SAMPLES)
        nom = seg.state_at(cand)
        d = (np.hypot(x[0] - nom[:, 0], x[1] - nom[:, 1])
             + cfg.angle_weight * np.abs(wrap_angle(x[2] - nom[:, 2])))
        return float(cand[int(np.argmin(d))])

    def _tick_push(self, t, rod, est, measurement, cmd):
        cfg, seg = self.cfg, self.segments[self.segment]
        tau_clock = float(t) - self._t_seg
        x = self.estimator.mpc_state(est)
        # path following: tracking errors are measured to the nominal point nearest to the target, at most
        # ``max_lag`` s behind the clock (a push that falls behind the clock is not off its path); the MPC
        # tracks the clock's nominal (the bound keeps ``near + max_lag`` at or past the clock)
        near = self._tau_ref = self._reference_time(seg, x, tau_clock)
        tau = min(tau_clock, seg.duration, near + cfg.max_lag) if cfg.max_lag > 0 else tau_clock
        self._tau_mpc = tau
        nom = seg.state_at(near)
        pe, ae = float(np.hypot(*(x[:2] - nom[:2]))), abs(float(wrap_angle(x[2] - nom[2])))
        cmd.position_error, cmd.angle_error, cmd.gap, cmd.contact_offset = pe, ae, est.gap, est.s
        age = self.target_age(t)
        if age > cfg.stale_time:
            return self._fail(cmd, Failure.STALE_PERCEPTION, f"no camera frame for {age:.2f} s of pushing")
        half = self.body.faces[seg.face].half_length
        if abs(est.s) > half:
            return self._fail(cmd, Failure.CONTACT_LOST, f"rod beyond the end of face {seg.face} (s = {est.s:.4f} m)")
        if est.gap > cfg.contact_loss_gap:
            self._lost_since = float(t) if self._lost_since is None else self._lost_since
            if t - self._lost_since >= cfg.contact_loss_time:
                return self._fail(cmd, Failure.CONTACT_LOST, f"rod {est.gap * 1e3:.1f} mm from face {seg.face}")
        else:
            self._lost_since = None
        grace = tau_clock < cfg.tracking_grace
        pmax = max(cfg.max_position_error, START_ERROR_MARGIN * self._start_err[0]) if grace else cfg.max_position_error
        amax = max(cfg.max_angle_error, START_ERROR_MARGIN * self._start_err[1]) if grace else cfg.max_angle_error
        if pe > pmax or ae > amax:
            return self._fail(cmd, Failure.TRACKING_ERROR, f"tracking error {pe * 1e3:.1f} mm / {ae:.3f} rad")
        predicted = seg.obstacle_poses_at(near)  # where the plan has the obstacles with the target where it is
        for name, pose in measurement.obstacles.items():
            if name in predicted:
                dev = float(np.hypot(*(np.asarray(pose, float)[:2] - predicted[name][:2])))
                if dev > cfg.max_obstacle_deviation:
                    return self._fail(cmd, Failure.OBSTACLE_DEVIATION, f"obstacle {name!r} {dev:.3f} m from the plan")
        if tau >= seg.duration:  # settle: the reference holds the end state until the target is there
            self._settle_since = float(t) if self._settle_since is None else self._settle_since
            de, ea = float(np.hypot(*(x[:2] - seg.end[:2]))), abs(float(wrap_angle(x[2] - seg.end[2])))
            if de <= cfg.end_tolerance and ea <= cfg.end_angle_tolerance:
                return self._end_segment(rod, est, cmd)
            if self._still_since is not None and t - self._still_since >= cfg.stall_time:
                if de > cfg.max_position_error or ea > cfg.max_angle_error:
                    return self._fail(cmd, Failure.TRACKING_ERROR, f"segment {seg.index} stalled {de * 1e3:.1f} mm / "
                                      f"{ea:.3f} rad from its end while settling (no push brings it closer)")
                return self._end_segment(rod, est, cmd)
            if t - self._settle_since >= cfg.settle_time:
                if de > cfg.end_fail_position or ea > cfg.end_fail_angle:
                    return self._fail(cmd, Failure.TRACKING_ERROR, f"segment {seg.index} ended {de * 1e3:.1f} mm / "
                                      f"{ea:.3f} rad from its end after {cfg.settle_time} s of settling")
                return self._end_segment(rod, est, cmd)
        mc = self.mpc.cfg
        xs, us, modes = seg.sample(tau, mc.dt, mc.horizon)
        res = self.mpc.solve(x, xs, us, seg.face, modes)
        v = rod_velocity_world(self.body, seg.face, x, res.u)
        speed = float(np.linalg.norm(v))
        if speed > cfg.contact_speed_limit:
            v = v * (cfg.contact_speed_limit / speed)
        _, n_w = self._face_geometry(est.pose, seg)
        vn = float(v @ n_w)
        vn_min = cfg.press_speed + cfg.press_slope * float(np.linalg.norm(v - vn * n_w))
        moving = tau < seg.duration or vn_min > cfg.press_speed + cfg.press_slope * SETTLE_SLIDE_SPEED
        if moving and vn < vn_min:  # keep pressing: an angle error must not turn sliding into pulling
            v = v + (vn_min - vn) * n_w
        cmd.velocity = np.array([v[0], v[1], self._hold_height(rod)])
        if tau >= seg.duration and float(np.linalg.norm(v)) < cfg.stall_speed:
            self._still_since = float(t) if self._still_since is None else self._still_since
        else:
            self._still_since = None
        cmd.mode, cmd.fallback = res.mode, res.fallback
        cmd.solve_time, cmd.solve_cpu_time = res.solve_time, res.cpu_time

    def _end_segment(self, rod, est, cmd):
        face = self.segments[self.segment].face
        self._retreat_waypoints(rod, est.pose, face)
        if self.segment + 1 < len(self.segments):
            self.segment += 1
            seg = self.segments[self.segment]
            contact_rod, n_w = self._face_geometry(est.pose, seg)
            pre = np.array([*(contact_rod - self.cfg.standoff * n_w), self.cfg.push_height])
            # the retreat ends at the safe height: over to the next face's pre-contact point and down
            self._wps += over_waypoints(rod, pre, self.safe_height, self.cfg.free_speed)[1:]
            self.phase = Phase.SWITCH
        else:
            self.phase = Phase.RETREAT
        v = self._follow(rod)
        cmd.velocity = v if v is not None else np.zeros(3)

    def finish_now(self, rod, pose) -> bool:
        """End the plan early (the goal is reached): retreat off the face being pushed, then ``done``.

        ``pose`` is the target's pose (scene body frame). Only while pushing or closing in; True if it took.
        """
        if self.phase not in (Phase.PUSH, Phase.CONTACT):
            return False
        self._retreat_waypoints(np.asarray(rod, float), np.asarray(pose, float), self.segments[self.segment].face)
        self.phase = Phase.RETREAT
        return True

    def target_age(self, t: float) -> float:
        """Age (s) at execution time ``t`` of the executor's knowledge of the target: 0 while the rod does not
        touch it (an untouched target does not move, so the last camera frame holds: the rod may hide the
        marker while it closes in on a face on the camera's side), and while pushing the time since the newest
        camera frame or since the touch, whichever is later (the model carries the estimate from there)."""
        if self.phase is not Phase.PUSH:
            return 0.0
        return float(t) - max(float(self.estimator.last_stamp), self._t_seg)

    def nominal_state(self, t: float) -> np.ndarray | None:
        """Nominal MPC state (X, Y, theta, s) the MPC tracks while pushing (None otherwise): the one of the last
        tick (the nominal at its clock; ``t`` unused), or the nominal at sim time ``t`` when ``max_lag`` is 0."""
        if self.phase is not Phase.PUSH:
            return None
        seg = self.segments[self.segment]
        return seg.state_at(self._tau_mpc if self.cfg.max_lag > 0 else float(t) - self._t_seg)

    def tracked_state(self, t: float) -> tuple[np.ndarray, float] | None:
        """While pushing: the nominal state the last tick measured the tracking errors to (the path point nearest
        to the target, at most ``max_lag`` behind the clock) and its lag (s) behind the clock at execution time
        ``t``; None otherwise."""
        if self.phase is not Phase.PUSH:
            return None
        seg = self.segments[self.segment]
        tau_clock = min(float(t) - self._t_seg, seg.duration)
        return seg.state_at(self._tau_ref), max(0.0, tau_clock - self._tau_ref)
