"""Compiled kernels of the cheap path checks (:mod:`ca3p_planner.pathcheck`): a step's intermediate
configurations, and the target footprint and rod inside the workspace.

Poses ``(x, y, theta)`` are scene body-frame poses in ``world`` (m, m, rad); footprint vertices are in the body
frame (m); the workspace is the box ``[x0, x1] x [y0, y1]`` (m) of the scene. The kernels give the floats and
verdicts of the numpy code they replaced (tests/ca3p_planner/reference/pathcheck_numpy.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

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


KERNELS = (sweep_samples, footprints_in_workspace)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the argument types :mod:`ca3p_planner.pathcheck`
    passes."""
    pose, obs = np.zeros(3), np.zeros((1, 3))
    sweep_samples(pose, pose, obs, obs, 0.0, 0.0, 2)
    footprints_in_workspace(np.zeros((3, 2)), obs, np.zeros((1, 2)), 0.0, 1.0, 0.0, 1.0, 0.0075, 0.0)
