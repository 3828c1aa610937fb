"""Closed loop in pybullet, in-process, no ROS: SimWorld + PlanExecutor on real planner output, and whole runs.

The controller ticks at 25 Hz of sim time; the "camera" is the ground truth (``world.body_poses()``)
sampled at 12.5 Hz and delivered one frame late (stamp = capture time, as the perception node stamps
its images); the rod tip is read each tick (the arm's joint encoders). Nothing is rendered. Tracking
and clearances are measured on the ground truth, not on the controller's own estimate; every command
of a run is recorded and checked against the speed limits.

A whole run (:func:`closed_loop`) is the loop of the nodes without their processes: the supervisor (goal,
clearing, /plan requests, refusals, replans, the executor) on the same clock and camera, a request served at once
by the planning service (its real worker process; the sim waits while it plans), with the perception error each
test names; judged on the ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pytest
from ca3p_controller.executor import ExecutorConfig, Measurement, Phase, PlanExecutor
from ca3p_controller.mpc import MPCConfig
from ca3p_controller.retime import segments_from_plan
from ca3p_controller.supervisor import Frame, RunState, RunSupervisor, SupervisorConfig
from ca3p_msgs_py.errors import PlanCode
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.mechanics import ROD_RADIUS, PushedBody
from ca3p_msgs_py.plan import Plan
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.collision import disc_polygon_distance, sat_penetration
from ca3p_planner.planner import plan as make_plan
from ca3p_planner.problem import PlannerOptions
from ca3p_planner.service import PlanningService, ServiceSettings
from ca3p_sim.world import SimWorld

pytestmark = pytest.mark.slow

CONTROL_PERIOD = 0.04  #: s, 25 Hz
CAMERA_PERIOD = 0.08  #: s, 12.5 Hz; each frame reaches the controller one camera period after capture


def _executor_config() -> ExecutorConfig:
    """The controller's defaults, but OSQP's wall-clock limits never bind: the machine's load cannot change a run."""
    return ExecutorConfig(control_period=CONTROL_PERIOD, mpc=MPCConfig(time_limit=1.0, tick_budget=10.0))


@dataclass
class Tick:
    t: float
    phase: Phase
    segment: int
    truth: dict  #: name -> (x, y, theta), ground truth at t
    rod: np.ndarray  #: rod tip (x, y, z) at t
    nominal: np.ndarray | None  #: executor's nominal (X, Y, theta, s) at t, while pushing
    velocity: np.ndarray  #: the rod command (x, y, z) m/s world sent after this tick


def _body(scene) -> PushedBody:
    return PushedBody.target_of(scene)


def _sub_plan(plan: Plan, a: int, b: int) -> Plan:
    """Steps ``a..b`` (inclusive) of ``plan`` as a plan of their own, times from 0."""
    t0 = plan.steps[a].t
    steps = [replace(s, t=s.t - t0, face_switch=s.face_switch and k > a)
             for k, s in enumerate(plan.steps[a:b + 1], a)]
    return Plan(scene=plan.scene, planner=plan.planner, steps=steps, step_time=plan.step_time, plan_id=plan.plan_id)


def _plan(scene_name: str, seed: int) -> tuple:
    scene = load_scene(scene_name)
    result = make_plan(scene, "ca3p", PlannerOptions(seed=seed, time_limit=30.0))
    assert result.plan is not None, f"{scene_name} seed {seed}: no plan ({result})"
    return scene, result.plan


