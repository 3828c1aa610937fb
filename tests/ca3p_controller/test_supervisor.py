"""The run supervisor (pure): only its own plan runs, replans are bounded, stale perception, stop, pause.

The executions run the real executor and MPC against the bench plant (a pushed box that is not the MPC's
model, with a late camera), so "the pusher moves" and "the pusher stops" are the real commands.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ca3p_controller.bench import box_body, straight_plan
from ca3p_controller.executor import ExecutorConfig, Phase
from ca3p_controller.plant import BenchPlant, PlantConfig
from ca3p_controller.rod_motion import rod_hides_point
from ca3p_controller.supervisor import Frame, RunState, RunSupervisor, SupervisorConfig

BODY, HEIGHT = box_body("paper_scene4")
DT = 0.04
#: the defaults these tests were written against (the node's values became the dataclass defaults: 12, 5, True)
LEGACY = dict(max_replans=4, max_plan_failures=3, clear_view=False)


def _config(**changes) -> SupervisorConfig:
    """SupervisorConfig with the LEGACY defaults, then ``changes``."""
    return SupervisorConfig(**{**LEGACY, **changes})


def _plan(plan_id: int = 1_000_000_001):
    plan = straight_plan(BODY, 0.1)
    return dataclasses.replace(plan, plan_id=plan_id)


class Loop:
    """Supervisor + bench plant on one clock (s); the camera frames' newest stamp is the target stamp."""

    def __init__(self, plan, cfg: SupervisorConfig | None = None):
        self.plan = plan
        p0 = np.asarray(plan.steps[0].pose, float)
        rod0 = np.array([*(BODY.rod_position(p0, plan.steps[0].face, 0.0) - [0.03, 0.0]), 0.02])
        self.plant = BenchPlant(BODY, p0, rod0, PlantConfig(seed=4))
        self.sup = RunSupervisor(BODY, HEIGHT, cfg or _config())
        self.t = 0.0
        self.last_stamp: float | None = 0.0
        self.camera_on = True
        self.requests: list[int] = []

    def tick(self):
        frames = [Frame(f.stamp, tuple(f.pose)) for f in self.plant.frames()] if self.camera_on else []
        if frames:
            self.last_stamp = max(f.stamp for f in frames)
        out = self.sup.tick(self.t, self.plant.rod_position(), frames, {}, self.last_stamp)
        if out.request_plan:
            self.requests.append(out.request_id)
        self.plant.step(out.velocity, DT)
        self.t += DT
        return out

    def answer(self, plan=None):
        """Answer the latest request with ``plan`` (default: this loop's plan) and deliver its control sequence."""
        plan = plan or self.plan
        self.sup.on_plan_answer(plan.plan_id, self.t, request_id=self.requests[-1])
        return self.sup.on_control_sequence(plan, self.t, self.plant.pose, self.plant.rod_position())

    def run_until(self, cond, t_max: float):
        end = self.t + t_max
        while self.t < end:
            out = self.tick()
            if cond(out):
                return out
        raise AssertionError(f"condition not met within {t_max} s (state {self.sup.state}, phase {self.sup.phase}, "
                             f"{self.sup.message})")


def _started(cfg: SupervisorConfig | None = None, plan=None) -> Loop:
    loop = Loop(plan or _plan(), cfg)
    loop.sup.set_goal(loop.plan.steps[-1].pose, loop.t)
    assert loop.tick().request_plan
    return loop


def test_a_goal_asks_for_a_plan_and_runs_only_the_one_it_was_answered():
    loop = _started()
    sup = loop.sup
    assert sup.state is RunState.PLANNING
    sup.on_plan_answer(loop.plan.plan_id, loop.t, request_id=loop.requests[-1])
    assert sup.state is RunState.WAITING_PLAN and sup.expected_plan_id == loop.plan.plan_id
    foreign = _plan(loop.plan.plan_id + 7)
    assert not sup.on_control_sequence(foreign, loop.t, loop.plant.pose, loop.plant.rod_position())
    assert sup.state is RunState.WAITING_PLAN and sup.executor is None and sup.replans == 0
    out = loop.tick()
    assert np.all(out.velocity == 0.0) and out.command is None  # nothing executes a foreign plan
    assert sup.on_control_sequence(loop.plan, loop.t, loop.plant.pose, loop.plant.rod_position())
    assert sup.state is RunState.EXECUTING and sup.plans_executed == 1
    out = loop.tick()
    assert out.command.phase is Phase.APPROACH and np.linalg.norm(out.velocity) > 0.01


