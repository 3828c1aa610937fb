"""The pusher-slider model in the MPC's coordinates: continuous dynamics, their discrete linearisation, and
the rod velocity that realises an input.

State ``x = (X, Y, theta, s)``: the target's **centroid-frame** pose in ``world`` (m, m, rad; see
:meth:`ca3p_msgs_py.mechanics.PushedBody.centroid_pose`) and the contact offset ``s`` on the pushed face
(m, from the face midpoint along its tangent). Input ``u = (f_n, f_t, slide_rate)`` (normalised forces in
m/s, and ds/dt in m/s), as in docs/step_model.md. Dynamics (the suite's one model,
:mod:`ca3p_msgs_py.mechanics`): ``X' = R(theta) A J_c(s)^T f``, ``s' = slide_rate``; discretised with one
explicit Euler step of ``dt``. Pure numpy, no ROS.
"""

from __future__ import annotations

import numpy as np
from ca3p_msgs_py.mechanics import PushedBody

NX, NU = 4, 3  #: state (X, Y, theta, s) and input (f_n, f_t, slide_rate) sizes


def dynamics(body: PushedBody, face: int, x, u) -> np.ndarray:
    """Continuous dynamics ``x' = f(x, u)`` (..., 4) for states (..., 4) and inputs (..., 3)."""
    x, u = np.asarray(x, float), np.asarray(u, float)
    xi = body.twist(face, x[..., 3], u[..., 0], u[..., 1])
    c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
    return np.stack([c * xi[..., 0] - s * xi[..., 1], s * xi[..., 0] + c * xi[..., 1], xi[..., 2], u[..., 2]], -1)


def linearise(body: PushedBody, face: int, xs, us, dt: float, h: float = 1e-6):
    """Discrete Jacobians of ``x+ = x + dt f(x, u)`` about ``(xs, us)`` (N, 4), (N, 3).

    Returns ``A`` (N, 4, 4), ``B`` (N, 4, 3) and ``d`` (N, 4) = ``x_k + dt f(x_k, u_k)`` (the one-step
    prediction). Derivatives in ``theta`` and the inputs are exact (the twist is linear in the forces);
    the derivative in ``s`` is a central difference of the model's twist with step ``h`` (m).
    """
    xs, us = np.atleast_2d(np.asarray(xs, float)), np.atleast_2d(np.asarray(us, float))
    n = len(xs)
    s, th = xs[:, 3], xs[:, 2]
    c, sn = np.cos(th), np.sin(th)
    rot = np.stack([np.stack([c, -sn], -1), np.stack([sn, c], -1)], -2)  # (N, 2, 2)
    drot = np.stack([np.stack([-sn, -c], -1), np.stack([c, -sn], -1)], -2)
    # one vectorised twist call (the per-tick Python cost): at (s, u), s +- h, and the unit forces
    one, zero = np.ones(n), np.zeros(n)
    tw = body.twist(face, np.concatenate([s, s + h, s - h, s, s]),
                    np.concatenate([us[:, 0], us[:, 0], us[:, 0], one, zero]),
                    np.concatenate([us[:, 1], us[:, 1], us[:, 1], zero, one])).reshape(5, n, 3)
    xi, dxi_ds = tw[0], (tw[1] - tw[2]) / (2 * h)
    xi_n, xi_t = tw[3], tw[4]  # d xi / d f_n, d xi / d f_t
    jx = np.zeros((n, NX, NX))
    jx[:, 0:2, 2] = np.einsum("nij,nj->ni", drot, xi[:, :2])
    jx[:, 0:2, 3] = np.einsum("nij,nj->ni", rot, dxi_ds[:, :2])
    jx[:, 2, 3] = dxi_ds[:, 2]
    ju = np.zeros((n, NX, NU))
    ju[:, 0:2, 0] = np.einsum("nij,nj->ni", rot, xi_n[:, :2])
    ju[:, 0:2, 1] = np.einsum("nij,nj->ni", rot, xi_t[:, :2])
    ju[:, 2, 0] = xi_n[:, 2]
    ju[:, 2, 1] = xi_t[:, 2]
    ju[:, 3, 2] = 1.0
    A = np.eye(NX)[None] + dt * jx
    B = dt * ju
    f = np.stack([c * xi[:, 0] - sn * xi[:, 1], sn * xi[:, 0] + c * xi[:, 1], xi[:, 2], us[:, 2]], -1)
    d = xs + dt * f  # = xs + dt * dynamics(body, face, xs, us)
    return A, B, d


def rod_velocity_world(body: PushedBody, face: int, x, u) -> np.ndarray:
    """Rod velocity in ``world`` (m/s, (..., 2)) that realises input ``u`` at state ``x``.

    ``R(theta) (J_c A J_c^T f + slide_rate t)`` (docs/paper_notes.md#pushing-mechanics): the contact point's
    velocity in the slider frame (its rigid motion plus the slide along the face), rotated into ``world``; the rod
    axis is rigidly offset from the contact point along the normal, so it moves with it.
    """
    x, u = np.asarray(x, float), np.asarray(u, float)
    v = body.pusher_velocity(face, x[..., 3], u[..., 0], u[..., 1], u[..., 2])
    c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)
