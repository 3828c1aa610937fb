"""End to end: ``ca3p-bringup`` retrieves the target on a paper scene with perception in the loop, records
the run, and perception run again on the recording's replay reproduces the recorded scene states.

Record (13 Dec 2026, this 2-core machine): since ``stale_time`` became 3 s (commit 9f81aad), 9 of 10 runs passed
(76-96 s wall, 38.5-41 sim s to the goal, no replan); the failure (a tracking error carried the target 22 mm out
of the workspace, and the planner refused that start) led to ``start_workspace_tolerance`` 5 cm (61c446e), and
all 5 runs since passed. With the old 1 s it passed 4 of 5 (the rod hides the target's marker while it pushes
a face on the camera's side, 1.5-3.4 s in one push of this plan).

14 Dec: with the planner's near-goal sampling the plan is shorter (no face switch; it pushes box_2 ahead past the
workspace edge) and the last segment ends 4.5-8.6 mm from the goal (10 mm tolerance), under box_2. Replans from
there drew samples for 50 s with the tree stuck at its root (one fresh-clone run passed at its third request, a
sweep run timed out); since a search that cannot grow ends at once (0b8f304), 6 of 6 runs passed (5 alone, 1 in a
fresh-clone ``make test``): 17.8-30.3 sim s to the goal, one replan each, 52-64 s wall alone, 2.7-8.3 mm off.

One bringup run (sim, perception, planner, controller and the recorder, each its own process) on
:data:`SCENE` with seed :data:`SEED`, the camera at :data:`CAMERA_RATE` Hz of sim time and real-time
factor 1; the controller plans and tracks on perception's ``/scene/state`` (the default). Checks:

1. exit code 0 (the camera ran at 10-15 Hz of sim time and the sim no faster than real time: from
   the recorded CameraInfo stamps and ``/clock``), and the target's last ground-truth pose in the
   recording (``/sim/scene/ground_truth``, not only the bringup's own judgement) within the scene's
   ``goal.execution_tolerance``;
2. the recording passes ``pymcap-cli doctor`` (exit code 0) and holds at most
   :data:`~ca3p_bringup.record_node.MAX_RECORDING_BYTES_PER_FRAME` bytes per recorded camera image
   (the whole file over the number of ``/camera/image_raw/compressed`` messages: what the run recorded,
   not how fast the machine ran it);
3. it reads back (:class:`~ca3p_bringup.bag_reader.Recording`) with the planned topics (``/plan/path``,
   ``/plan/control``) and the executed ones (``/pusher/cmd_vel``, ``/sim/scene/ground_truth``,
   ``/scene/state``), and the recorded plan decodes to a path that ends within the goal tolerance;
4. ``ca3p-replay run.mcap --topics /camera/image_raw /camera/camera_info /clock --rate 1`` into a fresh
   ``ca3p-perception-node`` (``use_sim_time``, the bringup's parameters) whose ``scene/state`` a second
   ``ca3p-record`` records: at least :data:`MIN_MATCHED_FRAMES` image stamps appear in both, and at
   each every body measured in that frame has the same pose within :data:`POSE_TOL_M` /
   :data:`POSE_TOL_DEG` for at least :data:`POSE_OK_FRACTION` of them; and where a body's last
   :data:`SAME_HISTORY_UPDATES` accepted measurements came from the same images in both runs (at least
   :data:`MIN_SAME_HISTORY_PAIRS` pairs), its two poses agree within :data:`SAME_HISTORY_TOL`, every one.
   Perception is deterministic per image, but its tracking filter makes a frame's output depend on the
   frames before it: a frame one of the two runs dropped (e.g. before its first CameraInfo) moves the next
   estimates a little, and since the filter forgets by a factor of about 0.39 per update, after 30 equal updates
   what is left is rounding (up to 7e-16 seen; an exact-equality fraction, 46-90 % by the run's load, is no
   bound: one extra frame at the start leaves ulp-sized differences for the whole run).

The debug image is switched off (``perception:publish_debug_image:=false``): it doubles the
recording and costs perception CPU, and nothing here reads it.
"""

from __future__ import annotations

import json
import math
import subprocess
import time
from pathlib import Path