def test_an_answer_to_an_earlier_request_is_ignored():
    loop = _started()
    first = loop.requests[-1]
    loop.sup.set_goal((0.1, 0.4, 0.0), loop.t)  # a new goal while the first request is out
    assert loop.tick().request_plan and loop.requests[-1] == first + 1
    loop.sup.on_plan_answer(loop.plan.plan_id, loop.t, request_id=first)
    assert loop.sup.state is RunState.PLANNING and loop.sup.expected_plan_id is None


def test_a_plan_starting_far_from_the_current_state_is_rejected_and_replanned():
    loop = _started()
    loop.plant.x[0] += 0.05  # the target is 5 cm from where the plan starts
    assert not loop.answer()
    assert loop.sup.state is RunState.PLANNING and loop.sup.replans == 1 and loop.sup.executor is None
    assert "plan rejected" in loop.sup.message and "from the current target pose" in loop.sup.message
    out = loop.tick()
    assert out.request_plan and np.all(out.velocity == 0.0)


def test_replans_are_bounded_and_end_in_a_safe_failure():
    loop = _started(_config(max_replans=2))
    loop.plant.x[0] += 0.05
    for k in range(3):  # every answer starts 5 cm off: rejected, replanned twice, then the run fails
        assert not loop.answer()
        if k < 2:
            assert loop.tick().request_plan
    sup = loop.sup
    assert sup.state is RunState.FAILED and sup.result == "replan_limit" and sup.replans == 2
    for _ in range(10):  # no more requests, the pusher stays stopped
        out = loop.tick()
        assert not out.request_plan and np.all(out.velocity == 0.0)
    assert sup.phase == "failed"


def test_failed_plan_requests_are_bounded_and_retried_after_a_delay():
    cfg = _config(max_plan_failures=3, retry_delay_s=0.2)
    loop = _started(cfg)
    for k in range(3):
        loop.sup.on_plan_answer(None, loop.t, "empty path", request_id=loop.requests[-1])
        if k < 2:
            assert not loop.tick().request_plan  # not at once: after the retry delay
            t_fail = loop.t - DT
            out = loop.run_until(lambda o: o.request_plan, 1.0)
            assert loop.t - DT - t_fail >= cfg.retry_delay_s - 1e-9 and np.all(out.velocity == 0.0)
    assert loop.sup.state is RunState.FAILED and loop.sup.result == "planning_failed"
    assert not any(loop.tick().request_plan for _ in range(30))


REFUSED = "invalid_start: start at [0.1734, 0.4164, 0.2899] overlaps the fixed obstacle 'cube_2' by 8.0 mm"


def test_after_a_refused_request_the_next_waits_for_a_target_measurement_newer_than_the_refused_one():
    """The seed-20 dead end: five replans refused from one unchanged state. The next request waits for a fresh
    target pose (past the retry delay), and asks anyway only ``view_wait_s`` after that with none coming."""
    cfg = _config(retry_delay_s=0.2, view_wait_s=2.0)
    loop = _started(cfg)
    t_refused = loop.t - DT  # the request went out at the previous tick
    loop.camera_on = False  # no new frame: the state the planner refused is all there is
    loop.sup.on_plan_answer(None, loop.t, REFUSED, request_id=loop.requests[-1])
    for _ in range(int(1.0 / DT)):  # well past the retry delay
        assert not loop.tick().request_plan
    assert (loop.sup.last_target is None or loop.sup.last_target.stamp <= t_refused) and loop.requests == [1]
    loop.camera_on = True
    loop.run_until(lambda o: o.request_plan, 1.0)
    assert loop.requests == [1, 2] and loop.sup.last_target.stamp > t_refused

    loop.camera_on = False  # refused again, and the camera stays blind: ask anyway after the fresh wait
    t_refused = loop.t - DT
    loop.sup.on_plan_answer(None, loop.t, REFUSED, request_id=loop.requests[-1])
    loop.run_until(lambda o: o.request_plan, cfg.retry_delay_s + cfg.view_wait_s + 0.5)
    assert loop.t - DT - t_refused >= cfg.retry_delay_s + cfg.view_wait_s - DT - 1e-9
    assert loop.sup.plan_failures == 2 and loop.requests == [1, 2, 3]


