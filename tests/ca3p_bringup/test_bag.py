"""A run folder is a rosbag2 bag: ``metadata.yaml`` beside ``run.mcap``, read by ``rosbags`` (PyPI); the replay
of a real recording at rate 1 delivers every camera frame; perception's own count in ``ca3p-replay-bench``.

The recording is a real run: ``ca3p-bringup`` with the sim and perception (no planner, no controller: the run
ends at its time limit, exit code 1), the camera at 15 Hz of sim time, the recorder its own process.
"""

from __future__ import annotations

import json
import os
import re
import signal
import struct
import sys
import time
from pathlib import Path

import pytest
import yaml
from ca3p_bringup.bag_reader import Recording
from ca3p_bringup.qos_yaml import profiles_from_yaml
from ca3p_msgs_py.process import resolve_executable

pytestmark = [pytest.mark.ros, pytest.mark.slow]

HERE = Path(__file__).parent
SUBSCRIBER = [sys.executable, str(HERE / "_subscriber.py")]
RUN_ARGS = ["--scene", "paper_scene0", "--nodes", "sim,perception", "--camera-rate", "15", "--time-limit", "6",
            "--param", "perception:publish_debug_image:=false"]
IMAGE = "/camera/image_raw"
CAMERA = [IMAGE, "/camera/camera_info", "/clock"]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A bringup run's output folder (sim + perception, 6 sim s)."""
    from ca3p_msgs_py.testing import ProcessGroup

    out = tmp_path_factory.mktemp("bag") / "run"
    with ProcessGroup(log_dir=out.parent) as group:
        bringup = group.start([resolve_executable("ca3p-bringup"), *RUN_ARGS, "--out", str(out)], name="bringup")
        code = bringup.wait(300)
        log = bringup.log_text()
    assert code == 1 and "time limit" in log, log[-3000:]  # the run's own end: no controller to reach the goal
    return out


