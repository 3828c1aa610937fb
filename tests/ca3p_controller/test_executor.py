"""Re-timing, estimation and whole-plan execution against the bench plant (not the MPC's own model)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ca3p_controller.bench import Case, box_body, run_case, straight_plan, two_face_plan
from ca3p_controller.estimator import StateEstimator
from ca3p_controller.executor import ExecutorConfig, Failure, Measurement, Phase, PlanExecutor, PlanRejected
from ca3p_controller.mpc import MPCConfig
from ca3p_controller.plant import BenchPlant, PlantConfig
from ca3p_controller.retime import segments_from_plan

BODY, HEIGHT = box_body("paper_scene4")


def _cfg(**kw) -> ExecutorConfig:
    """Executor settings whose MPC never hits a wall-clock limit: results do not depend on the machine's load."""
    return ExecutorConfig(mpc=MPCConfig(time_limit=1.0, tick_budget=10.0), **kw)


def test_retime_scales_inputs_and_time_to_the_push_speed():
    plan = straight_plan(BODY, 0.1)  # f_n = 0.05 m/s per 0.05 s step: rod speed 0.05 m/s
    (seg,) = segments_from_plan(plan, BODY, push_speed=0.025)
    assert seg.duration == pytest.approx(2 * 0.1 / 0.05, rel=1e-9)
    np.testing.assert_allclose(seg.u[:, 0], 0.025)
    v = BODY.pusher_velocity(seg.face, seg.x[:-1, 3], seg.u[:, 0], seg.u[:, 1], seg.u[:, 2])
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 0.025)
    # the path is unchanged: the end is the plan's end, half-way in time is half-way in space
    np.testing.assert_allclose(seg.end[:3], BODY.centroid_pose(plan.steps[-1].pose), atol=1e-12)
    np.testing.assert_allclose(seg.state_at(seg.duration / 2)[0], (seg.start[0] + seg.end[0]) / 2, atol=1e-9)
    two = segments_from_plan(two_face_plan(BODY), BODY)
    assert [s.face for s in two] == [2, 3] and two[1].steps == (40, 80)


def _executor(plan, cfg=None, expected=None):
    return PlanExecutor(BODY, plan, HEIGHT, cfg or _cfg(),
                        expected_plan_id=plan.plan_id if expected is None else expected)


def test_executor_refuses_a_plan_that_is_not_its_own():
    plan = straight_plan(BODY, 0.05)
    p0 = np.array(plan.steps[0].pose)
    rod = np.array([0.0, 0.25, 0.02])
    with pytest.raises(PlanRejected, match="plan_id"):
        _executor(plan, expected=plan.plan_id + 1).start(0.0, p0, rod)
    with pytest.raises(PlanRejected, match="from the current target pose"):
        _executor(plan).start(0.0, p0 + [0.05, 0, 0], rod)
    with pytest.raises(PlanRejected, match="from the current target pose"):
        _executor(plan).start(0.0, p0 + [0, 0, 0.5], rod)
    with pytest.raises(PlanRejected, match="finite"):
        _executor(plan).start(0.0, [np.nan, 0, 0], rod)
    ex = _executor(plan)
    ex.start(0.0, p0 + [0.005, 0, 0.05], rod)  # near enough
    assert ex.tick(0.0, Measurement(rod=rod)).phase is Phase.APPROACH


def test_straight_push_from_a_1cm_offset_converges_in_the_bench_plant():
    case = Case("offset 1cm", straight_plan(BODY, 0.2), (0.0, 0.01, 0.0))
    # the bench measures convergence to the nominal by its clock: strict trajectory tracking (no lag allowed)
    r = run_case(BODY, HEIGHT, case, PlantConfig(mu_scale=0.8, c_scale=1.2, seed=1), _cfg(max_lag=0.0))
    assert r["outcome"] == "done", r
    assert r["converged_s"] is not None and r["converged_s"] < 3.5, r
    assert r["final_position_mm"] < 2.0 and r["final_angle_deg"] < 1.0, r
    assert r["contact_losses"] == 0 and r["fallbacks"] == 0


