"""The validator's checks of a parsed plan against a scene (see ``ca3p_planner.validator`` for the kinds).

Each check appends :class:`Violation` records; the tolerances are module constants (SI units).
Fixed obstacles are always taken at the scene's poses, never the plan's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ca3p_msgs_py.tabletop import active_tabletop
from ca3p_msgs_py.tolerances import FIXED_OVERLAP, ROD_OVERLAP, START_OVERLAP, pair_overlap

from . import geometry as g
from .model import CONTACT_GAP, ModelBody, Prediction, StepInput, bodies_from_scene, pose_error, predict_step

STEP_TIME = 0.05  # s, step_model.md
F_N_MAX = 0.3  # normalised force limit (m/s)
SLIDE_MAX = 0.15  # m/s
CORNER_MARGIN = 0.005  # m
# overlaps (m): FIXED_OVERLAP any body into a fixed obstacle, ROD_OVERLAP the rod into any obstacle, pair_overlap
# per pair of bodies (ca3p_msgs_py.tolerances: the one definition the planner's acceptance reads too)
EXACT = 1e-6  # m (and s): rod position, contact offset continuity, step times
FORCE_EPS = 1e-9  # cone and limit slack
MOVED_POS, MOVED_ANG = 1e-4, 1e-3  # an obstacle "moved" beyond these (m, rad)
FREE_POS, FREE_ANG = 5e-4, 5e-3  # target vs free pusher-slider integration (m, rad)
CONTACT_POS, CONTACT_ANG, CONTACT_REL = 1.5e-3, 0.03, 0.25  # contact model: abs + 25 % of predicted motion
START_POS, START_ANG = 1e-3, 1e-2  # plan start vs scene poses
SWEEP_SAMPLES = 8  # intermediate poses checked between two steps


@dataclass(frozen=True)
class Violation:
    """One broken rule: ``step`` index (-1: the plan as a whole), stable ``kind``, human ``message``."""

    step: int
    kind: str
    message: str


class PlanChecker:
    """Runs every check of a structurally sound plan (``ca3p_msgs_py.plan.Plan``) against ``scene``."""

    def __init__(self, plan, scene, switch_in_contact: bool = True, start_overlap: float = START_OVERLAP,
                 table=None):
        """``table`` ``((x_min, x_max), (y_min, y_max))`` (m, world): the table top no movable obstacle may be pushed
        past (default: the active ``tabletop.yaml``'s ``world.table``)."""
        self.plan, self.scene = plan, scene
        if table is None:
            tabletop = active_tabletop()
            table = (tabletop.table_x, tabletop.table_y)
        self.table = tuple(tuple(float(v) for v in axis) for axis in table)
        self.switch_in_contact = bool(switch_in_contact)
        self.start_overlap = float(start_overlap)
        self.steps = plan.steps
        self.bodies: list[ModelBody] = bodies_from_scene(scene)
        self.names = [b.name for b in scene.obstacles]
        self.tau = float(plan.step_time)
        self.mu_ps, self.mu_so = scene.friction.pusher_slider, scene.friction.slider_obstacle
        self.violations: list[Violation] = []
        self._seen: set = set()

    def add(self, step: int, kind: str, message: str, key=None) -> None:
        if key is not None:
            if (step, kind, key) in self._seen:
                return
            self._seen.add((step, kind, key))
        self.violations.append(Violation(int(step), kind, message))

    # -- poses -------------------------------------------------------------------------------------------------
    def poses_at(self, k: int) -> list[np.ndarray]:
        """Body poses at step ``k`` (target first; fixed obstacles at the scene's poses)."""
        st = self.steps[k]
        out = [np.asarray(st.pose, float)]
        for b in self.scene.obstacles:
            out.append(np.asarray(b.pose if not b.movable else st.obstacles[b.name], float))
        return out

    def input_at(self, k: int) -> StepInput:
        st = self.steps[k]
        return StepInput(st.face, st.contact_offset, st.f_n, st.f_t, st.slide_rate)

    # -- plan-level --------------------------------------------------------------------------------------------
    def run(self) -> list[Violation]:
        if abs(self.tau - STEP_TIME) > 1e-9:
            self.add(-1, "limit_exceeded", f"step_time {self.tau} s differs from the step model's {STEP_TIME} s")
        self.check_start()
        n = len(self.steps)
        for k in range(n):
            self.check_input(k, last=k == n - 1)
            self.check_poses(k)
            self.check_obstacle_bounds(k)
            if k + 1 < n:
                self.check_sequence(k)
                self.check_physics(k)
        self.check_goal()
        return self.violations

    def check_start(self) -> None:
        poses = self.poses_at(0)
        dp, da = pose_error(poses[0], self.scene.target.pose)
        if (dp > START_POS or da > START_ANG) and not self._start_moved_out_of_fixed(dp, da):
            self.add(0, "start_mismatch", f"target starts at {np.round(poses[0], 4).tolist()}, the scene has it "
                     f"at {list(self.scene.target.pose)}")
        for b in self.scene.movable_obstacles:
            rec = np.asarray(self.steps[0].obstacles[b.name], float)
            dp, da = pose_error(rec, b.pose)
            if dp > START_POS or da > START_ANG:
                self.add(0, "start_mismatch", f"obstacle {b.name!r} starts at {np.round(rec, 4).tolist()}, "
                         f"the scene has it at {list(b.pose)}")
        for k, st in enumerate(self.steps):
            for b in self.scene.fixed_obstacles:
                if b.name not in st.obstacles:
                    continue
                dp, da = pose_error(st.obstacles[b.name], b.pose)
                if dp > MOVED_POS or da > MOVED_ANG:
                    self.add(k, "obstacle_jump", f"fixed obstacle {b.name!r} recorded at "
                             f"{np.round(st.obstacles[b.name], 4).tolist()}, not its scene pose", key=b.name)

    def _start_moved_out_of_fixed(self, dp: float, da: float) -> bool:
        """True when the scene's target overlaps a fixed obstacle and the plan starts at most ``start_overlap`` m
        (translation only) from it: a start moved out of the block (whether the plan's start is clear of it is
        the ``fixed_contact`` check of step 0)."""
        if dp > self.start_overlap + START_POS or da > START_ANG:
            return False
        target = self.bodies[0].polygon(self.scene.target.pose)
        return any(g.penetration(target, b.polygon(b_scene.pose)) > FIXED_OVERLAP
                   for b, b_scene in zip(self.bodies[1:], self.scene.obstacles, strict=True) if b.fixed)

    def check_goal(self) -> None:
        last = self.steps[-1].pose
        goal, tol = self.scene.goal.pose, self.scene.goal.tolerance
        dp, da = pose_error(last, goal)
        if dp > tol.position + 1e-12 or da > tol.angle + 1e-12:
            self.add(len(self.steps) - 1, "goal_not_reached",
                     f"final pose {np.round(last, 4).tolist()} is {dp * 1000:.2f} mm / {da:.4f} rad from the goal "
                     f"{list(goal)} (tolerance {tol.position * 1000:.1f} mm / {tol.angle} rad)")

    # -- one step's input --------------------------------------------------------------------------------------
    def check_input(self, k: int, last: bool) -> None:
        st = self.steps[k]
        verts = self.bodies[0].vertices
        mu = self.mu_ps
        if st.f_n < -FORCE_EPS or st.f_n > F_N_MAX + FORCE_EPS or abs(st.f_t) > mu * max(st.f_n, 0.0) + FORCE_EPS:
            self.add(k, "force_outside_cone", f"force (f_n {st.f_n:.6g}, f_t {st.f_t:.6g}) outside 0 <= f_n <= "
                     f"{F_N_MAX}, |f_t| <= {mu} f_n")
        if abs(st.slide_rate) > SLIDE_MAX + FORCE_EPS:
            self.add(k, "limit_exceeded", f"|slide_rate| {abs(st.slide_rate):.6g} m/s exceeds {SLIDE_MAX} m/s")
        half = g.face(verts, st.face).half_length
        if abs(st.contact_offset) > half - CORNER_MARGIN + FORCE_EPS:
            self.add(k, "limit_exceeded", f"|contact_offset| {abs(st.contact_offset):.6g} m exceeds half face length "
                     f"{half:.4f} m - {CORNER_MARGIN} m")
        if abs(st.slide_rate) > FORCE_EPS:
            edge = mu * st.f_n * math.copysign(1.0, st.slide_rate)
            if abs(st.f_t - edge) > EXACT:
                self.add(k, "slide_mismatch", f"slide_rate {st.slide_rate:.6g} m/s needs f_t = mu f_n sign(slide) = "
                         f"{edge:.6g}, got f_t {st.f_t:.6g} (the contact moves with the force inside the cone)")
        rod = g.rod_axis(verts, st.pose, st.face, st.contact_offset)
        err = float(math.hypot(*(rod - np.asarray(st.rod, float))))
        if err > EXACT:
            self.add(k, "bad_rod", f"rod {np.round(st.rod, 6).tolist()} is {err * 1000:.3f} mm from the contact "
                     f"point - r n of face {st.face}, offset {st.contact_offset:.6g} ({np.round(rod, 6).tolist()})")
        if last and (st.f_n != 0.0 or st.f_t != 0.0 or st.slide_rate != 0.0):
            self.add(k, "malformed", "the last step must hold zero inputs (f_n, f_t, slide_rate)")

    # -- continuity between steps -------------------------------------------------------------------------------
    def check_sequence(self, k: int) -> None:
        a, b = self.steps[k], self.steps[k + 1]
        dt = b.t - a.t
        relaxed = a.face_switch or b.face_switch
        if dt < self.tau - EXACT or (not relaxed and abs(dt - self.tau) > EXACT):
            self.add(k, "bad_time", f"t goes from {a.t:.6g} s to {b.t:.6g} s; a step lasts {self.tau} s")
        if b.face == a.face:
            if b.face_switch:
                self.add(k + 1, "face_switch_flag", f"face_switch set but the face stays {b.face}")
            expect = a.contact_offset + a.slide_rate * self.tau
            if abs(b.contact_offset - expect) > EXACT:
                self.add(k, "slide_mismatch", f"contact offset goes from {a.contact_offset:.6g} to "
                         f"{b.contact_offset:.6g} m; slide_rate {a.slide_rate:.6g} m/s over {self.tau} s gives "
                         f"{expect:.6g} m")
            return
        if not b.face_switch:
            self.add(k + 1, "face_switch_flag", f"face changes {a.face} -> {b.face} without face_switch")
        if abs(b.contact_offset) > EXACT:
            self.add(k + 1, "slide_mismatch", f"after a face switch the contact must start at the face midpoint, "
                     f"got offset {b.contact_offset:.6g} m")
        if self.switch_in_contact:
            return
        target = self.bodies[0].polygon(b.pose)
        poses = self.poses_at(k + 1)
        for i, body in enumerate(self.bodies[1:], start=1):
            d = g.polygon_distance(target, body.polygon(poses[i]))
            if d < CONTACT_GAP - 1e-9:
                self.add(k + 1, "face_switch_in_contact", f"face switch {a.face} -> {b.face} while the target is "
                         f"{d * 1000:.2f} mm from {body.name!r} (needs >= {CONTACT_GAP * 1000:.0f} mm)")

    # -- geometry along the motion ------------------------------------------------------------------------------
    def check_poses(self, k: int) -> None:
        st = self.steps[k]
        start = self.poses_at(k)
        alphas = [0.0] if k + 1 >= len(self.steps) else np.arange(SWEEP_SAMPLES + 1) / (SWEEP_SAMPLES + 1)
        end = self.poses_at(k + 1) if k + 1 < len(self.steps) else start
        verts = self.bodies[0].vertices
        # the contact moves from the recorded offset to the next one (or, before a face switch, by slide_rate)
        nxt = self.steps[k + 1] if k + 1 < len(self.steps) else st
        ds = nxt.contact_offset - st.contact_offset if nxt.face == st.face else st.slide_rate * self.tau
        for alpha in alphas:
            poses = [g.interpolate_pose(p, q, alpha) for p, q in zip(start, end)]
            rod = (np.asarray(st.rod, float) if alpha == 0.0 else
                   g.rod_axis(verts, poses[0], st.face, st.contact_offset + alpha * ds))
            where = "at the step" if alpha == 0.0 else f"{alpha:.2f} of the way to step {k + 1}"
            self._check_configuration(k, poses, rod, where)

    def _check_configuration(self, k: int, poses: list, rod: np.ndarray, where: str) -> None:
        polys = [b.polygon(p) for b, p in zip(self.bodies, poses)]
        x0, x1 = self.scene.workspace_x
        y0, y1 = self.scene.workspace_y
        t = polys[0]
        if t[:, 0].min() < x0 - EXACT or t[:, 0].max() > x1 + EXACT or t[:, 1].min() < y0 - EXACT or \
                t[:, 1].max() > y1 + EXACT:
            self.add(k, "workspace", f"target footprint leaves the workspace {where}", key="target")
        r = g.ROD_RADIUS
        if rod[0] - r < x0 - EXACT or rod[0] + r > x1 + EXACT or rod[1] - r < y0 - EXACT or rod[1] + r > y1 + EXACT:
            self.add(k, "workspace", f"rod disc at {np.round(rod, 4).tolist()} leaves the workspace {where}", key="rod")
        for i, body in enumerate(self.bodies[1:], start=1):
            depth = -g.disc_polygon_distance(rod, r, polys[i])
            if depth > ROD_OVERLAP:
                self.add(k, "rod_collision", f"rod disc overlaps {'fixed' if body.fixed else 'movable'} obstacle "
                         f"{body.name!r} by {depth * 1000:.2f} mm {where}", key=body.name)
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                if self.bodies[i].fixed and self.bodies[j].fixed:
                    continue
                depth = g.penetration(polys[i], polys[j])
                if i == 0 and self.bodies[j].fixed:
                    if depth > FIXED_OVERLAP:
                        self.add(k, "fixed_contact", f"target overlaps fixed obstacle {self.bodies[j].name!r} by "
                                 f"{depth * 1000:.2f} mm {where}", key=j)
                elif depth > pair_overlap(self.bodies[i].fixed, self.bodies[j].fixed):
                    self.add(k, "overlap", f"{self.bodies[i].name!r} and {self.bodies[j].name!r} overlap by "
                             f"{depth * 1000:.2f} mm {where}", key=(i, j))

    def check_obstacle_bounds(self, k: int) -> None:
        """A movable obstacle moved from its scene pose must keep its footprint on the table (``off_table``) and,
        where the scene keeps obstacles inside, in the workspace (``workspace``); reported once per obstacle."""
        bounds = [("off_table", "table", self.table)]
        if self.scene.keep_obstacles_inside:
            bounds.append(("workspace", "workspace", (self.scene.workspace_x, self.scene.workspace_y)))
        poses = self.poses_at(k)
        for i, (body, b_scene) in enumerate(zip(self.bodies[1:], self.scene.obstacles, strict=True), start=1):
            if body.fixed or pose_error(poses[i], b_scene.pose) == (0.0, 0.0):
                continue
            poly = body.polygon(poses[i])
            for kind, what, box in bounds:
                if (kind, body.name) in self._seen:
                    continue
                edge = _edge_passed(poly, box)
                if edge is not None:
                    self._seen.add((kind, body.name))
                    axis, side, limit, reach = edge
                    self.add(k, kind, f"movable obstacle {body.name!r} is pushed past the {what}'s {axis} {side} edge "
                             f"({axis} = {limit:g} m): its footprint reaches {axis} = {reach:.4f} m")

    # -- physics ------------------------------------------------------------------------------------------------
    def check_physics(self, k: int) -> None:
        start, end = self.poses_at(k), self.poses_at(k + 1)
        pred: Prediction = predict_step(self.bodies, start, self.input_at(k), self.mu_ps, self.mu_so, self.tau)
        if pred.jammed:
            self.add(k, "jammed", "the two-way contact LCP has no solution: the pushed bodies jam")
            return
        dpos, dang = pose_error(pred.poses[0], start[0])
        if pred.in_contact:
            tol_p, tol_a = CONTACT_POS + CONTACT_REL * dpos, CONTACT_ANG + CONTACT_REL * dang
            how = "the two-way contact model"
        else:
            tol_p, tol_a, how = FREE_POS, FREE_ANG, "the free pusher-slider integration"
        ep, ea = pose_error(end[0], pred.poses[0])
        if ep > tol_p or ea > tol_a:
            self.add(k, "target_mismatch", f"target reaches {np.round(end[0], 5).tolist()}, {how} predicts "
                     f"{np.round(pred.poses[0], 5).tolist()} ({ep * 1000:.2f} mm / {ea:.4f} rad off; tolerance "
                     f"{tol_p * 1000:.2f} mm / {tol_a:.4f} rad)")
        moved = {}
        for i, body in enumerate(self.bodies[1:], start=1):
            if not body.fixed:
                dp, da = pose_error(end[i], start[i])
                moved[i] = dp > MOVED_POS or da > MOVED_ANG
        touched = {i for pr in pred.pairs for i in pr}
        for i, is_moved in moved.items():
            name = self.bodies[i].name
            if is_moved and i not in touched and not self._swept_contact(start, end, i, moved):
                dp, da = pose_error(end[i], start[i])
                self.add(k, "obstacle_jump", f"obstacle {name!r} moves {dp * 1000:.2f} mm / {da:.4f} rad without "
                         f"being in contact with the target or a moving obstacle")
                continue
            pp, pa = pose_error(pred.poses[i], start[i])
            ep, ea = pose_error(end[i], pred.poses[i])
            tol_p, tol_a = CONTACT_POS + CONTACT_REL * pp, CONTACT_ANG + CONTACT_REL * pa
            if ep > tol_p or ea > tol_a:
                self.add(k, "obstacle_mismatch", f"obstacle {name!r} reaches {np.round(end[i], 5).tolist()}, the "
                         f"two-way contact model predicts {np.round(pred.poses[i], 5).tolist()} ({ep * 1000:.2f} mm / "
                         f"{ea:.4f} rad off; tolerance {tol_p * 1000:.2f} mm / {tol_a:.4f} rad)")

    def _swept_contact(self, start, end, i: int, moved: dict) -> bool:
        """Whether obstacle ``i`` comes within the contact gap of the target or of another moving
        obstacle anywhere along the recorded (interpolated) motion."""
        others = [0] + [j for j, m in moved.items() if m and j != i]
        for alpha in np.linspace(0.0, 1.0, SWEEP_SAMPLES + 2):
            pi = self.bodies[i].polygon(g.interpolate_pose(start[i], end[i], alpha))
            for j in others:
                pj = self.bodies[j].polygon(g.interpolate_pose(start[j], end[j], alpha))
                if g.polygon_distance(pi, pj) < CONTACT_GAP:
                    return True
        return False


def _edge_passed(poly: np.ndarray, box) -> tuple[str, str, float, float] | None:
    """The first edge of ``box`` ``((x_min, x_max), (y_min, y_max))`` that the footprint ``poly`` (K, 2) passes by
    more than :data:`EXACT`: ``(axis, 'min' | 'max', edge, the footprint's furthest coordinate)``, else None."""
    for a, axis in enumerate("xy"):
        lo, hi = box[a]
        if poly[:, a].min() < lo - EXACT:
            return axis, "min", float(lo), float(poly[:, a].min())
        if poly[:, a].max() > hi + EXACT:
            return axis, "max", float(hi), float(poly[:, a].max())
    return None
