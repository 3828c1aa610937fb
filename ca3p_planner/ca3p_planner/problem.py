"""Planning problem definition and planner options (OMPL-style: problem apart from algorithm).

A :class:`PlanningProblem` holds the scene, the target's start and goal poses ``(x, y, theta)``
in ``world`` (m, m, rad; the target's scene body frame) and the goal tolerance. :func:`make_problem`
checks a request and raises :class:`ca3p_msgs_py.errors.PlanningError` with a :class:`PlanCode`
and a message naming what is wrong. A start whose target is up to ``start_overlap_tolerance`` inside fixed
obstacles is not refused but resolved (:func:`resolve_start`): the problem starts at the nearest pose, by
translation, that penetrates no fixed obstacle, with the target touching it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from ca3p_msgs_py.errors import PlanCode, PlanningError
from ca3p_msgs_py.geometry import EPS, penetration_depth
from ca3p_msgs_py.scene import FIXED, Scene, Tolerance
from ca3p_msgs_py.scene_io import target_placement_problem
from ca3p_msgs_py.tabletop import Tabletop, active_tabletop
from ca3p_msgs_py.tolerances import START_OVERLAP

from .collision import pad_polygons, sat_penetration

#: Planner names accepted by :func:`ca3p_planner.planner.plan`.
PLANNERS = ("ca3p", "ca3p-s", "rrtc")

#: m: how far the target may overlap a *movable* obstacle at the start of a problem. A replan starts
#: where execution left off, often with the target touching an obstacle it pushed; measured poses
#: (perception's noise is about 0.5 mm) then show a little overlap. Deeper overlap, or any overlap
#: with a fixed obstacle, is an invalid start.
START_CONTACT_TOLERANCE = 0.003

#: m: the gap a resolved start leaves to the fixed obstacles it was pushed out of (touching, within round-off).
RESOLVED_GAP = 1e-6
#: Rounds of pushing out, one fixed obstacle after another (a target wedged between two blocks needs a few).
RESOLVE_ROUNDS = 20

#: Weights of the distance metric on ``(x, y, theta)``: m, m, m/rad (half the slider diagonal).
METRIC_WEIGHTS = np.array([1.0, 1.0, 0.0695])


@dataclass(frozen=True)
class PlannerOptions:
    """Stopping criteria and sampling settings shared by every planner.

    ``time_limit`` wall-clock seconds (counted from the planner's construction), ``max_nodes`` tree
    size cap, ``goal_bias`` probability of sampling the goal, ``seed`` of the planner's random
    generator (``None``: fresh entropy). ``goal_extend_steps``: how many greedy steps a goal-biased
    extension may take towards the goal. ``switch_penalty`` (m, CA3P and CA3P-s): a face switch must bring the
    nearest reachable point this much closer to the sample than staying on the node's face. The paper's metric
    makes switches free (0); the default 0.01 about halves the face switches of a plan (each costs the closed loop
    a lift, a move and an approach; docs/results.md#planner-benchmark-ca3p-bench).
    ``switch_in_contact`` (CA3P and CA3P-s): whether the pusher may switch faces while the target touches an
    obstacle. Quasi-statically nothing moves while the rod is off the target, so it may (default), wherever the
    rod fits at the new face; False is the authors' rule (docs/paper_notes.md#planner-settings).
    """

    time_limit: float = 50.0
    max_nodes: int = 1500
    goal_bias: float = 0.1
    seed: int | None = None
    goal_extend_steps: int = 60
    switch_penalty: float = 0.01
    switch_in_contact: bool = True
    #: m: a start at most this far (by translation) from a pose clear of the fixed obstacles is planned from
    #: that pose (:func:`resolve_start`); 0: any overlap with a fixed obstacle is an invalid start
    start_overlap_tolerance: float = START_OVERLAP

    def __post_init__(self):
        for name in ("time_limit", "goal_bias", "switch_penalty", "start_overlap_tolerance"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"PlannerOptions.{name} must be a finite number >= 0, got {v!r}")
        if self.goal_bias > 1:
            raise ValueError(f"PlannerOptions.goal_bias must be <= 1, got {self.goal_bias!r}")
        if not isinstance(self.switch_in_contact, bool):
            raise ValueError(f"PlannerOptions.switch_in_contact must be a bool, got {self.switch_in_contact!r}")
        if not isinstance(self.max_nodes, int) or self.max_nodes < 1:
            raise ValueError(f"PlannerOptions.max_nodes must be an integer >= 1, got {self.max_nodes!r}")


@dataclass(frozen=True)
class PlanningProblem:
    """Scene, start and goal of the target (world, m/rad) and the goal tolerance."""

    scene: Scene
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    tolerance: Tolerance = field(default=None)  # type: ignore[assignment]
    #: how the requested start was moved out of fixed obstacles (None: planned from it as asked)
    resolution: StartResolution | None = None
    #: ``(x_min, x_max, y_min, y_max)`` (m, world) a movable obstacle's footprint must stay in: the table of the
    #: active ``tabletop.yaml``, and the workspace where the scene keeps obstacles inside
    #: (:meth:`ca3p_msgs_py.tabletop.Tabletop.obstacle_bounds`; :func:`make_problem` fills it)
    obstacle_bounds: tuple[float, float, float, float] | None = None

    def goal_reached(self, pose) -> bool:
        """True when ``pose`` lies within the goal tolerance (angle wrapped)."""
        return self.tolerance.accepts(pose, self.goal)


@dataclass(frozen=True)
class StartResolution:
    """A start moved out of fixed obstacles: ``requested`` and ``resolved`` poses (world, m/rad; same heading) and
    the requested footprint's penetration depth (m) into each fixed obstacle it overlapped."""

    requested: tuple[float, float, float]
    resolved: tuple[float, float, float]
    depths: dict[str, float]

    @property
    def shift(self) -> float:
        """m the start was moved."""
        return float(math.hypot(self.resolved[0] - self.requested[0], self.resolved[1] - self.requested[1]))

    def describe(self) -> str:
        into = ", ".join(f"{name!r} by {d * 1e3:.1f} mm" for name, d in self.depths.items())
        return (f"the start {np.round(self.requested, 4).tolist()} overlapped the fixed obstacle(s) {into}: "
                f"planned from {np.round(self.resolved, 4).tolist()}, {self.shift * 1e3:.1f} mm away, in contact")


def resolve_start(scene: Scene, start, tolerance: float) -> tuple[tuple[float, float, float], dict[str, float]]:
    """The nearest pose, by translation, at which the target's footprint penetrates no fixed obstacle.

    ``start`` (x, y, theta) in world; returns ``(pose, depths)``: the pose (``start`` itself when it overlaps no
    fixed obstacle) and the start footprint's penetration depth (m) into each fixed obstacle it overlapped. The
    target is pushed out along the minimum-translation direction of each overlap in turn (separating-axis test)
    until it touches them all (:data:`RESOLVED_GAP`). Raises ``INVALID_START`` when that takes a translation of
    more than ``tolerance`` m, or does not settle (wedged).
    """
    start = tuple(float(v) for v in start)
    fixed = [b for b in scene.obstacles if b.kind == FIXED]
    if not fixed:
        return start, {}
    blocks = pad_polygons([b.polygon() for b in fixed])  # (M, K, 2)
    poly0 = scene.target.polygon(start)

    def depths_at(poly):  # depth (M,) of the footprint into each block, direction (M, 2) to move it out
        return sat_penetration(blocks, np.broadcast_to(poly, (len(fixed), *poly.shape)))

    d0, _ = depths_at(poly0)
    # every overlap the placement check refuses (polygons_overlap's margin), however small: one below the planner's
    # contact round-off (FIXED_OVERLAP) left unresolved would be an invalid_start on every replan
    over = {b.name: float(d) for b, d in zip(fixed, d0, strict=True) if d > EPS}
    if not over:
        return start, {}
    offset = np.zeros(2)
    for _ in range(RESOLVE_ROUNDS):
        depth, direction = depths_at(poly0 + offset)
        k = int(np.argmax(depth))
        if depth[k] <= 0.0:
            break
        offset = offset + (float(depth[k]) + RESOLVED_GAP) * direction[k]
    deepest = max(over, key=over.get)
    depth, _ = depths_at(poly0 + offset)
    shift = float(np.hypot(*offset))
    if depth.max() > 0.0 or shift > tolerance:
        how = (f"{shift * 1e3:.1f} mm from the nearest pose clear of it" if depth.max() <= 0.0
               else "wedged: no translation clears it")
        raise PlanningError(PlanCode.INVALID_START, f"start at {np.round(start, 4).tolist()} overlaps the fixed "
                            f"obstacle {deepest!r} by {over[deepest] * 1e3:.1f} mm ({how}; more than the "
                            f"start_overlap_tolerance of {tolerance * 1e3:.1f} mm)")
    return (start[0] + float(offset[0]), start[1] + float(offset[1]), start[2]), over


def _as_pose(value, what: str, code: PlanCode) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, float).reshape(-1)
    except (TypeError, ValueError):
        raise PlanningError(code, f"{what} {value!r} is not a numeric [x, y, theta]") from None
    if arr.shape != (3,):
        raise PlanningError(code, f"{what} must have 3 values [x, y, theta], got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise PlanningError(code, f"{what} {arr.tolist()} contains NaN or infinity")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def make_problem(scene: Scene, start=None, goal=None, tolerance: Tolerance | None = None,
                 start_overlap_tolerance: float = START_OVERLAP, tabletop: Tabletop | None = None) -> PlanningProblem:
    """Build and check a planning problem; ``start``/``goal`` default to the scene's target and goal poses.

    ``tabletop`` (default: the active file, :func:`~ca3p_msgs_py.tabletop.active_tabletop`) gives the table's
    extent, past which no step pushes a movable obstacle (the problem's ``obstacle_bounds``).

    A start up to ``start_overlap_tolerance`` m inside fixed obstacles is resolved to the nearest pose clear of
    them (:func:`resolve_start`; the problem's ``start`` is that pose, its ``resolution`` says how it moved).
    Raises :class:`PlanningError` with ``INVALID_START`` (start not finite, target footprint outside the
    workspace, deeper inside a fixed obstacle, or overlapping a movable one by more than
    :data:`START_CONTACT_TOLERANCE`: touching a movable obstacle is a valid start) or ``INVALID_GOAL`` (goal not
    finite, outside the workspace, or overlapping a fixed obstacle).
    """
    requested = _as_pose(scene.target.pose if start is None else start, "start", PlanCode.INVALID_START)
    goal = _as_pose(scene.goal.pose if goal is None else goal, "goal", PlanCode.INVALID_GOAL)
    start, depths = resolve_start(scene, requested, start_overlap_tolerance)
    resolution = StartResolution(requested, start, depths) if depths else None
    problem = target_placement_problem(scene, start, fixed_only=True)
    if problem:
        raise PlanningError(PlanCode.INVALID_START, f"start {problem}")
    poly = scene.target.polygon(start)
    for b in scene.obstacles:
        depth = penetration_depth(poly, b.polygon())
        if b.kind != FIXED and depth > START_CONTACT_TOLERANCE:
            raise PlanningError(PlanCode.INVALID_START, f"start at {np.round(start, 4).tolist()} overlaps the "
                                f"{b.kind} obstacle {b.name!r} by {depth * 1e3:.1f} mm (more than "
                                f"{START_CONTACT_TOLERANCE * 1e3:.0f} mm of contact)")
    problem = target_placement_problem(scene, goal, fixed_only=True)
    if problem:
        raise PlanningError(PlanCode.INVALID_GOAL, f"goal {problem}")
    tol = tolerance or scene.goal.tolerance
    if not (tol.position > 0 and tol.angle > 0):
        raise PlanningError(PlanCode.INVALID_GOAL, f"goal tolerance must be positive, got {tol}")
    # the planners work on the scene with the target at the start
    scene = scene.with_poses({scene.target.name: start}).with_goal_pose(goal)
    bounds = (tabletop or active_tabletop()).obstacle_bounds(scene)
    return PlanningProblem(scene=scene, start=start, goal=goal, tolerance=tol, resolution=resolution,
                           obstacle_bounds=bounds)
