"""The object interaction model (docs/step_model.md steps 1-4) on small hand-made scenes."""

import math

import numpy as np
import pytest
from ca3p_msgs_py.mechanics import ROD_RADIUS, PushedBody
from ca3p_msgs_py.scene import FIXED, MOVABLE, TARGET, Body, Friction, Goal, Scene, Shape, Tolerance
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.interaction import InteractionModel
from ca3p_planner.pathcheck import PathChecker

from ca3p_planner import contact_lcp

BACK = 2  # the target's -x face: pushes along +body x (= +world x at theta = 0)
PUSH = (BACK, 0.0, 0.2, 0.0, 0.0)  # centred push, 10 mm per step


def make_scene(obstacles, target_pose=(0.25, 0.1, 0.0), mu=0.3):
    """Target 0.07 x 0.12 (1 kg) and boxes given as (size, pose[, kind[, mass]]) in a 0.5 m workspace."""
    target = Body("target", TARGET, Shape.box(0.07, 0.12), target_pose, 1, 0.05, 1.0)
    obs = []
    for i, o in enumerate(obstacles):
        kind = o[2] if len(o) > 2 else MOVABLE
        mass = o[3] if len(o) > 3 else 1.0
        obs.append(Body(f"box_{i}", kind, Shape.box(*o[0]), o[1], i + 2, 0.05, mass))
    tol = Tolerance(0.005, 0.05)
    return Scene("t", (0.0, 0.5), (0.0, 0.5), Friction(mu, mu, mu), 0.05, target,
                 Goal((0.25, 0.45, 0.0), tol, tol), tuple(obs))


def ahead(gap, dy=0.0, size=(0.07, 0.12), kind=MOVABLE, mass=1.0, theta=0.0):
    """A box whose -x face lies ``gap`` (m) in front of the target's +x face."""
    return (size, (0.25 + 0.035 + size[0] / 2 + gap, 0.1 + dy, theta), kind, mass)


def run(model, n, args=PUSH, tp=None, op=None):
    tp = np.array(model.scene.target.pose) if tp is None else tp
    op = model.initial_obstacle_poses() if op is None else op
    outs = []
    for _ in range(n):
        out = model.step(tp, op, *args)
        outs.append(out)
        if not out.ok:
            break
        tp, op = out.target_pose, out.obstacle_poses
    return outs


def test_no_contact_equals_free_rollout_exactly():
    model = InteractionModel(load_scene("paper_scene0"))
    tp = np.array(model.scene.target.pose)
    args = (BACK, 0.02, 0.15, 0.03, 0.05)
    out = model.step(tp, model.initial_obstacle_poses(), *args)
    pose, s = model.target.rollout(tp, *args)
    assert out.ok and out.reason is None
    assert np.array_equal(out.target_pose, pose) and out.contact_offset == s
    assert np.array_equal(out.obstacle_poses, model.initial_obstacle_poses())
    assert not out.moved.any() and out.n_contacts == 0 and not out.target_contacted
    assert model.obstacle_names == ["box_1", "box_2", "box_3"]


def test_head_on_push_moves_equal_box_along():
    model = InteractionModel(make_scene([ahead(0.0)]))
    outs = run(model, 4)
    assert all(o.ok for o in outs)
    d_target = outs[-1].target_pose - model.scene.target.pose
    d_box = outs[-1].obstacle_poses[0] - model.initial_obstacle_poses()[0]
    assert d_target == pytest.approx([0.04, 0.0, 0.0], abs=1e-9)  # the pusher drives 0.2 m/s x 0.2 s
    assert d_box == pytest.approx(d_target, abs=1e-9)
    assert all(o.n_contacts == 2 and o.target_contacted and o.moved[0] for o in outs)  # edge-edge: 2 points
    # the rod now pushes both bodies: twice the force of the free push, none sideways
    assert outs[-1].pusher_force == pytest.approx([0.4, 0.0], abs=1e-9)


