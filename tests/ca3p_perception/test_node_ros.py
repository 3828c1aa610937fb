"""Sim node and perception node in separate processes over DDS: the perceived scene matches ground truth."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from ca3p_msgs_py.testing import spin_until

pytestmark = pytest.mark.ros


def test_perceived_scene_matches_sim_ground_truth(tmp_path):
    import rclpy
    from ca3p_msgs_py.codecs.diagnostics import find_status, values_from_status
    from ca3p_msgs_py.codecs.scene_markers import markers_to_scene
    from ca3p_msgs_py.codecs.time import time_to_ns
    from ca3p_msgs_py.process import start_node
    from ca3p_msgs_py.ros.qos import qos_for
    from ca3p_msgs_py.scene_io import load_scene
    from ca3p_perception.node import STATUS_NAME
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Image
    from visualization_msgs.msg import MarkerArray

    from ca3p_msgs_py import names

    scene = load_scene("paper_scene3")  # boxes and polygons, movable and fixed
    sim = start_node("ca3p-sim-node", name="sim", log_dir=tmp_path, ros_args=[
        "-p", "scene_file:=paper_scene3", "-p", "real_time_factor:=0.5", "-p", "camera_rate:=10.0",
        "-p", "renderer:=tiny"])  # egl: the sim node publishes nothing here (reported)
    per = start_node("ca3p-perception-node", name="perception", log_dir=tmp_path, ros_args=[
        "-p", "scene_file:=paper_scene3", "-p", "world_frame_source:=tabletop"])
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("perception_test", context=context)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        got = {"state": [], "truth": [], "diag": [], "image": [], "debug": []}
        node.create_subscription(MarkerArray, names.SCENE_STATE, got["state"].append, qos_for(names.SCENE_STATE))
        node.create_subscription(MarkerArray, names.SCENE_GROUND_TRUTH, got["truth"].append,
                                 qos_for(names.SCENE_GROUND_TRUTH))
        node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, got["diag"].append, qos_for(names.DIAGNOSTICS))
        node.create_subscription(Image, names.CAMERA_IMAGE, lambda m: got["image"].append(time_to_ns(m.header.stamp)),
                                 qos_for(names.CAMERA_IMAGE))
        node.create_subscription(Image, names.PERCEPTION_DEBUG_IMAGE, got["debug"].append,
                                 qos_for(names.PERCEPTION_DEBUG_IMAGE))

        def complete():
            return any(len(m.markers) == len(scene.bodies) for m in got["state"][-3:]) and got["truth"]

        def last_status():
            for d in reversed(got["diag"]):
                st = find_status(d, STATUS_NAME)
                if st is not None:
                    return st.message
            return f"no perception status; {len(got['image'])} images, {len(got['state'])} states"

        assert spin_until(ex, complete, 60.0), (last_status(), per.log_text()[-2000:], sim.log_text()[-1000:])
        assert spin_until(ex, lambda: len(got["state"]) >= 5 and got["debug"] and got["image"], 60.0), (
            f"{len(got['state'])} states, {len(got['debug'])} debug and {len(got['image'])} camera images received",
            per.log_text()[-2000:])
        assert sim.poll() is None and per.poll() is None

        state = got["state"][-1]
        measured = markers_to_scene(state, scene)
        truth = markers_to_scene(got["truth"][-1], scene)
        assert not measured.problems and not measured.unknown_ids
        assert set(measured.bodies) == {b.name for b in scene.bodies}
        pos, yaw = [], []
        for name, m in measured.bodies.items():
            t = truth.bodies[name].pose
            pos.append(1e3 * math.hypot(m.pose[0] - t[0], m.pose[1] - t[1]))
            yaw.append(math.degrees(abs(math.remainder(m.pose[2] - t[2], 2 * math.pi))))
            assert 0.0 < m.confidence <= 1.0
        print(f"perceived vs ground truth: position mm {np.round(pos, 3)}, yaw deg {np.round(yaw, 3)}")
        assert max(pos) < 2.0 and np.mean(pos) < 1.0, pos  # mm
        assert max(yaw) < 1.5 and np.mean(yaw) < 0.5, yaw  # deg
        # every body's stamp is the stamp of an image the sim published
        stamps = {time_to_ns(mk.header.stamp) for mk in state.markers}
        # this test's own image subscription is best effort, KEEP_LAST 1: spin on until it has seen an
        # image at least as new as the state; then every stamp must be one the sim's images carried
        spin_until(ex, lambda: got["image"] and max(got["image"]) >= max(stamps), 10.0)
        image_stamps = set(got["image"])
        assert stamps and max(stamps) <= max(image_stamps) and stamps & image_stamps
        st = next(find_status(d, STATUS_NAME) for d in reversed(got["diag"]) if find_status(d, STATUS_NAME))
        values = values_from_status(st)
        assert values["missing_bodies"] in ("", None) and values["time_per_frame_ms"] > 0
        dbg = got["debug"][-1]
        assert (dbg.width, dbg.height, dbg.encoding) == (640, 480, "rgb8")
    finally:
        rclpy.try_shutdown(context=context)
        code_p = per.stop()
        code_s = sim.stop()
    assert code_p == 0 or not per.killed, per.log_text()[-3000:]
    assert code_s == 0 or not sim.killed, sim.log_text()[-3000:]


def test_node_reports_and_skips_bad_camera_info_corrupt_images_and_keeps_running(tmp_path):
    import array

    import rclpy
    from ca3p_msgs_py.codecs.diagnostics import ERROR, find_status, status_level
    from ca3p_msgs_py.codecs.time import ns_to_time
    from ca3p_msgs_py.process import start_node
    from ca3p_msgs_py.ros.qos import qos_for
    from ca3p_perception.node import STATUS_NAME
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import CameraInfo, Image

    from ca3p_msgs_py import names

    per = start_node("ca3p-perception-node", name="perception", log_dir=tmp_path,
                     ros_args=["-p", "scene_file:=paper_scene0", "-p", "qos_reliable:=false"])
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("perception_bad_input", context=context)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        diags = []
        node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, diags.append, qos_for(names.DIAGNOSTICS))
        img_pub = node.create_publisher(Image, names.CAMERA_IMAGE, qos_for(names.CAMERA_IMAGE))
        info_pub = node.create_publisher(CameraInfo, names.CAMERA_INFO, qos_for(names.CAMERA_INFO))
        assert spin_until(ex, lambda: img_pub.get_subscription_count() > 0 and info_pub.get_subscription_count() > 0,
                     20.0), per.log_text()

        def image(stamp_s: int, data: bytes, w=64, h=48):
            m = Image(width=w, height=h, encoding="rgb8", step=w * 3)
            m.header.stamp = ns_to_time(stamp_s * 1_000_000_000)
            m.data = array.array("B", data)
            return m

        def statuses_for(stamp_s: int):
            out = []
            for d in diags:
                st = find_status(d, STATUS_NAME)
                if st is not None and d.header.stamp.sec == stamp_s:
                    out.append(st)
            return out

        def send_until(stamp_s: int, msg_fn, text: str):
            """Publish until a status for this image stamp contains ``text`` (the first image may
            overtake its CameraInfo); returns that status or the last one seen."""
            end = time.monotonic() + 10.0
            while time.monotonic() < end:
                msg_fn()
                if spin_until(ex, lambda: any(text in st.message for st in statuses_for(stamp_s)), 0.3):
                    return next(st for st in statuses_for(stamp_s) if text in st.message)
            sts = statuses_for(stamp_s)
            return sts[-1] if sts else None

        zero = CameraInfo(width=640, height=480)  # all-zero intrinsics
        st = send_until(1, lambda: (info_pub.publish(zero), img_pub.publish(image(1, bytes(64 * 48 * 3)))), "focal")
        assert st is not None and status_level(st) == ERROR and "focal" in st.message, per.log_text()
        good = CameraInfo(width=64, height=48, k=[60.0, 0.0, 32.0, 0.0, 60.0, 24.0, 0.0, 0.0, 1.0])
        # a truncated image buffer
        st = send_until(2, lambda: (info_pub.publish(good), img_pub.publish(image(2, bytes(100)))), "image.data")
        assert st is not None and status_level(st) == ERROR and "image.data" in st.message, per.log_text()
        st = send_until(3, lambda: img_pub.publish(image(3, b"", 0, 0)), "empty")
        assert st is not None and status_level(st) == ERROR and "empty" in st.message
        # a black image with the default world frame (the reference markers): none in view, no world frame yet
        st = send_until(4, lambda: img_pub.publish(image(4, bytes(64 * 48 * 3))), "no reference marker")
        assert st is not None and status_level(st) == ERROR, per.log_text()
        assert "no reference marker (0, 50, 51, 52) in view: no world frame yet" in st.message, st.message
        assert per.poll() is None, per.log_text()
    finally:
        rclpy.try_shutdown(context=context)
        code = per.stop()
    assert code == 0 or not per.killed, per.log_text()[-3000:]


def test_node_takes_compressed_images_once_per_frame(tmp_path):
    """``camera/image_raw/compressed`` (image_transport's topic, what a bag holds) is processed like the raw
    topic; a frame that comes on both is processed once; a payload that does not decode is reported."""
    import array

    import cv2
    import numpy as np
    import rclpy
    from ca3p_msgs_py.codecs.diagnostics import ERROR, find_status, status_level
    from ca3p_msgs_py.codecs.time import ns_to_time
    from ca3p_msgs_py.process import start_node
    from ca3p_msgs_py.ros.qos import RELIABLE_QOS, qos_for
    from ca3p_perception.node import STATUS_NAME
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image

    from ca3p_msgs_py import names

    per = start_node("ca3p-perception-node", name="perception", log_dir=tmp_path,
                     ros_args=["-p", "scene_file:=paper_scene0", "-p", "qos_reliable:=true"])
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("perception_compressed", context=context)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        diags = []
        node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, diags.append, qos_for(names.DIAGNOSTICS))
        raw_pub = node.create_publisher(Image, names.CAMERA_IMAGE, RELIABLE_QOS)
        png_pub = node.create_publisher(CompressedImage, names.CAMERA_IMAGE + "/compressed", RELIABLE_QOS)
        info_pub = node.create_publisher(CameraInfo, names.CAMERA_INFO, RELIABLE_QOS)
        assert spin_until(ex, lambda: min(p.get_subscription_count() for p in (raw_pub, png_pub, info_pub)) > 0,
                          20.0), per.log_text()
        info = CameraInfo(width=64, height=48, k=[60.0, 0.0, 32.0, 0.0, 60.0, 24.0, 0.0, 0.0, 1.0])
        grey = np.full((48, 64, 3), 90, np.uint8)
        png = cv2.imencode(".png", grey)[1].tobytes()

        def raw(stamp_s: int):
            m = Image(width=64, height=48, encoding="rgb8", step=64 * 3)
            m.header.stamp = ns_to_time(stamp_s * 1_000_000_000)
            m.data = array.array("B", grey.tobytes())
            return m

        def compressed(stamp_s: int, data: bytes = png):
            m = CompressedImage(format="rgb8; png compressed bgr8")
            m.header.stamp = ns_to_time(stamp_s * 1_000_000_000)
            m.data = array.array("B", data)
            return m

        def statuses(stamp_s: int, processed: bool | None = None):
            out = [st for d in diags if d.header.stamp.sec == stamp_s
                   for st in [find_status(d, STATUS_NAME)] if st is not None]
            if processed is not None:
                out = [st for st in out if any(kv.key == "time_per_frame_ms" for kv in st.values) == processed]
            return out

        def send_until(stamp_s: int, publish, processed: bool = True):
            end = time.monotonic() + 15.0
            while time.monotonic() < end:
                info_pub.publish(info)
                publish()
                if spin_until(ex, lambda: statuses(stamp_s, processed), 0.3):
                    return statuses(stamp_s, processed)[0]
            return None

        assert send_until(1, lambda: png_pub.publish(compressed(1))) is not None, per.log_text()
        assert send_until(2, lambda: raw_pub.publish(raw(2))) is not None, per.log_text()
        for _ in range(3):  # frame 2 again, on the other transport: already used
            png_pub.publish(compressed(2))
            spin_until(ex, lambda: False, 0.2)
        assert send_until(3, lambda: png_pub.publish(compressed(3))) is not None, per.log_text()
        assert len(statuses(2, processed=True)) == 1, [st.message for st in statuses(2)]
        st = send_until(4, lambda: png_pub.publish(compressed(4, b"not a png")), processed=False)
        assert st is not None and status_level(st) == ERROR and "does not decode" in st.message, per.log_text()
        assert per.poll() is None, per.log_text()
    finally:
        rclpy.try_shutdown(context=context)
        code = per.stop()
    assert code == 0 or not per.killed, per.log_text()[-3000:]