def _run(scene, plan: Plan, cfg: ExecutorConfig, t_max: float) -> tuple[list[Tick], object]:
    """Execute ``plan`` in a SimWorld of ``scene`` (target put at the plan's start) until done/failed/t_max."""
    body = _body(scene)
    target = scene.target.name
    height = max(b.height for b in scene.bodies)
    log: list[Tick] = []
    with SimWorld(scene, renderer="tiny") as w:
        w.set_body_pose(target, plan.steps[0].pose)
        w.advance(0.1)
        ex = PlanExecutor(body, plan, height, cfg, expected_plan_id=plan.plan_id)
        ex.start(w.time, w.body_poses()[target], w.rod_tip())
        next_cam, in_flight, cmd = w.time, None, None
        t_end = w.time + t_max
        while w.time < t_end:
            t = w.time
            frames, obstacles = [], {}
            if t + 1e-9 >= next_cam:  # capture now; deliver the previous capture (one frame of latency)
                poses = w.body_poses()
                if in_flight is not None:
                    frames, obstacles = [in_flight[0]], in_flight[1]
                in_flight = (Frame(t, poses[target]), {n: q for n, q in poses.items() if n != target})
                next_cam += CAMERA_PERIOD
            rod = w.rod_tip()
            cmd = ex.tick(t, Measurement(rod, frames, obstacles))
            nominal = ex.nominal_state(t)
            log.append(Tick(t, cmd.phase, cmd.segment, w.body_poses(), rod,
                            None if nominal is None else nominal.copy(), np.array(cmd.velocity, float)))
            if cmd.phase in (Phase.DONE, Phase.FAILED):
                break
            w.set_pusher_velocity(cmd.velocity)
            t_next = t + cfg.control_period
            while w.time + 0.5 * w.dt < t_next:
                w.step()
    return log, cmd


def _push_errors(scene, log: list[Tick]) -> np.ndarray:
    """(N, 2) true position (m) and angle (rad) errors to the nominal, at every push tick."""
    body = _body(scene)
    out = []
    for k in log:
        if k.phase is Phase.PUSH and k.nominal is not None:
            x = body.centroid_pose(np.asarray(k.truth[scene.target.name], float))
            out.append((np.hypot(*(x[:2] - k.nominal[:2])), abs(float(wrap_angle(x[2] - k.nominal[2])))))
    return np.array(out).reshape(-1, 2)


def _assert_speed_limits(log: list[Tick], cfg: ExecutorConfig) -> None:
    """Every command of the run within ``free_speed`` (3-D), and within the contact limit while pushing."""
    speeds = np.array([float(np.linalg.norm(k.velocity)) for k in log])
    push = np.array([k.phase is Phase.PUSH for k in log])
    assert speeds.max() <= cfg.free_speed + 1e-9, f"a command of {speeds.max():.6f} m/s > free_speed {cfg.free_speed}"
    assert push.any() and speeds[push].max() <= cfg.contact_speed_limit + 1e-9, (
        f"a push command of {speeds[push].max():.6f} m/s > contact_speed_limit {cfg.contact_speed_limit}")
    print(f"{len(log)} commands: fastest {speeds.max():.4f} m/s, fastest while pushing {speeds[push].max():.4f} m/s")


def test_first_face_segment_of_a_paper_plan_is_tracked_within_5mm_rms():
    scene, plan = _plan("paper_scene2", seed=0)
    seg = segments_from_plan(plan, _body(scene), 0.05)[0]
    sub = _sub_plan(plan, *seg.steps)
    assert len(sub.steps) >= 10, "the segment must be a real push, not a single step"
    cfg = _executor_config()
    log, cmd = _run(scene, sub, cfg, t_max=seg.duration + 15.0)
    assert cmd.phase is Phase.DONE, f"execution ended {cmd.phase}: {cmd.failure} {cmd.message}"
    _assert_speed_limits(log, cfg)
    err = _push_errors(scene, log)
    push_time = len(err) * CONTROL_PERIOD
    assert push_time >= 0.9 * seg.duration, (push_time, seg.duration)  # the whole segment was pushed
    rms = float(np.sqrt(np.mean(err[:, 0] ** 2)))
    rms_angle = float(np.sqrt(np.mean(err[:, 1] ** 2)))
    print(f"paper_scene2 seed 0, face {seg.face}, {len(sub.steps)} steps, {push_time:.2f} s push: "
          f"RMS {rms * 1e3:.2f} mm (max {err[:, 0].max() * 1e3:.2f} mm), RMS angle {np.degrees(rms_angle):.2f} deg")
    assert rms < 0.005, f"RMS position error {rms * 1e3:.2f} mm"
    assert rms_angle < np.radians(5.0), f"RMS angle error {np.degrees(rms_angle):.2f} deg"
    # the target really went where the segment ends (ground truth, not the estimate)
    body = _body(scene)
    final = body.centroid_pose(np.asarray(log[-1].truth[scene.target.name], float))
    assert np.hypot(*(final[:2] - seg.end[:2])) < 0.01