def test_swept_contact_closes_the_gap_first():
    # 5 mm gap, 10 mm step: the box moves the other 5 mm
    out = run(InteractionModel(make_scene([ahead(0.005)])), 1)[0]
    assert out.ok and out.target_pose[0] == pytest.approx(0.26)
    assert out.obstacle_poses[0, 0] - (0.25 + 0.07 + 0.005) == pytest.approx(0.005, abs=1e-9)


def test_push_into_fixed_box_is_rejected():
    out = run(InteractionModel(make_scene([ahead(0.001, kind=FIXED)])), 1)[0]
    assert not out.ok and out.reason == "fixed_contact"
    assert not out.moved.any()


def test_sliding_along_a_fixed_wall_is_allowed():
    # a fixed wall touching the target's -y side, parallel to the push: touching is not overlap
    wall = ((0.3, 0.02), (0.3, 0.1 - 0.06 - 0.01, 0.0), FIXED)
    outs = run(InteractionModel(make_scene([wall])), 3)
    assert all(o.ok for o in outs)
    assert outs[-1].target_pose == pytest.approx([0.28, 0.1, 0.0], abs=1e-9)


def test_chain_pushed_box_pushes_a_second_box():
    # the second box 1.5 mm behind the first: in contact by the start gap (< 2 mm)
    scene = make_scene([ahead(0.0), ((0.07, 0.12), (0.25 + 0.14 + 0.0015, 0.1, 0.0))])
    outs = run(InteractionModel(scene), 3)
    assert all(o.ok for o in outs)
    start = InteractionModel(scene).initial_obstacle_poses()
    moved = outs[-1].obstacle_poses - start
    assert moved[0, 0] == pytest.approx(0.03, abs=1e-9)
    assert moved[1, 0] == pytest.approx(0.03 - 0.0015, abs=1e-9)  # after the gap closed
    assert moved[:, 1:] == pytest.approx(np.zeros((2, 2)), abs=1e-12)
    assert all(o.n_contacts == 4 for o in outs) and outs[0].moved.all()


def test_a_pushed_box_that_runs_into_one_beyond_the_start_gap_is_an_overlap():
    # 3 mm between the boxes, 10 mm per step: obstacle pairs are active by their start gap (< 2 mm) only, as in the
    # spec and the validator, so the first box runs into the second and the step is rejected
    scene = make_scene([ahead(0.0), ((0.07, 0.12), (0.25 + 0.14 + 0.003, 0.1, 0.0))])
    out = InteractionModel(scene).step(scene.target.pose, InteractionModel(scene).initial_obstacle_poses(), *PUSH)
    assert not out.ok and out.reason == "overlap"


def test_one_way_keeps_target_on_free_path():
    scene = make_scene([ahead(0.0, dy=0.04, mass=3.0)])  # heavy, off-centre: two-way would turn the target
    one_way = InteractionModel(scene, two_way=False)
    tp = np.array(scene.target.pose)
    out = one_way.step(tp, one_way.initial_obstacle_poses(), *PUSH)
    free, _ = one_way.target.rollout(tp, *PUSH)
    assert out.ok and np.array_equal(out.target_pose, free)
    assert out.target_contacted and out.moved[0]
    assert out.obstacle_poses[0, 0] - one_way.initial_obstacle_poses()[0, 0] == pytest.approx(0.01, abs=2e-3)
    two_way = InteractionModel(scene).step(tp, one_way.initial_obstacle_poses(), *PUSH)
    assert two_way.ok and two_way.target_pose[2] > 1e-3  # the off-centre resistance turns it counter-clockwise


def test_one_way_pushes_overlapping_obstacle_out():
    # the obstacle is pushed along a free path it cannot follow in one explicit step: no overlap remains
    scene = make_scene([ahead(0.0, dy=0.1, theta=0.6)])
    model = InteractionModel(scene, two_way=False)
    for out in run(model, 6):
        assert out.ok, out.reason
        assert model.target_pose_valid(out.target_pose, out.obstacle_poses) is None