def test_face_switch_plan_reaches_its_goal_with_lift_and_approach():
    plan = two_face_plan(BODY)
    r = run_case(BODY, HEIGHT, Case("switch", plan), PlantConfig(mu_scale=1.2, c_scale=0.8, seed=2), _cfg())
    assert r["outcome"] == "done" and r["segments"] == 2, r
    assert r["final_position_mm"] < 2.0 and r["final_angle_deg"] < 1.0, r
    assert r["contact_losses"] == 0


def _drive(ex, plant, t_end, on_tick=None):
    t, cmd, heights = 0.0, None, []
    while t < t_end:
        cmd = ex.tick(t, Measurement(rod=plant.rod_position(), frames=plant.frames(),
                                     obstacles=on_tick(t, ex) if on_tick else {}))
        heights.append(plant.rod[2])
        if cmd.phase in (Phase.DONE, Phase.FAILED):
            break
        plant.step(cmd.velocity, ex.cfg.control_period)
        t += ex.cfg.control_period
    return cmd, heights


def _setup(plan, cfg=None):
    p0 = np.array(plan.steps[0].pose)
    rod0 = np.array([*(BODY.rod_position(p0, 2, 0.0) - [0.02, 0.0]), 0.02])
    plant = BenchPlant(BODY, p0, rod0, PlantConfig(seed=3))
    ex = _executor(plan, cfg)
    ex.start(0.0, p0, rod0)
    return ex, plant


def test_contact_loss_is_detected_and_asks_for_a_replan():
    ex, plant = _setup(straight_plan(BODY, 0.2))
    moved = []

    def shove(t, ex):
        if ex.phase is Phase.PUSH and t > 1.0 and not moved:
            plant.x[0] += 0.02  # the target jumps 2 cm ahead: the rod is no longer at the face
            plant.face = None
            moved.append(t)
        return {}
    cmd, _ = _drive(ex, plant, 6.0, shove)
    assert moved
    assert cmd.phase is Phase.FAILED and cmd.failure is Failure.CONTACT_LOST and cmd.replan_needed
    assert np.all(cmd.velocity == 0.0)
    assert cmd.t - moved[0] >= ex.cfg.contact_loss_time - 1e-9


def test_obstacle_far_from_its_prediction_asks_for_a_replan():
    plan = straight_plan(BODY, 0.2)
    for st in plan.steps:
        st.obstacles = {"can": (0.3, 0.1 + 0.1 * st.t, 0.0)}  # predicted to move along +y
    ex, plant = _setup(plan)

    def measured(t, ex):  # the can stays where it started: far off the prediction after ~0.3 s of push
        return {"can": (0.3, 0.1, 0.0)}
    cmd, _ = _drive(ex, plant, 6.0, measured)
    assert cmd.phase is Phase.FAILED and cmd.failure is Failure.OBSTACLE_DEVIATION and cmd.replan_needed
    assert "can" in cmd.message


def test_tracking_error_threshold_fails_explicitly():
    cfg = _cfg(max_position_error=0.002, tracking_grace=0.0)
    ex, plant = _setup(straight_plan(BODY, 0.2), cfg)
    plant_kick = []

    def kick(t, ex):
        if ex.phase is Phase.PUSH and t > 1.0 and not plant_kick:
            plant.x[1] += 0.004  # 4 mm sideways
            plant_kick.append(t)
        return {}
    cmd, _ = _drive(ex, plant, 6.0, kick)
    assert cmd.failure is Failure.TRACKING_ERROR and cmd.replan_needed


