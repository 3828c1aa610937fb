"""Contact kernels of convex polygons: contact manifolds and the swept first contact along a pose path.

Units are metres and radians; polygons are counter-clockwise vertex arrays ``(K, 2)`` (C-contiguous float64,
padded by repeating the last vertex, see :mod:`ca3p_planner.kernels.polygons`), all in ``world``; poses are
``(x, y, theta)``. The ``*_pair`` functions are callable from other numba code; :mod:`ca3p_planner.collision`
wraps them (and :func:`first_contact_stack`) in its dataclasses. Dot products round as in the numpy code they
replace (:func:`~ca3p_planner.kernels.polygons.dot_mm`, :func:`~ca3p_planner.kernels.polygons.dot_mv`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .polygons import EDGE_EPS, dot_mm, dot_mv, edge_normal, polygon_distance_pair, transform_into

#: :func:`contact_manifold_pair`'s ``kind``: one incident vertex against the reference edge.
KIND_VERTEX_EDGE = 0
#: Two points: the incident edge clipped to the (anti-parallel) reference edge.
KIND_EDGE_EDGE = 1
#: Separated polygons whose nearest points are corners: the normal joins them.
KIND_VERTEX_VERTEX = 2

_ILLINOIS_ITERATIONS = 60  # regula falsi halves the bracket at least every other step: far past float precision


@njit(cache=True)
def _max_separation(a, b):
    """Largest separation (m) of polygon b from an edge of a, and that edge's index."""
    best, best_i = -np.inf, 0
    for k in range(a.shape[0]):
        nx, ny, valid = edge_normal(a, k)
        if not valid:
            continue
        offset = a[k, 0] * nx + a[k, 1] * ny
        sep = np.inf
        for v in range(b.shape[0]):
            sep = min(sep, dot_mm(b[v, 0], b[v, 1], nx, ny) - offset)
        if sep > best:
            best, best_i = sep, k
    return best, best_i


@njit(cache=True)
def _closest_on_boundary(points, poly):
    """Over the vertices of ``points`` (P, 2): the smallest distance (m) to the boundary of ``poly`` (K, 2),
    the vertex's index and the nearest boundary point ``(x, y)`` (first minimum on ties)."""
    best, best_v, bx, by = np.inf, 0, 0.0, 0.0
    k_n = poly.shape[0]
    for v in range(points.shape[0]):
        dv, cx, cy = np.inf, 0.0, 0.0
        for k in range(k_n):
            k1 = k + 1 if k + 1 < k_n else 0
            ex, ey = poly[k1, 0] - poly[k, 0], poly[k1, 1] - poly[k, 1]
            dx, dy = points[v, 0] - poly[k, 0], points[v, 1] - poly[k, 1]
            t = (dx * ex + dy * ey) / max(ex * ex + ey * ey, EDGE_EPS**2)
            t = min(max(t, 0.0), 1.0)
            px, py = poly[k, 0] + t * ex, poly[k, 1] + t * ey
            d = math.hypot(points[v, 0] - px, points[v, 1] - py)
            if d < dv:
                dv, cx, cy = d, px, py
        if dv < best:
            best, best_v, bx, by = dv, v, cx, cy
    return best, best_v, bx, by