import pytest
from ca3p_bringup.bag_reader import Recording
from ca3p_bringup.bringup_config import node_launch, parse_command_line
from ca3p_bringup.record_node import MAX_RECORDING_BYTES_PER_FRAME
from ca3p_msgs_py.process import resolve_executable
from ca3p_msgs_py.scene_io import load_scene

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SCENE = "paper_scene0"
SEED = 0
CAMERA_RATE = 15.0  # Hz of sim time
#: sim s from the goal. Measured with seed 0 on 13 Dec: the target at the goal after 28-86 s (0-5 replans,
#: each 5-20 s of planning); the limit leaves room for two replans that time out (50 s each).
TIME_LIMIT = 240.0
BRINGUP_WALL_TIMEOUT = 600.0  # s; the bringup's own limits (ready 90 s wall, TIME_LIMIT sim) end it before
MIN_MATCHED_FRAMES = 100  # image stamps in both the recording and the replay's perception output
MIN_MATCHED_FRACTION = 0.9  # of the recorded scene states
POSE_TOL_M = 0.5e-3
POSE_TOL_DEG = 0.2
POSE_OK_FRACTION = 0.95  # of the matched (frame, body) pairs within POSE_TOL_*
REPLAY_RATE = 1.0  # log time is sim time: the replay runs at the recorded sim's pace
SAME_HISTORY_UPDATES = 30  # equal accepted measurements before a pair is compared to SAME_HISTORY_TOL
SAME_HISTORY_TOL = 1e-9  # m and rad: the images' poses, rounding aside (what a lossy replay or a changed input breaks)
MIN_SAME_HISTORY_PAIRS = 100  # of ~1,600 pairs in a run; 1,040-1,420 have a matched history (a quiet and a loaded run)

PLANNED = ["/plan/path", "/plan/control"]
EXECUTED = ["/pusher/cmd_vel", "/sim/scene/ground_truth", "/scene/state"]
BRINGUP_ARGS = ["--scene", SCENE, "--seed", str(SEED), "--headless", "--camera-rate", f"{CAMERA_RATE:g}",
                "--rtf", "1", "--time-limit", f"{TIME_LIMIT:g}", "--param", "perception:publish_debug_image:=false"]


def _deserialize(recording: Recording, topic: str):
    """``(publish time ns, message)`` of ``topic``: the DDS source time (wall), where log time is sim time."""
    from ca3p_bringup.replay import _import_type
    from rclpy.serialization import deserialize_message

    out = []
    for schema, _channel, message in recording.iter_messages(topics=[topic]):
        name = schema.name if schema.name.count("/") == 2 else schema.name.replace("/", "/msg/")
        out.append((message.publish_time, deserialize_message(bytes(message.data), _import_type(name))))
    return out


def _scene_states(recording: Recording, scene) -> list[dict]:
    """Every recorded ``/scene/state`` in order, decoded: ``{body name: measurement}`` (pose, stamp_ns)."""
    from ca3p_msgs_py.codecs.scene_markers import markers_to_scene

    return [markers_to_scene(msg, scene).bodies for _t, msg in _deserialize(recording, "/scene/state")]


def _frames(states: list[dict]) -> dict[int, dict[str, tuple[float, float, float]]]:
    """Scene states (:func:`_scene_states`) by image stamp (ns): the bodies measured in that image (marker stamp =
    the newest)."""
    frames = {}
    for bodies in states:
        if not bodies:
            continue
        stamp = max(b.stamp_ns for b in bodies.values())
        frames[stamp] = {n: b.pose for n, b in bodies.items() if b.stamp_ns == stamp}
    return frames


def _update_history(states: list[dict]) -> dict[str, dict[int, tuple[int, ...]]]:
    """Per body, the image stamp (ns) of each accepted measurement -> the :data:`SAME_HISTORY_UPDATES` stamps
    before it and itself, from the scene states (a body's stamp changes when perception takes a new measurement)."""
    stamps: dict[str, list[int]] = {}
    for bodies in states:
        for name, body in bodies.items():
            seq = stamps.setdefault(name, [])
            if not seq or seq[-1] != body.stamp_ns:
                seq.append(body.stamp_ns)
    return {name: {s: tuple(seq[max(0, i - SAME_HISTORY_UPDATES):i + 1]) for i, s in enumerate(seq)}
            for name, seq in stamps.items()}


def _angle_deg(a: float, b: float) -> float:
    return abs(math.degrees(math.atan2(math.sin(a - b), math.cos(a - b))))


def _run_bringup(processes, out: Path) -> int:
    argv = [resolve_executable("ca3p-bringup"), *BRINGUP_ARGS, "--out", str(out)]
    proc = processes.start(argv, name="bringup")
    try:
        return proc.wait(BRINGUP_WALL_TIMEOUT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"ca3p-bringup still running after {BRINGUP_WALL_TIMEOUT} s:\n{proc.log_text()[-4000:]}")