def test_a_face_switch_touches_no_other_body():
    scene, plan = _plan("ur5_tabletop", seed=0)
    segs = segments_from_plan(plan, _body(scene), 0.05)
    assert len(segs) >= 2 and segs[0].face != segs[1].face
    a, b = segs[1].steps
    sub = _sub_plan(plan, segs[0].steps[0], min(b, a + 4))  # the first segment, the switch, 4 steps after it
    cfg = _executor_config()
    log, cmd = _run(scene, sub, cfg, t_max=30.0)
    assert cmd.phase is Phase.DONE, f"execution ended {cmd.phase}: {cmd.failure} {cmd.message}"
    _assert_speed_limits(log, cfg)
    switch = [k for k in log if k.phase is Phase.SWITCH]
    assert switch, "no switch phase was executed"
    assert {k.segment for k in log if k.phase is Phase.PUSH} == {0, 1}
    z = np.array([k.rod[2] for k in switch])
    assert z.max() > max(b.height for b in scene.bodies), "the rod did not lift over the bodies"
    first, last = switch[0].truth, switch[-1].truth
    for body in scene.bodies:
        moved = float(np.hypot(*(np.subtract(last[body.name][:2], first[body.name][:2]))))
        assert moved < 0.001, f"{body.name} moved {moved * 1e3:.2f} mm during the face switch"
        low = [k for k in switch if k.rod[2] < body.height + 0.001]  # above its top the rod cannot touch it
        gaps = [float(disc_polygon_distance(k.rod[:2], ROD_RADIUS, body.polygon(k.truth[body.name]))) for k in low]
        if gaps:
            assert min(gaps) > 0.0, f"the rod came {-min(gaps) * 1e3:.2f} mm into {body.name} during the switch"
    target = scene.target
    closest = min(disc_polygon_distance(k.rod[:2], ROD_RADIUS, target.polygon(k.truth[target.name]))
                  for k in switch if k.rod[2] < target.height + 0.001)
    print(f"switch {switch[0].t:.2f}..{switch[-1].t:.2f} s sim, rod z {z.min():.3f}..{z.max():.3f} m, "
          f"closest approach to the target while low {closest * 1e3:.1f} mm")


@dataclass
class Run:
    """What a closed-loop run did: its result, the /plan answers (code, message), the final ground truth, the target
    pose the supervisor judged last and the correcting plans it asked for."""

    result: str
    message: str
    answers: list = field(default_factory=list)
    truth: dict = field(default_factory=dict)
    sim_time: float = 0.0
    judged: tuple | None = None
    corrections: int = 0
    events: list = field(default_factory=list)  #: (sim s, run state, message) at each change of state


