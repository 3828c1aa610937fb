"""Kernels of the object-interaction model's checks: broadphase over obstacle bounding circles, the target's
per-node predicates (touching, pose valid, rods fit) and the rejection checks after a step.

World frame, metres, radians. The model's arrays, precomputed once per scene by
:class:`~ca3p_planner.interaction.InteractionModel` (all C-contiguous float64 unless said):

- the target: ``tverts`` (K, 2) vertices in its scene body frame, ``tcentroid`` (2,) its area centroid in that
  frame, ``tradius`` (m) the radius of its bounding circle about the centroid;
- its faces ``faces`` (F, 5), per face in the centroid frame: midpoint ``(x, y)``, unit tangent ``(x, y)`` and
  the largest allowed ``|s|`` (m);
- the obstacles in scene order: ``verts`` (M, K2, 2) padded vertices in their body frames, ``centroids``
  (M, 2), ``radii`` (M,) bounding circles, ``fixed`` (M,) int64 (1: fixed);
- ``limits`` ``(x_min, x_max, y_min, y_max)`` the workspace (m), ``rod_radius`` (m);
- ``bounds`` (4,) ``(x_min, x_max, y_min, y_max)`` (m) where a movable obstacle's footprint must stay (the table,
  or the table and the workspace: :meth:`ca3p_msgs_py.tabletop.Tabletop.obstacle_bounds`).

Poses are scene body-frame poses ``(x, y, theta)``: ``tp`` (3,) the target's, ``op`` (M, 3) the obstacles'.
Reason codes are the ``REASON_*`` constants (:data:`REASONS` names them). Arithmetic follows the numpy code
these kernels replace operation by operation (products of 2-vectors rounded by
:func:`~ca3p_planner.kernels.polygons.dot_mv` where it multiplied a matrix by a vector), so branches agree.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .polygons import (
    disc_polygon_distance_pair,
    dot_mv,
    sat_depth_pair,
    sat_penetration_pair,
    separation_distance_pair,
    transform_into,
    transform_stack,
)

(REASON_OK, REASON_FIXED, REASON_ROD, REASON_OVERLAP, REASON_WORKSPACE, REASON_OFFSET, REASON_LCP,
 REASON_OBSTACLE_BOUNDS) = range(8)
#: :class:`~ca3p_planner.interaction.StepOutcome` ``reason`` by code.
REASONS = (None, "fixed_contact", "rod_collision", "overlap", "workspace", "contact_offset", "lcp_failed",
           "obstacle_bounds")
#: Slack (m) of the workspace test on polygon vertices, as :func:`ca3p_msgs_py.geometry.point_in_box`'s EPS.
WORKSPACE_EPS = 1e-9


@njit(cache=True)
def centroid_pose(x: float, y: float, theta: float, cx: float, cy: float):
    """World centroid-frame pose ``(x, y, theta)`` of a body at scene pose ``(x, y, theta)`` whose centroid is
    ``(cx, cy)`` in its body frame."""
    if cx == 0.0 and cy == 0.0:
        return x, y, theta
    c, s = math.cos(theta), math.sin(theta)
    return x + c * cx - s * cy, y + s * cx + c * cy, theta


@njit(cache=True)
def body_pose(x: float, y: float, theta: float, cx: float, cy: float):
    """Scene pose of a body from its world centroid-frame pose (inverse of :func:`centroid_pose`)."""
    if cx == 0.0 and cy == 0.0:
        return x, y, theta
    c, s = math.cos(theta), math.sin(theta)
    return x - c * cx + s * cy, y - s * cx - c * cy, theta


@njit(cache=True)
def centres_of(op, centroids):
    """World centroids (M, 2) of the obstacles at poses ``op`` (M, 3)."""
    out = np.empty((op.shape[0], 2))
    for j in range(op.shape[0]):
        c, s = math.cos(op[j, 2]), math.sin(op[j, 2])
        out[j, 0] = op[j, 0] + c * centroids[j, 0] - s * centroids[j, 1]
        out[j, 1] = op[j, 1] + s * centroids[j, 0] + c * centroids[j, 1]
    return out


@njit(cache=True)
def near(px: float, py: float, radius: float, centres, radii, j: int) -> bool:
    """Broadphase: the circle ``(centres[j], radii[j])`` comes within ``radius`` (m) of ``(px, py)``."""
    return math.hypot(px - centres[j, 0], py - centres[j, 1]) <= radius + radii[j]


@njit(cache=True)
def target_polygon(tverts, x: float, y: float, theta: float):
    """The target's world polygon (K, 2) at scene pose ``(x, y, theta)``."""
    out = np.empty(tverts.shape)
    transform_into(tverts, x, y, theta, out)
    return out


@njit(cache=True)
def in_workspace(poly, limits) -> bool:
    """All vertices of ``poly`` (K, 2) inside the workspace ``limits`` (with :data:`WORKSPACE_EPS`)."""
    for k in range(poly.shape[0]):
        if not (poly[k, 0] >= limits[0] - WORKSPACE_EPS and poly[k, 0] <= limits[1] + WORKSPACE_EPS
                and poly[k, 1] >= limits[2] - WORKSPACE_EPS and poly[k, 1] <= limits[3] + WORKSPACE_EPS):
            return False
    return True


