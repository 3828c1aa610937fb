"""The independent plan validator: a correct plan passes, corrupted plans fail for the right reason.

Plans are built here with the test's own integration of the pusher-slider model (docs/step_model.md)
or, for the head-on push of a free box, from the analytic answer (both bodies move with the rod).
"""

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
from ca3p_msgs_py.plan import Plan, PlanStep
from ca3p_msgs_py.scene_io import load_scene, scene_from_dict
from ca3p_planner.validation import geometry as vg
from ca3p_planner.validation import lcp_exact, model

from ca3p_planner import validator as v

TAU, R_ROD, MU = 0.05, 0.0075, 0.3
BACK = 2  # the target's body -x face; at theta = pi/2 it pushes the target towards world +y
A, B = 0.07, 0.12


def scene_dict(obstacles=(), goal=(0.25, 0.35, math.pi / 2)):
    return {
        "workspace": {"x": [0.0, 0.5], "y": [0.0, 0.5]},
        "friction": {"pusher_slider": MU, "slider_obstacle": MU, "object_table": MU},
        "object_height": 0.05,
        "target": {"name": "target", "shape": {"type": "box", "size": [A, B]}, "pose": [0.25, 0.05, math.pi / 2],
                   "marker_id": 1},
        "goal": {"pose": list(goal), "tolerance": {"position": 0.005, "angle": 0.05},
                 "execution_tolerance": {"position": 0.01, "angle": 0.1}},
        "obstacles": [{"name": n, "shape": {"type": "box", "size": list(size)}, "pose": list(pose), "movable": mov,
                       "marker_id": 2 + i} for i, (n, size, pose, mov) in enumerate(obstacles)],
    }


SIDE = [("wall", (0.06, 0.06), (0.08, 0.20, 0.0), False), ("free", (0.06, 0.06), (0.42, 0.30, 0.0), True),
        ("other", (0.06, 0.06), (0.42, 0.40, 0.0), True)]


@pytest.fixture(scope="module")
def scene():
    return scene_from_dict(scene_dict(SIDE), name="vtest")


def c_box(a=A, b=B):
    """Closed-form limit-surface length of an a x b box (docs/paper_notes.md#limit-surface)."""
    p, q = a / 2, b / 2
    d = math.hypot(p, q)
    return (2 * p * q * d + p ** 3 * math.log((q + d) / p) + q ** 3 * math.log((p + d) / q)) / (6 * p * q)


def back_face(s):
    """Body-frame contact point, inward normal and tangent of the box's -x face at offset s."""
    return np.array([-A / 2, -s]), np.array([1.0, 0.0]), np.array([0.0, -1.0])


def rod_at(pose, s):
    p, n, _ = back_face(s)
    c, si = math.cos(pose[2]), math.sin(pose[2])
    q = p - R_ROD * n
    return (pose[0] + c * q[0] - si * q[1], pose[1] + si * q[0] + c * q[1])


def integrate(pose, s, f_n, f_t, ds, n_sub=5):
    """The test's own Euler integration of X' = R(theta) A J^T f over one step (5 sub-steps)."""
    x, y, th = pose
    k = 1.0 / c_box() ** 2
    for _ in range(n_sub):
        p, n, t = back_face(s)
        F = f_n * n + f_t * t
        xi = (F[0], F[1], k * (p[0] * F[1] - p[1] * F[0]))
        c, si = math.cos(th), math.sin(th)
        x, y, th = x + TAU / n_sub * (c * xi[0] - si * xi[1]), y + TAU / n_sub * (si * xi[0] + c * xi[1]), \
            th + TAU / n_sub * xi[2]
        s += TAU / n_sub * ds
    return (x, y, th), s


def make_plan(scene, inputs, obstacles_at=None):
    """Integrate ``inputs`` [(f_n, f_t, ds)] on the back face from the scene's start; obstacles stay put
    unless ``obstacles_at(k)`` gives their poses."""
    pose, s = scene.target.pose, 0.0
    fixed = {b.name: tuple(b.pose) for b in scene.obstacles}
    steps = []
    for k, u in enumerate([*inputs, (0.0, 0.0, 0.0)]):
        obs = obstacles_at(k) if obstacles_at else fixed
        steps.append(PlanStep(t=k * TAU, pose=tuple(pose), face=BACK, contact_offset=s, rod=rod_at(pose, s),
                              f_n=u[0], f_t=u[1], slide_rate=u[2], obstacles=dict(obs)))
        pose, s = integrate(pose, s, *u)
    return Plan(scene=scene.name, planner="ca3p", steps=steps)


