"""Every codec: encode → real CDR serialization → decode equals the original."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from ca3p_msgs_py.codecs import diagnostics as diag
from ca3p_msgs_py.codecs.plan_markers import plan_markers
from ca3p_msgs_py.codecs.plan_msgs import (
    control_columns,
    path_to_poses,
    plan_to_path,
    plan_to_trajectory,
    trajectory_to_plan,
)
from ca3p_msgs_py.codecs.pose import (
    current_pose_request,
    planar_from_pose_stamped,
    pose_stamped,
    yaw_from_quaternion,
    yaw_quaternion,
)
from ca3p_msgs_py.codecs.time import duration_to_s, ns_to_time, s_to_duration, time_to_ns
from ca3p_msgs_py.errors import CodecError, PlanCode
from ca3p_msgs_py.testing import cdr_round_trip
from ca3p_msgs_py.testing import synthetic_plan as make_plan
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from visualization_msgs.msg import Marker

from ca3p_msgs_py import names

# ----------------------------------------------------------------------------- time


@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 1_765_000_123_456_789_012])
def test_time_round_trip(ns):
    t = cdr_round_trip(ns_to_time(ns))
    assert isinstance(t, Time) and time_to_ns(t) == ns
    assert 0 <= t.nanosec < 1_000_000_000


def test_negative_time_is_refused():
    with pytest.raises(ValueError, match="negative"):
        ns_to_time(-1)


@pytest.mark.parametrize("s", [0.0, 0.05, 2.35, 17.123456789])
def test_duration_round_trip(s):
    d = cdr_round_trip(s_to_duration(s))
    assert isinstance(d, Duration) and duration_to_s(d) == pytest.approx(s, abs=1e-9)

# ----------------------------------------------------------------------------- goal / pose


@pytest.mark.parametrize("pose", [(0.25, 0.45, math.pi / 2), (0.1, -0.2, -3.0), (0.0, 0.0, 0.0), (0.3, 0.1, 3.1)])
def test_goal_pose_round_trip(pose):
    msg = cdr_round_trip(pose_stamped(pose, stamp_ns=12_000_000_001))
    assert msg.header.frame_id == names.WORLD_FRAME and time_to_ns(msg.header.stamp) == 12_000_000_001
    q = msg.pose.orientation
    assert math.hypot(math.hypot(q.x, q.y), math.hypot(q.z, q.w)) == pytest.approx(1.0)
    out = planar_from_pose_stamped(msg)
    assert out[:2] == pytest.approx(pose[:2], abs=1e-15)
    assert out[2] == pytest.approx(pose[2], abs=1e-12)


def test_yaw_of_a_rotated_quaternion_is_its_heading():
    # a quaternion of yaw 0.7 then a 0.3 rad roll: the heading of body x stays 0.7
    q = yaw_quaternion(0.7)
    w, z = q.w, q.z
    c, s = math.cos(0.15), math.sin(0.15)  # roll about body x
    q.w, q.x, q.y, q.z = w * c, w * s, z * s, z * c
    assert yaw_from_quaternion(q) == pytest.approx(0.7, abs=1e-12)


def _quaternion_pose(q) -> PoseStamped:
    msg = pose_stamped((0.2, 0.3, 0.0))
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    return msg


@pytest.mark.parametrize("q", [(0, 0, 0.5, 0.5), (0, 0, 5, 5), (0, 0, 1e-3, 1e-3), (0, 0, 1e150, 1e150),
                               (0, 0, -3, -3)])
def test_a_non_unit_quaternion_is_normalised_before_its_yaw_is_read(q):
    """Seen: (0, 0, 0.5, 0.5) read as 45 deg, (0, 0, 5, 5) as 134 deg; every one of these is 90 deg."""
    msg = cdr_round_trip(_quaternion_pose(q))
    assert yaw_from_quaternion(msg.pose.orientation) == pytest.approx(math.pi / 2, abs=1e-12)
    assert planar_from_pose_stamped(msg) == pytest.approx((0.2, 0.3, math.pi / 2), abs=1e-12)


def test_a_rolled_non_unit_quaternion_keeps_its_heading():
    q = yaw_quaternion(-2.2)
    w, z = q.w, q.z
    c, s = math.cos(0.2), math.sin(0.2)
    q.w, q.x, q.y, q.z = (7.0 * v for v in (w * c, w * s, z * s, z * c))  # a pitch of 0.4 rad, norm 7
    assert yaw_from_quaternion(q) == pytest.approx(-2.2, abs=1e-12)


@pytest.mark.parametrize("q,field,words", [
    ((0, 0, 0, 0), "goal.pose.orientation", "zero quaternion"),
    ((0, 0, 1e-9, 0), "goal.pose.orientation", "zero quaternion"),
    ((1e300, 1e300, 1e300, 1e300), "goal.pose.orientation", "norm"),
    ((0, 0, 1e200, 0), "goal.pose.orientation", "norm"),
    ((0, 0, math.nan, 1), "goal.pose.orientation.z", "finite"),
    ((0, 0, 1, -math.inf), "goal.pose.orientation.w", "finite"),
])
def test_zero_non_finite_and_overflowing_quaternions_are_refused_naming_the_field(q, field, words):
    with pytest.raises(CodecError) as err:
        planar_from_pose_stamped(cdr_round_trip(_quaternion_pose(q)), field="goal")
    assert err.value.field == field and words in str(err.value)
    with pytest.raises(CodecError) as err:
        yaw_from_quaternion(_quaternion_pose(q).pose.orientation, field="q")
    assert err.value.field.startswith("q")


def test_only_the_plan_start_reads_a_zero_quaternion_as_the_current_pose():
    msg = cdr_round_trip(current_pose_request())
    assert planar_from_pose_stamped(msg, zero_is_current=True) is None
    with pytest.raises(CodecError, match="zero quaternion"):
        planar_from_pose_stamped(msg)
    with pytest.raises(CodecError, match="norm"):  # an overflowing one is not "zero" either
        planar_from_pose_stamped(_quaternion_pose((1e300,) * 4), zero_is_current=True)


def test_nan_and_wrong_frame_are_reported_with_the_field():
    msg = pose_stamped((0.2, 0.2, 0.0))
    msg.pose.position.y = math.nan
    with pytest.raises(CodecError) as err:
        planar_from_pose_stamped(cdr_round_trip(msg), field="goal")
    assert err.value.field == "goal.pose.position.y"
    msg = pose_stamped((0.2, 0.2, 0.0), frame_id="map")
    with pytest.raises(CodecError) as err:
        planar_from_pose_stamped(msg)
    assert err.value.field == "pose.header.frame_id" and "map" in str(err.value)
    assert planar_from_pose_stamped(msg, expected_frame=None) == pytest.approx((0.2, 0.2, 0.0))

# ----------------------------------------------------------------------------- plan


def test_path_round_trip(scene):
    plan = make_plan(scene)
    msg = cdr_round_trip(plan_to_path(plan))
    assert msg.header.frame_id == "world" and time_to_ns(msg.header.stamp) == plan.plan_id
    assert len(msg.poses) == len(plan.steps)
    assert time_to_ns(msg.poses[3].header.stamp) == plan.plan_id + 150_000_000
    plan_id, poses = path_to_poses(msg)
    assert plan_id == plan.plan_id
    for (t, pose), step in zip(poses, plan.steps, strict=True):
        assert t == pytest.approx(step.t, abs=1e-9)
        assert pose[:2] == pytest.approx(step.pose[:2], abs=1e-15)
        assert math.remainder(pose[2] - step.pose[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_control_sequence_round_trip_is_the_plan(scene):
    plan = make_plan(scene)
    msg = cdr_round_trip(plan_to_trajectory(plan, scene))
    assert time_to_ns(msg.header.stamp) == plan.plan_id and msg.header.frame_id == "world"
    movable = [b.name for b in scene.movable_obstacles]
    obstacle_labels = [f"{n}/{c}" for n in movable for c in ("x", "y", "theta")]
    assert list(msg.joint_names) == list(names.CONTROL_COLUMNS) + obstacle_labels
    assert len(msg.points) == len(plan.steps)
    assert duration_to_s(msg.points[5].time_from_start) == pytest.approx(0.25, abs=1e-9)
    back = trajectory_to_plan(msg, scene=plan.scene, planner=plan.planner)
    assert back.plan_id == plan.plan_id and back.step_time == pytest.approx(plan.step_time, abs=1e-9)
    assert back.face_switches == plan.face_switches == 1
    for a, b in zip(back.steps, plan.steps, strict=True):
        da, db = a.to_dict(), b.to_dict()
        assert da.pop("t") == pytest.approx(db.pop("t"), abs=1e-9)
        assert da == db  # every other field is exact (float64 on the wire)


def test_control_sequence_without_movable_obstacles():
    from ca3p_msgs_py.scene_io import load_scene

    scene = load_scene("paper_scene4")
    plan = make_plan(scene, n=3)
    msg = cdr_round_trip(plan_to_trajectory(plan, scene))
    assert list(msg.joint_names) == list(names.CONTROL_COLUMNS)
    assert trajectory_to_plan(msg, scene="paper_scene4").steps[2].to_dict()["pose"] == list(plan.steps[2].pose)


def test_control_sequence_errors_name_the_field(scene):
    plan = make_plan(scene, n=4)
    msg = plan_to_trajectory(plan, scene)
    bad = cdr_round_trip(msg)
    bad.joint_names[1] = "why"
    with pytest.raises(CodecError, match="must start with") as err:
        trajectory_to_plan(bad)
    assert err.value.field == "joint_names"
    bad = cdr_round_trip(msg)
    bad.points[2].positions = list(bad.points[2].positions)[:-1]
    with pytest.raises(CodecError) as err:
        trajectory_to_plan(bad)
    assert err.value.field == "points[2].positions"
    bad = cdr_round_trip(msg)
    row = list(bad.points[1].positions)
    row[8] = math.nan
    bad.points[1].positions = row
    with pytest.raises(CodecError, match="f_t must be finite") as err:
        trajectory_to_plan(bad)
    assert err.value.field == "points[1].positions[8]"
    if scene.movable_obstacles:
        plan.steps[2].obstacles.pop(scene.movable_obstacles[0].name)
        with pytest.raises(CodecError) as err:
            plan_to_trajectory(plan, scene)
        assert err.value.field == "steps[2].obstacles"


def test_control_columns_label_obstacles():
    assert control_columns(["box_1"])[-3:] == ["box_1/x", "box_1/y", "box_1/theta"]

# ----------------------------------------------------------------------------- diagnostics


def test_generic_status_round_trip_types_values():
    values = {"rtf": 14.25, "frames": 3, "ok": True, "late": False, "mode": "sim", "none": None,
              "pose": [0.1, 0.2, 0.3], "tiny": 1e-300, "nan": math.nan, "np": np.float32(0.5), "code": PlanCode.BUSY}
    msg = cdr_round_trip(diag.diagnostic_array([diag.make_status("ca3p_sim: physics", diag.WARN, "slow", values)], 5))
    st = diag.find_status(msg, "ca3p_sim: physics")
    assert st is not None and diag.status_level(st) == diag.WARN and st.message == "slow"
    back = diag.values_from_status(st)
    assert math.isnan(back.pop("nan")) and back.pop("code") == "busy" and back.pop("np") == 0.5
    values.pop("nan"), values.pop("code"), values.pop("np")
    assert back == values and type(back["frames"]) is int and back["tiny"] == 1e-300
    assert diag.find_status(msg, "nobody") is None


def test_planner_status_success_and_failure():
    stats = {"planning_time_s": 1.234, "nodes": 5210, "path_length_m": 0.4567, "face_switches": 2,
             "obstacles_moved": 1}
    ok = cdr_round_trip(diag.planner_status(PlanCode.OK, "plan found", request_id=7, goal=(0.25, 0.45, 1.5708),
                                            stamp_ns=42, plan_id=99, stats=stats, scene_source="scene/state"))
    st = ok.status[0]
    assert st.name == diag.PLANNER_STATUS_NAME and diag.status_level(st) == DiagnosticStatus.OK[0]
    v = diag.values_from_status(st)
    assert list(v) == list(diag.PLANNER_KEYS)
    assert v == {"code": "ok", "request_id": 7, "goal_x": 0.25, "goal_y": 0.45, "goal_theta": 1.5708, "plan_id": 99,
                 **stats, "scene_source": "scene/state"}
    assert PlanCode(v["code"]) is PlanCode.OK
    fail = cdr_round_trip(diag.planner_status(PlanCode.INVALID_GOAL, "goal overlaps fixed obstacle 'hexagon'",
                                              request_id=8, goal=None, stamp_ns=43))
    st = fail.status[0]
    v = diag.values_from_status(st)
    assert diag.status_level(st) == diag.ERROR and v["code"] == "invalid_goal" and v["request_id"] == 8
    assert math.isnan(v["goal_x"]) and v["plan_id"] == 0 and "hexagon" in st.message


def test_bad_level_is_refused():
    with pytest.raises(ValueError, match="level"):
        diag.make_status("x", 7, "")

# ----------------------------------------------------------------------------- plan markers


def test_plan_markers_draw_the_plan(scene):
    plan = make_plan(scene, n=12)
    msg = cdr_round_trip(plan_markers(plan, scene, footprint_every=5))
    assert msg.markers[0].action == Marker.DELETEALL
    by_ns = {(m.ns, m.id): m for m in msg.markers[1:]}
    assert all(m.header.frame_id == "world" and time_to_ns(m.header.stamp) == plan.plan_id for m in msg.markers)
    path = by_ns[("plan/path", 0)]
    assert path.type == Marker.LINE_STRIP
    assert [(p.x, p.y) for p in path.points] == [s.pose[:2] for s in plan.steps]
    feet = by_ns[("plan/footprints", 0)]
    nv = len(scene.target.shape.vertices)
    assert len(feet.points) == 2 * nv * 4  # steps 0, 5, 10 and the last (11)
    first = np.array([[p.x, p.y] for p in feet.points[: 2 * nv : 2]])
    assert first == pytest.approx(scene.target.polygon(plan.steps[0].pose))
    rods = by_ns[("plan/contacts", 0)]
    assert [(p.x, p.y) for p in rods.points] == [s.rod for s in plan.steps]
    assert len(by_ns[("plan/face_switches", 0)].points) == 1
    for j, body in enumerate(scene.movable_obstacles):
        track = by_ns[("plan/obstacles", j)]
        assert (track.points[-1].x, track.points[-1].y) == plan.steps[-1].obstacles[body.name][:2]
        end = np.array([[p.x, p.y] for p in by_ns[("plan/obstacle_end", j)].points[:-1]])
        assert end == pytest.approx(body.polygon(plan.steps[-1].obstacles[body.name]))
    goal = np.array([[p.x, p.y] for p in by_ns[("plan/goal", 0)].points[:-1]])
    assert goal == pytest.approx(scene.target.polygon(scene.goal.pose))


def test_goal_topic_type_is_pose_stamped():
    assert isinstance(pose_stamped((0, 0, 0)), PoseStamped)

# ----------------------------------------------------------------------------- /plan request, pusher command


def test_plan_request_round_trip_and_current_pose_start():
    from ca3p_msgs_py.codecs.plan_request import PlanRequest, make_plan_request, parse_plan_request

    req = cdr_round_trip(make_plan_request(goal=(0.25, 0.45, 1.5), tolerance=0.004))
    r = parse_plan_request(req)
    assert r.start is None and r.goal == pytest.approx((0.25, 0.45, 1.5)) and r.tolerance == pytest.approx(0.004)
    req = cdr_round_trip(make_plan_request(goal=(0.25, 0.45, 1.5), start=(0.2, 0.1, -0.5)))
    assert parse_plan_request(req) == PlanRequest(pytest.approx((0.2, 0.1, -0.5)), pytest.approx((0.25, 0.45, 1.5)))
    req.goal.pose.orientation.z, req.goal.pose.orientation.w = 5.0, 5.0  # not normalised by the sender
    assert parse_plan_request(cdr_round_trip(req)).goal == pytest.approx((0.25, 0.45, math.pi / 2))


@pytest.mark.parametrize("breakage,code,field", [
    (lambda r: setattr(r.goal.header, "frame_id", "map"), PlanCode.INVALID_FRAME, "goal.header.frame_id"),
    (lambda r: setattr(r.start.header, "frame_id", "odom"), PlanCode.INVALID_FRAME, "start.header.frame_id"),
    (lambda r: setattr(r.start.pose.position, "x", math.nan), PlanCode.INVALID_START, "start.pose.position.x"),
    (lambda r: setattr(r.goal.pose.orientation, "z", math.inf), PlanCode.INVALID_GOAL, "goal.pose.orientation.z"),
    (lambda r: setattr(r.goal.pose, "orientation", type(r.goal.pose.orientation)(w=0.0)), PlanCode.INVALID_GOAL,
     "goal.pose.orientation"),
    (lambda r: setattr(r, "tolerance", -1.0), PlanCode.INVALID_GOAL, "tolerance"),
    (lambda r: setattr(r.goal.pose, "orientation", type(r.goal.pose.orientation)(x=1e300, y=1e300, z=1e300, w=1e300)),
     PlanCode.INVALID_GOAL, "goal.pose.orientation"),
    (lambda r: setattr(r.start.pose, "orientation", type(r.start.pose.orientation)(x=1e300, y=1e300, z=1e300,
                                                                                   w=1e300)),
     PlanCode.INVALID_START, "start.pose.orientation"),
])
def test_invalid_plan_requests_get_their_code(breakage, code, field):
    from ca3p_msgs_py.codecs.plan_request import make_plan_request, parse_plan_request
    from ca3p_msgs_py.errors import PlanningError

    req = make_plan_request(goal=(0.25, 0.45, 1.5), start=(0.2, 0.1, 0.0))
    breakage(req)
    with pytest.raises(PlanningError) as err:
        parse_plan_request(cdr_round_trip(req))
    assert err.value.code is code and field in err.value.message


def test_pusher_command_round_trip():
    from ca3p_msgs_py.codecs.plan_request import twist_command, velocity_from_twist

    v, stamp = velocity_from_twist(cdr_round_trip(twist_command((0.05, -0.01), stamp_ns=77)))
    assert v == (0.05, -0.01, 0.0) and stamp == 77
    msg = twist_command((0.0, 0.0, 0.02), 1)
    msg.twist.linear.y = math.nan
    with pytest.raises(CodecError) as err:
        velocity_from_twist(msg)
    assert err.value.field == "twist.linear.y"
    with pytest.raises(ValueError, match="finite"):
        twist_command((math.nan, 0.0), 1)
