"""MCAP writer in the ``ros2`` profile: serialized (CDR) messages, schemas, QoS metadata (pure: no rclpy).

:class:`Recorder` writes what ``ros2 bag record -s mcap`` writes and ``ros2 bag play``, Foxglove
and the ``mcap`` tools read: header profile ``ros2``; per type a ``ros2msg`` schema named
``pkg/msg/Type`` (:mod:`ca3p_bringup.schemas`); per topic a channel with message encoding ``cdr``
and metadata ``offered_qos_profiles`` (rosbag2's YAML, :mod:`ca3p_bringup.qos_yaml`) and
``topic_type_hash``; zstd chunks with message indexes, statistics and a summary. One metadata
record ``ca3p_recording`` says who wrote the file.

Crash safety: a chunk is closed and handed to the OS when it reaches ``chunk_size`` bytes or
when ``flush_period_s`` has passed since the last one (:meth:`Recorder.maybe_flush`, also called
from every :meth:`Recorder.write`), so a process killed with SIGKILL leaves a file whose every
complete chunk reads (``mcap`` non-seeking reader; :class:`ca3p_bringup.bag_reader.Recording`
recovers it) and loses at most about the last ``flush_period_s`` of data.

Write errors (a full disk: ENOSPC, EDQUOT; an I/O error): the recorder closes the file and cuts it
back to the end of its last complete chunk, so it reads like a killed recorder's file with no
damaged tail (the cut also gives the disk back the partial chunk), and raises :class:`WriteFailed`,
which says how many messages the file keeps; every later call raises it again.

Times are integer nanoseconds: ``log_time`` = when the recorder received the message (by the
caller's clock: :mod:`ca3p_bringup.record_node` uses sim time when the run does, as ``ros2 bag record
--use-sim-time``), ``publish_time`` = when it was sent (the DDS source timestamp where known).

Bag: with ``bag_metadata=True``, :meth:`Recorder.close` also writes ``metadata.yaml`` beside the file
(rosbag2's Jazzy schema, :mod:`ca3p_bringup.bag_metadata`), so the folder opens as a rosbag2 bag; after
a write error it is written from what the cut file keeps. :attr:`Recorder.metadata_path` says where it
went, :attr:`Recorder.metadata_error` why not.

Example::

    from rclpy.serialization import serialize_message   # the caller serializes
    with Recorder("run.mcap") as rec:
        ch = rec.add_channel("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", [QosRecord()])
        rec.write(ch, serialize_message(msg), log_time_ns=time.time_ns())
"""

from __future__ import annotations

import errno
import os
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import mcap
from mcap.writer import CompressionType, IndexType, Writer

from .bag_metadata import MetadataRefused, TopicEntry, metadata_for_recording, write_bag_metadata
from .qos_yaml import QosRecord, profiles_to_yaml
from .schemas import SCHEMA_ENCODING, normalize_type, schema_text, type_hash

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
LIBRARY = f"ca3p_bringup recorder (mcap-python {getattr(mcap, '__version__', '?')})"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
#: Exit codes of ``ca3p-record`` (:mod:`ca3p_bringup.record_node`) when writing failed; the bringup reads them.
EXIT_WRITE_FAILED = 3  # an I/O error other than a full disk
EXIT_DISK_FULL = 4  # no space left (ENOSPC) or quota exceeded (EDQUOT)
DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)


class WriteFailed(OSError):
    """Writing the recording failed; the file was closed at its last complete chunk.

    ``errno``/``strerror``: the cause's; ``kept_messages``, ``kept_bytes``: what the file still holds."""

    def __init__(self, path: Path, cause: OSError, kept_messages: int, kept_bytes: int, note: str = ""):
        self.path, self.cause = path, cause
        self.kept_messages, self.kept_bytes = kept_messages, kept_bytes
        what = "disk full" if cause.errno in DISK_FULL_ERRNOS else "write error"
        super().__init__(cause.errno, f"cannot write the recording {path}: {cause.strerror or cause} ({what}); "
                                      f"closed it at its last complete chunk: {kept_messages} messages, "
                                      f"{kept_bytes} bytes, no summary (ca3p-replay reads it){note}")

    @property
    def disk_full(self) -> bool:
        return self.errno in DISK_FULL_ERRNOS

    def __str__(self) -> str:
        return self.strerror


