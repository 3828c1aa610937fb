"""``ca3p_msgs_py.codecs.nav2``: ComputePathToPose goals in, results out, and the PlanCode -> Nav2 error code
table, which docs/contract.md states (pure: no ROS graph)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from ca3p_msgs_py.codecs.nav2 import compute_path_result, nav2_error_code, parse_compute_path_goal
from ca3p_msgs_py.codecs.plan_request import default_start_hint, make_plan_request
from ca3p_msgs_py.codecs.pose import pose_stamped
from ca3p_msgs_py.errors import PlanCode, PlanningError
from geometry_msgs.msg import PoseStamped
from nav2_msgs.action import ComputePathToPose
from nav_msgs.msg import Path as PathMsg

R = ComputePathToPose.Result
DOC = (Path(__file__).resolve().parents[2] / "docs" / "contract.md").read_text()


def _goal(goal=(0.25, 0.45, math.pi / 2), start=None, planner_id=""):
    g = ComputePathToPose.Goal(goal=pose_stamped(goal, 0), planner_id=planner_id, use_start=start is not None)
    if start is not None:
        g.start = pose_stamped(start, 0)
    return g


def test_a_goal_decodes_to_planar_poses_and_the_planner():
    out = parse_compute_path_goal(_goal())
    assert out.start is None and out.planner is None and out.goal == pytest.approx((0.25, 0.45, math.pi / 2))
    out = parse_compute_path_goal(_goal(start=(0.2, 0.05, 0.5), planner_id=" rrtc "))
    assert out.start == pytest.approx((0.2, 0.05, 0.5)) and out.planner == "rrtc"
    unused = _goal()
    unused.start.pose.position.x = float("nan")  # ignored: use_start is false
    assert parse_compute_path_goal(unused).start is None


@pytest.mark.parametrize("edit, code, field", [
    (lambda g: setattr(g.goal.header, "frame_id", "map"), PlanCode.INVALID_FRAME, "goal.header.frame_id"),
    (lambda g: setattr(g.goal.pose.position, "y", float("inf")), PlanCode.INVALID_GOAL, "goal.pose.position.y"),
    (lambda g: setattr(g.start.pose.orientation, "w", 0.0), PlanCode.INVALID_START, "start.pose.orientation"),
])
def test_a_bad_goal_names_its_field(edit, code, field):
    g = _goal(start=(0.2, 0.05, 0.0))
    edit(g)
    with pytest.raises(PlanningError) as exc:
        parse_compute_path_goal(g)
    assert exc.value.code is code and field in exc.value.message


def test_error_codes_tell_occupied_from_outside_and_name_the_rest_in_the_message():
    assert nav2_error_code(PlanCode.OK) == R.NONE
    assert nav2_error_code(PlanCode.INVALID_START, "start at [..] overlaps the fixed obstacle 'hexagon'") \
        == R.START_OCCUPIED
    assert nav2_error_code(PlanCode.INVALID_START, "start at [..] puts the footprint outside the workspace x") \
        == R.START_OUTSIDE_MAP
    assert nav2_error_code(PlanCode.INVALID_START, "start [nan, 0, 0] contains NaN or infinity") == R.UNKNOWN
    assert nav2_error_code(PlanCode.INVALID_GOAL, "goal at [..] overlaps the fixed obstacle 'hexagon'") \
        == R.GOAL_OCCUPIED
    assert nav2_error_code(PlanCode.INVALID_GOAL, "goal at [..] puts the footprint outside the workspace") \
        == R.GOAL_OUTSIDE_MAP
    expected = {PlanCode.INVALID_FRAME: R.TF_ERROR, PlanCode.INVALID_PLANNER: R.INVALID_PLANNER,
                PlanCode.TIMEOUT: R.TIMEOUT, PlanCode.NO_PATH: R.NO_VALID_PATH}
    for code in PlanCode:
        if code not in (PlanCode.OK, PlanCode.INVALID_START, PlanCode.INVALID_GOAL):
            assert nav2_error_code(code, "x") == expected.get(code, R.UNKNOWN), code


def test_the_contract_states_the_table_the_code_uses():
    constants = {v: k for k, v in vars(R).items() if k.isupper() and isinstance(v, int)}
    rows = dict(re.findall(r"^  \| (`[a-z_`, ]+`) \| `([A-Z_]+)` \(\d+\)", DOC, re.M))
    documented = {c.strip("` "): name for cell, name in rows.items() for c in cell.split(",")}
    assert set(documented) == {c.value for c in PlanCode}
    for code in PlanCode:
        if code not in (PlanCode.INVALID_START, PlanCode.INVALID_GOAL):
            assert documented[code.value] == constants[nav2_error_code(code, "")], code
    assert documented["invalid_start"] == "START_OCCUPIED" and documented["invalid_goal"] == "GOAL_OCCUPIED"


def test_results_carry_the_path_time_and_the_code_in_the_message():
    path = PathMsg()
    path.header.frame_id = "world"
    path.poses = [pose_stamped((0.25, 0.05, 1.57), 0)]
    ok = compute_path_result(PlanCode.OK, "plan with 1 steps", path, 1.25)
    assert (ok.error_code, ok.error_msg, len(ok.path.poses)) == (R.NONE, "", 1)
    assert (ok.planning_time.sec, ok.planning_time.nanosec) == (1, 250_000_000)
    busy = compute_path_result(PlanCode.STALE_SCENE, "the target's last measurement is 2.00 s old", None, 0.0)
    assert busy.error_code == R.UNKNOWN and busy.error_msg == "stale_scene: the target's last measurement is 2.00 s old"
    assert busy.path.poses == [] and busy.path.header.frame_id == "world"


def test_the_default_start_hint_only_for_a_refused_default_start():
    default = PoseStamped()
    assert "all-zero quaternion" in default_start_hint(PlanCode.INVALID_START, default)
    assert default_start_hint(PlanCode.INVALID_GOAL, default) == ""
    assert default_start_hint(PlanCode.INVALID_START, make_plan_request((0.25, 0.45, 1.57)).start) == ""  # w = 0
    assert default_start_hint(PlanCode.INVALID_START, pose_stamped((0.6, 0.05, 0.0), 0)) == ""
