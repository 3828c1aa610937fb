"""Damaged recordings: a flipped bit in an image or in a compressed chunk is found by ``--info`` and skipped by replay.

The recordings are written by the project's :class:`~ca3p_bringup.recorder.Recorder` with real
serialized messages (PNG-coded images as the recorder node stores them, diagnostics), one chunk per
round (``flush``), so the test knows which messages each damaged chunk takes with it.
"""

import array
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ca3p_bringup.bag_reader import Recording
from ca3p_bringup.image_msgs import compress_serialized
from ca3p_bringup.qos_yaml import QosRecord
from ca3p_bringup.recorder import Recorder
from ca3p_msgs_py.environment import ros_environment
from ca3p_msgs_py.testing import ProcessGroup
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image

HERE = Path(__file__).parent
BIN = Path(sys.executable).parent
SUBSCRIBER = [sys.executable, str(HERE / "_subscriber.py")]
ROUNDS = 10
IMAGE_ROUNDS = range(0, ROUNDS, 2)  # rounds with an image; the others hold diagnostics only
PER_ROUND = 3  # diagnostics messages per round
IMAGE_ROUND, ZSTD_ROUND = 4, 3  # the rounds whose chunks get a flipped bit
DIAG_TEXT = "the planner is fine, the planner is fine, the planner is fine " * 8  # compresses well


def _image(i: int) -> bytes:
    """A serialized 64x48 rgb8 ``Image`` of noise (PNG cannot shrink it: zstd stores it as it is)."""
    rgb = np.random.default_rng(i).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    msg = Image(height=48, width=64, encoding="rgb8", step=64 * 3)
    msg.header.stamp.sec = 1000 + i
    msg.data = array.array("B", rgb.tobytes())
    return serialize_message(msg)


def _diagnostics(i: int, j: int) -> bytes:
    return serialize_message(DiagnosticArray(status=[DiagnosticStatus(name="planner", message=f"{i}-{j}",
                                                                      hardware_id=DIAG_TEXT)]))


def _png_of(payload: bytes) -> bytes:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import CompressedImage
    return bytes(deserialize_message(payload, CompressedImage).data)


def _record(path: Path) -> dict[int, bytes]:
    """Write the test recording; returns the PNG bytes of each image round."""
    pngs = {}
    t0 = 2_000_000_000
    with Recorder(path) as rec:  # zstd chunks, as the recorder node writes them
        diag = rec.add_channel("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", [QosRecord()])
        image = rec.add_channel("/camera/image_raw/compressed", "sensor_msgs/msg/CompressedImage", [QosRecord()],
                                {"ca3p_original_topic": "/camera/image_raw",
                                 "ca3p_original_type": "sensor_msgs/msg/Image"})
        for i in range(ROUNDS):
            t = t0 + i * 100_000_000
            if i in IMAGE_ROUNDS:
                payload = compress_serialized(_image(i))
                pngs[i] = _png_of(payload)
                rec.write(image, payload, t)
            for j in range(PER_ROUND):
                rec.write(diag, _diagnostics(i, j), t + (j + 1) * 10_000_000)
            rec.flush()  # one chunk per round
    return pngs


def _chunk_offsets(path: Path) -> list[int]:
    with open(path, "rb") as f:
        return sorted(ci.chunk_start_offset for ci in make_reader(f).get_summary().chunk_indexes)


