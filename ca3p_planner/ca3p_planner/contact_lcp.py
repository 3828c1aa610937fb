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

from .kernels import contact_lcp as kc
from .kernels.lcp import METHODS
from .lcp import LcpResult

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


def _arrays(contacts: list[Contact], bodies: dict[int, BodyState]):
    """The kernels' inputs (:mod:`ca3p_planner.kernels.contact_lcp`) and the unknown body ids, in body order."""
    ids = sorted(bodies)
    row = {b: i for i, b in enumerate(ids)}
    nc, nb = len(contacts), len(ids)
    a = np.array([row[c.a] for c in contacts], np.int64)
    b = np.array([row[c.b] for c in contacts], np.int64)
    points = np.array([c.point for c in contacts], float).reshape(nc, 2)
    normals = np.array([c.normal for c in contacts], float).reshape(nc, 2)
    gaps = np.array([c.gap for c in contacts], float).reshape(nc)
    mu = np.array([c.mu for c in contacts], float).reshape(nc)
    centres = np.array([bodies[i].centre for i in ids], float).reshape(nb, 2)
    unknown = np.array([bodies[i].A is not None for i in ids], np.int64)
    A = np.zeros((nb, 3, 3))
    twists = np.zeros((nb, 3))
    for k, i in enumerate(ids):
        if bodies[i].A is not None:
            A[k] = bodies[i].A
        elif bodies[i].twist is not None:
            twists[k] = bodies[i].twist
    return (a, b, points, normals, gaps, mu, centres, unknown, A, twists), [i for i in ids if bodies[i].A is not None]


def build_lcp(contacts: list[Contact], bodies: dict[int, BodyState], dt: float):
    """Assemble ``(M, q, J, A_blk, unknown_ids, v0)`` of the LCP (see the module docstring).

    ``J`` (2nc, 3nu) maps unknown twists to relative contact velocities ``(n, t)``, ``v0`` (2nc,) the
    prescribed bodies' share, ``A_blk`` (3nu, 3nu) the stacked limit surfaces.
    """
    args, unknown = _arrays(contacts, bodies)
    M, q, J, A_blk, v0 = kc.build_lcp(*args, float(dt))
    return M, q, J, A_blk, unknown, v0


def solve_contacts(contacts: list[Contact], bodies: dict[int, BodyState], dt: float) -> ContactSolution:
    """Build and solve the step's LCP; return the unknown bodies' world twists and the contact forces."""
    args, unknown = _arrays(contacts, bodies)
    M, q, z, w, residual, method, iterations, f, xi, v_rel = kc.solve_contacts(*args, float(dt), 1e-10, 50)
    res = LcpResult(z, w, float(residual), METHODS[method], int(iterations))
    return ContactSolution({b: xi[k] for k, b in enumerate(unknown)}, f, v_rel, M, q, res)
