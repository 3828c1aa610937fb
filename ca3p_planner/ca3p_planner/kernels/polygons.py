"""Convex-polygon geometry kernels: transforms, SAT depth and direction, exact distances, rod-disc distance
and the circle broadphase.

Units are metres and radians. A polygon is a counter-clockwise vertex array ``(K, 2)`` (C-contiguous
float64), all polygons of one call in one frame (``world`` unless said otherwise); a polygon with fewer
vertices is padded by repeating its last vertex, and its zero-length edges (length <= :data:`EDGE_EPS`)
take no part in the SAT. Poses are ``(x, y, theta)``. Signed distances are positive for the gap between
separate shapes and minus the penetration depth for overlapping ones.

The ``*_pair`` functions work on one pair and are meant to be called from other numba code (the
object-interaction step); the ``*_stack`` kernels loop them over a contiguous stack ``(N, ...)`` and are what
:mod:`ca3p_planner.collision` calls. Two-vector dot products round exactly as the numpy code these kernels
replace did (its matrix products go through BLAS, which computes ``a0*b0 + a1*b1`` as one fused multiply-add:
:func:`dot_mm` for matrix-matrix products and 1-D ``np.dot``, :func:`dot_mv` for matrix-vector products), so
the planner's branches, and so its plans, are those of the numpy version.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

#: Edges no longer than this (m) are padding and are ignored by the SAT.
EDGE_EPS = 1e-12


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@njit(cache=True)
def dot_mm(a0: float, a1: float, b0: float, b1: float) -> float:
    """``a . b`` rounded as numpy's matrix-matrix product (and 1-D ``np.dot``) of 2-vectors: fma(a1, b1, a0*b0)."""
    return _fma(a1, b1, a0 * b0)


@njit(cache=True)
def dot_mv(a0: float, a1: float, b0: float, b1: float) -> float:
    """``a . b`` rounded as numpy's matrix-vector product ``(K >= 2, 2) @ (2,)``: fma(a0, b0, a1*b1)."""
    return _fma(a0, b0, a1 * b1)


@njit(cache=True)
def transform_into(vertices, x: float, y: float, theta: float, out) -> None:
    """Write body-frame ``vertices`` (K, 2) moved to the pose ``(x, y, theta)`` (m, m, rad) into ``out`` (K, 2)."""
    c, s = math.cos(theta), math.sin(theta)
    for k in range(vertices.shape[0]):
        vx, vy = vertices[k, 0], vertices[k, 1]
        out[k, 0] = vx * c - vy * s + x
        out[k, 1] = vx * s + vy * c + y


@njit(cache=True)
def edge_normal(poly, k: int):
    """Outward unit normal of edge ``k`` (vertex k to k+1) of ``poly`` (K, 2): ``(nx, ny, valid)``; ``valid`` is
    False for a padding edge (length <= :data:`EDGE_EPS`), whose ``(nx, ny)`` is then the edge turned, unscaled."""
    k1 = k + 1 if k + 1 < poly.shape[0] else 0
    ex, ey = poly[k1, 0] - poly[k, 0], poly[k1, 1] - poly[k, 1]
    length = math.sqrt(ex * ex + ey * ey)
    valid = length > EDGE_EPS
    inv = 1.0 / length if valid else 1.0
    return ey * inv, -ex * inv, valid


@njit(cache=True)
def _axis_gaps(a, b, nx: float, ny: float):
    """Along the normal ``(nx, ny)``: how far b must move along +n (``d_pos``) and along -n (``d_neg``) to leave a."""
    a_max, a_min = -np.inf, np.inf
    for v in range(a.shape[0]):
        pr = dot_mm(a[v, 0], a[v, 1], nx, ny)
        a_max, a_min = max(a_max, pr), min(a_min, pr)
    b_max, b_min = -np.inf, np.inf
    for v in range(b.shape[0]):
        pr = dot_mm(b[v, 0], b[v, 1], nx, ny)
        b_max, b_min = max(b_max, pr), min(b_min, pr)
    return a_max - b_min, b_max - a_min


@njit(cache=True)
def _min_gap(edges, p, q) -> float:
    """Smallest ``min(d_pos, d_neg)`` of ``p`` and ``q`` over the valid edge normals of ``edges`` (m)."""
    best = np.inf
    for k in range(edges.shape[0]):
        nx, ny, valid = edge_normal(edges, k)
        if valid:
            d_pos, d_neg = _axis_gaps(p, q, nx, ny)
            best = min(best, min(d_pos, d_neg))
    return best


@njit(cache=True)
def sat_depth_pair(p, q) -> float:
    """Penetration depth (m) of convex polygons ``p`` (K1, 2) and ``q`` (K2, 2): > 0 overlap, else minus the
    largest gap along an edge normal of either (a lower bound of their distance); ``inf`` if no edge is valid."""
    return min(_min_gap(p, p, q), _min_gap(q, p, q))