def test_estimator_compensates_the_camera_latency():
    """At 0.05 m/s one frame of latency is 1.7 mm; the fused estimate must be well inside that."""
    ex, plant = _setup(straight_plan(BODY, 0.2))
    est_err, raw_err, t = [], [], 0.0
    last_frame = None
    while t < 4.0:
        frames = plant.frames()
        if frames:
            last_frame = frames[-1]
        cmd = ex.tick(t, Measurement(rod=plant.rod_position(), frames=frames))
        if cmd.phase is Phase.PUSH and t > 1.0 and last_frame is not None:
            est = ex.estimator._x_hist[-1][1]
            est_err.append(np.hypot(*(est[:2] - plant.x[:2])))
            raw_err.append(np.hypot(*(last_frame.pose[:2] - plant.pose[:2])))
        plant.step(cmd.velocity, 0.04)
        t += 0.04
    assert len(est_err) > 40
    assert np.mean(raw_err) > 1.2e-3  # the latency is real
    assert np.mean(est_err) < 0.6e-3, (np.mean(est_err), np.mean(raw_err))


def test_estimator_rejects_bad_input():
    est = StateEstimator(BODY)
    with pytest.raises(RuntimeError):
        est.update(0.0, [0, 0, 0])
    with pytest.raises(ValueError, match="pose"):
        est.reset(0.0, [0.0, np.inf, 0.0], [0, 0, 0], HEIGHT)
    with pytest.raises(ValueError, match="gain"):
        StateEstimator(BODY, gain=0.0)


def test_plant_separates_when_the_rod_pulls_away_and_loses_contact_past_a_corner():
    p0 = np.array([0.1, 0.25, 0.0])
    rod = np.array([*BODY.rod_position(p0, 2, 0.0), 0.02])
    plant = BenchPlant(BODY, p0, rod, dataclasses.replace(PlantConfig(), mu_scale=1.0, c_scale=1.0))
    assert plant.face == 2
    plant.step([0.05, 0.0, 0.0], 0.2)  # straight push: the body moves 1 cm with the rod
    assert plant.face == 2 and plant.pose[0] == pytest.approx(0.11, abs=1e-6)
    plant.step([-0.05, 0.0, 0.0], 0.04)  # pull: separation, the body stays
    assert plant.face is None and plant.contact_losses == 1 and plant.pose[0] == pytest.approx(0.11, abs=1e-6)
    plant.step([0.05, 0.0, 0.0], 0.08)  # back into contact
    assert plant.face == 2
    plant.step([0.01, 0.3, 0.0], 0.5)  # mostly along the face: slides off its corner
    assert plant.face is None and plant.corner_losses == 1


# -- closed-loop fixes: short lifted retreat, blocked rod, settling on the segment end, safe shortcut -------------


def test_face_switch_retreat_stays_near_the_face_while_low():
    """The retreat lifts while backing off: until it first rises above the object height the rod stays within
    6 mm of where it left the face (a 20 mm low retreat drove the rod into a fixed body behind it)."""
    ex, plant = _setup(two_face_plan(BODY))
    left, low_dist, risen = [], [], []

    def watch(t, ex):
        if ex.phase is Phase.SWITCH and not risen:
            if not left:
                left.append(plant.rod_position().copy())
            if plant.rod[2] < HEIGHT:
                low_dist.append(float(np.hypot(*(plant.rod[:2] - left[0][:2]))))
            else:
                risen.append(t)
        return {}
    cmd, _ = _drive(ex, plant, 20.0, watch)
    assert cmd.phase is Phase.DONE and cmd.segment == 1, cmd
    assert left and risen and len(low_dist) >= 2  # the switch happened, began low and lifted
    assert max(low_dist) <= 0.006, max(low_dist)


def test_blocked_rod_fails_with_blocked_instead_of_hanging():
    plan = straight_plan(BODY, 0.1)
    p0 = np.array(plan.steps[0].pose)
    rod = np.array([0.0, 0.25, 0.02])  # far from the face: the approach lifts and moves
    ex = _executor(plan)
    ex.start(0.0, p0, rod)
    t, cmd = 0.0, None
    while t < 10.0:
        cmd = ex.tick(t, Measurement(rod=rod))  # the rod never moves (held by a fixed body)
        if cmd.phase is Phase.FAILED:
            break
        assert np.linalg.norm(cmd.velocity) > 0.05  # commanded to move all along
        t += ex.cfg.control_period
    assert cmd.phase is Phase.FAILED and cmd.failure is Failure.BLOCKED and cmd.replan_needed
    assert ex.cfg.stuck_time - 1e-9 <= cmd.t <= ex.cfg.stuck_time + 0.1
    assert np.all(cmd.velocity == 0.0) and "approach" in cmd.message