def closed_loop(scene, perceive, t_max: float, seed: int = 0, **settings) -> Run:
    """Run ``scene`` (its poses are the ground truth at the start) to its goal; ``perceive(truth) -> target pose``
    is the camera's view of the target from the ground-truth poses; ``settings``: the planning service's
    (:class:`ServiceSettings`). Ends at the run's end or ``t_max`` sim s."""
    body = PushedBody.target_of(scene)
    target = scene.target.name
    tol = scene.goal.execution_tolerance
    cfg = SupervisorConfig(workspace=(tuple(scene.workspace_x), tuple(scene.workspace_y)),
                           marker_height=scene.target.height, goal_tolerance=(tol.position, tol.angle),
                           executor=_executor_config())
    sup = RunSupervisor(body, max(b.height for b in scene.bodies), cfg)
    service = PlanningService(scene, ServiceSettings(seed=seed, time_limit_s=30.0, **settings))
    run = Run("", "")
    try:
        with SimWorld(scene, renderer="tiny") as w:
            w.advance(0.1)
            sup.set_goal(scene.goal.pose, w.time)
            next_cam, in_flight, last_stamp = w.time, None, None
            t_end = w.time + t_max
            while w.time < t_end and sup.state not in (RunState.SUCCEEDED, RunState.FAILED):
                t = w.time
                frames, obstacles = [], {}
                if t + 1e-9 >= next_cam:  # capture now; deliver the previous capture (one frame of latency)
                    if in_flight is not None:
                        frames, obstacles = [in_flight[0]], in_flight[1]
                        poses = {target: in_flight[0].pose, **obstacles}
                        service.update(poses, {n: in_flight[0].stamp for n in poses})
                        last_stamp = in_flight[0].stamp
                    truth = w.body_poses()
                    in_flight = (Frame(t, tuple(perceive(truth))), {n: q for n, q in truth.items() if n != target})
                    next_cam += CAMERA_PERIOD
                rod = w.rod_tip()
                out = sup.tick(t, rod, frames, obstacles, last_stamp, t)
                if not run.events or run.events[-1][1] is not sup.state:
                    run.events.append((round(t, 2), sup.state, sup.message))
                if out.request_plan:
                    outcome = service.handle(out.request_id, None, scene.goal.pose, out.tolerance, now_s=t)
                    run.answers.append((outcome.code, outcome.message))
                    plan = outcome.result.plan if outcome.result is not None else None
                    sup.on_plan_answer(None if plan is None else plan.plan_id, t, outcome.message, out.request_id)
                    if plan is not None:
                        sup.on_control_sequence(plan, t, sup.last_target.pose, rod)
                w.set_pusher_velocity(out.velocity)
                t_next = t + CONTROL_PERIOD
                while w.time + 0.5 * w.dt < t_next:
                    w.step()
            w.set_pusher_velocity(np.zeros(3))
            w.advance(0.5)  # the bodies come to rest
            run.truth, run.sim_time = w.body_poses(), w.time
    finally:
        service.close()
    run.result, run.message, run.corrections = sup.result, sup.message, sup.corrections
    run.judged = sup.last_target.pose if sup.last_target is not None else None
    return run


#: m: how far a body at rest may creep in the sim between the frame the goal is judged on and the end of a run
REST_CREEP = 2e-4


def _print_final(run: Run, final: np.ndarray, goal: np.ndarray) -> None:
    dp, da = float(np.hypot(*(final[:2] - goal[:2]))), abs(float(wrap_angle(final[2] - goal[2])))
    judged = np.asarray(run.judged, float)
    print(f"final (ground truth) {final.round(4).tolist()}: {dp * 1e3:.1f} mm, {np.degrees(da):.1f} deg from the "
          f"goal; judged {judged.round(4).tolist()} ({np.hypot(*(judged[:2] - final[:2])) * 1e3:.2f} mm from the "
          f"truth); {run.corrections} correcting plans")


#: ground truth at the end of the failed run (paper_scene3, seed 20), x, y, theta; the fixed bodies as in the file
FAILED_RUN_END = {"target": (0.1763, 0.4173, 0.2899), "cube_3": (0.3064, 0.5015, -0.163),
                  "cube_4": (0.4023, 0.1082, -0.4105)}


