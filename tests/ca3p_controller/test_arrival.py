"""Arriving at the goal (issue 21, item 2): the push slows down to the plan's end; the goal is judged on a pose
taken with the rod stopped; near the goal a short correcting plan follows, bounded, each closer, else
``goal_not_reached``. The supervisor runs with the real executor and MPC against the bench plant (a pushed box
that is not the MPC's model, with a late, noisy camera), as in test_supervisor."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ca3p_controller.arrival import Verdict, judge_arrival, path_length
from ca3p_controller.bench import straight_plan
from ca3p_controller.executor import Phase
from ca3p_controller.retime import arrival_speeds, segments_from_plan
from ca3p_controller.supervisor import RunState
from ca3p_msgs_py.plan import Plan
from test_supervisor import BODY, Loop, _config

TOL = (0.01, 0.1)  #: m, rad: the paper scenes' execution tolerance


def _rod_speeds(seg) -> np.ndarray:
    """Rod speed (m/s) of each step of a re-timed straight sticking push: the target moves with the rod."""
    return np.hypot(*np.diff(seg.x[:, :2], axis=0).T) / np.diff(seg.t)


def _two_faces(a: Plan, b: Plan) -> Plan:
    """``a`` then ``b`` (which starts where ``a`` ends) as one plan with a face switch between them."""
    n = len(a.steps) - 1
    steps = a.steps[:-1] + [dataclasses.replace(s, t=s.t + n * a.step_time) for s in b.steps]
    return dataclasses.replace(a, steps=steps)


def test_the_push_slows_down_to_arrival_speed_over_the_last_arrival_distance_of_the_last_segment_only():
    np.testing.assert_allclose(arrival_speeds([0.0, 0.01, 0.02, 0.5], 0.05, 0.02, 0.01), [0.01, 0.03, 0.05, 0.05])
    np.testing.assert_allclose(arrival_speeds([0.0, 0.5], 0.05, 0.0, 0.01), [0.05, 0.05])  # distance 0: off
    first = straight_plan(BODY, 0.1)
    second = straight_plan(BODY, 0.1, face=3, pose=first.steps[-1].pose)
    plan = _two_faces(first, second)
    fast = segments_from_plan(plan, BODY, 0.05)
    slow = segments_from_plan(plan, BODY, 0.05, (0.02, 0.01))
    assert [s.face for s in slow] == [2, 3]
    for f, s in zip(fast, slow, strict=True):
        np.testing.assert_allclose(s.x, f.x)  # the same path, only re-timed
    np.testing.assert_allclose(slow[0].t, fast[0].t)  # not the first segment
    v = _rod_speeds(slow[1])
    left = np.cumsum(np.hypot(*np.diff(slow[1].x[:, :2], axis=0).T)[::-1])[::-1]  # m of travel left from each step
    assert np.allclose(v[left > 0.021], 0.05, rtol=0.02)  # push speed until the last 2 cm
    step = float(np.hypot(*(slow[1].x[-1, :2] - slow[1].x[-2, :2])))
    assert v[-1] == pytest.approx(0.01 + 2.0 * 0.5 * step, rel=0.02)  # the arrival speed at its middle
    assert np.all(np.diff(v[left < 0.02]) < 0)  # falling all the way
    # time of the last 2 cm at v(d) = 0.01 + 2 d: ln(5) / 2 s instead of 0.4 s at push speed
    extra = slow[1].duration - fast[1].duration
    assert extra == pytest.approx(np.log(5.0) / 2.0 - 0.4, rel=0.1)
    with pytest.raises(ValueError, match="arrival must be"):
        segments_from_plan(plan, BODY, 0.05, (0.02, 0.0))


@pytest.mark.parametrize("pose, corrections, previous, verdict, words", [
    ((0.25, 0.457, 1.6), 0, None, Verdict.SUCCESS, "within the execution tolerance"),
    ((0.235, 0.45, 1.57), 0, None, Verdict.CORRECT, "correcting plan (1/3)"),
    ((0.235, 0.45, 1.57), 1, 0.02, Verdict.CORRECT, "correcting plan (2/3)"),
    ((0.235, 0.45, 1.57), 1, 0.015, Verdict.GIVE_UP, "made no progress"),
    ((0.235, 0.45, 1.57), 3, 0.02, Verdict.GIVE_UP, "after 3 correcting plans"),
    ((0.20, 0.45, 1.57), 0, None, Verdict.REPLAN, "beyond the near-goal radius 0.03 m"),
    ((0.25, 0.45, 1.8), 0, None, Verdict.CORRECT, "0.229 rad from the goal"),  # an angle error only
])
def test_the_near_goal_decision(pose, corrections, previous, verdict, words):
    a = judge_arrival(pose, (0.25, 0.45, 1.570796), TOL, 0.03, corrections, 3, previous)
    assert a.verdict is verdict and words in a.reason, a
    off = judge_arrival((0.235, 0.45, 1.57), (0.25, 0.45, 1.570796), TOL, 0.03, 0, 0)
    assert off.verdict is Verdict.REPLAN and "no corrections" in off.reason  # max_corrections 0: corrections off


def _ended_beside_the_goal(side: float = 0.015) -> tuple[Loop, np.ndarray, float]:
    """A run whose plan ends ``side`` m to the left of the goal (perpendicular to the push): (loop, goal, the sim
    time the plan ended, rod stopped)."""
    loop = Loop(straight_plan(BODY, 0.1), _config(goal_tolerance=TOL))
    goal = np.asarray(loop.plan.steps[-1].pose, float) + [0.0, side, 0.0]
    loop.sup.set_goal(goal, loop.t)
    assert loop.tick().request_plan and loop.answer()
    out = loop.run_until(lambda o: loop.sup.state is not RunState.EXECUTING, 20.0)
    assert out.command.phase is Phase.DONE and loop.sup.state is RunState.VERIFYING, loop.sup.message
    return loop, goal, loop.t - 0.04


def _correcting_push(loop: Loop, goal, plan_id: int, length: float | None = None) -> Plan:
    """A straight push on face 3 (from -y, towards +y) from the target's true pose, ``length`` m (default: to the
    goal's y)."""
    pose = loop.plant.pose.copy()
    length = float(goal[1] - pose[1]) if length is None else length
    return dataclasses.replace(straight_plan(BODY, length, face=3, pose=tuple(pose)), plan_id=plan_id)


