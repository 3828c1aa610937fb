"""The planning service behind ``/plan``, without ROS: the planning scene, staleness, requests.

:class:`PlanningService` keeps the planning scene (geometry from the scene file, poses from the
scene-state topic; the file's poses stand in until the first message when allowed), judges
staleness per body (strict for the target, lenient for an obstacle that is merely hidden), turns
a request into a checked :class:`~ca3p_planner.problem.PlanningProblem`, and runs the planner in a
worker process so that the caller (the node's executor) stays responsive. One plan runs at a time:
a request that arrives while one runs is refused with ``PlanCode.BUSY`` (documented in
``docs/contract.md``), never dropped silently; :meth:`~PlanningService.reserve` takes the one slot ahead of a
request (the action refuses a goal at once when it cannot). A worker that dies is restarted once for the same
request; when the new one dies too the request is answered ``PlanCode.WORKER_DIED``.
:meth:`~PlanningService.cancel` stops the running search by ending the worker process (the request answers
``PlanCode.CANCELLED``); the next request starts a fresh, warmed worker. No flag reaches into the search, so
the planner's code stays as it is and a search stuck anywhere (a kernel, an LCP) stops all the same.

Times: ``now_s``/stamps are the node's clock (sim time under ``use_sim_time``); the planner's time
limit counts wall time.
"""

from __future__ import annotations

import gc
import threading
from dataclasses import dataclass, replace
from multiprocessing import resource_tracker
from multiprocessing import util as mp_util

import numpy as np
from ca3p_msgs_py.errors import PlanCode, PlanningError
from ca3p_msgs_py.mechanics import ROD_RADIUS
from ca3p_msgs_py.scene import Scene, Tolerance
from ca3p_msgs_py.stamps import time_base_hint

from .ca3p import StopReason
from .planner import PlanResult, plan
from .problem import PLANNERS, PlannerOptions, make_problem
from .worker import Worker, WorkerDied

SCENE_SOURCE_FILE = "file"  # poses from the scene file (no scene message yet)
SCENE_SOURCE_TOPIC = "topic"  # poses from the scene-state topic


@dataclass(frozen=True)
class ServiceSettings:
    """Settings of the service (the node's parameters)."""

    planner: str = "ca3p"
    time_limit_s: float = 50.0
    max_nodes: int = 1500
    #: None: a fresh seed per request; else request k (1, 2, ...) plans with ``seed + k - 1``: a run is
    #: reproducible, and a request retried after a failure (same start) is not doomed to the same search
    seed: int | None = None
    switch_penalty: float = PlannerOptions.switch_penalty  # m; CA3P's face-switch penalty (PlannerOptions)
    switch_in_contact: bool = PlannerOptions.switch_in_contact  # face switches while the target touches an obstacle
    position_tolerance: float = 0.0  # m; 0 = the scene's goal.tolerance.position
    angle_tolerance: float = 0.0  # rad; 0 = the scene's goal.tolerance.angle
    use_file_poses: bool = True  # the file's poses stand in until the first scene message
    target_stale_s: float = 1.0  # the target's last measurement may be at most this old
    obstacle_stale_s: float = 60.0  # an obstacle's (merely hidden) last measurement may be this old
    #: m: a start whose target footprint sticks out of the workspace by at most this much (a tracking error
    #: near the edge carried it there) is planned in a workspace grown just enough to hold it and the rod
    #: behind it (:func:`grown_workspace`); 0: refused, and no growth
    start_workspace_tolerance: float = 0.05
    #: m: a start whose target is at most this far (by translation) inside fixed obstacles is planned from the
    #: nearest pose clear of them, touching them (perception's noise, or a target really pressed against a block);
    #: deeper is an invalid start (:func:`~ca3p_planner.problem.resolve_start`)
    start_overlap_tolerance: float = PlannerOptions.start_overlap_tolerance

    def __post_init__(self):
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {', '.join(PLANNERS)}, got {self.planner!r}")


@dataclass
class PlanOutcome:
    """What one request produced: the result (None when refused before planning) and why."""

    code: PlanCode
    message: str
    request_id: int
    goal: tuple | None
    result: PlanResult | None = None
    scene: Scene | None = None  # the planning scene used


