"""A start a little inside a fixed obstacle is planned from the nearest pose clear of it; a deeper one is refused.

The state is the end of a failed closed-loop run (paper_scene3, seed 20): the target pressed against the fixed
``cube_2``, its perceived footprint a few mm inside it, and every replan refused as ``invalid_start``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from ca3p_msgs_py.errors import PlanCode, PlanningError
from ca3p_msgs_py.geometry import penetration_depth
from ca3p_msgs_py.mechanics import ROD_RADIUS, PushedBody
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.tolerances import FIXED_OVERLAP, START_OVERLAP
from ca3p_planner.ca3p import start_face
from ca3p_planner.collision import disc_polygon_distance, sat_penetration
from ca3p_planner.planner import plan
from ca3p_planner.problem import PlannerOptions, make_problem, resolve_start
from ca3p_planner.service import PlanningService, ServiceSettings
from ca3p_planner.validator import validate_plan

#: ground truth at the end of the failed run (x, y, theta): the target touches cube_2 (20 um apart)
FINAL = {"target": (0.1763, 0.4173, 0.2899), "cube_3": (0.3064, 0.5015, -0.163), "cube_4": (0.4023, 0.1082, -0.4105)}


def _scene_with_target_into_cube_2(depth: float):
    """paper_scene3 at the run's final poses, the target moved ``depth`` m into cube_2 (minimum translation)."""
    scene = load_scene("paper_scene3").with_poses(FINAL)
    block = scene.body("cube_2").polygon()
    gap, out = sat_penetration(block, scene.target.polygon(FINAL["target"]))
    start = tuple(np.asarray(FINAL["target"]) - np.r_[(depth - gap) * out, 0.0])
    assert penetration_depth(scene.target.polygon(start), block) == pytest.approx(depth, abs=1e-6)
    return scene.with_poses({"target": start}), start


def test_a_start_3mm_into_a_fixed_block_is_planned_from_the_touching_pose_and_the_plan_validates():
    scene, start = _scene_with_target_into_cube_2(0.003)
    problem = make_problem(scene)
    assert problem.resolution is not None and problem.resolution.requested == start
    assert problem.resolution.depths == {"cube_2": pytest.approx(0.003, abs=1e-6)}
    assert problem.resolution.shift == pytest.approx(0.003, abs=1e-5)  # the nearest clear pose, not any clear one
    assert problem.start[2] == start[2]  # moved, not turned
    result = plan(scene, "ca3p", PlannerOptions(seed=0, time_limit=30.0))
    assert result.plan is not None, result.stats
    first = result.plan.steps[0]
    assert np.allclose(first.pose, problem.start) and result.stats["start_shift_m"] == pytest.approx(0.003, abs=1e-5)
    for b in scene.fixed_obstacles:  # no penetration beyond the planner's own round-off at any step
        depth = max(penetration_depth(scene.target.polygon(s.pose), b.polygon()) for s in result.plan.steps)
        assert depth <= FIXED_OVERLAP, f"{b.name}: {depth * 1e3:.3f} mm"
    # touching, not moved away: the contact stays in the model
    assert penetration_depth(scene.target.polygon(first.pose), scene.body("cube_2").polygon()) > -1e-5
    report = validate_plan(result.plan, scene)  # the perceived scene, target inside cube_2: start within tolerance
    assert report.ok, report.summary()
    assert not validate_plan(result.plan, scene, start_overlap=0.001).ok  # the validator does check the distance


def test_the_face_against_the_block_is_not_pushed_from():
    """The root's own face (the back face, +x in the body frame) lies against cube_2 here: the rod cannot stand
    there, so the first push is from another face, and the rod never enters the block."""
    scene, _ = _scene_with_target_into_cube_2(0.003)
    result = plan(scene, "ca3p", PlannerOptions(seed=0, time_limit=30.0))
    assert result.plan is not None
    body_face = result.plan.steps[0].face
    assert body_face != start_face(PushedBody.target_of(scene))
    block = scene.body("cube_2").polygon()
    gaps = [float(disc_polygon_distance(np.asarray(s.rod), ROD_RADIUS, block)) for s in result.plan.steps]
    assert min(gaps) > -1e-4