def test_after_a_refused_request_the_rod_backs_off_and_the_view_is_cleared_before_asking_again():
    cfg = _config(clear_view=True, camera_position=CAMERA, marker_height=HEIGHT, retry_delay_s=0.2,
                  workspace=((0.0, 0.5), (0.0, 0.5)))
    loop = Loop(_plan(), cfg)
    loop.sup.set_goal(loop.plan.steps[-1].pose, loop.t)
    loop.run_until(lambda o: o.request_plan, 10.0)
    loop.plant.rod[2] = 0.02  # the rod came down next to the target meanwhile (a pressed-on target, say)
    t_refused = loop.t - DT
    loop.sup.on_plan_answer(None, loop.t, REFUSED, request_id=loop.requests[-1])
    assert loop.sup.state is RunState.CLEARING
    heights = []
    out = loop.run_until(lambda o: heights.append(loop.plant.rod[2]) or o.request_plan, 10.0)
    assert out.request_plan and loop.requests == [1, 2]
    assert max(heights) >= HEIGHT + cfg.executor.clearance - 1e-3  # lifted off the bodies before asking again
    assert loop.sup.last_target.stamp > t_refused and loop.sup.last_target.stamp >= loop.sup._clearing.done


def test_a_plan_whose_start_was_moved_out_of_a_fixed_block_is_executed():
    """The planner plans a start up to START_OVERLAP inside a fixed block from the pose clear of it: the plan's
    start is that far from the controller's estimate, and the controller takes it."""
    from ca3p_msgs_py.tolerances import START_OVERLAP
    loop = _started()
    p0 = np.asarray(loop.plan.steps[0].pose, float)
    loop.plant.x[:2] -= (START_OVERLAP, 0.0)  # the estimate: 5 mm inside the block (a translation)
    assert np.hypot(*(loop.plant.pose[:2] - p0[:2])) == pytest.approx(START_OVERLAP)
    assert loop.answer() and loop.sup.state is RunState.EXECUTING


def test_a_request_that_gets_no_answer_times_out_and_counts_as_a_failure():
    loop = _started(_config(plan_timeout_s=0.5, retry_delay_s=0.0))
    loop.run_until(lambda o: o.request_plan, 1.0)
    assert loop.sup.plan_failures == 1 and "no /plan answer" in loop.sup.message
    assert loop.requests == [1, 2]


def test_a_short_loss_of_the_target_is_bridged_then_the_push_stops_and_asks_for_a_new_plan():
    """The rod hides the marker while pushing: the model carries the estimate for ``stale_time``, then stop."""
    loop = _started(_config(stale_time_s=1.0, executor=ExecutorConfig(stale_time=1.0)))
    assert loop.answer()
    loop.run_until(lambda o: o.command is not None and o.command.phase is Phase.PUSH, 8.0)
    moving = loop.run_until(lambda o: np.linalg.norm(o.velocity[:2]) > 0.01, 2.0)
    assert moving.command.phase is Phase.PUSH
    loop.camera_on = False  # the camera goes dark while pushing
    last, pushed = loop.last_stamp, []
    out = loop.run_until(lambda o: not pushed.append(o) and np.all(o.velocity == 0.0), 3.0)
    assert all(np.linalg.norm(o.velocity[:2]) > 0.01 and o.command.phase is Phase.PUSH for o in pushed[:-1])
    assert loop.t - DT - last == pytest.approx(1.0, abs=DT + 1e-9)  # stopped once the target is 1 s stale
    assert loop.sup.replans == 1 and "stale_perception" in loop.sup.message
    assert out.request_plan or loop.run_until(lambda o: o.request_plan, 1.0)