@njit(cache=True)
def contact_manifold_pair(p, q, parallel_tol: float):
    """Contact points of two nearby convex polygons ``p`` (K1, 2) and ``q`` (K2, 2), world frame.

    The reference edge is the edge (of either polygon) with the largest separation from the other. When the
    other (incident) polygon has an edge within ``parallel_tol`` rad of anti-parallel whose projection overlaps
    the reference edge, the contact is edge-edge: that edge's end points clipped to the reference edge.
    Otherwise vertex-edge: the incident vertex deepest along the normal; or, when the polygons are separated
    and that vertex lies beyond the reference edge's ends, vertex-vertex: the nearest boundary points, the
    normal joining them, the point on the incident polygon.

    Returns ``(points (2, 2), n_points, normal (2,), gaps (2,), kind)``: the first ``n_points`` (1 or 2) rows
    of ``points`` (m) and entries of ``gaps`` (separation of each point from the reference edge along the
    normal, m, negative when penetrating; for vertex-vertex the distance) are used; ``normal`` is the unit
    normal from p towards q; ``kind`` is one of the ``KIND_*`` constants.
    """
    points = np.zeros((2, 2))
    gaps = np.zeros(2)
    normal = np.empty(2)
    sp, ip = _max_separation(p, q)
    sq, iq = _max_separation(q, p)
    flip = sq > sp + 1e-9
    ref, inc, i, sign = (q, p, iq, -1.0) if flip else (p, q, ip, 1.0)
    i1 = i + 1 if i + 1 < ref.shape[0] else 0
    ax, ay = ref[i, 0], ref[i, 1]
    ex, ey = ref[i1, 0] - ax, ref[i1, 1] - ay
    nx, ny, _ = edge_normal(ref, i)
    length = math.sqrt(dot_mm(ex, ey, ex, ey))
    ux, uy = ex / length, ey / length
    j, align = 0, np.inf
    for k in range(inc.shape[0]):
        mx, my, valid = edge_normal(inc, k)
        if valid:
            al = dot_mv(mx, my, nx, ny)
            if al < align:
                j, align = k, al
    normal[0], normal[1] = sign * nx, sign * ny
    hi = dot_mm(ex, ey, ux, uy)
    if align <= -math.cos(parallel_tol):
        j1 = j + 1 if j + 1 < inc.shape[0] else 0
        cx, cy = inc[j, 0], inc[j, 1]
        dx, dy = cx + (inc[j1, 0] - cx), cy + (inc[j1, 1] - cy)
        tc, td = dot_mm(cx - ax, cy - ay, ux, uy), dot_mm(dx - ax, dy - ay, ux, uy)
        if td != tc:
            s0 = (min(max(tc, 0.0), hi) - tc) / (td - tc)
            s1 = (min(max(td, 0.0), hi) - tc) / (td - tc)
            points[0, 0], points[0, 1] = cx + s0 * (dx - cx), cy + s0 * (dy - cy)
            points[1, 0], points[1, 1] = cx + s1 * (dx - cx), cy + s1 * (dy - cy)
            wx, wy = points[1, 0] - points[0, 0], points[1, 1] - points[0, 1]
            if math.sqrt(dot_mm(wx, wy, wx, wy)) > 1e-9:
                for r in range(2):
                    gaps[r] = dot_mv(points[r, 0] - ax, points[r, 1] - ay, nx, ny)
                return points, 2, normal, gaps, KIND_EDGE_EDGE
    k, depth = 0, np.inf
    for v in range(inc.shape[0]):
        dv = dot_mv(inc[v, 0] - ax, inc[v, 1] - ay, nx, ny)
        if dv < depth:
            k, depth = v, dv
    along = dot_mm(inc[k, 0] - ax, inc[k, 1] - ay, ux, uy)
    if max(sp, sq) > 0.0 and not -1e-12 <= along <= hi + 1e-12:
        d_inc, v_inc, rx, ry = _closest_on_boundary(inc, ref)  # an incident vertex to the reference boundary
        d_ref, v_ref, ix, iy = _closest_on_boundary(ref, inc)  # a reference vertex to the incident boundary
        if d_inc <= d_ref:
            d, on_ix, on_iy, on_rx, on_ry = d_inc, inc[v_inc, 0], inc[v_inc, 1], rx, ry
        else:
            d, on_ix, on_iy, on_rx, on_ry = d_ref, ix, iy, ref[v_ref, 0], ref[v_ref, 1]
        scale = max(d, 1e-300)
        normal[0], normal[1] = sign * (on_ix - on_rx) / scale, sign * (on_iy - on_ry) / scale
        points[0, 0], points[0, 1] = on_ix, on_iy
        gaps[0] = d
        return points, 1, normal, gaps, KIND_VERTEX_VERTEX
    points[0, 0], points[0, 1] = inc[k, 0], inc[k, 1]
    gaps[0] = depth
    return points, 1, normal, gaps, KIND_VERTEX_EDGE


@njit(cache=True)
def _signed_gap(body_vertices, x: float, y: float, theta: float, polygon, contact_distance: float, world) -> float:
    """Signed distance (m) minus ``contact_distance`` of the body at ``(x, y, theta)`` to ``polygon``;
    ``world`` (K, 2) is scratch for the body's vertices."""
    transform_into(body_vertices, x, y, theta, world)
    return polygon_distance_pair(world, polygon) - contact_distance


