"""``ca3p-graph`` on a running sim and planner (separate processes, real DDS): topics with types and type hashes,
TF frames with their parents, the Nav2 action and the services, each with the nodes behind it (marker ``ros``)."""

from __future__ import annotations

import json
import os
import subprocess

import pytest
from ca3p_msgs_py.process import resolve_executable
from ca3p_msgs_py.scene_io import load_scene

from ca3p_msgs_py import names

pytestmark = pytest.mark.ros

TF_MESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
NAV2_ACTION_HASH = "RIHS01_b11d50c914791956069419b8f4ad441e3c66fcfbd9461f8e87110b77dc6febe9"
SCENE = "paper_scene3"


def _graph(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([resolve_executable("ca3p-graph"), *args], capture_output=True, text=True, timeout=120,
                          env=env)


def test_graph_of_a_sim_and_a_planner(processes):
    from ca3p_planner.node import READY_LOG

    processes.start("ca3p-sim-node", name="sim", ros_args=[
        "-p", "renderer:=tiny", "-p", "markers_rate:=0.0", "-p", f"scene_file:={SCENE}", "-p", "camera_rate:=0.0"])
    planner = processes.start("ca3p-planner-node", name="planner", ros_args=["-p", f"scene_file:={SCENE}"])
    assert processes.wait_for_log(planner, READY_LOG, 90.0), processes.logs()

    run = _graph("--wait", "5", "--json")
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    graph = json.loads(run.stdout)
    assert {"/ca3p_sim", "/ca3p_planner"} <= set(graph["nodes"]) and "/ca3p_graph" not in graph["nodes"], graph["nodes"]
    topics = {t["name"]: t for t in graph["topics"]}
    assert topics[names.TF]["types"] == ["tf2_msgs/msg/TFMessage"] and topics[names.TF]["hashes"] == [TF_MESSAGE_HASH]
    assert topics[names.TF]["servers"] == ["/ca3p_sim"]
    state = topics["/" + names.SCENE_STATE]  # the planner listens; no perception runs
    assert state["servers"] == [] and "/ca3p_planner" in state["clients"] and state["hashes"][0].startswith("RIHS01_")
    assert all(h.startswith("RIHS01_") for t in graph["topics"] for h in t["hashes"]), graph["topics"]
    frames = {f["child"]: f for f in graph["frames"]}
    assert frames[names.ROBOT_BASE_FRAME] == {"child": names.ROBOT_BASE_FRAME, "parent": names.WORLD_FRAME,
                                              "static": True, "rate_hz": 0.0}
    for body in load_scene(SCENE).bodies:
        frame = frames[names.ground_truth_frame(body.name)]
        assert frame["parent"] == names.WORLD_FRAME and not frame["static"] and frame["rate_hz"] > 0, frame
    (action,) = [a for a in graph["actions"] if a["name"] == "/compute_path_to_pose"]
    assert action["types"] == ["nav2_msgs/action/ComputePathToPose"] and action["hashes"] == [NAV2_ACTION_HASH]
    assert action["servers"] == ["/ca3p_planner"]
    services = {s["name"]: s for s in graph["services"]}
    assert services["/" + names.PLAN_SERVICE]["types"] == ["nav_msgs/srv/GetPlan"]
    assert services["/" + names.PLAN_SERVICE]["servers"] == ["/ca3p_planner"]
    assert not [s for s in services if s.endswith("/get_parameters") or "/_action/" in s], sorted(services)
    assert graph["hidden"]["services"] >= 14, graph["hidden"]  # 7 per node at least

    text = _graph("--wait", "5", "--all")
    assert text.returncode == 0, text.stderr
    assert "/ca3p_planner/get_parameters" in text.stdout and "/compute_path_to_pose/_action/send_goal" in text.stdout
    assert f"{names.WORLD_FRAME} -> {names.ROBOT_BASE_FRAME}  static" in text.stdout, text.stdout


def test_no_node_found_is_exit_1_saying_so():
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}
    run = _graph("--wait", "1", env=env)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "no other node found in 1 s" in run.stderr


def test_a_wait_of_zero_is_refused():
    run = _graph("--wait", "0")
    assert run.returncode == 2 and "--wait must be > 0 s" in run.stderr, run.stderr