def test_the_rod_closes_in_and_touches_while_the_target_is_stale_then_pushes_on_the_model_for_stale_time():
    """The rod hides the marker as it closes in on a face on the camera's side: an untouched target does not move,
    so free motion and the slow approach go on without frames; the push that follows runs on the model for
    ``stale_time`` counted from the touch, then stops (the old rule stopped the approach 1 s after the last
    frame, a rod standing at the face that hid the marker for good: 'blocked' replans over and over)."""
    loop = _started(_config(stale_time_s=1.0, executor=ExecutorConfig(stale_time=1.0)))
    assert loop.answer()
    assert np.linalg.norm(loop.tick().velocity) > 0.01  # approaching
    loop.camera_on = False
    loop.last_stamp = loop.t - 2.0  # the last target measurement is 2 s old: the untouched target cannot move
    out = loop.tick()
    assert out.command.phase is Phase.APPROACH and np.linalg.norm(out.velocity) > 0.01
    loop.run_until(lambda o: o.command.phase is Phase.CONTACT, 8.0)
    out = loop.tick()
    assert out.command.phase is Phase.CONTACT and np.linalg.norm(out.velocity[:2]) > 0.005  # closing in, blind
    out = loop.run_until(lambda o: o.command.phase is Phase.PUSH, 3.0)
    touch, pushed = loop.t - DT, []
    out = loop.run_until(lambda o: not pushed.append(o) and np.all(o.velocity == 0.0), 3.0)
    assert len(pushed) > 10 and all(np.linalg.norm(o.velocity[:2]) > 0.005 for o in pushed[:-1])
    assert loop.t - DT - touch == pytest.approx(1.0, abs=2 * DT + 1e-9)  # 1 s of pushing on the model
    assert loop.sup.replans == 1 and "stale_perception" in loop.sup.message


CAMERA = (0.25, 0.80, 0.72)  # tabletop.yaml's camera: on the +y side of the table, looking down at it


def test_a_replan_first_takes_the_rod_out_of_the_cameras_view_and_waits_for_a_fresh_pose():
    """The root cause of stale replans: the rod, stopped on the camera's side of the target, hides its marker."""
    cfg = _config(clear_view=True, camera_position=CAMERA, marker_height=HEIGHT,
                           workspace=((0.0, 0.5), (0.0, 0.5)))
    sup = RunSupervisor(BODY, HEIGHT, cfg)
    target = (0.25, 0.2, 0.0)
    rod = np.array([0.25, 0.26, 0.02])  # between the target and the camera: it hides the marker
    assert rod_hides_point(rod, (0.25, 0.2, HEIGHT), CAMERA)
    sup.tick(-0.5, rod, [Frame(-0.6, target)], {}, -0.6)  # the last view of the target, before the rod hid it
    sup.set_goal((0.25, 0.45, 0.0), 0.0)
    t, frame_t, requests, path = 0.0, 0.0, [], [rod.copy()]
    for _ in range(400):
        frames = [] if rod_hides_point(rod, (0.25, 0.2, HEIGHT), CAMERA) or t < frame_t + 0.066 else \
            [Frame(t - 0.03, target)]  # 15 Hz camera, 30 ms latency, blind while the rod hides the marker
        frame_t = frames[0].stamp + 0.03 if frames else frame_t
        out = sup.tick(t, rod, frames, {}, frame_t - 0.03 if frame_t else None)
        if out.request_plan:
            requests.append(t)
            break
        assert sup.state is RunState.CLEARING and sup.phase == "clearing"
        rod = rod + out.velocity * DT
        path.append(rod.copy())
        t += DT
    assert requests, sup.message
    path = np.array(path)
    assert path[:, 2].max() >= HEIGHT + cfg.executor.clearance - 1e-3  # lifted over the bodies first
    low = path[:, 2] < HEIGHT + cfg.executor.clearance - 1e-3
    assert np.hypot(path[low, 0] - 0.25, path[low, 1] - 0.26).max() < 1e-3  # straight up, then level
    assert not rod_hides_point(rod, (0.25, 0.2, HEIGHT), CAMERA)
    assert np.hypot(rod[0] - 0.25, rod[1] - 0.2) == pytest.approx(cfg.view_distance, abs=1e-3)
    assert 0.0 <= rod[0] <= 0.5 and 0.0 <= rod[1] <= 0.5
    assert sup.last_target.stamp >= sup._clearing.done  # the request waited for a pose taken after the clearing