def _replay_perception(processes, run_mcap: Path, out: Path, bringup_args: list[str]) -> Path:
    """Perception (the bringup's command line and parameters) on the replayed camera; its scene/state recorded."""
    cfg = parse_command_line(bringup_args + ["--out", str(out)])
    launch = node_launch(cfg, "perception")
    assert ("-p", "use_sim_time:=true") in zip(launch.ros_args, launch.ros_args[1:])
    perception = processes.start(launch.argv, name="replay_perception", ros_args=launch.ros_args)
    states = out / "replay_states.mcap"
    recorder = processes.start([resolve_executable("ca3p-record"), "--out", str(states), "--topics", "/scene/state"],
                               name="replay_recorder")
    assert recorder.wait_for_output("subscribed /scene/state", 30.0), recorder.log_text()
    replay = processes.start([resolve_executable("ca3p-replay"), str(run_mcap), "--topics", "/camera/image_raw",
                              "/camera/camera_info", "/clock", "--wait-for", "/camera/image_raw",
                              "/camera/camera_info", "/clock", "--delay", "1.0", "--rate", f"{REPLAY_RATE:g}"],
                             name="replay")
    try:
        code = replay.wait(180.0)
    except subprocess.TimeoutExpired:
        pytest.fail(f"ca3p-replay did not finish in 180 s:\n{replay.log_text()}")
    assert code == 0, replay.log_text()
    assert "no subscriber" not in replay.log_text(), replay.log_text()
    assert perception.poll() is None, perception.log_text()
    time.sleep(1.0)  # the last scene states reach the recorder
    assert perception.stop() == 0, perception.log_text()
    assert recorder.stop() == 0, recorder.log_text()
    return states


def test_bringup_retrieves_target_records_and_replays(processes, tmp_path):
    out = tmp_path / "run"
    code = _run_bringup(processes, out)
    check_run(processes, load_scene(SCENE), out, code, BRINGUP_ARGS)


