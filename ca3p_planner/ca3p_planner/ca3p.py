"""CA3P: the contact-aware planar push planner (paper Algorithm 1), and CA3P-s (one-way model).

The loop, with the names of Algorithm 1::

    while nodes < n_max and time left:                      # line 1
        x_new = sample()                                    # line 3 (goal with probability goal_bias)
        near = nearest_reachable(x_new)                     # line 4: nearest point of all reachable sets
        x_gen = generating_state(near)                      # line 5: the node whose set holds it
        u = connect(x_gen, near, x_new)                     # line 6: the input reaching it
        outcome = simulate_contacts(x_gen, u)               # lines 7-8: GetEnviron + Simulate
        if outcome.ok:
            x_term = extend(x_gen, u, outcome)              # lines 9-11: add node, edge, planning scene
            if goal_reached(x_term) or connect_goal(x_term):  # lines 12-13
                return extract_path(...)

A goal sample (probability ``goal_bias``) runs :meth:`CA3P.goal_directed_extension` instead: from the
untried node with the least (weighted path so far + Dubins length to the goal), sticking pushes follow the flat
output's Dubins path to the goal (:mod:`ca3p_planner.steer`); every step goes through the interaction
model like any other edge (obstacles are pushed, fixed-obstacle contact rejects the step), and every
step becomes a tree node. The last edge to the goal is checked like every other edge.

Poses are the target's scene body-frame poses ``(x, y, theta)`` in ``world`` (m, rad).
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field, replace

import numpy as np
from ca3p_msgs_py.mechanics import STEP_TIME, PushedBody

from .interaction import InteractionModel
from .pathcheck import PathChecker
from .problem import PlannerOptions, PlanningProblem
from .reachable import MIN_ALPHA, NearestPoint, Push, ReachableSets, wrapped_diff
from .steer import FlatSteer
from .tree import Tree

#: A face is steered from its midpoint only: contact offsets below this count as the midpoint (m). The steering's
#: pushes then start at the node's own offset: a plan's contact offset never jumps.
MIDPOINT_TOL = 1e-6
#: The contact offset after a step must match ``s0 + slide_rate tau`` this closely (m).
OFFSET_TOL = 1e-7
#: The goal-directed extension replans its Dubins path when the target strays this far from it (m, rad).
REPLAN_POSITION, REPLAN_ANGLE = 0.002, 0.02
#: m: a replanned Dubins path may be this much longer than what was left of the old one; a push that set the
#: target back further leaves the rest to the search.
REPLAN_SLACK = 0.02
#: m: only a node this close to the goal tries to reach the goal tolerance in one step (a full step moves the
#: target by at most F_MAX * STEP_TIME = 15 mm).
GOAL_CONNECT_RADIUS = 0.02
#: Extra score (m) of a goal-directed extension that starts with a face switch.
SWITCH_COST = 0.05
#: Goal-directed extensions start from the node with the least ``COST_WEIGHT * path so far + Dubins length``.
COST_WEIGHT = 0.3
#: Force directions (fractions of mu') a goal-directed push in contact falls back to, nearest first.
FALLBACK_RATIOS = np.array([0.0, -0.5, 0.5, -1.0, 1.0])
FALLBACK_TRIES = 3
#: Goal samples look at this many best-scoring candidates for a path clear of fixed obstacles.
GOAL_CANDIDATES = 12
#: A face switch needs room for the rod this far (m) out from the new face's midpoint too: the controller lowers
#: the rod 4 mm short of the contact and closes in from there.
SWITCH_APPROACH = 0.005
#: Gap (m) a path must keep from every obstacle to be followed from a new node without a goal sample.
CLEAR_GAP = 0.003
#: Nodes this close (m, rad) to a goal-extension start are not tried again on the same face.
TRIED_RADIUS, TRIED_ANGLE = 0.015, 0.15
#: Probability of a sample drawn around the goal (normal, standard deviations NEAR_GOAL_SIGMA in m, m, rad).
#: The goal tolerance is small (5 mm, 0.05 rad in the paper's scenes): a node that ends a few mm or degrees off,
#: often against a pushed obstacle where it may not switch faces, needs short pushes from its neighbourhood.
NEAR_GOAL_BIAS = 0.2
NEAR_GOAL_SIGMA = np.array([0.01, 0.01, 0.1])


class StopReason(enum.StrEnum):
    """Why a search stopped (``stats["stop_reason"]`` of a plan result; its value in JSON)."""

    GOAL = "goal"  # the goal node was reached
    MAX_NODES = "max_nodes"  # the tree reached the node cap
    TIME_LIMIT = "time_limit"  # the wall-clock limit passed
    EXHAUSTED = "exhausted"  # the tree cannot grow: every ray rejected, every goal-directed extension tried


@dataclass
class SearchResult:
    """Outcome of a search: the goal node (None on failure), why it stopped, statistics."""

    goal_node: int | None
    reason: StopReason
    stats: dict = field(default_factory=dict)


def start_face(body: PushedBody) -> int:
    """The face the pusher starts on: the one whose inward normal is body +x (the back face of a box)."""
    return int(np.argmax([f.normal_in[0] for f in body.faces]))


class CA3P:
    """One CA3P search on ``problem``; ``two_way=False`` gives CA3P-s. Build, then call :meth:`solve`."""

    def __init__(self, problem: PlanningProblem, options: PlannerOptions, two_way: bool = True,
                 t0: float | None = None):
        self.problem, self.options = problem, options
        self.t0 = time.perf_counter() if t0 is None else t0
        scene = problem.scene
        self.model = InteractionModel(scene, two_way=two_way, obstacle_bounds=problem.obstacle_bounds)
        self.body = PushedBody.target_of(scene)
        self.reach = ReachableSets(self.body)
        self.steer = FlatSteer(self.body)
        self.checker = PathChecker(scene, self.body)
        self.rng = np.random.default_rng(options.seed)
        obstacles = np.asarray(self.model.initial_obstacle_poses(), float).reshape(-1, 3)
        self.tree = Tree(options.max_nodes, len(obstacles), self.body.n_faces, self.reach.n_samples)
        self.cost = np.zeros(options.max_nodes)  # slider path length from the root (m)
        self.goal_tried = np.zeros((options.max_nodes, self.body.n_faces), dtype=bool)
        self.goal = np.asarray(problem.goal, float)
        self.goal_length = np.zeros((options.max_nodes, self.body.n_faces))  # see _goal_lengths
        self._goal_lengths_known = 0
        self.counts = {"samples": 0, "rejected": 0, "goal_extensions": 0, "steps_simulated": 0,
                       "known_steps": 0}
        self.rejections: dict[str, int] = {}
        self.start_face = start_face(self.body)
        self._add_node(np.asarray(problem.start, float), self.start_face, 0.0, 0.0, -1,
                       np.zeros(3), obstacles)
        ws = scene.workspace_x, scene.workspace_y
        self.sample_low = np.array([ws[0][0], ws[1][0], -np.pi])
        self.sample_high = np.array([ws[0][1], ws[1][1], np.pi])

    # -- Algorithm 1 steps -------------------------------------------------------------------------
    def sample(self) -> tuple[np.ndarray, bool]:
        """Line 3: a uniform sample of ``(x, y, theta)`` in the workspace, or the goal (goal bias), or (with
        probability NEAR_GOAL_BIAS of the rest) a random sample near the goal. Returns ``(q, is_goal)``."""
        if self.rng.random() < self.options.goal_bias:
            return self.goal.copy(), True
        if self.rng.random() < NEAR_GOAL_BIAS:
            return self.goal + self.rng.normal(0.0, NEAR_GOAL_SIGMA), False
        return self.rng.uniform(self.sample_low, self.sample_high), False

    def nearest_reachable(self, q) -> NearestPoint:
        """Line 4: nearest point to ``q`` over every node's reachable sets."""
        t = self.tree
        return self.reach.project(q, t.pose[: t.n], t.reach[: t.n], t.ray_ok[: t.n], t.face[: t.n],
                                  self.options.switch_penalty, norms=t.reach_norm[: t.n])

    def generating_state(self, near: NearestPoint) -> int:
        """Line 5: the generating state (tree node) of the reachable set that holds the nearest point."""
        return near.node

    def connect(self, gen: int, near: NearestPoint, q) -> tuple[Push, np.ndarray]:
        """Line 6: the input from node ``gen`` on the chosen face that gets closest to ``q``, and its end pose."""
        t = self.tree
        face = near.face
        s0 = float(t.s[gen]) if face == t.face[gen] else 0.0
        push, end, _ = self.reach.refine(q, t.pose[gen], face, s0, near.sample)
        return push, end

    def simulate_contacts(self, gen: int, push: Push):
        """Lines 7-8: GetEnviron (the node's planning scene) and Simulate (the interaction model)."""
        t = self.tree
        self.counts["steps_simulated"] += 1
        out = self.model.step(t.pose[gen].copy(), t.obstacles[gen].copy(), push.face, push.s0, push.f_n, push.f_t,
                              push.slide_rate, STEP_TIME)
        if out.ok and abs(out.contact_offset - (push.s0 + push.slide_rate * STEP_TIME)) > OFFSET_TOL:
            out.ok, out.reason = False, "pusher_slip"  # the contact may move only by the commanded sliding
        elif out.ok and not self.checker.sweep_ok(t.pose[gen], out.target_pose, t.obstacles[gen],
                                                  out.obstacle_poses, push.face, push.s0, out.contact_offset):
            out.ok, out.reason = False, "swept_collision"
        if not out.ok:
            self.counts["rejected"] += 1
            key = str(out.reason).split(":")[0][:60]
            self.rejections[key] = self.rejections.get(key, 0) + 1
        return out

    def extend(self, gen: int, push: Push, outcome) -> int:
        """Lines 9-11: add the node, its edge from ``gen`` and its planning scene (UpdateEnviron)."""
        pose = np.asarray(outcome.target_pose, float)
        return self._add_node(pose, push.face, push.s0, float(outcome.contact_offset), gen,
                              np.array([push.f_n, push.f_t, push.slide_rate]), np.asarray(outcome.obstacle_poses))

    def random_extension(self, near: NearestPoint, q) -> int | None:
        """Lines 5-11 for a random sample ``q``: one step from the generating state of ``near`` towards it; the
        new node, or None (the nearest point is already covered, the tree is full, the step is a node already
        or is rejected: then its ray is not tried again)."""
        t = self.tree
        if near.alpha < MIN_ALPHA or t.full:
            return None
        gen = self.generating_state(near)
        push, _ = self.connect(gen, near, q)
        if t.child_with(gen, push.face, push.s0, (push.f_n, push.f_t, push.slide_rate)) is not None:
            t.ray_ok[gen, near.face, near.sample] = False  # the ray's full step is a node already: grow from it
            self.counts["known_steps"] += 1
            return None
        outcome = self.simulate_contacts(gen, push)
        if not outcome.ok:
            t.ray_ok[gen, near.face, near.sample] = False  # do not try this ray again
            return None
        return self.extend(gen, push, outcome)

    def goal_reached(self, node: int) -> bool:
        """Line 12 (cheap part): the node itself lies within the goal tolerance."""
        return self.problem.goal_reached(self.tree.pose[node])

    def connect_goal(self, node: int) -> int | None:
        """Line 12: one step from ``node`` into the goal tolerance, checked like every edge; the goal node or None."""
        t = self.tree
        d = wrapped_diff(self.goal, t.pose[node])
        if np.hypot(d[0], d[1]) > GOAL_CONNECT_RADIUS or t.full:
            return None
        near = self.reach.project(self.goal, t.pose[node: node + 1], t.reach[node: node + 1],
                                  t.face_ok[node: node + 1, :, None] & np.ones(self.reach.n_samples, bool))
        push, end = self.connect(node, near, self.goal)
        if not self.problem.goal_reached(end):
            return None
        out = self.simulate_contacts(node, push)
        if out.ok and self.problem.goal_reached(out.target_pose):
            return self.extend(node, push, out)
        return None

    def goal_directed_extension(self) -> int | None:
        """Goal sample: the best untried node whose Dubins path to the goal clears the fixed obstacles
        follows it (pushing movable obstacles on the way); the goal node or None."""
        t = self.tree
        self.counts["goal_extensions"] += 1
        n = t.n
        allowed = self._goal_starts()
        if not allowed.any():
            return None
        faces = np.arange(self.body.n_faces)
        length = self._goal_lengths(n)
        score = COST_WEIGHT * self.cost[:n, None] + length + SWITCH_COST * (faces[None, :] != t.face[:n, None])
        score = np.where(allowed, score, np.inf)
        candidates, ruled_out = self._goal_candidates(score)
        if not candidates:
            return None
        starts, start_faces = np.array(candidates).T
        poses, owner = self.steer.sample_poses(t.pose[starts], start_faces, self.goal)
        clear = np.flatnonzero(self.checker.clear_paths(poses, owner, start_faces))
        tried = len(candidates) if not len(clear) else int(clear[0]) + 1  # the ones tried up to the first clear one
        for (node, face), close in zip(candidates[:tried], ruled_out[:tried]):
            self.goal_tried[:n, face] |= close
            self.goal_tried[node, face] = True
        return self.follow_dubins(*candidates[tried - 1]) if len(clear) else None

    def _goal_candidates(self, score) -> tuple[list[tuple[int, int]], list[np.ndarray]]:
        """The (node, face) pairs a goal sample tries, best ``score (n, F)`` first: up to GOAL_CANDIDATES of the
        best finite scores, skipping pairs already tried. Trying a pair rules out the same face from the nodes
        close to it (TRIED_RADIUS, TRIED_ANGLE), which can skip later pairs; returns the pairs and, per pair,
        the nodes it rules out ``(n,)``. Only the pairs tried (up to the first clear path) mark ``goal_tried``."""
        t, n = self.tree, self.tree.n
        tried = self.goal_tried[:n].copy()
        best = np.argsort(score, axis=None)[:GOAL_CANDIDATES]
        best_nodes, best_faces = np.unravel_index(best, score.shape)
        d = wrapped_diff(t.pose[None, :n], t.pose[best_nodes, None])  # (best, n, 3): every node from each candidate
        near = (np.hypot(d[..., 0], d[..., 1]) < TRIED_RADIUS) & (np.abs(d[..., 2]) < TRIED_ANGLE)
        candidates, ruled_out = [], []
        for k, flat in enumerate(best):
            if not np.isfinite(score.flat[flat]):
                break
            node, face = int(best_nodes[k]), int(best_faces[k])
            if tried[node, face]:
                continue
            close = near[k]
            tried[:, face] |= close
            tried[node, face] = True
            candidates.append((node, face))
            ruled_out.append(close)
        return candidates, ruled_out

    def _goal_starts(self) -> np.ndarray:
        """(node, face) pairs a goal-directed extension may still start from: ``(n, F)`` booleans."""
        n = self.tree.n
        return self._steerable(slice(0, n)) & ~self.goal_tried[:n]

    def try_clear_goal(self, node: int) -> int | None:
        """From a new node: when a Dubins path to the goal clears every obstacle, follow it."""
        t = self.tree
        allowed = self._steerable(slice(node, node + 1))[0] & ~self.goal_tried[node]
        faces = np.flatnonzero(allowed)
        if len(faces) > 2:  # the current face and the other face with the shortest path
            length = self._goal_lengths(node + 1)[node, faces]
            length[faces == t.face[node]] = -1.0
            faces = faces[np.argsort(length)[:2]]
        if not len(faces):
            return None
        poses, owner = self.steer.sample_poses(np.repeat(t.pose[node: node + 1], len(faces), 0), faces, self.goal)
        clear = np.flatnonzero(self.checker.clear_paths(poses, owner, faces, t.obstacles[node], gap=CLEAR_GAP))
        if not len(clear):
            return None
        face = int(faces[clear[0]])
        self.goal_tried[node, face] = True
        return self.follow_dubins(node, face)

    def follow_dubins(self, node: int, face: int) -> int | None:
        """Push along the flat output's Dubins path from ``node`` on ``face`` to the goal, one node per step."""
        t = self.tree
        remaining = float(self.steer.length(t.pose[node], face, self.goal))
        pushes, _ = self.steer.plan_pushes(t.pose[node], face, self.goal)
        predicted = t.pose[node].copy()
        k = 0
        for _ in range(self.options.goal_extend_steps):
            if t.full or self.time_up():
                return None
            if k >= len(pushes):
                break
            push = pushes[k]
            if push.face == t.face[node]:  # "the midpoint" is within MIDPOINT_TOL: start where the node's contact is
                push = replace(push, s0=float(t.s[node]))
            out = self.simulate_contacts(node, push)
            if not out.ok and t.touching[node]:
                push, out = self.fallback_push(node, push)  # in contact: try other sticking pushes
            if not out.ok:
                return None
            predicted, _ = self.body.rollout(predicted, face, 0.0, push.f_n, push.f_t, 0.0)
            node = self.extend(node, push, out)
            self.goal_tried[node, face] = True
            if self.goal_reached(node):
                return node
            k += 1
            dev = wrapped_diff(t.pose[node], predicted)
            if np.hypot(dev[0], dev[1]) > REPLAN_POSITION or abs(dev[2]) > REPLAN_ANGLE:
                new_len = float(self.steer.length(t.pose[node], face, self.goal))
                if new_len > remaining + REPLAN_SLACK or abs(t.s[node]) > MIDPOINT_TOL:
                    return None  # pushed off course: leave the rest to the search
                remaining = new_len
                pushes, _ = self.steer.plan_pushes(t.pose[node], face, self.goal)
                predicted, k = t.pose[node].copy(), 0
        return self.connect_goal(node)

    def fallback_push(self, node: int, push: Push):
        """When a planned push from a node in contact is rejected (mostly: the pusher would slip), the
        first accepted sticking push of the same strength with another force direction; else the failure."""
        mu = self.steer.mu_steer  # inside the friction cone by the steering's margin, as every goal-directed push
        planned = push.f_t / max(push.f_n, 1e-12)
        out = None
        for ratio in sorted(FALLBACK_RATIOS * mu, key=lambda r: abs(r - planned))[:FALLBACK_TRIES]:
            if abs(ratio - planned) < 1e-9:
                continue
            cand = Push(push.face, push.s0, push.f_n, float(ratio * push.f_n), 0.0)
            out = self.simulate_contacts(node, cand)
            if out.ok:
                return cand, out
        return push, out if out is not None else self.simulate_contacts(node, push)

    def _goal_lengths(self, n: int) -> np.ndarray:
        """Dubins length (m) of the flat output from each of the first ``n`` nodes to the goal, per face:
        ``(n, F)``. A node's pose never changes, so each row is computed once, when first asked for."""
        k = self._goal_lengths_known
        if k < n:
            faces = np.arange(self.body.n_faces)
            self.goal_length[k:n] = self.steer.length(self.tree.pose[k:n, None, :], faces[None, :], self.goal)
            self._goal_lengths_known = n
        return self.goal_length[:n]

    def _steerable(self, rows: slice) -> np.ndarray:
        """Faces each node may steer on: allowed faces, the current one only from its midpoint."""
        t = self.tree
        faces = np.arange(self.body.n_faces)
        return t.face_ok[rows] & ((faces[None, :] != t.face[rows, None]) | (np.abs(t.s[rows, None]) < MIDPOINT_TOL))

    # -- driver ------------------------------------------------------------------------------------
    def time_up(self) -> bool:
        return time.perf_counter() - self.t0 > self.options.time_limit

    def solve(self) -> SearchResult:
        """Run Algorithm 1 until the goal is reached, the node cap or the time limit, or until the tree cannot grow
        (:attr:`StopReason.EXHAUSTED`: every ray of every node was rejected and every goal-directed extension
        tried; the search would otherwise draw samples until the time limit, e.g. from a start pinned against a
        pushed box at the workspace edge)."""
        t = self.tree
        goal_node = 0 if self.goal_reached(0) else None
        while goal_node is None and not t.full:
            if self.time_up():
                return self._result(None, StopReason.TIME_LIMIT)
            q, is_goal = self.sample()
            self.counts["samples"] += 1
            if is_goal:
                goal_node = self.goal_directed_extension()
                continue
            near = self.nearest_reachable(q)
            if not np.isfinite(near.d2) and not self._goal_starts().any():
                return self._result(None, StopReason.EXHAUSTED)
            new = self.random_extension(near, q)
            if new is None:
                continue
            goal_node = new if self.goal_reached(new) else self.connect_goal(new)
            if goal_node is None and not t.full:
                goal_node = self.try_clear_goal(new)
        if goal_node is None:
            return self._result(None, StopReason.TIME_LIMIT if self.time_up() else StopReason.MAX_NODES)
        return self._result(goal_node, StopReason.GOAL)

    # -- helpers -----------------------------------------------------------------------------------
    def _add_node(self, pose, face, s_start, s, parent, inputs, obstacles) -> int:
        """Store a node with its reachable-set vertices and the faces it may push on: its own face, and every
        face where the rod fits with SWITCH_APPROACH of room to come down. Under the authors' rule
        (``options.switch_in_contact=False``) a node where the target touches an obstacle keeps its own face
        only; the root is exempt: the rod is not on the target yet (a replan starts after the controller lifted
        it away), so choosing its first face is an approach, not a switch. At the root its own face too needs
        room for the rod (a start pressed against a block cannot be pushed from the face against it)."""
        touching = bool(self.model.target_touches_obstacle(pose, obstacles))
        ok = np.zeros(self.body.n_faces, dtype=bool)
        ok[face] = True if parent >= 0 else bool(self.model.rods_fit(pose, obstacles, [face], 0.0)[0])
        if not touching or parent < 0 or self.options.switch_in_contact:
            others = [f for f in range(self.body.n_faces) if f != face]
            ok[others] = self.model.rods_fit(pose, obstacles, others, 0.0, approach=SWITCH_APPROACH)
        reach, end, rod = self.reach.vertices(pose, face, s)
        ray_ok = ok[:, None] & self.checker.valid_mask(end, rod)
        i = self.tree.add(pose, face, s_start, s, parent, inputs, obstacles, touching, ok, reach, ray_ok,
                          self.reach.ray_norms(reach))
        if parent >= 0:
            self.cost[i] = self.cost[parent] + float(np.hypot(*(pose[:2] - self.tree.pose[parent, :2])))
        return i

    def _result(self, goal_node: int | None, reason: StopReason) -> SearchResult:
        stats = {"nodes": int(self.tree.n), "planning_time_s": time.perf_counter() - self.t0,
                 **self.counts, "rejections": dict(self.rejections)}
        return SearchResult(goal_node, reason, stats)
