"""``metadata.yaml`` beside a recording: the folder becomes a rosbag2 bag (pure: no rclpy).

rosbag2 (Jazzy: ``rosbag2_storage/yaml.hpp``, ``metadata_io.cpp``, bag metadata version 9) describes a
bag folder by a ``metadata.yaml`` next to its storage files::

    rosbag2_bagfile_information:
      version: 9
      storage_identifier: mcap
      duration:
        nanoseconds: 20589000000
      starting_time:
        nanoseconds_since_epoch: 16666667
      message_count: 3539
      topics_with_message_count:
        - topic_metadata:
            name: /camera/camera_info
            type: sensor_msgs/msg/CameraInfo
            serialization_format: cdr
            offered_qos_profiles:
              - history: keep_last
                depth: 1
                ...
            type_description_hash: RIHS01_...
          message_count: 181
      compression_format: ""
      compression_mode: ""
      relative_file_paths:
        - run.mcap
      files:
        - path: run.mcap
          starting_time:
            nanoseconds_since_epoch: 16666667
          duration:
            nanoseconds: 20589000000
          message_count: 3539
      custom_data:
        ca3p_writer: ...
      ros_distro: jazzy

Version 9 writes ``offered_qos_profiles`` as a YAML sequence with policy names (versions 4-8 wrote a
string holding that YAML, with integer enums); the MCAP channel metadata keeps the string form
(:mod:`ca3p_bringup.qos_yaml`). Times are the log times of the messages, ns. The storage file keeps
its name (``run.mcap``): ``relative_file_paths`` names it.

:func:`write_bag_metadata` writes the file whole or not at all, and never replaces a
``metadata.yaml`` that describes another storage file (a second recording in the same folder
stays a plain MCAP file). :func:`metadata_for_recording` builds the metadata from an MCAP file
itself (a recorder that was killed before it could write it).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .qos_yaml import QosRecord, profiles_from_yaml, profiles_to_yaml

METADATA_FILE = "metadata.yaml"
VERSION = 9  # rosbag2 Jazzy's BagMetadata::version
STORAGE_ID = "mcap"
SERIALIZATION = "cdr"
ROS_DISTRO = "jazzy"


@dataclass
class TopicEntry:
    """One topic of a bag: name, type (``pkg/msg/Type``), offered QoS, RIHS01 type hash, message count."""

    name: str
    type: str
    offered_qos_profiles: list[QosRecord] = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0


class MetadataRefused(Exception):
    """``metadata.yaml`` exists and describes another storage file: left as it is."""


def _quote(text: str) -> str:
    """A YAML scalar: plain where that reads back as the same string, else double-quoted."""
    if text and yaml.safe_load(text) == text and "\n" not in text and text.strip() == text:
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _qos_lines(profiles: list[QosRecord], indent: str) -> list[str]:
    """``offered_qos_profiles`` as a block sequence under a key at ``indent`` (the MCAP string's layout, indented)."""
    if not profiles:
        return [f"{indent}offered_qos_profiles: []"]
    body = profiles_to_yaml(profiles).splitlines()
    return [f"{indent}offered_qos_profiles:"] + [f"{indent}  {line}" for line in body]


def metadata_text(topics: list[TopicEntry], file_name: str, start_ns: int, end_ns: int,
                  custom_data: dict[str, str] | None = None) -> str:
    """The ``metadata.yaml`` text of a one-file bag (the layout yaml-cpp gives rosbag2's nodes).

    ``start_ns``/``end_ns``: first and last log time (ns); a bag without messages has both 0."""
    count = sum(int(t.message_count) for t in topics)
    start = int(start_ns) if count else 0
    duration = max(0, int(end_ns) - start) if count else 0
    lines = ["rosbag2_bagfile_information:", f"  version: {VERSION}", f"  storage_identifier: {STORAGE_ID}",
             "  duration:", f"    nanoseconds: {duration}", "  starting_time:",
             f"    nanoseconds_since_epoch: {start}", f"  message_count: {count}"]
    if topics:
        lines.append("  topics_with_message_count:")
    else:
        lines.append("  topics_with_message_count: []")
    for t in topics:
        lines += ["    - topic_metadata:", f"        name: {_quote(t.name)}", f"        type: {_quote(t.type)}",
                  f"        serialization_format: {SERIALIZATION}"]
        lines += _qos_lines(list(t.offered_qos_profiles), " " * 8)
        lines += [f"        type_description_hash: {_quote(t.type_description_hash or '')}",
                  f"      message_count: {int(t.message_count)}"]
    lines += ['  compression_format: ""', '  compression_mode: ""', "  relative_file_paths:",
              f"    - {_quote(file_name)}", "  files:", f"    - path: {_quote(file_name)}", "      starting_time:",
              f"        nanoseconds_since_epoch: {start}", "      duration:", f"        nanoseconds: {duration}",
              f"      message_count: {count}"]
    if custom_data:
        lines.append("  custom_data:")
        lines += [f"    {_quote(str(k))}: {_quote(str(v))}" for k, v in sorted(custom_data.items())]
    else:
        lines.append("  custom_data: ~")
    lines.append(f"  ros_distro: {ROS_DISTRO}")
    return "\n".join(lines) + "\n"


def merge_topics(entries: list[TopicEntry]) -> list[TopicEntry]:
    """One entry per (name, type), counts added, in name order (rosbag2 lists a topic once)."""
    out: dict[tuple[str, str], TopicEntry] = {}
    for e in entries:
        key = (e.name, e.type)
        if key in out:
            out[key].message_count += int(e.message_count)
        else:
            out[key] = TopicEntry(e.name, e.type, list(e.offered_qos_profiles), e.type_description_hash,
                                  int(e.message_count))
    return [out[k] for k in sorted(out)]


def described_files(folder: str | Path) -> list[str] | None:
    """``relative_file_paths`` of the ``metadata.yaml`` in ``folder`` (None: there is none, or it does not read)."""
    path = Path(folder) / METADATA_FILE
    try:
        info = yaml.safe_load(path.read_text())["rosbag2_bagfile_information"]
        return [str(p) for p in info["relative_file_paths"]]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return None


def storage_file_of(path: str | Path) -> Path:
    """The MCAP file of ``path``: itself, or in a bag folder the file its ``metadata.yaml`` names (else
    ``run.mcap``, else its only ``.mcap``); ``FileNotFoundError`` / ``ValueError`` when there is none / several."""
    folder = Path(path)
    if not folder.is_dir():
        return folder
    files = described_files(folder)
    if files is None:
        files = ["run.mcap"] if (folder / "run.mcap").is_file() else [p.name for p in sorted(folder.glob("*.mcap"))]
    if len(files) != 1:
        raise ValueError(f"bag folder {folder} has {len(files)} storage files {files}: give the file")
    return folder / files[0]


def write_bag_metadata(storage_file: str | Path, topics: list[TopicEntry], start_ns: int, end_ns: int,
                       custom_data: dict[str, str] | None = None) -> Path:
    """Write ``metadata.yaml`` beside ``storage_file``; returns its path.

    Raises :class:`MetadataRefused` where a ``metadata.yaml`` there describes another file, and
    ``OSError`` where it cannot be written (then no partial file is left)."""
    storage_file = Path(storage_file)
    folder = storage_file.parent
    existing = described_files(folder)
    if existing is not None and existing != [storage_file.name]:
        raise MetadataRefused(f"{folder / METADATA_FILE} describes {existing}, not {storage_file.name}: left as it is")
    text = metadata_text(merge_topics(topics), storage_file.name, start_ns, end_ns, custom_data)
    path = folder / METADATA_FILE
    tmp = folder / f".{METADATA_FILE}.{os.getpid()}.tmp"
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
    return path


def metadata_for_recording(storage_file: str | Path, custom_data: dict[str, str] | None = None) -> Path:
    """Write ``metadata.yaml`` for an existing MCAP file from what the file holds (also one without a
    summary: every complete chunk counts); as :func:`write_bag_metadata`."""
    from .bag_reader import Recording

    recording = Recording(storage_file)
    info = recording.info(check_images=False)
    topics = []
    for c in info.channels:
        try:
            qos = profiles_from_yaml(c.metadata.get("offered_qos_profiles", ""))
        except ValueError:
            qos = []
        topics.append(TopicEntry(c.topic, c.type_name, qos, c.metadata.get("topic_type_hash", ""), c.count))
    extra = {"ca3p_complete": "true" if info.complete else "false"}
    extra.update(custom_data or {})
    return write_bag_metadata(storage_file, topics, info.start_ns, info.end_ns, extra)


def ensure_bag_metadata(storage_file: str | Path | None) -> str | None:
    """After a recorder process ended: write ``metadata.yaml`` from ``storage_file`` where the recorder
    did not (killed before it could); what was done, or why not, as a line (None: nothing to do)."""
    if storage_file is None or not Path(storage_file).is_file():
        return None
    if described_files(Path(storage_file).parent) is not None:
        return None
    try:
        return f"wrote {metadata_for_recording(storage_file)} from the recording (the recorder did not)"
    except (OSError, ValueError, MetadataRefused) as exc:
        return f"no {Path(storage_file).parent / METADATA_FILE}: {exc}"
