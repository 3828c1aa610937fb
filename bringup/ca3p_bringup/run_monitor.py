"""Follow one retrieval run from decoded messages (pure: no rclpy).

The bringup feeds a :class:`RunMonitor` with what it receives, already decoded:

- the bodies' planar poses (m, m, rad in ``world``) from the sim's ground truth
  (``sim/scene/ground_truth``), or from perception's ``scene/state`` when there is no sim:
  :meth:`RunMonitor.on_poses`;
- the controller's status ``ca3p_controller: execution`` key values (``phase``, ``result``,
  ``replans``, ``face_switches``, ``tracking_error_m``): :meth:`RunMonitor.on_controller`;
- every plan path (``plan/path``): :meth:`RunMonitor.on_plan`;

and asks :meth:`RunMonitor.update` with the current time (sim time, s) whether the run has ended.
The run ends with

- success (``goal_reached``) when the controller reports ``success`` (its plan executed and the rod
  retreated from the target) and the target is within the scene's ``goal.execution_tolerance``;
  without any controller status (no controller in the node set: a real robot, a replay), when the
  target has stayed within the tolerance for ``settle_s``. A target that passes through the
  tolerance while the controller is still executing is not a success: the plan goes on and may
  carry it out again;
- failure when the controller reports a result other than ``success`` (``controller: <result>``),
  when it reports ``success`` but the target stays outside the tolerance for ``settle_s`` more
  (``controller_success_off_goal``), or when ``time_limit_s`` has passed since the goal was sent
  (``time_limit``).

The bringup ends a run itself for a signal (:data:`EXIT_INTERRUPTED`), a node that died
(:data:`EXIT_NODE_DIED`) or one that never came up (:data:`EXIT_NOT_READY`) with
:meth:`RunMonitor.end`. Exit codes of ``ca3p-bringup`` are the ``EXIT_*`` constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.scene import Scene

EXIT_SUCCESS = 0  # the target reached the goal within goal.execution_tolerance
EXIT_FAILED = 1  # goal not reached: controller failure, time limit
EXIT_BAD_ARGS = 2  # bad command line, scene file or configuration
EXIT_NODE_DIED = 3  # a node process ended during the run
EXIT_NOT_READY = 4  # a node did not come up within the ready timeout
EXIT_INTERRUPTED = 130  # SIGINT / SIGTERM of the bringup

#: Controller phases (the controller's ``phase`` key value).
PHASES = ("idle", "approach", "push", "switch", "retreat", "done", "failed")
#: An obstacle moved when its centre moved more than this (m) between the first and last pose.
MOVED_THRESHOLD_M = 0.01


@dataclass
class RunOutcome:
    """How a run ended: ``reason`` is a short code, ``message`` a sentence for people."""

    success: bool
    reason: str
    exit_code: int
    message: str
    t: float = math.nan  # time (s, sim time) when it ended


@dataclass
class ControllerState:
    """The last controller status (key values of ``ca3p_controller: execution``)."""

    phase: str = "?"
    result: str = ""
    replans: int = 0
    face_switches: int = 0
    tracking_error_m: float = math.nan
    received: int = 0


@dataclass
class PlannedPath:
    """One plan path: its id (ns), when it arrived (s) and the target's planned poses."""

    plan_id: int
    t: float
    poses: list[tuple[float, float, float]]