STRAIGHT = [(0.3, 0.0, 0.0)] * 20  # 20 x 15 mm = 0.30 m: y 0.05 -> 0.35


@pytest.fixture(scope="module")
def good_plan(scene):
    return make_plan(scene, STRAIGHT)


def test_straight_push_is_accepted(scene, good_plan):
    assert good_plan.steps[-1].pose[1] == pytest.approx(0.35, abs=1e-9)
    report = v.validate_plan(good_plan, scene)
    assert report.ok, report.summary()
    assert v.validate_plan(good_plan.to_dict(), scene).ok  # dict input too


def test_curved_push_with_offset_and_sliding_is_accepted(scene):
    # a push off-centre rotates the target; a sliding phase on the cone edge moves the contact
    inputs = [(0.3, 0.0, 0.0)] * 3 + [(0.2, 0.2 * MU, 0.1)] * 3 + [(0.25, -0.02, 0.0)] * 5
    plan = make_plan(scene, inputs)
    assert plan.steps[-1].contact_offset == pytest.approx(3 * 0.1 * TAU)
    report = v.validate_plan(plan, replace_goal(scene, plan.steps[-1].pose))
    assert report.ok, report.summary()


def replace_goal(scene, pose):
    return scene.with_goal_pose(pose)


def test_step_through_a_fixed_obstacle():
    blocked = scene_from_dict(scene_dict([*SIDE, ("block", (0.2, 0.03), (0.25, 0.22, 0.0), False)]), name="vtest")
    report = v.validate_plan(make_plan(blocked, STRAIGHT), blocked)
    assert "fixed_contact" in report.kinds
    first = min(x.step for x in report.violations if x.kind == "fixed_contact")
    # the front face (y_k + 0.035) touches the block's near side y = 0.205 at step 8 and enters it on the way to 9
    assert first == 8


def test_obstacle_that_jumps(scene, good_plan):
    plan = copy.deepcopy(good_plan)
    for st in plan.steps[8:]:
        x, y, th = st.obstacles["free"]
        st.obstacles["free"] = (x, y + 0.02, th)
    report = v.validate_plan(plan, scene)
    assert [(x.step, x.kind) for x in report.violations] == [(7, "obstacle_jump")]


def test_obstacle_that_moves_too_far_while_pushed_is_a_mismatch():
    # the free box is touched by the target (head-on push) but the plan makes it run off far ahead
    sc, plan = head_on_case()
    bad = copy.deepcopy(plan)
    for st in bad.steps[4:]:
        x, y, th = st.obstacles["box"]
        st.obstacles["box"] = (x, y + 0.01, th)
    report = v.validate_plan(bad, sc)
    assert ("obstacle_mismatch", 3) in {(x.kind, x.step) for x in report.violations}
    assert "obstacle_jump" not in report.kinds


def test_force_outside_its_cone(scene):
    inputs = list(STRAIGHT)
    inputs[5] = (0.3, 0.12, 0.0)  # |f_t| = 0.4 f_n > 0.3 f_n
    plan = make_plan(scene, inputs)
    report = v.validate_plan(plan, replace_goal(scene, plan.steps[-1].pose))
    assert [(x.step, x.kind) for x in report.violations] == [(5, "force_outside_cone")]


def test_contact_that_moves_with_the_force_inside_the_cone(scene):
    inputs = list(STRAIGHT)
    inputs[4] = (0.3, 0.03, 0.1)  # sliding needs f_t = +0.09
    plan = make_plan(scene, inputs)
    report = v.validate_plan(plan, replace_goal(scene, plan.steps[-1].pose))
    assert [(x.step, x.kind) for x in report.violations] == [(4, "slide_mismatch")]
    # and an offset that changes without slide_rate
    plan2 = copy.deepcopy(make_plan(scene, STRAIGHT))
    plan2.steps[3].contact_offset = 0.004
    plan2.steps[3].rod = rod_at(plan2.steps[3].pose, 0.004)
    assert "slide_mismatch" in v.validate_plan(plan2, scene).kinds


