"""Compiled kernels of the cheap path checks (:mod:`ca3p_planner.pathcheck`): a step's intermediate
configurations and the whole swept check of a step, the target footprint and rod inside the workspace, and the
clearance of target poses from obstacle polygons.

Poses ``(x, y, theta)`` are scene body-frame poses in ``world`` (m, m, rad); footprint vertices are in the body
frame (m); the workspace is the box ``[x0, x1] x [y0, y1]`` (m) of the scene. The kernels give the floats and
verdicts of the numpy code they replaced (tests/ca3p_planner/reference/pathcheck_numpy.py). The rod is a disc of
radius ``rod_radius`` (m) about its axis; the pushed body is given to
:func:`ca3p_msgs_py.mechanics_kernels.rod_positions` as ``mid``, ``tan`` (F, 2) and ``cx``, ``cy`` (m).
"""

from __future__ import annotations

import math

import numpy as np
from ca3p_msgs_py.mechanics_kernels import rod_positions
from numba import njit

from .polygons import disc_polygon_distance_pair, sat_depth_pair, transform_into

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def sweep_samples(pose0, pose1, obstacles0, obstacles1, s0, s1, samples):
    """The ``samples`` configurations strictly inside one step, at fractions ``a = i / (samples + 1)``: the target
    pose ``(samples, 3)`` and every obstacle's ``(samples, M, 3)`` from the start poses ``pose0 (3,)``,
    ``obstacles0 (M, 3)`` to the end poses ``pose1``, ``obstacles1`` (linearly, angles along the shorter arc),
    and the contact offset ``(samples,)`` (m) from ``s0`` to ``s1``. Also which obstacles the step moves ``(M,)``
    (by more than 1e-12 in a coordinate) and the target's pose change ``(3,)``."""
    d = np.empty(3)
    for c in range(3):
        d[c] = pose1[c] - pose0[c]
    d[2] = (d[2] + math.pi) % TWO_PI - math.pi
    m = obstacles0.shape[0]
    do = np.empty((m, 3))
    moved = np.zeros(m, dtype=np.bool_)
    for j in range(m):
        for c in range(3):
            do[j, c] = obstacles1[j, c] - obstacles0[j, c]
        do[j, 2] = (do[j, 2] + math.pi) % TWO_PI - math.pi
        for c in range(3):
            moved[j] = moved[j] or abs(do[j, c]) > 1e-12
    poses = np.empty((samples, 3))
    obs = np.empty((samples, m, 3))
    offsets = np.empty(samples)
    for i in range(samples):
        a = (i + 1) / (samples + 1)
        for c in range(3):
            poses[i, c] = pose0[c] + a * d[c]
            for j in range(m):
                obs[i, j, c] = obstacles0[j, c] + a * do[j, c]
        offsets[i] = s0 + a * (s1 - s0)
    return poses, obs, offsets, moved, d


@njit(cache=True)
def footprints_in_workspace(vertices, poses, rods, x0, x1, y0, y1, rod_radius, slack):
    """The target footprint ``vertices (K, 2)`` at each of ``poses (N, 3)`` in world ``(N, K, 2)``, and per pose
    whether the footprint and the rod disc (axis ``rods (N, 2)``, radius ``rod_radius``) lie in the workspace
    ``[x0, x1] x [y0, y1]`` grown by ``slack`` (m) ``(N,)``."""
    n, k = poses.shape[0], vertices.shape[0]
    poly = np.empty((n, k, 2))
    ok = np.empty(n, dtype=np.bool_)
    for i in range(n):
        c, s = math.cos(poses[i, 2]), math.sin(poses[i, 2])
        inside = True
        for v in range(k):
            x = vertices[v, 0] * c - vertices[v, 1] * s + poses[i, 0]
            y = vertices[v, 0] * s + vertices[v, 1] * c + poses[i, 1]
            poly[i, v, 0], poly[i, v, 1] = x, y
            inside = inside and x >= x0 - slack and x <= x1 + slack and y >= y0 - slack and y <= y1 + slack
        rx, ry = rods[i, 0], rods[i, 1]
        ok[i] = (inside and rx >= x0 + rod_radius - slack and rx <= x1 - rod_radius + slack
                 and ry >= y0 + rod_radius - slack and ry <= y1 - rod_radius + slack)
    return poly, ok


