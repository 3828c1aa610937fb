"""Planner and validator agree on the overlap tolerances and on the contact offset's continuity.

The tolerances (ca3p_msgs_py.tolerances): any body 0.1 mm into a fixed obstacle, 0.3 mm between two bodies
that may move. Overlaps are measured here with the validator's own geometry, never the planner's.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from ca3p_msgs_py.errors import PlanCode
from ca3p_msgs_py.plan import Plan
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.tolerances import BODY_OVERLAP, FIXED_OVERLAP
from ca3p_planner.ca3p import CA3P, MIDPOINT_TOL
from ca3p_planner.planner import extract_path, plan
from ca3p_planner.problem import PlannerOptions, make_problem
from ca3p_planner.validation import geometry as vg
from ca3p_planner.validation.checks import PlanChecker
from ca3p_planner.validation.model import bodies_from_scene

from ca3p_planner import validator as v

DATA = Path(__file__).parent / "data"
#: ca3p-plan --scene paper_scene1 --seed 52 before the tolerances were shared: at step 31 movable box_1 is
#: 0.83 mm inside the fixed hexagon and 0.85 mm inside movable box_3.
BOX_INTO_HEXAGON = DATA / "paper_scene1_seed52_box_into_hexagon.json"


def deepest_overlaps(the_plan: Plan, scene) -> dict[tuple[str, str], tuple[float, int]]:
    """Per pair of bodies (not two fixed ones): the deepest penetration (m) over the plan's steps and its step,
    with the validator's geometry (fixed obstacles at the scene's poses)."""
    bodies = bodies_from_scene(scene)
    worst: dict[tuple[str, str], tuple[float, int]] = {}
    for k, st in enumerate(the_plan.steps):
        poses = [st.pose] + [b.pose if not b.movable else st.obstacles[b.name] for b in scene.obstacles]
        polys = [b.polygon(np.asarray(p, float)) for b, p in zip(bodies, poses)]
        for i in range(len(bodies)):
            for j in range(i + 1, len(bodies)):
                if bodies[i].fixed and bodies[j].fixed:
                    continue
                depth = vg.penetration(polys[i], polys[j])
                key = (bodies[i].name, bodies[j].name)
                if depth > worst.get(key, (-np.inf, -1))[0]:
                    worst[key] = (depth, k)
    return worst


def test_the_recorded_box_in_the_hexagon_is_rejected_by_the_validator():
    scene = load_scene("paper_scene1")
    recorded = Plan.from_dict(json.loads(BOX_INTO_HEXAGON.read_text()))
    worst = deepest_overlaps(recorded, scene)
    assert worst[("box_1", "hexagon")][0] == pytest.approx(0.83e-3, abs=0.01e-3)
    assert worst[("box_1", "hexagon")][1] == 31
    report = v.validate_plan(recorded, scene)
    overlaps = [x for x in report.violations if x.kind == "overlap"]
    assert any(x.step == 31 and "'box_1' and 'hexagon'" in x.message for x in overlaps), report.summary()
    assert any(x.step == 31 and "'box_1' and 'box_3'" in x.message for x in overlaps), report.summary()


def test_a_plan_on_paper_scene1_keeps_movable_boxes_out_of_the_fixed_hexagon():
    """ca3p-plan --scene paper_scene1 --seed 52 (default caps): the plan that once pushed box_1 0.83 mm into the
    hexagon keeps every body within the shared tolerances, and the validator accepts it."""
    scene = load_scene("paper_scene1")
    result = plan(scene, "ca3p", PlannerOptions(seed=52))
    assert result.code == PlanCode.OK, result.stats
    fixed = {b.name for b in scene.fixed_obstacles}
    for (a, b), (depth, k) in deepest_overlaps(result.plan, scene).items():
        limit = FIXED_OVERLAP if a in fixed or b in fixed else BODY_OVERLAP
        assert depth <= limit + 1e-12, f"{a} and {b} overlap by {depth * 1e3:.3f} mm at step {k}"
    report = v.validate_plan(result.plan, scene)
    assert report.ok, report.summary()


def test_steering_from_a_node_just_off_the_midpoint_starts_where_the_node_ends():
    """The goal-directed extension steers from a face's midpoint and takes offsets below MIDPOINT_TOL as the
    midpoint. Its pushes must start at the node's own offset, not snap it to 0: a node whose edge started just
    above 1e-6 m and whose contact drifted just below it (round-off of the contact model) once gave a plan
    whose offset jumped 1e-6 m with no sliding (paper_scene1, seed 120, step 19), which the validator rejects."""
    scene = load_scene("paper_scene1")
    search = CA3P(make_problem(scene), PlannerOptions(seed=0))
    t = search.tree
    face = int(t.face[0])
    s_start, s_end = MIDPOINT_TOL * (1 + 1e-9), MIDPOINT_TOL * (1 - 1e-9)
    node = search._add_node(t.pose[0].copy(), face, s_start, s_end, 0, np.zeros(3), t.obstacles[0].copy())
    assert search._steerable(slice(node, node + 1))[0, face]  # steered on its own face, from "the midpoint"
    search.follow_dubins(node, face)
    assert t.n > node + 1, "the steering took no step"
    children = [i for i in range(node + 1, t.n) if t.face[i] == t.face[t.parent[i]]]
    assert children
    for i in children:
        assert t.s_start[i] == t.s[t.parent[i]], f"node {i} starts at {t.s_start[i]!r}, its parent ends at " \
                                                 f"{t.s[t.parent[i]]!r}"
    steps = extract_path(search.problem, t, t.n - 1, search.body, search.model.obstacle_names, "ca3p", 0).steps
    checker = PlanChecker(Plan(scene=scene.name, planner="ca3p", steps=steps), scene)
    for k in range(len(checker.steps) - 1):
        checker.check_sequence(k)
    assert not checker.violations, checker.violations
