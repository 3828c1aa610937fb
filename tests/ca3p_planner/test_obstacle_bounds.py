"""No step pushes a movable obstacle's footprint past the table's edge, nor, where the scene keeps obstacles
inside, past the workspace's: the step kernel against its numpy reference, the problem's bounds, and plans."""

import dataclasses
import math
import os
import sys

import numpy as np
import pytest
from ca3p_msgs_py.scene_io import load_scene, scene_from_dict, scene_to_dict
from ca3p_msgs_py.tabletop import active_tabletop, load_tabletop
from ca3p_planner.interaction import InteractionModel
from ca3p_planner.planner import plan
from ca3p_planner.problem import PlannerOptions, make_problem
from ca3p_planner.validator import validate_plan

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "reference"))
import interaction as ref_interaction  # noqa: E402  (the numpy reference)

BACK = 2  # the target's body -x face; at theta = pi/2 it pushes the target towards world +y


def head_on_scene(keep: bool = False, box_y: float = 0.111):
    """paper_scene0's target at (0.25, 0.05, pi/2) with one movable 5 cm cube ahead of it, its centre at ``box_y``
    (default: 1 mm ahead of the target's front face, y = 0.085); no other obstacle."""
    d = scene_to_dict(load_scene("paper_scene0"))
    d["obstacles"] = [{"name": "cube", "shape": {"type": "box", "size": [0.05, 0.05]}, "pose": [0.25, box_y, 0.0],
                       "movable": True, "marker_id": 2}]
    d["workspace"]["keep_obstacles_inside"] = keep
    return scene_from_dict(d, name="headon")


def push_until_rejected(model, scene, steps=40):
    """Push the target straight ahead (centred, full force) until a step is rejected; the last outcome."""
    tp, op = np.array(scene.target.pose), model.initial_obstacle_poses()
    for _ in range(steps):
        out = model.step(tp, op, BACK, 0.0, 0.3, 0.0, 0.0)
        if not out.ok:
            return out, op
        tp, op = out.target_pose, out.obstacle_poses
    return out, op


@pytest.mark.parametrize("two_way", [True, False])
def test_a_push_past_the_bounds_is_rejected_by_kernel_and_reference_alike(two_way):
    scene = head_on_scene()
    bounds = (-0.25, 0.80, -0.35, 0.30)  # a table whose far edge is at y = 0.30
    model = InteractionModel(scene, two_way, obstacle_bounds=bounds)
    ref = ref_interaction.InteractionModel(scene, two_way, obstacle_bounds=bounds)
    out, before = push_until_rejected(model, scene)
    assert out.reason == "obstacle_bounds"
    cube = model.scene.obstacles[0].polygon(before[0])
    assert cube[:, 1].max() <= 0.30 + 1e-9 < model.scene.obstacles[0].polygon(out.obstacle_poses[0])[:, 1].max()
    want, want_before = push_until_rejected(ref, scene)  # the numpy reference rejects the same step
    assert want.reason == "obstacle_bounds"
    np.testing.assert_allclose(want_before, before, rtol=0, atol=1e-10)
    np.testing.assert_allclose(out.obstacle_poses, want.obstacle_poses, rtol=0, atol=1e-10)
    np.testing.assert_allclose(out.target_pose, want.target_pose, rtol=0, atol=1e-10)
    # the default bounds are the active table's: the same pushes pass y = 0.30 freely
    free, _ = push_until_rejected(InteractionModel(scene, two_way), scene, steps=10)
    assert free.ok


def test_the_problem_carries_the_active_tables_bounds():
    scene = head_on_scene()
    tt = active_tabletop()
    assert make_problem(scene).obstacle_bounds == (*tt.table_x, *tt.table_y)
    assert make_problem(head_on_scene(keep=True)).obstacle_bounds == (0.0, 0.5, 0.0, 0.5)
    short = dataclasses.replace(load_tabletop(), table_y=(-0.35, 0.45))
    assert make_problem(scene, tabletop=short).obstacle_bounds == (*tt.table_x, -0.35, 0.45)


def _max_obstacle_y(the_plan) -> float:
    scene = head_on_scene()
    cube = scene.obstacles[0]
    return max(float(cube.polygon(st.obstacles["cube"])[:, 1].max()) for st in the_plan.steps)


@pytest.fixture(scope="module")
def plans():
    """The cube right in front of the goal (0.25, 0.45): the short way pushes it ahead, over the far edge y = 0.5."""
    options = PlannerOptions(seed=0, max_nodes=1500, time_limit=120)
    out = {}
    for keep in (False, True):
        scene = head_on_scene(keep, box_y=0.30)
        out[keep] = scene, plan(scene, "ca3p", options)
    return out


def test_without_keep_obstacles_inside_the_plan_pushes_the_cube_off_the_workspace(plans):
    scene, result = plans[False]
    assert result.ok, result.code
    assert _max_obstacle_y(result.plan) > 0.5 + 1e-3  # the test below bites: the short way leaves the workspace
    assert validate_plan(result.plan, scene).ok


def test_with_keep_obstacles_inside_the_plan_keeps_the_cube_in_the_workspace(plans):
    scene, result = plans[True]
    assert result.ok, result.code
    for st in result.plan.steps:
        poly = scene.obstacles[0].polygon(st.obstacles["cube"])
        assert np.all(scene.in_workspace(poly)), st.obstacles["cube"]
    assert result.stats["rejections"].get("obstacle_bounds", 0) > 0
    report = validate_plan(result.plan, scene)
    assert report.ok, report.summary()
    # the other plan, checked against this scene, breaks the rule, naming the cube and the edge
    other = validate_plan(plans[False][1].plan, scene)
    assert "workspace" in other.kinds
    assert any("'cube'" in w.message and "y max edge" in w.message for w in other.violations), other.summary()
    assert math.isfinite(result.stats["path_length_m"])