@njit(cache=True)
def sweep_clear(pose0, pose1, obstacles0, obstacles1, face, s0, s1, samples, target_vertices, vertices, is_fixed,
                radii, pair_i, pair_j, x0, x1, y0, y1, rod_radius, target_radius, margin, fixed_tol, overlap_tol,
                rod_tol, mid, tan, cx, cy):
    """Whether a step keeps clear at its :func:`sweep_samples` configurations (``samples`` of them, from
    ``pose0``, ``obstacles0 (M, 3)``, offset ``s0`` to ``pose1``, ``obstacles1``, ``s1`` on ``face``): the target
    ``target_vertices (K, 2)`` and the rod in the workspace, every body at most ``fixed_tol`` (m, SAT depth) into
    the fixed obstacles (``is_fixed (M,)``) and at most ``overlap_tol`` into the others, the rod disc at most
    ``rod_tol`` into any, and every pair ``pair_i[p]``, ``pair_j[p]`` the step moves within the same limits.
    ``vertices (M, K2, 2)`` the obstacles' padded body-frame polygons, ``radii (M,)`` and ``target_radius`` their
    bounding radii about the body-frame origins (m): an obstacle the step does not move and whose circle lies
    beyond the target's reach (its radius, 2.5 rod radii, the step's travel and ``margin``) is skipped."""
    poses, obs, offsets, moved, d = sweep_samples(pose0, pose1, obstacles0, obstacles1, s0, s1, samples)
    faces = np.full(samples, face, np.int64)
    rods = rod_positions(poses, faces, offsets, mid, tan, cx, cy, rod_radius)
    poly, inside = footprints_in_workspace(target_vertices, poses, rods, x0, x1, y0, y1, rod_radius, 0.0)
    if not inside.all():
        return False
    m = vertices.shape[0]
    if m == 0:
        return True
    reach = target_radius + 2.5 * rod_radius + math.hypot(d[0], d[1]) + margin
    near = np.empty(m, np.bool_)
    for j in range(m):
        far = math.hypot(obstacles0[j, 0] - pose0[0], obstacles0[j, 1] - pose0[1]) > reach + radii[j]
        near[j] = not far or moved[j]
    if not moved.any() and not near.any():
        return True  # broad phase: nothing within reach of the target and the rod
    opoly = np.empty((samples, m) + vertices.shape[1:])
    for i in range(samples):
        for j in range(m):
            transform_into(vertices[j], obs[i, j, 0], obs[i, j, 1], obs[i, j, 2], opoly[i, j])
    for i in range(samples):
        for j in range(m):
            if not near[j]:
                continue
            if sat_depth_pair(poly[i], opoly[i, j]) > (fixed_tol if is_fixed[j] else overlap_tol):
                return False
            if disc_polygon_distance_pair(rods[i, 0], rods[i, 1], rod_radius, opoly[i, j]) < -rod_tol:
                return False
    for p in range(pair_i.shape[0]):
        a, b = pair_i[p], pair_j[p]
        if not (moved[a] or moved[b]):
            continue  # two still obstacles keep the overlap they had at the start
        limit = fixed_tol if is_fixed[a] or is_fixed[b] else overlap_tol
        for i in range(samples):
            if sat_depth_pair(opoly[i, a], opoly[i, b]) > limit:
                return False
    return True


@njit(cache=True)
def clear_of(poses, poly, rods, obstacles, centres, radii, reach, rod_radius, max_depth, min_rod_gap, strict_rod):
    """Per target pose ``poses (N, 3)`` (footprint ``poly (N, K, 2)``, rod axis ``rods (N, 2)``, world): the SAT
    depth against every obstacle polygon ``obstacles (M, K2, 2)`` (world) is at most ``max_depth`` (m) and the
    rod disc's (radius ``rod_radius``) signed distance at least ``min_rod_gap`` (m; more than it with
    ``strict_rod``). Only obstacles whose circle (``centres (M, 3)``' positions, ``radii (M,)``) lies within
    ``reach`` (m) of the pose are tested exactly. Boolean ``(N,)``."""
    n, m = poses.shape[0], obstacles.shape[0]
    ok = np.ones(n, np.bool_)
    for i in range(n):
        for j in range(m):
            if math.hypot(poses[i, 0] - centres[j, 0], poses[i, 1] - centres[j, 1]) > reach + radii[j]:
                continue
            gap = disc_polygon_distance_pair(rods[i, 0], rods[i, 1], rod_radius, obstacles[j])
            if (sat_depth_pair(poly[i], obstacles[j]) > max_depth
                    or (gap <= min_rod_gap if strict_rod else gap < min_rod_gap)):
                ok[i] = False
                break
    return ok


KERNELS = (sweep_samples, footprints_in_workspace, sweep_clear, clear_of)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the argument types :mod:`ca3p_planner.pathcheck`
    passes."""
    pose, obs = np.zeros(3), np.zeros((1, 3))
    sweep_samples(pose, pose, obs, obs, 0.0, 0.0, 2)
    footprints_in_workspace(np.zeros((3, 2)), obs, np.zeros((1, 2)), 0.0, 1.0, 0.0, 1.0, 0.0075, 0.0)
    sq = np.array([[[0.0, 0.0], [0.01, 0.0], [0.01, 0.01], [0.0, 0.01]]])
    pair = np.zeros(1, np.int64)
    sweep_clear(pose, pose, obs, obs, 0, 0.0, 0.0, 2, sq[0], sq, np.zeros(1, np.bool_), np.ones(1), pair, pair, 0.0,
                1.0, 0.0, 1.0, 0.0075, 0.01, 0.005, 1e-4, 1e-4, 1e-4, np.zeros((1, 2)), np.array([[1.0, 0.0]]), 0.0,
                0.0)
    clear_of(obs, sq, np.zeros((1, 2)), sq, obs, np.ones(1), 0.02, 0.0075, 0.0, 0.0, True)