def test_rod_stuck_in_the_final_retreat_fails_with_blocked():
    """A whole plan runs without a false BLOCKED; a rod frozen once retreating fails after ``stuck_time``."""
    ex, plant = _setup(straight_plan(BODY, 0.1))
    t, cmd, stuck = 0.0, None, []
    while t < 20.0:
        cmd = ex.tick(t, Measurement(rod=plant.rod_position(), frames=plant.frames()))
        if cmd.phase in (Phase.DONE, Phase.FAILED):
            break
        if ex.phase is Phase.RETREAT and not stuck:
            stuck.append(t)
        plant.step(np.zeros(3) if stuck else cmd.velocity, ex.cfg.control_period)  # frozen: against something
        t += ex.cfg.control_period
    assert stuck, "never reached the retreat"
    assert cmd.failure is Failure.BLOCKED and cmd.replan_needed and "retreat" in cmd.message, cmd
    assert cmd.t - stuck[0] == pytest.approx(ex.cfg.stuck_time, abs=0.1)


def test_target_held_off_its_segment_end_fails_with_tracking_error_not_done():
    """After the nominal ends, the executor tracks the end state; a target (and rod) held ~10 mm short of it
    fails after the settle time (the old executor moved on after 0.5 s and reported done from the wrong pose).
    The nominal keeps the push speed to its end (no arrival slow-down): 0.2 s before it is 10 mm short."""
    ex, plant = _setup(straight_plan(BODY, 0.1), _cfg(arrival_distance=0.0))
    seg = ex.segments[0]
    t, cmd, held = 0.0, None, []
    while t < 30.0:
        cmd = ex.tick(t, Measurement(rod=plant.rod_position(), frames=plant.frames()))
        if cmd.phase in (Phase.DONE, Phase.FAILED):
            break
        if ex.phase is Phase.PUSH and t - ex._t_seg >= seg.duration - 0.2 and not held:
            held.append(plant.x.copy())
        plant.step(np.zeros(3) if held else cmd.velocity, ex.cfg.control_period)  # held: nothing moves
        t += ex.cfg.control_period
    assert held and np.hypot(*(held[0][:2] - seg.end[:2])) > 0.006
    assert cmd.phase is Phase.FAILED and cmd.failure is Failure.TRACKING_ERROR and cmd.replan_needed, cmd
    assert "settling" in cmd.message
    assert cmd.t - ex._t_seg >= seg.duration + ex.cfg.settle_time - 1e-9


def test_target_short_of_its_end_is_pushed_there_before_the_segment_ends():
    """A target 4 mm short of the end at the nominal's end is pushed on until within the end tolerances. The
    nominal keeps the push speed to its end (no arrival slow-down): the set-back comes 0.1 s before it."""
    ex, plant = _setup(straight_plan(BODY, 0.1), _cfg(arrival_distance=0.0))
    seg = ex.segments[0]
    kicked, ended = [], []

    def setback(t, ex):
        if ex.phase is Phase.PUSH and t - ex._t_seg >= seg.duration - 0.1 and not kicked:
            plant.x[0] -= 0.004
            plant.rod[0] -= 0.004  # the rod stays at the face
            kicked.append(t)
        if ex.phase is Phase.RETREAT and not ended:
            ended.append(plant.x.copy())
        return {}
    cmd, _ = _drive(ex, plant, 30.0, setback)
    assert kicked and ended and cmd.phase is Phase.DONE, cmd
    assert np.hypot(*(ended[0][:2] - seg.end[:2])) < 0.003