@njit(cache=True)
def first_contact_stack(body_vertices, path, polygons, tol: float, contact_distance: float):
    """First contact of a polygon moving along ``path`` with each of the static ``polygons`` (M, K2, 2, world).

    ``body_vertices`` (K, 2) in the moving body's frame; ``path`` (S+1, 3) its poses, linearly interpolated in
    between. Contact is a signed distance ``<= contact_distance`` (m). Returns ``(t (M,), poses (M, 3))``: the
    fraction of the motion at first contact (0 if in contact at the start, NaN if never) and the body's pose
    then. Inside the first step that ends in contact, Illinois regula falsi on the signed distance runs, over
    all polygons together, until every one lies in ``(-tol, 0]`` (m); the pose is the bracket's contact end.
    """
    m, steps = polygons.shape[0], path.shape[0] - 1
    t = np.full(m, np.nan)
    poses = np.full((m, 3), np.nan)
    world = np.empty(body_vertices.shape)
    first = np.full(m, -1, np.int64)
    fa = np.empty(m)
    fb = np.empty(m)
    for j in range(m):
        prev = 0.0
        for s in range(steps + 1):
            d = _signed_gap(body_vertices, path[s, 0], path[s, 1], path[s, 2], polygons[j], contact_distance, world)
            if d <= 0.0:
                first[j], fa[j], fb[j] = s, prev, d
                break
            prev = d
    a = np.zeros(m)
    b = np.ones(m)
    true_b = fb.copy()
    kept = np.zeros(m, np.int64)  # end kept by the last update: +1 a, -1 b
    for _ in range(_ILLINOIS_ITERATIONS):
        done = True
        for j in range(m):
            if first[j] > 0 and not true_b[j] > -tol:
                done = False
        if done:
            break
        for j in range(m):
            if first[j] <= 0:
                continue
            lo, hi = path[first[j] - 1], path[first[j]]
            mid = b[j] - fb[j] * (b[j] - a[j]) / (fb[j] - fa[j])
            mid = min(max(mid, a[j] + 1e-3 * (b[j] - a[j])), b[j] - 1e-3 * (b[j] - a[j]))
            dm = _signed_gap(body_vertices, lo[0] + mid * (hi[0] - lo[0]), lo[1] + mid * (hi[1] - lo[1]),
                             lo[2] + mid * (hi[2] - lo[2]), polygons[j], contact_distance, world)
            if dm <= 0.0:
                if kept[j] == 1:
                    fa[j] = 0.5 * fa[j]
                fb[j], true_b[j], kept[j], b[j] = dm, dm, 1, mid
            else:
                if kept[j] == -1:
                    fb[j] = 0.5 * fb[j]
                fa[j], kept[j], a[j] = dm, -1, mid
    for j in range(m):
        if first[j] == 0:
            t[j] = 0.0
            poses[j] = path[0]
        elif first[j] > 0:
            lo, hi = path[first[j] - 1], path[first[j]]
            t[j] = (first[j] - 1 + b[j]) / steps
            for c in range(3):
                poses[j, c] = lo[c] + b[j] * (hi[c] - lo[c])
    return t, poses


@njit(cache=True)
def first_contact_pair(body_vertices, path, polygon, tol: float, contact_distance: float):
    """:func:`first_contact_stack` against one ``polygon`` (K2, 2): ``(t, x, y, theta)``, all NaN if never."""
    polygons = np.empty((1, polygon.shape[0], 2))
    polygons[0] = polygon
    t, poses = first_contact_stack(body_vertices, path, polygons, tol, contact_distance)
    return t[0], poses[0, 0], poses[0, 1], poses[0, 2]


KERNELS = (contact_manifold_pair, first_contact_stack, first_contact_pair)


def warm_up() -> None:
    """Compile (or load) every kernel of :data:`KERNELS` for the argument types the planner passes."""
    sq = np.array([[0.0, 0.0], [0.01, 0.0], [0.01, 0.01], [0.0, 0.01]])
    path = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]])
    contact_manifold_pair(sq, sq + 0.011, 0.1)
    first_contact_stack(sq, path, (sq + [0.015, 0.0])[None], 1e-9, 0.0)
    first_contact_pair(sq, path, sq + [0.015, 0.0], 1e-9, 0.0)
