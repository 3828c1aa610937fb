"""ca3p-bringup as a real process with real nodes: clean end on SIGINT, a killed node, a node that never comes up.

Each run starts the sim (camera off, so it is quick) and the planner only; the full retrieval run
(with perception and controller) is the lead's end-to-end test.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from ca3p_bringup.bag_reader import Recording
from ca3p_msgs_py.process import held_shared_memory, lock_held, resolve_executable

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SHM = Path("/dev/shm")
BASE = ["--nodes", "sim,planner", "--camera-rate", "0", "--time-limit", "600", "--ready-timeout", "90",
        "--param", "sim:renderer:=tiny"]


def _shm_locks() -> set[str]:
    return {p.name for p in SHM.glob("fastrtps_*_el")} if SHM.is_dir() else set()


def _start_bringup(processes, out: Path, *extra: str):
    argv = [resolve_executable("ca3p-bringup"), *BASE, "--out", str(out), *extra]
    return processes.start(argv, name="bringup")


def _wait_text(proc, text: str, timeout: float = 120.0) -> None:
    assert proc.wait_for_output(text, timeout), f"{text!r} not in the bringup output:\n{proc.log_text()}"


def _pids(proc) -> dict[str, int]:
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"started (\w+) \(pid (\d+)\)", proc.log_text())}


def _assert_nothing_left(bringup, pids: dict[str, int], shm_before: set[str]) -> None:
    groups = {bringup.pid, *pids.values()}  # every node is the leader of its own process group
    ps = subprocess.run(["ps", "-eo", "pid=,pgid=,stat=,args="], capture_output=True, text=True, check=True).stdout
    left = [line for line in ps.splitlines() if line.split()[1].isdigit() and int(line.split()[1]) in groups
            and not line.split()[2].startswith("Z")]
    assert not left, "processes left behind:\n" + "\n".join(left)
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    stale = [n for n in _shm_locks() - shm_before if (SHM / n).exists() and not lock_held(SHM / n)]
    assert not stale, f"unlocked shared-memory segments left: {stale}"


def test_sigint_ends_everything_cleanly(processes, tmp_path):
    shm_before = _shm_locks()
    out = tmp_path / "run"
    bringup = _start_bringup(processes, out, "--no-record")
    _wait_text(bringup, "goal sent")
    pids = _pids(bringup)
    assert set(pids) == {"sim", "planner"}, bringup.log_text()
    for pid in pids.values():
        os.kill(pid, 0)  # running
    time.sleep(1.0)
    bringup.popen.send_signal(signal.SIGINT)
    assert bringup.wait(60.0) == 130, bringup.log_text()
    _assert_nothing_left(bringup, pids, shm_before)
    s = json.loads((out / "summary.json").read_text())
    assert s["exit_code"] == 130 and s["reason"] == "interrupted" and s["success"] is False
    assert s["recording"] is None and not (out / "run.mcap").exists()
    assert {k: v["pid"] for k, v in s["processes"].items()} == pids
    assert all(Path(p).is_file() for p in s["node_logs"].values())
    # one log per process: no rcl log file (python_<pid>_<time>.log) repeating it beside
    assert sorted(p.name for p in (out / "logs").iterdir()) == ["planner.log", "sim.log"]
    assert s["processes"]["sim"]["exit_code"] == 0, (out / "logs" / "sim.log").read_text()
    # the sim's ground truth reached the monitor: the target was still at its start pose
    start = s["final_poses"]["target"]
    assert start == pytest.approx([0.27, 0.08, 1.570796], abs=2e-3)
    assert (out / "paths.png").is_file()


@pytest.mark.parametrize("victim, node_name, sig", [("planner", "ca3p_planner", signal.SIGKILL),
                                                     ("sim", "ca3p_sim", signal.SIGTERM)])
def test_killed_node_ends_the_set_with_exit_3(processes, tmp_path, victim, node_name, sig):
    """A node killed mid-run, with SIGKILL (no chance to clean up) or SIGTERM (it shuts down on its own): the
    bringup names it, ends the rest, and the recording is complete."""
    shm_before = _shm_locks()
    out = tmp_path / "run"
    bringup = _start_bringup(processes, out, "--record", "run.mcap")
    _wait_text(bringup, "goal sent")
    pids = _pids(bringup)
    assert set(pids) == {"recorder", "sim", "planner"}, bringup.log_text()
    time.sleep(1.5)
    os.kill(pids[victim], sig)
    assert bringup.wait(60.0) == 3, bringup.log_text()
    text = bringup.log_text()
    assert f"node '{victim}' ({node_name}) died during the run (" in text, text
    if sig == signal.SIGKILL:
        assert f"(killed by signal {int(sig)})" in text
    _assert_nothing_left(bringup, pids, shm_before)
    s = json.loads((out / "summary.json").read_text())
    assert s["exit_code"] == 3 and s["reason"] == f"node_died: {victim}"
    rec = Recording(out / "run.mcap")
    assert rec.complete, rec.recovery_error  # the recorder was stopped with SIGINT: footer written
    topics = {}
    for _, channel, _ in rec.iter_messages():
        topics[channel.topic] = topics.get(channel.topic, 0) + 1
    assert topics.get("/goal_pose") == 1, topics
    assert topics.get("/clock", 0) > 50 and topics.get("/sim/scene/ground_truth", 0) > 10, topics


def test_node_that_never_comes_up_exits_4(processes, tmp_path):
    # a configuration whose ready check for the sim wants a topic the sim never offers
    from ca3p_bringup.bringup_config import load_defaults

    cfg = load_defaults()
    cfg["node_specs"]["sim"]["ready"]["publishes"].append("sim/never_published")
    cfg_file = tmp_path / "bringup.yaml"
    cfg_file.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "run"
    argv = [resolve_executable("ca3p-bringup"), "--config", str(cfg_file), "--nodes", "sim", "--camera-rate", "0",
            "--no-record", "--ready-timeout", "8", "--param", "sim:renderer:=tiny", "--out", str(out)]
    bringup = processes.start(argv, name="bringup")
    assert bringup.wait(60.0) == 4, bringup.log_text()
    text = bringup.log_text()
    assert "node 'sim' (ca3p_sim) did not come up within 8 s: missing its publisher of /sim/never_published" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["exit_code"] == 4 and s["reason"] == "not_ready: sim"
    assert s["processes"]["sim"]["exit_code"] == 0  # stopped by the bringup with SIGINT, not left running


def test_sigkill_of_the_bringup_ends_its_nodes_and_closes_the_recording(processes, tmp_path):
    out = tmp_path / "run"
    bringup = _start_bringup(processes, out, "--record", "run.mcap")
    _wait_text(bringup, "goal sent")
    pids = _pids(bringup)
    assert set(pids) == {"recorder", "sim", "planner"}, bringup.log_text()
    time.sleep(1.0)
    bringup.popen.send_signal(signal.SIGKILL)  # no clean-up code runs in the bringup
    assert bringup.wait(10.0) == -signal.SIGKILL
    deadline = time.monotonic() + 30.0
    alive = dict(pids)
    while alive and time.monotonic() < deadline:
        for key, pid in list(alive.items()):
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                del alive[key]
        time.sleep(0.2)
    assert not alive, f"still running 30 s after the bringup was killed: {alive}"
    time.sleep(2.0)  # children of the nodes (the planner's worker) follow their parent out
    ps = subprocess.run(["ps", "-eo", "pid=,pgid=,stat=,args="], capture_output=True, text=True, check=True).stdout
    left = [line for line in ps.splitlines() if int(line.split()[1]) in set(pids.values())
            and not line.split()[2].startswith("Z")]
    assert not left, "processes left in the nodes' groups:\n" + "\n".join(left)
    rec = Recording(out / "run.mcap")
    assert rec.complete, rec.recovery_error  # the recorder got SIGTERM and wrote its summary
    assert any(channel.topic == "/goal_pose" for _, channel, _ in rec.iter_messages(topics=["/goal_pose"]))


def _scene_state_arrives(timeout: float = 20.0) -> bool:
    """Whether a /scene/state message reaches a fresh subscriber in this process within ``timeout`` s."""
    import rclpy
    from ca3p_msgs_py.ros.qos import qos_for
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from visualization_msgs.msg import MarkerArray

    from ca3p_msgs_py import names

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("ca3p_test_scene_sub", context=ctx)
        got = []
        node.create_subscription(MarkerArray, names.SCENE_STATE, got.append, qos_for(names.SCENE_STATE))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + timeout
        while not got and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return bool(got)


def test_the_next_bringup_removes_what_a_killed_one_left_and_keeps_a_live_nodes(processes, tmp_path):
    """A bringup killed with SIGKILL leaves its own Fast DDS segments and ports in /dev/shm (its nodes end
    cleanly through die_with_parent); the next bringup removes them at start and says so, while a node that
    runs meanwhile keeps its files and goes on talking."""
    scene_pub = Path(__file__).resolve().parents[1] / "ca3p_msgs_py" / "_scene_pub.py"
    survivor = processes.start([sys.executable, str(scene_pub), "paper_scene0"], name="survivor")
    assert survivor.wait_for_output("publishing", 30.0), survivor.log_text()
    survivor_started = time.monotonic()
    first = _start_bringup(processes, tmp_path / "first", "--no-record")
    _wait_text(first, "goal sent")
    own = held_shared_memory(first.pid)
    assert any(not p.name.startswith("fastrtps_port") for p in own), f"no segment of the bringup: {own}"
    own_files = own + [p.with_name(p.name[:-3]) for p in own]
    sim = _pids(first)["sim"]
    first.popen.send_signal(signal.SIGKILL)
    assert first.wait(10.0) == -signal.SIGKILL
    segments = [p for p in own_files if p.name.startswith("fastrtps_") and not p.name.startswith("fastrtps_port")
                and not p.name.endswith("_el")]
    assert all(p.exists() for p in segments), "SIGKILL is expected to leave the bringup's own segments"
    assert not any(lock_held(p) for p in own), "a lock of the killed bringup is still held"
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and os.path.exists(f"/proc/{sim}"):
        time.sleep(0.2)
    theirs = held_shared_memory(survivor.pid)
    assert theirs, "the live node holds no Fast DDS lock file"
    time.sleep(max(0.0, 3.0 - (time.monotonic() - survivor_started)))  # its files older than the cleaner's min age

    # (another suite's clean-up on this machine may remove some of them first: so no count of the bringup's here)
    second = _start_bringup(processes, tmp_path / "second", "--no-record")
    _wait_text(second, "stale Fast DDS shared-memory files", 60.0)
    assert re.search(r"\[bringup\] removed \d+ stale Fast DDS shared-memory files \(\d+\.\d MB\)", second.log_text())
    assert not [p for p in segments if p.exists()], "the killed bringup's segments are still there"
    # its ports are gone, or taken again by a live participant (port numbers are reused within a domain)
    assert not [p for p in own if p.name.startswith("fastrtps_port") and p.exists() and not lock_held(p)]
    assert set(theirs) <= set(held_shared_memory(survivor.pid)), "a live node's lock files were touched"
    assert all(p.with_name(p.name[:-3]).exists() for p in theirs), "a live node's segment or port was removed"
    assert survivor.poll() is None and _scene_state_arrives(), survivor.log_text()
    _wait_text(second, "goal sent")
    second.popen.send_signal(signal.SIGINT)
    assert second.wait(60.0) == 130, second.log_text()
    assert survivor.stop() == 0, survivor.log_text()