def test_with_the_view_clear_the_request_waits_only_for_the_next_frame_and_not_forever():
    cfg = _config(clear_view=True, camera_position=CAMERA, marker_height=HEIGHT, view_wait_s=0.5)
    sup = RunSupervisor(BODY, HEIGHT, cfg)
    rod = np.array([0.25, 0.0, 0.13])  # the home pose, behind the target: nothing to clear
    sup.set_goal((0.25, 0.45, 0.0), 0.0)
    out = sup.tick(0.0, rod, [Frame(-0.1, (0.25, 0.2, 0.0))], {}, -0.1)
    assert not out.request_plan and np.all(out.velocity == 0.0)  # the frame is older than the check
    out = sup.tick(0.04, rod, [Frame(0.01, (0.25, 0.2, 0.0))], {}, 0.01)
    assert out.request_plan and sup.message == "planning"
    sup2 = RunSupervisor(BODY, HEIGHT, cfg)  # no camera frame at all: ask anyway after view_wait_s
    sup2.set_goal((0.25, 0.45, 0.0), 0.0)
    ts = [k * DT for k in range(40) if sup2.tick(k * DT, rod, [], {}, None).request_plan]
    assert ts and ts[0] == pytest.approx(0.5, abs=2 * DT) and "planning anyway" in sup2.message


def test_stop_ends_the_run_and_keeps_the_pusher_stopped():
    loop = _started()
    assert loop.answer()
    loop.run_until(lambda o: np.linalg.norm(o.velocity) > 0.01, 1.0)
    loop.sup.stop("test")
    assert loop.sup.state is RunState.STOPPED and loop.sup.result == "stopped" and loop.sup.executor is None
    for _ in range(10):
        out = loop.tick()
        assert np.all(out.velocity == 0.0) and not out.request_plan
    assert not loop.sup.on_control_sequence(loop.plan, loop.t, loop.plant.pose, loop.plant.rod_position())


def test_pause_holds_the_rod_and_freezes_the_plans_clock():
    loop = _started()
    assert loop.answer()
    loop.run_until(lambda o: o.command is not None and o.command.phase is Phase.PUSH, 8.0)
    for _ in range(12):  # half a second into the push
        assert loop.tick().command.phase is Phase.PUSH
    loop.sup.set_paused(True, loop.t)
    rod0, pose0 = loop.plant.rod_position(), loop.plant.pose.copy()
    for _ in range(int(3.0 / DT)):  # 3 s paused: longer than the whole nominal is ahead of the rod
        out = loop.tick()
        assert np.all(out.velocity == 0.0) and out.command is None
    np.testing.assert_allclose(loop.plant.rod_position(), rod0, atol=1e-9)
    np.testing.assert_allclose(loop.plant.pose, pose0, atol=1e-9)
    assert loop.sup.exec_time(loop.t) == pytest.approx(loop.t - 3.0, abs=DT)
    loop.sup.set_paused(False, loop.t)
    out = loop.run_until(lambda o: loop.sup.state is not RunState.EXECUTING, 15.0)
    assert loop.sup.state is RunState.SUCCEEDED and loop.sup.replans == 0, loop.sup.message
    goal = np.asarray(loop.plan.steps[-1].pose, float)
    assert np.hypot(*(loop.plant.pose[:2] - goal[:2])) < 0.005


