"""Compiled kernels of the pusher-slider model (:mod:`ca3p_msgs_py.mechanics`): its forward simulation and rod.

The one module of ``ca3p_msgs_py`` that imports numba. :class:`ca3p_msgs_py.mechanics.PushedBody` stays the
Python face of the model and calls these kernels with flat batches: ``N`` independent inputs, each a pose, a
pushed face and a contact offset.

Units and frames (as in :mod:`ca3p_msgs_py.mechanics`): poses ``(x, y, theta)`` are scene body-frame poses in
``world`` (m, m, rad); the body's dynamics are about its area centroid, whose offset ``(cx, cy)`` (m) is given
in the scene body frame. A face is given by its midpoint and unit tangent in the centroid frame (m); its inward
normal is the tangent turned by +90 degrees. ``s`` (m) is the contact offset from the face midpoint along the
tangent, ``f_n``, ``f_t`` the normalised forces along the normal and the tangent (m/s), ``rate`` = ds/dt (m/s).

Every kernel evaluates its arithmetic in the order of the numpy code it replaced (tests/ca3p_msgs_py/reference),
so that the model gives the same floats compiled as it did in numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def euler_rollout(poses, faces, inputs, mid, tan, cx, cy, scale, inv_c2, dt, substeps):
    """Free motion of a pushed body over ``dt`` (s) with ``substeps`` explicit Euler sub-steps, ``N`` inputs.

    ``poses (N, 3)`` scene body-frame start poses in world; ``faces (N,)`` the pushed faces; ``inputs (N, 4)``
    the rows ``(s, f_n, f_t, rate)``; ``mid``, ``tan (F, 2)`` every face's midpoint and unit tangent (centroid
    frame, m); ``(cx, cy)`` the area centroid in the scene body frame (m); ``scale`` the limit-surface scale
    ``m_target / m_body``, ``inv_c2`` ``1 / c^2`` (1/m^2). Integrates ``X' = R(theta) A J_c(s)^T f`` (centroid
    frame, the contact point moving with ``s``) and ``s' = rate``. Returns the scene body-frame poses
    ``(substeps + 1, N, 3)`` and the contact offsets ``(substeps + 1, N)`` (m) at every sub-step, the start
    included.
    """
    n = poses.shape[0]
    path = np.empty((substeps + 1, n, 3))
    offsets = np.empty((substeps + 1, n))
    h = dt / substeps
    k_om = scale * inv_c2
    for i in range(n):
        c, sn = math.cos(poses[i, 2]), math.sin(poses[i, 2])
        x = poses[i, 0] + c * cx - sn * cy  # the centroid frame's pose
        y = poses[i, 1] + sn * cx + c * cy
        th = poses[i, 2]
        f = faces[i]
        mx, my, tx, ty = mid[f, 0], mid[f, 1], tan[f, 0], tan[f, 1]
        nx, ny = -ty, tx  # the inward normal
        si, fn, ft, ri = inputs[i, 0], inputs[i, 1], inputs[i, 2], inputs[i, 3]
        fx, fy = scale * (fn * nx + ft * tx), scale * (fn * ny + ft * ty)  # body-frame force, constant
        for j in range(substeps + 1):
            c, sn = math.cos(th), math.sin(th)
            path[j, i, 0] = x - c * cx + sn * cy  # back to the scene body frame
            path[j, i, 1] = y - sn * cx - c * cy
            path[j, i, 2] = th
            offsets[j, i] = si
            if j == substeps:
                break
            px, py = mx + si * tx, my + si * ty
            om = k_om * (fn * (px * ny - py * nx) + ft * (px * ty - py * tx))
            x, y, th = x + h * (c * fx - sn * fy), y + h * (sn * fx + c * fy), th + h * om
            si = si + h * ri
    return path, offsets


@njit(cache=True)
def rod_positions(poses, faces, s, mid, tan, cx, cy, radius):
    """Rod axis in world (m), ``(N, 2)``: the contact point ``mid + s tan`` less ``radius`` (m) along the inward
    normal, for scene body-frame ``poses (N, 3)``, faces ``faces (N,)`` and offsets ``s (N,)`` (m); ``mid``,
    ``tan (F, 2)`` every face's midpoint and unit tangent (centroid frame, m), ``(cx, cy)`` the area centroid in
    the scene body frame (m)."""
    n = poses.shape[0]
    out = np.empty((n, 2))
    for i in range(n):
        f = faces[i]
        tx, ty = tan[f, 0], tan[f, 1]
        qx = mid[f, 0] + s[i] * tx + radius * ty  # the inward normal is (-ty, tx)
        qy = mid[f, 1] + s[i] * ty - radius * tx
        c, sn = math.cos(poses[i, 2]), math.sin(poses[i, 2])
        x = poses[i, 0] + c * cx - sn * cy
        y = poses[i, 1] + sn * cx + c * cy
        out[i, 0] = x + c * qx - sn * qy
        out[i, 1] = y + sn * qx + c * qy
    return out


KERNELS = (euler_rollout, rod_positions)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the argument types :mod:`.mechanics` passes."""
    pose, face, mid, tan = np.zeros((1, 3)), np.zeros(1, dtype=np.int64), np.zeros((1, 2)), np.array([[1.0, 0.0]])
    euler_rollout(pose, face, np.zeros((1, 4)), mid, tan, 0.0, 0.0, 1.0, 1.0, 0.05, 5)
    rod_positions(pose, face, np.zeros(1), mid, tan, 0.0, 0.0, 0.0075)
