"""The object interaction model: how one plan step moves the target and the obstacles.

Implements docs/step_model.md steps 1-4 on a :class:`~ca3p_msgs_py.scene.Scene`:

1. free motion of the target (:meth:`PushedBody.rollout_path`, 5 explicit Euler sub-steps);
2. active contacts: target-obstacle pairs closer than 2 mm at the start or overlapping along the swept
   free motion, then obstacle-obstacle pairs along the chain of pushed boxes (vertex-edge: one point,
   edge-edge: the two ends of the clipped segment);
3. the quasi-static LCP over all contacts (:mod:`ca3p_planner.contact_lcp`), two-way (CA3P: the target
   is unknown, the pusher's velocity prescribed) or one-way (CA3P-s: the target keeps its free motion);
4. obstacles left overlapping the target are pushed out along the minimum translation, then the step is
   rejected on a fixed contact, a rod collision, an overlap between bodies or leaving the workspace.

Poses are scene body-frame poses ``(x, y, theta)`` in ``world`` (m, rad); obstacle arrays follow the
scene's obstacle order (fixed obstacles included; they never move).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import collision_numpy as col
import numpy as np
from ca3p_msgs_py.geometry import point_in_box
from ca3p_msgs_py.mechanics import ROD_RADIUS, STEP_TIME, PushedBody
from ca3p_msgs_py.scene import FIXED, Scene
from ca3p_msgs_py.tabletop import active_tabletop
from ca3p_msgs_py.tolerances import BODY_OVERLAP, FIXED_OVERLAP, ROD_OVERLAP
from contact_lcp import PUSHER, TARGET, BodyState, Contact, solve_contacts

#: A pair is in contact at the start of a step below this gap (m).
TOUCH_GAP = 0.002
#: Penetration tolerated into fixed bodies (any body) and by the rod (any obstacle), m: touching is allowed.
FIXED_TOLERANCE, ROD_TOLERANCE = FIXED_OVERLAP, ROD_OVERLAP
#: Largest overlap tolerated between two bodies that may both move, after a step (m).
OVERLAP_TOLERANCE = BODY_OVERLAP
#: An LCP whose residual stays above this is a failed step.
LCP_TOLERANCE = 1e-8


@dataclass
class StepOutcome:
    """The result of one step. ``reason`` is ``None`` when ``ok``, else one of ``'fixed_contact'``,
    ``'rod_collision'``, ``'overlap'``, ``'workspace'``, ``'contact_offset'`` (the contact left the
    face's allowed range), ``'obstacle_bounds'`` (a moved obstacle's footprint left its bounds), ``'lcp_failed'``
    (no LCP solution; ``'fixed_contact'`` when a fixed body takes part: a jam). Poses are the predicted ones even
    for a rejected step (the free motion after a jam).
    ``n_contacts`` counts body-body contact points (not the pusher) in the LCP; ``target_contacted``
    is True when a target-obstacle pair was active."""

    ok: bool
    reason: str | None
    target_pose: np.ndarray
    contact_offset: float
    obstacle_poses: np.ndarray
    moved: np.ndarray
    n_contacts: int
    target_contacted: bool
    lcp_residual: float = 0.0
    lcp_method: str | None = None
    contacts: list = field(default_factory=list)  # the Contact list of the LCP (empty without one)
    pusher_force: np.ndarray | None = None  # two-way LCP: the rod's force (f_n, f_t) on the target, m/s


class InteractionModel:
    """Step model of a scene (docs/step_model.md). ``two_way=False`` gives the CA3P-s coupling."""

    def __init__(self, scene: Scene, two_way: bool = True, obstacle_bounds=None):
        """Obstacle-obstacle pairs are active by their gap at the start of a step only, as in the spec and the
        validator. ``obstacle_bounds`` ``(x_min, x_max, y_min, y_max)`` (m): where a moved obstacle's footprint must
        stay (default the active tabletop's)."""
        self.scene = scene
        self.two_way = bool(two_way)
        mt = scene.target.mass
        self.mu_ps = float(scene.friction.pusher_slider)
        self.mu_so = float(scene.friction.slider_obstacle)
        self.target = PushedBody.from_body(scene.target, mt, self.mu_ps)
        self.obstacles = [PushedBody.from_body(o, mt, self.mu_ps) for o in scene.obstacles]
        self.obstacle_names: list[str] = [o.name for o in scene.obstacles]
        self.fixed = np.array([o.kind == FIXED for o in scene.obstacles], bool)
        self._tverts = np.asarray(scene.target.shape.vertices, float)
        self._tradius = float(scene.target.shape.radius)
        m = len(scene.obstacles)
        self._verts = col.pad_polygons([o.shape.vertices for o in scene.obstacles]) if m else np.zeros((0, 3, 2))
        self._centroids = np.array([o.shape.centroid for o in scene.obstacles]).reshape(m, 2)
        self._radii = np.array([o.shape.radius for o in scene.obstacles]).reshape(m)
        self._xlim = scene.workspace_x
        self._centres_key, self._centres = None, None
        self._ylim = scene.workspace_y
        bounds = active_tabletop().obstacle_bounds(scene) if obstacle_bounds is None else obstacle_bounds
        self._bounds = tuple(float(v) for v in bounds)

    # -- geometry helpers ------------------------------------------------------------------------
    def initial_obstacle_poses(self) -> np.ndarray:
        """Scene obstacle poses (M, 3)."""
        return np.array([o.pose for o in self.scene.obstacles], float).reshape(-1, 3)

    def _obstacle_centres(self, poses) -> np.ndarray:
        """World centroids (M, 2) of the obstacles at ``poses`` (the last result is cached)."""
        key = poses.tobytes()
        if key != self._centres_key:
            c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
            cx, cy = self._centroids[:, 0], self._centroids[:, 1]
            self._centres = np.stack([poses[:, 0] + c * cx - s * cy, poses[:, 1] + s * cx + c * cy], axis=1)
            self._centres_key = key
        return self._centres

    def _polygons(self, poses, idx) -> np.ndarray:
        return col.transform_many(self._verts[idx], poses[idx])

    def _near(self, centre, radius, poses) -> np.ndarray:
        """Indices of obstacles whose bounding circle comes within ``radius`` of ``centre`` (broadphase)."""
        return col.circles_near(centre, radius, self._obstacle_centres(poses), self._radii)

    def _check_inputs(self, target_pose, obstacle_poses, face=None):
        tp = np.asarray(target_pose, float)
        op = np.asarray(obstacle_poses, float).reshape(-1, 3) if len(self.obstacles) else np.zeros((0, 3))
        if tp.shape != (3,) or not np.all(np.isfinite(tp)):
            raise ValueError(f"target_pose must be 3 finite numbers (x, y, theta), got {target_pose!r}")
        if op.shape != (len(self.obstacles), 3) or not np.all(np.isfinite(op)):
            raise ValueError(f"obstacle_poses must be ({len(self.obstacles)}, 3) finite numbers")
        if face is not None and not (0 <= int(face) < self.target.n_faces):
            raise ValueError(f"face must be in 0..{self.target.n_faces - 1}, got {face!r}")
        return tp, op

    # -- public predicates -----------------------------------------------------------------------
    def target_touches_obstacle(self, target_pose, obstacle_poses, gap: float = TOUCH_GAP) -> bool:
        """True when the target is closer than ``gap`` (m) to any obstacle (face switches need False)."""
        tp, op = self._check_inputs(target_pose, obstacle_poses)
        near = self._near(self.target.centroid_pose(tp)[:2], self._tradius + gap, op)
        if not len(near):
            return False
        poly = col.transform_many(self._tverts, tp)[None]
        polys = self._polygons(op, near)
        depth = col.sat_depth(poly, polys)  # > 0: overlap; else minus a lower bound of the gap
        if np.any(depth > 0.0):
            return True
        close = -depth < gap  # only these can be closer than gap: their exact distance decides
        return bool(np.any(close) and np.any(col.separation_distance(poly, polys[close]) < gap))

    def rod_fits(self, target_pose, obstacle_poses, face, s, approach: float = 0.0) -> bool:
        """True when the rod disc at ``(face, s)`` overlaps no obstacle and lies inside the workspace, and so does
        the disc ``approach`` m further out along the face's outward normal (where the rod comes down before it
        closes in on a new face)."""
        return bool(self.rods_fit(target_pose, obstacle_poses, [face], s, approach)[0])

    def rods_fit(self, target_pose, obstacle_poses, faces, s: float = 0.0, approach: float = 0.0) -> np.ndarray:
        """:meth:`rod_fits` on each of ``faces`` (the same offset ``s`` on each), in one batch: boolean ``(F,)``."""
        tp, op = self._check_inputs(target_pose, obstacle_poses)
        faces = [int(f) for f in faces]
        if any(not 0 <= f < self.target.n_faces for f in faces):
            raise ValueError(f"faces must be in 0..{self.target.n_faces - 1}, got {faces!r}")
        discs = []
        for f in faces:
            rod = self.target.rod_position(tp, f, float(s))
            discs.append(rod)
            if approach > 0.0:
                discs.append(rod - approach * (_rot(tp[2]) @ self.target.faces[f].normal_in))
        inside, clear = self._rod_checks(np.array(discs).reshape(-1, 2), op)
        return (inside & clear).reshape(len(faces), -1).all(axis=1)

    def target_pose_valid(self, target_pose, obstacle_poses) -> str | None:
        """Why the target cannot be at ``target_pose`` (``'workspace'``, ``'fixed_contact'``, ``'overlap'``)."""
        tp, op = self._check_inputs(target_pose, obstacle_poses)
        poly = col.transform_many(self._tverts, tp)
        if not np.all(self.scene.in_workspace(poly)):
            return "workspace"
        near = self._near(self.target.centroid_pose(tp)[:2], self._tradius, op)
        if len(near):
            depth = col.sat_depth(poly[None], self._polygons(op, near))
            if np.any(depth[self.fixed[near]] > FIXED_TOLERANCE):
                return "fixed_contact"
            if np.any(depth[~self.fixed[near]] > OVERLAP_TOLERANCE):
                return "overlap"
        return None

    def _rod_checks(self, rods, op) -> tuple[np.ndarray, np.ndarray]:
        """Per rod disc centre ``rods (D, 2)`` (world, m): inside the workspace (the whole disc), and overlapping
        no obstacle at ``op`` by more than ROD_TOLERANCE. Two booleans ``(D,)``."""
        lo = np.array([self._xlim[0], self._ylim[0]]) + ROD_RADIUS
        hi = np.array([self._xlim[1], self._ylim[1]]) - ROD_RADIUS
        inside = np.all((rods >= lo - 1e-9) & (rods <= hi + 1e-9), axis=1)
        clear = np.ones(len(rods), bool)
        if len(op):
            i, j = col.circle_pairs_near(rods, ROD_RADIUS, self._obstacle_centres(op), self._radii)
            if len(i):
                bad = col.disc_polygon_distance(rods[i], ROD_RADIUS, self._polygons(op, j)) < -ROD_TOLERANCE
                clear[i[bad]] = False
        return inside, clear

    # -- the step --------------------------------------------------------------------------------
    def step(self, target_pose, obstacle_poses, face, s, f_n, f_t, slide_rate, dt: float = STEP_TIME) -> StepOutcome:
        """Apply the input ``(face, s, f_n, f_t, slide_rate)`` for ``dt`` (s) from the given poses.

        ``s`` contact offset (m), ``f_n``, ``f_t`` normalised forces (m/s), ``slide_rate`` (m/s), as in
        :mod:`ca3p_msgs_py.mechanics`. Without an active contact the outcome is exactly the free motion
        :meth:`PushedBody.rollout`.
        """
        tp, op = self._check_inputs(target_pose, obstacle_poses, face)
        face, s = int(face), float(s)
        path, offsets = self.target.rollout_path(tp, face, s, f_n, f_t, slide_rate, dt)
        free_pose, free_s = path[-1], float(offsets[-1])
        c0 = self.target.centroid_pose(tp)
        c1 = self.target.centroid_pose(free_pose)
        half = 0.5 * float(np.hypot(*(c1[:2] - c0[:2])))
        near = self._near(0.5 * (c0[:2] + c1[:2]), self._tradius + half + 2 * ROD_RADIUS + TOUCH_GAP, op)
        active = np.zeros(0, int)
        if len(near):
            swept = col.transform_many(self._tverts, path)  # (S+1, K, 2)
            polys = self._polygons(op, near)
            depth = col.sat_depth(swept[:, None], polys[None])  # (S+1, n_near), > 0: overlap
            # the SAT separation (-depth) is a lower bound of the gap: exact gaps only where it is small
            start_gap = -depth[0]
            close = (start_gap < TOUCH_GAP) & (start_gap >= 0.0)
            if np.any(close):
                start_gap[close] = col.separation_distance(swept[0][None], polys[close])
            hit = (start_gap < TOUCH_GAP) | (depth[1:].max(axis=0) > 0.0)
            active = near[hit]
            dist = start_gap[hit]
        if not len(active):
            return self._finish(free_pose, free_s, op, op.copy(), face, [], None)
        return self._contact_step(tp, op, face, s, f_n, f_t, slide_rate, dt, path, free_pose, free_s, active, dist)

    def _contact_step(self, tp, op, face, s, f_n, f_t, slide_rate, dt, path, free_pose, free_s, active, dist):
        """Steps 2-3 for the ``active`` obstacles (``dist``: their start gaps): contacts, LCP, explicit step."""
        contacts: list[Contact] = []
        c0 = self.target.centroid_pose(tp)
        if self.two_way:
            bodies = {TARGET: BodyState(c0[:2], A=self.target.A)}
            rot = _rot(tp[2])
            p = c0[:2] + rot @ self.target.contact_point(face, s)
            n = rot @ self.target.faces[face].normal_in
            v_p = rot @ self.target.pusher_velocity(face, s, f_n, f_t, slide_rate)
            bodies[PUSHER] = BodyState(p, twist=np.array([v_p[0], v_p[1], 0.0]))
            contacts.append(Contact(PUSHER, TARGET, p, n, 0.0, self.mu_ps))
        else:
            c1 = self.target.centroid_pose(free_pose)
            bodies = {TARGET: BodyState(c0[:2], twist=(c1 - c0) / dt)}
        t_poly0 = col.transform_many(self._tverts, tp)
        for j, gap in zip(active, dist):
            self._add_body(bodies, j, op)
            contacts += self._target_contacts(j, gap, tp, path, t_poly0, op)
        self._add_chain(contacts, bodies, op, [j for j in active if not self.fixed[j]])
        sol = solve_contacts(contacts, bodies, dt)
        new_op = op.copy()
        for b, xi in sol.twists.items():
            if b > 0 and np.any(np.abs(xi) > 1e-15):  # bodies without force keep their pose exactly
                new_op[b - 1] = self._advance(self.obstacles[b - 1], op[b - 1], xi, dt)
        if sol.result.residual > LCP_TOLERANCE:
            fixed_involved = any(c.a > 0 and self.fixed[c.a - 1] or c.b > 0 and self.fixed[c.b - 1] for c in contacts)
            reason = "fixed_contact" if fixed_involved else "lcp_failed"
            return self._outcome(False, reason, free_pose, free_s, op, op.copy(), contacts, sol)
        if self.two_way:
            target_pose = self._advance(self.target, tp, sol.twists[TARGET], dt)
            new_s = s - dt * float(sol.v_rel[0, 1])  # the rod slides along t at minus the relative velocity
        else:
            target_pose, new_s = free_pose, free_s
        return self._finish(target_pose, new_s, op, new_op, face, contacts, sol)

    @staticmethod
    def _advance(body: PushedBody, pose, xi_world, dt):
        """One explicit step ``tau * xi`` of a body's centroid frame, back to its scene pose."""
        return body.body_pose(body.centroid_pose(pose) + dt * np.asarray(xi_world))

    def _add_body(self, bodies, j, op):
        if j + 1 not in bodies:
            centre = self.obstacles[j].centroid_pose(op[j])[:2]
            if self.fixed[j]:
                bodies[j + 1] = BodyState(centre, twist=np.zeros(3))
            else:
                bodies[j + 1] = BodyState(centre, A=self.obstacles[j].A)

    def _target_contacts(self, j, start_gap, tp, path, t_poly0, op) -> list[Contact]:
        """Contacts of the target with obstacle ``j``: at the start if touching, else found at the first
        contact pose and carried back to the start as target-fixed points (gap = gap at first contact +
        the point's travel along the normal)."""
        obs = self._polygons(op, [j])[0]
        if start_gap < TOUCH_GAP:
            man = col.contact_manifold(t_poly0, obs)
            gaps = man.gaps
        else:
            hit = col.swept_contact(self._tverts, path, obs, tol=1e-9)
            hit_pose, man = hit.pose, hit.manifold
            # gap at the start = gap at first contact + how far the target's point travelled along n
            back = _rot(tp[2]) @ _rot(hit_pose[2]).T
            p0 = (man.points - hit_pose[:2]) @ back.T + tp[:2]
            gaps = man.gaps + (man.points - p0) @ man.normal
            return [Contact(TARGET, j + 1, p, man.normal, float(g), self.mu_so) for p, g in zip(p0, gaps)]
        return [Contact(TARGET, j + 1, p, man.normal, float(g), self.mu_so) for p, g in zip(man.points, gaps)]

    def _add_chain(self, contacts, bodies, op, frontier):
        """Obstacle-obstacle contacts (gap < 2 mm at the start) reachable from the pushed obstacles."""
        seen = {tuple(sorted((c.a, c.b))) for c in contacts}
        frontier = list(frontier)
        while frontier:
            j = frontier.pop()
            poly = self._polygons(op, [j])[0]
            near = [k for k in self._near(self.obstacles[j].centroid_pose(op[j])[:2], self._radii[j] + TOUCH_GAP, op)
                    if k != j and tuple(sorted((j + 1, k + 1))) not in seen]
            if not near:
                continue
            d = col.polygon_distance(poly[None], self._polygons(op, near))
            for k in np.asarray(near)[d < TOUCH_GAP]:
                seen.add(tuple(sorted((j + 1, k + 1))))
                self._add_body(bodies, k, op)
                man = col.contact_manifold(poly, self._polygons(op, [k])[0])
                contacts += [Contact(j + 1, k + 1, p, man.normal, float(g), self.mu_so)
                             for p, g in zip(man.points, man.gaps)]
                if not self.fixed[k]:
                    frontier.append(k)

    # -- after the step --------------------------------------------------------------------------
    def _finish(self, target_pose, new_s, op, new_op, face, contacts, sol) -> StepOutcome:
        """Step 4: push obstacles out of the target, then the rejection checks."""
        t_poly = col.transform_many(self._tverts, target_pose)
        tc = self.target.centroid_pose(target_pose)[:2]
        near = self._near(tc, self._tradius + 2 * ROD_RADIUS, new_op)
        reason = None
        if not np.all(self.scene.in_workspace(t_poly)):
            reason = "workspace"
        elif abs(new_s) > self.target.offset_limit(face) + 1e-9:
            reason = "contact_offset"
        if len(near):
            polys = self._polygons(new_op, near)
            depth = col.sat_depth(t_poly[None], polys)
            fixed = self.fixed[near]
            if reason is None and np.any(depth[fixed] > FIXED_TOLERANCE):
                reason = "fixed_contact"
            push = (depth > 0.0) & ~fixed
            if np.any(push):  # translate each overlapping movable obstacle out along its MTV
                depth, direction = col.sat_penetration(t_poly[None], polys[push])
                new_op[near[push], :2] += depth[:, None] * direction
        if reason is None:
            inside, clear = self._rod_checks(self.target.rod_position(target_pose, face, new_s)[None], new_op)
            reason = "workspace" if not inside[0] else None if clear[0] else "rod_collision"
        moved = np.any(np.abs(new_op - op) > 1e-12, axis=1)
        if reason is None and np.any(moved):
            reason = self._overlap_problem(new_op, np.flatnonzero(moved))
        if reason is None and np.any(moved):
            x0, x1, y0, y1 = self._bounds
            polys = self._polygons(new_op, np.flatnonzero(moved))
            if not np.all(point_in_box(polys.reshape(-1, 2), (x0, x1), (y0, y1))):
                reason = "obstacle_bounds"
        return self._outcome(reason is None, reason, target_pose, new_s, op, new_op, contacts, sol)

    def _overlap_problem(self, poses, moved) -> str | None:
        """``'overlap'`` when a moved obstacle overlaps another obstacle by more than the pair's tolerance
        (FIXED_TOLERANCE into a fixed one, OVERLAP_TOLERANCE into a movable one), else None."""
        for j in moved:
            centre = self.obstacles[j].centroid_pose(poses[j])[:2]
            near = np.array([k for k in self._near(centre, self._radii[j], poses) if k != j], int)
            if len(near):
                depth = col.sat_depth(self._polygons(poses, [j]), self._polygons(poses, near))
                limit = np.where(self.fixed[near], FIXED_TOLERANCE, OVERLAP_TOLERANCE)
                if np.any(depth > limit):
                    return "overlap"
        return None

    def _outcome(self, ok, reason, target_pose, new_s, op, new_op, contacts, sol) -> StepOutcome:
        body_contacts = [c for c in contacts if c.a != PUSHER]
        return StepOutcome(
            ok=bool(ok), reason=reason, target_pose=np.asarray(target_pose, float), contact_offset=float(new_s),
            obstacle_poses=new_op, moved=np.any(np.abs(new_op - op) > 1e-12, axis=1),
            n_contacts=len(body_contacts), target_contacted=any(TARGET in (c.a, c.b) for c in body_contacts),
            lcp_residual=0.0 if sol is None else float(sol.result.residual),
            lcp_method=None if sol is None else sol.result.method, contacts=contacts,
            pusher_force=sol.forces[0].copy() if sol is not None and contacts and contacts[0].a == PUSHER else None)


def _rot(theta) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])