def test_bad_goal_is_refused_with_a_clear_error():
    sup = RunSupervisor(BODY, HEIGHT, _config())
    with pytest.raises(ValueError, match="goal must be 3 finite numbers"):
        sup.set_goal((0.1, np.nan, 0.0), 0.0)
    assert sup.state is RunState.IDLE


def test_a_plan_that_ends_off_the_goal_is_replanned_not_reported_as_success():
    cfg = _config(goal_tolerance=(0.01, 0.1), near_goal_radius=0.02)
    loop = Loop(_plan(), cfg)
    end = np.asarray(loop.plan.steps[-1].pose, float)
    loop.sup.set_goal(end + [0.0, 0.03, 0.0], loop.t)  # 3 cm beyond where the plan ends, beyond the near-goal radius
    assert loop.tick().request_plan
    assert loop.answer()
    out = loop.run_until(lambda o: loop.sup.state is not RunState.EXECUTING, 20.0)
    assert out.command.phase is Phase.DONE and loop.sup.state is RunState.VERIFYING  # judged on a fresh pose
    loop.run_until(lambda o: loop.sup.state is not RunState.VERIFYING, 5.0)
    assert loop.sup.state is RunState.PLANNING and loop.sup.replans == 1 and loop.sup.result == ""
    assert "from the goal" in loop.sup.message
    # the executor ends a segment within its end tolerance (2 mm): the target is about 3 cm from the goal
    assert float(loop.sup.message.split("target is ")[1].split(" m")[0]) == pytest.approx(0.03, abs=0.003)
    # the same run with the goal where the plan ends succeeds
    loop2 = _started(cfg)
    assert loop2.answer()
    loop2.run_until(lambda o: loop2.sup.state not in (RunState.EXECUTING, RunState.VERIFYING), 20.0)
    assert loop2.sup.state is RunState.SUCCEEDED and loop2.sup.result == "success"


def test_with_no_fresh_pose_at_the_clearing_spot_the_rod_parks_behind_the_target_then_plans_anyway():
    """The clearing spot is chosen for where the target is thought to be; when no fresh pose comes there (the
    guess was off, seen after a blind push in the sim), the rod moves behind the target as the camera sees it
    (it cannot be between the camera and the marker there), waits again, then the plan is asked for anyway."""
    cfg = _config(clear_view=True, camera_position=CAMERA, marker_height=HEIGHT,
                           workspace=((0.0, 0.5), (0.0, 0.5)), view_wait_s=1.0)
    sup = RunSupervisor(BODY, HEIGHT, cfg)
    target = (0.25, 0.2, 0.0)
    rod = np.array([0.25, 0.26, 0.02])  # between the target and the camera
    sup.tick(-0.5, rod, [Frame(-0.6, target)], {}, -0.6)
    sup.set_goal((0.25, 0.45, 0.0), 0.0)
    t, messages, out = 0.0, set(), None
    for _ in range(1000):
        out = sup.tick(t, rod, [], {}, -0.6)  # the camera sees nothing any more
        messages.add(sup.message)
        if out.request_plan:
            break
        rod = rod + out.velocity * DT
        t += DT
    assert out.request_plan and "planning anyway" in sup.message
    assert any("behind the target" in m for m in messages), messages
    assert rod[1] < target[1] - 0.05 and not rod_hides_point(rod, (target[0], target[1], HEIGHT), CAMERA)


