"""Contact LCP kernels: assemble and solve the quasi-static multi-contact LCP of one step from contact arrays.

World frame, metres, seconds; forces normalised (m/s) as in :mod:`ca3p_msgs_py.mechanics`. The model is the
one :mod:`ca3p_planner.contact_lcp` documents. Its inputs here are arrays instead of objects:

- contacts ``k = 0..nc-1``: body indices ``a[k]``, ``b[k]`` (int64, rows of the body arrays), world
  ``points`` (nc, 2), unit ``normals`` (nc, 2) from a into b, ``gaps`` (nc,) m, friction ``mu`` (nc,);
- bodies ``i = 0..nb-1``: world ``centres`` (nb, 2) (centroids), ``unknown[i]`` (int64, 1: the twist is
  unknown and ``A[i]`` (3, 3) its limit surface; 0: the twist is prescribed, ``twists[i]`` (3,) m/s, m/s,
  rad/s). Unknown bodies take the LCP's columns in body order.

Products are BLAS calls of the same shapes as the numpy code's (``J @ A_blk @ J.T`` and so on).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .lcp import INFEASIBLE, solve_lcp


@njit(cache=True)
def build_lcp(a, b, points, normals, gaps, mu, centres, unknown, A, twists, dt):
    """The LCP of the contacts (see the module docstring) over ``dt`` (s): ``(M (4nc, 4nc), q (4nc,),
    J (2nc, 3nu), A_blk (3nu, 3nu), v0 (2nc,))``; ``J`` maps unknown twists to relative contact velocities
    ``(n, t)`` of b with respect to a, ``v0`` is the prescribed bodies' share."""
    nc, nb = len(a), len(centres)
    col = np.full(nb, -1, np.int64)
    nu = 0
    for i in range(nb):
        if unknown[i]:
            col[i] = nu
            nu += 1
    J = np.zeros((2 * nc, 3 * nu))
    v0 = np.zeros(2 * nc)
    rows = np.empty((2, 3))
    for k in range(nc):
        nx, ny = normals[k, 0], normals[k, 1]
        tx, ty = ny, -nx
        for body, sign in ((a[k], -1.0), (b[k], 1.0)):
            rx, ry = points[k, 0] - centres[body, 0], points[k, 1] - centres[body, 1]
            rows[0, 0], rows[0, 1], rows[0, 2] = sign * nx, sign * ny, sign * (rx * ny - ry * nx)
            rows[1, 0], rows[1, 1], rows[1, 2] = sign * tx, sign * ty, sign * (rx * ty - ry * tx)
            if unknown[body]:
                c = 3 * col[body]
                for r in range(2):
                    for j in range(3):
                        J[2 * k + r, c + j] += rows[r, j]
            else:
                v = np.dot(rows, twists[body])
                v0[2 * k] += v[0]
                v0[2 * k + 1] += v[1]
    A_blk = np.zeros((3 * nu, 3 * nu))
    for i in range(nb):
        if unknown[i]:
            A_blk[3 * col[i]:3 * col[i] + 3, 3 * col[i]:3 * col[i] + 3] = A[i]
    G = np.zeros((2 * nc, 2 * nc))  # relative velocity per unit force
    if nu > 0 and nc > 0:
        G = np.dot(np.dot(J, A_blk), J.T)
    # per contact, velocity rows (v_n, v_t, -v_t, 0) and force columns z -> (f_n, f_t+ - f_t-)
    M = np.zeros((4 * nc, 4 * nc))
    q = np.zeros(4 * nc)
    for k in range(nc):
        for l in range(nc):
            for r in range(2):
                g_n, g_t = G[2 * k + r, 2 * l], G[2 * k + r, 2 * l + 1]
                M[4 * k + r, 4 * l], M[4 * k + r, 4 * l + 1], M[4 * k + r, 4 * l + 2] = g_n, g_t, -g_t
            M[4 * k + 2, 4 * l], M[4 * k + 2, 4 * l + 1] = -M[4 * k + 1, 4 * l], -M[4 * k + 1, 4 * l + 1]
            M[4 * k + 2, 4 * l + 2], M[4 * k + 2, 4 * l + 3] = -M[4 * k + 1, 4 * l + 2], -M[4 * k + 1, 4 * l + 3]
        q[4 * k], q[4 * k + 1], q[4 * k + 2] = v0[2 * k], v0[2 * k + 1], -v0[2 * k + 1]
    for k in range(nc):
        i = 4 * k
        M[i + 1, i + 3] += 1.0  # + lambda on both tangential rows
        M[i + 2, i + 3] += 1.0
        M[i + 3, i] += mu[k]  # mu f_n - f_t+ - f_t- (the friction cone row)
        M[i + 3, i + 1] += -1.0
        M[i + 3, i + 2] += -1.0
        q[i] += gaps[k] / dt
    return M, q, J, A_blk, v0


