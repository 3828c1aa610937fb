"""The object-interaction step (docs/step_model.md steps 2-4) as one kernel over the model's arrays.

World frame, metres, radians, seconds; forces normalised (m/s) as in :mod:`ca3p_msgs_py.mechanics`. The model's
arrays are those of :mod:`ca3p_planner.kernels.interaction_checks`, plus the target's limit surface ``tA``
(3, 3), its ``scale`` and ``c2`` (the limit-surface length squared, m^2), and the obstacles' ``obs_A``
(M, 3, 3). Bodies are numbered as in :mod:`ca3p_planner.contact_lcp`: -1 the pusher, 0 the target, ``j + 1``
obstacle ``j``.

:func:`step` follows :meth:`ca3p_planner.interaction.InteractionModel.step` operation by operation: the swept
broadphase and contact search of the target along its free-motion path, the chain of obstacle-obstacle
contacts from the pushed boxes, the contact LCP (:func:`~ca3p_planner.kernels.contact_lcp.solve_contacts`),
the explicit step, the push-out along the MTV and the rejection checks. Products that numpy computed as small
matrix products are rounded as BLAS does (:func:`~ca3p_planner.kernels.polygons.dot_mm`,
:func:`~ca3p_planner.kernels.polygons.dot_mv`), so the step's branches, and the planner's plans, are those of
the numpy version.
"""

from __future__ import annotations

import math

import numpy as np
from ca3p_msgs_py.mechanics_kernels import euler_rollout
from numba import njit

from .contact_lcp import solve_contacts
from .interaction_checks import (
    REASON_FIXED,
    REASON_LCP,
    REASON_OBSTACLE_BOUNDS,
    REASON_OFFSET,
    REASON_OK,
    REASON_OVERLAP,
    REASON_ROD,
    REASON_WORKSPACE,
    body_pose,
    centres_of,
    centroid_pose,
    in_workspace,
    near,
    outside_bounds,
    overlap_problem,
    push_out,
    rod_checks,
    rod_position,
    target_polygon,
)
from .polygon_contact import contact_manifold_pair, first_contact_pair
from .polygons import (
    dot_mm,
    dot_mv,
    polygon_distance_pair,
    sat_depth_pair,
    separation_distance_pair,
    transform_into,
    transform_stack,
)

#: ``tolerances`` of :func:`step`, in this order (m, except the LCP residual): touch gap, penetration into a
#: fixed body, rod penetration, overlap of two movable bodies, largest residual of a solved LCP.
TOLERANCE_NAMES = ("touch_gap", "fixed", "rod", "overlap", "lcp")
_PARALLEL_TOL = 0.1  # rad: contact_manifold's default, the one the numpy step used
_SWEEP_TOL = 1e-9  # m: the swept first contact's bracket


@njit(cache=True)
def _add(ca, cb, cp, cn, cg, cmu, nc: int, a: int, b: int, px: float, py: float, nx: float, ny: float,
         gap: float, mu: float) -> int:
    """Append contact ``nc`` (bodies ``a`` -> ``b``, world point, unit normal, gap m, friction); the new count."""
    ca[nc], cb[nc], cp[nc, 0], cp[nc, 1], cn[nc, 0], cn[nc, 1], cg[nc], cmu[nc] = a, b, px, py, nx, ny, gap, mu
    return nc + 1


@njit(cache=True)
def _counts(ca, cb, nc: int):
    """``(n, touched)`` of the first ``nc`` contacts: how many join two bodies (not the pusher), and whether one of
    those involves the target."""
    n, touched = 0, False
    for k in range(nc):
        if ca[k] != -1:
            n += 1
            touched |= ca[k] == 0 or cb[k] == 0
    return n, touched


