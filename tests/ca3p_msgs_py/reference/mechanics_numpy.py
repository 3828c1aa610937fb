"""The numpy pusher-slider rollout and rod position that :mod:`ca3p_msgs_py.mechanics_kernels` replaced.

Kept as the tests' reference: plain functions of a :class:`ca3p_msgs_py.mechanics.PushedBody` (its
``centroid_pose``, ``body_pose``, ``contact_point`` and face arrays), with the same arguments and results as
the methods ``rollout_path`` and ``rod_position`` had. Units and frames as in :mod:`ca3p_msgs_py.mechanics`.
"""

from __future__ import annotations

import math

import numpy as np
from ca3p_msgs_py.arrays import stack_last
from ca3p_msgs_py.mechanics import ROD_RADIUS, STEP_TIME, SUBSTEPS


def rollout_path(body, pose, face, s, f_n, f_t, slide_rate, dt: float = STEP_TIME, substeps: int = SUBSTEPS):
    """Every sub-step of the free motion: ``(poses (substeps+1, ..., 3), s (substeps+1, ...))``."""
    if np.ndim(pose) == 1 and all(np.ndim(v) == 0 for v in (face, s, f_n, f_t, slide_rate)):
        x0 = tuple(float(v) for v in body.centroid_pose(pose))  # one input: plain floats, math.cos
        (mx, my), (tx, ty) = body._mid[face].tolist(), body._tan[face].tolist()
        xs, ss = _euler(body, x0, (mx, my, tx, ty), float(s), float(f_n), float(f_t), float(slide_rate), dt,
                        substeps, math.cos, math.sin)
        return body.body_pose(np.array(xs)), ss
    x0 = body.centroid_pose(pose)
    face = np.asarray(face, int)
    s, f_n, f_t, rate = (np.asarray(v, float) for v in (s, f_n, f_t, slide_rate))
    shape = np.broadcast_shapes(x0.shape[:-1], face.shape, s.shape, f_n.shape, f_t.shape, rate.shape)
    mid, tan = body._mid[face], body._tan[face]
    xs, ss = _euler(body, (x0[..., 0], x0[..., 1], x0[..., 2]), (mid[..., 0], mid[..., 1], tan[..., 0], tan[..., 1]),
                    s, f_n, f_t, rate, dt, substeps, np.cos, np.sin)
    poses = np.empty((substeps + 1,) + shape + (3,))
    offsets = np.empty((substeps + 1,) + shape)
    for i, (x, s_i) in enumerate(zip(xs, ss)):
        poses[i, ..., 0], poses[i, ..., 1], poses[i, ..., 2] = x
        offsets[i] = s_i
    return body.body_pose(poses), offsets


def _euler(body, x0, face_frame, s, f_n, f_t, rate, dt, substeps, cos, sin):
    """Explicit Euler sub-steps of ``X' = R(theta) A J_c(s)^T f``, ``s' = rate`` from the centroid pose ``x0``,
    component by component; ``face_frame = (mid_x, mid_y, tan_x, tan_y)`` of the pushed face (centroid frame)."""
    mx, my, tx, ty = face_frame
    nx, ny = -ty, tx  # the inward normal
    k, ic2 = body.scale, 1.0 / body.c**2
    fx, fy = k * (f_n * nx + f_t * tx), k * (f_n * ny + f_t * ty)  # body-frame force, constant
    h = dt / substeps
    x, y, th = x0
    xs, ss = [x0], [s]
    for _ in range(substeps):
        px, py = mx + s * tx, my + s * ty
        om = k * ic2 * (f_n * (px * ny - py * nx) + f_t * (px * ty - py * tx))
        c, sn = cos(th), sin(th)
        x, y, th = x + h * (c * fx - sn * fy), y + h * (sn * fx + c * fy), th + h * om
        s = s + h * rate
        xs.append((x, y, th))
        ss.append(s)
    return xs, ss


def rod_position(body, pose, face, s) -> np.ndarray:
    """Rod axis in world (m): contact point ``- ROD_RADIUS n``, for a scene body-frame ``pose``."""
    if np.ndim(pose) == 1 and np.ndim(face) == 0 and np.ndim(s) == 0:
        (mx, my), (tx, ty) = body._mid[face], body._tan[face]
        qx, qy = mx + s * tx + ROD_RADIUS * ty, my + s * ty - ROD_RADIUS * tx  # n = (-ty, tx)
        x, y, th = body.centroid_pose(pose)
        c, sn = math.cos(th), math.sin(th)
        return np.array([x + c * qx - sn * qy, y + sn * qx + c * qy])
    q = body.contact_point(face, s) - ROD_RADIUS * body._nrm[face]
    x = body.centroid_pose(pose)
    c, sn = np.cos(x[..., 2]), np.sin(x[..., 2])
    return stack_last(x[..., 0] + c * q[..., 0] - sn * q[..., 1], x[..., 1] + sn * q[..., 0] + c * q[..., 1])