@njit(cache=True)
def rod_position(tp, tcentroid, faces, face: int, s: float, rod_radius: float):
    """Rod axis ``(x, y)`` in world (m): the contact point at offset ``s`` (m) on ``face`` less ``rod_radius``
    along the inward normal, the target at ``tp``."""
    mx, my, tx, ty = faces[face, 0], faces[face, 1], faces[face, 2], faces[face, 3]
    qx, qy = mx + s * tx + rod_radius * ty, my + s * ty - rod_radius * tx  # n = (-ty, tx)
    x, y, th = centroid_pose(tp[0], tp[1], tp[2], tcentroid[0], tcentroid[1])
    c, sn = math.cos(th), math.sin(th)
    return x + c * qx - sn * qy, y + sn * qx + c * qy


@njit(cache=True)
def rod_checks(rods, op, verts, centroids, radii, limits, rod_radius: float, rod_tolerance: float):
    """Per rod disc centre ``rods`` (D, 2): the whole disc inside the workspace (1e-9 m slack), and overlapping
    no obstacle at ``op`` by more than ``rod_tolerance`` (m). Two boolean arrays (D,)."""
    lo_x, lo_y = limits[0] + rod_radius, limits[2] + rod_radius
    hi_x, hi_y = limits[1] - rod_radius, limits[3] - rod_radius
    n = rods.shape[0]
    inside = np.empty(n, np.bool_)
    clear = np.ones(n, np.bool_)
    centres = centres_of(op, centroids)
    poly = np.empty(verts.shape[1:])
    for i in range(n):
        x, y = rods[i, 0], rods[i, 1]
        inside[i] = x >= lo_x - 1e-9 and y >= lo_y - 1e-9 and x <= hi_x + 1e-9 and y <= hi_y + 1e-9
        for j in range(op.shape[0]):
            if clear[i] and near(x, y, rod_radius, centres, radii, j):
                transform_into(verts[j], op[j, 0], op[j, 1], op[j, 2], poly)
                if disc_polygon_distance_pair(x, y, rod_radius, poly) < -rod_tolerance:
                    clear[i] = False
    return inside, clear