def test_a_target_pressed_against_a_fixed_block_and_seen_3mm_inside_it_is_retrieved():
    """Issue 21, closed-loop test (a): the state every replan of the failed run was refused from (``invalid_start:
    ... overlaps the fixed obstacle 'cube_2'``, five in a row, 81 mm from the goal). The camera sees the target
    3 mm inside cube_2 for as long as it touches the block (within 1 mm), and the truth once it is away."""
    scene = load_scene("paper_scene3").with_poses(FAILED_RUN_END)
    block = scene.body("cube_2").polygon()
    seen_into = 0.003

    def perceive(truth):
        pose = np.asarray(truth["target"], float)
        gap_neg, out = sat_penetration(block, scene.target.polygon(pose))  # depth (< 0: apart), direction out
        if gap_neg < -0.001:
            return pose
        return pose - np.r_[(seen_into - gap_neg) * out, 0.0]

    run = closed_loop(scene, perceive, t_max=150.0, seed=0)  # the sweep's budget of a run (issue 21)
    print(f"{run.result}: {run.message}; {run.sim_time:.1f} sim s; answers: "
          + "; ".join(f"{c.value}: {m}" for c, m in run.answers))
    print("\n".join(f"  {t:6.2f} s {state}: {m}" for t, state, m in run.events))
    first_code, first_message = run.answers[0]
    assert first_code is PlanCode.OK and "overlapped the fixed obstacle(s) 'cube_2' by 3.0 mm" in first_message, (
        run.answers[0])
    assert not any(c is PlanCode.INVALID_START for c, _ in run.answers), run.answers
    assert run.result == "success", f"{run.result}: {run.message}"
    final, goal = np.asarray(run.truth["target"]), np.asarray(scene.goal.pose)
    dp, da = float(np.hypot(*(final[:2] - goal[:2]))), abs(float(wrap_angle(final[2] - goal[2])))
    tol = scene.goal.execution_tolerance
    _print_final(run, final, goal)
    assert "measured after the rod stopped" in run.message
    # The goal is judged on a pose taken after the rod stopped, and at the goal (60 mm from cube_2) the camera sees
    # the truth: the run ends within the execution tolerance, up to the bodies' creep at rest in the sim.
    assert dp <= tol.position + REST_CREEP and da <= tol.angle, (dp, da)


def _beside_the_goal(name: str, side: float):
    """Scene ``name`` with the target at its goal's heading, ``side`` m to the left of the goal (perpendicular to
    the goal heading): (the scene, the goal)."""
    scene = load_scene(name)
    goal = np.asarray(scene.goal.pose, float)
    left = np.array([-np.sin(goal[2]), np.cos(goal[2])])
    return scene.with_poses({scene.target.name: (*(goal[:2] + side * left), goal[2])}), goal


@pytest.mark.parametrize("planner_tolerance", [0.0, 0.02], ids=["scene_tolerance", "planner_tolerance_20mm"])
def test_b_a_target_15mm_to_the_side_of_its_goal_arrives_within_the_execution_tolerance(planner_tolerance):
    """Issue 21, closed-loop test (b): paper_scene0 with the target at its goal's heading, 15 mm to the side of
    the goal. Only a lateral push can remove that error; the run must end at the goal within the execution
    tolerance (ground truth), not past it. The camera sees the ground truth. With the planner's goal tolerance
    set to 20 mm (looser than the execution tolerance, 10 mm) the planner answers "already there" (a 1-step
    plan): a correcting request with the tight tolerance then gets the push."""
    scene, goal = _beside_the_goal("paper_scene0", 0.015)
    run = closed_loop(scene, lambda truth: truth[scene.target.name], t_max=150.0, seed=0,
                      position_tolerance=planner_tolerance)
    print(f"{run.result}: {run.message}; {run.sim_time:.1f} sim s; answers: "
          + "; ".join(f"{c.value}: {m}" for c, m in run.answers))
    assert run.result == "success", f"{run.result}: {run.message}"
    final = np.asarray(run.truth[scene.target.name])
    dp, da = float(np.hypot(*(final[:2] - goal[:2]))), abs(float(wrap_angle(final[2] - goal[2])))
    tol = scene.goal.execution_tolerance
    _print_final(run, final, goal)
    assert "measured after the rod stopped" in run.message  # judged on a pose taken with the rod stopped
    assert run.corrections >= 1 or not planner_tolerance  # the 1-step answer was followed by a correcting plan
    assert dp <= tol.position + REST_CREEP and da <= tol.angle, (dp, da)
