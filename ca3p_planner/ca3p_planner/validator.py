"""Independent validator of ``ca3p-plan/1`` plans: it trusts nothing the planner computed.

It reads only the plan (JSON or :class:`~ca3p_msgs_py.plan.Plan`) and the scene, and re-implements
docs/step_model.md on its own (``ca3p_planner.validation``: own polygon geometry, own pusher-slider
integration, own two-way contact LCP solved exactly by Lemke pivoting with a complementary-basis
enumeration fallback). It imports nothing else of ``ca3p_planner``. It always uses the FULL
two-way model, also for CA3P-s plans (which then disagree wherever the target touches an obstacle).

Violation kinds (stable strings; ``step`` is the index of the step whose input or pose is at fault,
-1 for the plan as a whole):

- ``malformed``: not JSON, not ``ca3p-plan/1``, a missing or non-finite field, a face index out of range,
  unknown obstacle names or missing movable ones
  (fixed obstacles may be left out), no steps, non-zero inputs on the last step.
- ``wrong_scene``: the plan names another scene.
- ``start_mismatch``: the first step's target / movable obstacle poses differ from the scene's
  (> 1 mm / 0.01 rad); where the scene's target overlaps a fixed obstacle, the target may start up to
  ``start_overlap`` (default ``ca3p_msgs_py.tolerances.START_OVERLAP``, 5 mm) + 1 mm away, moved out of it.
- ``goal_not_reached``: the last pose is outside ``goal.tolerance``.
- ``fixed_contact``: the target overlaps a fixed obstacle by > 1e-4 m, at a step or at one of 8
  intermediate poses (linear interpolation) between steps.
- ``rod_collision``: the rod disc (r from ``tabletop.yaml``) overlaps an obstacle by > 1e-4 m (same sampling).
- ``overlap``: a movable obstacle overlaps a fixed one by > 1e-4 m, or two bodies that may both move (target
  and movable obstacle, two movable obstacles) by > 3e-4 m (``ca3p_msgs_py.tolerances``; same sampling).
- ``workspace``: the target footprint or the rod disc leaves the workspace; where the scene sets
  ``workspace.keep_obstacles_inside``, also a moved movable obstacle's footprint (at a step).
- ``off_table``: a moved movable obstacle's footprint passes the table's edge at a step (``world.table`` of
  ``tabletop.yaml``; the message names the obstacle and the edge).
- ``bad_rod``: ``rod`` is more than 1e-6 m from contact point - r n of face/offset/pose.
- ``obstacle_jump``: an obstacle's pose changes (> 1e-4 m or 1e-3 rad) between steps although it was
  neither in contact (gap < 0.002 m at the start, or overlap along the target's swept free motion) in
  the model nor within 0.002 m of the target or another moving obstacle along the recorded motion;
  also a fixed obstacle recorded away from its scene pose.
- ``obstacle_mismatch``: a movable obstacle's next pose differs from the two-way model's prediction by
  more than 1.5 mm + 25 % of the predicted displacement, or 0.03 rad + 25 % of the predicted rotation.
- ``target_mismatch``: the target's next pose differs from the prediction: without obstacle contact
  the free pusher-slider integration (5 Euler sub-steps), tolerance 0.5 mm / 0.005 rad; with contact
  the two-way model, tolerance as for obstacles.
- ``jammed``: the two-way LCP has no solution (the pushed bodies cannot move as the rod is commanded).
- ``force_outside_cone``: not ``0 <= f_n <= 0.3`` or ``|f_t| > mu_ps f_n + 1e-9``.
- ``slide_mismatch``: ``contact_offset`` of step k+1 is not offset_k + slide_rate * tau (same face,
  1e-6 m), ``slide_rate != 0`` with ``f_t != mu_ps f_n sign(slide_rate)`` (a contact that moves while
  the force is inside the cone), or a new face's contact not starting at the face midpoint.
- ``limit_exceeded``: ``|slide_rate| > 0.15 m/s``, ``|contact_offset| > half face - 0.005 m``,
  ``step_time != 0.05 s``.
- ``bad_time``: step times that do not advance by ``step_time`` (at least ``step_time`` around face switches).
- ``face_switch_in_contact``: only with ``switch_in_contact=False`` (the authors' rule, ``--no-switch-in-contact``):
  a face switch while the target is within 0.002 m of an obstacle. By default a switch in contact is valid:
  nothing moves while the rod is off the target (quasi-static), and the rod must fit at the new face like at
  every step (``rod_collision``).
- ``face_switch_flag``: ``face_switch`` not set exactly where the face changes.

Command line: ``ca3p-validate PLAN.json [--scene NAME|FILE] [--no-switch-in-contact] [--json]``; exit status 0 valid,
1 violations, 2 unreadable scene.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ca3p_msgs_py.plan import PLAN_FORMAT, Plan
from ca3p_msgs_py.scene import Scene
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.tabletop import Tabletop
from ca3p_msgs_py.tolerances import START_OVERLAP

from .validation.checks import PlanChecker, Violation

__all__ = ["ValidationReport", "Violation", "validate_plan", "validate_file", "main"]


@dataclass
class ValidationReport:
    """Outcome of a validation: ``ok`` when there is no violation."""

    ok: bool
    violations: list[Violation] = field(default_factory=list)
    scene: str = ""
    planner: str = ""
    steps: int = 0

    @property
    def kinds(self) -> set[str]:
        return {v.kind for v in self.violations}

    def to_dict(self) -> dict:
        return {"ok": self.ok, "scene": self.scene, "planner": self.planner, "steps": self.steps,
                "counts": dict(Counter(v.kind for v in self.violations)),
                "violations": [{"step": v.step, "kind": v.kind, "message": v.message} for v in self.violations]}

    def summary(self, limit: int = 30) -> str:
        head = (f"{'VALID' if self.ok else 'INVALID'}: {self.planner or '?'} plan for {self.scene or '?'}, "
                f"{self.steps} steps, {len(self.violations)} violation(s)")
        lines = [head] + [f"  step {v.step:4d} {v.kind:22s} {v.message}" for v in self.violations[:limit]]
        if len(self.violations) > limit:
            lines.append(f"  ... {len(self.violations) - limit} more; by kind: "
                         f"{dict(Counter(v.kind for v in self.violations))}")
        return "\n".join(lines)


def _report(violations: list[Violation], scene: str = "", planner: str = "", steps: int = 0) -> ValidationReport:
    return ValidationReport(not violations, list(violations), scene, planner, steps)


def _structure_problems(d: dict, scene: Scene) -> tuple[list[Violation], Plan | None]:
    """Parse the dictionary; return the malformed / wrong-scene violations and the plan when sound."""
    bad = []
    if not isinstance(d, dict):
        return [Violation(-1, "malformed", f"a plan must be a JSON object, got {type(d).__name__}")], None
    if d.get("format") != PLAN_FORMAT:
        return [Violation(-1, "malformed", f"format: expected {PLAN_FORMAT!r}, got {d.get('format')!r}")], None
    try:
        plan = Plan.from_dict(d)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        return [Violation(-1, "malformed", f"cannot read the plan: {type(exc).__name__}: {exc}")], None
    if plan.scene != scene.name:
        bad.append(Violation(-1, "wrong_scene", f"the plan is for scene {plan.scene!r}, not {scene.name!r}"))
    if not plan.steps:
        return bad + [Violation(-1, "malformed", "the plan has no steps")], None
    if not (math.isfinite(plan.step_time) and plan.step_time > 0.0):
        bad.append(Violation(-1, "malformed", f"step_time must be a positive number, got {plan.step_time}"))
    names = {b.name for b in scene.obstacles}
    movable = {b.name for b in scene.movable_obstacles}
    nfaces = len(scene.target.shape.vertices)
    for k, st in enumerate(plan.steps):
        values = [st.t, *st.pose, st.contact_offset, *st.rod, st.f_n, st.f_t, st.slide_rate]
        if len(st.pose) != 3 or len(st.rod) != 2 or not all(math.isfinite(v) for v in values):
            bad.append(Violation(k, "malformed", "pose, rod, t, contact_offset and forces must be finite, "
                                 "pose 3 numbers and rod 2"))
        if not 0 <= st.face < nfaces:
            bad.append(Violation(k, "malformed", f"face {st.face} out of range 0..{nfaces - 1}"))
        extra, missing = sorted(set(st.obstacles) - names), sorted(movable - set(st.obstacles))
        if extra or missing:
            kind = "wrong_scene" if extra else "malformed"
            bad.append(Violation(k, kind, f"obstacles differ from the scene's: unknown {extra}, missing movable "
                                 f"{missing}"))
        elif any(len(p) != 3 or not all(math.isfinite(v) for v in p) for p in st.obstacles.values()):
            bad.append(Violation(k, "malformed", "obstacle poses must be 3 finite numbers"))
    return bad, (None if bad else plan)


def validate_plan(plan: Plan | dict, scene: Scene, switch_in_contact: bool = True,
                  start_overlap: float = START_OVERLAP, tabletop: Tabletop | None = None) -> ValidationReport:
    """Check ``plan`` against ``scene`` with the independent step model; never raises on a bad plan.
    ``switch_in_contact=False``: face switches while the target touches an obstacle are violations.
    ``start_overlap`` (m): how far the plan may start from a scene target that overlaps a fixed obstacle.
    ``tabletop``: whose table the obstacles must stay on (default the active ``tabletop.yaml``)."""
    d = plan.to_dict() if isinstance(plan, Plan) else plan
    problems, parsed = _structure_problems(d, scene)
    info = {"scene": str(d.get("scene", "")) if isinstance(d, dict) else "",
            "planner": str(d.get("planner", "")) if isinstance(d, dict) else "",
            "steps": len(parsed.steps) if parsed else 0}
    if parsed is None:
        return _report(problems, **info)
    table = None if tabletop is None else (tabletop.table_x, tabletop.table_y)
    return _report(PlanChecker(parsed, scene, switch_in_contact, start_overlap, table).run(), **info)


def validate_file(plan_path: str | Path, scene: Scene | str | Path, switch_in_contact: bool = True) -> ValidationReport:
    """Read a plan file and validate it; ``scene`` is a Scene, a shipped scene name or a scene file.

    Raises ``SceneError`` only when the scene itself cannot be read; a bad plan file is a violation.
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    try:
        d = json.loads(Path(plan_path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return _report([Violation(-1, "malformed", f"cannot read {plan_path}: {exc}")], scene=scene.name)
    return validate_plan(d, scene, switch_in_contact)


def main(argv: list[str] | None = None) -> int:
    """``ca3p-validate PLAN.json [--scene NAME|FILE] [--json]``."""
    ap = argparse.ArgumentParser(prog="ca3p-validate", description="Independent check of a ca3p-plan/1 file "
                                 "against a scene with the full two-way step model (docs/step_model.md).")
    ap.add_argument("plan", help="plan JSON file (ca3p-plan/1)")
    ap.add_argument("--scene", help="shipped scene name or scene file (default: the plan's 'scene' field)")
    ap.add_argument("--no-switch-in-contact", action="store_true",
                    help="the authors' rule: a face switch while the target touches an obstacle is a violation")
    ap.add_argument("--json", action="store_true", help="print the report as JSON")
    args = ap.parse_args(argv)
    scene_arg = args.scene
    if scene_arg is None:
        try:
            scene_arg = json.loads(Path(args.plan).read_text())["scene"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(f"ca3p-validate: no --scene given and cannot read the plan's scene field: {exc}", file=sys.stderr)
            return 2
    try:
        scene = load_scene(scene_arg)
    except (ValueError, OSError) as exc:
        print(f"ca3p-validate: {exc}", file=sys.stderr)
        return 2
    report = validate_file(args.plan, scene, switch_in_contact=not args.no_switch_in_contact)
    print(json.dumps(report.to_dict(), indent=1) if args.json else report.summary())
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
