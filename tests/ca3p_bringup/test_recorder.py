"""The MCAP writer, QoS metadata, image codec and reader without a ROS graph."""

import array
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from ca3p_bringup.bag_reader import Recording, format_info
from ca3p_bringup.benchmark import synthetic_frame
from ca3p_bringup.image_codec import RawImage, UnsupportedEncoding, decode, encode_png, parse_format, pixels
from ca3p_bringup.qos_yaml import INFINITE_NS, QosRecord, profiles_from_yaml, profiles_to_yaml
from ca3p_bringup.recorder import Recorder
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image

DOCTOR = Path(sys.executable).parent / "pymcap-cli"

ROSBAG2_DEFAULT = """- history: keep_last
  depth: 10
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""


def doctor(path) -> subprocess.CompletedProcess:
    return subprocess.run([str(DOCTOR), "doctor", str(path)], capture_output=True, text=True, timeout=60)


# ---------------------------------------------------------------- QoS metadata
def test_qos_yaml_is_rosbag2s_text_and_round_trips():
    assert profiles_to_yaml([QosRecord()]) == ROSBAG2_DEFAULT
    sensor = QosRecord(depth=1, reliability="best_effort", lifespan_ns=2_500_000_000)
    text = profiles_to_yaml([QosRecord(), sensor])
    assert profiles_from_yaml(text) == [QosRecord(), sensor]
    assert "  lifespan:\n    sec: 2\n    nsec: 500000000" in text
    assert profiles_to_yaml([]) == "" and profiles_from_yaml("") == []


def test_qos_yaml_reads_older_integer_enums_and_names_bad_fields():
    old = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
           "  deadline: {sec: 2147483647, nsec: 4294967295}\n"
           "  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n"
           "  avoid_ros_namespace_conventions: false\n")
    (p,) = profiles_from_yaml(old)
    assert (p.history, p.reliability, p.durability, p.deadline_ns, p.lifespan_ns) == \
        ("unknown", "reliable", "volatile", INFINITE_NS, 0)
    with pytest.raises(ValueError, match="reliability"):
        profiles_from_yaml("- reliability: sometimes\n")


# ---------------------------------------------------------------- image codec
@pytest.mark.parametrize("encoding,channels,dtype", [("rgb8", 3, np.uint8), ("bgr8", 3, np.uint8),
                                                     ("rgba8", 4, np.uint8), ("mono8", 1, np.uint8),
                                                     ("mono16", 1, np.uint16), ("16UC1", 1, np.uint16),
                                                     ("rgb16", 3, np.uint16)])
def test_png_round_trip_is_bit_exact(encoding, channels, dtype):
    rng = np.random.default_rng(7)
    shape = (37, 53, channels) if channels > 1 else (37, 53)
    arr = rng.integers(0, np.iinfo(dtype).max, shape, dtype=dtype, endpoint=True)
    row = 53 * channels * arr.itemsize
    image = RawImage(encoding, 37, 53, row, arr.tobytes())
    fmt, png = encode_png(image)
    assert parse_format(fmt)[:2] == (encoding, "png")
    back = decode(fmt, png)
    assert (back.encoding, back.height, back.width, back.step, back.is_bigendian) == (encoding, 37, 53, row, 0)
    assert back.data == image.data


def test_png_is_standard_bgr_and_handles_padding_and_big_endian():
    frame = synthetic_frame(3)
    fmt, png = encode_png(RawImage("rgb8", 480, 640, 1920, frame.tobytes()))
    assert fmt == "rgb8; png compressed bgr8"  # image_transport's compressed format string
    assert np.array_equal(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), frame[..., ::-1])
    padded = np.zeros((480, 1920 + 64), np.uint8)
    padded[:, :1920] = frame.reshape(480, 1920)
    back = decode(*encode_png(RawImage("rgb8", 480, 640, 1984, padded.tobytes())))
    assert back.step == 1920 and back.data == frame.tobytes()
    depth = np.arange(12, dtype=np.uint16).reshape(3, 4) * 1000
    big = RawImage("mono16", 3, 4, 8, depth.astype(">u2").tobytes(), is_bigendian=1)
    assert np.array_equal(pixels(big), depth)
    assert decode(*encode_png(big)).data == depth.astype("<u2").tobytes()


def test_codec_rejects_what_it_cannot_hold():
    with pytest.raises(UnsupportedEncoding, match="32FC1"):
        encode_png(RawImage("32FC1", 2, 2, 8, bytes(16)))
    with pytest.raises(ValueError, match="height\\*step"):
        encode_png(RawImage("rgb8", 4, 4, 12, bytes(10)))
    with pytest.raises(ValueError, match="not png or jpeg"):
        parse_format("tiff")


# ---------------------------------------------------------------- writer and reader
def _clock(ns: int) -> bytes:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
    return serialize_message(msg)


def _image(i: int) -> bytes:
    msg = Image(height=48, width=64, encoding="rgb8", step=192)
    msg.header.stamp.sec = i
    msg.data = array.array("B", synthetic_frame(i, 64, 48).tobytes())
    return serialize_message(msg)


def test_recording_passes_doctor_and_decodes(tmp_path):
    path = tmp_path / "run.mcap"
    sensor = QosRecord(depth=1, reliability="best_effort")
    with Recorder(path, metadata={"scene": "paper_scene0"}) as rec:
        ci = rec.add_channel("/camera/image_raw", "sensor_msgs/Image", [sensor])
        cc = rec.add_channel("/clock", "rosgraph_msgs/msg/Clock", [QosRecord()])
        assert rec.add_channel("/clock", "rosgraph_msgs/Clock") == cc  # same topic and type: same channel
        for i in range(30):
            rec.write(ci, _image(i), 1_000_000_000 + i * 33_000_000)
            rec.write(cc, _clock(i * 10_000_000), 1_000_000_000 + i * 33_000_000 + 1)
    result = doctor(path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "passed" in result.stdout
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 60
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert summary.schemas[channel.schema_id].encoding == "ros2msg"
        image_channel = next(c for c in summary.channels.values() if c.topic == "/camera/image_raw")
        assert profiles_from_yaml(image_channel.metadata["offered_qos_profiles"]) == [sensor]
        assert image_channel.metadata["topic_type_hash"].startswith("RIHS01_")
        assert [m.metadata["scene"] for m in reader.iter_metadata()] == ["paper_scene0"]
        images = [(msg.header.stamp.sec, bytes(msg.data)) for _, ch, _, msg in reader.iter_decoded_messages()
                  if ch.topic == "/camera/image_raw"]
    assert [s for s, _ in images] == list(range(30))
    assert all(data == synthetic_frame(s, 64, 48).tobytes() for s, data in images)


def test_killed_file_reads_up_to_its_last_complete_chunk(tmp_path):
    path = tmp_path / "run.mcap"
    with Recorder(path, chunk_size=4000) as rec:  # an image (9.2 kB) per chunk
        ch = rec.add_channel("/camera/image_raw", "sensor_msgs/msg/Image")
        for i in range(12):
            rec.write(ch, _image(i), 10 + i)
    data = path.read_bytes()
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) == 12
    for k in (1, 5, 11):  # cut in the middle of chunk k: chunks 0..k-1 survive
        cut = tmp_path / f"cut{k}.mcap"
        c = chunks[k]
        cut.write_bytes(data[: c.chunk_start_offset + c.chunk_length // 2])
        rec = Recording(cut)
        assert not rec.complete
        got = [(m.log_time, bytes(m.data)) for _, _, m in rec.iter_messages()]
        assert [t for t, _ in got] == [10 + i for i in range(k)]
        # (compared decoded: rclpy leaves CDR padding bytes uninitialised, so two serializations differ)
        for i, (_, d) in enumerate(got):
            msg = deserialize_message(d, Image)
            assert msg.header.stamp.sec == i and bytes(msg.data) == synthetic_frame(i, 64, 48).tobytes()
        assert rec.recovery_error is not None
        assert [(s.name, c.topic) for s, c in rec.channels()] == [("sensor_msgs/msg/Image", "/camera/image_raw")]
        if k == 5:
            assert doctor(cut).returncode != 0  # the independent checker sees the missing footer


def test_flush_period_writes_chunks_without_filling_them(tmp_path):
    path = tmp_path / "run.mcap"
    rec = Recorder(path, flush_period_s=0.05)
    ch = rec.add_channel("/clock", "rosgraph_msgs/msg/Clock")
    rec.write(ch, _clock(1), 1)
    before = path.stat().st_size
    time.sleep(0.06)
    assert rec.maybe_flush()
    assert path.stat().st_size > before  # the chunk is in the file while the recorder still runs
    assert [m.log_time for _, _, m in Recording(path).iter_messages()] == [1]
    rec.close()
    rec.close()
    with pytest.raises(ValueError, match="closed"):
        rec.write(ch, _clock(2), 2)


def test_info_lists_topics(tmp_path):
    path = tmp_path / "run.mcap"
    with Recorder(path) as rec:
        cc = rec.add_channel("/clock", "rosgraph_msgs/msg/Clock")
        for i in range(5):
            rec.write(cc, _clock(i), 2_000_000_000 + i * 250_000_000)
    info = Recording(path).info()
    assert info.message_count == 5 and info.duration_s == pytest.approx(1.0)
    assert [(c.topic, c.type_name, c.count, c.bytes) for c in info.channels] == \
        [("/clock", "rosgraph_msgs/msg/Clock", 5, 5 * len(_clock(0)))]
    text = format_info(info)
    assert "/clock" in text and "Count:      5" in text and "Duration:       1.000 s" in text


def test_recorder_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="compression"):
        Recorder(tmp_path / "a.mcap", compression="gzip")
    with Recorder(tmp_path / "b.mcap") as rec:
        with pytest.raises(ValueError, match="absolute"):
            rec.add_channel("clock", "rosgraph_msgs/msg/Clock")
        with pytest.raises(ValueError, match="not registered"):
            rec.write(99, b"", 0)