@njit(cache=True)
def _best_axis(a, b):
    """Over a's valid edge normals, the one along or against which b leaves a soonest: ``(d, nx, ny, flip)``,
    ``flip`` when b leaves along -n (the first such edge on ties)."""
    nx0, ny0, _ = edge_normal(a, 0)
    dj, jx, jy, flip = np.inf, nx0, ny0, False
    for k in range(a.shape[0]):
        nx, ny, valid = edge_normal(a, k)
        if valid:
            d_pos, d_neg = _axis_gaps(a, b, nx, ny)
            d = min(d_pos, d_neg)
            if d < dj:
                dj, jx, jy, flip = d, nx, ny, d_neg < d_pos
    return dj, jx, jy, flip


@njit(cache=True)
def sat_penetration_pair(p, q):
    """Minimum translation of convex polygons ``p`` (K1, 2) and ``q`` (K2, 2): ``(depth, dx, dy)``.

    ``depth`` (m) as :func:`sat_depth_pair`; ``(dx, dy)`` the unit vector to move q along to separate it from
    p (pointing from p towards q). Ties go to p's edges, then to the lower edge index.
    """
    d, nx, ny, flip = _best_axis(p, q)
    f = -1.0 if flip else 1.0
    best_d, best_x, best_y = d, nx * f, ny * f
    d, nx, ny, flip = _best_axis(q, p)  # moving p along +n moves q along -n
    f = -1.0 if flip else 1.0
    if d < best_d:
        best_d, best_x, best_y = d, -(nx * f), -(ny * f)
    return best_d, best_x, best_y