def test_after_a_blind_push_the_view_is_cleared_for_the_estimated_target_not_its_last_measurement():
    """A push on the model after the marker was hidden moves the target centimetres from its last measured pose;
    the clearing after the failure aims at the executor's estimate, and the next measurement replaces it."""
    loop = Loop(_plan(), _config(stale_time_s=1.0, executor=ExecutorConfig(stale_time=1.0), clear_view=True,
                                          camera_position=CAMERA, marker_height=HEIGHT))
    loop.sup.set_goal(loop.plan.steps[-1].pose, loop.t)
    loop.run_until(lambda o: o.request_plan, 5.0)
    assert loop.answer()
    loop.run_until(lambda o: o.command is not None and o.command.phase is Phase.PUSH, 8.0)
    loop.run_until(lambda o: np.linalg.norm(o.velocity[:2]) > 0.01, 2.0)
    loop.camera_on = False
    loop.run_until(lambda o: loop.sup.state is RunState.CLEARING, 3.0)
    measured, truth = np.asarray(loop.sup.last_target.pose), loop.plant.pose
    guess = np.asarray(loop.sup._target_guess())
    assert np.hypot(*(truth[:2] - measured[:2])) > 0.03  # pushed on for 1 s blind
    assert np.hypot(*(truth[:2] - guess[:2])) < 0.01
    loop.camera_on = True
    loop.run_until(lambda o: loop.sup._estimate is None, 1.0)  # a fresh frame replaces the estimate
    assert np.hypot(*(np.asarray(loop.sup._target_guess())[:2] - truth[:2])) < 0.005


def test_a_stale_rod_pose_stops_the_pusher():
    loop = _started()
    assert loop.answer()
    out = loop.tick()
    assert np.linalg.norm(out.velocity) > 0.01
    frames = [Frame(f.stamp, tuple(f.pose)) for f in loop.plant.frames()]
    out = loop.sup.tick(loop.t, loop.plant.rod_position(), frames, {}, loop.t, rod_stamp=loop.t - 0.6)
    assert np.all(out.velocity == 0.0) and "rod pose not measured" in loop.sup.message
    out = loop.sup.tick(loop.t, loop.plant.rod_position(), [], {}, loop.t, rod_stamp=loop.t)
    assert np.linalg.norm(out.velocity) > 0.01


def test_free_motion_that_does_not_move_the_rod_fails_and_replans():
    """An unreachable waypoint or a rod resting on a body must not hang the run (nor push on forever)."""
    loop = _started(_config(executor=ExecutorConfig(stuck_time=1.0)))
    assert loop.answer()
    rod = loop.plant.rod_position()  # the arm does not follow: the rod stays here
    outs = []
    while loop.t < 3.0:
        frames = [Frame(f.stamp, tuple(f.pose)) for f in loop.plant.frames()]
        outs.append(loop.sup.tick(loop.t, rod, frames, {}, loop.t))
        loop.plant.step(np.zeros(3), DT)
        loop.t += DT
        if loop.sup.state is not RunState.EXECUTING:
            break
    assert all(o.command.phase is Phase.APPROACH and np.linalg.norm(o.velocity) > 0.05 for o in outs[:-1])
    assert loop.t == pytest.approx(1.0 + 2 * DT, abs=2 * DT)
    assert np.all(outs[-1].velocity == 0.0) and loop.sup.state is RunState.PLANNING and loop.sup.replans == 1
    assert "rod blocked in approach" in loop.sup.message


def test_clearing_lifts_a_low_rod_straight_up_even_when_it_hides_nothing():
    """A rod left pressing on a face makes the body creep while the plan is computed: lift it off first."""
    from ca3p_controller.rod_motion import view_clearing_waypoints

    behind = view_clearing_waypoints((0.25, 0.1, 0.02), (0.25, 0.2, HEIGHT), CAMERA, 0.08, 0.1)
    assert len(behind) == 1 and np.allclose(behind[0][0], [0.25, 0.1, 0.08]) and behind[0][1] == 0.1
    assert view_clearing_waypoints((0.25, 0.1, 0.13), (0.25, 0.2, HEIGHT), CAMERA, 0.08, 0.1) == []
    assert len(view_clearing_waypoints((0.25, 0.1, 0.02), None, None, 0.08, 0.1)) == 1  # no camera known


