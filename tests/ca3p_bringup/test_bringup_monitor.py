"""RunMonitor (pure): end conditions, errors, obstacles moved, progress line and summary on synthetic runs."""

import json
import math

import pytest
from ca3p_bringup import run_monitor as rm
from ca3p_msgs_py.scene_io import load_scene

SCENE = load_scene("ur5_tabletop")  # goal (0.25, 0.44, 0.0), execution tolerance 0.01 m / 0.1 rad
GOAL = SCENE.goal.pose


def _approach(mon: rm.RunMonitor, speed=0.02, start_dist=0.1, dt=0.05, t_end=10.0, theta=0.0):
    """The target moves along -y towards the goal at ``speed`` m/s and stops on it; returns the outcome."""
    t = 0.0
    while t <= t_end + 1e-9:
        d = max(0.0, start_dist - speed * t)
        mon.on_poses(t, {"target": (GOAL[0], GOAL[1] - d, theta)})
        out = mon.update(t)
        if out is not None:
            return out
        t = round(t + dt, 10)
    return None


def test_success_after_settle_time():
    mon = rm.RunMonitor(SCENE, time_limit_s=60.0, settle_s=0.5)
    mon.start(0.0)
    out = _approach(mon)
    # enters the 1 cm circle at (0.1 - 0.01) / 0.02 = 4.5 s, must stay 0.5 s: success at 5.0 s
    assert out.success and out.reason == "goal_reached" and out.exit_code == rm.EXIT_SUCCESS
    assert out.t == pytest.approx(5.0, abs=1e-9)
    dp, da = mon.errors()
    assert dp == pytest.approx(0.0, abs=1e-12) and da == 0.0
    s = mon.summary(seed=3)
    assert s["time_to_goal_s"] == pytest.approx(5.0) and s["success"] and s["seed"] == 3


def test_angle_outside_tolerance_is_not_success_and_wraps():
    mon = rm.RunMonitor(SCENE, time_limit_s=3.0, settle_s=0.2)
    mon.start(0.0)
    out = _approach(mon, start_dist=0.0, theta=0.15)  # on position, 0.15 rad > 0.1 rad off
    assert not out.success and out.reason == "time_limit" and out.t == pytest.approx(3.0)
    assert mon.errors()[1] == pytest.approx(0.15)
    mon2 = rm.RunMonitor(SCENE, time_limit_s=3.0, settle_s=0.2)
    mon2.start(0.0)
    out2 = _approach(mon2, start_dist=0.0, theta=2 * math.pi - 0.05)  # wraps to -0.05 rad: inside
    assert out2.success and mon2.errors()[1] == pytest.approx(0.05)


def test_leaving_the_goal_resets_the_settle_timer():
    mon = rm.RunMonitor(SCENE, time_limit_s=60.0, settle_s=0.5)
    mon.start(0.0)
    inside, outside = (GOAL[0], GOAL[1] - 0.005, 0.0), (GOAL[0], GOAL[1] - 0.02, 0.0)
    for t, pose in ((0.0, inside), (0.4, inside), (0.45, outside), (0.5, inside), (0.9, inside)):
        mon.on_poses(t, {"target": pose})
        assert mon.update(t) is None
    mon.on_poses(1.0, {"target": inside})
    assert mon.update(1.0).success  # 0.5 s inside since t = 0.5


def test_controller_failure_ends_the_run():
    mon = rm.RunMonitor(SCENE, time_limit_s=60.0)
    mon.start(1.0)
    mon.on_poses(1.0, {"target": SCENE.target.pose})
    mon.on_controller(2.0, {"phase": "push", "result": "", "replans": 1, "face_switches": 0,
                            "tracking_error_m": 0.004})
    assert mon.update(2.0) is None
    assert "phase=push" in mon.progress_line() and "replans=1" in mon.progress_line()
    mon.on_controller(3.0, {"phase": "failed", "result": "replan_limit", "replans": 3})
    out = mon.update(3.0)
    assert (out.success, out.reason, out.exit_code) == (False, "controller: replan_limit", rm.EXIT_FAILED)
    assert mon.summary()["replans"] == 3 and mon.summary()["controller_result"] == "replan_limit"


