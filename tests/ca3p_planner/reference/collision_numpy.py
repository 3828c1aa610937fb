"""Reference for :mod:`ca3p_planner.kernels.polygons` and :mod:`ca3p_planner.kernels.polygon_contact`: the numpy
collision geometry that :mod:`ca3p_planner.collision` held before its compiled kernels, kept verbatim.

Collision geometry of convex polygons and discs, vectorised over many polygons at once.

Polygons are counter-clockwise vertex arrays ``(K, 2)`` in metres, all in one frame (``world``
unless said otherwise). A stack of polygons is ``(M, K, 2)``: polygons with fewer vertices are padded
by repeating their last vertex (:func:`pad_polygons`); padded zero-length edges are ignored. Poses are
``(x, y, theta)``. Signed distances (m) are positive for the gap between separate shapes and minus the
penetration depth for overlapping ones. :mod:`ca3p_msgs_py.geometry` holds the scalar helpers
(``transform``, ``edge_normals``, ``penetration_depth``); this module adds the batched versions, exact
distances, swept first contact and contact points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ca3p_msgs_py.arrays import stack_last

_EDGE_EPS = 1e-12


def pad_polygons(polygons) -> np.ndarray:
    """Stack convex polygons ``[(K_i, 2), ...]`` into ``(M, K, 2)``, padding with the last vertex."""
    k = max(len(p) for p in polygons)
    out = np.empty((len(polygons), k, 2))
    for i, p in enumerate(polygons):
        p = np.asarray(p, float)
        out[i, : len(p)] = p
        out[i, len(p):] = p[-1]
    return out


def transform_many(vertices, poses) -> np.ndarray:
    """Body-frame vertices ``(..., K, 2)`` to world with poses ``(..., 3)`` (broadcast over ``...``)."""
    v = np.asarray(vertices, float)
    p = np.asarray(poses, float)
    c, s = np.cos(p[..., 2])[..., None], np.sin(p[..., 2])[..., None]
    x = v[..., 0] * c - v[..., 1] * s + p[..., 0, None]
    y = v[..., 0] * s + v[..., 1] * c + p[..., 1, None]
    return stack_last(x, y)


def _next(p):
    """Each polygon's vertices shifted by one, ``p[..., k + 1, :]`` (the end points of the edges)."""
    return np.concatenate((p[..., 1:, :], p[..., :1, :]), axis=-2)


def _edges(p):
    """Edge start points, edge vectors, outward unit normals and validity of polygons ``(..., K, 2)``."""
    e = _next(p) - p
    length = np.sqrt(e[..., 0] ** 2 + e[..., 1] ** 2)
    valid = length > _EDGE_EPS
    inv = 1.0 / np.where(valid, length, 1.0)
    n = np.empty_like(e)
    n[..., 0] = e[..., 1] * inv
    n[..., 1] = -e[..., 0] * inv
    return p, e, n, valid


def sat_penetration(p, q):
    """Minimum translation of convex polygons ``p`` (..., K1, 2) and ``q`` (..., K2, 2) (batched).

    Returns ``(depth, direction)``: ``depth`` (...) is the smallest distance q must move to separate from
    p (> 0 when they overlap, else minus the largest separating gap along an edge normal), and
    ``direction`` (..., 2) the unit vector to move q along (pointing from p towards q).
    """
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    best_d, best_n = None, None
    for a, b, sign in ((p, q, 1.0), (q, p, -1.0)):
        _, _, n, valid = _edges(a)
        nt = np.swapaxes(n, -1, -2)
        pa = a @ nt  # (..., Ka, E)
        pb = b @ nt
        d_pos = pa.max(axis=-2) - pb.min(axis=-2)  # move b along +n by this
        d_neg = pb.max(axis=-2) - pa.min(axis=-2)  # move b along -n by this
        d = np.minimum(d_pos, d_neg)
        d = np.where(valid, d, np.inf)
        j = np.argmin(d, axis=-1)
        dj = np.take_along_axis(d, j[..., None], -1)[..., 0]
        nj = np.take_along_axis(n, j[..., None, None], -2)[..., 0, :]
        flip = np.take_along_axis(d_neg < d_pos, j[..., None], -1)[..., 0]
        # direction to move q; when b is p (sign -1) moving p along +n means moving q along -n
        dirn = nj * np.where(flip, -1.0, 1.0)[..., None] * sign
        if best_d is None:
            best_d, best_n = dj, dirn
        else:
            take = dj < best_d
            best_d = np.where(take, dj, best_d)
            best_n = np.where(take[..., None], dirn, best_n)
    return best_d, best_n