def test_lcp_residual_of_the_problems_the_model_builds():
    scenes = [make_scene([ahead(0.0)]), make_scene([ahead(0.001, dy=0.07, theta=0.3)]),
              make_scene([ahead(0.0, size=(0.05, 0.05), theta=math.pi / 4, dy=0.02)]),
              make_scene([ahead(0.0), ((0.07, 0.12), (0.25 + 0.14, 0.15, 0.2))])]
    seen = 0
    for scene in scenes:
        for two_way in (True, False):
            model = InteractionModel(scene, two_way)
            for args in (PUSH, (BACK, 0.03, 0.2, 0.06, 0.0), (BACK, -0.02, 0.25, -0.075, -0.1)):
                for out in run(model, 3, args):
                    if out.lcp_method is None:
                        continue
                    seen += 1
                    assert out.lcp_residual < 1e-8
                    assert all(abs(np.linalg.norm(c.normal) - 1.0) < 1e-12 for c in out.contacts)
    assert seen >= 20


def test_face_to_face_push_does_not_spin_the_box():
    # centred edge-edge push: two contact points, no rotation of either body
    out = run(InteractionModel(make_scene([ahead(0.0)])), 1)[0]
    assert out.n_contacts == 2
    assert abs(out.obstacle_poses[0, 2]) < 1e-12 and abs(out.target_pose[2]) < 1e-12
    pts = np.array([c.point for c in out.contacts if c.a == contact_lcp.TARGET])
    assert sorted(pts[:, 1]) == pytest.approx([0.04, 0.16])  # the ends of the shared 12 cm face


def test_rod_overlapping_movable_obstacle_is_rejected():
    # a box under the target's back-left corner, clear of the target by 3 mm, but the rod at s = 0.055
    # (contact at world y = 0.045) reaches down to y = 0.0375 < the box top at 0.039
    box = ((0.04, 0.05), (0.212 - 0.02, 0.039 - 0.025, 0.0))
    model = InteractionModel(make_scene([box]))
    tp, op = np.array(model.scene.target.pose), model.initial_obstacle_poses()
    assert not model.rod_fits(tp, op, BACK, 0.055)
    assert model.rod_fits(tp, op, BACK, 0.0)
    out = model.step(tp, op, BACK, 0.055, 0.0, 0.0, 0.0)
    assert not out.ok and out.reason == "rod_collision"
    rod = model.target.rod_position(tp, BACK, 0.055)
    assert rod == pytest.approx([0.215 - ROD_RADIUS, 0.045])


def test_leaving_the_workspace_is_rejected():
    model = InteractionModel(make_scene([], target_pose=(0.46, 0.1, 0.0)))
    outs = run(model, 3)
    assert outs[-1].reason == "workspace" and len(outs) == 1  # the front passes x = 0.5 at once


def test_predicates():
    model = InteractionModel(make_scene([ahead(0.0015), ahead(0.0, kind=FIXED, dy=0.3)]))
    tp, op = np.array(model.scene.target.pose), model.initial_obstacle_poses()
    assert model.target_touches_obstacle(tp, op)
    assert not model.target_touches_obstacle(tp - [0.01, 0, 0], op)
    assert model.target_pose_valid(tp, op) is None
    assert model.target_pose_valid(tp + [0.01, 0, 0], op) == "overlap"
    assert model.target_pose_valid(tp + [0.01, 0.3, 0.0], op) == "fixed_contact"
    assert model.target_pose_valid([0.02, 0.1, 0.0], op) == "workspace"
    with pytest.raises(ValueError, match="target_pose"):
        model.step([0.1, np.nan, 0.0], op, *PUSH)
    with pytest.raises(ValueError, match="obstacle_poses"):
        model.step(tp, op[:1], *PUSH)
    with pytest.raises(ValueError, match="face"):
        model.step(tp, op, 7, 0.0, 0.1, 0.0, 0.0)


