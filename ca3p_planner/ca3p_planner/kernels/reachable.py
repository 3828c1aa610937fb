"""Compiled kernels of the pushing reachable sets (:mod:`ca3p_planner.reachable`): the nearest query over the
tree's arrays, and the choice of a refined push.

Poses ``(x, y, theta)`` are the target's scene body-frame poses in ``world`` (m, m, rad); a ray is a node's pose
change over one full-force step ``(dx, dy, dtheta)`` (m, m, rad, the angle wrapped to [-pi, pi)). Distances are
weighted Euclidean with the squared weights ``w2 (3,)`` of :data:`ca3p_planner.problem.METRIC_WEIGHTS`.

The kernels give the floats of the numpy code they replaced (tests/ca3p_planner/reference/reachable_numpy.py):
the same order of operations, and where numpy took a three-term dot product from OpenBLAS, that library's fused
multiply-adds in its order (:func:`_gemv3` for a row of a matrix-vector product, :func:`_dot3` for two vectors).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

TWO_PI = 2.0 * math.pi


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` with one rounding (float64)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@njit(cache=True)
def _gemv3(a0, a1, a2, b0, b1, b2):
    """One row of a ``(K, 3) @ (3,)`` product with ``K >= 2`` as OpenBLAS's gemv sums it."""
    return _fma(a2, b2, _fma(a0, b0, a1 * b1))


@njit(cache=True)
def _dot3(a0, a1, a2, b0, b1, b2):
    """A ``(3,) @ (3,)`` product (or a one-row matrix-vector one) as OpenBLAS's dot sums it."""
    return _fma(a2, b2, _fma(a1, b1, a0 * b0))


@njit(cache=True)
def _wrap(a):
    """Angle ``a`` (rad) wrapped to [-pi, pi)."""
    return (a + math.pi) % TWO_PI - math.pi


@njit(cache=True)
def project(q, poses, reach, norms, ray_ok, current_face, use_switch, switch_penalty, slide_penalty, sliding, w2):
    """Nearest ray point to the sample ``q (3,)`` over ``n`` nodes.

    ``poses (n, 3)``, ``reach (n, F, K, 3)`` the rays, ``norms (n, F, K)`` their weighted squared lengths,
    ``ray_ok (n, F, K)`` the rays allowed, ``current_face (n,)`` each node's face; ``use_switch``: add
    ``switch_penalty`` (m) to the rank of the other faces; ``slide_penalty`` (m) is added on the samples where
    ``sliding (K,)``. Each ray's point is ``alpha`` (0..1) along it. Returns ``(found, node, face, sample, alpha,
    d2)`` for the lowest rank (the first on ties), ``d2`` its weighted squared distance to ``q``; ``found`` is
    False when no ray is allowed or a rank is NaN.
    """
    n, nf, nk = reach.shape[0], reach.shape[1], reach.shape[2]
    best, bn, bf, bk, b_alpha, b_d2 = math.inf, 0, 0, 0, 0.0, math.inf
    for i in range(n):
        d0, d1 = q[0] - poses[i, 0], q[1] - poses[i, 1]
        d2 = _wrap(q[2] - poses[i, 2])
        wd0, wd1, wd2 = d0 * w2[0], d1 * w2[1], d2 * w2[2]
        dd = d0 * wd0 + d1 * wd1 + d2 * wd2
        for f in range(nf):
            extra = switch_penalty if use_switch and f != current_face[i] else 0.0
            for k in range(nk):
                if not ray_ok[i, f, k]:
                    continue
                num = _gemv3(reach[i, f, k, 0], reach[i, f, k, 1], reach[i, f, k, 2], wd0, wd1, wd2)
                den = norms[i, f, k]
                alpha = min(max(num / den, 0.0), 1.0)
                dist2 = dd - 2.0 * alpha * num + alpha * alpha * den
                rank = math.sqrt(max(dist2, 0.0)) + (slide_penalty if sliding[k] else 0.0)
                if use_switch:
                    rank = rank + extra
                if math.isnan(rank):
                    return False, 0, 0, 0, 0.0, math.inf
                if rank < best:
                    best, bn, bf, bk, b_alpha, b_d2 = rank, i, f, k, alpha, dist2
    return best < math.inf, bn, bf, bk, b_alpha, b_d2


@njit(cache=True)
def best_scale(q, pose, end, w2, min_alpha):
    """The push of a refinement: of the ``J`` end poses ``end (J, 3)`` of full-force steps from ``pose (3,)``, the
    one whose ray, scaled by ``alpha`` in ``[min_alpha, 1]``, comes nearest to ``q (3,)``. Returns ``(j, alpha)``
    (the first on ties)."""
    diff0, diff1 = q[0] - pose[0], q[1] - pose[1]
    diff2 = _wrap(q[2] - pose[2])
    wd0, wd1, wd2 = w2[0] * diff0, w2[1] * diff1, w2[2] * diff2
    dd = _dot3(diff0, diff1, diff2, wd0, wd1, wd2)
    rows = end.shape[0]
    best, bj, b_alpha = math.inf, 0, 0.0
    for j in range(rows):
        r0, r1 = end[j, 0] - pose[0], end[j, 1] - pose[1]
        r2 = _wrap(end[j, 2] - pose[2])
        if rows > 1:
            num = _gemv3(r0, r1, r2, wd0, wd1, wd2)
        else:
            num = _dot3(r0, r1, r2, wd0, wd1, wd2)
        den = r0 * r0 * w2[0] + r1 * r1 * w2[1] + r2 * r2 * w2[2] + 1e-18
        alpha = min(max(num / den, min_alpha), 1.0)
        value = dd - 2 * alpha * num + alpha * alpha * den
        if math.isnan(value):
            return j, alpha
        if value < best:
            best, bj, b_alpha = value, j, alpha
    return bj, b_alpha


@njit(cache=True)
def residual(q, end, w2):
    """Weighted squared distance from the end pose ``end (3,)`` to ``q (3,)`` (angle wrapped)."""
    r0, r1 = q[0] - end[0], q[1] - end[1]
    r2 = _wrap(q[2] - end[2])
    return _dot3(r0, r1, r2, w2[0] * r0, w2[1] * r1, w2[2] * r2)


KERNELS = (project, best_scale, residual)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the argument types :mod:`ca3p_planner.reachable`
    passes."""
    w2, pose = np.ones(3), np.zeros(3)
    project(pose, pose[None], np.ones((1, 1, 2, 3)), np.ones((1, 1, 2)), np.ones((1, 1, 2), dtype=np.bool_),
            np.zeros(1, dtype=np.int64), True, 0.01, 1e-6, np.array([False, True]), w2)
    best_scale(pose, pose, np.ones((2, 3)), w2, 0.5)
    residual(pose, pose, w2)
