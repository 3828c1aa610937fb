"""Cheap geometric checks of candidate paths before they are simulated.

A :class:`PathChecker` tests sampled target poses ``(N, 3)`` (world, scene body frame) against the
workspace bounds (target footprint and rod disc) and against obstacle footprints with the batched
separating-axis test of :mod:`ca3p_planner.collision`. It only filters candidates: every step of a
plan still goes through the interaction model.
"""

from __future__ import annotations

import numpy as np
from ca3p_msgs_py.arrays import kernel_array
from ca3p_msgs_py.mechanics import ROD_RADIUS, PushedBody
from ca3p_msgs_py.scene import FIXED, Scene
from ca3p_msgs_py.tolerances import BODY_OVERLAP, FIXED_OVERLAP, ROD_OVERLAP

from .collision import pad_polygons, transform_many
from .kernels import pathcheck as kernels

#: Intermediate configurations checked per step (as the validator does).
SWEEP_SAMPLES = 8
#: Overlap tolerated into a fixed obstacle (any body) and between the rod and any obstacle (m).
FIXED_TOLERANCE, ROD_TOLERANCE = FIXED_OVERLAP, ROD_OVERLAP
#: Overlap tolerated between two bodies that may both move (m).
OVERLAP_TOLERANCE = BODY_OVERLAP
#: m: the sweep's broad phase counts an obstacle as within reach this much beyond the target's bounding circle,
#: the rod and the step's travel, so that no obstacle the narrow phase would catch is skipped.
BROAD_PHASE_MARGIN = 0.005