def overlaps(p, q, margin: float = 1e-9) -> np.ndarray:
    """Batched overlap test: True where convex polygons overlap by more than ``margin`` (m)."""
    return sat_depth(p, q) > margin


def point_segment_distance(points, a, b) -> np.ndarray:
    """Distances (m) from points ``(..., P, 2)`` to segments ``a``-``b`` ``(..., S, 2)``: ``(..., P, S)``."""
    d = points[..., :, None, :] - a[..., None, :, :]
    e = (b - a)[..., None, :, :]
    ee = np.maximum(np.sum(e * e, -1), _EDGE_EPS**2)
    t = np.clip(np.sum(d * e, -1) / ee, 0.0, 1.0)
    r = d - t[..., None] * e
    return np.hypot(r[..., 0], r[..., 1])


def sat_depth(p, q) -> np.ndarray:
    """Batched penetration depth of convex polygons (m): > 0 overlap, else minus the largest SAT gap
    (a lower bound of the distance). Like :func:`sat_penetration` without the direction (cheaper: both
    polygons are projected onto the edge normals of both at once)."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    _, _, n_p, valid_p = _edges(p)
    _, _, n_q, valid_q = _edges(q)
    batch = np.broadcast_shapes(p.shape[:-2], q.shape[:-2])
    n = np.concatenate((np.broadcast_to(n_p, batch + n_p.shape[-2:]), np.broadcast_to(n_q, batch + n_q.shape[-2:])), -2)
    valid = np.concatenate((np.broadcast_to(valid_p, batch + valid_p.shape[-1:]),
                            np.broadcast_to(valid_q, batch + valid_q.shape[-1:])), -1)
    nt = np.swapaxes(n, -1, -2)
    pa, pb = p @ nt, q @ nt  # (..., K1, E), (..., K2, E): projections on every normal
    d = np.minimum(pa.max(axis=-2) - pb.min(axis=-2), pb.max(axis=-2) - pa.min(axis=-2))
    d[~valid] = np.inf
    return d.min(axis=-1)


def separation_distance(p, q) -> np.ndarray:
    """Batched distance (m) between the boundaries of convex polygons: the exact gap when they are
    disjoint (smallest vertex-to-edge distance both ways); meaningless when they overlap."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    d1 = point_segment_distance(p, q, _next(q)).min(axis=(-1, -2))
    d2 = point_segment_distance(q, p, _next(p)).min(axis=(-1, -2))
    return np.minimum(d1, d2)


def polygon_distance(p, q) -> np.ndarray:
    """Signed distance (m) between convex polygons (batched): gap when apart, minus depth when overlapping."""
    depth = sat_depth(p, q)
    return np.where(depth > 0.0, -depth, separation_distance(p, q))


def disc_polygon_distance(centre, radius, polygons) -> np.ndarray:
    """Signed distance (m) from a disc (centre ``(..., 2)``, radius m) to convex polygons ``(..., K, 2)``."""
    c = np.asarray(centre, float)
    p = np.asarray(polygons, float)
    a, _, n, valid = _edges(p)
    r = c[..., None, :] - a
    sep = r[..., 0] * n[..., 0] + r[..., 1] * n[..., 1]
    sep = np.where(valid, sep, -np.inf).max(axis=-1)
    seg = point_segment_distance(c[..., None, :], p, _next(p))[..., 0, :].min(axis=-1)
    return np.where(sep > 0.0, seg, sep) - radius


def bounding_circles(polygons):
    """Centres (vertex mean, ``(M, 2)``) and radii ``(M,)`` of circles holding each polygon."""
    p = np.asarray(polygons, float)
    centre = p.mean(axis=-2)
    radius = np.linalg.norm(p - centre[..., None, :], axis=-1).max(axis=-1)
    return centre, radius


def circles_near(centre, radius: float, centres, radii) -> np.ndarray:
    """Broadphase: indices of the circles ``(centres (M, 2), radii (M,))`` within ``radius`` of ``centre``."""
    return circle_pairs_near(np.asarray(centre, float)[None], radius, centres, radii)[1]


def circle_pairs_near(points, radius: float, centres, radii) -> tuple[np.ndarray, np.ndarray]:
    """Broadphase of many points at once: the pairs ``(i, j)`` where ``points[i]`` (``(N, 2)``) lies within
    ``radius`` (m) of the circle ``(centres[j], radii[j])`` (``(M, 2)``, ``(M,)``)."""
    d = np.hypot(points[:, None, 0] - centres[None, :, 0], points[:, None, 1] - centres[None, :, 1])
    return np.nonzero(d <= radius + radii[None, :])