def _metadata(folder: Path) -> dict:
    return yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def _read_with_rosbags(folder: Path) -> tuple[dict[str, int], int, dict]:
    """Every message of the bag deserialized by rosbags: (count per topic, decode errors, reader figures)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    counts, errors = {}, 0
    with Reader(folder) as reader:
        for c in reader.connections:  # types the store lacks, from the bag's own schemas
            if c.msgtype not in store.types and c.msgdef.data:
                store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        for connection, _t, raw in reader.messages():
            try:
                store.deserialize_cdr(raw, connection.msgtype)
            except Exception:  # noqa: BLE001 - counted: the assertion is on the count
                errors += 1
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
        figures = {"message_count": reader.message_count, "start_time": reader.start_time,
                   "duration": reader.duration, "topics": set(reader.topics)}
    return counts, errors, figures


def test_run_folder_is_a_rosbag2_bag_rosbags_reads(run_folder):
    md = _metadata(run_folder)
    assert md["version"] == 9 and md["storage_identifier"] == "mcap" and md["ros_distro"] == "jazzy"
    assert md["relative_file_paths"] == ["run.mcap"] and (run_folder / "run.mcap").is_file()
    assert md["compression_format"] == "" and md["compression_mode"] == ""
    assert md["custom_data"]["log_time"] == "sim" and md["custom_data"]["ca3p_complete"] == "true"
    (file_info,) = md["files"]
    assert file_info["path"] == "run.mcap" and file_info["message_count"] == md["message_count"]
    assert file_info["duration"] == md["duration"] and file_info["starting_time"] == md["starting_time"]
    topics = {t["topic_metadata"]["name"]: t for t in md["topics_with_message_count"]}
    assert {IMAGE + "/compressed", "/camera/camera_info", "/clock", "/scene/state"} <= set(topics)
    assert md["message_count"] == sum(t["message_count"] for t in topics.values())

    # the MCAP file agrees: counts, times, QoS and type hash per channel
    info = Recording(run_folder / "run.mcap").info(check_images=False)
    assert md["message_count"] == info.message_count > 0
    assert md["starting_time"]["nanoseconds_since_epoch"] == info.start_ns
    assert md["duration"]["nanoseconds"] == info.end_ns - info.start_ns
    for c in info.channels:
        meta = topics[c.topic]["topic_metadata"]
        assert (meta["type"], meta["serialization_format"], topics[c.topic]["message_count"]) == \
               (c.type_name, "cdr", c.count), c.topic
        assert meta["type_description_hash"] == c.metadata["topic_type_hash"]
        assert meta["type_description_hash"].startswith("RIHS01_")
        # version 9: a YAML sequence of named policies, the same profiles as the channel's string
        assert isinstance(meta["offered_qos_profiles"], list) and meta["offered_qos_profiles"]
        assert profiles_from_yaml(yaml.safe_dump(meta["offered_qos_profiles"])) == \
               profiles_from_yaml(c.metadata["offered_qos_profiles"]), c.topic
    image_qos = topics[IMAGE + "/compressed"]["topic_metadata"]["offered_qos_profiles"][0]
    assert image_qos["reliability"] == "best_effort"  # the sim camera's offer, as recorded

    # log time is sim time: a recorded /clock message is logged at (about) the time it carries
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    ticks = [(m.log_time, deserialize_message(bytes(m.data), Clock).clock)
             for _s, _c, m in Recording(run_folder / "run.mcap").iter_messages(topics=["/clock"])]
    assert len(ticks) > 100
    off = [abs(t - (c.sec * 1_000_000_000 + c.nanosec)) for t, c in ticks]
    assert sorted(off)[len(off) // 2] < 100_000_000, off[:10]  # median under 0.1 s (wall time: 1.8e18 ns off)

    counts, errors, figures = _read_with_rosbags(run_folder)
    assert errors == 0
    assert counts == {n: t["message_count"] for n, t in topics.items() if t["message_count"]}
    assert figures["message_count"] == md["message_count"] == sum(counts.values())
    assert figures["start_time"] == md["starting_time"]["nanoseconds_since_epoch"]
    assert figures["topics"] == set(topics)


def test_bringup_writes_the_camera_video_from_the_recording(run_folder):
    import cv2
    from PIL import Image as PILImage

    recorded = len(_stamps(Recording(run_folder / "run.mcap")))
    cap = cv2.VideoCapture(str(run_folder / "camera.mp4"))
    assert cap.isOpened(), sorted(p.name for p in run_folder.iterdir())
    assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT), cap.get(cv2.CAP_PROP_FPS)) == \
           (640, 480, 15.0)
    assert cap.get(cv2.CAP_PROP_FRAME_COUNT) >= recorded > 50  # every image, held over any gap
    with PILImage.open(run_folder / "camera.gif") as gif:
        assert gif.size == (320, 240) and gif.n_frames > 5


def test_type_hashes_are_the_type_supports(run_folder):
    """Each topic's ``type_description_hash`` is what rmw reports for a publisher of that type."""
    import rclpy
    from ca3p_bringup.replay import _import_type

    md = _metadata(run_folder)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("bag_type_hashes", context=context)
        for i, t in enumerate(md["topics_with_message_count"]):
            meta = t["topic_metadata"]
            topic = f"/bag_type_hash_{i}"
            node.create_publisher(_import_type(meta["type"]), topic, 1)
            (endpoint,) = node.get_publishers_info_by_topic(topic)
            assert str(endpoint.topic_type_hash) == meta["type_description_hash"], meta["name"]
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def _stamps(recording: Recording, window: tuple[int, int] | None = None) -> list[tuple[int, int]]:
    """(sec, nanosec) of the recorded camera images, optionally of log times in [from, to)."""
    out = []
    for _s, _c, m in recording.iter_messages(topics=[IMAGE + "/compressed"]):
        if window is None or window[0] <= m.log_time < window[1]:
            out.append(struct.unpack_from("<iI", m.data, 4))  # CDR header: 4 bytes, then the stamp
    return out


def _replay_into_subscriber(processes, tmp_path: Path, source: Path, topic: str, extra: list[str]) -> list:
    """``ca3p-replay source`` into a reliable KEEP_ALL subscriber of ``topic``; the images it got."""
    out = tmp_path / "received.json"
    sub = processes.start(SUBSCRIBER + ["--out", str(out), "--topic", topic, "--reliable", "--keep-all",
                                        "--images", "100000", "--seconds", "240"], name="subscriber")
    assert sub.wait_for_output("ready", 30.0), sub.log_text()
    replay = processes.start([resolve_executable("ca3p-replay"), str(source), "--topics", *CAMERA,
                              "--wait-for", topic, "--delay", "0.5", "--rate", "1", *extra], name="replay")
    assert replay.wait(240) == 0, replay.log_text()
    assert "no subscriber" not in replay.log_text() and "did not acknowledge" not in replay.log_text()
    time.sleep(1.0)
    assert sub.stop(timeout=20) == 0, sub.log_text()
    return json.loads(out.read_text())["images"]