@njit(cache=True)
def solve_contacts(a, b, points, normals, gaps, mu, centres, unknown, A, twists, dt, tol, max_iter):
    """Build (:func:`build_lcp`) and solve the step's LCP (:func:`~ca3p_planner.kernels.lcp.solve_lcp` with
    ``tol``, ``max_iter``). A contact between two prescribed bodies that closes faster than its gap allows
    (by more than 1e-9 m/s) makes the LCP infeasible: the solver is not run (method ``INFEASIBLE``, z = 0).

    Returns ``(M, q, z, w, residual, method, iterations, forces (nc, 2), xi (nu, 3), v_rel (nc, 2))``:
    contact forces ``(f_n, f_t)`` on body b, the unknown bodies' world twists in body order, and the
    relative velocities of b with respect to a along ``(n, t)``."""
    M, q, J, A_blk, v0 = build_lcp(a, b, points, normals, gaps, mu, centres, unknown, A, twists, dt)
    nc = len(a)
    violation = -np.inf
    for k in range(nc):
        free = True
        for r in range(2):
            for j in range(J.shape[1]):
                if J[2 * k + r, j] != 0.0:
                    free = False
        if free and -q[4 * k] > violation:
            violation = -q[4 * k]
    if violation > 1e-9:
        z, w, residual, method, iterations = np.zeros(len(q)), q.copy(), violation, INFEASIBLE, 0
    else:
        z, w, residual, method, iterations = solve_lcp(M, q, tol, max_iter)
    f = np.empty((nc, 2))
    for k in range(nc):
        f[k, 0], f[k, 1] = z[4 * k], z[4 * k + 1] - z[4 * k + 2]
    xi = np.zeros(J.shape[1])
    v_rel = v0.copy()
    if J.size > 0:
        xi = np.dot(np.dot(A_blk, J.T), f.reshape(-1))
        v_rel += np.dot(J, xi)
    v_rel = v_rel.reshape(-1, 2)
    return M, q, z, w, residual, method, iterations, f, xi.reshape(-1, 3), v_rel


KERNELS = (build_lcp, solve_contacts)


def warm_up() -> None:
    """Compile (or load) both kernels for the planner's argument types, on a pusher-target-fixed body problem."""
    a = np.array([0, 1], np.int64)
    b = np.array([1, 2], np.int64)
    points = np.array([[-0.05, 0.0], [0.05, 0.0]])
    normals = np.array([[1.0, 0.0], [1.0, 0.0]])
    gaps, mu = np.zeros(2), np.array([0.3, 0.4])
    centres = np.array([[-0.05, 0.0], [0.0, 0.0], [0.1, 0.0]])
    unknown = np.array([0, 1, 0], np.int64)
    A = np.zeros((3, 3, 3))
    A[1] = np.diag([1.0, 1.0, 1e3])
    twists = np.zeros((3, 3))
    twists[0, 0] = 0.05
    build_lcp(a, b, points, normals, gaps, mu, centres, unknown, A, twists, 0.05)
    solve_contacts(a, b, points, normals, gaps, mu, centres, unknown, A, twists, 0.05, 1e-10, 50)