@dataclass
class ChannelInfo:
    """One written channel and what has been written to it."""

    channel_id: int
    topic: str
    type_name: str
    count: int = 0
    bytes: int = 0
    first_log_ns: int | None = None
    last_log_ns: int | None = None
    qos_profiles: tuple = ()
    type_hash: str = ""


class Recorder:
    """Writes one MCAP file. Thread-safe; every method raises ``ValueError`` once closed.

    ``chunk_size``: bytes of messages per chunk (uncompressed); ``flush_period_s``: the longest
    a message waits in memory before its chunk is written; ``compression``: ``zstd``, ``lz4`` or
    ``none``; ``metadata``: extra key/value strings for the ``ca3p_recording`` metadata record (and
    the bag's ``custom_data``); ``bag_metadata``: write ``metadata.yaml`` on close (module docstring).
    """

    def __init__(self, path: str | Path, *, chunk_size: int = 1 << 20, flush_period_s: float = 1.0,
                 compression: str = "zstd", metadata: dict[str, str] | None = None, bag_metadata: bool = False):
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(_COMPRESSION)}, got {compression!r}")
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        if not flush_period_s > 0:
            raise ValueError(f"flush_period_s must be positive, got {flush_period_s}")
        self.path = Path(path)
        if self.path.parent and not self.path.parent.exists():
            raise FileNotFoundError(f"folder of the recording {self.path} does not exist")
        self.flush_period_s = float(flush_period_s)
        self._lock = threading.RLock()
        self._stream = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._stream, chunk_size=int(chunk_size), compression=_COMPRESSION[compression],
                              index_types=IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        info = {"writer": LIBRARY, "host": socket.gethostname(), "pid": str(os.getpid()),
                "start_time_ns": str(time.time_ns())}
        info.update({str(k): str(v) for k, v in (metadata or {}).items()})
        self._writer.add_metadata("ca3p_recording", info)
        self.bag_metadata = bool(bag_metadata)
        self._custom_data = {"ca3p_writer": LIBRARY, **{str(k): str(v) for k, v in (metadata or {}).items()}}
        self.metadata_path: Path | None = None
        self.metadata_error: str | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple, ChannelInfo] = {}
        self._by_id: dict[int, ChannelInfo] = {}
        self._last_flush = time.monotonic()
        self._closed = False
        self.failure: WriteFailed | None = None
        self._accepted = 0  # messages handed to the writer
        self._good_offset, self._kept = 0, 0  # end of the last complete record on disk, messages before it
        try:
            self._writer.flush()
            self._mark_good()
        except OSError as exc:
            raise self._fail(exc) from exc

    # ------------------------------------------------------------------ channels
    def add_channel(self, topic: str, type_name: str, qos_profiles: list[QosRecord] | tuple = (),
                    metadata: dict[str, str] | None = None, type_hash_rihs: str | None = None) -> int:
        """Register ``topic`` with message type ``type_name``; returns its channel id (the same id
        for the same topic, type and ``metadata``). ``metadata`` adds channel metadata keys (the
        recorder's PNG image channel on ``<topic>/compressed`` stays apart from a camera's own
        ``CompressedImage`` topic of that name). ``type_hash_rihs``: the type's RIHS01 hash as the
        publishers' type support reports it (else the installed type description's)."""
        if not topic or not topic.startswith("/"):
            raise ValueError(f"topic {topic!r} must be an absolute ROS name (start with '/')")
        full_type = normalize_type(type_name)
        with self._lock:
            self._check_open()
            extra = {str(k): str(v) for k, v in (metadata or {}).items()}
            key = (topic, full_type, tuple(sorted(extra.items())))
            if key in self._channels:
                return self._channels[key].channel_id
            if full_type not in self._schemas:
                self._schemas[full_type] = self._writer.register_schema(
                    name=full_type, encoding=SCHEMA_ENCODING, data=schema_text(full_type).encode())
            meta = {"offered_qos_profiles": profiles_to_yaml(list(qos_profiles))}
            digest = type_hash_rihs if type_hash_rihs and type_hash_rihs.startswith("RIHS01_") else type_hash(full_type)
            if digest:
                meta["topic_type_hash"] = digest
            meta.update(extra)
            cid = self._writer.register_channel(topic=topic, message_encoding=MESSAGE_ENCODING,
                                                schema_id=self._schemas[full_type], metadata=meta)
            info = ChannelInfo(cid, topic, full_type, qos_profiles=tuple(qos_profiles), type_hash=digest or "")
            self._channels[key] = info
            self._by_id[cid] = info
            return cid

    @property
    def channels(self) -> list[ChannelInfo]:
        """Every channel registered so far, with its counts."""
        with self._lock:
            return list(self._by_id.values())

    # ------------------------------------------------------------------ messages
    def write(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized message (CDR bytes) to ``channel_id``."""
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise ValueError(f"log_time_ns must be >= 0, got {log_time_ns}")
        with self._lock:
            self._check_open()
            info = self._by_id.get(channel_id)
            if info is None:
                raise ValueError(f"channel id {channel_id} was not registered with add_channel")
            try:
                before = self._stream.tell()
                self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=bytes(data),
                                         publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                                         sequence=info.count)
                self._accepted += 1
                if self._stream.tell() != before:  # the writer wrote a full chunk: hand it to the OS
                    self._stream.flush()
                    self._mark_good()
            except OSError as exc:
                raise self._fail(exc) from exc
            info.count += 1
            info.bytes += len(data)
            info.first_log_ns = log_time_ns if info.first_log_ns is None else min(info.first_log_ns, log_time_ns)
            info.last_log_ns = log_time_ns if info.last_log_ns is None else max(info.last_log_ns, log_time_ns)
            self.maybe_flush()

    def maybe_flush(self) -> bool:
        """Write the open chunk if ``flush_period_s`` has passed since the last write-out; True if it did."""
        with self._lock:
            if self._closed or time.monotonic() - self._last_flush < self.flush_period_s:
                return False
            self.flush()
            return True

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and hand everything to the OS (no fsync)."""
        with self._lock:
            self._check_open()
            try:
                self._writer.flush()
                self._mark_good()
            except OSError as exc:
                raise self._fail(exc) from exc
            self._last_flush = time.monotonic()

    # ------------------------------------------------------------------ end
    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Write the summary (statistics, indexes) and close the file; a second call does nothing.

        Raises :class:`WriteFailed` when that cannot be written (the file then ends at its last
        complete chunk)."""
        with self._lock:
            if self._closed:
                return
            try:
                self._writer.flush()  # the last chunk first: it is kept even if the summary does not fit
                self._mark_good()
                self._writer.finish()
                self._stream.close()
            except OSError as exc:
                raise self._fail(exc) from exc
            finally:
                self._closed = True
            self._write_bag_metadata()

    def _write_bag_metadata(self, from_file: bool = False) -> None:
        """``metadata.yaml`` beside the file (``bag_metadata``), from the counts or, after a write error,
        from what the file keeps; a failure is kept in :attr:`metadata_error`, never raised."""
        if not self.bag_metadata:
            return
        try:
            if from_file:
                self.metadata_path = metadata_for_recording(self.path, self._custom_data)
                return
            channels = list(self._by_id.values())
            firsts = [c.first_log_ns for c in channels if c.first_log_ns is not None]
            lasts = [c.last_log_ns for c in channels if c.last_log_ns is not None]
            topics = [TopicEntry(c.topic, c.type_name, list(c.qos_profiles), c.type_hash, c.count) for c in channels]
            self.metadata_path = write_bag_metadata(self.path, topics, min(firsts, default=0), max(lasts, default=0),
                                                    {**self._custom_data, "ca3p_complete": "true"})
        except (OSError, ValueError, MetadataRefused) as exc:
            self.metadata_error = f"no {self.path.parent / 'metadata.yaml'}: {exc}"

    def _mark_good(self) -> None:
        """Everything written so far is complete records on disk."""
        self._good_offset, self._kept = self._stream.tell(), self._accepted

    def _fail(self, exc: OSError) -> WriteFailed:
        """Close the file after a write error, cut back to its last complete record; the error to raise."""
        self._closed = True
        try:
            self._stream.close()  # flushes what it can, then closes the descriptor in any case
        except OSError:
            pass
        note = ""
        try:
            os.truncate(self.path, self._good_offset)
        except OSError as cut:
            note = f"; its partial tail stays (cannot cut it: {cut.strerror})"
        self.failure = WriteFailed(self.path, exc, self._kept, self._good_offset, note)
        self._write_bag_metadata(from_file=True)
        return self.failure

    def _check_open(self) -> None:
        if self.failure is not None:
            raise self.failure
        if self._closed:
            raise ValueError(f"recording {self.path} is closed")

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
