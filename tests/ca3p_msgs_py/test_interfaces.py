"""The interface packages built at set-up (``ca3p_msgs_py/interfaces/``): upstream's files, upstream's hashes.

``tf2_msgs`` is ros2/geometry2's (branch ``jazzy``), ``nav2_msgs`` is ros-navigation/navigation2's (branch
``jazzy``) reduced to ``action/ComputePathToPose``; every definition file must be byte-identical to
upstream's (its git blob id below), so the RIHS01 type hashes are the ones Jazzy systems publish.
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
INTERFACES = REPO / "ca3p_msgs_py" / "interfaces"
HERE = Path(__file__).resolve().parent

#: git blob ids of upstream's files: geometry2 jazzy 646342c6164e837d69460e3d28e7a025396544f6 (tf2_msgs 0.36.4),
#: navigation2 jazzy f4108e5b1c2bce804a1aa0c7be6673a8eb4a1501 (nav2_msgs 1.3.13)
UPSTREAM_BLOBS = {
    "tf2_msgs/msg/TFMessage.msg": "fda1e4d0985406667d26b7b36cbbedc9bb497074",
    "tf2_msgs/msg/TF2Error.msg": "e737b64698facba33e32f9cb934d336c207b20bc",
    "tf2_msgs/srv/FrameGraph.srv": "568d1965fbcb5c24aeba1006958fb7499f1e37fc",
    "tf2_msgs/action/LookupTransform.action": "27d35d4bbb602ab614a87c6be3e90bcd035363c4",
    "nav2_msgs/action/ComputePathToPose.action": "572a9b5b5a5b59a714ddd90a88da0225f35ba54f",
}
#: what ROS 2 Jazzy systems report for /tf and /tf_static (ros2 topic info -v)
TF_MESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"


def _blob_id(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def _definitions() -> list[str]:
    return sorted(str(p.relative_to(INTERFACES)) for p in INTERFACES.glob("*/*/*")
                  if p.suffix in (".msg", ".srv", ".action"))


def test_definition_files_are_upstreams_byte_for_byte():
    assert _definitions() == sorted(UPSTREAM_BLOBS)
    for rel, blob in UPSTREAM_BLOBS.items():
        assert _blob_id((INTERFACES / rel).read_bytes()) == blob, f"{rel} differs from upstream's"


def test_each_cmakelists_generates_every_definition_file_it_holds():
    for pkg in ("tf2_msgs", "nav2_msgs"):
        text = (INTERFACES / pkg / "CMakeLists.txt").read_text()
        assert f"project({pkg})" in text
        listed = set(re.findall(r'"((?:msg|srv|action)/\w+\.(?:msg|srv|action))"', text))
        assert listed == {r.split("/", 1)[1] for r in UPSTREAM_BLOBS if r.startswith(pkg + "/")}
        assert text.index("venv_python.cmake") < text.index("ament_package()")


def test_colcon_and_rosdep_skip_the_copies():
    """On a system ROS the real tf2_msgs/nav2_msgs come from rosdep; colcon must not build these copies."""
    from catkin_pkg.packages import find_packages
    assert (INTERFACES / "COLCON_IGNORE").exists()
    assert {p.name for p in find_packages(str(REPO)).values()} >= {"ca3p_msgs_py", "ca3p_planner"}
    assert not {"tf2_msgs", "nav2_msgs"} & {p.name for p in find_packages(str(REPO)).values()}


def _generated_hash(share: str, type_name: str) -> str:
    desc = json.loads((Path(sys.prefix) / "share" / share).read_text())
    return next(h["hash_string"] for h in desc["type_hashes"] if h["type_name"] == type_name)


def test_the_built_packages_carry_upstreams_type_hashes():
    assert _generated_hash("tf2_msgs/msg/TFMessage.json", "tf2_msgs/msg/TFMessage") == TF_MESSAGE_HASH
    action_hash = _generated_hash("nav2_msgs/action/ComputePathToPose.json", "nav2_msgs/action/ComputePathToPose")
    assert action_hash.startswith("RIHS01_")
    print(f"nav2_msgs/action/ComputePathToPose {action_hash}")


@pytest.mark.ros
def test_tf_message_hash_over_dds_and_the_action_round_trips_between_processes(processes):
    import rclpy
    from ca3p_msgs_py.ros.qos import LATCHED_QOS
    from geometry_msgs.msg import PoseStamped
    from nav2_msgs.action import ComputePathToPose
    from rclpy.action import ActionClient
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from tf2_msgs.msg import TFMessage

    server = processes.start([sys.executable, str(HERE / "_iface_node.py")], name="iface_node")
    assert processes.wait_for_log(server, "ready", 30.0), processes.logs()
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("ca3p_test_iface_client", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        got = []
        node.create_subscription(TFMessage, "ca3p_test/tf", got.append, LATCHED_QOS)
        client = ActionClient(node, ComputePathToPose, "ca3p_test/compute_path_to_pose")
        deadline = time.monotonic() + 20.0
        while not (got and client.server_is_ready()) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        assert got and client.server_is_ready(), processes.logs()
        (info,) = node.get_publishers_info_by_topic("/ca3p_test/tf")
        assert str(info.topic_type_hash) == TF_MESSAGE_HASH
        (transform,) = got[0].transforms
        assert (transform.header.frame_id, transform.child_frame_id) == ("world", "probe")
        assert transform.transform.translation.x == 0.25

        goal = ComputePathToPose.Goal(planner_id="ca3p", use_start=True)
        goal.start, goal.goal = PoseStamped(), PoseStamped()
        goal.goal.header.frame_id, goal.goal.pose.position.y = "world", 0.45
        send = client.send_goal_async(goal)
        while not send.done() and time.monotonic() < deadline + 20.0:
            ex.spin_once(timeout_sec=0.1)
        handle = send.result()
        assert handle is not None and handle.accepted
        done = handle.get_result_async()
        while not done.done() and time.monotonic() < deadline + 40.0:
            ex.spin_once(timeout_sec=0.1)
        result = done.result().result
        assert result.error_code == ComputePathToPose.Result.NONE and result.error_msg == "ca3p"
        assert [p.pose.position.y for p in result.path.poses] == [0.0, 0.45]
        assert result.path.header.frame_id == "world" and result.planning_time.nanosec == 1000
        client.destroy()
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_set_up_skips_packages_that_import_already(tmp_path):
    """What ``make venv`` runs: with this venv's packages built and unchanged, nothing is rebuilt."""
    import os
    import subprocess

    from ca3p_msgs_py.environment import BOOTSTRAP_GUARD
    env = {k: v for k, v in os.environ.items() if k != BOOTSTRAP_GUARD}
    run = subprocess.run(["sh", str(INTERFACES / "build.sh"), sys.prefix, str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    skipped = [f"interfaces: {p} importable already, not built" for p in ("tf2_msgs", "nav2_msgs")]
    assert run.stdout.splitlines() == skipped
    assert not any(tmp_path.iterdir())
