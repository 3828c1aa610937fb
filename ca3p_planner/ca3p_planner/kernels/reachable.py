"""Compiled kernels of the pushing reachable sets (:mod:`ca3p_planner.reachable`): the end poses of one step's
inputs and a node's reachable-set vertices, the nearest query over the tree's arrays, and the choice of a refined
push.

Poses ``(x, y, theta)`` are the target's scene body-frame poses in ``world`` (m, m, rad); a ray is a node's pose
change over one full-force step ``(dx, dy, dtheta)`` (m, m, rad, the angle wrapped to [-pi, pi)). A step's input
is a face, its contact offset ``s0`` (m) at the start, the normalised forces ``(f_n, f_t)`` (m/s) and the slide
rate (m/s); the pushed body is given to the model's kernels (:mod:`ca3p_msgs_py.mechanics_kernels`) as
:class:`~ca3p_msgs_py.mechanics.PushedBody` holds it (``body``: face midpoints and tangents ``(F, 2)``, centroid
``cx, cy`` in the scene body frame, limit-surface scale and ``1 / c^2``). Distances are
weighted Euclidean with the squared weights ``w2 (3,)`` of :data:`ca3p_planner.problem.METRIC_WEIGHTS`.

The kernels give the floats of the numpy code they replaced (tests/ca3p_planner/reference/reachable_numpy.py):
the same order of operations, and where numpy took a three-term dot product from OpenBLAS, that library's fused
multiply-adds in its order (:func:`_gemv3` for a row of a matrix-vector product, :func:`_dot3` for two vectors).
"""

from __future__ import annotations

import math

import numpy as np
from ca3p_msgs_py.mechanics_kernels import euler_rollout, rod_positions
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


@njit(cache=True)
def end_poses(pose, faces, s0, ratios, slides, scale, mu, limits, tau, f_max, rate_max, mid, tan, cx, cy, b_scale,
              inv_c2, substeps):
    """End poses of ``N`` one-step inputs from the scene body-frame ``pose (3,)``: on ``faces (N,)`` from the
    offsets ``s0 (N,)`` (m), with ``f_n = f_max scale`` and ``f_t = mu ratios f_n`` (m/s) and the largest slide
    rate (m/s, at most ``rate_max``) of sign ``slides (N,)`` that keeps the contact within ``limits[face] - 1e-6``
    (m) over ``tau`` (s). ``mid``, ``tan``, ``cx``, ``cy``, ``b_scale``, ``inv_c2`` the body, ``substeps`` Euler
    sub-steps. Returns the end poses ``(N, 3)`` and the inputs ``(N, 4)``, rows ``(s0, f_n, f_t, rate)``."""
    n = faces.shape[0]
    inputs = np.empty((n, 4))
    starts = np.empty((n, 3))
    f_n = f_max * scale
    for i in range(n):
        lim = limits[faces[i]] - 1e-6
        rate = 0.0
        if slides[i] > 0:
            rate = min(max((lim - s0[i]) / tau, 0.0), rate_max)
        elif slides[i] < 0:
            rate = -min(max((lim + s0[i]) / tau, 0.0), rate_max)
        inputs[i, 0], inputs[i, 1], inputs[i, 2], inputs[i, 3] = s0[i], f_n, mu * ratios[i] * f_n, rate
        starts[i, 0], starts[i, 1], starts[i, 2] = pose[0], pose[1], pose[2]
    path, _ = euler_rollout(starts, faces, inputs, mid, tan, cx, cy, b_scale, inv_c2, tau, substeps)
    return path[substeps].copy(), inputs


@njit(cache=True)
def vertices(pose, face, s, ratios, slides, mu, limits, tau, f_max, rate_max, mid, tan, cx, cy, b_scale, inv_c2,
             substeps, rod_radius):
    """A node's reachable-set vertices: from ``pose (3,)`` every face ``f`` of the body and every sample ``k`` of
    ``ratios``, ``slides (K,)`` at full force (:func:`end_poses`), the contact starting at ``s`` (m) on the
    node's ``face`` and at the midpoint elsewhere. Returns the pose changes ``(F, K, 3)`` (angle wrapped), the end
    poses ``(F, K, 3)`` and the rod axis ``rod_radius`` (m) behind the contact at the end of each step
    ``(F, K, 2)`` (world, m)."""
    n_f, k_n = mid.shape[0], ratios.shape[0]
    faces = np.empty(n_f * k_n, np.int64)
    s0, r, sl = np.zeros(n_f * k_n), np.empty(n_f * k_n), np.empty(n_f * k_n)
    for f in range(n_f):
        for k in range(k_n):
            i = f * k_n + k
            faces[i], r[i], sl[i] = f, ratios[k], slides[k]
            if f == face:
                s0[i] = s
    end, inputs = end_poses(pose, faces, s0, r, sl, 1.0, mu, limits, tau, f_max, rate_max, mid, tan, cx, cy,
                            b_scale, inv_c2, substeps)
    offsets = np.empty(n_f * k_n)
    reach = np.empty((n_f * k_n, 3))
    for i in range(n_f * k_n):
        offsets[i] = s0[i] + inputs[i, 3] * tau
        reach[i, 0], reach[i, 1] = end[i, 0] - pose[0], end[i, 1] - pose[1]
        reach[i, 2] = _wrap(end[i, 2] - pose[2])
    rod = rod_positions(end, faces, offsets, mid, tan, cx, cy, rod_radius)
    return reach.reshape((n_f, k_n, 3)), end.reshape((n_f, k_n, 3)), rod.reshape((n_f, k_n, 2))


KERNELS = (project, best_scale, residual, end_poses, vertices)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the argument types :mod:`ca3p_planner.reachable`
    passes."""
    w2, pose = np.ones(3), np.zeros(3)
    project(pose, pose[None], np.ones((1, 1, 2, 3)), np.ones((1, 1, 2)), np.ones((1, 1, 2), dtype=np.bool_),
            np.zeros(1, dtype=np.int64), True, 0.01, 1e-6, np.array([False, True]), w2)
    best_scale(pose, pose, np.ones((2, 3)), w2, 0.5)
    residual(pose, pose, w2)
    mid, tan, limits, one = np.zeros((1, 2)), np.array([[1.0, 0.0]]), np.ones(1), np.ones(1)
    face = np.zeros(1, dtype=np.int64)
    end_poses(pose, face, one, one, one, 1.0, 0.5, limits, 0.05, 0.3, 0.15, mid, tan, 0.0, 0.0, 1.0, 1.0, 5)
    vertices(pose, 0, 0.0, one, one, 0.5, limits, 0.05, 0.3, 0.15, mid, tan, 0.0, 0.0, 1.0, 1.0, 5, 0.0075)