def test_8mm_into_a_fixed_block_is_an_invalid_start_naming_the_block_and_the_tolerance():
    scene, _ = _scene_with_target_into_cube_2(0.008)
    with pytest.raises(PlanningError) as info:
        make_problem(scene)
    assert info.value.code is PlanCode.INVALID_START
    assert "cube_2" in info.value.message and "8.0 mm" in info.value.message
    assert "start_overlap_tolerance" in info.value.message
    result_scene, _ = _scene_with_target_into_cube_2(0.003)  # and 3 mm with the tolerance off is refused too
    with pytest.raises(PlanningError):
        make_problem(result_scene, start_overlap_tolerance=0.0)
    assert START_OVERLAP == 0.005  # the documented default (docs/contract.md)


def _with_block(scene, name: str, xy):
    """``scene`` with one more fixed 6 cm cube (a copy of cube_1) at ``xy``."""
    block = replace(scene.body("cube_1"), name=name, marker_id=8, pose=(float(xy[0]), float(xy[1]), 0.0))
    return replace(scene, obstacles=(*scene.obstacles, block))


def test_a_start_into_two_blocks_at_once_is_pushed_out_of_both_and_a_wedged_one_is_refused():
    """A corner between cube_1 (x 0.05..0.11, y 0.05..0.11) and a block below-right of it; the target (12 cm along
    world x at theta pi/2) 2 mm into each: the resolved pose clears both, 2 mm out along each normal."""
    scene = _with_block(load_scene("paper_scene3"), "cube_5", (0.20, 0.03))  # x 0.17..0.23, y 0.0..0.06
    start = (0.11 + 0.06 - 0.002, 0.06 + 0.035 - 0.002, np.pi / 2)
    pose, depths = resolve_start(scene, start, START_OVERLAP)
    assert depths == {"cube_1": pytest.approx(0.002, abs=1e-6), "cube_5": pytest.approx(0.002, abs=1e-6)}
    assert np.allclose(np.subtract(pose, start), (0.002, 0.002, 0.0), atol=1e-5)
    for b in scene.fixed_obstacles:
        assert penetration_depth(scene.target.polygon(pose), b.polygon()) <= 0.0, b.name
    # two blocks 11.9 cm apart and the target 12 cm long between them: no translation frees it
    wedged = _with_block(load_scene("paper_scene3"), "cube_5", (0.11 + 0.119 + 0.03, 0.08))
    with pytest.raises(PlanningError, match="wedged") as info:
        resolve_start(wedged, (0.11 + 0.06 - 0.0005, 0.08, np.pi / 2), START_OVERLAP)
    assert info.value.code is PlanCode.INVALID_START


def test_the_planning_service_says_in_its_status_that_it_planned_from_the_resolved_start():
    scene, start = _scene_with_target_into_cube_2(0.003)
    service = PlanningService(scene, ServiceSettings(seed=0, time_limit_s=30.0))
    try:
        outcome = service.handle(service.next_request_id(), start, scene.goal.pose, 0.0, now_s=0.0)
        assert outcome.code is PlanCode.OK, outcome.message
        assert "overlapped the fixed obstacle(s) 'cube_2' by 3.0 mm" in outcome.message
        assert "3.0 mm away" in outcome.message
        moved = np.hypot(*np.subtract(outcome.result.plan.steps[0].pose[:2], start[:2]))
        assert moved == pytest.approx(0.003, abs=1e-5)
        service.with_settings(start_overlap_tolerance=0.002)  # the node parameter: 3 mm is now too deep
        refused = service.handle(service.next_request_id(), start, scene.goal.pose, 0.0, now_s=0.0)
        assert refused.code is PlanCode.INVALID_START and "cube_2" in refused.message
    finally:
        service.close()


@pytest.mark.parametrize("depth", [2e-6, 4e-5, 0.9 * FIXED_OVERLAP])
def test_a_start_a_hair_inside_a_fixed_block_is_planned_from(depth):
    """Below FIXED_OVERLAP (the planner's own contact round-off) the start was neither resolved nor accepted: the
    placement check refused it as invalid_start, every replan again (a closed run saw 0.04 mm into a block)."""
    scene, start = _scene_with_target_into_cube_2(depth)
    problem = make_problem(scene)
    assert penetration_depth(scene.target.polygon(problem.start), scene.body("cube_2").polygon()) <= 0.0
    assert problem.resolution is not None and problem.resolution.shift == pytest.approx(depth, abs=1e-5)
    if depth == 4e-5:  # the closed run's depth: a plan, which the validator accepts on the perceived scene
        result = plan(scene, "ca3p", PlannerOptions(seed=0, time_limit=30.0))
        assert result.plan is not None, result.stats
        report = validate_plan(result.plan, scene)
        assert report.ok, report.summary()