@njit(cache=True)
def point_segment_distance_pair(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Distance (m) from the point ``(px, py)`` to the segment from ``(ax, ay)`` to ``(bx, by)``."""
    dx, dy = px - ax, py - ay
    ex, ey = bx - ax, by - ay
    ee = max(ex * ex + ey * ey, EDGE_EPS**2)
    t = (dx * ex + dy * ey) / ee
    t = min(max(t, 0.0), 1.0)
    return math.hypot(dx - t * ex, dy - t * ey)


@njit(cache=True)
def _vertices_to_boundary(p, q) -> float:
    """Smallest distance (m) from a vertex of ``p`` to an edge of ``q``."""
    best = np.inf
    k_q = q.shape[0]
    for v in range(p.shape[0]):
        for k in range(k_q):
            k1 = k + 1 if k + 1 < k_q else 0
            best = min(best, point_segment_distance_pair(p[v, 0], p[v, 1], q[k, 0], q[k, 1], q[k1, 0], q[k1, 1]))
    return best


@njit(cache=True)
def separation_distance_pair(p, q) -> float:
    """Distance (m) between the boundaries of convex polygons ``p`` (K1, 2) and ``q`` (K2, 2): the exact gap
    when they are disjoint (smallest vertex-to-edge distance both ways); meaningless when they overlap."""
    return min(_vertices_to_boundary(p, q), _vertices_to_boundary(q, p))


@njit(cache=True)
def polygon_distance_pair(p, q) -> float:
    """Signed distance (m) of convex polygons ``p`` (K1, 2) and ``q`` (K2, 2): gap apart, minus depth overlapping."""
    depth = sat_depth_pair(p, q)
    return -depth if depth > 0.0 else separation_distance_pair(p, q)


@njit(cache=True)
def disc_polygon_distance_pair(cx: float, cy: float, radius: float, poly) -> float:
    """Signed distance (m) from the disc of centre ``(cx, cy)`` and ``radius`` (m) to the convex ``poly`` (K, 2)."""
    k_n = poly.shape[0]
    sep, seg = -np.inf, np.inf
    for k in range(k_n):
        nx, ny, valid = edge_normal(poly, k)
        if valid:
            sep = max(sep, (cx - poly[k, 0]) * nx + (cy - poly[k, 1]) * ny)
        k1 = k + 1 if k + 1 < k_n else 0
        seg = min(seg, point_segment_distance_pair(cx, cy, poly[k, 0], poly[k, 1], poly[k1, 0], poly[k1, 1]))
    return (seg if sep > 0.0 else sep) - radius


@njit(cache=True)
def transform_stack(vertices, poses):
    """Body-frame vertices ``(N, K, 2)`` moved to poses ``(N, 3)``: ``(N, K, 2)`` in the poses' frame."""
    out = np.empty(vertices.shape)
    for i in range(vertices.shape[0]):
        transform_into(vertices[i], poses[i, 0], poses[i, 1], poses[i, 2], out[i])
    return out


@njit(cache=True)
def sat_depth_stack(p, q):
    """:func:`sat_depth_pair` of ``p[i]`` and ``q[i]`` for stacks ``(N, K1, 2)``, ``(N, K2, 2)``: ``(N,)`` (m)."""
    out = np.empty(p.shape[0])
    for i in range(p.shape[0]):
        out[i] = sat_depth_pair(p[i], q[i])
    return out


@njit(cache=True)
def sat_penetration_stack(p, q):
    """:func:`sat_penetration_pair` over stacks ``(N, K1, 2)``, ``(N, K2, 2)``: depths ``(N,)`` (m) and unit
    directions ``(N, 2)`` to move each q along."""
    n_p = p.shape[0]
    depth = np.empty(n_p)
    direction = np.empty((n_p, 2))
    for i in range(n_p):
        depth[i], direction[i, 0], direction[i, 1] = sat_penetration_pair(p[i], q[i])
    return depth, direction


@njit(cache=True)
def separation_distance_stack(p, q):
    """:func:`separation_distance_pair` over stacks ``(N, K1, 2)``, ``(N, K2, 2)``: ``(N,)`` (m)."""
    out = np.empty(p.shape[0])
    for i in range(p.shape[0]):
        out[i] = separation_distance_pair(p[i], q[i])
    return out


@njit(cache=True)
def polygon_distance_stack(p, q):
    """:func:`polygon_distance_pair` over stacks ``(N, K1, 2)``, ``(N, K2, 2)``: ``(N,)`` (m)."""
    out = np.empty(p.shape[0])
    for i in range(p.shape[0]):
        out[i] = polygon_distance_pair(p[i], q[i])
    return out


@njit(cache=True)
def disc_polygon_distance_stack(centres, radius: float, polygons):
    """:func:`disc_polygon_distance_pair` of discs ``centres`` (N, 2) of one ``radius`` (m) and ``polygons``
    (N, K, 2): ``(N,)`` (m)."""
    out = np.empty(centres.shape[0])
    for i in range(centres.shape[0]):
        out[i] = disc_polygon_distance_pair(centres[i, 0], centres[i, 1], radius, polygons[i])
    return out


@njit(cache=True)
def point_segment_distance_stack(points, a, b):
    """Distances (m) from points ``(N, P, 2)`` to segments ``a[i, s]``-``b[i, s]`` ``(N, S, 2)``: ``(N, P, S)``."""
    out = np.empty((points.shape[0], points.shape[1], a.shape[1]))
    for i in range(points.shape[0]):
        for v in range(points.shape[1]):
            for s in range(a.shape[1]):
                out[i, v, s] = point_segment_distance_pair(points[i, v, 0], points[i, v, 1],
                                                           a[i, s, 0], a[i, s, 1], b[i, s, 0], b[i, s, 1])
    return out


@njit(cache=True)
def circle_pairs_near_kernel(points, radius: float, centres, radii):
    """Broadphase: the pairs ``(i, j)`` (int64 arrays, row-major order) where ``points[i]`` (N, 2) lies within
    ``radius`` (m) of the circle ``(centres[j], radii[j])`` ((M, 2), (M,))."""
    hit = np.empty((points.shape[0], centres.shape[0]), np.bool_)
    count = 0
    for i in range(points.shape[0]):
        for j in range(centres.shape[0]):
            hit[i, j] = math.hypot(points[i, 0] - centres[j, 0], points[i, 1] - centres[j, 1]) <= radius + radii[j]
            count += hit[i, j]
    rows = np.empty(count, np.int64)
    cols = np.empty(count, np.int64)
    c = 0
    for i in range(points.shape[0]):
        for j in range(centres.shape[0]):
            if hit[i, j]:
                rows[c], cols[c] = i, j
                c += 1
    return rows, cols


KERNELS = (transform_stack, sat_depth_stack, sat_penetration_stack, separation_distance_stack,
           polygon_distance_stack, disc_polygon_distance_stack, point_segment_distance_stack,
           circle_pairs_near_kernel)


def warm_up() -> None:
    """Compile (or load) every kernel of :data:`KERNELS` for the argument types the planner passes."""
    sq = np.array([[[0.0, 0.0], [0.01, 0.0], [0.01, 0.01], [0.0, 0.01]]])
    pose = np.zeros((1, 3))
    transform_stack(sq, pose)
    sat_depth_stack(sq, sq)
    sat_penetration_stack(sq, sq)
    separation_distance_stack(sq, sq)
    polygon_distance_stack(sq, sq)
    disc_polygon_distance_stack(pose[:, :2].copy(), 0.005, sq)
    point_segment_distance_stack(sq, sq, sq)
    circle_pairs_near_kernel(pose[:, :2].copy(), 0.01, pose[:, :2].copy(), np.ones(1))