def _flip(path: Path, offset: int, bit: int = 3) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 1 << bit
    path.write_bytes(bytes(data))


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """``healthy``, ``image`` (one bit of an image's PNG flipped), ``zstd`` (one bit of a zstd-coded
    chunk flipped) and ``both``; and the chunk offsets of the two damaged rounds."""
    tmp = tmp_path_factory.mktemp("damaged")
    healthy = tmp / "healthy.mcap"
    pngs = _record(healthy)
    offsets = _chunk_offsets(healthy)
    assert len(offsets) == ROUNDS
    data = healthy.read_bytes()
    png = pngs[IMAGE_ROUND]
    image_at = data.find(png[len(png) // 2: len(png) // 2 + 64])
    assert offsets[IMAGE_ROUND] < image_at < offsets[IMAGE_ROUND + 1], "the PNG is not stored as it is"
    image_at += 32
    # the zstd chunk of a diagnostics-only round: opcode, length, times, sizes, crc, "zstd", data length = 53 bytes
    zstd_start = offsets[ZSTD_ROUND] + 53
    assert data[zstd_start:zstd_start + 4] == b"\x28\xb5\x2f\xfd", "no zstd frame where expected"
    # the frame header descriptor's reserved bit (zstd requires it zero): zstd itself fails, always. A flip
    # deeper in the entropy-coded data fails too, or changes the output (the CRC check), or, in a padding
    # bit, nothing: the serialized messages' padding bytes vary from run to run, so where is not fixed.
    zstd_at = zstd_start + 4
    paths = {"healthy": healthy}
    for name, where in (("image", [image_at]), ("zstd", [zstd_at]), ("both", [image_at, zstd_at])):
        paths[name] = tmp / f"{name}.mcap"
        shutil.copy(healthy, paths[name])
        for at in where:
            _flip(paths[name], at)  # bit 3
    return paths, {IMAGE_ROUND: offsets[IMAGE_ROUND], ZSTD_ROUND: offsets[ZSTD_ROUND]}


def _info(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "ca3p-replay"), str(path), "--info"], capture_output=True, text=True,
                          timeout=120, env=ros_environment())


def test_info_of_a_healthy_recording_says_no_damage(recordings):
    paths, _ = recordings
    out = _info(paths["healthy"])
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Damage:         none" in out.stdout, out.stdout


def test_info_reports_a_flipped_bit_in_an_image(recordings):
    paths, offsets = recordings
    out = _info(paths["image"])
    assert out.returncode == 3, out.stdout + out.stderr
    assert "Traceback" not in out.stderr, out.stderr
    assert f"chunk at byte {offsets[IMAGE_ROUND]}" in out.stdout, out.stdout
    assert "CRC" in out.stdout  # the chunk's CRC is what gives it away
    assert f"{1 + PER_ROUND} messages lost" in out.stdout, out.stdout
    assert "Damage:         1 damaged chunk" in out.stdout, out.stdout


def test_info_reports_a_flipped_bit_in_a_compressed_chunk(recordings):
    paths, offsets = recordings
    out = _info(paths["zstd"])
    assert out.returncode == 3, out.stdout + out.stderr
    assert "Traceback" not in out.stderr, out.stderr
    assert f"chunk at byte {offsets[ZSTD_ROUND]}" in out.stdout, out.stdout
    assert f"{PER_ROUND} messages lost" in out.stdout, out.stdout
    line = next(ln for ln in out.stdout.splitlines() if "Topic: /diagnostics " in ln)
    assert f"Count: {(ROUNDS - 1) * PER_ROUND:>6}" in line  # every message of the other chunks is counted


def test_a_damaged_file_without_summary_reads_past_the_damaged_chunk(recordings, tmp_path):
    """A killed recorder's file (no summary) read record by record: the damaged chunk is skipped, not the rest."""
    paths, offsets = recordings
    cut = tmp_path / "cut.mcap"
    data = paths["both"].read_bytes()
    cut.write_bytes(data[:_chunk_offsets(paths["healthy"])[-1] + 40])  # into the last chunk
    rec = Recording(cut)
    assert not rec.complete
    got = [(ch.topic, m.log_time) for _, ch, m in rec.iter_messages()]
    kept_rounds = [i for i in range(ROUNDS - 1) if i not in (IMAGE_ROUND, ZSTD_ROUND)]
    assert len(got) == sum(PER_ROUND + (i in IMAGE_ROUNDS) for i in kept_rounds), got
    assert sorted({d.offset for d in rec.damage}) == sorted(offsets.values()), rec.damage
    assert rec.recovery_error  # the cut tail is still reported