def test_final_pose_1cm_off(scene):
    plan = make_plan(scene, STRAIGHT[:-1] + [(0.3 * 1 / 3, 0.0, 0.0)])  # the last step moves 5 mm, not 15
    assert plan.steps[-1].pose[1] == pytest.approx(0.34, abs=1e-9)
    report = v.validate_plan(plan, scene)
    assert [(x.step, x.kind) for x in report.violations] == [(20, "goal_not_reached")]


def test_overlapping_obstacles(scene, good_plan):
    plan = copy.deepcopy(good_plan)
    for st in plan.steps:  # "other" recorded half inside "free" all along (it never moves)
        st.obstacles["other"] = (0.42, 0.33, 0.0)
    report = v.validate_plan(plan, scene)
    assert "overlap" in report.kinds
    assert "obstacle_jump" not in report.kinds and "obstacle_mismatch" not in report.kinds
    assert {x.step for x in report.violations if x.kind == "overlap"} == set(range(21))


def test_moved_target_without_force_is_a_target_mismatch(scene, good_plan):
    plan = copy.deepcopy(good_plan)
    x, y, th = plan.steps[6].pose
    plan.steps[6].pose = (x + 0.002, y, th)
    plan.steps[6].rod = rod_at(plan.steps[6].pose, 0.0)
    report = v.validate_plan(plan, scene)
    assert {(x.step, x.kind) for x in report.violations} == {(5, "target_mismatch"), (6, "target_mismatch")}


def test_bad_rod_workspace_and_limits(scene, good_plan):
    plan = copy.deepcopy(good_plan)
    plan.steps[2].rod = (plan.steps[2].rod[0] + 0.001, plan.steps[2].rod[1])
    plan.steps[3].slide_rate = 0.2
    plan.steps[4].f_n = 0.35
    kinds = {(x.step, x.kind) for x in v.validate_plan(plan, scene).violations}
    assert {(2, "bad_rod"), (3, "limit_exceeded"), (4, "force_outside_cone")} <= kinds
    far = scene_from_dict(scene_dict(SIDE, goal=(0.25, 0.40, math.pi / 2)), name="vtest")
    out = make_plan(far, [(0.3, 0.0, 0.0)] * 30)  # front face runs past y = 0.5
    assert "workspace" in v.validate_plan(out, far).kinds


def test_face_switch_rules(scene, good_plan):
    plan = copy.deepcopy(good_plan)
    st = plan.steps[10]
    st.face, st.contact_offset, st.f_n = 1, 0.0, 0.0  # switch to the +y face (world -x side), no force
    st.rod = tuple(vg.rod_axis(scene.target.shape.vertices, st.pose, 1, 0.0))
    kinds = {(x.step, x.kind) for x in v.validate_plan(plan, scene).violations}
    assert (10, "face_switch_flag") in kinds and (11, "face_switch_flag") in kinds
    # a switch while touching an obstacle: valid by default (nothing moves while the rod is off the target),
    # a violation under the authors' rule
    sc, hp = head_on_case()
    hp = copy.deepcopy(hp)
    st = hp.steps[3]
    st.face, st.contact_offset, st.face_switch, st.f_n = 1, 0.0, True, 0.0
    st.rod = tuple(vg.rod_axis(sc.target.shape.vertices, st.pose, 1, 0.0))
    assert "face_switch_in_contact" not in v.validate_plan(hp, sc).kinds
    strict = v.validate_plan(hp, sc, switch_in_contact=False)
    assert (3, "face_switch_in_contact") in {(x.step, x.kind) for x in strict.violations}