@pytest.mark.parametrize("shift", [(0.005, 0.002), (0.012, 0.002)])
def test_target_past_its_end_ends_the_segment_once_the_mpc_holds_still_not_after_the_settle_time(shift):
    """A target moved past the end along the push (and 2 mm aside) cannot be pushed back: the MPC holds the rod still
    and the segment ends after ``stall_time``, not after the whole ``settle_time`` (it used to wait 3 s and fail when
    the offset was over 5 mm), its error within the replan thresholds left to what follows."""
    outcome = Phase.DONE
    ex, plant = _setup(straight_plan(BODY, 0.1))
    seg = ex.segments[0]
    moved, ended = [], []

    def overshoot(t, ex):
        if ex.phase is Phase.PUSH and t - ex._t_seg >= seg.duration - 0.1 and not moved:
            move = seg.end[:2] + shift - plant.x[:2]  # face 2 pushes +x in world: past the end, a little aside
            plant.x[:2] += move
            plant.rod[:2] += move  # the rod stays at the face
            moved.append(t)
        if ex.phase is Phase.RETREAT and not ended:
            ended.append(t)
        return {}
    cmd, _ = _drive(ex, plant, 30.0, overshoot)
    ended = ended or [cmd.t]  # a failure ends the drive on its own tick
    assert moved and cmd.phase is outcome, cmd
    assert ended[0] - moved[0] < ex.cfg.stall_time + 1.0 < ex.cfg.settle_time, ended[0] - moved[0]


def test_segment_polygon_distance():
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    from ca3p_controller.rod_motion import segment_polygon_distance as d
    assert d([2, 0.5], [3, 0.5], sq) == pytest.approx(1.0)
    assert d([-1, 0.5], [2, 0.5], sq) == 0.0  # crosses
    assert d([0.5, 0.5], [3, 3], sq) == 0.0  # starts inside
    assert d([-0.5, 0.4], [0.5, 1.4], sq) == 0.0  # cuts the corner (0, 1)
    assert d([-1, 0.5], [0.5, 2], sq) == pytest.approx(0.5 / np.sqrt(2), rel=1e-9)  # passes the corner outside
    assert d([-1, 1.5], [0.5, 3], sq) == pytest.approx(1.5 / np.sqrt(2), rel=1e-9)
    assert d([2, -1], [2, 2], sq) == pytest.approx(1.0)


def test_approach_shortcut_that_would_clip_the_corner_lifts_instead():
    from ca3p_controller.retime import plan_from_inputs
    pose = np.array([0.1, 0.25, 0.0])
    plan = plan_from_inputs(BODY, pose, 3, -0.025, np.tile([0.05, 0.0, 0.0], (20, 1)))  # face 3 near its corner
    ex = _executor(plan)
    pre = np.array([0.075, 0.1785])  # pre-contact point: 4 mm off face 3 (y = 0.19) at s = -0.025
    rod = np.array([0.0545, 0.198, 0.02])  # low, 10 mm left of face 2, 28 mm from pre: the old shortcut
    assert np.linalg.norm(rod[:2] - pre) < ex.cfg.direct_radius
    ex.start(0.0, pose, rod)
    np.testing.assert_allclose(ex._wps[-1][0][:2], pre, atol=1e-9)
    assert len(ex._wps) == 3 and ex._wps[0][0][2] == pytest.approx(ex.safe_height)  # lifts first
    # driven in the bench plant, the rod never touches the target before the slow approach
    plant = BenchPlant(BODY, pose, rod, PlantConfig(seed=4))
    t = 0.0
    while ex.phase is Phase.APPROACH and t < 10.0:
        cmd = ex.tick(t, Measurement(rod=plant.rod_position(), frames=plant.frames()))
        plant.step(cmd.velocity, ex.cfg.control_period)
        assert plant.face is None and plant.contact_losses == 0
        t += ex.cfg.control_period
    assert ex.phase is Phase.CONTACT
    # the same rod 10 mm lower in y (below the face-3 line): the straight path is clear, the shortcut stays
    ex2 = _executor(plan)
    ex2.start(0.0, pose, np.array([0.0545, 0.17, 0.02]))
    assert len(ex2._wps) == 1