def first_contact(body_vertices, path, polygons, tol: float = 1e-5, contact_distance: float = 0.0):
    """First contact of a polygon moving along ``path`` with static polygons (vectorised over them).

    ``body_vertices`` (K, 2) in the moving body's frame; ``path`` (S+1, 3) its poses over the motion (e.g.
    the Euler sub-step poses), linearly interpolated in between; ``polygons`` (M, K2, 2) in world.
    Contact is a signed distance ``<= contact_distance``. Returns ``(t, poses)``: ``t`` (M,) the
    fraction of the motion at first contact (0 if already in contact, ``nan`` if never), found by
    regula falsi (Illinois) on the signed distance until it lies in ``(-tol, 0]`` (m); ``poses`` (M, 3)
    the moving body's pose then, just touching (``nan`` if never).
    """
    path = np.asarray(path, float)
    q = np.asarray(polygons, float)
    m, steps = len(q), len(path) - 1
    t = np.full(m, np.nan)
    poses = np.full((m, 3), np.nan)
    if m == 0:
        return t, poses
    world = transform_many(body_vertices, path)  # (S+1, K, 2)
    dist = polygon_distance(world[:, None], q[None]) - contact_distance  # (S+1, M)
    hit = dist <= 0.0
    any_hit = hit.any(axis=0)
    if not any_hit.any():
        return t, poses
    k = np.argmax(hit, axis=0)
    t[any_hit & (k == 0)] = 0.0
    poses[any_hit & (k == 0)] = path[0]
    todo = np.flatnonzero(any_hit & (k > 0))
    if len(todo):
        lo = path[k[todo] - 1]
        hi = path[k[todo]]
        # Illinois (regula falsi) on the signed distance, bracketed in [a, b]: fa > 0 >= fb. fa, fb may be
        # halved (the Illinois rule); true_b is the true distance at b, which decides convergence
        a = np.zeros(len(todo))
        b = np.ones(len(todo))
        fa = dist[k[todo] - 1, todo]
        fb = dist[k[todo], todo]
        true_b = fb.copy()
        kept = np.zeros(len(todo), int)  # end kept by the last update: +1 a, -1 b
        qq = q[todo]
        for _ in range(60):
            if np.all(true_b > -tol):
                break
            mid = b - fb * (b - a) / (fb - fa)
            mid = np.clip(mid, a + 1e-3 * (b - a), b - 1e-3 * (b - a))
            pm = lo + mid[:, None] * (hi - lo)
            dm = polygon_distance(transform_many(body_vertices, pm), qq) - contact_distance
            inside = dm <= 0.0
            fa = np.where(inside, np.where(kept == 1, 0.5 * fa, fa), dm)
            fb = np.where(inside, dm, np.where(kept == -1, 0.5 * fb, fb))
            true_b = np.where(inside, dm, true_b)
            kept = np.where(inside, 1, -1)
            a = np.where(inside, a, mid)
            b = np.where(inside, mid, b)
        t[todo] = (k[todo] - 1 + b) / steps
        poses[todo] = lo + b[:, None] * (hi - lo)
    return t, poses


@dataclass(frozen=True, eq=False)
class ContactManifold:
    """Contact points between polygons P and Q (world, m).

    ``points`` (k, 2): one (vertex-edge) or two (edge-edge) points; ``normal`` (2,): unit normal from P
    towards Q (the direction Q is pushed); ``gaps`` (k,): separation of each point from the reference
    edge along ``normal`` (negative when penetrating); ``kind``: ``'vertex_edge'``, ``'edge_edge'`` or
    ``'vertex_vertex'`` (separated, nearest points at corners: the normal joins them).
    """

    points: np.ndarray
    normal: np.ndarray
    gaps: np.ndarray
    kind: str


def _max_separation(a, b):
    """Largest separation of polygon b from an edge of a: ``(value, edge index)``."""
    start, _, n, valid = _edges(a)
    sep = (b @ n.T - np.sum(start * n, axis=1)).min(axis=0)  # (Ea,)
    sep = np.where(valid, sep, -np.inf)
    i = int(np.argmax(sep))
    return float(sep[i]), i


