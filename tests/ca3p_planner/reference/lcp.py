"""Linear complementarity problems: find ``z >= 0`` with ``w = M z + q >= 0`` and ``z . w = 0``.

The interaction model (docs/step_model.md step 3) builds small, nonsymmetric LCPs (friction rows make
``M`` indefinite). :func:`solve_lcp` runs a Fischer-Burmeister damped Newton method (Fischer 1995):
``phi(a, b) = sqrt(a^2 + b^2) - a - b`` on every pair ``(z_i, w_i)``, Newton steps on the generalised
Jacobian, Armijo line search on ``1/2 |Phi|^2``. When that stalls or stays above the tolerance it falls
back on Lemke's complementary pivoting and on a regularised retry (``M + eps I``), and returns the best.
Every candidate is polished on its active set (``M_BB z_B = -q_B``), which removes round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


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
    z = np.asarray(z, float)
    w = np.asarray(M, float) @ z + np.asarray(q, float)
    return float(np.max(np.abs(np.minimum(z, w)))) if len(z) else 0.0


def _check(M, q):
    M = np.asarray(M, float)
    q = np.asarray(q, float)
    if q.ndim != 1 or M.shape != (len(q), len(q)):
        raise ValueError(f"LCP needs M (n, n) and q (n,), got M {M.shape} and q {q.shape}")
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(q))):
        raise ValueError("LCP data M, q contain NaN or infinite values")
    return M, q


def _fb(z, w):
    """The Fischer-Burmeister residual ``phi(z, w)`` and ``r = sqrt(z^2 + w^2)``, which its Jacobian reuses."""
    r = np.sqrt(z * z + w * w)
    return r - z - w, r


def fb_newton(M, q, tol=1e-10, max_iter=50, z0=None):
    """Fischer-Burmeister damped Newton method. Returns ``(z, iterations, stalled)``."""
    n = len(q)
    z = np.maximum(np.zeros(n) if z0 is None else np.asarray(z0, float), 0.0)
    w = M @ z + q
    phi, r = _fb(z, w)
    psi = 0.5 * phi @ phi
    sigma, beta = 1e-4, 0.5
    kink = 1.0 / np.sqrt(2.0) - 1.0
    diag = np.diag_indices(n)
    history = []
    for it in range(1, max_iter + 1):
        res = float(np.max(np.abs(np.minimum(z, w))))
        if res < tol:
            return z, it - 1, False
        if res < 1e-5:  # near a solution: try to finish on the active set
            zp = polish(M, q, z)
            if lcp_residual(M, q, zp) < tol:
                return zp, it - 1, False
        history.append(res)
        if len(history) > 5 and res > 0.1 * history[-6]:
            return z, it - 1, True  # stagnating: less than 10x progress in 5 iterations
        degenerate = r < 1e-14
        # generalised Jacobian H = diag(a) + diag(b) M (De Luca-Facchinei-Kanzow choice at the kink)
        if degenerate.any():
            safe = np.where(degenerate, 1.0, r)
            a = np.where(degenerate, kink, z / safe - 1.0)
            b = np.where(degenerate, kink, w / safe - 1.0)
        else:
            a, b = z / r - 1.0, w / r - 1.0
        H = b[:, None] * M
        H[diag] += a
        grad = H.T @ phi
        try:
            d = np.linalg.solve(H, -phi)
            if not np.all(np.isfinite(d)) or grad @ d > -1e-12 * math.sqrt((d @ d) * (grad @ grad)):
                raise np.linalg.LinAlgError
        except np.linalg.LinAlgError:
            d = -grad  # steepest descent on psi
        slope = grad @ d
        t = 1.0
        while True:
            zt = z + t * d
            wt = M @ zt + q
            pt, rt = _fb(zt, wt)
            psit = 0.5 * pt @ pt
            if psit <= psi + sigma * t * slope or t < 1e-9:
                break
            t *= beta
        if t < 1e-9:
            return z, it, True
        z, w, phi, psi, r = zt, wt, pt, psit, rt
    return z, max_iter, lcp_residual(M, q, z) >= tol


def polish(M, q, z):
    """Active-set polish: solve ``M_BB z_B = -q_B`` on the basis ``B = {z_i > w_i}`` guessed from ``z``.

    A singular ``M_BB`` (e.g. redundant friction at two sticking points) gets the least-squares solution
    nearest ``z``. Returns the polished ``z``, clipped to be non-negative.
    """
    w = M @ z + q
    basic = (z > w) & (z > 1e-12)
    out = np.zeros_like(z)
    if np.any(basic):
        mbb = M[np.ix_(basic, basic)]
        rhs = -q[basic] - mbb @ z[basic]
        out[basic] = z[basic] + np.linalg.lstsq(mbb, rhs, rcond=1e-12)[0]
    return np.maximum(out, 0.0)


def lemke(M, q, max_pivots=None, tol=1e-12):
    """Lemke's complementary pivoting with covering vector 1. Returns ``(z, pivots, ok)``."""
    n = len(q)
    if np.all(q >= 0):
        return np.zeros(n), 0, True
    max_pivots = 50 * (n + 1) if max_pivots is None else max_pivots
    # tableau rows: w - M z - 1 z0 = q ; columns w (0..n-1), z (n..2n-1), z0 (2n), rhs (2n+1)
    T = np.hstack([np.eye(n), -M, -np.ones((n, 1)), q[:, None]])
    basis = list(range(n))
    z0 = 2 * n

    def pivot(r, c):
        T[r] /= T[r, c]
        col = T[:, c].copy()
        col[r] = 0.0
        T[:] -= col[:, None] * T[r]

    r = int(np.argmin(q))
    pivot(r, z0)
    leaving, basis[r] = basis[r], z0
    for k in range(1, max_pivots + 1):
        entering = leaving + n if leaving < n else leaving - n
        col = T[:, entering]
        pos = col > tol
        if not np.any(pos):
            return None, k, False  # secondary ray
        ratios = np.where(pos, T[:, -1] / np.where(pos, col, 1.0), np.inf)
        best = ratios.min()
        ties = np.flatnonzero(ratios <= best + 1e-12 * max(1.0, abs(best)))
        z0_rows = [i for i in ties if basis[i] == z0]
        r = z0_rows[0] if z0_rows else int(ties[np.argmax(col[ties])])
        pivot(r, entering)
        leaving, basis[r] = basis[r], entering
        if leaving == z0:
            z = np.zeros(n)
            for i, v in enumerate(basis):
                if n <= v < 2 * n:
                    z[v - n] = max(T[i, -1], 0.0)
            return z, k, True
    return None, max_pivots, False


