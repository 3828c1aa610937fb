"""LCP kernels: find ``z >= 0`` with ``w = M z + q >= 0`` and ``z . w = 0`` for one small dense problem.

``M`` is ``(n, n)`` and ``q`` ``(n,)``, C-contiguous float64; the step model's LCPs are in normalised force
units (m/s) but nothing here depends on units. The algorithms are those :mod:`ca3p_planner.lcp` documents
(Fischer-Burmeister damped Newton, active-set polish, Lemke's pivoting, the regularised retry), operation
for operation: the same BLAS/LAPACK calls (``dot``, ``gesv``, ``gelsd``) where the numpy code made them, so
the results match it to round-off. Methods are returned as codes (:data:`METHODS` names them).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: ``solve_lcp``'s method codes, by index.
METHODS = ("trivial", "fb_newton", "lemke", "regularised", "infeasible")
TRIVIAL, FB_NEWTON, LEMKE, REGULARISED, INFEASIBLE = range(5)


@njit(cache=True)
def lcp_residual(M, q, z):
    """Complementarity residual ``max_i |min(z_i, w_i)|``, ``w = M z + q`` (0 at a solution); ``M (n, n)``."""
    n = len(z)
    if n == 0:
        return 0.0
    return np.max(np.abs(np.minimum(z, np.dot(M, z) + q)))


@njit(cache=True)
def polish(M, q, z):
    """Active-set polish: least-squares solve of ``M_BB dz = -q_B - M_BB z_B`` on ``B = {z_i > w_i, z_i > 1e-12}``
    (``rcond`` 1e-12), then ``max(z, 0)``. ``(n,)`` out; zero outside ``B``."""
    n = len(z)
    w = np.dot(M, z) + q
    idx = np.empty(n, np.int64)
    k = 0
    for i in range(n):
        if z[i] > w[i] and z[i] > 1e-12:
            idx[k] = i
            k += 1
    out = np.zeros(n)
    if k > 0:
        mbb = np.empty((k, k))
        zb = np.empty(k)
        for a in range(k):
            zb[a] = z[idx[a]]
            for b in range(k):
                mbb[a, b] = M[idx[a], idx[b]]
        rhs = np.empty(k)
        mz = np.dot(mbb, zb)
        for a in range(k):
            rhs[a] = -q[idx[a]] - mz[a]
        dz = np.linalg.lstsq(mbb, rhs, rcond=1e-12)[0]
        for a in range(k):
            out[idx[a]] = zb[a] + dz[a]
    return np.maximum(out, 0.0)


@njit(cache=True)
def _fb(z, w):
    """Fischer-Burmeister ``phi(z, w) = r - z - w`` and ``r = sqrt(z^2 + w^2)``, elementwise ``(n,)``."""
    r = np.sqrt(z * z + w * w)
    return r - z - w, r


@njit(cache=True)
def _newton_direction(H, phi, grad):
    """Newton step ``H d = -phi``; ``ok`` False when ``H`` is singular, ``d`` not finite or not a descent."""
    try:
        d = np.linalg.solve(H, -phi)
    except Exception:  # singular H: LinAlgError
        return phi, False
    if not np.all(np.isfinite(d)):
        return d, False
    if np.dot(grad, d) > -1e-12 * math.sqrt(np.dot(d, d) * np.dot(grad, grad)):
        return d, False
    return d, True


@njit(cache=True)
def fb_newton(M, q, tol, max_iter, z0):
    """Fischer-Burmeister damped Newton from ``max(z0, 0)`` (``z0`` (n,)). Returns ``(z, iterations, stalled)``."""
    n = len(q)
    z = np.maximum(z0, 0.0)
    w = np.dot(M, z) + q
    phi, r = _fb(z, w)
    psi = 0.5 * np.dot(phi, phi)
    sigma, beta = 1e-4, 0.5
    kink = 1.0 / np.sqrt(2.0) - 1.0
    history = np.empty(max_iter)
    for it in range(1, max_iter + 1):
        res = np.max(np.abs(np.minimum(z, w)))
        if res < tol:
            return z, it - 1, False
        if res < 1e-5:  # near a solution: try to finish on the active set
            zp = polish(M, q, z)
            if lcp_residual(M, q, zp) < tol:
                return zp, it - 1, False
        history[it - 1] = res
        if it > 5 and res > 0.1 * history[it - 6]:
            return z, it - 1, True  # stagnating: less than 10x progress in 5 iterations
        # generalised Jacobian H = diag(a) + diag(b) M (De Luca-Facchinei-Kanzow choice at the kink)
        a = np.empty(n)
        b = np.empty(n)
        for i in range(n):
            if r[i] < 1e-14:
                a[i], b[i] = kink, kink
            else:
                a[i], b[i] = z[i] / r[i] - 1.0, w[i] / r[i] - 1.0
        H = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                H[i, j] = b[i] * M[i, j]
            H[i, i] += a[i]
        grad = np.dot(H.T, phi)
        d, ok = _newton_direction(H, phi, grad)
        if not ok:
            d = -grad  # steepest descent on psi
        slope = np.dot(grad, d)
        t = 1.0
        while True:
            zt = z + t * d
            wt = np.dot(M, zt) + q
            pt, rt = _fb(zt, wt)
            psit = 0.5 * np.dot(pt, pt)
            if psit <= psi + sigma * t * slope or t < 1e-9:
                break
            t *= beta
        if t < 1e-9:
            return z, it, True
        z, w, phi, psi, r = zt, wt, pt, psit, rt
    return z, max_iter, lcp_residual(M, q, z) >= tol


@njit(cache=True)
def lemke(M, q, max_pivots, tol):
    """Lemke's complementary pivoting with covering vector 1; ``max_pivots`` < 0 means ``50 (n + 1)``.
    Returns ``(z, pivots, ok)`` (``z`` zeros when not ok: a secondary ray or the pivot limit)."""
    n = len(q)
    if np.all(q >= 0):
        return np.zeros(n), 0, True
    if max_pivots < 0:
        max_pivots = 50 * (n + 1)
    # tableau rows: w - M z - 1 z0 = q ; columns w (0..n-1), z (n..2n-1), z0 (2n), rhs (2n+1)
    T = np.zeros((n, 2 * n + 2))
    for i in range(n):
        T[i, i] = 1.0
        for j in range(n):
            T[i, n + j] = -M[i, j]
        T[i, 2 * n] = -1.0
        T[i, 2 * n + 1] = q[i]
    basis = np.arange(n)
    z0 = 2 * n
    r = int(np.argmin(q))
    _pivot(T, r, z0)
    leaving = basis[r]
    basis[r] = z0
    ratios = np.empty(n)
    for k in range(1, max_pivots + 1):
        entering = leaving + n if leaving < n else leaving - n
        any_pos = False
        for i in range(n):
            if T[i, entering] > tol:
                any_pos = True
                ratios[i] = T[i, -1] / T[i, entering]
            else:
                ratios[i] = np.inf
        if not any_pos:
            return np.zeros(n), k, False  # secondary ray
        best = ratios.min()
        limit = best + 1e-12 * max(1.0, abs(best))
        r = -1
        for i in range(n):  # a tie with z0 leaving ends the pivoting: prefer it
            if ratios[i] <= limit and basis[i] == z0:
                r = i
                break
        if r < 0:
            for i in range(n):  # else the tie with the largest pivot (the first of equals)
                if ratios[i] <= limit and (r < 0 or T[i, entering] > T[r, entering]):
                    r = i
        _pivot(T, r, entering)
        leaving = basis[r]
        basis[r] = entering
        if leaving == z0:
            z = np.zeros(n)
            for i in range(n):
                v = basis[i]
                if n <= v < 2 * n:
                    z[v - n] = max(T[i, -1], 0.0)
            return z, k, True
    return np.zeros(n), max_pivots, False


@njit(cache=True)
def _pivot(T, r, c):
    """Gauss-Jordan pivot of tableau ``T`` on ``(r, c)``, in place."""
    p = T[r, c]
    m = T.shape[1]
    for j in range(m):
        T[r, j] /= p
    for i in range(T.shape[0]):
        if i != r:
            f = T[i, c]
            for j in range(m):
                T[i, j] -= f * T[r, j]


@njit(cache=True)
def _better_of_polished(M, q, z):
    """``polish(z)`` when its residual is no larger than ``z``'s, else ``z``; and that residual."""
    zp = polish(M, q, z)
    rp, rz = lcp_residual(M, q, zp), lcp_residual(M, q, z)
    if rp <= rz:
        return zp, rp
    return z, rz


