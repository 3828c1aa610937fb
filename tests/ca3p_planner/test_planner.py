"""CA3P / CA3P-s planner: goal reached, physical steps, determinism, bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ca3p_msgs_py.errors import PlanCode, PlanningError
from ca3p_msgs_py.mechanics import F_MAX, SLIDE_RATE_MAX, STEP_TIME, PushedBody
from ca3p_msgs_py.scene import MOVABLE
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.planner import plan
from ca3p_planner.problem import PlannerOptions
from ca3p_planner.validator import validate_plan

EPS = 1e-9


def check_physical(the_plan, scene):
    """Every step: force in the cone and within the limit, sliding only on the cone edge, offset on the face,
    the pose after a step on one face consistent with the contact offset, obstacles recorded by name."""
    body = PushedBody.target_of(scene)
    mu = scene.friction.pusher_slider
    movable = sorted(b.name for b in scene.obstacles if b.kind == MOVABLE)
    steps = the_plan.steps
    for k, st in enumerate(steps):
        assert sorted(st.obstacles) == movable
        assert math.isclose(st.t, k * STEP_TIME, abs_tol=1e-9)
        assert -EPS <= st.f_n <= F_MAX + EPS
        assert abs(st.f_t) <= mu * st.f_n + EPS, f"step {k}: force outside the friction cone"
        assert abs(st.slide_rate) <= SLIDE_RATE_MAX + EPS
        if st.slide_rate != 0.0:
            assert math.isclose(st.f_t, mu * st.f_n * math.copysign(1.0, st.slide_rate), abs_tol=1e-9), \
                f"step {k}: sliding with the force off the cone edge"
        assert abs(st.contact_offset) <= body.offset_limit(st.face) + EPS
        rod = body.rod_position(np.array(st.pose), st.face, st.contact_offset)
        assert np.allclose(rod, st.rod, atol=1e-9)
        if k > 0:
            prev = steps[k - 1]
            assert st.face_switch == (st.face != prev.face)
            if not st.face_switch:  # the contact moves only by the commanded sliding
                assert math.isclose(st.contact_offset, prev.contact_offset + prev.slide_rate * STEP_TIME,
                                    abs_tol=1e-7)
            else:
                assert st.contact_offset == 0.0
    last = steps[-1]
    assert last.f_n == last.f_t == last.slide_rate == 0.0


@pytest.fixture(scope="module")
def scene4_plan():
    scene = load_scene("paper_scene4")
    return scene, plan(scene, "ca3p", PlannerOptions(seed=0, max_nodes=1500, time_limit=60))


def test_ca3p_scene4_reaches_goal_with_physical_steps(scene4_plan):
    scene, result = scene4_plan
    assert result.code == PlanCode.OK and result.plan is not None
    p = result.plan
    assert scene.goal.tolerance.accepts(p.steps[-1].pose, scene.goal.pose)
    assert p.steps[0].pose == pytest.approx(scene.target.pose)
    check_physical(p, scene)
    # straight segments between steps: one step moves the slider at most F_MAX * tau (plus rotation slack)
    d = [math.hypot(b.pose[0] - a.pose[0], b.pose[1] - a.pose[1]) for a, b in zip(p.steps, p.steps[1:])]
    assert max(d) <= F_MAX * STEP_TIME * 1.2
    assert p.stats["path_length_m"] == pytest.approx(sum(d))
    assert p.stats["path_length_m"] >= 0.39  # at least the straight start-goal distance (0.40 m) less tolerance
    assert p.stats["obstacles_moved"] == 0  # scene 4 has only fixed obstacles
    report = validate_plan(p, scene)
    assert report.ok, report.summary()


def test_same_seed_same_plan(scene4_plan):
    scene, first = scene4_plan
    second = plan(scene, "ca3p", PlannerOptions(seed=0, max_nodes=1500, time_limit=60))
    assert second.plan is not None
    a = [s.to_dict() for s in first.plan.steps]
    b = [s.to_dict() for s in second.plan.steps]
    assert a == b
    assert first.stats["nodes"] == second.stats["nodes"]


def test_ca3p_scene0_pushes_obstacles_away():
    scene = load_scene("paper_scene0")
    result = plan(scene, "ca3p", PlannerOptions(seed=2, time_limit=60))
    assert result.plan is not None, result.stats
    p = result.plan
    assert scene.goal.tolerance.accepts(p.steps[-1].pose, scene.goal.pose)
    check_physical(p, scene)
    # the three boxes block every way: the plan must move at least one of them
    assert p.stats["obstacles_moved"] >= 1
    assert p.stats["max_obstacle_displacement_m"] > 0.01
    report = validate_plan(p, scene)
    assert report.ok, report.summary()


def test_a_start_touching_a_fixed_obstacle_may_begin_on_any_face_where_the_rod_fits():
    """A replan state recorded in the closed loop (paper_scene4: the target pushed against the trapezoid): no face
    switch is allowed while the target touches an obstacle, but the first face is not a switch. With only the
    default start face at the root (its pushes all blocked) every search timed out with one node."""
    from ca3p_planner.ca3p import CA3P
    from ca3p_planner.problem import make_problem
    start = (0.20655, 0.09800, 0.96734)
    scene = load_scene("paper_scene4")
    search = CA3P(make_problem(scene, start=start), PlannerOptions(seed=0))
    assert search.tree.touching[0] and search.tree.face_ok[0].sum() >= 2
    result = plan(scene, "ca3p", PlannerOptions(seed=0, time_limit=30), start=start)
    assert result.plan is not None, result.stats
    assert result.plan.steps[0].face != search.start_face  # the start face's pushes are all blocked
    report = validate_plan(result.plan, scene.with_poses({scene.target.name: start}))
    assert report.ok, report.summary()


def test_node_cap_and_time_limit_codes():
    scene = load_scene("paper_scene4")
    r = plan(scene, "ca3p", PlannerOptions(seed=1, max_nodes=3))
    assert r.plan is None and r.code == PlanCode.NO_PATH and r.stats["nodes"] <= 3
    r = plan(scene, "ca3p-s", PlannerOptions(seed=1, time_limit=0.0))
    assert r.plan is None and r.code == PlanCode.TIMEOUT


@pytest.mark.parametrize("start, goal, code, words", [
    ((0.25, float("nan"), 1.57), None, PlanCode.INVALID_START, "NaN"),
    ((0.6, 0.05, 1.57), None, PlanCode.INVALID_START, "outside the workspace"),
    (None, (0.25, 0.49, 1.57), PlanCode.INVALID_GOAL, "outside the workspace"),
    (None, (0.28, 0.18, 0.0), PlanCode.INVALID_GOAL, "trapezoid"),
    ((0.08, 0.34, 0.0), None, PlanCode.INVALID_START, "triangle"),
    (None, (0.25, 0.45, float("inf")), PlanCode.INVALID_GOAL, "NaN or infinity"),
])
def test_bad_inputs_give_codes(start, goal, code, words):
    scene = load_scene("paper_scene4")
    with pytest.raises(PlanningError) as info:
        plan(scene, "ca3p", PlannerOptions(seed=0), start=start, goal=goal)
    assert info.value.code == code
    assert words in info.value.message


def test_start_on_a_movable_obstacle_is_invalid():
    scene = load_scene("paper_scene0")
    box = scene.body("box_2")
    with pytest.raises(PlanningError) as info:
        plan(scene, "ca3p", start=box.pose)
    assert info.value.code == PlanCode.INVALID_START and "box_2" in info.value.message


def test_unknown_planner_and_bad_options():
    scene = load_scene("paper_scene4")
    with pytest.raises(ValueError, match="unknown planner"):
        plan(scene, "rrt*")
    with pytest.raises(ValueError, match="max_nodes"):
        PlannerOptions(max_nodes=0)
    with pytest.raises(ValueError, match="goal_bias"):
        PlannerOptions(goal_bias=1.5)
    with pytest.raises(ValueError, match="switch_penalty"):
        PlannerOptions(switch_penalty=-0.01)
    with pytest.raises(ValueError, match="switch_penalty"):
        PlannerOptions(switch_penalty=float("nan"))


def test_switch_penalty_is_the_searchs_not_a_constant():
    """The penalty reaches the search: with it 0 (the paper's free switches) the same seed and node cap grow a
    different tree than with the default."""
    scene = load_scene("paper_scene3")
    a = plan(scene, "ca3p", PlannerOptions(seed=2, max_nodes=150, time_limit=30.0), keep_tree=True)
    b = plan(scene, "ca3p", PlannerOptions(seed=2, max_nodes=150, time_limit=30.0, switch_penalty=0.0), keep_tree=True)
    n = min(a.tree.n, b.tree.n)
    assert not np.array_equal(a.tree.face[:n], b.tree.face[:n])


def test_sampling_mixes_the_goal_the_goal_neighbourhood_and_the_workspace():
    """Over many draws: the goal itself at the goal bias, NEAR_GOAL_BIAS of the rest around the goal (within
    a few NEAR_GOAL_SIGMA), and the remainder spread over the workspace."""
    from ca3p_planner.problem import make_problem

    from ca3p_planner import ca3p

    search = ca3p.CA3P(make_problem(load_scene("paper_scene1")), PlannerOptions(seed=5))
    draws = [search.sample() for _ in range(4000)]
    goal = np.asarray(search.goal)
    is_goal = np.array([g for _, g in draws])
    q = np.array([s for s, _ in draws])
    at_goal = np.all(q == goal, axis=1)
    assert np.array_equal(is_goal, at_goal)
    near = ~at_goal & np.all(np.abs(q - goal) < 5 * ca3p.NEAR_GOAL_SIGMA, axis=1)
    assert abs(at_goal.mean() - 0.1) < 0.02
    # uniform samples fall near the goal only rarely (a 0.1 x 0.1 m x 1 rad box of 0.5 x 0.5 m x 2 pi)
    expected = 0.9 * (ca3p.NEAR_GOAL_BIAS + (1 - ca3p.NEAR_GOAL_BIAS) * 0.04 * 0.16)
    assert abs(near.mean() - expected) < 0.03
    far = q[~at_goal & ~near]
    assert far[:, 0].min() < 0.05 and far[:, 0].max() > 0.45 and far[:, 1].min() < 0.05


def _repeated_steps(tree) -> int:
    """Nodes that repeat a sibling's step exactly (same parent, face, start offset and input)."""
    n = tree.n
    keys = np.column_stack([tree.parent[1:n], tree.face[1:n], tree.s_start[1:n], tree.inputs[1:n]])
    return n - 1 - len(np.unique(keys, axis=0))


def test_a_step_already_in_the_tree_is_not_added_again():
    """The model is deterministic: a ray whose full step is a node already is closed instead of growing a twin
    (in paper_scene1, nodes pinned against pushed boxes drew the same step back up to 194 times in 1500 nodes)."""
    scene = load_scene("paper_scene1")
    result = plan(scene, "ca3p", PlannerOptions(seed=1, max_nodes=600, time_limit=60.0), keep_tree=True)
    tree = result.tree
    assert result.stats["known_steps"] > 0  # the case arose and was caught
    assert _repeated_steps(tree) == 0
    child = int(np.flatnonzero(tree.parent[: tree.n] == 0)[0])
    assert tree.child_with(0, tree.face[child], tree.s_start[child], tree.inputs[child]) == child
    assert tree.child_with(0, tree.face[child], tree.s_start[child], tree.inputs[child] * 0.5) is None


def _switches_in_contact(the_plan, scene) -> list[int]:
    from ca3p_planner.interaction import InteractionModel

    model = InteractionModel(scene)
    out = []
    for k, st in enumerate(the_plan.steps):
        if st.face_switch:
            op = np.array([st.obstacles.get(b.name, b.pose) for b in scene.obstacles], float)
            if model.target_touches_obstacle(np.array(st.pose), op):
                out.append(k)
    return out


def test_face_switches_while_the_target_touches_an_obstacle_follow_the_option():
    """By default the rod may switch faces while the target touches an obstacle (nothing moves while it is off
    the target); the validator accepts that plan and flags it only under the authors' rule, which
    ``switch_in_contact=False`` applies to the search: a touching node (other than the root) keeps its face."""
    scene = load_scene("paper_scene1")
    result = plan(scene, "ca3p", PlannerOptions(seed=3, time_limit=60.0))
    assert result.plan is not None
    assert _switches_in_contact(result.plan, scene)
    assert validate_plan(result.plan, scene).ok
    strict = validate_plan(result.plan, scene, switch_in_contact=False)
    assert "face_switch_in_contact" in strict.kinds
    authors = plan(scene, "ca3p", PlannerOptions(seed=3, max_nodes=300, time_limit=60.0, switch_in_contact=False),
                   keep_tree=True)
    t = authors.tree
    touching = np.flatnonzero(t.touching[: t.n] & (t.parent[: t.n] >= 0))
    assert len(touching) > 20
    assert np.all(t.face_ok[touching].sum(axis=1) == 1)
    assert np.all(t.face_ok[touching, t.face[touching]])
    if authors.plan is not None:
        assert not _switches_in_contact(authors.plan, scene)
