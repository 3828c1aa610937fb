"""RRTc baseline (Zhou, Hou & Mason, "Pushing revisited"; docs/paper_notes.md#rrtc-baseline).

An RRT in ``(x, y, theta)`` whose edges are Dubins paths of the differentially flat output, pushed
with sticking contact at the midpoint of one face per edge, so the slider follows curves of bounded
curvature. An edge may start on another face than its parent's (a face switch at a tree vertex, where
the target touches nothing and the rod fits): with only the start face the start pose of the paper's
scene 4 cannot be left at all (a 19 mm gap ahead, a 0.138 m turning radius, the rod on the workspace
edge). Every step of an edge goes through the interaction model and the edge is rejected
on any contact with ANY obstacle (the baseline never pushes): the target must keep a gap of
``CONTACT_GAP`` to every obstacle, the rod must fit, and the workspace bounds hold. Nearest vertex by
Dubins length over its faces (vectorised over the tree); edges are cut at ``MAX_EDGE`` of arc length, except
towards a goal sample (goal bias as CA3P's): that edge follows the whole Dubins path to the goal or is dropped
(RRT's connect to the goal), tried from the ``GOAL_CANDIDATES`` nearest vertices that have not tried it before:
with the nearest vertex alone, the same vertex can fail every goal sample while the tree covers the goal region.
The node cap counts the RRT's vertices (edge ends), the time limit counts wall clock.
"""

from __future__ import annotations

import time

import numpy as np
from ca3p_msgs_py.mechanics import F_MAX, STEP_TIME, PushedBody

from .ca3p import SearchResult, StopReason, start_face
from .interaction import InteractionModel
from .pathcheck import PathChecker
from .problem import PlannerOptions, PlanningProblem
from .reachable import Push
from .steer import FlatSteer
from .tree import Tree

#: Longest edge (m of flat-output arc length).
MAX_EDGE = 0.10
#: Straight steps tried before the Dubins path of an edge (0 first, then a short straight push).
STRAIGHT_PREFIXES = (0, 1, 2, 4)
#: Steps a part-way edge must keep to become a vertex.
MIN_KEEP = 2
#: Gap the target keeps to every obstacle (m): the interaction model's contact distance.
CONTACT_GAP = 0.002
#: A goal sample tries the whole path to the goal from at most this many untried vertices, nearest first.
GOAL_CANDIDATES = 3


