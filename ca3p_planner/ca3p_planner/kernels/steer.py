"""Compiled kernels of the flat-output steering (:mod:`ca3p_planner.steer`): the flat output's pose of target poses
and back.

Poses ``(x, y, theta)`` are the target's scene body-frame poses in ``world`` (m, m, rad); ``(cx, cy)`` (m) is the
target's area centroid in the scene body frame. Pushing at the midpoint of face ``f``, the flat output is the body
point ``ahead[f]`` (m) ahead of the centroid along the face's inward unit normal ``normal[f]`` (centroid frame), its
heading the body angle plus ``heading[f]`` (rad). The kernels give the floats of the numpy code they replaced
(tests/ca3p_planner/reference/steer_numpy.py): the same operations in the same order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def flat_poses(poses, faces, cx, cy, ahead, normal, heading):
    """Flat-output poses ``(N, 3)`` (world: m, m, rad) of the target at ``poses (N, 3)`` pushed on ``faces (N,)``;
    ``ahead (F,)`` (m), ``normal (F, 2)``, ``heading (F,)`` (rad) per face."""
    n = poses.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        f, th = faces[i], poses[i, 2]
        cs, sn = math.cos(th), math.sin(th)
        x = poses[i, 0] + cs * cx - sn * cy  # the centroid
        y = poses[i, 1] + sn * cx + cs * cy
        ox, oy = ahead[f] * normal[f, 0], ahead[f] * normal[f, 1]
        out[i, 0] = x + cs * ox - sn * oy
        out[i, 1] = y + sn * ox + cs * oy
        out[i, 2] = th + heading[f]
    return out


@njit(cache=True)
def poses_from_flat(flat, faces, cx, cy, ahead, normal, heading):
    """Target scene body-frame poses ``(N, 3)`` from flat-output poses ``flat (N, 3)`` on ``faces (N,)``: the
    inverse of :func:`flat_poses`, with the same per-face arrays."""
    n = flat.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        f = faces[i]
        th = flat[i, 2] - heading[f]
        cs, sn = math.cos(th), math.sin(th)
        ox, oy = ahead[f] * normal[f, 0], ahead[f] * normal[f, 1]
        x = flat[i, 0] - (cs * ox - sn * oy)  # the centroid
        y = flat[i, 1] - (sn * ox + cs * oy)
        out[i, 0] = x - cs * cx + sn * cy
        out[i, 1] = y - sn * cx - cs * cy
        out[i, 2] = th
    return out


KERNELS = (flat_poses, poses_from_flat)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the argument types :mod:`ca3p_planner.steer` passes."""
    pose, face, one = np.zeros((1, 3)), np.zeros(1, dtype=np.int64), np.ones(1)
    flat_poses(pose, face, 0.0, 0.0, one, np.array([[1.0, 0.0]]), one)
    poses_from_flat(pose, face, 0.0, 0.0, one, np.array([[1.0, 0.0]]), one)