def head_on_case(n=8):
    """A free box of the target's size touching its front face: the centred push moves both by f_n tau."""
    box_y = 0.05 + A  # touching (gap 0), edges parallel: edge-edge contact
    sc = scene_from_dict(scene_dict([("box", (A, B), (0.25, box_y, math.pi / 2), True)],
                                    goal=(0.25, 0.05 + n * 0.015, math.pi / 2)), name="headon")
    plan = make_plan(sc, [(0.3, 0.0, 0.0)] * n,
                     obstacles_at=lambda k: {"box": (0.25, box_y + 0.015 * k, math.pi / 2)})
    return sc, plan


def test_head_on_push_of_a_free_box_is_accepted():
    sc, plan = head_on_case()
    report = v.validate_plan(plan, sc)
    assert report.ok, report.summary()
    # the model's own prediction: both bodies advance 15 mm, without rotation
    bodies = model.bodies_from_scene(sc)
    st = plan.steps[0]
    pred = model.predict_step(bodies, [st.pose, st.obstacles["box"]], model.StepInput(BACK, 0.0, 0.3, 0.0, 0.0),
                              MU, MU, TAU)
    assert pred.pairs == [(0, 1)] and len(pred.contacts) == 3  # rod + two edge-edge end points
    assert pred.poses[0] == pytest.approx([0.25, 0.065, math.pi / 2], abs=1e-9)
    assert pred.poses[1] == pytest.approx([0.25, 0.05 + A + 0.015, math.pi / 2], abs=1e-9)
    # a plan that leaves the box behind is rejected (the target would pass through it)
    still = make_plan(sc, [(0.3, 0.0, 0.0)] * 8)
    assert {"target_mismatch", "overlap"} <= v.validate_plan(still, sc).kinds


def test_box_against_a_fixed_wall_jams():
    sc = scene_from_dict(scene_dict([("wall", (0.3, 0.03), (0.25, 0.05 + A / 2 + 0.015, 0.0), False)]), name="j")
    bodies = model.bodies_from_scene(sc)
    pred = model.predict_step(bodies, [sc.target.pose, sc.obstacles[0].pose], model.StepInput(BACK, 0.0, 0.3, 0, 0),
                              MU, MU, TAU)
    assert pred.jammed


def test_lemke_matches_enumeration_on_random_p_matrix_problems():
    rng = np.random.default_rng(7)
    for n in range(1, 9):
        for _ in range(15):
            G = rng.normal(size=(n, n))
            M = G @ G.T + 0.1 * np.eye(n) + 0.5 * (G - G.T)  # positive definite (not symmetric): unique solution
            q = rng.normal(size=n)
            z = lcp_exact.lemke(M, q)
            ze = lcp_exact.enumerate_bases(M, q)
            assert z is not None and ze is not None
            assert z == pytest.approx(ze, abs=1e-9)
            assert lcp_exact.is_solution(M, q, z)


def test_lemke_on_friction_contact_lcps_matches_enumeration():
    """Rod + one target-box contact at random offsets, forces and angles: every basis solution found by
    brute-force enumeration, and the contact-mode enumeration's, give the same body motion as Lemke's."""
    rng = np.random.default_rng(3)
    sc = scene_from_dict(scene_dict([("box", (0.06, 0.06), (0.25, 0.12, 0.0), True)]), name="f")
    bodies = model.bodies_from_scene(sc)
    checked = 0
    for _ in range(25):
        box = (0.25 + rng.uniform(-0.05, 0.05), 0.05 + A / 2 + 0.03 * 2 ** -0.5 * 1.4 + rng.uniform(-0.003, 0.0),
               rng.uniform(-0.8, 0.8))
        u = model.StepInput(BACK, rng.uniform(-0.05, 0.05), rng.uniform(0.05, 0.3), 0.0, 0.0)
        u = model.StepInput(u.face, u.offset, u.f_n, rng.uniform(-MU, MU) * u.f_n, 0.0)
        poses = [np.array(sc.target.pose), np.array(box)]
        pairs = model.active_pairs(bodies, poses, model.free_motion(bodies[0], poses[0], u, TAU))
        if not pairs:
            continue
        pt, n, t = model.pusher_contact(bodies[0], poses[0], u)
        cts = [model.Contact(0, model.PUSHER, pt, n, t, 0.0, MU)]
        for a, b in pairs:
            for cp in vg.contact_points(bodies[a].polygon(poses[a]), bodies[b].polygon(poses[b])):
                cts.append(model.Contact(b, a, cp.point, cp.normal, np.array([-cp.normal[1], cp.normal[0]]), cp.gap,
                                         MU))
        M, q, P, AJ = model.build_lcp(bodies, poses, cts, model.pusher_velocity(bodies[0], poses[0], u), TAU)
        if len(q) > 12:
            continue
        z = lcp_exact.lemke(M, q)
        sols = lcp_exact.enumerate_bases(M, q, all_solutions=True)
        assert z is not None and lcp_exact.is_solution(M, q, z) and sols
        for ze in [*sols, lcp_exact.enumerate_contact_modes(M, q)]:
            for b in AJ:
                assert AJ[b] @ P @ ze == pytest.approx(AJ[b] @ P @ z, abs=1e-7)
        checked += 1
    assert checked >= 10