class PathChecker:
    """Geometric clearance of target poses in ``scene`` (movable obstacles at given poses)."""

    def __init__(self, scene: Scene, body: PushedBody):
        self.scene, self.body = scene, body
        self.target_vertices = kernel_array(scene.target.shape.vertices)
        fixed = [b.polygon() for b in scene.obstacles if b.kind == FIXED]
        self.fixed = pad_polygons(fixed) if fixed else np.zeros((0, 3, 2))
        self.fixed_poses = np.array([b.pose for b in scene.obstacles if b.kind == FIXED], float).reshape(-1, 3)
        obstacles = scene.obstacles
        self.vertices = pad_polygons([b.shape.vertices for b in obstacles]) if obstacles else np.zeros((0, 3, 2))
        self.x, self.y = scene.workspace_x, scene.workspace_y
        self._bounds = tuple(float(v) for v in (*self.x, *self.y))
        self.is_fixed = np.array([b.kind == FIXED for b in obstacles], bool)
        m = len(obstacles)
        iu = np.triu_indices(m, 1)
        keep = ~(self.is_fixed[iu[0]] & self.is_fixed[iu[1]])
        self.pairs = (np.ascontiguousarray(iu[0][keep], np.int64), np.ascontiguousarray(iu[1][keep], np.int64))
        # bounding radii about the body frame origins (m), for a broad phase
        self.target_radius = float(np.max(np.hypot(*self.target_vertices.T)))
        self.radii = np.array([np.max(np.hypot(*np.asarray(b.shape.vertices, float).T)) for b in obstacles])
        self.fixed_radii = self.radii[self.is_fixed]
        mid, tan, cx, cy, _, _ = body.kernel_body
        self._rod_body = (mid, tan, cx, cy)  # rod_positions' body

    def sweep_ok(self, pose0, pose1, obstacles0, obstacles1, face: int, s0: float, s1: float,
                 samples: int = SWEEP_SAMPLES) -> bool:
        """The step's motion, interpolated at ``samples`` intermediate configurations (poses linearly,
        angles along the shorter arc, the contact offset from ``s0`` to ``s1``), keeps the target and the
        rod in the workspace, the rod out of every obstacle (ROD_TOLERANCE), every body out of the fixed ones
        (FIXED_TOLERANCE) and every pair of bodies that may move within OVERLAP_TOLERANCE (the pairs the step
        moves: two still bodies keep the overlap they had at the start). One kernel call
        (:func:`ca3p_planner.kernels.pathcheck.sweep_clear`)."""
        return bool(kernels.sweep_clear(
            kernel_array(pose0), kernel_array(pose1), kernel_array(obstacles0).reshape(-1, 3),
            kernel_array(obstacles1).reshape(-1, 3), int(face), float(s0), float(s1), int(samples),
            self.target_vertices, self.vertices, self.is_fixed, self.radii, *self.pairs, *self._bounds, ROD_RADIUS,
            self.target_radius, BROAD_PHASE_MARGIN, FIXED_TOLERANCE, OVERLAP_TOLERANCE, ROD_TOLERANCE, *self._rod_body))

    def valid_mask(self, poses, rods, fixed: bool = True) -> np.ndarray:
        """Per pose ``(..., 3)`` with rod axis ``rods (..., 2)``: footprint and rod in the workspace and
        (``fixed``) clear of the fixed obstacles (touching allowed). Boolean ``(...)``."""
        poses = np.asarray(poses, float)
        shape = poses.shape[:-1]
        poses, rods = kernel_array(poses).reshape(-1, 3), kernel_array(rods).reshape(-1, 2)
        poly, ok = self._in_workspace(poses, rods, 0.0)
        if fixed and len(self.fixed):
            ok &= self._clear_of(poses, poly, rods, self.fixed, self.fixed_poses, self.fixed_radii,
                                 max_depth=FIXED_TOLERANCE, min_rod_gap=-ROD_TOLERANCE)
        return ok.reshape(shape)

    def clear_paths(self, poses, owner, faces, obstacle_poses=None, gap: float = 0.0) -> np.ndarray:
        """Which paths of a batch pass :meth:`clear_mask` at every pose: ``poses (N, 3)`` of all paths, ``owner (N,)``
        each pose's path, ``faces (C,)`` each path's face. Boolean ``(C,)``."""
        faces = np.asarray(faces, int)
        ok = self.clear_mask(poses, faces[owner], obstacle_poses, gap)
        return np.bincount(owner[~ok], minlength=len(faces)) == 0

    def clear_mask(self, poses, face, obstacle_poses=None, gap: float = 0.0) -> np.ndarray:
        """Per pose ``(N, 3)``: the target (and the rod at the midpoint of ``face``, one or ``(N,)``) stays in
        the workspace and keeps more than ``gap`` (m, SAT lower bound) from the fixed obstacles or, when
        ``obstacle_poses (M, 3)`` (every scene obstacle, file order) is given, from every obstacle. Boolean ``(N,)``."""
        poses = kernel_array(poses).reshape(-1, 3)
        rod = self.body.rod_position(poses, face, 0.0)  # (N, 2)
        poly, ok = self._in_workspace(poses, rod, 1e-9)  # (N, K, 2), (N,)
        obstacles, centres, radii = self.fixed, self.fixed_poses, self.fixed_radii
        if obstacle_poses is not None:
            centres, radii = np.asarray(obstacle_poses, float).reshape(-1, 3), self.radii
            obstacles = transform_many(self.vertices, centres)
        if len(obstacles):
            ok &= self._clear_of(poses, poly, rod, obstacles, centres, radii, max_depth=-gap, min_rod_gap=0.0,
                                 strict_rod=True)
        return ok

    def _in_workspace(self, poses, rods, slack: float) -> tuple[np.ndarray, np.ndarray]:
        """The target footprint at ``poses (N, 3)`` in world ``(N, K, 2)``, and per pose whether it and the rod disc
        at ``rods (N, 2)`` lie in the workspace grown by ``slack`` (m) ``(N,)``."""
        return kernels.footprints_in_workspace(self.target_vertices, poses, rods, *self._bounds, ROD_RADIUS, slack)

    def _clear_of(self, poses, poly, rods, obstacles, obstacle_poses, radii, max_depth: float, min_rod_gap: float,
                  strict_rod: bool = False) -> np.ndarray:
        """Per target pose ``(N, 3)`` (footprint ``poly (N, K, 2)``, rod axis ``rods (N, 2)``): the SAT depth
        against every obstacle polygon ``(M, K2, 2)`` is at most ``max_depth`` (m) and the rod disc's signed
        distance at least ``min_rod_gap`` (m; more than it with ``strict_rod``). Only pairs whose bounding
        circles (about the body-frame origins) come close are tested exactly. Boolean ``(N,)``."""
        reach = self.target_radius + 2.0 * ROD_RADIUS + max(0.0, -max_depth, min_rod_gap) + 1e-6
        return kernels.clear_of(poses, poly, rods, obstacles, kernel_array(obstacle_poses), radii, reach, ROD_RADIUS,
                                float(max_depth), float(min_rod_gap), bool(strict_rod))
