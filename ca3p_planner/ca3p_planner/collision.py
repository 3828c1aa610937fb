"""Collision geometry of convex polygons and discs, vectorised over many polygons at once.

Polygons are counter-clockwise vertex arrays ``(K, 2)`` in metres, all in one frame (``world``
unless said otherwise). A stack of polygons is ``(M, K, 2)``: polygons with fewer vertices are padded
by repeating their last vertex (:func:`pad_polygons`); padded zero-length edges are ignored. Poses are
``(x, y, theta)``. Signed distances (m) are positive for the gap between separate shapes and minus the
penetration depth for overlapping ones. :mod:`ca3p_msgs_py.geometry` holds the scalar helpers
(``transform``, ``edge_normals``, ``penetration_depth``); this module adds the batched versions, exact
distances, swept first contact and contact points. The work is done by the compiled kernels of
:mod:`ca3p_planner.kernels.polygons` and :mod:`ca3p_planner.kernels.polygon_contact`: each function here
broadcasts its leading dimensions, flattens them into one contiguous stack, calls its kernel once and
restores the shape.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import polygon_contact as kc
from .kernels import polygons as kp

#: :class:`ContactManifold` ``kind`` by the kernels' ``KIND_*`` code.
_KIND_NAMES = {kc.KIND_VERTEX_EDGE: "vertex_edge", kc.KIND_EDGE_EDGE: "edge_edge",
               kc.KIND_VERTEX_VERTEX: "vertex_vertex"}


def _as_float(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def _c(x) -> np.ndarray:
    """``x`` as the kernels take it: C-contiguous, writeable float64 (a read-only view would compile anew)."""
    a = np.asarray(x, dtype=np.float64)
    return a if a.flags.c_contiguous and a.flags.writeable else np.array(a, order="C")


def _broadcast_shape(shapes) -> tuple[int, ...]:
    """``np.broadcast_shapes`` for the few short shapes here, without its overhead (it dominated small calls)."""
    ndim = max(len(s) for s in shapes)
    out = []
    for axis in range(-ndim, 0):
        sizes = {s[axis] for s in shapes if len(s) >= -axis} - {1}
        if len(sizes) > 1:
            raise ValueError(f"shapes {shapes} do not broadcast")
        out.append(sizes.pop() if sizes else 1)
    return tuple(out)


def _stacks(*arrays_and_tails):
    """Broadcast ``(array, n_tail_dims)`` pairs over their leading dimensions: the batch shape and each array
    as a C-contiguous float64 stack ``(N, *tail)``."""
    arrays = [_as_float(a) for a, _ in arrays_and_tails]
    tails = [a.shape[a.ndim - n:] for a, (_, n) in zip(arrays, arrays_and_tails)]
    leads = [a.shape[: a.ndim - len(t)] for a, t in zip(arrays, tails)]
    batch = leads[0] if all(lead == leads[0] for lead in leads) else _broadcast_shape(leads)
    stacks = []
    for a, tail, lead in zip(arrays, tails, leads):
        if lead == batch:
            stacks.append(_c(a.reshape((-1, *tail))))
        else:  # one copy, broadcast by numpy's assignment
            out = np.empty(batch + tail)
            out[...] = a
            stacks.append(out.reshape((-1, *tail)))
    return batch, stacks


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
    batch, (v, p) = _stacks((vertices, 2), (poses, 1))
    return kp.transform_stack(v, p).reshape(batch + v.shape[1:])


def sat_penetration(p, q):
    """Minimum translation of convex polygons ``p`` (..., K1, 2) and ``q`` (..., K2, 2) (batched).

    Returns ``(depth, direction)``: ``depth`` (...) is the smallest distance q must move to separate from
    p (> 0 when they overlap, else minus the largest separating gap along an edge normal), and
    ``direction`` (..., 2) the unit vector to move q along (pointing from p towards q).
    """
    batch, (a, b) = _stacks((p, 2), (q, 2))
    depth, direction = kp.sat_penetration_stack(a, b)
    return depth.reshape(batch), direction.reshape(batch + (2,))


def overlaps(p, q, margin: float = 1e-9) -> np.ndarray:
    """Batched overlap test: True where convex polygons overlap by more than ``margin`` (m)."""
    return sat_depth(p, q) > margin


def point_segment_distance(points, a, b) -> np.ndarray:
    """Distances (m) from points ``(..., P, 2)`` to segments ``a``-``b`` ``(..., S, 2)``: ``(..., P, S)``."""
    batch, (pt, sa, sb) = _stacks((points, 2), (a, 2), (b, 2))
    return kp.point_segment_distance_stack(pt, sa, sb).reshape(batch + (pt.shape[1], sa.shape[1]))


def sat_depth(p, q) -> np.ndarray:
    """Batched penetration depth of convex polygons (m): > 0 overlap, else minus the largest SAT gap
    (a lower bound of the distance). Like :func:`sat_penetration` without the direction."""
    batch, (a, b) = _stacks((p, 2), (q, 2))
    return kp.sat_depth_stack(a, b).reshape(batch)


def separation_distance(p, q) -> np.ndarray:
    """Batched distance (m) between the boundaries of convex polygons: the exact gap when they are
    disjoint (smallest vertex-to-edge distance both ways); meaningless when they overlap."""
    batch, (a, b) = _stacks((p, 2), (q, 2))
    return kp.separation_distance_stack(a, b).reshape(batch)


def polygon_distance(p, q) -> np.ndarray:
    """Signed distance (m) between convex polygons (batched): gap when apart, minus depth when overlapping."""
    batch, (a, b) = _stacks((p, 2), (q, 2))
    return kp.polygon_distance_stack(a, b).reshape(batch)


def disc_polygon_distance(centre, radius, polygons) -> np.ndarray:
    """Signed distance (m) from a disc (centre ``(..., 2)``, radius m) to convex polygons ``(..., K, 2)``."""
    batch, (c, p) = _stacks((centre, 1), (polygons, 2))
    return kp.disc_polygon_distance_stack(c, float(radius), p).reshape(batch)


def bounding_circles(polygons):
    """Centres (vertex mean, ``(M, 2)``) and radii ``(M,)`` of circles holding each polygon."""
    p = np.asarray(polygons, float)
    centre = p.mean(axis=-2)
    radius = np.linalg.norm(p - centre[..., None, :], axis=-1).max(axis=-1)
    return centre, radius


def circles_near(centre, radius: float, centres, radii) -> np.ndarray:
    """Broadphase: indices of the circles ``(centres (M, 2), radii (M,))`` within ``radius`` of ``centre``."""
    return circle_pairs_near(_as_float(centre)[None], radius, centres, radii)[1]


def circle_pairs_near(points, radius: float, centres, radii) -> tuple[np.ndarray, np.ndarray]:
    """Broadphase of many points at once: the pairs ``(i, j)`` where ``points[i]`` (``(N, 2)``) lies within
    ``radius`` (m) of the circle ``(centres[j], radii[j])`` (``(M, 2)``, ``(M,)``)."""
    return kp.circle_pairs_near_kernel(_c(points), float(radius), _c(centres), _c(radii))


def first_contact(body_vertices, path, polygons, tol: float = 1e-5, contact_distance: float = 0.0):
    """First contact of a polygon moving along ``path`` with static polygons (vectorised over them).

    ``body_vertices`` (K, 2) in the moving body's frame; ``path`` (S+1, 3) its poses over the motion (e.g.
    the Euler sub-step poses), linearly interpolated in between; ``polygons`` (M, K2, 2) in world.
    Contact is a signed distance ``<= contact_distance``. Returns ``(t, poses)``: ``t`` (M,) the
    fraction of the motion at first contact (0 if already in contact, ``nan`` if never), found by
    regula falsi (Illinois) on the signed distance until it lies in ``(-tol, 0]`` (m); ``poses`` (M, 3)
    the moving body's pose then, just touching (``nan`` if never).
    """
    return kc.first_contact_stack(_c(body_vertices), _c(path), _c(polygons), float(tol), float(contact_distance))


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


def contact_manifold(p, q, parallel_tol: float = 0.1) -> ContactManifold:
    """Contact points of two nearby convex polygons ``p`` (K1, 2) and ``q`` (K2, 2), world frame.

    The reference edge is the edge (of either polygon) with the largest separation from the other.
    When the other polygon has an edge within ``parallel_tol`` rad of anti-parallel whose projection
    overlaps the reference edge, the contact is edge-edge: the two end points of that edge clipped to
    the reference edge. Otherwise vertex-edge: the other polygon's vertex deepest along the normal
    (vertex-vertex when they are separated and that vertex lies beyond the reference edge's ends).
    """
    points, n, normal, gaps, kind = kc.contact_manifold_pair(_c(p), _c(q), float(parallel_tol))
    return ContactManifold(points[:n].copy(), normal, gaps[:n].copy(), _KIND_NAMES[kind])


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
    body = _c(body_vertices)
    obstacle = _c(polygon)
    t, x, y, theta = kc.first_contact_pair(body, _c(path), obstacle, float(tol), 0.0)
    if np.isnan(t):
        return None
    pose = np.array([x, y, theta])
    return SweptContact(float(t), pose, contact_manifold(transform_many(body, pose), obstacle))