def solve_lcp(M, q, tol: float = 1e-10, max_iter: int = 50) -> LcpResult:
    """Solve the LCP ``(M, q)``: FB damped Newton, then Lemke and a regularised retry if needed.

    Returns the candidate with the smallest residual (``method`` says which). ``tol`` is the target of
    :func:`lcp_residual`; ``max_iter`` bounds the Newton iterations of each Newton run.
    """
    M, q = _check(M, q)
    n = len(q)
    if n == 0 or np.all(q >= 0):
        z = np.zeros(n)
        return LcpResult(z, q.copy(), 0.0, "trivial", 0)
    z, it, stalled = fb_newton(M, q, tol, max_iter)
    best = LcpResult(z, M @ z + q, lcp_residual(M, q, z), "fb_newton", it)
    if best.residual >= tol:
        zp = polish(M, q, z)
        res = lcp_residual(M, q, zp)
        if res < best.residual:
            best = LcpResult(zp, M @ zp + q, res, "fb_newton", it)
    if best.residual < tol:
        return best
    zl, pivots, ok = lemke(M, q)
    if ok:
        zp = polish(M, q, zl)  # removes the pivoting's round-off
        zl = zp if lcp_residual(M, q, zp) <= lcp_residual(M, q, zl) else zl
        cand = LcpResult(zl, M @ zl + q, lcp_residual(M, q, zl), "lemke", pivots)
        if cand.residual < best.residual:
            best = cand
        if best.residual < tol:
            return best
    scale = max(1.0, float(np.abs(M).max()))
    for eps in (1e-8, 1e-6, 1e-4):
        zr, itr, _ = fb_newton(M + eps * scale * np.eye(n), q, tol, max_iter, z0=best.z)
        zr, itp, _ = fb_newton(M, q, tol, max_iter, z0=zr)
        zp = polish(M, q, zr)
        zr = zp if lcp_residual(M, q, zp) <= lcp_residual(M, q, zr) else zr
        cand = LcpResult(zr, M @ zr + q, lcp_residual(M, q, zr), "regularised", itr + itp)
        if cand.residual < best.residual:
            best = cand
        if best.residual < tol:
            break
    return best