def test_controller_success_on_goal_is_immediate_and_off_goal_fails():
    mon = rm.RunMonitor(SCENE, time_limit_s=60.0, settle_s=0.5)
    mon.start(0.0)
    mon.on_poses(0.0, {"target": (GOAL[0] + 0.006, GOAL[1], 0.05)})
    mon.on_controller(0.0, {"phase": "done", "result": "success"})
    assert mon.update(0.0).success  # no settle wait when the controller says success
    off = rm.RunMonitor(SCENE, time_limit_s=60.0, settle_s=0.5)
    off.start(0.0)
    off.on_poses(0.0, {"target": (GOAL[0] + 0.03, GOAL[1], 0.0)})
    off.on_controller(1.0, {"phase": "done", "result": "success"})
    assert off.update(1.2) is None
    out = off.update(1.5)
    assert out.reason == "controller_success_off_goal" and not out.success and "0.0300 m" in out.message


def test_a_target_inside_the_tolerance_while_the_controller_still_executes_is_not_yet_success():
    """The controller is mid-plan: the target may pass through the goal and be carried out again."""
    mon = rm.RunMonitor(SCENE, time_limit_s=60.0, settle_s=0.5)
    mon.start(0.0)
    inside = (GOAL[0], GOAL[1] - 0.004, 0.0)
    for k in range(40):  # 4 s inside, far longer than settle_s, with the controller pushing
        t = 0.1 * k
        mon.on_poses(t, {"target": inside})
        mon.on_controller(t, {"phase": "push", "result": "", "replans": 0})
        assert mon.update(t) is None
    mon.on_controller(4.0, {"phase": "retreat", "result": ""})
    assert mon.update(4.0) is None
    mon.on_controller(4.5, {"phase": "done", "result": "success"})
    out = mon.update(4.5)
    assert out.success and out.reason == "goal_reached" and out.t == pytest.approx(4.5)
    assert mon.summary()["time_to_goal_s"] == pytest.approx(4.5)


def test_time_limit_counts_from_the_goal():
    mon = rm.RunMonitor(SCENE, time_limit_s=10.0)
    assert mon.update(100.0) is None  # no goal sent yet: never ends by itself
    mon.start(100.0)
    assert mon.update(109.99) is None
    out = mon.update(110.0)
    assert out.reason == "time_limit" and out.exit_code == rm.EXIT_FAILED
    assert "(sim time)" in out.message and "no pose of the target received" in out.message
    assert mon.update(200.0) is out  # the first ending is kept
    assert mon.end(True, "x", 0, "later") is out


def test_obstacles_moved_threshold_and_summary_json():
    mon = rm.RunMonitor(SCENE, time_limit_s=5.0)
    mon.start(0.0)
    first = SCENE.poses()
    mon.on_poses(0.0, first)
    moved = dict(first)
    cyl, cube = first["cylinder"], first["cube"]
    moved["cylinder"] = (cyl[0] + 0.012, cyl[1] + 0.009, cyl[2])  # 1.5 cm
    moved["cube"] = (cube[0] + 0.003, cube[1] - 0.004, cube[2] + 0.5)  # 0.5 cm, turned: not "moved"
    mon.on_poses(1.0, moved)
    assert mon.obstacles_moved() == ["cylinder"]
    mon.end(False, "interrupted", rm.EXIT_INTERRUPTED, "interrupted", 1.0)
    s = mon.summary(wall_time_s=2.5)
    assert s["obstacles_moved"] == 1 and s["obstacles_moved_names"] == ["cylinder"]
    assert s["exit_code"] == 130 and s["time_to_goal_s"] is None and s["sim_time_s"] == pytest.approx(1.0)
    assert s["final_position_error_m"] == pytest.approx(math.hypot(first["target"][0] - GOAL[0],
                                                                   first["target"][1] - GOAL[1]))
    json.dumps(s, allow_nan=False)


def test_plans_and_progress_before_any_pose():
    mon = rm.RunMonitor(SCENE, time_limit_s=5.0)
    assert all(math.isnan(v) for v in mon.errors())
    assert "dist=  ?" in mon.progress_line(0.0) and "phase=?" in mon.progress_line(0.0)
    mon.on_plan(0.1, 7, [(0.27, 0.08, 1.57), (0.26, 0.2, 1.0)])
    mon.on_plan(0.2, 7, [(0.27, 0.08, 1.57)])  # same plan id again (latched re-delivery): kept once
    mon.on_plan(0.3, 8, [])  # a failed plan: empty
    assert [p.plan_id for p in mon.plans] == [7] and "plans=1" in mon.progress_line()


@pytest.mark.parametrize("limit", [0.0, -1.0, math.nan, math.inf])
def test_bad_time_limit(limit):
    with pytest.raises(ValueError, match="time_limit_s"):
        rm.RunMonitor(SCENE, time_limit_s=limit)