def test_pusher_only_lcp_reproduces_the_input():
    """With only the rod contact, the LCP gives back the commanded force (sticking and sliding)."""
    sc = load_scene("paper_scene4")
    bodies = model.bodies_from_scene(sc)
    pose = np.array(sc.target.pose)
    for u in [model.StepInput(2, 0.01, 0.2, 0.03, 0.0), model.StepInput(2, -0.02, 0.25, 0.075, 0.12),
              model.StepInput(1, 0.0, 0.3, -0.09, -0.15)]:
        pt, n, t = model.pusher_contact(bodies[0], pose, u)
        M, q, P, _ = model.build_lcp(bodies[:1], [pose], [model.Contact(0, model.PUSHER, pt, n, t, 0.0, MU)],
                                     model.pusher_velocity(bodies[0], pose, u), TAU)
        z = lcp_exact.solve_lcp(M, q)
        assert (z[0], z[1] - z[2]) == pytest.approx((u.f_n, u.f_t), abs=1e-9)


def test_geometry_against_hand_values():
    sq = np.array([[0.5, -0.5], [0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5]])
    assert vg.polygon_distance(sq, sq + [2.0, 0.0]) == pytest.approx(1.0)
    assert vg.polygon_distance(sq, sq + [2.0, 2.0]) == pytest.approx(math.sqrt(2.0))
    assert vg.polygon_distance(sq, sq + [0.9, 0.3]) == pytest.approx(-0.1)
    assert vg.disc_polygon_distance([0.6, 0.0], 0.0075, sq) == pytest.approx(0.0925)
    assert vg.disc_polygon_distance([0.0, 0.1], 0.0075, sq) == pytest.approx(-0.4075)
    cps = vg.contact_points(sq, sq + [1.001, 0.3])
    assert [tuple(c.point) for c in cps] == [pytest.approx((0.501, -0.2)), pytest.approx((0.501, 0.5))]
    assert all(c.normal == pytest.approx([1.0, 0.0]) and c.gap == pytest.approx(0.001) for c in cps)
    # paper_scene4's target: c from the closed form
    assert model.bodies_from_scene(load_scene("paper_scene4"))[0].c == pytest.approx(c_box(), rel=1e-9)