def request_seed(seed: int | None, request_id: int) -> int | None:
    """The planner seed of request ``request_id`` (1, 2, ...): ``seed + request_id - 1`` (None stays None)."""
    return None if seed is None else int(seed) + max(0, int(request_id) - 1)


def grown_workspace(scene: Scene, start, tolerance: float) -> Scene:
    """``scene`` with its workspace grown, side by side, to hold the target's footprint at ``start`` and the rod
    behind it (footprint + rod diameter + 1 mm), when that footprint leaves the workspace by no more than
    ``tolerance`` m; otherwise ``scene`` unchanged (and the problem check refuses a start farther out).

    A tracking error near an edge (the paper scenes' goal is 15 mm from one) leaves the target where the rod no
    longer fits behind it: the only push back inside needs the rod beyond the edge, and a search in the strict
    workspace has nothing to extend until its time limit. The goal and the rest of the plan may use the band."""
    try:
        poly = scene.target.polygon(np.asarray(start, float).reshape(3))
    except (TypeError, ValueError):
        return scene
    if not np.all(np.isfinite(poly)) or tolerance <= 0:
        return scene
    (xl, xh), (yl, yh) = scene.workspace_x, scene.workspace_y
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    out = max(xl - lo[0], yl - lo[1], hi[0] - xh, hi[1] - yh)
    if out > tolerance:
        return scene
    need_lo, need_hi = lo - 2.0 * ROD_RADIUS, hi + 2.0 * ROD_RADIUS  # where the rod behind each side reaches
    m, eps = 0.001, 1e-4  # a grown side gets 1 mm more; a rod that fits within 0.1 mm grows nothing

    def side(edge: float, need: float, sign: float) -> float:  # sign -1: a lower edge, +1: an upper one
        return edge if sign * (need - edge) <= eps else float(need) + sign * m
    grown_x = (side(xl, need_lo[0], -1.0), side(xh, need_hi[0], 1.0))
    grown_y = (side(yl, need_lo[1], -1.0), side(yh, need_hi[1], 1.0))
    if grown_x == (xl, xh) and grown_y == (yl, yh):
        return scene
    return replace(scene, workspace_x=grown_x, workspace_y=grown_y)


def _run(scene: Scene, planner: str, options: PlannerOptions, start, goal, tolerance) -> PlanResult:
    """Worker-process entry: check the problem and plan (PlanningError passes through)."""
    scene = replace(scene, goal=replace(scene.goal, tolerance=tolerance))
    return plan(scene, planner, options, start, goal)


def _warm_up_kernels() -> str:
    """Worker-process entry: import the planner and compile or load its kernels (ca3p_planner.jit)."""
    from . import jit, planner  # noqa: F401 - the import is part of the warm-up

    return jit.warm_up().summary()


def _warm_worker() -> tuple[Worker, str]:
    """A fresh worker with the planner's kernels warm, and what the warm-up took."""
    worker = Worker()
    return worker, worker.call(_warm_up_kernels)