def check_run(processes, scene, out: Path, code: int, bringup_args: list[str]) -> None:
    """The checks of the module docstring on the bringup run in ``out`` (its exit code ``code``)."""
    summary_path = out / "summary.json"
    assert summary_path.is_file(), processes.logs()[-4000:]
    summary = json.loads(summary_path.read_text())
    logs = "\n".join(f"--- {k}\n" + Path(p).read_text(errors="replace")[-1500:]
                     for k, p in summary.get("node_logs", {}).items() if Path(p).is_file())
    assert code == 0, f"exit {code}: {summary.get('reason')}: {summary.get('message')}\n{logs}"
    assert summary["success"] is True and summary["reason"] == "goal_reached"
    assert summary["controller_result"] == "success"  # the controller finished (rod retreated), not mid-plan
    # a clean stop: no node publishes into a context Ctrl-C already shut down, none needed SIGKILL
    for name, log in summary.get("node_logs", {}).items():
        assert "context is invalid" not in Path(log).read_text(errors="replace"), f"{name} at exit:\n{logs}"
    assert not [k for k, p in summary["processes"].items() if p["killed"]], summary["processes"]
    # every process's CPU over the run, the bringup's own included, and its rate per sim second
    cpu = summary["cpu"]
    assert set(cpu["per_process_s"]) == {*summary["processes"], "bringup"}, cpu
    assert all(v > 0 for v in cpu["per_process_s"].values()), cpu
    assert cpu["sim_s"] >= summary["time_to_goal_s"] and cpu["cpu_per_sim_s"] > 0, cpu

    # 1. the target within the execution tolerance: the summary and the recorded ground truth
    tol = scene.goal.execution_tolerance
    gx, gy, gth = scene.goal.pose
    assert summary["final_position_error_m"] <= tol.position
    assert summary["final_angle_error_rad"] <= tol.angle
    run_mcap = Path(summary["recording"])
    rec = Recording(run_mcap)
    assert rec.complete, "the recording has no summary section (recorder not closed cleanly)"
    from ca3p_msgs_py.codecs.scene_markers import markers_to_scene

    truth = _deserialize(rec, "/sim/scene/ground_truth")
    assert truth, "no ground truth recorded"
    x, y, th = markers_to_scene(truth[-1][1], scene).bodies[scene.target.name].pose
    assert math.hypot(x - gx, y - gy) <= tol.position, (x, y, th)
    assert _angle_deg(th, gth) <= math.degrees(tol.angle), (x, y, th)
    start = markers_to_scene(truth[0][1], scene).bodies[scene.target.name].pose
    assert math.hypot(start[0] - gx, start[1] - gy) > 0.1, "the target started at the goal: nothing was tested"

    # 2. a valid MCAP file of bounded size
    doctor = subprocess.run([resolve_executable("pymcap-cli"), "doctor", str(run_mcap)], capture_output=True,
                            text=True, timeout=120)
    assert doctor.returncode == 0, doctor.stdout[-3000:] + doctor.stderr[-3000:]
    ticks = [(t * 1e-9, m.clock.sec + m.clock.nanosec * 1e-9) for t, m in _deserialize(rec, "/clock")]
    sim_minutes = (ticks[-1][1] - ticks[0][1]) / 60.0
    assert ticks[-1][1] - ticks[0][1] <= 1.02 * (ticks[-1][0] - ticks[0][0]), "sim faster than real time"
    info_stamps = sorted({m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                          for _t, m in _deserialize(rec, "/camera/camera_info")})
    rate = (len(info_stamps) - 1) / (info_stamps[-1] - info_stamps[0])
    assert 10.0 <= rate <= CAMERA_RATE * 1.05, f"camera at {rate:.2f} Hz of sim time (recorded CameraInfo stamps)"
    assert sim_minutes > summary["time_to_goal_s"] / 60.0
    image_sizes = [len(m.data) for _s, _c, m in rec.iter_messages(topics=["/camera/image_raw/compressed"])]
    file_bytes = run_mcap.stat().st_size
    assert image_sizes, "no camera image recorded"
    per_frame = file_bytes / len(image_sizes)
    size_note = (f"{file_bytes / 1e6:.1f} MB, {len(image_sizes)} images ({sum(image_sizes) / 1e6:.1f} MB of PNG, "
                 f"{min(image_sizes)}-{max(image_sizes)} B each), {sim_minutes * 60:.1f} sim s: "
                 f"{per_frame:.0f} B per image")
    assert per_frame <= MAX_RECORDING_BYTES_PER_FRAME, f"{size_note} > {MAX_RECORDING_BYTES_PER_FRAME}"

    # 3. planned and executed topics read back
    info = rec.info()
    counts = {c.topic: c.count for c in info.channels}
    for topic in PLANNED + EXECUTED + ["/camera/image_raw/compressed", "/goal_pose"]:
        assert counts.get(topic, 0) > 0, f"{topic} not in the recording: {counts}"
    assert counts["/pusher/cmd_vel"] > 50 and counts["/sim/scene/ground_truth"] > 100
    from ca3p_msgs_py.codecs.plan_msgs import path_to_poses, trajectory_to_plan

    _t, path = _deserialize(rec, "/plan/path")[-1]
    _plan_id, poses = path_to_poses(path)
    _t, traj = _deserialize(rec, "/plan/control")[-1]
    plan = trajectory_to_plan(traj, scene=scene)
    assert len(plan.steps) == len(poses) >= 2
    px, py, _pth = poses[-1][1]
    assert math.hypot(px - gx, py - gy) <= scene.goal.tolerance.position + 1e-6

    # 4. perception on the replay reproduces the recorded scene states
    states = _scene_states(rec, scene)
    recorded = _frames(states)
    assert len(recorded) > MIN_MATCHED_FRAMES
    replay_states = _scene_states(Recording(_replay_perception(processes, run_mcap, out, bringup_args)), scene)
    replayed = _frames(replay_states)
    history = (_update_history(states), _update_history(replay_states))
    common = sorted(set(recorded) & set(replayed))
    assert len(common) >= max(MIN_MATCHED_FRAMES, MIN_MATCHED_FRACTION * len(recorded)), \
        f"{len(common)} matched image stamps of {len(recorded)} recorded, {len(replayed)} replayed"
    pairs, bad, same_history, diverged = 0, [], 0, []
    for stamp in common:
        for name in set(recorded[stamp]) & set(replayed[stamp]):
            (ax, ay, ath), (bx, by, bth) = recorded[stamp][name], replayed[stamp][name]
            d, a = math.hypot(ax - bx, ay - by), _angle_deg(ath, bth)
            pairs += 1
            if d > POSE_TOL_M or a > POSE_TOL_DEG:
                bad.append((stamp, name, round(d * 1e3, 3), round(a, 3)))
            before = history[0][name][stamp]
            if len(before) > SAME_HISTORY_UPDATES and before == history[1][name].get(stamp):
                same_history += 1
                if d > SAME_HISTORY_TOL or math.radians(a) > SAME_HISTORY_TOL:
                    diverged.append((stamp, name, d, math.radians(a)))
    assert pairs >= len(common), f"{pairs} (frame, body) pairs in {len(common)} frames"
    assert len(bad) <= (1 - POSE_OK_FRACTION) * pairs, f"{len(bad)} of {pairs} off (stamp, body, mm, deg): {bad[:20]}"
    assert same_history >= MIN_SAME_HISTORY_PAIRS, f"{same_history} of {pairs} pairs with the same last updates"
    assert not diverged, \
        f"{len(diverged)} of {same_history} pairs from the same images differ (stamp, body, m, rad): {diverged[:20]}"
