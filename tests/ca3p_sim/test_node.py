"""The simulation node, headless, in its own process, talked to over DDS (lockstep, no real time)."""

from __future__ import annotations

import pkgutil

import numpy as np
import pytest
from ca3p_msgs_py.testing import spin_until

pytestmark = pytest.mark.ros

CAMERA_RATE = 10.0  # Hz of sim time
PERIOD = 0.04  # lockstep_period (s)


def test_sim_node_clock_camera_command_and_watchdog(tmp_path):
    import rclpy
    from ca3p_msgs_py.codecs.plan_request import twist_command
    from ca3p_msgs_py.codecs.time import time_to_ns
    from ca3p_msgs_py.process import start_node
    from ca3p_msgs_py.ros.qos import qos_for
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, Image, JointState
    from std_srvs.srv import Trigger
    from visualization_msgs.msg import MarkerArray

    from ca3p_msgs_py import names

    args = ["-p", "scene_file:=paper_scene0", "-p", "real_time_factor:=0.0", "-p", "lockstep:=true",
            "-p", f"lockstep_period:={PERIOD}", "-p", "lockstep_wait:=0.5", "-p", f"camera_rate:={CAMERA_RATE}",
            "-p", "camera_width:=160", "-p", "camera_height:=120", "-p", "renderer:=auto",
            "-p", "command_timeout:=0.2"]
    proc = start_node("ca3p-sim-node", name="sim", log_dir=tmp_path, ros_args=args)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("sim_test", context=context)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        got = {"clock": [], "image": [], "info": [], "tip": [], "joints": [], "truth": [], "pose": []}
        node.create_subscription(Clock, names.CLOCK, lambda m: got["clock"].append(time_to_ns(m.clock) * 1e-9),
                                 qos_for(names.CLOCK))
        node.create_subscription(Image, names.CAMERA_IMAGE, lambda m: got["image"].append(m),
                                 qos_for(names.CAMERA_IMAGE))
        node.create_subscription(CameraInfo, names.CAMERA_INFO, lambda m: got["info"].append(m),
                                 qos_for(names.CAMERA_INFO))
        node.create_subscription(PoseStamped, names.ROD_TIP_POSE, lambda m: got["tip"].append(
            (time_to_ns(m.header.stamp) * 1e-9, m.pose.position.x, m.pose.position.y, m.pose.position.z)),
            qos_for(names.ROD_TIP_POSE))
        node.create_subscription(JointState, names.JOINT_STATES, lambda m: got["joints"].append(m),
                                 qos_for(names.JOINT_STATES))
        node.create_subscription(MarkerArray, names.SCENE_GROUND_TRUTH, lambda m: got["truth"].append(m),
                                 qos_for(names.SCENE_GROUND_TRUTH))
        node.create_subscription(PoseStamped, names.CAMERA_POSE, lambda m: got["pose"].append(m),
                                 qos_for(names.CAMERA_POSE))
        cmd = node.create_publisher(TwistStamped, names.PUSHER_COMMAND, qos_for(names.PUSHER_COMMAND))

        # before the first command the lockstep sim runs freely: the clock advances, images come
        assert spin_until(ex, lambda: len(got["image"]) >= 8 and got["clock"] and got["clock"][-1] > 1.0, 60.0), \
            proc.log_text()[-3000:]
        assert spin_until(ex, lambda: all(got[k] for k in ("pose", "tip", "truth", "joints", "info")), 10.0)
        if pkgutil.get_loader("eglRenderer") is not None:  # EGL renders from the node's loop thread
            assert "renderer egl" in proc.log_text()
        clock = np.array(got["clock"])
        assert np.all(np.diff(clock) > 0) and np.min(np.diff(clock)) >= 0.01 - 1e-6  # <= 100 Hz
        img = got["image"][-1]
        assert (img.width, img.height, img.encoding, img.step) == (160, 120, "rgb8", 480)
        assert len(img.data) == 160 * 120 * 3 and np.frombuffer(bytes(img.data), np.uint8).std() > 5
        stamps = np.array([time_to_ns(m.header.stamp) * 1e-9 for m in got["image"]])
        gaps = np.diff(stamps) * CAMERA_RATE  # in camera periods: whole numbers, mostly 1
        assert np.allclose(gaps, np.round(gaps), atol=0.05) and np.min(np.round(gaps)) == 1
        info = got["info"][-1]
        assert info.width == 160 and info.k[0] == pytest.approx(615.0 / 4) and info.header.frame_id == \
            names.CAMERA_OPTICAL_FRAME
        assert got["pose"][-1].header.frame_id == names.WORLD_FRAME
        assert {m.text for m in got["truth"][-1].markers} == {"target", "box_1", "box_2", "box_3"}

        # commands: each allows PERIOD s of sim time; 50 of them at 0.05 m/s move the tip 0.1 m
        assert spin_until(ex, lambda: cmd.get_subscription_count() > 0, 10.0)
        tip0 = np.array(got["tip"][-1][1:])
        for _ in range(50):
            t_before = got["clock"][-1]
            cmd.publish(twist_command((0.05, 0.0, 0.0), stamp_ns=int(t_before * 1e9)))
            spin_until(ex, lambda t=t_before: got["clock"][-1] >= t + PERIOD - 1e-6, 0.4)
        t_cmd = got["clock"][-1]
        spin_until(ex, lambda: got["tip"][-1][0] >= t_cmd - 0.02, 5.0)
        moved = np.array(got["tip"][-1][1:]) - tip0
        assert moved[0] == pytest.approx(0.05 * 50 * PERIOD, abs=0.01)
        assert abs(moved[1]) < 2e-3 and abs(moved[2]) < 2e-3

        # silence: lockstep goes on after 0.5 s wall; the watchdog (0.2 s sim) has stopped the arm
        assert spin_until(ex, lambda: got["clock"][-1] > t_cmd + 1.0, 30.0), proc.log_text()[-3000:]
        spin_until(ex, lambda: got["tip"][-1][0] > t_cmd + 0.6, 10.0)
        tip_a = np.array(got["tip"][-1][1:])
        t_a = got["tip"][-1][0]
        assert spin_until(ex, lambda: got["tip"][-1][0] > t_a + 0.5, 30.0)
        assert np.linalg.norm(np.array(got["tip"][-1][1:]) - tip_a) < 1e-4

        # reset: the tip is back home
        client = node.create_client(Trigger, names.SIM_RESET)
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert spin_until(ex, future.done, 15.0) and future.result().success
        t_reset = got["clock"][-1]
        assert spin_until(ex, lambda: got["tip"][-1][0] > t_reset + 0.1, 30.0)
        assert np.linalg.norm(np.array(got["tip"][-1][1:]) - tip0) < 1e-3
        assert proc.poll() is None, proc.log_text()[-3000:]
    finally:
        rclpy.try_shutdown(context=context)
        code = proc.stop()
    assert code == 0 or not proc.killed, proc.log_text()[-3000:]
