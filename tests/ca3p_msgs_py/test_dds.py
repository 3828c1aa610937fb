"""Over real DDS between processes started with the process helper (marker ``ros``)."""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import pytest
from ca3p_msgs_py.codecs.scene_markers import markers_to_scene
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.testing import ProcessGroup

from ca3p_msgs_py import names

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _scene_pub import moved_scene  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture
def group(tmp_path):
    with ProcessGroup(log_dir=tmp_path) as g:
        yield g


def test_scene_state_published_by_one_process_is_received_equal_in_another(group):
    import rclpy
    from ca3p_msgs_py.ros.qos import qos_for
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from visualization_msgs.msg import MarkerArray

    pub = group.start([sys.executable, str(HERE / "_scene_pub.py"), "ur5_tabletop"], name="scene_pub")
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("ca3p_test_scene_sub", context=ctx)
        got = []
        node.create_subscription(MarkerArray, names.SCENE_STATE, got.append, qos_for(names.SCENE_STATE))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 20.0
        while not got and time.monotonic() < deadline and pub.poll() is None:
            ex.spin_once(timeout_sec=0.1)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    assert got, f"no scene state within 20 s\n{group.logs()}"
    template = load_scene("ur5_tabletop")
    expected, stamps, conf = moved_scene("ur5_tabletop")
    out = markers_to_scene(got[0], template)
    assert out.problems == [] and out.unknown_ids == []
    assert set(out.bodies) == set(stamps)  # the never-measured body is left out
    for name, m in out.bodies.items():
        pose = expected.body(name).pose
        assert m.pose[:2] == pytest.approx(pose[:2], abs=1e-15)
        assert float(wrap_angle(m.pose[2] - pose[2])) == pytest.approx(0.0, abs=1e-12)
        assert m.stamp_ns == stamps[name] and m.confidence == conf[name]  # multiples of 1/8: exact in float32
    code = pub.stop()
    assert code == 0 and "stopped cleanly" in pub.log_text(), group.logs()


def test_fastdds_profile_carries_640x480_rgb8_at_30hz_between_processes(group):
    script = str(HERE / "_image_stream.py")
    sub = group.start([sys.executable, script, "sub", "30", "30"], name="image_sub")
    assert group.wait_for_log(sub, "subscribed"), group.logs()
    pub = group.start([sys.executable, script, "pub", "30"], name="image_pub")
    sub.wait(60)
    pub.wait(30)
    found = re.search(r"received (\d+) intact (\d+)", sub.log_text())
    assert found, group.logs()
    received, intact = int(found[1]), int(found[2])
    assert received >= 27 and intact == received, group.logs()
