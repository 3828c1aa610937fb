"""``metadata.yaml`` (rosbag2 Jazzy, version 9) from the recorder, read back by ``rosbags``; no ROS graph."""

import os

import pytest
import yaml
from ca3p_bringup.bag_metadata import (
    MetadataRefused,
    TopicEntry,
    described_files,
    metadata_for_recording,
    metadata_text,
    storage_file_of,
    write_bag_metadata,
)
from ca3p_bringup.bag_reader import Recording
from ca3p_bringup.qos_yaml import QosRecord
from ca3p_bringup.recorder import Recorder
from ca3p_bringup.replay import parse_remaps
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

#: what rosbag2 Jazzy writes for one topic (yaml-cpp block layout of rosbag2_storage/yaml.hpp, version 9)
EXPECTED = """rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 250
  starting_time:
    nanoseconds_since_epoch: 1000
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: /chatter
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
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
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
      message_count: 3
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - run.mcap
  files:
    - path: run.mcap
      starting_time:
        nanoseconds_since_epoch: 1000
      duration:
        nanoseconds: 250
      message_count: 3
  custom_data: ~
  ros_distro: jazzy
"""
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


def _rosbags_counts(folder) -> tuple[dict[str, int], int, int]:
    """(count per topic, decode errors, reader message_count) of a bag folder read by rosbags."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    counts, errors = {}, 0
    with Reader(folder) as reader:
        for connection, _t, raw in reader.messages():
            try:
                store.deserialize_cdr(raw, connection.msgtype)
            except Exception:  # noqa: BLE001 - counted
                errors += 1
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
        return counts, errors, reader.message_count


def test_metadata_text_is_rosbag2s_layout():
    text = metadata_text([TopicEntry("/chatter", "std_msgs/msg/String", [QosRecord()], STRING_HASH, 3)], "run.mcap",
                         1000, 1250)
    assert text == EXPECTED
    info = yaml.safe_load(text)["rosbag2_bagfile_information"]
    assert info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"][0]["depth"] == 10
    assert info["custom_data"] is None and info["compression_format"] == ""
    empty = yaml.safe_load(metadata_text([], "x.mcap", 5, 9, {"a b": "c: d"}))["rosbag2_bagfile_information"]
    assert empty["message_count"] == 0 and empty["duration"]["nanoseconds"] == 0
    assert empty["topics_with_message_count"] == [] and empty["custom_data"] == {"a b": "c: d"}


def test_recorder_writes_a_bag_rosbags_reads(tmp_path):
    path = tmp_path / "run.mcap"
    with Recorder(path, bag_metadata=True, metadata={"log_time": "sim"}) as rec:
        chatter = rec.add_channel("/chatter", "std_msgs/msg/String", [QosRecord()])
        clock = rec.add_channel("/clock", "rosgraph_msgs/msg/Clock",
                                [QosRecord(depth=1, reliability="best_effort")])
        rec.add_channel("/never", "std_msgs/msg/String")  # no message: listed with count 0
        for i in range(5):
            rec.write(chatter, serialize_message(String(data=str(i))), 2_000_000_000 + i * 100_000_000)
        for i in range(3):
            msg = Clock()
            msg.clock.sec = i
            rec.write(clock, serialize_message(msg), 1_000_000_000 * (i + 1))
    assert rec.metadata_path == tmp_path / "metadata.yaml" and rec.metadata_error is None
    info = yaml.safe_load(rec.metadata_path.read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {n: t["message_count"] for n, t in topics.items()} == {"/chatter": 5, "/clock": 3, "/never": 0}
    assert topics["/chatter"]["topic_metadata"]["type_description_hash"] == STRING_HASH
    assert topics["/never"]["topic_metadata"]["offered_qos_profiles"] == []
    assert topics["/clock"]["topic_metadata"]["offered_qos_profiles"][0]["reliability"] == "best_effort"
    assert info["starting_time"]["nanoseconds_since_epoch"] == 1_000_000_000
    assert info["duration"]["nanoseconds"] == 3_000_000_000 - 1_000_000_000  # the last /clock at 3 s
    assert info["message_count"] == 8 and info["files"][0]["message_count"] == 8
    assert info["custom_data"]["log_time"] == "sim" and info["custom_data"]["ca3p_complete"] == "true"
    counts, errors, total = _rosbags_counts(tmp_path)
    assert errors == 0 and counts == {"/chatter": 5, "/clock": 3} and total == 8


def test_a_second_recording_in_the_folder_leaves_the_bag_alone(tmp_path):
    with Recorder(tmp_path / "run.mcap", bag_metadata=True) as rec:
        rec.write(rec.add_channel("/a", "std_msgs/msg/String"), serialize_message(String(data="x")), 1)
    before = (tmp_path / "metadata.yaml").read_text()
    with Recorder(tmp_path / "other.mcap", bag_metadata=True) as other:
        other.write(other.add_channel("/b", "std_msgs/msg/String"), serialize_message(String(data="y")), 2)
    assert other.metadata_path is None and "describes ['run.mcap']" in other.metadata_error
    assert (tmp_path / "metadata.yaml").read_text() == before
    with pytest.raises(MetadataRefused, match="other.mcap"):
        write_bag_metadata(tmp_path / "other.mcap", [], 0, 0)
    # the same file again: rewritten
    write_bag_metadata(tmp_path / "run.mcap", [TopicEntry("/a", "std_msgs/msg/String", message_count=7)], 1, 1)
    assert described_files(tmp_path) == ["run.mcap"] and "message_count: 7" in (tmp_path / "metadata.yaml").read_text()
    assert storage_file_of(tmp_path) == tmp_path / "run.mcap"
    os.remove(tmp_path / "metadata.yaml")
    assert storage_file_of(tmp_path) == tmp_path / "run.mcap"  # no metadata: run.mcap
    os.remove(tmp_path / "run.mcap")
    (tmp_path / "third.mcap").write_bytes(b"")
    with pytest.raises(ValueError, match="2 storage files"):
        storage_file_of(tmp_path)


def test_metadata_from_a_killed_recorders_file(tmp_path):
    """No summary (the recorder was killed): the counts are what the complete chunks keep."""
    path = tmp_path / "run.mcap"
    rec = Recorder(path, chunk_size=200)  # small chunks: most messages are on disk at once
    ch = rec.add_channel("/chatter", "std_msgs/msg/String", [QosRecord()])
    for i in range(40):
        rec.write(ch, serialize_message(String(data="m" * 50 + str(i))), 1_000 + i)
    rec.flush()
    kept = sum(1 for _ in Recording(path).iter_messages())  # the file as a SIGKILL would leave it
    assert kept == 40
    assert metadata_for_recording(path) == tmp_path / "metadata.yaml"
    info = yaml.safe_load((tmp_path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == kept and info["custom_data"]["ca3p_complete"] == "false"
    assert info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"][0]["depth"] == 10
    rec.close()


def test_remap_arguments_are_checked():
    assert parse_remaps(["camera/image_raw:=/cam/image", "/clock:=/sim_clock"]) == {
        "/camera/image_raw": "/cam/image", "/clock": "/sim_clock"}
    for bad in (["/a"], ["/a:="], [":=/b"], ["/a:=/b", "/a:=/c"]):
        with pytest.raises(ValueError, match="--remap"):
            parse_remaps(bad)


def test_bringup_writes_the_metadata_a_killed_recorder_did_not(tmp_path):
    from ca3p_bringup.bag_metadata import ensure_bag_metadata

    assert ensure_bag_metadata(None) is None and ensure_bag_metadata(tmp_path / "run.mcap") is None  # no recording
    rec = Recorder(tmp_path / "run.mcap", bag_metadata=True)
    rec.write(rec.add_channel("/a", "std_msgs/msg/String"), serialize_message(String(data="x")), 5)
    rec.flush()  # the file as a killed recorder leaves it: no summary, no metadata.yaml
    note = ensure_bag_metadata(tmp_path / "run.mcap")
    assert note.startswith("wrote ") and described_files(tmp_path) == ["run.mcap"]
    assert ensure_bag_metadata(tmp_path / "run.mcap") is None  # there already
    rec.close()
