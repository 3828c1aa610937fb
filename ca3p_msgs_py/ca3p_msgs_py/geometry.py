"""Planar geometry of convex polygons shared by every package.

Conventions: polygons are ``(N, 2)`` float arrays of vertices in metres, convex and
counter-clockwise; a planar pose is ``(x, y, theta)`` of a body frame in ``world``
(theta in radians about +z). Edge ``i`` runs from vertex ``i`` to vertex ``i + 1``.
"""

from __future__ import annotations

import math

import numpy as np

#: Numerical tolerance on lengths (m) used by the shared predicates.
EPS = 1e-9


def rotation(theta: float) -> np.ndarray:
    """2x2 rotation matrix of angle ``theta`` (rad)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def wrap_angle(theta):
    """Wrap an angle (or array of angles) to [-pi, pi)."""
    return (np.asarray(theta) + np.pi) % (2.0 * np.pi) - np.pi


def transform(points: np.ndarray, pose) -> np.ndarray:
    """Map body-frame points ``(N, 2)`` into ``world`` with the planar ``pose``."""
    x, y, theta = pose
    return np.asarray(points, float) @ rotation(theta).T + np.array([x, y])


def inverse_transform(points: np.ndarray, pose) -> np.ndarray:
    """Map ``world`` points ``(N, 2)`` into the body frame of ``pose``."""
    x, y, theta = pose
    return (np.asarray(points, float) - np.array([x, y])) @ rotation(theta)


def box_vertices(a: float, b: float) -> np.ndarray:
    """Counter-clockwise vertices of an ``a`` (along x) by ``b`` (along y) box centred at 0.

    The order makes edge 0 the +x face, 1 the +y face, 2 the -x face and 3 the -y face.
    """
    ha, hb = a / 2.0, b / 2.0
    return np.array([[ha, -hb], [ha, hb], [-ha, hb], [-ha, -hb]], float)


def signed_area(vertices: np.ndarray) -> float:
    """Shoelace area (m^2): positive for counter-clockwise vertices."""
    v = np.asarray(vertices, float)
    w = np.roll(v, -1, axis=0)
    return 0.5 * float(np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))


def area_centroid(vertices: np.ndarray) -> np.ndarray:
    """Area centroid of a simple polygon, in the polygon's own frame (m)."""
    v = np.asarray(vertices, float)
    w = np.roll(v, -1, axis=0)
    cross = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    a = 0.5 * cross.sum()
    return np.array([((v[:, 0] + w[:, 0]) * cross).sum(), ((v[:, 1] + w[:, 1]) * cross).sum()]) / (6.0 * a)


def is_convex_ccw(vertices: np.ndarray) -> bool:
    """True when the polygon is strictly convex and counter-clockwise (no repeated vertices)."""
    v = np.asarray(vertices, float)
    if len(v) < 3:
        return False
    e = np.roll(v, -1, axis=0) - v
    if np.any(np.hypot(e[:, 0], e[:, 1]) < EPS):
        return False
    f = np.roll(e, -1, axis=0)
    cross = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
    # strictly left turns everywhere and a single winding
    turning = np.sum(np.arctan2(cross, np.sum(e * f, axis=1)))
    return bool(np.all(cross > EPS * EPS) and abs(turning - 2.0 * np.pi) < 1e-6)