@pytest.mark.parametrize("max_lag, fails", [(0.0, True), (1.5, False)])
def test_a_push_that_falls_behind_the_nominals_clock_follows_the_path_instead_of_failing(max_lag, fails):
    """The re-timed nominal runs at the push speed; a target that moves slower (sliding contact, a body in
    the way: here the plant is held still for 0.7 s, 35 mm of nominal) is behind the clock, not off the path.
    Path following tracks the nearest nominal point (at most ``max_lag`` behind); strict tracking fails."""
    ex, plant = _setup(straight_plan(BODY, 0.2), _cfg(max_lag=max_lag))
    held = []

    def hold(t, ex):
        if ex.phase is Phase.PUSH and t - ex._t_seg > 1.0 and not held:
            held.append(t)
        return {}
    t, cmd = 0.0, None
    while t < 20.0:
        cmd = ex.tick(t, Measurement(rod=plant.rod_position(), frames=plant.frames(), obstacles=hold(t, ex)))
        if cmd.phase in (Phase.DONE, Phase.FAILED):
            break
        frozen = held and t - held[0] < 0.7
        plant.step(np.zeros(3) if frozen else cmd.velocity, ex.cfg.control_period)
        t += ex.cfg.control_period
    assert held
    if fails:
        assert cmd.phase is Phase.FAILED and cmd.failure is Failure.TRACKING_ERROR, cmd
    else:
        assert cmd.phase is Phase.DONE, cmd
        goal = np.asarray(ex.plan.steps[-1].pose, float)
        assert np.hypot(*(plant.pose[:2] - goal[:2])) < 0.005



def test_clamp_speed_scales_to_the_limit_keeps_the_direction_and_zeroes_what_is_not_finite():
    from ca3p_controller.rod_motion import clamp_speed

    v = clamp_speed([0.03, 0.04, 0.12], 0.1)
    assert float(np.linalg.norm(v)) == pytest.approx(0.1, abs=1e-15) and float(np.linalg.norm(v)) <= 0.1
    np.testing.assert_allclose(v / np.linalg.norm(v), np.array([0.03, 0.04, 0.12]) / 0.13, atol=1e-15)
    np.testing.assert_array_equal(clamp_speed([0.01, 0.0, -0.02], 0.1), [0.01, 0.0, -0.02])  # within: as it is
    np.testing.assert_array_equal(clamp_speed([np.nan, 0.0, 0.0], 0.1), np.zeros(3))
    np.testing.assert_array_equal(clamp_speed([1e300, 1e300, 0.0], 0.1) ** 2 <= 0.01, [True] * 3)


def test_every_command_is_clamped_to_free_speed_and_to_the_contact_limit_while_pushing():
    """A rod measured off its push height asks for a vertical correction on top of the in-plane motion:
    the 3-D command must still stay within ``free_speed`` (contact approach) and the contact limit (push)."""
    cfg = _cfg()
    ex, plant = _setup(straight_plan(BODY, 0.2), cfg)
    seen = set()
    t = 0.0
    while t < 8.0 and not {Phase.CONTACT, Phase.PUSH} <= seen:
        rod = plant.rod_position()
        if ex.phase in (Phase.CONTACT, Phase.PUSH) and ex.phase not in seen:
            seen.add(ex.phase)  # one tick with the rod 6 cm too high (the vertical correction saturates)
            high = ex.tick(t, Measurement(rod=rod + [0.0, 0.0, 0.06], frames=plant.frames()))
            limit = cfg.contact_speed_limit if ex.phase is Phase.PUSH else cfg.free_speed
            speed = float(np.linalg.norm(high.velocity))
            assert high.velocity[2] < 0.0 and speed <= limit + 1e-12, (ex.phase, speed, high.velocity)
        cmd = ex.tick(t, Measurement(rod=rod, frames=plant.frames()))
        limit = cfg.contact_speed_limit if cmd.phase is Phase.PUSH else cfg.free_speed
        assert float(np.linalg.norm(cmd.velocity)) <= limit + 1e-12, (cmd.phase, cmd.velocity)
        plant.step(cmd.velocity, cfg.control_period)
        t += cfg.control_period
    assert seen == {Phase.CONTACT, Phase.PUSH}