def test_a_target_at_the_goal_mid_plan_ends_the_plan_with_a_retreat_and_succeeds():
    """The rest of the plan could only carry the target out of the goal again: stop there."""
    cfg = _config(goal_tolerance=(0.01, 0.1))
    loop = Loop(_plan(), cfg)
    end = np.asarray(loop.plan.steps[-1].pose, float)
    start = np.asarray(loop.plan.steps[0].pose, float)
    goal = start + 0.5 * (end - start)  # half way along the plan
    loop.sup.set_goal(goal, loop.t)
    assert loop.tick().request_plan and loop.answer()
    phases = []
    loop.run_until(lambda o: not phases.append(o.command.phase if o.command else None)
                   and loop.sup.state not in (RunState.EXECUTING, RunState.VERIFYING), 20.0)
    assert loop.sup.state is RunState.SUCCEEDED and loop.sup.result == "success", loop.sup.message
    assert Phase.RETREAT in phases and phases.index(Phase.RETREAT) > phases.index(Phase.PUSH)
    pose = loop.plant.pose
    assert np.hypot(*(pose[:2] - goal[:2])) < 0.01  # stopped near the goal, not carried on to the plan's end
    assert np.hypot(*(pose[:2] - end[:2])) > 0.03


def _first_steps(plan, n: int):
    """The first ``n`` steps of ``plan`` as a plan of their own (same id)."""
    return dataclasses.replace(plan, steps=[dataclasses.replace(s) for s in plan.steps[:n]])


def test_a_one_step_plan_for_a_goal_already_reached_is_success_without_execution():
    """The planner answers a goal within its tolerance of the target with a 1-step plan: nothing to push."""
    cfg = _config(goal_tolerance=(0.01, 0.1))
    loop = Loop(_plan(), cfg)
    here = loop.plant.pose.copy()
    loop.sup.set_goal(here + [0.001, 0.0, 0.0], loop.t)  # 1 mm away
    assert loop.tick().request_plan
    assert loop.answer(_first_steps(loop.plan, 1))
    sup = loop.sup
    assert sup.state is RunState.SUCCEEDED and sup.result == "success", sup.message
    assert "already" in sup.message and sup.executor is None and sup.plans_executed == 0
    for _ in range(10):  # nothing moves afterwards
        out = loop.tick()
        assert np.all(out.velocity == 0.0) and not out.request_plan


def _malformed(plan, kind: str):
    """``plan`` broken one way: (the plan, a text the refusal must contain)."""
    steps = [dataclasses.replace(s) for s in plan.steps]
    if kind == "no_points":
        steps = []
        text = "no points"
    elif kind == "one_point_off_goal":
        steps = steps[:1]
        text = "from the goal"
    elif kind == "face_99":
        steps[3] = dataclasses.replace(steps[3], face=99)
        text = "points[3].face = 99"
    elif kind == "negative_time":
        steps = [dataclasses.replace(s, t=s.t - 0.1) for s in steps]
        text = "points[0].time_from_start = -0.1"
    elif kind == "decreasing_time":
        steps[3] = dataclasses.replace(steps[3], t=steps[1].t)
        text = "points[3].time_from_start"
    elif kind == "huge_force":
        steps[2] = dataclasses.replace(steps[2], f_n=1e300)
        text = "points[2].f_n = 1e+300"
    else:
        raise AssertionError(kind)
    return dataclasses.replace(plan, steps=steps), text


@pytest.mark.parametrize("kind", ["no_points", "one_point_off_goal", "face_99", "negative_time",
                                  "decreasing_time", "huge_force"])
def test_a_malformed_control_sequence_is_refused_with_its_field_named_and_replanned(kind):
    cfg = _config(goal_tolerance=(0.01, 0.1))
    loop = _started(cfg)
    bad, text = _malformed(loop.plan, kind)
    assert not loop.answer(bad)
    sup = loop.sup
    assert sup.state is RunState.PLANNING and sup.replans == 1 and sup.executor is None, sup.message
    assert "plan rejected" in sup.message and text in sup.message, sup.message
    out = loop.tick()
    assert out.request_plan and np.all(out.velocity == 0.0)
    assert loop.answer()  # the next, good, sequence runs
    assert sup.state is RunState.EXECUTING