def contact_manifold(p, q, parallel_tol: float = 0.1) -> ContactManifold:
    """Contact points of two nearby convex polygons ``p`` (K1, 2) and ``q`` (K2, 2), world frame.

    The reference edge is the edge (of either polygon) with the largest separation from the other.
    When the other polygon has an edge within ``parallel_tol`` rad of anti-parallel whose projection
    overlaps the reference edge, the contact is edge-edge: the two end points of that edge clipped to
    the reference edge. Otherwise vertex-edge: the other polygon's vertex deepest along the normal.
    """
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    sp, ip = _max_separation(p, q)
    sq, iq = _max_separation(q, p)
    if sq > sp + 1e-9:
        ref, inc, i, sign = q, p, iq, -1.0
    else:
        ref, inc, i, sign = p, q, ip, 1.0
    start, e, n, valid = _edges(ref)
    a, n_ref = start[i], n[i]
    u = e[i] / np.linalg.norm(e[i])
    istart, ie, inorm, ivalid = _edges(inc)
    align = np.where(ivalid, inorm @ n_ref, np.inf)
    j = int(np.argmin(align))
    normal = sign * n_ref
    if align[j] <= -np.cos(parallel_tol):
        c, d = istart[j], istart[j] + ie[j]
        lo, hi = 0.0, float(np.dot(e[i], u))
        tc, td = float(np.dot(c - a, u)), float(np.dot(d - a, u))
        if td != tc:
            s0 = (np.clip(tc, lo, hi) - tc) / (td - tc)
            s1 = (np.clip(td, lo, hi) - tc) / (td - tc)
            p0, p1 = c + s0 * (d - c), c + s1 * (d - c)
            if np.linalg.norm(p1 - p0) > 1e-9:
                pts = np.array([p0, p1])
                return ContactManifold(pts, normal, (pts - a) @ n_ref, "edge_edge")
    depth = (inc - a) @ n_ref
    k = int(np.argmin(depth))
    along = float(np.dot(inc[k] - a, u))
    if max(sp, sq) > 0.0 and not -1e-12 <= along <= float(np.dot(e[i], u)) + 1e-12:
        return _vertex_vertex(inc, ref, sign)
    return ContactManifold(inc[k][None, :], normal, depth[k : k + 1].copy(), "vertex_edge")


def _closest_on_boundary(points, poly):
    """Per point ``(P, 2)``: distance to the boundary of ``poly`` (K, 2) and the nearest boundary point."""
    a, e = poly, _next(poly) - poly
    d = points[:, None, :] - a[None]
    t = np.clip(np.einsum("pkd,kd->pk", d, e) / np.maximum(np.einsum("kd,kd->k", e, e), _EDGE_EPS**2), 0.0, 1.0)
    c = a[None] + t[..., None] * e[None]
    dist = np.hypot(*(points[:, None, :] - c).transpose(2, 0, 1))
    j = np.argmin(dist, axis=1)
    rows = np.arange(len(points))
    return dist[rows, j], c[rows, j]


def _vertex_vertex(inc, ref, sign) -> ContactManifold:
    """Separated polygons whose nearest incident vertex lies beyond the reference edge's ends: the normal
    joins the two nearest boundary points (docs/step_model.md), the point lies on the incident polygon."""
    d_inc, c_ref = _closest_on_boundary(inc, ref)  # incident vertices to the reference boundary
    d_ref, c_inc = _closest_on_boundary(ref, inc)  # reference vertices to the incident boundary
    i, j = int(np.argmin(d_inc)), int(np.argmin(d_ref))
    if d_inc[i] <= d_ref[j]:
        d, on_inc, on_ref = float(d_inc[i]), inc[i], c_ref[i]
    else:
        d, on_inc, on_ref = float(d_ref[j]), c_inc[j], ref[j]
    normal = sign * (on_inc - on_ref) / max(d, 1e-300)
    return ContactManifold(on_inc[None, :].copy(), normal, np.array([d]), "vertex_vertex")


@dataclass(frozen=True, eq=False)
class SweptContact:
    """First contact of a moving polygon: fraction ``t`` of the motion, the mover's ``pose`` then, and the
    :class:`ContactManifold` there (``manifold.normal`` points from the mover into the other polygon)."""

    t: float
    pose: np.ndarray
    manifold: ContactManifold


def swept_contact(body_vertices, path, polygon, tol: float = 1e-9) -> SweptContact | None:
    """Time, pose and contact normal where a polygon moving along ``path`` (S+1, 3) first touches the
    static convex ``polygon`` (K, 2, world); ``None`` when it never does (see :func:`first_contact`)."""
    t, poses = first_contact(body_vertices, path, np.asarray(polygon, float)[None], tol=tol)
    if np.isnan(t[0]):
        return None
    man = contact_manifold(transform_many(body_vertices, poses[0]), polygon)
    return SweptContact(float(t[0]), poses[0], man)
