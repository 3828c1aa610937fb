"""The numpy path checks that :mod:`ca3p_planner.kernels.pathcheck` replaced, kept as the tests' reference: the
methods ``sweep_ok``, ``valid_mask``, ``clear_mask`` and ``_clear_of`` of :class:`ca3p_planner.pathcheck.PathChecker`
as they were, plain functions of a checker (``self``). Units and frames as in :mod:`ca3p_planner.pathcheck`."""

from __future__ import annotations

import numpy as np
from ca3p_msgs_py.mechanics import ROD_RADIUS
from ca3p_planner.collision import circle_pairs_near, disc_polygon_distance, sat_depth, transform_many
from ca3p_planner.pathcheck import (
    BROAD_PHASE_MARGIN,
    FIXED_TOLERANCE,
    OVERLAP_TOLERANCE,
    ROD_TOLERANCE,
    SWEEP_SAMPLES,
)


def sweep_ok(self, pose0, pose1, obstacles0, obstacles1, face: int, s0: float, s1: float,
             samples: int = SWEEP_SAMPLES) -> bool:
    """The step's motion, interpolated at ``samples`` intermediate configurations (poses linearly,
    angles along the shorter arc, the contact offset from ``s0`` to ``s1``), keeps the target and the
    rod in the workspace, the rod out of every obstacle (ROD_TOLERANCE), every body out of the fixed ones
    (FIXED_TOLERANCE) and every pair of bodies that may move within OVERLAP_TOLERANCE (the pairs the step
    moves: two still bodies keep the overlap they had at the start)."""
    a = (np.arange(1, samples + 1) / (samples + 1))[:, None]
    p0, p1 = np.asarray(pose0, float), np.asarray(pose1, float)
    d = p1 - p0
    d[2] = (d[2] + np.pi) % (2 * np.pi) - np.pi
    poses = p0 + a * d
    o0, o1 = np.asarray(obstacles0, float).reshape(-1, 3), np.asarray(obstacles1, float).reshape(-1, 3)
    do = o1 - o0
    do[:, 2] = (do[:, 2] + np.pi) % (2 * np.pi) - np.pi
    obs = o0[None] + a[:, :, None] * do[None]  # (S, M, 3)
    rods = self.body.rod_position(poses, face, s0 + a[:, 0] * (s1 - s0))
    if not valid_mask(self, poses, rods, fixed=False).all():
        return False
    if not len(self.vertices):
        return True
    moved = np.any(np.abs(do) > 1e-12, axis=1)  # (M,) obstacles the step moves
    reach = self.target_radius + 2.5 * ROD_RADIUS + float(np.hypot(d[0], d[1])) + BROAD_PHASE_MARGIN
    far = np.hypot(*(o0[:, :2] - p0[:2]).T) > reach + self.radii
    if not moved.any() and far.all():
        return True  # broad phase: nothing within reach of the target and the rod
    poly = transform_many(self.target_vertices, poses)  # (S, K, 2)
    opoly = transform_many(self.vertices, obs)  # (S, M, K, 2)
    near = ~far | moved  # a still obstacle out of reach cannot meet the target or the rod
    depth = sat_depth(poly[:, None], opoly[:, near])  # (S, m)
    fixed = self.is_fixed[near]
    if np.any(depth[:, fixed] > FIXED_TOLERANCE) or np.any(depth[:, ~fixed] > OVERLAP_TOLERANCE):
        return False
    if np.any(disc_polygon_distance(rods[:, None, :], ROD_RADIUS, opoly[:, near]) < -ROD_TOLERANCE):
        return False
    i, j = self.pairs
    pair_moves = moved[i] | moved[j]  # two still obstacles keep the overlap they had at the start
    if pair_moves.any():
        i, j = i[pair_moves], j[pair_moves]
        limit = np.where(self.is_fixed[i] | self.is_fixed[j], FIXED_TOLERANCE, OVERLAP_TOLERANCE)
        if np.any(sat_depth(opoly[:, i], opoly[:, j]) > limit):
            return False
    return True

