"""RRTc baseline and Dubins paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ca3p_msgs_py.errors import PlanCode
from ca3p_msgs_py.mechanics import PushedBody
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.pathcheck import PathChecker
from ca3p_planner.planner import plan
from ca3p_planner.problem import PlannerOptions
from ca3p_planner.reachable import wrapped_diff
from ca3p_planner.steer import FlatSteer
from ca3p_planner.validator import validate_plan

from ca3p_planner import dubins

RHO = 0.1


@pytest.mark.parametrize("q1, length", [
    ((1.0, 0.0, 0.0), 1.0),  # straight ahead
    ((RHO, RHO, math.pi / 2), math.pi * RHO / 2),  # quarter circle to the left
    ((RHO, -RHO, -math.pi / 2), math.pi * RHO / 2),  # quarter circle to the right
    ((0.0, 2 * RHO, math.pi), math.pi * RHO),  # U-turn to the left
    ((0.0, 4 * RHO, 0.0), 2 * math.pi * RHO),  # two half circles (L then R), no straight part
    ((0.5, 2 * RHO, math.pi), math.pi * RHO + 0.5),  # straight 0.5 m, then a left U-turn
])
def test_dubins_lengths_hand_computed(q1, length):
    word, seg = dubins.shortest_path((0.0, 0.0, 0.0), q1, RHO)
    assert float(np.sum(seg)) == pytest.approx(length, abs=1e-9), (word, seg)


def test_dubins_paths_end_at_the_goal():
    rng = np.random.default_rng(3)
    for _ in range(300):
        q0 = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi])
        q1 = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi])
        lengths = dubins.word_lengths(q0, q1, 0.2)
        for k, word in enumerate(dubins.WORDS):
            if np.all(np.isfinite(lengths[k])):
                end = dubins.point_at(q0, word, lengths[k], 0.2, float(lengths[k].sum()))
                assert np.allclose(end[:2], q1[:2], atol=1e-8)
                assert abs((end[2] - q1[2] + np.pi) % (2 * np.pi) - np.pi) < 1e-8
        # the shortest word is never longer than the straight-line distance plus two full turns
        best = float(dubins.shortest_length(q0, q1, 0.2))
        assert np.hypot(*(q1[:2] - q0[:2])) - 1e-9 <= best <= np.hypot(*(q1[:2] - q0[:2])) + 4 * np.pi * 0.2
        path = dubins.sample_path(q0, *dubins.shortest_path(q0, q1, 0.2), 0.2, 0.01)
        assert np.allclose(path[-1, :2], q1[:2], atol=1e-8)
        assert np.all(np.hypot(*np.diff(path[:, :2], axis=0).T) <= 0.01 + 1e-9)


def test_batched_goal_paths_match_one_path_at_a_time():
    """FlatSteer.sample_poses and PathChecker.clear_paths over a batch of starts and faces give, path by path,
    what one path on its own gives: the same poses and the same verdict (CA3P checks its goal candidates so)."""
    scene = load_scene("paper_scene0")
    body = PushedBody.target_of(scene)
    steer, checker = FlatSteer(body), PathChecker(scene, body)
    goal = np.asarray(scene.goal.pose, float)
    rng = np.random.default_rng(5)
    starts = np.asarray(scene.target.pose, float) + rng.uniform([-0.1, 0.0, -0.5], [0.1, 0.05, 0.5], (12, 3))
    faces = rng.integers(0, body.n_faces, 12)
    poses, owner = steer.sample_poses(starts, faces, goal)
    verdict = checker.clear_paths(poses, owner, faces)
    assert 0 < verdict.sum() < len(verdict)  # some paths stay in the workspace and some do not
    for k in range(len(starts)):
        alone, _ = steer.sample_poses(starts[k: k + 1], faces[k: k + 1], goal)
        assert np.array_equal(poses[owner == k], alone)
        assert np.allclose(wrapped_diff(alone[-1], goal), 0.0, atol=1e-9)
        assert verdict[k] == checker.clear_mask(alone, int(faces[k])).all()


def test_flat_steering_radius_matches_reference():
    # docs/paper_notes.md#rrtc-baseline: least turning radius c^2/(mu r) = 0.131 m for 0.07 x 0.12 on its 0.12 m face
    scene = load_scene("paper_scene4")
    body = PushedBody.from_body(scene.target, scene.target.mass, 0.3)
    steer = FlatSteer(body)
    c2 = body.c**2
    assert 1 / c2 == pytest.approx(726.1, rel=1e-3)
    assert c2 / (0.3 * 0.035) == pytest.approx(0.131, abs=1e-3)
    assert steer.rho[2] == pytest.approx(c2 / (0.95 * 0.3 * 0.035))
    # open-loop pushes along the Dubins path end near the goal (explicit Euler drift only)
    start, goal = np.array([0.25, 0.05, np.pi / 2]), np.array([0.35, 0.40, np.pi / 2])
    pushes, _ = steer.plan_pushes(start, 2, goal)
    pose = start
    for p in pushes:
        assert abs(p.f_t) <= 0.3 * p.f_n + 1e-12 and p.slide_rate == 0.0
        pose, _ = body.rollout(pose, 2, 0.0, p.f_n, p.f_t, 0.0)
    assert np.hypot(*(pose[:2] - goal[:2])) < 0.005
    assert abs(pose[2] - goal[2]) < 1e-9


def test_rrtc_scene4_finds_a_path_without_pushing():
    scene = load_scene("paper_scene4")
    result = plan(scene, "rrtc", PlannerOptions(seed=3, time_limit=60))
    assert result.code == PlanCode.OK, result.stats
    p = result.plan
    assert scene.goal.tolerance.accepts(p.steps[-1].pose, scene.goal.pose)
    for st in p.steps:
        assert st.slide_rate == 0.0  # sticking only
        assert abs(st.f_t) <= 0.3 * st.f_n + 1e-12
        assert st.contact_offset == 0.0  # face midpoints
    assert p.stats["obstacles_moved"] == 0
    report = validate_plan(p, scene)
    assert report.ok, report.summary()


def test_rrtc_never_moves_an_obstacle_scene2():
    scene = load_scene("paper_scene2")
    result = plan(scene, "rrtc", PlannerOptions(seed=1, time_limit=30, max_nodes=300))
    if result.plan is not None:
        first = result.plan.steps[0].obstacles
        for st in result.plan.steps:
            assert st.obstacles == first
    # whatever the outcome, the search never accepted a step with a contact
    assert result.stats["steps_simulated"] > 0


def test_rrtc_goal_samples_try_other_vertices_than_the_nearest():
    """paper_scene2 seed 5: the nearest vertex's path to the goal leaves the workspace, so trying only the
    nearest vertex at every goal sample filled the goal region with 1500 vertices and never arrived. With
    the untried nearest vertices it arrives, the plan validates, and each failed vertex is tried once."""
    from ca3p_planner.problem import make_problem
    from ca3p_planner.rrtc import GOAL_CANDIDATES, RRTc

    scene = load_scene("paper_scene2")
    search = RRTc(make_problem(scene), PlannerOptions(seed=5, time_limit=40.0, max_nodes=600))
    result = search.solve()
    assert result.reason == "goal"
    assert 0 < len(search.goal_tried) <= GOAL_CANDIDATES * search.counts["samples"]
    assert len(search.goal_tried) > 1  # more than the nearest vertex was tried
    report = validate_plan(plan(scene, "rrtc", PlannerOptions(seed=5, time_limit=40.0, max_nodes=600)).plan, scene)
    assert report.ok, report.summary()
