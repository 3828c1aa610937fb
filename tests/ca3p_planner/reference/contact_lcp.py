"""The quasi-static multi-contact LCP of one step (docs/step_model.md step 3), in the world frame.

Bodies are numbered: :data:`PUSHER` (-1), the target (0) and obstacles ``1..M`` (scene order + 1).
A contact joins body ``a`` to body ``b`` at a world point with a unit ``normal`` pointing from ``a``
into ``b`` (the direction ``b`` is pushed) and the tangent ``t = rot(-90 deg) normal``; the force on ``b``
is ``f_n n + (f_t+ - f_t-) t``, on ``a`` its opposite. Each *unknown* body moves with the world twist
``xi_b = A_b sum_k (+-J_bk)^T f_k`` about its centroid (the limit-surface matrix is rotation invariant
because its force block is isotropic); a *prescribed* body moves with a given world twist (the pusher:
its point velocity; a fixed body: zero; the one-way target: its free motion).

Per contact, unknowns ``z = (f_n, f_t+, f_t-, lambda) >= 0`` and rows ``w = M z + q >= 0``, ``z . w = 0``:
normal separating velocity ``+ gap / dt``; tangential relative velocity ``+ lambda``; its negative
``+ lambda``; ``mu f_n - f_t+ - f_t-``. Forces are normalised (m/s) as in :mod:`ca3p_msgs_py.mechanics`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from lcp import LcpResult, solve_lcp

PUSHER = -1
TARGET = 0


@dataclass(frozen=True, eq=False)
class Contact:
    """One contact point: bodies ``a`` -> ``b``, world ``point`` (m), unit ``normal`` a->b, ``gap`` (m), ``mu``."""

    a: int
    b: int
    point: np.ndarray
    normal: np.ndarray
    gap: float
    mu: float

    @property
    def tangent(self) -> np.ndarray:
        return np.array([self.normal[1], -self.normal[0]])


@dataclass(frozen=True, eq=False)
class BodyState:
    """A body in the LCP: world ``centre`` (centroid, m); ``A`` (3, 3) if unknown, else ``twist`` (3,)."""

    centre: np.ndarray
    A: np.ndarray | None = None
    twist: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class ContactSolution:
    """Result of :func:`solve_contacts`: world ``twists`` of the unknown bodies (by id), contact
    ``forces`` (nc, 2) as ``(f_n, f_t)`` on body ``b``, relative velocities ``v_rel`` (nc, 2) of ``b``
    with respect to ``a`` along ``(n, t)``, and the LCP data and ``result`` (``method`` ``'infeasible'``
    when two prescribed bodies close faster than their gap allows; the solver is then not run)."""

    twists: dict
    forces: np.ndarray
    v_rel: np.ndarray
    M: np.ndarray
    q: np.ndarray
    result: LcpResult


def _rows(centre, point, normal):
    """World contact Jacobian rows ``[[n, r x n], [t, r x t]]`` (2, 3) with ``r = point - centre``."""
    r = point - centre
    t = np.array([normal[1], -normal[0]])
    return np.array([[normal[0], normal[1], r[0] * normal[1] - r[1] * normal[0]],
                     [t[0], t[1], r[0] * t[1] - r[1] * t[0]]])


def build_lcp(contacts: list[Contact], bodies: dict[int, BodyState], dt: float):
    """Assemble ``(M, q, J, A_blk, unknown_ids, v0)`` of the LCP (see the module docstring).

    ``J`` (2nc, 3nu) maps unknown twists to relative contact velocities ``(n, t)``, ``v0`` (2nc,) the
    prescribed bodies' share, ``A_blk`` (3nu, 3nu) the stacked limit surfaces.
    """
    unknown = [i for i in sorted(bodies) if bodies[i].A is not None]
    col = {b: k for k, b in enumerate(unknown)}
    nc, nu = len(contacts), len(unknown)
    J = np.zeros((2 * nc, 3 * nu))
    v0 = np.zeros(2 * nc)
    for k, c in enumerate(contacts):
        for body, sign in ((c.a, -1.0), (c.b, 1.0)):
            st = bodies[body]
            rows = sign * _rows(st.centre, c.point, c.normal)
            if st.A is not None:
                J[2 * k:2 * k + 2, 3 * col[body]:3 * col[body] + 3] += rows
            elif st.twist is not None:
                v0[2 * k:2 * k + 2] += rows @ st.twist
    A_blk = np.zeros((3 * nu, 3 * nu))
    for k, b in enumerate(unknown):
        A_blk[3 * k:3 * k + 3, 3 * k:3 * k + 3] = bodies[b].A
    G = J @ A_blk @ J.T  # relative velocity per unit force, (2nc, 2nc)
    # per contact, velocity rows (v_n, v_t, -v_t, 0) and force columns z -> (f_n, f_t+ - f_t-)
    GW = np.zeros((2 * nc, 4 * nc))
    GW[:, 0::4], GW[:, 1::4], GW[:, 2::4] = G[:, 0::2], G[:, 1::2], -G[:, 1::2]
    M = np.zeros((4 * nc, 4 * nc))
    M[0::4], M[1::4], M[2::4] = GW[0::2], GW[1::2], -GW[1::2]
    q = np.zeros(4 * nc)
    q[0::4], q[1::4], q[2::4] = v0[0::2], v0[1::2], -v0[1::2]
    for k, c in enumerate(contacts):
        i = 4 * k
        M[i + 1, i + 3] += 1.0  # + lambda on both tangential rows
        M[i + 2, i + 3] += 1.0
        M[i + 3, i:i + 3] += [c.mu, -1.0, -1.0]  # mu f_n - f_t+ - f_t- (the friction cone row)
        q[i] += c.gap / dt
    return M, q, J, A_blk, unknown, v0


def solve_contacts(contacts: list[Contact], bodies: dict[int, BodyState], dt: float) -> ContactSolution:
    """Build and solve the step's LCP; return the unknown bodies' world twists and the contact forces."""
    M, q, J, A_blk, unknown, v0 = build_lcp(contacts, bodies, dt)
    # a contact between two prescribed bodies (one-way target and a fixed body) that closes faster than
    # its gap allows has no solution: report it without running the solver
    free = ~np.any(J.reshape(len(contacts), 2, -1) != 0.0, axis=(1, 2)) if J.size else np.ones(len(contacts), bool)
    violation = -q[0::4][free]
    if violation.size and violation.max() > 1e-9:
        z = np.zeros(len(q))
        res = LcpResult(z, q.copy(), float(violation.max()), "infeasible", 0)
    else:
        res = solve_lcp(M, q)
    z = res.z.reshape(-1, 4)
    f = np.stack([z[:, 0], z[:, 1] - z[:, 2]], axis=1)
    xi = A_blk @ J.T @ f.reshape(-1)
    twists = {b: xi[3 * k:3 * k + 3] for k, b in enumerate(unknown)}
    v_rel = (J @ xi + v0).reshape(-1, 2)
    return ContactSolution(twists, f, v_rel, M, q, res)
