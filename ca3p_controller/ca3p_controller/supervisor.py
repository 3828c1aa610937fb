"""The run supervisor: goal → plan request → execution → replans, pure (the node drives it).

One run per goal. The supervisor asks for a plan (the node calls ``/plan``), accepts only the plan
it asked for (the id the ``/plan`` response carried, and a start near the current state, checked
by :func:`~ca3p_controller.plan_check.check_plan`; a malformed control sequence is refused with the
field named, :func:`~ca3p_controller.plan_check.check_control_sequence`), executes it with a
:class:`~ca3p_controller.executor.PlanExecutor`, and asks for a new plan from the current state
when the executor reports a failure (tracking error, contact lost, obstacle far from its
prediction, no contact, a blocked rod: the executor's watchdog is the only one). Plan failures
and replans are bounded; past the bound the run fails safely (pusher stopped) with the reason.
Perception of the target going stale stops the pusher while it pushes the target, ``stale_time``
after the newest camera frame or after the touch, whichever is later (the executor's own check, its
model carrying the estimate meanwhile, and this supervisor's);
free motion and the slow approach to a face go on, since an untouched target does not move (the
rod hides the marker whenever it closes in on a face on the camera's side).

Before every /plan request (the first one of a run and every replan) the supervisor *clears the
view* when ``clear_view`` is set: it lifts the rod to the safe height (off the target, which would
otherwise creep under a pressing rod while the plan is computed) and, if the rod hides the target's
marker from the camera (the usual reason for a stale target: the rod pushes on the camera's side of
the target), moves it level to a spot from which it hides nothing
(:func:`~ca3p_controller.rod_motion.view_clearing_waypoints`), then waits until a target measurement
taken after that arrives (at most ``view_wait_s``), so that the plan starts from a fresh pose and
the planner's own staleness check passes. A refused request (an empty path) is never repeated from the same
state: the next one waits for a target measurement newer than the refused request (at most ``view_wait_s``) and,
with ``clear_view``, clears the view again first.

When a plan ends (rod retreated), the run *verifies*: the rod, stopped, clears the camera's view of the target as
before a request, and the first target measurement taken after it stopped is judged
(:func:`~ca3p_controller.arrival.judge_arrival`), not the older one the push ended on: within ``goal_tolerance``
the run succeeds; within ``near_goal_radius`` of the goal a short *correcting* plan is asked for from that pose
(the request's goal tolerance ``correction_tolerance`` x the execution tolerance; a plan whose target path is
longer than ``correction_horizon`` is refused and counts as one; with none left, a replan), at most
``max_corrections`` of them, each of which must bring the target closer, else the run fails with
``goal_not_reached``; farther out, a replan. A fresh measurement within ``goal_stop_fraction`` of the tolerance
while pushing ends the plan there (retreat, then the same check), since the rest of the plan could only carry the
target out again (it arrives slowly: the push slows down over the plan's last ``arrival_distance``). A 1-step
plan (the planner's answer to a goal the target already meets) is success without executing anything when the
target is within ``goal_tolerance``, and is refused otherwise.

A pause holds the rod still and freezes the plan's clock: the executor runs on *execution time*
(sim time minus the time spent paused, :meth:`RunSupervisor.exec_time`), so the nominal does not
run away while the rod waits. Every /plan request carries a number (:attr:`Tick.request_id`);
an answer to an earlier request (a goal changed, a request timed out) is ignored.

Times are sim seconds (the node's clock); velocities m/s in ``world``.
"""

from __future__ import annotations

import numpy as np
from ca3p_msgs_py.mechanics import PushedBody
from ca3p_msgs_py.plan import Plan
from ca3p_msgs_py.stamps import time_base_hint

from .arrival import Verdict, describe_miss, goal_error, judge_arrival, path_length, within
from .execution_types import Measurement, Phase
from .executor import PlanExecutor
from .plan_check import PlanRejected, check_control_sequence
from .plan_requests import PlanRequests
from .rod_motion import clamp_speed
from .supervisor_types import Frame, RunState, SupervisorConfig, Tick
from .view_clearing import Clearing, ViewClearing