def edge_normals(vertices: np.ndarray) -> np.ndarray:
    """Outward unit normals ``(..., N, 2)`` of the edges of counter-clockwise polygons ``(..., N, 2)``."""
    v = np.asarray(vertices, float)
    e = np.roll(v, -1, axis=-2) - v
    n = np.stack([e[..., 1], -e[..., 0]], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _mean_distance_triangle(p1: np.ndarray, p2: np.ndarray) -> float:
    """Integral of |r| over the triangle (0, p1, p2), exact (polar form)."""
    d = p2 - p1
    length = math.hypot(*d)
    if length < EPS:
        return 0.0
    h = abs(p1[0] * d[1] - p1[1] * d[0]) / length  # distance of the edge line from 0
    if h < EPS:
        return 0.0
    # angles of p1 and p2 measured from the foot of the perpendicular
    t1 = float(np.dot(p1, d)) / length
    t2 = float(np.dot(p2, d)) / length

    def prim(t: float) -> float:
        # integral of sec^3(u) du with tan(u) = t / h, times h^3 / 3
        u = math.atan2(t, h)
        sec = 1.0 / math.cos(u)
        tan = math.tan(u)
        return h ** 3 / 3.0 * 0.5 * (sec * tan + math.log(abs(sec + tan)))

    return abs(prim(t2) - prim(t1))


def limit_surface_c(vertices: np.ndarray, centre: np.ndarray | None = None) -> float:
    """Limit-surface length c (m) of a convex polygon under uniform pressure.

    c is the mean distance of the footprint from ``centre`` (default: the area centroid),
    the ratio of the maximum friction moment to the maximum friction force. For a rectangle
    with half sides p, q this is the closed form of docs/paper_notes.md#limit-surface (1/c^2 = 726.1 for 0.07 x 0.12).
    """
    v = np.asarray(vertices, float)
    c0 = area_centroid(v) if centre is None else np.asarray(centre, float)
    r = v - c0
    total = sum(_mean_distance_triangle(r[i], r[(i + 1) % len(r)]) for i in range(len(r)))
    return total / abs(signed_area(v))


def polygons_overlap(p: np.ndarray, q: np.ndarray, margin: float = EPS) -> bool:
    """Separating-axis test: True when two convex polygons overlap by more than ``margin`` (m).

    Touching polygons (penetration below ``margin``) do not overlap.
    """
    return penetration_depth(p, q) > margin


def penetration_depth(p: np.ndarray, q: np.ndarray) -> float:
    """Smallest translation distance (m) separating two convex polygons; <= 0 when apart.

    A negative value is minus the largest separating gap along an edge normal (a lower bound
    of the true distance).
    """
    best = math.inf
    for a, b in ((p, q), (q, p)):
        n = edge_normals(a)
        pa = a @ n.T  # (Na, E)
        pb = b @ n.T
        depth = np.minimum(pa.max(axis=0) - pb.min(axis=0), pb.max(axis=0) - pa.min(axis=0))
        best = min(best, float(depth.min()))
    return best


def polygon_distances(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Signed distance (m) between convex polygons ``p`` ``(..., N, 2)`` and ``q`` ``(..., K, 2)``, batch
    dimensions broadcast: the exact gap where two are apart (disjoint convex polygons are nearest at a
    vertex of one and an edge of the other), minus the penetration depth (separating-axis test) where
    they overlap.
    """
    p, q = np.asarray(p, float), np.asarray(q, float)
    batch = np.broadcast_shapes(p.shape[:-2], q.shape[:-2])
    p, q = np.broadcast_to(p, batch + p.shape[-2:]), np.broadcast_to(q, batch + q.shape[-2:])
    axes = np.swapaxes(np.concatenate([edge_normals(p), edge_normals(q)], axis=-2), -1, -2)  # (..., 2, N + K)
    pa, pb = p @ axes, q @ axes  # projections on every axis: (..., N, N + K), (..., K, N + K)
    depth = np.minimum(pa.max(axis=-2) - pb.min(axis=-2), pb.max(axis=-2) - pa.min(axis=-2)).min(axis=-1)
    gap = np.minimum(_vertex_edge_distance(p, q), _vertex_edge_distance(q, p))
    return np.where(depth > 0.0, -depth, gap)


def polygon_distance(p: np.ndarray, q: np.ndarray) -> float:
    """Signed distance (m) between two convex polygons ``(N, 2)``, ``(K, 2)``; see :func:`polygon_distances`."""
    return float(polygon_distances(p, q))


def _vertex_edge_distance(points: np.ndarray, polygons: np.ndarray) -> np.ndarray:
    """Least distance (m) from the points ``(..., P, 2)`` to the edges of the polygons ``(..., K, 2)``: ``(...)``."""
    ax, ay = polygons[..., None, :, 0], polygons[..., None, :, 1]  # (..., 1, K) edge starts
    ends = np.roll(polygons, -1, axis=-2)[..., None, :, :]
    ex, ey = ends[..., 0] - ax, ends[..., 1] - ay  # edge vectors
    dx, dy = points[..., :, None, 0] - ax, points[..., :, None, 1] - ay  # (..., P, K)
    t = np.clip((dx * ex + dy * ey) / np.maximum(ex * ex + ey * ey, EPS * EPS), 0.0, 1.0)
    return np.hypot(dx - t * ex, dy - t * ey).min(axis=(-1, -2))


def point_in_box(points: np.ndarray, xlim, ylim, margin: float = 0.0) -> np.ndarray:
    """Boolean array: which ``(N, 2)`` points lie inside the axis-aligned box, shrunk by ``margin``."""
    pts = np.atleast_2d(points)
    return (
        (pts[:, 0] >= xlim[0] + margin - EPS)
        & (pts[:, 0] <= xlim[1] - margin + EPS)
        & (pts[:, 1] >= ylim[0] + margin - EPS)
        & (pts[:, 1] <= ylim[1] - margin + EPS)
    )
