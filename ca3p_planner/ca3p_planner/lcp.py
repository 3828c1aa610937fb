"""Linear complementarity problems: find ``z >= 0`` with ``w = M z + q >= 0`` and ``z . w = 0``.

The interaction model (docs/step_model.md step 3) builds small, nonsymmetric LCPs (friction rows make
``M`` indefinite). :func:`solve_lcp` runs a Fischer-Burmeister damped Newton method (Fischer 1995):
``phi(a, b) = sqrt(a^2 + b^2) - a - b`` on every pair ``(z_i, w_i)``, Newton steps on the generalised
Jacobian, Armijo line search on ``1/2 |Phi|^2``. When that stalls or stays above the tolerance it falls
back on Lemke's complementary pivoting and on a regularised retry (``M + eps I``), and returns the best.
Every candidate is polished on its active set (``M_BB z_B = -q_B``), which removes round-off. The
algorithms run as compiled kernels (:mod:`ca3p_planner.kernels.lcp`); these are their Python entry points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import lcp as kl


@dataclass(frozen=True, eq=False)
class LcpResult:
    """An LCP solution: ``z``, ``w = M z + q``, ``residual`` = :func:`lcp_residual`, the ``method`` that
    produced it (``'trivial'``, ``'fb_newton'``, ``'lemke'`` or ``'regularised'``), and ``iterations``
    (Newton iterations or pivots of that method)."""

    z: np.ndarray
    w: np.ndarray
    residual: float
    method: str
    iterations: int


def lcp_residual(M, q, z) -> float:
    """Complementarity residual ``max_i |min(z_i, w_i)|`` with ``w = M z + q`` (0 at a solution)."""
    M, q = _check(M, q)
    return float(kl.lcp_residual(M, q, _vec(z)))


def _check(M, q):
    M = np.ascontiguousarray(M, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    if q.ndim != 1 or M.shape != (len(q), len(q)):
        raise ValueError(f"LCP needs M (n, n) and q (n,), got M {M.shape} and q {q.shape}")
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(q))):
        raise ValueError("LCP data M, q contain NaN or infinite values")
    return M, q


def _vec(z) -> np.ndarray:
    return np.ascontiguousarray(z, dtype=np.float64)


def fb_newton(M, q, tol=1e-10, max_iter=50, z0=None):
    """Fischer-Burmeister damped Newton method. Returns ``(z, iterations, stalled)``."""
    M, q = _check(M, q)
    z, it, stalled = kl.fb_newton(M, q, float(tol), int(max_iter), np.zeros(len(q)) if z0 is None else _vec(z0))
    return z, int(it), bool(stalled)


def polish(M, q, z):
    """Active-set polish: solve ``M_BB z_B = -q_B`` on the basis ``B = {z_i > w_i}`` guessed from ``z``.

    A singular ``M_BB`` (e.g. redundant friction at two sticking points) gets the least-squares solution
    nearest ``z``. Returns the polished ``z``, clipped to be non-negative.
    """
    M, q = _check(M, q)
    return kl.polish(M, q, _vec(z))


def lemke(M, q, max_pivots=None, tol=1e-12):
    """Lemke's complementary pivoting with covering vector 1. Returns ``(z, pivots, ok)`` (``z`` None if not ok)."""
    M, q = _check(M, q)
    z, pivots, ok = kl.lemke(M, q, -1 if max_pivots is None else int(max_pivots), float(tol))
    return (z if ok else None), int(pivots), bool(ok)


def solve_lcp(M, q, tol: float = 1e-10, max_iter: int = 50) -> LcpResult:
    """Solve the LCP ``(M, q)``: FB damped Newton, then Lemke and a regularised retry if needed.

    Returns the candidate with the smallest residual (``method`` says which). ``tol`` is the target of
    :func:`lcp_residual`; ``max_iter`` bounds the Newton iterations of each Newton run.
    """
    M, q = _check(M, q)
    z, w, residual, method, iterations = kl.solve_lcp(M, q, float(tol), int(max_iter))
    return LcpResult(z, w, float(residual), kl.METHODS[method], int(iterations))
