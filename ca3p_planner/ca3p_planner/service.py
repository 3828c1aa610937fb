"""The planning service behind ``/plan``, without ROS: the planning scene, staleness, requests.

:class:`PlanningService` keeps the planning scene (geometry from the scene file, poses from the
scene-state topic; the file's poses stand in until the first message when allowed), judges
staleness per body (strict for the target, lenient for an obstacle that is merely hidden), turns
a request into a checked :class:`~ca3p_planner.problem.PlanningProblem`, and runs the planner in a
worker process so that the caller (the node's executor) stays responsive. One plan runs at a time:
a request that arrives while one runs is refused with ``PlanCode.BUSY`` (documented in
``docs/contract.md``), never dropped silently.

Times: ``now_s``/stamps are the node's clock (sim time under ``use_sim_time``); the planner's time
limit counts wall time.
"""

from __future__ import annotations

import math
import multiprocessing
import signal
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace

from ca3p_msgs_py.errors import PlanCode, PlanningError
from ca3p_msgs_py.scene import Scene, Tolerance

from .planner import PlanResult, plan
from .problem import PLANNERS, PlannerOptions, make_problem

SCENE_SOURCE_FILE = "file"  # poses from the scene file (no scene message yet)
SCENE_SOURCE_TOPIC = "topic"  # poses from the scene-state topic


@dataclass(frozen=True)
class ServiceSettings:
    """Settings of the service (the node's parameters)."""

    planner: str = "ca3p"
    time_limit_s: float = 50.0
    max_nodes: int = 1500
    seed: int | None = None  # None: a fresh seed per request
    position_tolerance: float = 0.0  # m; 0 = the scene's goal.tolerance.position
    angle_tolerance: float = 0.0  # rad; 0 = the scene's goal.tolerance.angle
    use_file_poses: bool = True  # the file's poses stand in until the first scene message
    target_stale_s: float = 1.0  # the target's last measurement may be at most this old
    obstacle_stale_s: float = 60.0  # an obstacle's (merely hidden) last measurement may be this old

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


def _worker_init() -> None:
    """The worker ignores SIGINT: Ctrl-C of the node's process group stops the node, which then
    shuts the worker down (no traceback, no orphan)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run(scene: Scene, planner: str, options: PlannerOptions, start, goal, tolerance) -> PlanResult:
    """Worker-process entry: check the problem and plan (PlanningError passes through)."""
    scene = replace(scene, goal=replace(scene.goal, tolerance=tolerance))
    return plan(scene, planner, options, start, goal)


def _new_pool() -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init)


class PlanningService:
    """The planning scene and the request logic of the planner node (no ROS)."""

    def __init__(self, template: Scene, settings: ServiceSettings):
        self.template = template
        self.settings = settings
        self._lock = threading.Lock()
        self._poses = dict(template.poses())
        self._stamps: dict[str, float] = {}
        self._source = SCENE_SOURCE_FILE
        self._busy = False
        self._requests = 0
        self._pool: ProcessPoolExecutor | None = None

    # -- the planning scene ---------------------------------------------------------------
    @property
    def scene_source(self) -> str:
        return self._source

    def update(self, poses: dict[str, tuple], stamps_s: dict[str, float]) -> None:
        """Take measured poses (world) and their stamps (s, node clock) of some bodies."""
        with self._lock:
            self._poses.update(poses)
            self._stamps.update(stamps_s)
            self._source = SCENE_SOURCE_TOPIC

    def planning_scene(self, now_s: float) -> Scene:
        """The current planning scene; ``PlanningError`` (NO_SCENE / STALE_SCENE) when unusable."""
        with self._lock:
            if self._source == SCENE_SOURCE_FILE:
                if not self.settings.use_file_poses:
                    raise PlanningError(PlanCode.NO_SCENE, "no scene state received yet and use_file_poses is false")
                return self.template
            target = self.template.target.name
            if target not in self._stamps:
                raise PlanningError(PlanCode.NO_SCENE, f"the target {target!r} has never been measured")
            age = now_s - self._stamps[target]
            if age > self.settings.target_stale_s:
                raise PlanningError(PlanCode.STALE_SCENE, f"the target's last measurement is {age:.2f} s old "
                                                          f"(target_stale_s = {self.settings.target_stale_s} s)")
            for b in self.template.obstacles:
                if b.name in self._stamps and now_s - self._stamps[b.name] > self.settings.obstacle_stale_s:
                    raise PlanningError(PlanCode.STALE_SCENE, f"obstacle {b.name!r} was last measured "
                                        f"{now_s - self._stamps[b.name]:.1f} s ago "
                                        f"(obstacle_stale_s = {self.settings.obstacle_stale_s} s)")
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

    def handle(self, request_id: int, start, goal, request_tolerance: float, now_s: float) -> PlanOutcome:
        """Serve one decoded request (``start`` None = the target's current pose). Blocks while planning."""
        with self._lock:
            if self._busy:
                return PlanOutcome(PlanCode.BUSY, "a plan is already being computed; this request is refused, "
                                   "call again when it has answered", request_id, goal)
            self._busy = True
        try:
            scene = self.planning_scene(now_s)
            start = scene.target.pose if start is None else start
            tol = self.tolerance(request_tolerance)
            make_problem(scene, start, goal, tol)  # fail fast, in this process, on invalid input
            s = self.settings
            options = PlannerOptions(time_limit=s.time_limit_s, max_nodes=s.max_nodes, seed=s.seed)
            result = self._submit(scene, s.planner, options, start, goal, tol)
            if result.plan is None:
                why = (f"no plan within the time limit of {s.time_limit_s} s" if result.code is PlanCode.TIMEOUT
                       else f"no plan within the node cap of {s.max_nodes} nodes")
                return PlanOutcome(result.code, why, request_id, goal, result, scene)
            message = f"plan with {len(result.plan.steps)} steps"
            return PlanOutcome(PlanCode.OK, message, request_id, goal, result, scene)
        except PlanningError as exc:
            return PlanOutcome(exc.code, exc.message, request_id, goal)
        finally:
            with self._lock:
                self._busy = False

    def _submit(self, *args) -> PlanResult:
        for attempt in range(2):
            if self._pool is None:
                self._pool = _new_pool()
            try:
                return self._pool.submit(_run, *args).result()
            except BrokenProcessPool:
                self._pool = None  # the worker died (killed?): start a fresh one once
                if attempt:
                    raise
        raise AssertionError("unreachable")

    def warm_up(self) -> None:
        """Start the worker process and import the planner there (so the first request is not slower)."""
        if self._pool is None:
            self._pool = _new_pool()
        self._pool.submit(math.sqrt, 1.0).result()

    def close(self) -> None:
        if self._pool is not None:
            processes = list(getattr(self._pool, "_processes", {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for proc in processes:  # a plan still running would keep the worker alive: end it
                proc.terminate()
            self._pool = None

    def with_settings(self, **changes) -> None:
        self.settings = replace(self.settings, **changes)