def test_malformed_and_wrong_scene(scene, good_plan, tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    assert v.validate_file(p, scene).kinds == {"malformed"}
    d = good_plan.to_dict()
    d["scene"] = "paper_scene0"
    assert "wrong_scene" in v.validate_plan(d, scene).kinds
    d = good_plan.to_dict()
    del d["steps"][3]["f_n"]
    assert v.validate_plan(d, scene).kinds == {"malformed"}
    d = good_plan.to_dict()
    d["steps"][2]["pose"][0] = float("nan")
    assert v.validate_plan(d, scene).kinds == {"malformed"}
    assert v.validate_plan({"format": "nope"}, scene).kinds == {"malformed"}
    assert not v.validate_plan([], scene).ok


def test_cli(scene, good_plan, tmp_path, capsys):
    from ca3p_msgs_py.scene_io import save_scene
    sp = save_scene(scene, tmp_path / "vtest.json")
    pp = tmp_path / "plan.json"
    pp.write_text(good_plan.to_json())
    assert v.main([str(pp), "--scene", str(sp)]) == 0
    assert "VALID" in capsys.readouterr().out
    bad = good_plan.to_dict()
    bad["steps"][5]["f_t"] = 0.2
    pp.write_text(json.dumps(bad))
    assert v.main([str(pp), "--scene", str(sp), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is False and out["counts"]["force_outside_cone"] == 1
    assert v.main([str(pp), "--scene", "no_such_scene"]) == 2


def test_free_motion_is_about_the_area_centroid():
    """A triangle whose body frame is off its centroid moves its centroid exactly as the re-centred triangle."""
    tri = np.array([[0.06, -0.02], [0.0, 0.08], [-0.06, -0.02]])  # centroid (0, 0.0133)
    cen = tri.mean(axis=0)
    shifted = model.ModelBody("t", False, tri, cen, 0.03, 1.0)
    centred = model.ModelBody("t", False, tri - cen, np.zeros(2), 0.03, 1.0)
    pose = np.array([0.2, 0.1, 0.7])
    pose_c = np.array([*vg.to_world(cen[None, :], pose)[0], 0.7])
    u = model.StepInput(0, 0.01, 0.25, 0.05, 0.1)
    a = model.free_motion(shifted, pose, u, TAU)[-1]
    b = model.free_motion(centred, pose_c, u, TAU)[-1]
    assert shifted.centroid_world(a) == pytest.approx(b[:2], abs=1e-12) and a[2] == pytest.approx(b[2])
    assert math.hypot(*(b[:2] - pose_c[:2])) > 0.005  # it did move


def test_swept_contact_closes_the_gap_then_pushes():
    """A free box 5 mm ahead: the swept free motion (15 mm) activates the contact; the LCP lets the target
    close the gap (gap / tau = 0.1 m/s of approach) so the box moves 15 - 5 = 10 mm."""
    box_y = 0.05 + A + 0.005
    sc = scene_from_dict(scene_dict([("box", (A, B), (0.25, box_y, math.pi / 2), True)]), name="swept")
    bodies = model.bodies_from_scene(sc)
    hits = {}
    u = model.StepInput(BACK, 0.0, 0.3, 0.0, 0.0)
    poses = [np.array(sc.target.pose), np.array(sc.obstacles[0].pose)]
    assert model.active_pairs(bodies, poses, model.free_motion(bodies[0], poses[0], u, TAU), hits) == [(0, 1)]
    assert hits[1][1] == pytest.approx(0.055, abs=1e-6)  # first touch after 5 mm
    pred = model.predict_step(bodies, poses, u, MU, MU, TAU)
    assert pred.poses[0] == pytest.approx([0.25, 0.065, math.pi / 2], abs=1e-9)
    assert pred.poses[1] == pytest.approx([0.25, box_y + 0.010, math.pi / 2], abs=1e-9)
    plan = make_plan(sc, [(0.3, 0.0, 0.0)], obstacles_at=lambda k: {"box": (0.25, box_y + 0.010 * k, math.pi / 2)})
    kinds = v.validate_plan(plan, sc).kinds
    assert kinds == {"goal_not_reached"}  # the goal is elsewhere; the step itself is valid


def test_validator_imports_nothing_of_the_planner():
    """The validator's modules import only the standard library, numpy, its own ``validation`` package and
    the contract modules of ca3p_msgs_py (plan, scene, scene_io, tolerances; tabletop for the rod) - no planner
    code, no shared geometry, not the model."""
    import ast
    import pathlib
    import sys

    root = pathlib.Path(v.__file__).parent
    files = [root / "validator.py", *sorted((root / "validation").glob("*.py"))]
    allowed_msgs = {"ca3p_msgs_py.plan", "ca3p_msgs_py.scene", "ca3p_msgs_py.scene_io", "ca3p_msgs_py.tolerances",
                    "ca3p_msgs_py.tabletop"}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
                if node.level:  # relative: only inside validation (validator.py may import .validation)
                    inside = f.parent.name == "validation" or (node.module or "").startswith("validation")
                    assert inside, f"{f.name}: relative import of {node.module!r}"
                    continue
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                ok = top in sys.stdlib_module_names or top == "numpy" or name in allowed_msgs
                assert ok, f"{f.name} imports {name}"


def test_the_exact_solver_enumerates_contact_modes_where_lemke_ends_on_a_ray():
    """Recorded (14 Dec 2026, paper_scene1, CA3P seed 2, step 55): the validator's LCP of a step with 7 contacts,
    the rod and six body contacts in a chain of pushed boxes. Lemke ends on a secondary ray (it is not complete for
    these matrices), and with 5 contacts the enumeration limit the validator called the step a jam. The contact
    modes give a solution with bounded forces: the bodies do not jam."""
    data = json.loads((Path(__file__).parent / "data" / "lcp_lemke_ray_7_contacts.json").read_text())
    M, q = np.array(data["M"]), np.array(data["q"])
    assert M.shape == (28, 28) and lcp_exact.lemke(M, q) is None
    z = lcp_exact.solve_lcp(M, q)
    assert z is not None and lcp_exact.is_solution(M, q, z)
    assert np.abs(z).max() < 1.0  # normalised forces, m/s: nothing ill-conditioned


@pytest.mark.parametrize("depth, fixed, accepted", [
    (0.2e-3, False, True),  # two movable boxes 0.2 mm into each other: within 0.3 mm
    (0.5e-3, False, False),
    (0.05e-3, True, True),  # a movable box 0.05 mm into a fixed one: within 0.1 mm
    (0.2e-3, True, False),
])
def test_overlap_tolerance_depends_on_whether_a_body_is_fixed(depth, fixed, accepted):
    """Two boxes beside the target's path, ``depth`` m into each other all along: movable-movable pairs may
    overlap 0.3 mm, anything into a fixed obstacle 0.1 mm (ca3p_msgs_py.tolerances)."""
    pair = [("lower", (0.06, 0.06), (0.42, 0.30, 0.0), not fixed),
            ("upper", (0.06, 0.06), (0.42, 0.36, 0.0), True)]
    # the overlap comes from a measured scene state: a scene file may not hold a body inside a fixed one
    scene = scene_from_dict(scene_dict(pair), name="vtest").with_poses({"upper": (0.42, 0.36 - depth, 0.0)})
    report = v.validate_plan(make_plan(scene, STRAIGHT), scene)
    assert report.ok == accepted, report.summary()
    if not accepted:
        assert report.kinds == {"overlap"}
        assert f"'lower' and 'upper' overlap by {depth * 1000:.2f} mm" in report.violations[0].message


def test_an_obstacle_pushed_past_the_table_edge_is_off_table():
    """The head-on push carries the box to y = 0.53 (its far face): on the shipped table (to y = 0.80) the plan is
    valid; on a table that ends at y = 0.45 it is ``off_table`` from the step where the box passes the edge."""
    import dataclasses

    from ca3p_msgs_py.tabletop import load_tabletop

    sc, plan = head_on_case(25)
    assert v.validate_plan(plan, sc).ok
    short = dataclasses.replace(load_tabletop(), table_y=(-0.35, 0.45))
    report = v.validate_plan(plan, sc, tabletop=short)
    assert report.kinds == {"off_table"}, report.summary()
    (bad,) = report.violations  # once per obstacle
    assert bad.step == 20  # the box's far face reaches 0.155 + 20 x 0.015 = 0.455 m
    assert bad.message == ("movable obstacle 'box' is pushed past the table's y max edge (y = 0.45 m): its footprint "
                           "reaches y = 0.4550 m")


def test_an_obstacle_pushed_out_of_a_workspace_that_keeps_obstacles_inside():
    d = scene_dict([("box", (A, B), (0.25, 0.05 + A, math.pi / 2), True)], goal=(0.25, 0.05 + 25 * 0.015, math.pi / 2))
    d["workspace"]["keep_obstacles_inside"] = True
    sc = scene_from_dict(d, name="headon")
    _, plan = head_on_case(25)
    report = v.validate_plan(plan, sc)
    assert report.kinds == {"workspace"}, report.summary()
    (bad,) = report.violations
    assert bad.step == 24 and "'box'" in bad.message and "workspace's y max edge (y = 0.5 m)" in bad.message
