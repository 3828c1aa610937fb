"""The validator's own planar geometry (it shares no code with the planner or ``ca3p_msgs_py.geometry``).

Polygons are ``(N, 2)`` arrays of vertices in metres, convex and counter-clockwise; poses are
``(x, y, theta)`` of a body frame in ``world``. Signed distances are positive when apart and
negative (minus the penetration depth) when overlapping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ca3p_msgs_py.tabletop import active_rod_radius

#: Rod (pusher) disc radius (m): the active ``tabletop.yaml``'s, the file the model reads too.
ROD_RADIUS = active_rod_radius()
#: Two edges count as parallel (edge-edge contact) within this angle (rad).
PARALLEL_ANGLE = 0.1


def rot(theta: float) -> np.ndarray:
    """2x2 rotation matrix of ``theta`` (rad)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def wrap(theta: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (float(theta) + math.pi) % (2.0 * math.pi) - math.pi


def to_world(points: np.ndarray, pose) -> np.ndarray:
    """Body-frame points ``(N, 2)`` mapped to ``world`` by ``pose``."""
    return np.asarray(points, float) @ rot(pose[2]).T + np.array([pose[0], pose[1]], float)


def interpolate_pose(a, b, alpha: float) -> np.ndarray:
    """Pose a fraction ``alpha`` of the way from ``a`` to ``b`` (angle along the shorter arc)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.array([a[0] + alpha * (b[0] - a[0]), a[1] + alpha * (b[1] - a[1]), a[2] + alpha * wrap(b[2] - a[2])])


def outward_normals(poly: np.ndarray) -> np.ndarray:
    """Outward unit normals of the edges (edge i from vertex i to i+1) of a CCW polygon."""
    e = np.roll(poly, -1, axis=0) - poly
    n = np.stack([e[:, 1], -e[:, 0]], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _max_separation(p: np.ndarray, q: np.ndarray) -> tuple[float, int, bool]:
    """Largest separation of ``q`` from the edge lines of ``p`` and vice versa.

    Returns ``(sep, edge, on_q)``: ``edge`` indexes the edge of ``q`` when ``on_q`` else of ``p``.
    """
    best = (-math.inf, -1, False)
    for a, b, flag in ((p, q, False), (q, p, True)):
        n = outward_normals(a)
        sep = np.min(b @ n.T, axis=0) - np.sum(a * n, axis=1)
        i = int(np.argmax(sep))
        if sep[i] > best[0]:
            best = (float(sep[i]), i, flag)
    return best


def point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray, float]:
    """Distance from ``p`` to segment ab, the closest point and its parameter in [0, 1]."""
    d = b - a
    u = float(np.clip(np.dot(p - a, d) / max(float(np.dot(d, d)), 1e-300), 0.0, 1.0))
    c = a + u * d
    return float(math.hypot(*(p - c))), c, u


def _points_to_segments(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distances (P, E) from each point to each edge segment of ``poly``."""
    a = poly
    d = np.roll(poly, -1, axis=0) - poly
    rel = points[:, None, :] - a[None, :, :]
    u = np.clip(np.einsum("pek,ek->pe", rel, d) / np.einsum("ek,ek->e", d, d), 0.0, 1.0)
    diff = rel - u[:, :, None] * d[None, :, :]
    return np.hypot(diff[..., 0], diff[..., 1])


def penetration(p: np.ndarray, q: np.ndarray) -> float:
    """Minimum penetration depth (m) of two convex polygons by the separating-axis test; <= 0 when apart
    (then minus a lower bound of the gap)."""
    return -_max_separation(p, q)[0]


def polygon_distance(p: np.ndarray, q: np.ndarray) -> float:
    """Signed distance (m) between convex polygons: the exact gap when apart, minus the
    minimum penetration depth (separating-axis test) when overlapping."""
    sep, _, _ = _max_separation(p, q)
    if sep <= 0.0:
        return sep
    return float(min(_points_to_segments(p, q).min(), _points_to_segments(q, p).min()))


def disc_polygon_distance(centre, radius: float, poly: np.ndarray) -> float:
    """Signed distance (m) between a disc and a convex polygon (negative: overlap depth)."""
    c = np.asarray(centre, float)
    n = outward_normals(poly)
    s = np.einsum("ij,ij->i", c[None, :] - poly, n)
    if np.all(s <= 0.0):  # centre inside
        return float(np.max(s)) - radius
    return float(_points_to_segments(c[None, :], poly).min()) - radius


def min_penetration(p: np.ndarray, q: np.ndarray) -> tuple[float, np.ndarray]:
    """Depth (m) and unit direction to translate ``q`` by to separate it from ``p`` (depth <= 0: apart)."""
    sep, i, on_q = _max_separation(p, q)
    n = outward_normals(q if on_q else p)[i]
    return -sep, (-n if on_q else n)


@dataclass
class ContactPoint:
    """A body-body contact: ``point`` (world, m) on the boundary of body ``b`` (the incident body)
    or of ``a``; ``normal`` is the unit normal from ``a`` to ``b``; ``gap`` the signed gap (m) along it."""

    point: np.ndarray
    normal: np.ndarray
    gap: float


def contact_points(pa: np.ndarray, pb: np.ndarray) -> list[ContactPoint]:
    """Contact points between convex polygons ``pa`` and ``pb`` (world), as step_model.md defines them.

    The reference edge is the one of largest separation; an edge of the other polygon parallel to it
    within 0.1 rad and overlapping it gives edge-edge contact (the clipped overlap's two end points),
    otherwise vertex-edge (the other polygon's nearest vertex, the edge's outward normal). When the
    nearest vertex lies beyond the reference edge's ends (vertex-vertex), the normal joins the two
    nearest points.
    """
    sep, i, on_b = _max_separation(pa, pb)
    ref, inc = (pb, pa) if on_b else (pa, pb)
    sign = -1.0 if on_b else 1.0  # turns a normal from ref to inc into one from a to b
    n = outward_normals(ref)[i]
    e0, e1 = ref[i], ref[(i + 1) % len(ref)]
    length = float(math.hypot(*(e1 - e0)))
    t = (e1 - e0) / length
    inc_n = outward_normals(inc)
    j = int(np.argmin(inc_n @ n))
    if math.acos(float(np.clip(-inc_n[j] @ n, -1.0, 1.0))) < PARALLEL_ANGLE:
        f0, f1 = inc[j], inc[(j + 1) % len(inc)]
        u0, u1 = float((f0 - e0) @ t), float((f1 - e0) @ t)
        lo, hi = max(min(u0, u1), 0.0), min(max(u0, u1), length)
        if hi - lo > 1e-9 and abs(u1 - u0) > 1e-12:
            pts = [f0 + (f1 - f0) * (u - u0) / (u1 - u0) for u in (lo, hi)]
            return [ContactPoint(p, sign * n, float((p - e0) @ n)) for p in pts]
    k = int(np.argmin((inc - e0) @ n))
    v = inc[k]
    u = float((v - e0) @ t)
    if -1e-12 <= u <= length + 1e-12 or sep <= 0.0:
        return [ContactPoint(v, sign * n, float((v - e0) @ n))]
    # vertex-vertex: nearest points of the two boundaries
    best = (math.inf, None, None)
    for a, b, flip in ((inc, ref, 1.0), (ref, inc, -1.0)):
        for v in a:
            for m in range(len(b)):
                d, c, _ = point_segment(v, b[m], b[(m + 1) % len(b)])
                if d < best[0]:
                    best = (d, v, c) if flip > 0 else (d, c, v)
    d, v_inc, c_ref = best
    direction = (v_inc - c_ref) / max(d, 1e-300)
    return [ContactPoint(v_inc, sign * direction, d)]


@dataclass(frozen=True)
class Face:
    """Face ``i`` of a footprint in the body frame: midpoint, unit tangent (CCW), inward normal, half length."""

    mid: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    half_length: float


def face(vertices: np.ndarray, i: int) -> Face:
    """The body-frame face ``i`` (edge from vertex ``i`` to ``i+1``) of a CCW footprint."""
    a, b = vertices[i], vertices[(i + 1) % len(vertices)]
    d = b - a
    length = float(math.hypot(*d))
    t = d / length
    return Face((a + b) / 2.0, t, np.array([-t[1], t[0]]), length / 2.0)


def contact_point_body(vertices: np.ndarray, i: int, offset: float) -> np.ndarray:
    """Body-frame contact point on face ``i`` at ``offset`` (m) from the midpoint along the tangent."""
    f = face(vertices, i)
    return f.mid + offset * f.tangent


def rod_axis(vertices: np.ndarray, pose, i: int, offset: float, radius: float = ROD_RADIUS) -> np.ndarray:
    """World position of the rod axis touching face ``i`` at ``offset``: contact point - r n (outside)."""
    f = face(vertices, i)
    return to_world((f.mid + offset * f.tangent - radius * f.normal)[None, :], pose)[0]