class PlanningService:
    """The planning scene and the request logic of the planner node (no ROS)."""

    def __init__(self, template: Scene, settings: ServiceSettings):
        self.template = template
        self.settings = settings
        self._lock = threading.Lock()
        self._poses = dict(template.poses())
        self._stamps: dict[str, float] = {}
        self._refused: dict[str, str] = {}  # body name -> why its latest marker was refused (until one is taken)
        self._source = SCENE_SOURCE_FILE
        self._busy = False
        self._reserved = False  # the slot is taken by reserve() for the next handle(reserved=True)
        self._cancel = False  # cancel() was called for the request in the slot
        self._cancellable = False  # the slot's request came through reserve() (an action goal; /plan has no cancel)
        self._requests = 0
        self._worker: Worker | None = None
        self._closed = False

    # -- the planning scene ---------------------------------------------------------------
    @property
    def scene_source(self) -> str:
        return self._source

    def update(self, poses: dict[str, tuple], stamps_s: dict[str, float], refused: dict[str, str] | None = None
               ) -> None:
        """Take measured poses (world) and their stamps (s, node clock) of some bodies, and the reasons why other
        bodies' markers were refused (kept, and named when such a body is found stale or never measured)."""
        with self._lock:
            self._poses.update(poses)
            self._stamps.update(stamps_s)
            for name in poses:
                self._refused.pop(name, None)
            self._refused.update(refused or {})
            self._source = SCENE_SOURCE_TOPIC

    def _refusal(self, name: str) -> str:
        why = self._refused.get(name)
        return f"; its latest marker was refused: {why}" if why else ""

    def planning_scene(self, now_s: float) -> Scene:
        """The current planning scene; ``PlanningError`` (NO_SCENE / STALE_SCENE) when unusable."""
        with self._lock:
            if self._source == SCENE_SOURCE_FILE:
                if not self.settings.use_file_poses:
                    raise PlanningError(PlanCode.NO_SCENE, "no scene state received yet and use_file_poses is false")
                return self.template
            target = self.template.target.name
            if target not in self._stamps:
                raise PlanningError(PlanCode.NO_SCENE, f"the target {target!r} has never been measured"
                                                       f"{self._refusal(target)}")
            age = now_s - self._stamps[target]
            if age > self.settings.target_stale_s:
                raise PlanningError(PlanCode.STALE_SCENE, f"the target's last measurement is {age:.2f} s old "
                                                          f"(target_stale_s = {self.settings.target_stale_s} s)"
                                                          f"{time_base_hint(self._stamps[target], now_s)}"
                                                          f"{self._refusal(target)}")
            for b in self.template.obstacles:
                if b.name in self._stamps and now_s - self._stamps[b.name] > self.settings.obstacle_stale_s:
                    raise PlanningError(PlanCode.STALE_SCENE, f"obstacle {b.name!r} was last measured "
                                        f"{now_s - self._stamps[b.name]:.1f} s ago "
                                        f"(obstacle_stale_s = {self.settings.obstacle_stale_s} s)"
                                        f"{time_base_hint(self._stamps[b.name], now_s)}"
                                        f"{self._refusal(b.name)}")
            return self.template.with_poses(self._poses)

    # -- requests ---------------------------------------------------------------------------
    def next_request_id(self) -> int:
        with self._lock:
            self._requests += 1
            return self._requests

    def tolerance(self, request_tolerance: float) -> Tolerance:
        scene_tol = self.template.goal.tolerance
        pos = request_tolerance or self.settings.position_tolerance or scene_tol.position
        ang = self.settings.angle_tolerance or scene_tol.angle
        return Tolerance(float(pos), float(ang))

    @property
    def busy(self) -> bool:
        """A request holds the one planning slot (running, or reserved for the next one)."""
        return self._busy

    def reserve(self) -> bool:
        """Take the planning slot for the next :meth:`handle` with ``reserved=True`` (False: busy)."""
        with self._lock:
            if self._busy:
                return False
            self._busy = self._reserved = self._cancellable = True
            self._cancel = False
            return True

    def release(self) -> None:
        """Give a reserved slot back unused (the request was refused before it reached :meth:`handle`)."""
        with self._lock:
            if self._reserved:
                self._busy = self._reserved = self._cancel = self._cancellable = False

    def cancel(self) -> bool:
        """Stop the request in the slot: its search ends with the worker process, and :meth:`handle` answers
        ``CANCELLED``. False when no request that came through :meth:`reserve` holds the slot."""
        with self._lock:
            if not (self._busy and self._cancellable):
                return False
            self._cancel = True
            worker, self._worker = self._worker, None
        if worker is not None:
            worker.close()
        return True

    def _check_cancel(self) -> None:
        if self._cancel:
            raise PlanningError(PlanCode.CANCELLED, "cancelled by the caller: the search was stopped")

    def handle(self, request_id: int, start, goal, request_tolerance: float, now_s: float,
               planner: str | None = None, reserved: bool = False) -> PlanOutcome:
        """Serve one decoded request (``start`` None = the target's current pose; ``planner`` None = the
        settings'; ``reserved``: the slot was taken with :meth:`reserve`). Blocks while planning."""
        with self._lock:
            if self._busy and not (reserved and self._reserved):
                return PlanOutcome(PlanCode.BUSY, "a plan is already being computed; this request is refused, "
                                   "call again when it has answered", request_id, goal)
            self._cancellable = reserved
            self._busy, self._reserved = True, False
        try:
            self._check_cancel()
            planner = self.settings.planner if planner is None else planner
            if planner not in PLANNERS:
                raise PlanningError(PlanCode.INVALID_PLANNER, f"planner {planner!r} is not one of "
                                                              f"{', '.join(PLANNERS)}")
            scene = self.planning_scene(now_s)
            start = scene.target.pose if start is None else start
            grown = grown_workspace(scene, start, self.settings.start_workspace_tolerance)
            note = "" if grown is scene else (f" (the start sticks out of the workspace: planned in x "
                                              f"{np.round(grown.workspace_x, 4).tolist()}, y "
                                              f"{np.round(grown.workspace_y, 4).tolist()})")
            scene = grown
            tol = self.tolerance(request_tolerance)
            s = self.settings
            # fail fast, in this process, on invalid input
            problem = make_problem(scene, start, goal, tol, start_overlap_tolerance=s.start_overlap_tolerance)
            if problem.resolution is not None:
                note += f" ({problem.resolution.describe()})"
            options = PlannerOptions(time_limit=s.time_limit_s, max_nodes=s.max_nodes, switch_penalty=s.switch_penalty,
                                     switch_in_contact=s.switch_in_contact, seed=request_seed(s.seed, request_id),
                                     start_overlap_tolerance=s.start_overlap_tolerance)
            result = self._submit(scene, planner, options, start, goal, tol)
            if result.plan is None:
                if result.code is PlanCode.TIMEOUT:
                    why = f"no plan within the time limit of {s.time_limit_s} s"
                elif result.stats.get("stop_reason") == StopReason.EXHAUSTED:
                    why = (f"no plan: the search tree cannot grow from the start (every push from its "
                           f"{result.stats.get('nodes')} nodes rejected)")
                else:
                    why = f"no plan within the node cap of {s.max_nodes} nodes"
                return PlanOutcome(result.code, why, request_id, goal, result, scene)
            message = f"plan with {len(result.plan.steps)} steps{note}"
            return PlanOutcome(PlanCode.OK, message, request_id, goal, result, scene)
        except PlanningError as exc:
            return PlanOutcome(exc.code, exc.message, request_id, goal)
        except WorkerDied as exc:  # it died, and so did the fresh one started for this request
            return PlanOutcome(PlanCode.WORKER_DIED, f"the planning worker died twice: {exc}", request_id, goal)
        except RuntimeError as exc:  # the node shuts down (the service is closed)
            return PlanOutcome(PlanCode.BUSY, f"the planning worker is not available: {exc}", request_id, goal)
        finally:
            with self._lock:
                self._busy = self._cancel = self._cancellable = False

    def _submit(self, *args) -> PlanResult:
        for attempt in range(2):
            if self._closed:
                raise RuntimeError("the planning service is closed")
            try:
                if self._worker is None:
                    self._worker, _ = _warm_worker()
                worker = self._worker
                self._check_cancel()
                return worker.call(_run, *args)
            except WorkerDied:
                self._worker = None  # the worker died (killed? cancelled?): start a fresh one once
                self._check_cancel()
                if attempt:
                    raise
        raise AssertionError("unreachable")

    def warm_up(self) -> str:
        """Start the worker process and warm the compiled kernels there (so the first request is not slower);
        the warm-up's summary, for the node's log."""
        if self._worker is None:
            self._worker, summary = _warm_worker()
            return summary
        return "kernels already warm"

    def close(self) -> None:
        """End the worker (a plan still running with it: its request answers ``busy``); no new one starts."""
        self._closed = True
        worker, self._worker = self._worker, None
        if worker is not None:
            worker.close()

    @staticmethod
    def stop_resource_tracker() -> None:
        """At process exit: stop and reap the spawn context's resource tracker (a child of this process, started
        with the worker; the worker registers nothing with it), which would otherwise outlive the node as a zombie
        in its process group."""
        gc.collect()
        mp_util._run_finalizers(0)
        stop = getattr(resource_tracker._resource_tracker, "_stop", None)
        if stop is not None:
            stop()

    def with_settings(self, **changes) -> None:
        self.settings = replace(self.settings, **changes)