class RunSupervisor:
    """See the module docstring. Call ``set_goal``, then ``tick`` at the control rate."""

    def __init__(self, body: PushedBody, object_height: float, config: SupervisorConfig | None = None):
        self.body, self.object_height = body, float(object_height)
        self.cfg = config or SupervisorConfig()
        self.state = RunState.IDLE
        self.goal: tuple | None = None
        self.executor: PlanExecutor | None = None
        self.requests = PlanRequests()
        self.replans = self.face_switches = self.plans_executed = 0
        self.result = ""  # "" while running or idle; "success" or a failure reason at the end
        self.message = ""
        self.paused = False
        self.last_target: Frame | None = None  # the newest target measurement handed to tick
        self._pauses: list[list[float]] = []  # [start, end] sim s of each pause of this run (end inf: paused)
        self._segment = 0
        self._clearing = ViewClearing(self.object_height)  # the rod out of the camera's view, then a wait
        self._estimate = None  # the executor's last estimated target pose when its plan failed
        self._estimate_stamp = -np.inf  # the newest measurement then: a newer one replaces the estimate
        self.corrections = 0  # correcting plans asked for in this run
        self._correcting = False  # the requests of this run ask for correcting plans (tight tolerance, short path)
        self._correction_from: float | None = None  # m from the goal the latest correction started at

    # -- events -------------------------------------------------------------------------------
    def set_goal(self, goal, t: float) -> None:
        """Start a new run towards ``goal`` (x, y, theta); an earlier run is abandoned."""
        g = np.asarray(goal, float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"goal must be 3 finite numbers [x, y, theta], got {goal!r}")
        self.goal = tuple(float(v) for v in g)
        self.executor = None
        self.requests.new_run()
        self.replans = self.face_switches = self.plans_executed = self.corrections = 0
        self._correcting, self._correction_from = False, None
        self.result, self.message = "", "planning"
        self._ask_for_plan()
        self._pauses = [[float(t), np.inf]] if self.paused else []

    def on_plan_answer(self, plan_id: int | None, t: float, message: str = "", request_id: int | None = None) -> None:
        """The /plan response: the plan id (its path's header.stamp) or None for an empty path.

        ``request_id`` (from :attr:`Tick.request_id`): an answer to any but the latest request is ignored.
        """
        if self.state is not RunState.PLANNING or not self.requests.take_answer(request_id):
            return
        if plan_id is None:
            return self._plan_failed(t, message)
        self.requests.accept(plan_id, t)
        self.state = RunState.WAITING_PLAN

    def _plan_failed(self, t: float, message: str) -> None:
        """A /plan request was refused (an empty path: invalid start, timeout, stale scene, ...) or got no answer.
        The next one does not go out from the same state: it waits for a target measurement newer than the refused
        request and, with ``clear_view``, first takes the rod up and out of the camera's view again."""
        failures = self.requests.failed()
        if failures >= self.cfg.max_plan_failures:
            return self._finish(RunState.FAILED, "planning_failed", f"{failures} plan requests failed: {message}")
        self.message = f"plan request failed ({message}); asking again"
        self.requests.retry(t, self.cfg.retry_delay_s)
        if self.cfg.clear_view:
            self._ask_for_plan()  # clearing first; the request it then makes still waits for the retry delay

    def on_control_sequence(self, plan: Plan, t: float, target_pose, rod) -> bool:
        """A control sequence arrived; executes it when it is the plan asked for. True if accepted.

        A malformed one (:func:`~ca3p_controller.plan_check.check_control_sequence`) or one that starts far
        from ``target_pose`` is refused with the reason, and a new plan is asked for. A 1-step plan (the
        planner's answer to a goal the target already meets) ends the run as success when ``target_pose`` is
        within ``goal_tolerance`` of the goal, and is refused otherwise.
        """
        if self.state is not RunState.WAITING_PLAN or not self.requests.is_expected(plan.plan_id):
            return False
        try:
            check_control_sequence(plan, self.body)
            if self._correcting and path_length(plan) > self.cfg.correction_horizon:
                return self._correction_too_long(plan)
            if len(plan.steps) < 2:
                tol = self.cfg.goal_tolerance
                if target_pose is None and self.last_target is not None:
                    target_pose = self.last_target.pose
                if tol is None or target_pose is None or within(target_pose, self.goal, tol):
                    self._finish(RunState.SUCCEEDED, "success", f"the target is already at the goal (plan "
                                                                f"{plan.plan_id} has 1 step): nothing to execute")
                    return True
                # the planner's tolerance is looser than the execution tolerance: near the goal, a correcting plan
                if self._arrival(target_pose, f"plan {plan.plan_id} has 1 step", replan=False):
                    return self.state is not RunState.FAILED
                raise PlanRejected(f"plan has 1 step, nothing to execute, but the target is "
                                   f"{describe_miss(*goal_error(target_pose, self.goal), tol)}")
            executor = PlanExecutor(self.body, plan, self.object_height, self.cfg.executor,
                                    expected_plan_id=self.requests.expected_plan_id)
            executor.start(self.exec_time(t), target_pose, rod)
        except PlanRejected as exc:
            self._execution_failed(f"plan rejected: {exc}")
            return False
        self.executor, self.state, self._segment = executor, RunState.EXECUTING, 0
        self.plans_executed += 1
        self.message = f"executing plan {plan.plan_id} ({len(executor.segments)} face segments)"
        return True

    def refuse_control_sequence(self, plan_id: int, reason: str) -> bool:
        """The control sequence of the plan asked for cannot be used (it does not decode, or handling it failed):
        refuse it with ``reason`` and ask for a new plan. True if it was the one asked for."""
        if self.state is not RunState.WAITING_PLAN or not self.requests.is_expected(plan_id):
            return False
        self._execution_failed(f"plan rejected: control sequence {plan_id}: {reason}")
        return True

    def refuse_goal(self, reason: str) -> None:
        """A goal was refused (the caller's check): say so in :attr:`message`; a run under way goes on."""
        self.message = f"goal refused: {reason}"

    def stop(self, why: str = "stop requested") -> None:
        """End the run (its result ``stopped``); the pusher stays stopped until a new goal."""
        if self.state in _ACTIVE:
            self._finish(RunState.STOPPED, "stopped", why)

    def abort(self, why: str) -> None:
        """End the run as failed (result ``internal_error``): the caller hit a fault it cannot recover from."""
        if self.state in _ACTIVE:
            self._finish(RunState.FAILED, "internal_error", why)

    def set_paused(self, paused: bool, t: float) -> None:
        """Hold (``True``) or resume the rod at sim time ``t``; the plan's clock stops while paused."""
        paused = bool(paused)
        if paused and not self.paused:
            self._pauses.append([float(t), np.inf])
        elif not paused and self.paused and self._pauses:
            self._pauses[-1][1] = float(t)
        self.paused = paused

    def exec_time(self, t: float) -> float:
        """Execution time of sim time ``t``: ``t`` minus the time paused before it (s)."""
        t = float(t)
        return t - sum(max(0.0, min(t, b) - a) for a, b in self._pauses)

    # -- the control tick -----------------------------------------------------------------------
    def tick(self, t: float, rod, frames: list[Frame], obstacles: dict, last_target_stamp: float | None,
             rod_stamp: float | None = None) -> Tick:
        """One control tick at sim time ``t``: the rod velocity to send and whether to call /plan.

        ``rod`` (x, y, z) m measured at ``rod_stamp`` (None: now); ``frames`` the target measurements
        that arrived since the last tick; ``last_target_stamp`` the newest target measurement's time.
        The velocity's 3-D speed is at most the executor's ``free_speed``, whatever asked for it.
        """
        out = self._tick(t, rod, frames, obstacles, last_target_stamp, rod_stamp)
        out.velocity = clamp_speed(out.velocity, self.cfg.executor.free_speed)
        return out

    def _tick(self, t: float, rod, frames: list[Frame], obstacles: dict, last_target_stamp: float | None,
              rod_stamp: float | None) -> Tick:
        out = Tick(np.zeros(3), request_id=self.requests.request_id)
        for f in frames:
            if self.last_target is None or f.stamp >= self.last_target.stamp:
                self.last_target = f
            if f.stamp > self._estimate_stamp:
                self._estimate = None
        if self.state in (RunState.CLEARING, RunState.VERIFYING):
            if rod_stamp is not None and t - rod_stamp > self.cfg.rod_stale_time_s:
                self.message = _rod_stale_message(t, rod_stamp)
                return out
            return self._tick_clearing(t, np.asarray(rod, float), out)
        if self._request_due(t):
            return self._send_request(t, out)
        if self.state is RunState.PLANNING and self.requests.timed_out(t, self.cfg.plan_timeout_s):
            self._plan_failed(t, f"no /plan answer within {self.cfg.plan_timeout_s} s")
            return out
        if self.state is RunState.WAITING_PLAN and t - self.requests.answered_at > self.cfg.plan_wait_s:
            self._execution_failed(f"no control sequence for plan {self.requests.expected_plan_id} "
                                   f"within {self.cfg.plan_wait_s} s")
            return out
        if self.state is not RunState.EXECUTING or self.paused:
            return out
        if rod_stamp is not None and t - rod_stamp > self.cfg.rod_stale_time_s:
            self.message = _rod_stale_message(t, rod_stamp)
            return out
        shifted = [Frame(self.exec_time(f.stamp), f.pose) for f in frames]
        cmd = self.executor.tick(self.exec_time(t), Measurement(np.asarray(rod, float), shifted, dict(obstacles)))
        out.command = cmd
        if cmd.segment != self._segment:
            self._segment = cmd.segment
            self.face_switches += 1
        if cmd.phase is Phase.PUSH and self._at_goal(t):
            self.executor.finish_now(rod, self.last_target.pose)
            self.message = "the target is at the goal: retreating"
            cmd.phase, cmd.velocity = self.executor.phase, np.zeros(3)
        if cmd.phase is Phase.DONE and self.cfg.goal_tolerance is None:
            self._finish(RunState.SUCCEEDED, "success", "plan executed")  # nothing to judge: the plan's end is success
        elif cmd.phase is Phase.DONE:
            self._verify()
        elif cmd.phase is Phase.FAILED:
            self._execution_failed(f"{cmd.failure}: {cmd.message}")
        elif cmd.phase is Phase.PUSH and (last_target_stamp is None
                                          or self.executor.target_age(self.exec_time(t)) > self.cfg.stale_time_s):
            age = ("ever" if last_target_stamp is None
                   else f"for {t - last_target_stamp:.2f} s{time_base_hint(last_target_stamp, t)}")
            self.message = f"target not measured {age}: pusher stopped"
        else:
            out.velocity = np.asarray(cmd.velocity, float)
        if self._request_due(t):
            return self._send_request(t, out)
        return out

    # -- internals ------------------------------------------------------------------------------
    def _ask_for_plan(self) -> None:
        """Go for a /plan request: first clear the view when configured, else at once."""
        if self.cfg.clear_view:
            self.state, self.requests.pending = RunState.CLEARING, False
            self._clearing.begin()
        else:
            self.state, self.requests.pending = RunState.PLANNING, True

    def _tick_clearing(self, t: float, rod: np.ndarray, out: Tick) -> Tick:
        """Move the rod out of the camera's line of sight to the target, then wait for a fresh target pose; then
        plan (CLEARING) or judge the goal (VERIFYING; the rod moves only with ``clear_view``)."""
        verifying = self.state is RunState.VERIFYING
        stamp = self.last_target.stamp if self.last_target is not None else None
        where, v, self.message = self._clearing.tick(self.cfg, t, rod, self._target_guess(), stamp, self.message,
                                                     move=self.cfg.clear_view or not verifying, paused=self.paused)
        if where is Clearing.MOVING:
            out.velocity = v
        elif where is Clearing.WAITING:
            pass
        elif verifying:
            self._judge(where is Clearing.FRESH)
        else:
            self.state, self.requests.pending = RunState.PLANNING, True
            self.message = "planning" if where is Clearing.FRESH else (
                f"no fresh target pose within {self.cfg.view_wait_s} s; planning anyway")
        if self.state is RunState.PLANNING and self._request_due(t):
            return self._send_request(t, out)
        return out

    def _verify(self) -> None:
        """The plan has ended (rod retreated and stopped): clear the camera's view of the target (with
        ``clear_view``; else the rod stays), wait for a target measurement taken after that, then judge it."""
        self._keep_estimate()
        self.executor, self.state = None, RunState.VERIFYING
        self._clearing.begin()
        self.message = "plan executed: checking the goal on a fresh target pose"

    def _judge(self, fresh: bool) -> None:
        """Judge the goal on the newest target measurement (``fresh``: taken with the rod stopped; else none
        came within ``view_wait_s``): success, a correcting plan, a replan or ``goal_not_reached``."""
        cfg = self.cfg
        if not fresh or self.last_target is None:
            return self._execution_failed(f"plan executed but no target pose came with the rod stopped within "
                                          f"{cfg.view_wait_s} s to judge the goal by")
        self._arrival(self.last_target.pose, "plan executed")

    def _arrival(self, pose, what: str, replan: bool = True) -> bool:
        """Act on the verdict on ``pose`` (:func:`~ca3p_controller.arrival.judge_arrival`; ``what`` happened before
        it): success, ``goal_not_reached``, a correcting plan, or (``replan``; else False) a replan. True if acted."""
        cfg = self.cfg
        a = judge_arrival(pose, self.goal, cfg.goal_tolerance, cfg.near_goal_radius, self.corrections,
                          cfg.max_corrections, self._correction_from)
        if a.verdict is Verdict.SUCCESS:
            self._finish(RunState.SUCCEEDED, "success", f"{what}: {a.reason} (measured after the rod stopped)")
        elif a.verdict is Verdict.GIVE_UP:
            self._finish(RunState.FAILED, str(Verdict.GIVE_UP), f"{what}: {a.reason}")
        elif a.verdict is Verdict.REPLAN and not replan:
            return False
        elif a.verdict is Verdict.REPLAN:
            self._correcting, self._correction_from = False, None
            self._execution_failed(f"{what} but {a.reason}")
        else:
            self.corrections += 1
            self._correcting, self._correction_from = True, a.position_error
            self.state, self.requests.pending, self.message = RunState.PLANNING, True, f"{what}: {a.reason}"
        return True

    def _correction_too_long(self, plan: Plan) -> bool:
        """Refuse a correcting plan longer than ``correction_horizon``: ask for another (it counts as a correction),
        or, with the corrections used up, replan with the planner's own tolerance. False (not executed)."""
        cfg = self.cfg
        why = (f"correcting plan {plan.plan_id} refused: its target path is {path_length(plan):.3f} m, longer than "
               f"correction_horizon {cfg.correction_horizon} m")
        if self.corrections < cfg.max_corrections:
            self.corrections += 1
            self._ask_for_plan()
            self.message = f"{why}; asking for another ({self.corrections}/{cfg.max_corrections})"
        else:
            self._correcting = False
            self._execution_failed(f"{why}, after {cfg.max_corrections} correcting plans")
        return False

    def _target_guess(self):
        """Where the target is thought to be: the failed executor's estimate (its model carried it through a
        blind push) when newer than the last measurement, else the last measurement (None: never seen)."""
        if self._estimate is not None:
            return self._estimate
        return self.last_target.pose if self.last_target is not None else None

    def _request_due(self, t: float) -> bool:
        """A request is to go out now (:meth:`PlanRequests.due`; after a refusal, waiting at most ``view_wait_s``
        for a target measurement newer than the refused request)."""
        stamp = self.last_target.stamp if self.last_target is not None else None
        return self.requests.due(t, stamp, self.cfg.view_wait_s)

    def _send_request(self, t: float, out: Tick) -> Tick:
        out.request_plan, out.request_id = True, self.requests.send(t)
        if self._correcting and self.cfg.goal_tolerance is not None:
            out.tolerance = self.cfg.correction_tolerance * self.cfg.goal_tolerance[0]
        return out

    def _at_goal(self, t: float) -> bool:
        """True when a fresh target measurement lies within ``goal_stop_fraction`` of the goal tolerance."""
        cfg = self.cfg
        if cfg.goal_tolerance is None or cfg.goal_stop_fraction <= 0 or self.last_target is None or self.goal is None:
            return False
        if t - self.last_target.stamp > cfg.goal_stop_age_s:
            return False
        return within(self.last_target.pose, self.goal, cfg.goal_tolerance, cfg.goal_stop_fraction)

    def _keep_estimate(self) -> None:
        """Keep the executor's estimate of the target (its model carried it through a blind push) for the clearing
        motion, until a measurement newer than the newest one now replaces it."""
        ex = self.executor
        self._estimate = ex.estimator.pose if ex is not None and ex.estimator.started else None
        self._estimate_stamp = self.last_target.stamp if self.last_target is not None else -np.inf

    def _execution_failed(self, why: str) -> None:
        self._keep_estimate()
        self.executor = None
        if self.replans >= self.cfg.max_replans:
            return self._finish(RunState.FAILED, "replan_limit", f"{why}; {self.replans} replans used")
        self.replans += 1
        self._ask_for_plan()
        self.message = f"{why}; replanning ({self.replans}/{self.cfg.max_replans})"

    def _finish(self, state: RunState, result: str, message: str) -> None:
        self.state, self.result, self.message = state, result, message
        self.executor = None
        self.requests.cancel()

    @property
    def expected_plan_id(self) -> int | None:
        """The plan the latest accepted /plan answer named: the only control sequence executed."""
        return self.requests.expected_plan_id

    @property
    def plan_failures(self) -> int:
        """Failed /plan answers in this run."""
        return self.requests.failures

    @property
    def phase(self) -> str:
        """The executor's phase while executing, else the run state."""
        if self.state is RunState.EXECUTING and self.executor is not None:
            return str(self.executor.phase)
        return {RunState.SUCCEEDED: "done", RunState.FAILED: "failed"}.get(self.state, str(self.state))


#: the run states of a run under way (a stop or an abort ends them)
_ACTIVE = (RunState.CLEARING, RunState.PLANNING, RunState.WAITING_PLAN, RunState.EXECUTING, RunState.VERIFYING)


def _rod_stale_message(t: float, rod_stamp: float) -> str:
    """Why the pusher stopped: the rod pose measured at ``rod_stamp`` s is too old at ``t`` s (node clock)."""
    return f"rod pose not measured for {t - rod_stamp:.2f} s: pusher stopped{time_base_hint(rod_stamp, t)}"