def test_replay_at_rate_1_delivers_every_frame(run_folder, processes, tmp_path):
    """The bag folder replayed at rate 1: a reliable KEEP_ALL subscriber gets every recorded frame, once."""
    recorded = _stamps(Recording(run_folder / "run.mcap"))
    assert len(recorded) > 50
    images = _replay_into_subscriber(processes, tmp_path, run_folder, IMAGE, [])
    got = [(i["sec"], i["nanosec"]) for i in images]
    assert len(got) == len(recorded) and got == recorded, \
        f"{len(got)} of {len(recorded)} frames; missing {sorted(set(recorded) - set(got))[:10]}"
    assert all((i["encoding"], i["width"], i["height"]) == ("rgb8", 640, 480) for i in images)


def test_replay_window_and_remap(run_folder, processes, tmp_path):
    """``--start-offset 2 --duration 2.5 --remap /camera/image_raw:=/cam/image``: exactly the frames logged in
    that window of the recording, on the new name."""
    rec = Recording(run_folder / "run.mcap")
    first = min(m.log_time for _s, _c, m in rec.iter_messages())
    want = _stamps(rec, (first + 2_000_000_000, first + 4_500_000_000))
    assert 20 <= len(want) < len(_stamps(rec))
    images = _replay_into_subscriber(processes, tmp_path, run_folder / "run.mcap", "/cam/image",
                                     ["--start-offset", "2", "--duration", "2.5", "--remap", f"{IMAGE}:=/cam/image"])
    assert [(i["sec"], i["nanosec"]) for i in images] == want


def test_replay_refuses_bad_window_and_remap(run_folder, tmp_path):
    import subprocess

    from ca3p_msgs_py.environment import ros_environment

    for extra, text in ((["--remap", "/camera/image_raw"], "FROM:=TO"), (["--duration", "0"], "--duration"),
                        (["--start-offset", "-1"], "--start-offset"),
                        (["--remap", "/no/such:=/x"], "no such topic")):
        r = subprocess.run([resolve_executable("ca3p-replay"), str(run_folder), *extra], capture_output=True,
                           text=True, timeout=60, env=ros_environment())
        assert r.returncode == 2 and text in r.stderr, (extra, r.stderr)


def test_replay_bench_reports_perception_count(run_folder, tmp_path):
    import subprocess

    from ca3p_msgs_py.environment import ros_environment

    out = tmp_path / "bench.json"
    r = subprocess.run([resolve_executable("ca3p-replay-bench"), str(run_folder), "--rate", "1", "--json", str(out),
                        "--logs", str(tmp_path / "logs")], capture_output=True, text=True, timeout=400,
                       env=ros_environment())
    assert r.returncode == 0, r.stdout + r.stderr
    got = json.loads(out.read_text())
    assert got["recorded"] == len(_stamps(Recording(run_folder / "run.mcap"))) > 50
    assert got["delivered"] == got["recorded"] and got["missing_frames"] == []
    assert 1 <= got["perception_processed"] <= got["recorded"]
    assert "perception processed" in r.stdout


def test_bringup_killed_recorder_still_closes_the_bag(processes, tmp_path):
    """SIGKILL of the bringup: the recorder (its own process) gets SIGTERM, closes the file and writes
    ``metadata.yaml``; rosbags reads the bag."""
    out = tmp_path / "run"
    bringup = processes.start([resolve_executable("ca3p-bringup"), "--scene", "paper_scene0", "--nodes", "sim",
                               "--camera-rate", "0", "--time-limit", "600", "--param", "sim:renderer:=tiny",
                               "--out", str(out)], name="bringup")
    assert bringup.wait_for_output("goal sent", 120.0), bringup.log_text()
    time.sleep(2.0)
    recorder_pid = int(re.search(r"started recorder \(pid (\d+)\)", bringup.log_text()).group(1))
    os.kill(bringup.pid, signal.SIGKILL)  # the bringup alone, not its children's groups
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        try:
            os.kill(recorder_pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        pytest.fail("the recorder did not end after the bringup was killed")
    assert (out / "metadata.yaml").is_file(), (out / "logs" / "recorder.log").read_text()
    md = _metadata(out)
    counts, errors, _ = _read_with_rosbags(out)
    assert errors == 0 and counts.get("/clock", 0) > 10
    assert counts == {t["topic_metadata"]["name"]: t["message_count"] for t in md["topics_with_message_count"]
                      if t["message_count"]}
