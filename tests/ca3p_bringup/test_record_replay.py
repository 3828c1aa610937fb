"""Recorder and player as real processes over DDS: record, check the file, kill mid-run, replay."""

import array
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ca3p_bringup.bag_reader import Recording
from ca3p_bringup.benchmark import synthetic_frame
from ca3p_msgs_py.environment import ros_environment
from ca3p_msgs_py.process import clean_shared_memory
from ca3p_msgs_py.testing import ProcessGroup
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

pytestmark = pytest.mark.ros

HERE = Path(__file__).parent
BIN = Path(sys.executable).parent
PUBLISHER = [sys.executable, str(HERE / "_publisher.py")]
SUBSCRIBER = [sys.executable, str(HERE / "_subscriber.py")]
RELIABLE = ("/scene/state", "/diagnostics", "/pusher/cmd_vel", "/plan/control")
BEST_EFFORT = ("/camera/image_raw", "/clock")
ROUNDS = 20


def _sent(proc) -> dict:
    line = next(line for line in proc.log_text().splitlines() if line.startswith("SENT "))
    return json.loads(line[5:])


def _frame_sha(sec: int) -> str:
    return hashlib.sha256(synthetic_frame(sec - 1000).tobytes()).hexdigest()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A recording of the test publisher by a ca3p-record process (stopped with SIGINT)."""
    tmp = tmp_path_factory.mktemp("record")
    path = tmp / "run.mcap"
    with ProcessGroup(log_dir=tmp) as group:
        rec = group.start([str(BIN / "ca3p-record"), "--out", str(path), "--all", "--rescan-period", "0.2"],
                          name="recorder")
        assert group.wait_for_log(rec, "recording to"), group.logs()
        pub = group.start(PUBLISHER + ["--count", str(ROUNDS)], name="publisher")
        assert pub.wait(90) == 0, group.logs()
        sent = _sent(pub)
        code = rec.stop()
        logs = group.logs()
    assert code == 0, logs
    assert "closed " + str(path) in logs
    return path, sent, logs


def test_recording_passes_doctor_and_holds_what_was_sent(recorded):
    path, sent, logs = recorded
    result = subprocess.run([str(BIN / "pymcap-cli"), "doctor", str(path)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    counts, images, decoded_types = {}, [], set()
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, _message, msg in reader.iter_decoded_messages():
            topic = channel.metadata.get("ca3p_original_topic", channel.topic)
            counts[topic] = counts.get(topic, 0) + 1
            decoded_types.add(schema.name)
            if channel.topic == "/camera/image_raw/compressed":
                images.append((msg.header.stamp.sec, msg.format, bytes(msg.data)))
    assert decoded_types == {"sensor_msgs/msg/CompressedImage", "visualization_msgs/msg/MarkerArray",
                             "trajectory_msgs/msg/JointTrajectory", "diagnostic_msgs/msg/DiagnosticArray",
                             "rosgraph_msgs/msg/Clock", "geometry_msgs/msg/TwistStamped"}
    for topic in RELIABLE:  # reliable QoS, the recorder subscribed before the first message: nothing lost
        assert counts.get(topic) == sent[topic], (topic, counts, sent)
    for topic in BEST_EFFORT:  # best effort may drop; with the 16 MB SHM profile it rarely does
        assert 0.8 * sent[topic] <= counts.get(topic, 0) <= sent[topic], (topic, counts, sent)
    # the image channel: image_transport's compressed topic and format, decoding to the original pixels
    from ca3p_bringup.image_codec import decode
    for sec, fmt, data in images:
        assert fmt == "rgb8; png compressed bgr8"
        raw = decode(fmt, data)
        assert (raw.width, raw.height, raw.encoding) == (640, 480, "rgb8")
        assert raw.data == synthetic_frame(sec - 1000).tobytes(), f"frame {sec} differs"
    channel = next(c for c in summary.channels.values() if c.topic == "/camera/image_raw/compressed")
    assert "reliability: best_effort" in channel.metadata["offered_qos_profiles"]
    assert channel.metadata["ca3p_original_topic"] == "/camera/image_raw"
    latched = next(c for c in summary.channels.values() if c.topic == "/plan/control")
    assert "durability: transient_local" in latched.metadata["offered_qos_profiles"]


def test_info_lists_the_topics(recorded):
    path, sent, _ = recorded
    out = subprocess.run([str(BIN / "ca3p-replay"), str(path), "--info"], capture_output=True, text=True,
                         timeout=60, env=ros_environment())
    assert out.returncode == 0, out.stderr
    for topic in ("/camera/image_raw/compressed",) + RELIABLE + ("/clock",):
        assert f"Topic: {topic} " in out.stdout
    assert "sensor_msgs/msg/CompressedImage" in out.stdout and "Duration:" in out.stdout
    line = next(ln for ln in out.stdout.splitlines() if "Topic: /diagnostics " in ln)
    assert f"Count: {sent['/diagnostics']:>6}" in line


def _replay(recording: Path, tmp: Path, extra: list[str]) -> dict:
    out = tmp / "received.json"
    with ProcessGroup(log_dir=tmp) as group:
        sub = group.start(SUBSCRIBER + ["--out", str(out), "--images", "1000", "--seconds", "60"], name="subscriber")
        assert group.wait_for_log(sub, "ready"), group.logs()
        player = group.start([str(BIN / "ca3p-replay"), str(recording), "--wait-for", "/camera/image_raw", "/clock",
                              "--delay", "0.5"] + extra, name="replay")
        assert player.wait(60) == 0, group.logs()
        time.sleep(1.0)  # the last messages in flight
        assert sub.stop(timeout=20) == 0, group.logs()
        logs = group.logs()
    assert out.is_file(), logs
    return json.loads(out.read_text()) | {"logs": logs}


def test_replay_publishes_original_images_and_synthesised_clock(recorded, tmp_path):
    path, sent, _ = recorded
    got = _replay(path, tmp_path, ["--topics", "/camera/image_raw"])  # no /clock selected: synthesised
    images = got["images"]
    n_recorded = sum(1 for _ in Recording(path).iter_messages(topics=["/camera/image_raw/compressed"]))
    assert len(images) >= 0.8 * n_recorded, got["logs"]
    for img in images:
        assert (img["encoding"], img["width"], img["height"], img["step"]) == ("rgb8", 640, 480, 1920)
        assert img["sha256"] == _frame_sha(img["sec"]), f"replayed frame {img['sec']} differs from the original"
    clock = got["clock_ns"]
    info = Recording(path).info()
    assert len(clock) > 10, got["logs"]
    assert all(b > a for a, b in zip(clock, clock[1:])), "synthesised /clock must advance"
    assert info.start_ns <= clock[0] and clock[-1] <= info.end_ns  # the recording's own time line


def test_replay_republishes_the_recorded_clock(recorded, tmp_path):
    path, sent, _ = recorded
    got = _replay(path, tmp_path, ["--rate", "2"])
    clock = got["clock_ns"]
    assert len(clock) >= 0.8 * sent["/clock"], got["logs"]
    assert all(b > a for a, b in zip(clock, clock[1:]))
    assert set(clock) <= {i * 100_000_000 for i in range(ROUNDS)}  # the publisher's values, not log times


def test_sigkill_leaves_a_readable_file(tmp_path):
    path = tmp_path / "killed.mcap"
    with ProcessGroup(log_dir=tmp_path) as group:
        rec = group.start([str(BIN / "ca3p-record"), "--out", str(path), "--topics", "/camera/image_raw",
                           "/diagnostics", "--flush-period", "0.3", "--rescan-period", "0.2"], name="recorder")
        assert group.wait_for_log(rec, "recording to"), group.logs()
        pub = group.start(PUBLISHER + ["--count", "60", "--linger", "0", "--wait-for", "/camera/image_raw",
                                       "/diagnostics"], name="publisher")
        assert group.wait_for_log(pub, "publishing", timeout=60), group.logs()
        deadline = time.monotonic() + 60.0  # under load the recorder codes images slowly: wait for chunks on disk
        while time.monotonic() < deadline and sum(1 for _ in Recording(path).iter_messages()) < 4:
            time.sleep(0.3)
        time.sleep(0.5)
        os.killpg(rec.pid, signal.SIGKILL)
        rec.wait(10)
        assert rec.returncode == -signal.SIGKILL
        logs = group.logs()
    clean_shared_memory()  # what the killed recorder left in /dev/shm
    recording = Recording(path)
    assert not recording.complete, "a killed recorder cannot have written the summary"
    messages = list(recording.iter_messages())
    topics = {ch.topic for _, ch, _ in messages}
    assert topics == {"/camera/image_raw/compressed", "/diagnostics"}, logs
    assert len(messages) >= 4, logs
    from ca3p_bringup.image_codec import decode
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import CompressedImage
    for _, ch, m in messages:
        if ch.topic == "/camera/image_raw/compressed":
            msg = deserialize_message(bytes(m.data), CompressedImage)
            assert decode(msg.format, bytes(msg.data)).data == synthetic_frame(msg.header.stamp.sec - 1000).tobytes()
    info = subprocess.run([str(BIN / "ca3p-replay"), str(path), "--info"], capture_output=True, text=True,
                          timeout=60, env=ros_environment())
    assert info.returncode == 0 and "INCOMPLETE" in info.stdout and "Topic: /diagnostics " in info.stdout, info
    # the plain mcap stream reader also gets every message before the cut
    with open(path, "rb") as f:
        n = 0
        try:
            for record in StreamReader(f).records:
                n += type(record).__name__ == "Message"
        except Exception:  # noqa: BLE001 - the truncated tail
            pass
    assert n == len(messages)


def test_in_process_background_recording(tmp_path):
    """The API the bringup uses: start_recording in this process, a topic that appears later, stop()."""
    import rclpy
    from ca3p_bringup.record_node import start_recording
    from ca3p_msgs_py.ros.qos import RELIABLE_QOS
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import Image

    path = tmp_path / "inproc.mcap"
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        rec = start_recording(path, ["diagnostics", "/depth"], context=context, rescan_period_s=0.1)  # relative name
        node = rclpy.create_node("inproc_publisher", context=context)
        pub = node.create_publisher(DiagnosticArray, "/diagnostics", RELIABLE_QOS)
        depth_pub = node.create_publisher(Image, "/depth", RELIABLE_QOS)
        deadline = time.monotonic() + 20.0
        while min(pub.get_subscription_count(), depth_pub.get_subscription_count()) == 0 \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.get_subscription_count() == 1, "the recorder did not subscribe the topic that appeared"
        time.sleep(0.3)
        depth = np.linspace(0.5, 1.5, 12, dtype=np.float32)  # 32FC1: no PNG form, recorded raw
        depth_msg = Image(height=3, width=4, encoding="32FC1", step=16)
        depth_msg.data = array.array("B", depth.tobytes())
        depth_pub.publish(depth_msg)
        for i in range(5):
            pub.publish(DiagnosticArray(status=[DiagnosticStatus(name="planner", message=str(i))]))
            time.sleep(0.02)
        time.sleep(0.5)
        rec.stop()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    recording = Recording(path)
    assert recording.complete
    from rclpy.serialization import deserialize_message
    got = [deserialize_message(bytes(m.data), DiagnosticArray).status[0].message
           for _, ch, m in recording.iter_messages() if ch.topic == "/diagnostics"]
    assert got == ["0", "1", "2", "3", "4"]
    (raw,) = [deserialize_message(bytes(m.data), Image) for s, ch, m in recording.iter_messages()
              if ch.topic == "/depth" and s.name == "sensor_msgs/msg/Image"]
    assert raw.encoding == "32FC1" and np.array_equal(np.frombuffer(bytes(raw.data), np.float32), depth)


def test_player_loops_in_process(tmp_path):
    """Player through a real node: --loop starts again; the synthesised /clock is the recording's time."""
    import threading

    import rclpy
    from ca3p_bringup.recorder import Recorder
    from ca3p_bringup.replay import Player
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    path = tmp_path / "loop.mcap"
    with Recorder(path) as rec:
        ch = rec.add_channel("/chatter", "std_msgs/msg/String")
        for i in range(3):
            rec.write(ch, serialize_message(String(data=str(i))), 5_000_000_000 + i * 100_000_000)  # 0.1 s apart
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("loop_player", context=context)
        listener = rclpy.create_node("loop_listener", context=context)
        got, clocks = [], []
        listener.create_subscription(String, "/chatter", lambda m: got.append(m.data), 10)
        listener.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
                                     10)
        player = Player(node, Recording(path), rate=2.0, clock_hz=50)
        player.prepare()
        assert player.wait_for_subscribers(["/chatter", "/clock"], 20.0) == []
        stop = threading.Event()
        result = {}
        thread = threading.Thread(target=lambda: result.update(stats=player.play(stop, loop=True)))
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(listener)
        thread.start()
        deadline = time.monotonic() + 20.0
        while len(got) < 7 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        stop.set()
        thread.join(5.0)
        for n in (node, listener):
            n.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert got[:7] == ["0", "1", "2", "0", "1", "2", "0"]
    assert result["stats"].passes >= 2
    assert clocks and all(5_000_000_000 <= c <= 5_200_000_000 for c in clocks)  # the recording's log times