def test_a_plan_that_ends_15mm_beside_the_goal_is_corrected_from_a_fresh_pose_with_a_tight_tolerance():
    loop, goal, t_done = _ended_beside_the_goal()
    sup = loop.sup
    out = loop.run_until(lambda o: o.request_plan, 5.0)
    assert np.all(out.velocity == 0.0)  # the rod stays stopped while the goal is judged
    assert sup.last_target.stamp >= t_done, "judged on a pose taken before the rod stopped"
    assert sup.state is RunState.PLANNING and sup.corrections == 1 and sup.replans == 0
    assert "correcting plan (1/3)" in sup.message and "0.015 m" in sup.message, sup.message
    assert out.tolerance == pytest.approx(0.3 * TOL[0])  # the request's tight goal tolerance
    assert loop.answer(_correcting_push(loop, goal, 2_000_000_001))
    loop.run_until(lambda o: sup.state not in (RunState.EXECUTING, RunState.VERIFYING), 20.0)
    assert sup.state is RunState.SUCCEEDED and sup.result == "success", sup.message
    assert "measured after the rod stopped" in sup.message
    assert np.hypot(*(loop.plant.pose[:2] - goal[:2])) < TOL[0]  # the true pose


def test_a_correction_that_brings_the_target_no_closer_ends_the_run_goal_not_reached():
    loop, goal, _ = _ended_beside_the_goal()
    sup = loop.sup
    loop.run_until(lambda o: o.request_plan, 5.0)
    away = dataclasses.replace(straight_plan(BODY, 0.01, pose=tuple(loop.plant.pose)), plan_id=2_000_000_002)
    assert loop.answer(away)  # a push along +x: no nearer to a goal 15 mm to the side
    loop.run_until(lambda o: sup.state not in (RunState.EXECUTING, RunState.VERIFYING), 20.0)
    assert sup.state is RunState.FAILED and sup.result == "goal_not_reached", sup.message
    assert "made no progress" in sup.message and sup.corrections == 1
    for _ in range(20):  # the pusher stays stopped and nothing more is asked
        out = loop.tick()
        assert np.all(out.velocity == 0.0) and not out.request_plan