@njit(cache=True)
def _swept_contacts(tp, path, tverts, obstacle, j: int, mu: float, ca, cb, cp, cn, cg, cmu, nc: int) -> int:
    """Contacts of the target with ``obstacle`` (K2, 2, world), found at the first contact pose along ``path``
    and carried back to the start ``tp`` as target-fixed points (gap = gap at first contact + the point's
    travel along the normal). Appended from ``nc``; the new count."""
    t, hx, hy, hth = first_contact_pair(tverts, path, obstacle, _SWEEP_TOL, 0.0)
    if math.isnan(t):
        raise ValueError("a swept overlap without a first contact")
    pts, npts, normal, gaps, _ = contact_manifold_pair(target_polygon(tverts, hx, hy, hth), obstacle, _PARALLEL_TOL)
    c1, s1, c2, s2 = math.cos(tp[2]), math.sin(tp[2]), math.cos(hth), math.sin(hth)
    # back = rot(tp) @ rot(hit).T, then p0 = (points - hit) @ back.T + tp and gaps + (points - p0) @ normal:
    # numpy's products of one row round as gemv / dot, of two rows as gemm / gemv
    b00, b01 = dot_mm(c1, -s1, c2, -s2), dot_mm(c1, -s1, s2, c2)
    b10, b11 = dot_mm(s1, c1, c2, -s2), dot_mm(s1, c1, s2, c2)
    for r in range(npts):
        dx, dy = pts[r, 0] - hx, pts[r, 1] - hy
        if npts == 1:
            px, py = dot_mv(dx, dy, b00, b01) + tp[0], dot_mv(dx, dy, b10, b11) + tp[1]
            travel = dot_mm(pts[r, 0] - px, pts[r, 1] - py, normal[0], normal[1])
        else:
            px, py = dot_mm(dx, dy, b00, b01) + tp[0], dot_mm(dx, dy, b10, b11) + tp[1]
            travel = dot_mv(pts[r, 0] - px, pts[r, 1] - py, normal[0], normal[1])
        nc = _add(ca, cb, cp, cn, cg, cmu, nc, 0, j + 1, px, py, normal[0], normal[1], gaps[r] + travel, mu)
    return nc


@njit(cache=True)
def _manifold_contacts(p, q, a: int, b: int, mu: float, ca, cb, cp, cn, cg, cmu, nc: int) -> int:
    """Contacts of bodies ``a`` -> ``b`` from the contact manifold of their polygons ``p``, ``q``; the new count."""
    pts, npts, normal, gaps, _ = contact_manifold_pair(p, q, _PARALLEL_TOL)
    for r in range(npts):
        nc = _add(ca, cb, cp, cn, cg, cmu, nc, a, b, pts[r, 0], pts[r, 1], normal[0], normal[1], gaps[r], mu)
    return nc


@njit(cache=True)
def _chain(op, polys, centres, radii, centroids, fixed, active, n_active: int, touch_gap: float, mu: float,
           present, ca, cb, cp, cn, cg, cmu, nc: int) -> int:
    """Obstacle-obstacle contacts (gap < ``touch_gap`` at the start) reachable from the pushed movable obstacles
    ``active[:n_active]``, visited last in first out; marks their bodies in ``present``. The new count."""
    m = op.shape[0]
    seen = np.zeros((m, m), np.bool_)
    stack = np.empty(m + m * m, np.int64)  # every push but the first ones sees a new pair
    top = 0
    for i in range(n_active):
        if not fixed[active[i]]:
            stack[top] = active[i]
            top += 1
    while top > 0:
        top -= 1
        j = stack[top]
        cx, cy, _ = centroid_pose(op[j, 0], op[j, 1], op[j, 2], centroids[j, 0], centroids[j, 1])
        for k in range(m):
            if k == j or seen[j, k] or not near(cx, cy, radii[j] + touch_gap, centres, radii, k):
                continue
            if polygon_distance_pair(polys[j], polys[k]) < touch_gap:
                seen[j, k] = seen[k, j] = True
                present[k] = True
                nc = _manifold_contacts(polys[j], polys[k], j + 1, k + 1, mu, ca, cb, cp, cn, cg, cmu, nc)
                if not fixed[k]:
                    stack[top] = k
                    top += 1
    return nc