@njit(cache=True)
def solve_lcp(M, q, tol, max_iter):
    """FB Newton, then Lemke and the regularised retries (``M + eps max(1, |M|max) I``, eps 1e-8, 1e-6, 1e-4)
    if needed; the candidate with the smallest residual wins. ``M (n, n)``, ``q (n,)``. Returns
    ``(z, w, residual, method, iterations)`` (``method`` an index of :data:`METHODS`)."""
    n = len(q)
    if n == 0 or np.all(q >= 0):
        return np.zeros(n), q.copy(), 0.0, TRIVIAL, 0
    z, it, _ = fb_newton(M, q, tol, max_iter, np.zeros(n))
    best_z, best_res, best_method, best_it = z, lcp_residual(M, q, z), FB_NEWTON, it
    if best_res >= tol:
        zp = polish(M, q, z)
        res = lcp_residual(M, q, zp)
        if res < best_res:
            best_z, best_res = zp, res
    if best_res < tol:
        return best_z, np.dot(M, best_z) + q, best_res, best_method, best_it
    zl, pivots, ok = lemke(M, q, -1, 1e-12)
    if ok:
        zl, res = _better_of_polished(M, q, zl)  # removes the pivoting's round-off
        if res < best_res:
            best_z, best_res, best_method, best_it = zl, res, LEMKE, pivots
        if best_res < tol:
            return best_z, np.dot(M, best_z) + q, best_res, best_method, best_it
    scale = max(1.0, np.abs(M).max())
    for eps in (1e-8, 1e-6, 1e-4):
        Mr = M + eps * scale * np.eye(n)
        zr, itr, _ = fb_newton(Mr, q, tol, max_iter, best_z)
        zr, itp, _ = fb_newton(M, q, tol, max_iter, zr)
        zr, res = _better_of_polished(M, q, zr)
        if res < best_res:
            best_z, best_res, best_method, best_it = zr, res, REGULARISED, itr + itp
        if best_res < tol:
            break
    return best_z, np.dot(M, best_z) + q, best_res, best_method, best_it


KERNELS = (lcp_residual, polish, fb_newton, lemke, solve_lcp)


def warm_up() -> None:
    """Compile (or load) every kernel for float64 arrays, float tolerances and int counts, on a 2x2 problem."""
    M = np.array([[2.0, 1.0], [1.0, 2.0]])
    q = np.array([-5.0, -6.0])
    z = np.zeros(2)
    lcp_residual(M, q, z)
    polish(M, q, z)
    fb_newton(M, q, 1e-10, 50, z)
    lemke(M, q, -1, 1e-12)
    solve_lcp(M, q, 1e-10, 50)