def test_corrections_are_bounded():
    loop, goal, _ = _ended_beside_the_goal(side=0.02)
    sup = loop.sup
    for k in range(1, 4):  # each correction pushes 2.5 mm of the 20 mm: each brings the target closer, not there
        out = loop.run_until(lambda o: o.request_plan or sup.state is RunState.FAILED, 10.0)
        assert out.request_plan and sup.corrections == k and out.tolerance > 0, sup.message
        assert loop.answer(_correcting_push(loop, goal, 2_000_000_010 + k, 0.0025))
    loop.run_until(lambda o: sup.state not in (RunState.EXECUTING, RunState.VERIFYING), 20.0)
    assert sup.state is RunState.FAILED and sup.result == "goal_not_reached", sup.message
    assert "after 3 correcting plans" in sup.message and sup.replans == 0


def test_a_correcting_plan_longer_than_the_horizon_is_refused_and_asked_for_again_then_a_replan():
    """Each refusal counts as a correction (not a replan: refusals must not use up the run's replans); with the
    corrections used up the run replans with the planner's own tolerance."""
    loop, goal, _ = _ended_beside_the_goal()
    sup = loop.sup
    for k in range(1, 4):
        out = loop.run_until(lambda o: o.request_plan, 5.0)
        assert out.tolerance == pytest.approx(0.3 * TOL[0]) and sup.corrections == k  # a correcting request
        long = _correcting_push(loop, goal, 2_000_000_003 + k, 0.1)
        assert path_length(long) > sup.cfg.correction_horizon
        assert not loop.answer(long)
        assert "longer than correction_horizon" in sup.message and sup.executor is None
        assert sup.replans == (1 if k == 3 else 0), sup.message  # the third refusal uses up the corrections
    out = loop.run_until(lambda o: o.request_plan, 5.0)
    assert out.tolerance == 0.0 and sup.replans == 1 and "after 3 correcting plans" in sup.message, sup.message


def test_the_goal_is_judged_only_on_a_pose_taken_after_the_rod_stopped():
    loop, goal, t_done = _ended_beside_the_goal(side=0.0)  # the plan ends at the goal
    sup = loop.sup
    loop.camera_on = False
    for _ in range(int(2.0 / 0.04)):  # no frame: no verdict, the rod stays stopped
        out = loop.tick()
        assert sup.state is RunState.VERIFYING and np.all(out.velocity == 0.0) and not out.request_plan
    loop.camera_on = True
    loop.run_until(lambda o: sup.state is not RunState.VERIFYING, 2.0)
    assert sup.state is RunState.SUCCEEDED and sup.last_target.stamp >= t_done, sup.message


def test_a_one_step_plan_near_the_goal_but_outside_the_tolerance_is_followed_by_a_correcting_plan():
    """The planner's goal tolerance (its own parameter) may be looser than the execution tolerance: its 1-step
    answer "already there" is then not refused and asked again in vain, but answered with a correcting request."""
    loop = Loop(straight_plan(BODY, 0.1), _config(goal_tolerance=TOL))
    here = loop.plant.pose.copy()
    goal = here + [0.0, 0.015, 0.0]
    loop.sup.set_goal(goal, loop.t)
    out = loop.tick()
    assert out.request_plan and out.tolerance == 0.0  # a first request: the planner's own tolerance
    one = dataclasses.replace(loop.plan, steps=loop.plan.steps[:1])
    loop.answer(one)
    sup = loop.sup
    assert sup.state is RunState.PLANNING and sup.corrections == 1 and sup.replans == 0, sup.message
    assert "has 1 step" in sup.message and "correcting plan (1/3)" in sup.message
    out = loop.run_until(lambda o: o.request_plan, 2.0)
    assert out.tolerance == pytest.approx(0.3 * TOL[0])
    loop.answer(dataclasses.replace(one, plan_id=one.plan_id + 1))  # the same answer again: no progress
    assert sup.state is RunState.FAILED and sup.result == "goal_not_reached" and "made no progress" in sup.message