def valid_mask(self, poses, rods, fixed: bool = True) -> np.ndarray:
    """Per pose ``(..., 3)`` with rod axis ``rods (..., 2)``: footprint and rod in the workspace and
    (``fixed``) clear of the fixed obstacles (touching allowed). Boolean ``(...)``."""
    poses = np.asarray(poses, float)
    shape = poses.shape[:-1]
    poses = poses.reshape(-1, 3)
    rods = np.asarray(rods, float).reshape(-1, 2)
    poly = transform_many(self.target_vertices, poses)
    ok = ((poly[..., 0] >= self.x[0]) & (poly[..., 0] <= self.x[1])
          & (poly[..., 1] >= self.y[0]) & (poly[..., 1] <= self.y[1])).all(-1)
    ok &= ((rods[:, 0] >= self.x[0] + ROD_RADIUS) & (rods[:, 0] <= self.x[1] - ROD_RADIUS)
           & (rods[:, 1] >= self.y[0] + ROD_RADIUS) & (rods[:, 1] <= self.y[1] - ROD_RADIUS))
    if fixed and len(self.fixed):
        ok &= _clear_of(self, poses, poly, rods, self.fixed, self.fixed_poses, self.fixed_radii,
                             max_depth=FIXED_TOLERANCE, min_rod_gap=-ROD_TOLERANCE)
    return ok.reshape(shape)

def clear_mask(self, poses, face, obstacle_poses=None, gap: float = 0.0) -> np.ndarray:
    """Per pose ``(N, 3)``: the target (and the rod at the midpoint of ``face``, one or ``(N,)``) stays in
    the workspace and keeps more than ``gap`` (m, SAT lower bound) from the fixed obstacles or, when
    ``obstacle_poses (M, 3)`` (every scene obstacle, file order) is given, from every obstacle. Boolean ``(N,)``."""
    poses = np.asarray(poses, float).reshape(-1, 3)
    poly = transform_many(self.target_vertices, poses)  # (N, K, 2)
    rod = self.body.rod_position(poses, face, 0.0)  # (N, 2)
    ok = ((poly[..., 0] >= self.x[0] - 1e-9) & (poly[..., 0] <= self.x[1] + 1e-9)
          & (poly[..., 1] >= self.y[0] - 1e-9) & (poly[..., 1] <= self.y[1] + 1e-9)).all(-1)
    ok &= ((rod[:, 0] >= self.x[0] + ROD_RADIUS - 1e-9) & (rod[:, 0] <= self.x[1] - ROD_RADIUS + 1e-9)
           & (rod[:, 1] >= self.y[0] + ROD_RADIUS - 1e-9) & (rod[:, 1] <= self.y[1] - ROD_RADIUS + 1e-9))
    obstacles, centres, radii = self.fixed, self.fixed_poses, self.fixed_radii
    if obstacle_poses is not None:
        centres, radii = np.asarray(obstacle_poses, float).reshape(-1, 3), self.radii
        obstacles = transform_many(self.vertices, centres)
    if len(obstacles):
        ok &= _clear_of(self, poses, poly, rod, obstacles, centres, radii, max_depth=-gap, min_rod_gap=0.0,
                             strict_rod=True)
    return ok


def _clear_of(self, poses, poly, rods, obstacles, obstacle_poses, radii, max_depth: float, min_rod_gap: float,
              strict_rod: bool = False) -> np.ndarray:
    """Per target pose ``(N, 3)`` (footprint ``poly (N, K, 2)``, rod axis ``rods (N, 2)``): the SAT depth
    against every obstacle polygon ``(M, K2, 2)`` is at most ``max_depth`` (m) and the rod disc's signed
    distance at least ``min_rod_gap`` (m; more than it with ``strict_rod``), on the pairs the circles keep."""
    reach = self.target_radius + 2.0 * ROD_RADIUS + max(0.0, -max_depth, min_rod_gap) + 1e-6
    i, j = circle_pairs_near(poses, reach, obstacle_poses, radii)
    ok = np.ones(len(poses), bool)
    if len(i):
        rod_gap = disc_polygon_distance(rods[i], ROD_RADIUS, obstacles[j])
        bad = (sat_depth(poly[i], obstacles[j]) > max_depth) | (rod_gap <= min_rod_gap if strict_rod
                                                               else rod_gap < min_rod_gap)
        ok[i[bad]] = False
    return ok