def _crcless_recording(path: Path) -> None:
    """Three recorded images in chunks without a CRC (as another writer may leave them), the middle one
    with a flipped bit in its PNG data."""
    from ca3p_bringup.schemas import SCHEMA_ENCODING, schema_text
    from mcap.writer import CompressionType, Writer

    payloads = [compress_serialized(_image(i)) for i in range(3)]
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE, enable_crcs=False)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("sensor_msgs/msg/CompressedImage", SCHEMA_ENCODING,
                                schema_text("sensor_msgs/msg/CompressedImage").encode())
        cid = w.register_channel("/camera/image_raw/compressed", "cdr", sid,
                                 {"ca3p_original_topic": "/camera/image_raw",
                                  "ca3p_original_type": "sensor_msgs/msg/Image"})
        for i, payload in enumerate(payloads):
            w.add_message(cid, log_time=10_000_000 * (i + 1), data=payload, publish_time=10_000_000 * (i + 1))
        w.finish()
    png = _png_of(payloads[1])
    _flip(path, path.read_bytes().find(png[len(png) // 2:len(png) // 2 + 64]) + 16)


def test_info_reports_an_image_that_does_not_decode(tmp_path):
    """A chunk without a CRC (another writer's): the image itself is checked, the damaged message is named."""
    path = tmp_path / "nocrc.mcap"
    _crcless_recording(path)
    info = Recording(path).info()
    assert [(d.kind, d.topic, d.log_time_ns) for d in info.damage] == [
        ("message", "/camera/image_raw/compressed", 20_000_000)]
    out = _info(path)
    assert out.returncode == 3, out.stdout + out.stderr
    assert "image does not decode" in out.stdout, out.stdout


@pytest.mark.ros
def test_player_skips_an_image_that_does_not_decode(tmp_path):
    """Through a real node: the damaged image is counted and skipped, the images before and after it arrive."""
    import threading

    import rclpy
    from ca3p_bringup.replay import Player
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    path = tmp_path / "nocrc.mcap"
    _crcless_recording(path)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("damage_player", context=context)
        listener = rclpy.create_node("damage_listener", context=context)
        got = []
        listener.create_subscription(Image, "/camera/image_raw", lambda m: got.append(m.header.stamp.sec),
                                     QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        player = Player(node, Recording(path), clock_hz=0)
        player.prepare()
        assert player.wait_for_subscribers(["/camera/image_raw"], 20.0) == []
        result = {}
        thread = threading.Thread(target=lambda: result.update(stats=player.play()))
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(listener)
        thread.start()
        deadline = time.monotonic() + 20.0
        while (thread.is_alive() or len(got) < 2) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        thread.join(5.0)
        for n in (node, listener):
            n.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert got == [1000, 1002]
    stats = result["stats"]
    assert (stats.damaged_messages, stats.damaged_chunks) == (1, 0)
    assert stats.published == {"/camera/image_raw": 2}


@pytest.mark.ros
def test_replay_skips_the_damaged_chunks_and_publishes_everything_else(recordings, tmp_path):
    paths, _ = recordings
    received = tmp_path / "received.json"
    with ProcessGroup(log_dir=tmp_path) as group:
        sub = group.start(SUBSCRIBER + ["--out", str(received), "--images", "1000", "--seconds", "120",
                                        "--reliable", "--diagnostics"], name="subscriber")
        assert group.wait_for_log(sub, "ready"), group.logs()
        player = group.start([str(BIN / "ca3p-replay"), str(paths["both"]), "--wait-for", "/camera/image_raw",
                              "/diagnostics", "--delay", "1.0"], name="replay")
        assert player.wait(120) == 3, group.logs()  # damage found: the documented exit code
        time.sleep(2.0)  # the last messages in flight
        assert sub.stop(timeout=20) == 0, group.logs()
        logs = group.logs()
    assert "Traceback" not in logs, logs
    assert "skipped 2 damaged chunk(s)" in logs, logs
    got = json.loads(received.read_text())
    lost = (IMAGE_ROUND, ZSTD_ROUND)
    want_images = [1000 + i for i in IMAGE_ROUNDS if i not in lost]
    want_diagnostics = [f"{i}-{j}" for i in range(ROUNDS) if i not in lost for j in range(PER_ROUND)]
    assert sorted(img["sec"] for img in got["images"]) == want_images, logs
    assert got["diagnostics"] == want_diagnostics, logs