@njit(cache=True)
def step(tp, op, face: int, s: float, f_n: float, f_t: float, slide_rate: float, dt: float, substeps: int,
         two_way: bool, tverts, tcentroid, tradius: float, faces, tA, scale: float, c2: float, verts, centroids,
         radii, fixed, obs_A, limits, bounds, mu_ps: float, mu_so: float, rod_radius: float, tolerances, mid, tan,
         inv_c2: float):
    """One step of the interaction model from the target at ``tp`` (3,) and the obstacles at ``op`` (M, 3),
    pushed on ``face`` at offset ``s`` (m) with the normalised force ``(f_n, f_t)`` (m/s) and ``slide_rate``
    (m/s) for ``dt`` (s). The target's free motion is rolled out first with ``substeps`` Euler sub-steps
    (:func:`ca3p_msgs_py.mechanics_kernels.euler_rollout`, the target given to it as ``mid``, ``tan`` (F, 2),
    ``tcentroid``, ``scale`` and ``inv_c2`` = 1 / c^2); ``two_way`` the CA3P coupling (else CA3P-s);
    ``tolerances`` as :data:`TOLERANCE_NAMES`; ``bounds`` (4,) the box a moved obstacle's footprint must stay in
    (``REASON_OBSTACLE_BOUNDS`` when one leaves it).

    Returns ``(reason, target_pose (3,), contact_offset, obstacle_poses (M, 3), moved (M,) bool, n_contacts,
    target_contacted, residual, method, pusher_force (2,), has_pusher_force, a (nc,), b (nc,), points (nc, 2),
    normals (nc, 2), gaps (nc,), mu (nc,))``: a ``REASON_*`` code, the poses after the step (the free motion
    after a failed LCP), the body-body contact points and whether one involves the target, the LCP's residual
    and method (an index of :data:`~ca3p_planner.kernels.lcp.METHODS`, -1 without an LCP), the rod's force
    ``(f_n, f_t)`` on the target (two-way LCP) and the LCP's contacts (body ids).
    """
    touch_gap, fixed_tol, rod_tol, overlap_tol, lcp_tol = tolerances
    start, rolled_face, inputs = np.empty((1, 3)), np.full(1, face, np.int64), np.empty((1, 4))
    start[0, 0], start[0, 1], start[0, 2] = tp[0], tp[1], tp[2]
    inputs[0, 0], inputs[0, 1], inputs[0, 2], inputs[0, 3] = s, f_n, f_t, slide_rate
    rolled, rolled_s = euler_rollout(start, rolled_face, inputs, mid, tan, tcentroid[0], tcentroid[1], scale, inv_c2,
                                     dt, substeps)
    path, offsets = rolled.reshape((substeps + 1, 3)), rolled_s.reshape(substeps + 1)
    m, last = op.shape[0], substeps
    free_s = offsets[last]
    c0 = centroid_pose(tp[0], tp[1], tp[2], tcentroid[0], tcentroid[1])
    c1 = centroid_pose(path[last, 0], path[last, 1], path[last, 2], tcentroid[0], tcentroid[1])
    half = 0.5 * math.hypot(c1[0] - c0[0], c1[1] - c0[1])
    mx, my = 0.5 * (c0[0] + c1[0]), 0.5 * (c0[1] + c1[1])
    reach = tradius + half + 2 * rod_radius + touch_gap
    centres = centres_of(op, centroids)
    polys = transform_stack(verts, op)
    swept = np.empty((last + 1, tverts.shape[0], 2))
    for i in range(last + 1):
        transform_into(tverts, path[i, 0], path[i, 1], path[i, 2], swept[i])
    active = np.empty(m, np.int64)
    dist = np.empty(m)
    n_active = 0
    for j in range(m):
        if not near(mx, my, reach, centres, radii, j):
            continue
        start_gap = -sat_depth_pair(swept[0], polys[j])  # a lower bound of the gap: exact where it is small
        if start_gap < touch_gap and start_gap >= 0.0:
            start_gap = separation_distance_pair(swept[0], polys[j])
        deepest = -np.inf
        for i in range(1, last + 1):
            deepest = max(deepest, sat_depth_pair(swept[i], polys[j]))
        if start_gap < touch_gap or deepest > 0.0:
            active[n_active], dist[n_active] = j, start_gap
            n_active += 1

    cap = 1 + 2 * m + m * (m - 1)  # the pusher, two points per target pair and per obstacle pair
    ca, cb = np.empty(cap, np.int64), np.empty(cap, np.int64)
    cp, cn, cg, cmu = np.empty((cap, 2)), np.empty((cap, 2)), np.empty(cap), np.empty(cap)
    nc, residual, method, force, has_force = 0, 0.0, -1, np.zeros(2), False
    target, new_s, new_op = path[last].copy(), free_s, op.copy()
    if n_active > 0:
        present = np.zeros(m, np.bool_)
        vpx, vpy, px, py = 0.0, 0.0, 0.0, 0.0
        if two_way:
            c, sn = math.cos(tp[2]), math.sin(tp[2])
            fmx, fmy, tx, ty = faces[face, 0], faces[face, 1], faces[face, 2], faces[face, 3]
            bnx, bny = -ty, tx  # inward normal, centroid frame
            qx, qy = fmx + s * tx, fmy + s * ty  # contact point, centroid frame
            px, py = c0[0] + dot_mv(c, -sn, qx, qy), c0[1] + dot_mv(sn, c, qx, qy)
            arm_n, arm_t = qx * bny - qy * bnx, qx * ty - qy * tx
            xi0, xi1 = scale * (f_n * bnx + f_t * tx), scale * (f_n * bny + f_t * ty)
            xi2 = scale * ((f_n * arm_n + f_t * arm_t) / c2)
            v0, v1 = xi0 + xi2 * -qy + slide_rate * tx, xi1 + xi2 * qx + slide_rate * ty  # the rod, centroid frame
            vpx, vpy = dot_mv(c, -sn, v0, v1), dot_mv(sn, c, v0, v1)
            nc = _add(ca, cb, cp, cn, cg, cmu, nc, -1, 0, px, py, dot_mv(c, -sn, bnx, bny), dot_mv(sn, c, bnx, bny),
                      0.0, mu_ps)
        t_poly0 = target_polygon(tverts, tp[0], tp[1], tp[2])
        for i in range(n_active):
            j = active[i]
            present[j] = True
            if dist[i] < touch_gap:
                nc = _manifold_contacts(t_poly0, polys[j], 0, j + 1, mu_so, ca, cb, cp, cn, cg, cmu, nc)
            else:
                nc = _swept_contacts(tp, path, tverts, polys[j], j, mu_so, ca, cb, cp, cn, cg, cmu, nc)
        nc = _chain(op, polys, centres, radii, centroids, fixed, active, n_active, touch_gap, mu_so, present,
                    ca, cb, cp, cn, cg, cmu, nc)

        # the LCP's bodies in id order: pusher (two-way), target, the obstacles taking part
        lead = 1 if two_way else 0
        nb = lead + 1 + int(present.sum())
        row = np.empty(m + 2, np.int64)  # row[id + 1]
        b_centres, unknown = np.empty((nb, 2)), np.zeros(nb, np.int64)
        b_A, b_twists = np.zeros((nb, 3, 3)), np.zeros((nb, 3))
        if two_way:
            row[0] = 0
            b_centres[0, 0], b_centres[0, 1], b_twists[0, 0], b_twists[0, 1] = px, py, vpx, vpy
        row[1] = lead
        b_centres[lead, 0], b_centres[lead, 1] = c0[0], c0[1]
        if two_way:
            unknown[lead], b_A[lead] = 1, tA
        else:
            for r in range(3):
                b_twists[lead, r] = (c1[r] - c0[r]) / dt
        r = lead + 1
        for j in range(m):
            if present[j]:
                row[j + 2] = r
                cx, cy, _ = centroid_pose(op[j, 0], op[j, 1], op[j, 2], centroids[j, 0], centroids[j, 1])
                b_centres[r, 0], b_centres[r, 1] = cx, cy
                if not fixed[j]:
                    unknown[r], b_A[r] = 1, obs_A[j]
                r += 1
        a_rows, b_rows = np.empty(nc, np.int64), np.empty(nc, np.int64)
        for k in range(nc):
            a_rows[k], b_rows[k] = row[ca[k] + 1], row[cb[k] + 1]
        sol = solve_contacts(a_rows, b_rows, cp[:nc].copy(), cn[:nc].copy(), cg[:nc].copy(), cmu[:nc].copy(),
                             b_centres, unknown, b_A, b_twists, dt, 1e-10, 50)
        residual, method, f, xi, v_rel = sol[4], sol[5], sol[7], sol[8], sol[9]
        if two_way:
            force[0], force[1], has_force = f[0, 0], f[0, 1], True
        u = lead  # the unknown twists: the target (two-way), then the movable obstacles taking part
        for j in range(m):
            if present[j] and not fixed[j]:
                if np.any(np.abs(xi[u]) > 1e-15):  # bodies without force keep their pose exactly
                    cx, cy, cth = centroid_pose(op[j, 0], op[j, 1], op[j, 2], centroids[j, 0], centroids[j, 1])
                    new_op[j, 0], new_op[j, 1], new_op[j, 2] = body_pose(
                        cx + dt * xi[u, 0], cy + dt * xi[u, 1], cth + dt * xi[u, 2], centroids[j, 0], centroids[j, 1])
                u += 1
        if residual > lcp_tol:
            reason = REASON_LCP
            for k in range(nc):
                if ca[k] > 0 and fixed[ca[k] - 1] or cb[k] > 0 and fixed[cb[k] - 1]:
                    reason = REASON_FIXED  # a jam
            return (reason, target, free_s, op.copy(), np.zeros(m, np.bool_), *_counts(ca, cb, nc), residual, method,
                    force, has_force, ca[:nc].copy(), cb[:nc].copy(), cp[:nc].copy(), cn[:nc].copy(), cg[:nc].copy(),
                    cmu[:nc].copy())
        if two_way:
            target[0], target[1], target[2] = body_pose(c0[0] + dt * xi[0, 0], c0[1] + dt * xi[0, 1],
                                                        c0[2] + dt * xi[0, 2], tcentroid[0], tcentroid[1])
            new_s = s - dt * v_rel[0, 1]  # the rod slides along t at minus the relative velocity

    # step 4: push-out, then the rejection checks
    t_poly = target_polygon(tverts, target[0], target[1], target[2])
    tcx, tcy, _ = centroid_pose(target[0], target[1], target[2], tcentroid[0], tcentroid[1])
    reason = REASON_OK
    if not in_workspace(t_poly, limits):
        reason = REASON_WORKSPACE
    elif abs(new_s) > faces[face, 4] + 1e-9:
        reason = REASON_OFFSET
    jammed = push_out(t_poly, tcx, tcy, tradius + 2 * rod_radius, new_op, verts, centroids, radii, fixed, fixed_tol)
    if reason == REASON_OK and jammed:
        reason = REASON_FIXED
    if reason == REASON_OK:
        rod = np.empty((1, 2))
        rod[0, 0], rod[0, 1] = rod_position(target, tcentroid, faces, face, new_s, rod_radius)
        inside, clear = rod_checks(rod, new_op, verts, centroids, radii, limits, rod_radius, rod_tol)
        reason = REASON_WORKSPACE if not inside[0] else REASON_OK if clear[0] else REASON_ROD
    moved = np.zeros(m, np.bool_)
    for j in range(m):
        for r in range(3):
            moved[j] |= abs(new_op[j, r] - op[j, r]) > 1e-12
    if reason == REASON_OK and moved.any():
        if overlap_problem(new_op, moved, verts, centroids, radii, fixed, fixed_tol, overlap_tol):
            reason = REASON_OVERLAP
        elif outside_bounds(new_op, moved, verts, bounds):
            reason = REASON_OBSTACLE_BOUNDS
    return (reason, target, new_s, new_op, moved, *_counts(ca, cb, nc), residual, method, force, has_force,
            ca[:nc].copy(), cb[:nc].copy(), cp[:nc].copy(), cn[:nc].copy(), cg[:nc].copy(), cmu[:nc].copy())