@dataclass
class RunMonitor:
    """Follows a run of ``scene`` (see the module docstring). Times are seconds (sim time)."""

    scene: Scene
    time_limit_s: float
    settle_s: float = 0.5
    time_source: str = "sim"  # what the times are: "sim" (/clock) or "wall" (no sim running)
    t_start: float | None = None  # when the goal was sent
    outcome: RunOutcome | None = None
    controller: ControllerState = field(default_factory=ControllerState)
    executed: list[tuple[float, float, float, float]] = field(default_factory=list)  # (t, x, y, theta) of target
    first_poses: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    last_poses: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    plans: list[PlannedPath] = field(default_factory=list)
    t_now: float = 0.0
    _inside_since: float | None = None
    _success_reported_at: float | None = None

    def __post_init__(self):
        if not math.isfinite(self.time_limit_s) or self.time_limit_s <= 0:
            raise ValueError(f"time_limit_s must be a positive number of seconds, got {self.time_limit_s}")
        if self.settle_s < 0:
            raise ValueError(f"settle_s must be >= 0, got {self.settle_s}")

    # ------------------------------------------------------------------ inputs
    def start(self, t: float) -> None:
        """The goal was sent at time ``t``."""
        self.t_start = float(t)
        self.t_now = max(self.t_now, float(t))

    def on_poses(self, t: float, poses: dict[str, tuple[float, float, float]]) -> None:
        """Bodies' poses at time ``t`` (ground truth or measured); the target's is kept as the executed path."""
        self.t_now = max(self.t_now, float(t))
        for name, pose in poses.items():
            pose = tuple(float(v) for v in pose)
            self.first_poses.setdefault(name, pose)
            self.last_poses[name] = pose
        target = poses.get(self.scene.target.name)
        if target is None:
            return
        if not self.executed or self.executed[-1][0] < t:
            self.executed.append((float(t), *(float(v) for v in target)))
        if self.scene.goal.execution_tolerance.accepts(target, self.scene.goal.pose):
            if self._inside_since is None:
                self._inside_since = float(t)
        else:
            self._inside_since = None

    def on_controller(self, t: float, values: dict) -> None:
        """The controller status's key values (typed, as ``values_from_status`` gives them)."""
        self.t_now = max(self.t_now, float(t))
        c = self.controller
        c.received += 1
        c.phase = str(values.get("phase") or c.phase)
        result = values.get("result")
        c.result = "" if result is None else str(result)
        for key in ("replans", "face_switches"):
            v = values.get(key)
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                setattr(c, key, int(v))
        v = values.get("tracking_error_m")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            c.tracking_error_m = float(v)
        if c.result == "success" and self._success_reported_at is None:
            self._success_reported_at = float(t)

    def on_plan(self, t: float, plan_id: int, poses) -> None:
        """A plan path arrived (an empty one, a failed plan, is ignored)."""
        poses = [tuple(float(v) for v in p) for p in poses]
        if poses and not any(p.plan_id == plan_id for p in self.plans):
            self.plans.append(PlannedPath(int(plan_id), float(t), poses))

    # ------------------------------------------------------------------ state
    def errors(self) -> tuple[float, float]:
        """(position m, |angle| rad) of the target's last pose from the goal; NaN before any pose."""
        pose = self.last_poses.get(self.scene.target.name)
        if pose is None:
            return math.nan, math.nan
        g = self.scene.goal.pose
        return math.hypot(pose[0] - g[0], pose[1] - g[1]), abs(float(wrap_angle(pose[2] - g[2])))

    def within_tolerance(self) -> bool:
        pose = self.last_poses.get(self.scene.target.name)
        return pose is not None and self.scene.goal.execution_tolerance.accepts(pose, self.scene.goal.pose)

    def obstacles_moved(self, threshold_m: float = MOVED_THRESHOLD_M) -> list[str]:
        """Names of obstacles whose centre moved more than ``threshold_m`` between first and last pose."""
        out = []
        for b in self.scene.obstacles:
            a, z = self.first_poses.get(b.name), self.last_poses.get(b.name)
            if a is not None and z is not None and math.hypot(z[0] - a[0], z[1] - a[1]) > threshold_m:
                out.append(b.name)
        return out

    def end(self, success: bool, reason: str, exit_code: int, message: str, t: float | None = None) -> RunOutcome:
        """End the run from outside (a signal, a node that died); the first ending is kept."""
        if self.outcome is None:
            self.outcome = RunOutcome(success, reason, exit_code, message, self.t_now if t is None else float(t))
        return self.outcome

    def update(self, t: float) -> RunOutcome | None:
        """Check the end conditions at time ``t``; the outcome once the run has ended, else None."""
        if self.outcome is not None:
            return self.outcome
        self.t_now = t = max(self.t_now, float(t))
        if self.t_start is None:
            return None
        tol = self.scene.goal.execution_tolerance
        dp, da = self.errors()
        inside = self.within_tolerance()
        result = self.controller.result
        settled = self._inside_since is not None and t - self._inside_since >= self.settle_s
        if inside and (result == "success" or (self.controller.received == 0 and settled)):
            return self.end(True, "goal_reached", EXIT_SUCCESS,
                            f"target within {tol.position} m / {tol.angle} rad of the goal "
                            f"({dp:.4f} m, {da:.3f} rad)", t)
        if result and result != "success":
            return self.end(False, f"controller: {result}", EXIT_FAILED, f"the controller failed: {result}", t)
        if result == "success" and t - self._success_reported_at >= self.settle_s:
            return self.end(False, "controller_success_off_goal", EXIT_FAILED,
                            f"the controller reported success but the target is {dp:.4f} m / {da:.3f} rad from "
                            f"the goal (execution tolerance {tol.position} m / {tol.angle} rad)", t)
        if t - self.t_start >= self.time_limit_s:
            where = "no pose of the target received" if math.isnan(dp) else \
                f"target {dp:.4f} m / {da:.3f} rad from the goal"
            return self.end(False, "time_limit", EXIT_FAILED,
                            f"time limit {self.time_limit_s:g} s ({self.time_source} time) reached; {where}", t)
        return None

    # ------------------------------------------------------------------ output
    def progress_line(self, t: float | None = None) -> str:
        """One line: time since the goal (s), controller phase, distance and angle to goal, replans."""
        t = self.t_now if t is None else float(t)
        since = t - self.t_start if self.t_start is not None else 0.0
        dp, da = self.errors()
        dist = "  ?  " if math.isnan(dp) else f"{dp:.3f}"
        ang = " ? " if math.isnan(da) else f"{da:.2f}"
        return (f"{self.time_source} t={since:7.2f} s  phase={self.controller.phase:<8}  dist={dist} m  "
                f"angle={ang} rad  replans={self.controller.replans}  plans={len(self.plans)}")

    def summary(self, **extra) -> dict:
        """The run's results as a JSON-ready dict (``extra`` keys are added: scene file, seed, logs, ...)."""
        dp, da = self.errors()
        o = self.outcome
        success = bool(o.success) if o else False
        moved = self.obstacles_moved()
        t_end = o.t if o is not None and math.isfinite(o.t) else self.t_now
        out = {
            "scene": self.scene.name,
            "success": success,
            "reason": o.reason if o else "running",
            "message": o.message if o else "",
            "exit_code": o.exit_code if o else None,
            "time_to_goal_s": (t_end - self.t_start) if success and self.t_start is not None else None,
            "sim_time_s": (t_end - self.t_start) if self.t_start is not None else None,
            "final_position_error_m": None if math.isnan(dp) else dp,
            "final_angle_error_rad": None if math.isnan(da) else da,
            "execution_tolerance": {"position": self.scene.goal.execution_tolerance.position,
                                    "angle": self.scene.goal.execution_tolerance.angle},
            "controller_phase": self.controller.phase,
            "controller_result": self.controller.result,
            "replans": self.controller.replans,
            "face_switches": self.controller.face_switches,
            "plans_received": len(self.plans),
            "obstacles_moved": len(moved),
            "obstacles_moved_names": moved,
            "final_poses": {k: list(v) for k, v in self.last_poses.items()},
        }
        out.update(extra)
        return out