class RRTc:
    """One RRTc search on ``problem``. Build, then call :meth:`solve`."""

    def __init__(self, problem: PlanningProblem, options: PlannerOptions, t0: float | None = None):
        self.problem, self.options = problem, options
        self.t0 = time.perf_counter() if t0 is None else t0
        scene = problem.scene
        self.model = InteractionModel(scene, two_way=True, obstacle_bounds=problem.obstacle_bounds)
        self.body = PushedBody.target_of(scene)
        self.steer = FlatSteer(self.body)
        self.checker = PathChecker(scene, self.body)
        self.face = start_face(self.body)
        self.rng = np.random.default_rng(options.seed)
        self.obstacles = np.asarray(self.model.initial_obstacle_poses(), float).reshape(-1, 3)
        steps_per_edge = int(np.ceil(MAX_EDGE / (F_MAX * STEP_TIME))) + 8
        self.tree = Tree(options.max_nodes * steps_per_edge, len(self.obstacles), self.body.n_faces, 0)
        self.vertices: list[int] = []
        self.goal_tried: set[int] = set()  # vertices whose path to the goal failed
        self.goal = np.asarray(problem.goal, float)
        ws = scene.workspace_x, scene.workspace_y
        self.low = np.array([ws[0][0], ws[1][0], -np.pi])
        self.high = np.array([ws[0][1], ws[1][1], np.pi])
        self.counts = {"samples": 0, "rejected_edges": 0, "steps_simulated": 0}
        self._add(np.asarray(problem.start, float), 0.0, -1, np.zeros(3), self.face)
        self.vertices.append(0)

    def _add(self, pose, s, parent, inputs, face) -> int:
        ok = np.zeros(self.body.n_faces, dtype=bool)
        ok[face] = True
        return self.tree.add(pose, face, 0.0, s, parent, inputs, self.obstacles, False, ok,
                             np.zeros((self.body.n_faces, 0, 3)))

    def time_up(self) -> bool:
        return time.perf_counter() - self.t0 > self.options.time_limit

    def sample(self) -> tuple[np.ndarray, bool]:
        """A uniform pose in the workspace, or the goal with probability ``goal_bias``."""
        if self.rng.random() < self.options.goal_bias:
            return self.goal.copy(), True
        return self.rng.uniform(self.low, self.high), False

    def nearest(self, q, k: int = 1) -> list[int]:
        """The ``k`` vertices with the shortest Dubins paths (flat output, best face) to ``q``, nearest first."""
        idx = np.asarray(self.vertices)
        faces = np.arange(self.body.n_faces)
        lengths = self.steer.length(self.tree.pose[idx][:, None, :], faces[None, :], q).min(axis=1)
        order = np.argsort(lengths, kind="stable")[:k] if k > 1 else [int(np.argmin(lengths))]
        return [int(idx[i]) for i in order]

    def connect_goal(self) -> int | None:
        """Goal sample: the whole Dubins path to the goal from the nearest vertices not tried before (at most
        GOAL_CANDIDATES of them); the first one that arrives gives the goal vertex."""
        candidates = [v for v in self.nearest(self.goal, len(self.goal_tried) + GOAL_CANDIDATES)
                      if v not in self.goal_tried][:GOAL_CANDIDATES]
        for near in candidates:
            self.goal_tried.add(near)
            new = self.extend(near, self.goal, to_goal=True)
            if new is not None or self.time_up():
                return new
        return None

    def edge_faces(self, node: int, q) -> list[int]:
        """Faces an edge from ``node`` may push on, shortest Dubins path first (at most two)."""
        t = self.tree
        faces = np.arange(self.body.n_faces)
        lengths = self.steer.length(t.pose[node], faces, q)
        out = []
        for f in np.argsort(lengths):
            f = int(f)
            if f == t.face[node] or self.model.rod_fits(t.pose[node], self.obstacles, f, 0.0):
                out.append(f)
            if len(out) == 2:
                break
        return out

    def collision_free_step(self, node: int, push):
        """Simulate one step from ``node``; the outcome when it touches nothing, else None."""
        self.counts["steps_simulated"] += 1
        t = self.tree
        out = self.model.step(t.pose[node].copy(), self.obstacles.copy(), push.face, 0.0, push.f_n, push.f_t, 0.0,
                              STEP_TIME)
        if out.ok and not self.checker.sweep_ok(t.pose[node], out.target_pose, self.obstacles, self.obstacles,
                                                push.face, 0.0, 0.0):
            return None
        if not out.ok or out.target_contacted or int(out.n_contacts) > 0:
            return None
        if np.any(np.abs(np.asarray(out.obstacle_poses) - self.obstacles) > 1e-12):
            return None
        if self.model.target_touches_obstacle(out.target_pose, self.obstacles, gap=CONTACT_GAP):
            return None
        return out

    def edge_pushes(self, pose, face: int, q, straight: int) -> list:
        """Pushes of an edge on ``face``: ``straight`` full straight steps, then the shortest Dubins path to ``q``."""
        step = Push(face, 0.0, F_MAX, 0.0, 0.0)
        for _ in range(straight):
            pose, _ = self.body.rollout(pose, face, 0.0, F_MAX, 0.0, 0.0)
        pushes, _ = self.steer.plan_pushes(pose, face, q)
        return [step] * straight + pushes

    def clear_steps(self, pose, pushes) -> int:
        """How many leading steps of an edge pass a cheap geometric test of their free motion (step end and
        half step), before anything is simulated."""
        poses = []
        for push in pushes:
            half, _ = self.body.rollout(pose, push.face, 0.0, push.f_n, push.f_t, 0.0, STEP_TIME / 2, 3)
            pose, _ = self.body.rollout(pose, push.face, 0.0, push.f_n, push.f_t, 0.0)
            poses += [half, pose]
        if not poses:
            return 0
        ok = self.checker.clear_mask(np.array(poses), pushes[0].face, self.obstacles, gap=CONTACT_GAP)
        ok = ok.reshape(-1, 2).all(axis=1)
        return len(ok) if ok.all() else int(np.argmin(ok))

    def extend(self, near: int, q, to_goal: bool) -> int | None:
        """Follow the Dubins path from ``near`` towards ``q`` (cut at MAX_EDGE unless ``to_goal``).

        When the path's first steps fail (a turn right away swings the target into an obstacle or the rod
        out of the workspace, e.g. at the start), the edge is tried again with a short straight push first,
        then on the next face. A random edge that fails part-way keeps its collision-free part (at least
        ``MIN_KEEP`` steps): RRT's extend; an edge to the goal must arrive.
        """
        budget = np.inf if to_goal else MAX_EDGE
        for face in self.edge_faces(near, q):
            for straight in STRAIGHT_PREFIXES:
                pushes = self.edge_pushes(self.tree.pose[near], face, q, straight)
                if not to_goal:
                    n_steps = int(np.searchsorted(np.cumsum([p.f_n * STEP_TIME for p in pushes]), budget - 1e-9)) + 1
                    pushes = pushes[:n_steps]
                n_clear = self.clear_steps(self.tree.pose[near], pushes)
                complete = n_clear == len(pushes)
                if not complete and (to_goal or n_clear < MIN_KEEP):
                    self.counts["rejected_edges"] += 1
                    continue
                node, first = near, self.tree.n
                for push in pushes[:n_clear]:
                    if self.tree.full:
                        break
                    out = self.collision_free_step(node, push)
                    if out is None:
                        complete = False
                        break
                    node = self._add(np.asarray(out.target_pose, float), float(out.contact_offset), node,
                                     np.array([push.f_n, push.f_t, 0.0]), face)
                if node != near and (complete or self.tree.n - first >= MIN_KEEP) and not (to_goal and not complete):
                    self.vertices.append(node)
                    return node
                self.tree.n = first  # drop the failed edge's steps
                self.counts["rejected_edges"] += 1
        return None

    def solve(self) -> SearchResult:
        """Grow the RRT until a vertex lies in the goal tolerance, the vertex cap or the time limit; a goal
        sample tries the whole path to the goal."""
        reason = StopReason.MAX_NODES
        while len(self.vertices) < self.options.max_nodes and not self.tree.full:
            if self.time_up():
                reason = StopReason.TIME_LIMIT
                break
            q, is_goal = self.sample()
            self.counts["samples"] += 1
            new = self.connect_goal() if is_goal else self.extend(self.nearest(q)[0], q, to_goal=False)
            if new is not None and self.problem.goal_reached(self.tree.pose[new]):
                return self._result(new, StopReason.GOAL)
        return self._result(None, reason)

    def _result(self, goal_node: int | None, reason: StopReason) -> SearchResult:
        stats = {"nodes": len(self.vertices), "steps": int(self.tree.n),
                 "planning_time_s": time.perf_counter() - self.t0, **self.counts}
        return SearchResult(goal_node, reason, stats)