def test_touching_is_decided_by_the_exact_distance_where_the_sat_bound_is_below_the_gap():
    """Corner to corner on the diagonal, both axis gaps below the 2 mm touch gap (the SAT bound): 1.5 mm on each
    axis puts the corners 2.1 mm apart (not touching), 1.3 mm puts them 1.8 mm apart (touching)."""
    for axis_gap, touching in ((0.0015, False), (0.0013, True)):
        box = ((0.06, 0.06), (0.285 + 0.03 + axis_gap, 0.16 + 0.03 + axis_gap, 0.0))
        model = InteractionModel(make_scene([box]))
        tp, op = np.array(model.scene.target.pose), model.initial_obstacle_poses()
        assert model.target_touches_obstacle(tp, op) is touching, axis_gap


def _sweep(obstacles, moves):
    """PathChecker.sweep_ok of a 10 mm centred push on a scene of boxes; ``moves`` (M, 3) the obstacles' motion."""
    scene = make_scene(obstacles)
    checker = PathChecker(scene, PushedBody.target_of(scene))
    op = np.array([o.pose for o in scene.obstacles], float)
    tp = np.array(scene.target.pose)
    return checker.sweep_ok(tp, tp + [0.01, 0.0, 0.0], op, op + np.asarray(moves, float), BACK, 0.0, 0.0)


def test_the_swept_check_tests_the_obstacle_pairs_a_step_moves():
    """Two boxes that overlap by 5 mm far from the target stay as they were: the step is fine. Moving one of them
    keeps the overlap above 1 mm: rejected. A box carried through a fixed wall between the step's ends is rejected
    although both ends are clear and the wall is out of the target's reach."""
    pair = [((0.06, 0.06), (0.10, 0.40, 0.0)), ((0.06, 0.06), (0.155, 0.40, 0.0))]
    assert _sweep(pair, np.zeros((2, 3)))
    assert not _sweep(pair, [[0.001, 0.0, 0.0], [0.0, 0.0, 0.0]])
    wall = [((0.04, 0.04), (0.08, 0.40, 0.0)), ((0.004, 0.1), (0.13, 0.40, 0.0), FIXED)]
    assert _sweep(wall, [[0.02, 0.0, 0.0], [0.0, 0.0, 0.0]])  # the box ends 8 mm short of the wall
    assert not _sweep(wall, [[0.10, 0.0, 0.0], [0.0, 0.0, 0.0]])  # ends beyond it: through it on the way


def test_a_face_switch_needs_room_for_the_rod_to_come_down_short_of_the_face():
    """The rod disc behind the back face (centred) reaches x = 0.200; a box ending 3 mm further back leaves it
    room at the contact, but not 5 mm further out, where the rod comes down before it closes in."""
    box = ((0.04, 0.04), (0.197 - 0.02, 0.1, 0.0))
    model = InteractionModel(make_scene([box]))
    tp, op = np.array(model.scene.target.pose), model.initial_obstacle_poses()
    assert model.rod_fits(tp, op, BACK, 0.0)
    assert model.rod_fits(tp, op, BACK, 0.0, approach=0.002)
    assert not model.rod_fits(tp, op, BACK, 0.0, approach=0.005)
    # all faces in one batch: only the back face is short of room; a face index out of range is named
    faces = list(range(model.target.n_faces))
    fits = model.rods_fit(tp, op, faces, 0.0, approach=0.005)
    assert list(fits) == [model.rod_fits(tp, op, f, 0.0, approach=0.005) for f in faces]
    assert list(fits) == [f != BACK for f in faces]
    with pytest.raises(ValueError, match="faces must be in"):
        model.rods_fit(tp, op, [0, model.target.n_faces], 0.0)