KERNELS = (step,)


def warm_up() -> None:
    """Compile (or load) :func:`step` for the planner's argument types: a box target pushing a box into another."""
    box = np.array([[-0.01, -0.01], [0.01, -0.01], [0.01, 0.01], [-0.01, 0.01]])
    faces = np.array([[-0.01, 0.0, 0.0, -1.0, 0.005]])
    tA = np.diag([1.0, 1.0, 1.0 / 0.01**2])
    verts, centroids, radii = np.stack([box, box]), np.zeros((2, 2)), np.full(2, 0.015)
    op = np.array([[0.0205, 0.0, 0.0], [0.041, 0.0, 0.0]])
    for two_way in (True, False):
        step(np.zeros(3), op, 0, 0.0, 0.1, 0.0, 0.0, 0.05, 5, two_way, box, np.zeros(2), 0.015, faces, tA, 1.0,
             1e-4, verts, centroids, radii, np.zeros(2, np.int64), np.stack([tA, tA]), (-1.0, 1.0, -1.0, 1.0),
             np.array([-2.0, 2.0, -2.0, 2.0]), 0.3, 0.3, 0.005, (0.002, 1e-4, 1e-4, 1e-4, 1e-8), faces[:, :2].copy(),
             faces[:, 2:4].copy(), 1e4)
