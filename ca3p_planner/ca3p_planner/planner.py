"""Planner front end: ``plan(scene, planner, options)`` -> :class:`PlanResult` with a ``Plan``.

``planner`` is ``'ca3p'`` (two-way object interaction model), ``'ca3p-s'`` (one-way model: the target
follows its free motion, only obstacles respond) or ``'rrtc'`` (Dubins-path RRT that never pushes).
Bad input raises :class:`ca3p_msgs_py.errors.PlanningError` with a :class:`PlanCode`; a search that
ends without a plan returns ``PlanResult(plan=None, code=TIMEOUT or NO_PATH)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from ca3p_msgs_py.errors import PlanCode
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.mechanics import STEP_TIME, PushedBody
from ca3p_msgs_py.plan import Plan, PlanStep
from ca3p_msgs_py.scene import MOVABLE, Scene

from .ca3p import CA3P, SearchResult, StopReason
from .problem import PLANNERS, PlannerOptions, PlanningProblem, make_problem
from .rrtc import RRTc
from .tree import Tree

#: An obstacle counts as moved when it is displaced by more than this (m).
MOVED_THRESHOLD = 0.001


@dataclass
class PlanResult:
    """A plan (None on failure), the outcome code and the search statistics."""

    plan: Plan | None
    code: PlanCode
    stats: dict = field(default_factory=dict)
    tree: Tree | None = None  #: the search tree, when :func:`plan` was asked to keep it (``keep_tree``)

    @property
    def ok(self) -> bool:
        return self.plan is not None


def make_search(problem: PlanningProblem, planner: str, options: PlannerOptions, t0: float | None = None):
    """The search object of ``planner`` for ``problem`` (CA3P, CA3P-s or RRTc)."""
    if planner == "ca3p":
        return CA3P(problem, options, two_way=True, t0=t0)
    if planner == "ca3p-s":
        return CA3P(problem, options, two_way=False, t0=t0)
    if planner == "rrtc":
        return RRTc(problem, options, t0=t0)
    raise ValueError(f"unknown planner {planner!r}; choose one of {', '.join(PLANNERS)}")


def plan(scene: Scene, planner: str = "ca3p", options: PlannerOptions | None = None, start=None, goal=None,
         t0: float | None = None, keep_tree: bool = False) -> PlanResult:
    """Plan the retrieval of ``scene``'s target from ``start`` (default: its pose) to ``goal`` (default: the scene's).

    A start a little inside fixed obstacles (``options.start_overlap_tolerance``) is planned from the nearest pose
    clear of them: the plan's first step is that pose, and ``stats["start_shift_m"]`` says how far it moved.

    ``t0`` (``time.perf_counter()`` value) starts the time limit's clock; default now. ``keep_tree``: the result
    holds the search tree (to draw it: :func:`ca3p_planner.plan_plot.save_tree_png`), with or without a plan.
    """
    t0 = time.perf_counter() if t0 is None else t0
    options = options or PlannerOptions()
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose one of {', '.join(PLANNERS)}")
    problem = make_problem(scene, start, goal, start_overlap_tolerance=options.start_overlap_tolerance)
    search = make_search(problem, planner, options, t0=t0)
    result: SearchResult = search.solve()
    stats = dict(result.stats)
    stats["planning_time_s"] = time.perf_counter() - t0
    stats["stop_reason"] = result.reason
    if result.goal_node is None:
        code = PlanCode.TIMEOUT if result.reason is StopReason.TIME_LIMIT else PlanCode.NO_PATH
        return PlanResult(None, code, stats, search.tree if keep_tree else None)
    the_plan = extract_path(problem, search.tree, result.goal_node, search.body, search.model.obstacle_names,
                            planner, options.seed)
    stats.update(plan_stats(the_plan, problem))
    stats["start_shift_m"] = problem.resolution.shift if problem.resolution else 0.0
    stats["planning_time_s"] = time.perf_counter() - t0
    the_plan.stats = {k: v for k, v in stats.items() if not isinstance(v, dict)}
    the_plan.stats["rejections"] = stats.get("rejections", {})
    return PlanResult(the_plan, PlanCode.OK, the_plan.stats, search.tree if keep_tree else None)


def extract_path(problem: PlanningProblem, tree: Tree, goal_node: int, body: PushedBody, obstacle_names,
                 planner: str, seed) -> Plan:
    """ExtractPath: the tree path from the root to ``goal_node`` as a :class:`Plan`.

    Step k holds node k's pose and planning scene and the input of the edge to node k+1 (face, contact
    offset at its start, rod axis at its start, forces, slide rate); the last step holds zero inputs.
    Only movable obstacles are recorded, keyed by name.
    """
    scene = problem.scene
    movable = {b.name for b in scene.obstacles if b.kind == MOVABLE}
    keep = [(j, name) for j, name in enumerate(obstacle_names) if name in movable]
    nodes = tree.path_to(goal_node)
    steps: list[PlanStep] = []
    for k, node in enumerate(nodes):
        pose = tree.pose[node]
        obstacles = {name: tuple(float(v) for v in tree.obstacles[node, j]) for j, name in keep}
        if k + 1 < len(nodes):
            child = nodes[k + 1]
            face, offset = int(tree.face[child]), float(tree.s_start[child])
            f_n, f_t, rate = (float(v) for v in tree.inputs[child])
            switch = face != int(tree.face[node])
        else:
            face, offset = int(tree.face[node]), float(tree.s[node])
            f_n = f_t = rate = 0.0
            switch = False
        rod = body.rod_position(pose, face, offset)
        steps.append(PlanStep(t=float(k * STEP_TIME), pose=tuple(float(v) for v in pose), face=face,
                              contact_offset=offset, rod=(float(rod[0]), float(rod[1])), f_n=f_n, f_t=f_t,
                              slide_rate=rate, obstacles=obstacles, face_switch=bool(switch)))
    return Plan(scene=scene.name, planner=planner, steps=steps, step_time=STEP_TIME, plan_id=time.time_ns(),
                seed=seed)


def plan_stats(the_plan: Plan, problem: PlanningProblem) -> dict:
    """Path length, face switches, obstacle displacement and final error of a plan."""
    first, last = the_plan.steps[0], the_plan.steps[-1]
    displacement = {}
    for name, p0 in first.obstacles.items():
        d = [float(np.hypot(s.obstacles[name][0] - p0[0], s.obstacles[name][1] - p0[1])) for s in the_plan.steps]
        displacement[name] = max(d)
    goal = problem.goal
    return {
        "path_length_m": float(the_plan.path_length),
        "face_switches": int(the_plan.face_switches),
        "obstacles_moved": int(sum(d > MOVED_THRESHOLD for d in displacement.values())),
        "max_obstacle_displacement_m": float(max(displacement.values(), default=0.0)),
        "final_position_error_m": float(np.hypot(last.pose[0] - goal[0], last.pose[1] - goal[1])),
        "final_angle_error_rad": float(abs(wrap_angle(last.pose[2] - goal[2]))),
        "steps": len(the_plan.steps),
    }