@njit(cache=True)
def rods_fit(tp, op, tcentroid, faces, verts, centroids, radii, limits, rod_radius: float, rod_tolerance: float,
             face_list, s: float, approach: float):
    """Per face of ``face_list`` (F,) int64: the rod at offset ``s`` (m) fits (inside the workspace, clear of the
    obstacles at ``op``), and so does the disc ``approach`` m further out along the face's outward normal when
    ``approach > 0``. Boolean (F,)."""
    per = 2 if approach > 0.0 else 1
    rods = np.empty((per * face_list.shape[0], 2))
    c, sn = math.cos(tp[2]), math.sin(tp[2])
    for i in range(face_list.shape[0]):
        f = face_list[i]
        x, y = rod_position(tp, tcentroid, faces, f, s, rod_radius)
        rods[per * i, 0], rods[per * i, 1] = x, y
        if per == 2:
            nx, ny = -faces[f, 3], faces[f, 2]  # the inward normal, centroid frame
            rods[per * i + 1, 0] = x - approach * dot_mv(c, -sn, nx, ny)
            rods[per * i + 1, 1] = y - approach * dot_mv(sn, c, nx, ny)
    inside, clear = rod_checks(rods, op, verts, centroids, radii, limits, rod_radius, rod_tolerance)
    out = np.ones(face_list.shape[0], np.bool_)
    for i in range(rods.shape[0]):
        if not (inside[i] and clear[i]):
            out[i // per] = False
    return out


@njit(cache=True)
def target_touches(tp, op, tverts, tcentroid, tradius: float, verts, centroids, radii, gap: float) -> bool:
    """True when the target at ``tp`` is closer than ``gap`` (m) to an obstacle at ``op`` (or overlaps one)."""
    cx, cy, _ = centroid_pose(tp[0], tp[1], tp[2], tcentroid[0], tcentroid[1])
    centres = centres_of(op, centroids)
    poly = target_polygon(tverts, tp[0], tp[1], tp[2])
    obs = np.empty(verts.shape[1:])
    for j in range(op.shape[0]):
        if near(cx, cy, tradius + gap, centres, radii, j):
            transform_into(verts[j], op[j, 0], op[j, 1], op[j, 2], obs)
            depth = sat_depth_pair(poly, obs)  # > 0: overlap; else minus a lower bound of the gap
            if depth > 0.0 or (-depth < gap and separation_distance_pair(poly, obs) < gap):
                return True
    return False


@njit(cache=True)
def target_pose_check(tp, op, tverts, tcentroid, tradius: float, verts, centroids, radii, fixed, limits,
                      fixed_tolerance: float, overlap_tolerance: float) -> int:
    """Why the target cannot be at ``tp``: a ``REASON_*`` code (workspace, fixed contact deeper than
    ``fixed_tolerance``, overlap with a movable obstacle deeper than ``overlap_tolerance``; m), ``REASON_OK``."""
    poly = target_polygon(tverts, tp[0], tp[1], tp[2])
    if not in_workspace(poly, limits):
        return REASON_WORKSPACE
    cx, cy, _ = centroid_pose(tp[0], tp[1], tp[2], tcentroid[0], tcentroid[1])
    centres = centres_of(op, centroids)
    obs = np.empty(verts.shape[1:])
    overlap = False
    for j in range(op.shape[0]):
        if near(cx, cy, tradius, centres, radii, j):
            transform_into(verts[j], op[j, 0], op[j, 1], op[j, 2], obs)
            depth = sat_depth_pair(poly, obs)
            if fixed[j] and depth > fixed_tolerance:
                return REASON_FIXED
            overlap |= not fixed[j] and depth > overlap_tolerance
    return REASON_OVERLAP if overlap else REASON_OK


@njit(cache=True)
def push_out(t_poly, tcx: float, tcy: float, reach: float, new_op, verts, centroids, radii, fixed,
             fixed_tolerance: float) -> bool:
    """Translate each movable obstacle overlapping the target polygon ``t_poly`` (K, 2) out along its minimum
    translation (in place in ``new_op``); obstacles whose bounding circles pass within ``reach`` (m) of the
    target centroid ``(tcx, tcy)`` are examined, all at their poses before any push. True when a fixed one
    overlaps it by more than ``fixed_tolerance`` (m)."""
    centres = centres_of(new_op, centroids)
    polys = transform_stack(verts, new_op)
    jammed = False
    for j in range(new_op.shape[0]):
        if near(tcx, tcy, reach, centres, radii, j):
            depth = sat_depth_pair(t_poly, polys[j])
            if fixed[j]:
                jammed |= depth > fixed_tolerance
            elif depth > 0.0:
                d, dx, dy = sat_penetration_pair(t_poly, polys[j])
                new_op[j, 0] += d * dx
                new_op[j, 1] += d * dy
    return jammed


@njit(cache=True)
def overlap_problem(new_op, moved, verts, centroids, radii, fixed, fixed_tolerance: float,
                    overlap_tolerance: float) -> bool:
    """True when an obstacle with ``moved[j]`` overlaps another obstacle at ``new_op`` by more than the pair's
    tolerance (``fixed_tolerance`` into a fixed one, ``overlap_tolerance`` into a movable one; m)."""
    centres = centres_of(new_op, centroids)
    polys = transform_stack(verts, new_op)
    for j in range(new_op.shape[0]):
        if not moved[j]:
            continue
        cx, cy, _ = centroid_pose(new_op[j, 0], new_op[j, 1], new_op[j, 2], centroids[j, 0], centroids[j, 1])
        for k in range(new_op.shape[0]):
            if k != j and near(cx, cy, radii[j], centres, radii, k):
                limit = fixed_tolerance if fixed[k] else overlap_tolerance
                if sat_depth_pair(polys[j], polys[k]) > limit:
                    return True
    return False


@njit(cache=True)
def outside_bounds(new_op, moved, verts, bounds) -> bool:
    """True when an obstacle with ``moved[j]`` has a footprint vertex at ``new_op`` outside ``bounds`` (4,)
    ``(x_min, x_max, y_min, y_max)`` (m; with :data:`WORKSPACE_EPS`)."""
    poly = np.empty(verts.shape[1:])
    for j in range(new_op.shape[0]):
        if moved[j]:
            transform_into(verts[j], new_op[j, 0], new_op[j, 1], new_op[j, 2], poly)
            if not in_workspace(poly, bounds):
                return True
    return False


KERNELS = (rods_fit, target_touches, target_pose_check)


def warm_up() -> None:
    """Compile (or load) every kernel of :data:`KERNELS` for the planner's argument types, on one box and an
    obstacle."""
    sq = np.array([[-0.01, -0.01], [0.01, -0.01], [0.01, 0.01], [-0.01, 0.01]])
    faces = np.array([[0.0, -0.01, 1.0, 0.0, 0.005]])
    verts, centroids, radii = sq[None].copy(), np.zeros((1, 2)), np.array([0.015])
    tp, op, fixed, limits = np.zeros(3), np.array([[0.03, 0.0, 0.0]]), np.zeros(1, np.int64), (-1.0, 1.0, -1.0, 1.0)
    rods_fit(tp, op, np.zeros(2), faces, verts, centroids, radii, limits, 0.005, 1e-4, np.zeros(1, np.int64), 0.0,
             0.01)
    target_touches(tp, op, sq, np.zeros(2), 0.015, verts, centroids, radii, 0.002)
    target_pose_check(tp, op, sq, np.zeros(2), 0.015, verts, centroids, radii, fixed, limits, 1e-4, 1e-4)
