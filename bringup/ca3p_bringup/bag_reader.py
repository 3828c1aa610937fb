"""Read an MCAP recording, also a damaged one or one whose writer was killed (pure: no rclpy).

A complete file (footer and summary present) is read chunk by chunk through the summary's chunk
index. A file without a summary (the recorder was killed, the disk filled) is read record by record
from the start (``mcap.stream_reader.StreamReader``) up to the last record that reads whole: every
complete chunk, which :class:`ca3p_bringup.recorder.Recorder` writes at least every
``flush_period_s``. :attr:`Recording.recovery_error` says where and why the read stopped.

Damage: every chunk is decompressed and checked against its ``uncompressed_crc`` before its
messages are used; a chunk that fails (bad compressed data, CRC mismatch, records that do not
parse) is skipped whole and recorded in :attr:`Recording.damage` with the messages it takes with
it (from the chunk's message indexes). :meth:`Recording.info` also decodes every image the recorder
stored as PNG: one that does not decode is a damaged message. Reading goes on after either.

Example::

    rec = Recording("run.mcap")
    print(format_info(rec.info()))
    for schema, channel, message in rec.iter_messages(topics=["/clock"]):
        ...
    rec.damage   # what was skipped
"""

from __future__ import annotations

import heapq
import io
import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Header, Message, MessageIndex, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from .image_codec import image_damage

IMAGE_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_TYPE = "sensor_msgs/msg/CompressedImage"


@dataclass
class ChannelSummary:
    """One channel of a recording: its topic, type, message count and payload bytes."""

    topic: str
    type_name: str
    message_encoding: str
    count: int = 0
    bytes: int = 0
    metadata: dict[str, str] = field(default_factory=dict)


@dataclass
class Damage:
    """One damaged part of a recording: a ``chunk`` (skipped whole) or one ``message``.

    ``offset``: byte offset of the chunk in the file (of the message's chunk; -1 where unknown);
    ``lost``: messages lost with it (None: not known, its message index is unreadable too);
    ``topics``: messages lost per topic; ``log_time_ns``: the chunk's first message time or the
    message's log time."""

    kind: str
    offset: int
    reason: str
    lost: int | None = None
    topics: dict[str, int] = field(default_factory=dict)
    log_time_ns: int | None = None
    topic: str = ""

    def describe(self) -> str:
        when = "" if self.log_time_ns is None else f" (log time {_stamp(self.log_time_ns)})"
        if self.kind == "message":
            return f"message on {self.topic}{when}: {self.reason}"
        lost = "an unknown number of messages lost" if self.lost is None else f"{self.lost} messages lost"
        per_topic = ", ".join(f"{t} {n}" for t, n in sorted(self.topics.items()))
        return f"chunk at byte {self.offset}{when}: {self.reason}; {lost}" + (f" ({per_topic})" if per_topic else "")


class _Damaged(Exception):
    """A chunk that cannot be used (its reason is the message)."""


@dataclass
class RecordingInfo:
    """What a recording holds; times in ns (log time), sizes in bytes."""

    path: str
    file_bytes: int
    complete: bool
    profile: str
    library: str
    start_ns: int
    end_ns: int
    message_count: int
    chunk_count: int
    channels: list[ChannelSummary]
    recovery_error: str | None = None
    damage: list[Damage] = field(default_factory=list)

    @property
    def damaged_chunks(self) -> list[Damage]:
        return [d for d in self.damage if d.kind == "chunk"]

    @property
    def damaged_messages(self) -> list[Damage]:
        return [d for d in self.damage if d.kind == "message"]

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) * 1e-9


class Recording:
    """One MCAP file, opened for reading; ``FileNotFoundError`` / ``ValueError`` for a bad path or file."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no recording at {self.path}")
        with open(self.path, "rb") as f:
            if f.read(8) != b"\x89MCAP0\r\n":
                raise ValueError(f"{self.path} is not an MCAP file (bad magic)")
        self.recovery_error: str | None = None
        self.damage: list[Damage] = []  # what reading found damaged so far (each part once)
        self._damage_keys: set[tuple] = set()
        self.summary = None
        self.header: Header | None = None
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f)
                self.header = reader.get_header()
                self.summary = reader.get_summary()
        except (McapError, ValueError, EOFError, OSError, KeyError, struct.error):
            self.summary = None
        self.complete = self.summary is not None

    def add_damage(self, damage: Damage) -> None:
        """Record ``damage`` once (a replay that loops finds the same damage every pass)."""
        key = (damage.kind, damage.offset, damage.log_time_ns, damage.topic)
        if key not in self._damage_keys:
            self._damage_keys.add(key)
            self.damage.append(damage)

    # ------------------------------------------------------------------ chunks
    @staticmethod
    def _chunk_records(chunk: Chunk) -> list:
        """The records of ``chunk`` once its data decompress and match its CRC; else :class:`_Damaged`."""
        try:
            return breakup_chunk(chunk, validate_crc=True)
        except Exception as exc:  # noqa: BLE001 - damaged data raises many kinds (ZstdError, CRC, struct)
            name = "CRC mismatch" if type(exc).__name__ == "CRCValidationError" else type(exc).__name__
            raise _Damaged(f"{name}: {exc}" if str(exc) else name) from None

    def _read_chunk_at(self, f, offset: int, length: int) -> Chunk:
        f.seek(offset)
        data = f.read(length)
        if len(data) < 9 or data[0] != Opcode.CHUNK:
            raise _Damaged(f"no chunk record at byte {offset}")
        try:
            return Chunk.read(ReadDataStream(io.BytesIO(data[9:])))
        except Exception as exc:  # noqa: BLE001
            raise _Damaged(f"chunk record does not parse: {type(exc).__name__}: {exc}") from None

    def _lost_in(self, f, index, channels: dict[int, Channel]) -> tuple[int | None, dict[str, int]]:
        """Messages (count, per topic) of a chunk from its message index records."""
        total, topics = 0, {}
        try:
            for cid, off in index.message_index_offsets.items():
                f.seek(off + 9)  # opcode and record length
                n = len(MessageIndex.read(ReadDataStream(f)).records)
                total += n
                topic = channels[cid].topic if cid in channels else f"channel {cid}"
                topics[topic] = topics.get(topic, 0) + n
        except Exception:  # noqa: BLE001 - the index can be damaged too
            return None, {}
        return (total, topics) if index.message_index_offsets else (None, {})

    def _complete_messages(self, topics, log_time_order: bool):
        """Messages of a complete file, chunk by chunk (damaged ones skipped), merged by log time."""
        summary = self.summary
        wanted = None if topics is None else {cid for cid, c in summary.channels.items() if c.topic in topics}
        indexes = [ci for ci in summary.chunk_indexes
                   if wanted is None or not ci.message_index_offsets or wanted & set(ci.message_index_offsets)]
        indexes.sort(key=(lambda ci: (ci.message_start_time, ci.chunk_start_offset)) if log_time_order
                     else (lambda ci: ci.chunk_start_offset))
        heap: list = []
        with open(self.path, "rb") as f:
            for n, ci in enumerate(indexes):
                while heap and heap[0][0] < ci.message_start_time:
                    yield heapq.heappop(heap)[3]
                try:
                    records = self._chunk_records(self._read_chunk_at(f, ci.chunk_start_offset, ci.chunk_length))
                except _Damaged as exc:
                    lost, per_topic = self._lost_in(f, ci, summary.channels)
                    self.add_damage(Damage("chunk", ci.chunk_start_offset, str(exc), lost, per_topic,
                                           ci.message_start_time))
                    continue
                for i, record in enumerate(records):
                    if not isinstance(record, Message) or record.channel_id not in summary.channels:
                        continue
                    if wanted is not None and record.channel_id not in wanted:
                        continue
                    channel = summary.channels[record.channel_id]
                    item = (summary.schemas.get(channel.schema_id), channel, record)
                    if log_time_order:
                        heapq.heappush(heap, (record.log_time, n, i, item))
                    else:
                        yield item
            while heap:
                yield heapq.heappop(heap)[3]

    # ------------------------------------------------------------------ recovery (no summary)
    def _stream_records(self):
        """Records from the start, chunks checked and broken up (damaged ones skipped and recorded);
        stops quietly (setting ``recovery_error``) at an unreadable tail."""
        channels: dict[int, Channel] = {}
        damaged: Damage | None = None  # the last damaged chunk: its message indexes follow it
        with open(self.path, "rb") as f:
            it = iter(StreamReader(f, emit_chunks=True).records)
            start = f.tell()
            while True:
                try:
                    record = next(it)
                except StopIteration:
                    return
                except Exception as exc:  # noqa: BLE001 - a truncated tail raises many kinds
                    size = self.path.stat().st_size
                    if not (isinstance(exc, EndOfFile) and start == size):  # else: it ends at a whole record
                        self.recovery_error = f"stopped at byte {start} of {size}: {type(exc).__name__}: {exc}"
                    return
                offset, start = start, f.tell()
                if isinstance(record, MessageIndex):
                    if damaged is not None:
                        topic = channels[record.channel_id].topic if record.channel_id in channels else "?"
                        damaged.lost = (damaged.lost or 0) + len(record.records)
                        damaged.topics[topic] = damaged.topics.get(topic, 0) + len(record.records)
                    continue
                damaged = None
                if not isinstance(record, Chunk):
                    if isinstance(record, Channel):
                        channels[record.id] = record
                    yield record
                    if isinstance(record, Footer):
                        return
                    continue
                try:
                    records = self._chunk_records(record)
                except _Damaged as exc:
                    damaged = Damage("chunk", offset, str(exc), None, {}, record.message_start_time)
                    self.add_damage(damaged)
                    continue
                for r in records:
                    if isinstance(r, Channel):
                        channels[r.id] = r
                    yield r

    def channels(self) -> list[tuple[Schema | None, Channel]]:
        """``(schema, channel)`` of every channel (for a recovered file: every one it can read)."""
        if self.complete:
            return [(self.summary.schemas.get(c.schema_id), c) for c in self.summary.channels.values()]
        schemas, channels = self._recovered(None, messages=False)
        return [(schemas.get(c.schema_id), c) for c in channels.values()]

    def _recovered(self, topics, messages: bool = True):
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        out = []
        for record in self._stream_records():
            if isinstance(record, Header):
                self.header = record
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message) and messages:
                channel = channels.get(record.channel_id)
                if channel is None or (topics is not None and channel.topic not in topics):
                    continue
                out.append((schemas.get(channel.schema_id), channel, record))
        return out if messages else (schemas, channels)

    def iter_messages(self, topics: list[str] | None = None, log_time_order: bool = True):
        """``(schema, channel, message)`` of every readable message (of ``topics`` if given); the
        messages of damaged chunks are skipped and the chunks added to :attr:`damage`."""
        topics = None if topics is None else set(topics)
        if self.complete and self.summary.chunk_indexes:
            yield from self._complete_messages(topics, log_time_order)
            return
        messages = self._recovered(topics)
        if log_time_order:
            messages.sort(key=lambda t: t[2].log_time)
        yield from messages

    # ------------------------------------------------------------------ info
    def info(self, check_images: bool = True) -> RecordingInfo:
        """Duration, channels, counts and sizes (reads every message once for the sizes), and the
        damage found: every chunk's CRC and, with ``check_images``, every recorded PNG image decoded."""
        by_id: dict[int, ChannelSummary] = {}
        start, end, total = None, None, 0
        for schema, channel, message in self.iter_messages(log_time_order=False):
            cs = by_id.get(channel.id)
            if cs is None:
                cs = by_id[channel.id] = ChannelSummary(channel.topic, schema.name if schema else "",
                                                        channel.message_encoding, metadata=dict(channel.metadata))
            if check_images and is_recorded_image(schema, channel):
                reason = image_damage(message.data)
                if reason is not None:
                    self.add_damage(Damage("message", -1, f"image does not decode: {reason}", 1,
                                           {channel.topic: 1}, message.log_time, channel.topic))
            cs.count += 1
            cs.bytes += len(message.data)
            total += 1
            start = message.log_time if start is None else min(start, message.log_time)
            end = message.log_time if end is None else max(end, message.log_time)
        chunk_count = 0
        if self.summary is not None:
            for cid, channel in self.summary.channels.items():  # channels with no message too
                if cid not in by_id:
                    schema = self.summary.schemas.get(channel.schema_id)
                    by_id[cid] = ChannelSummary(channel.topic, schema.name if schema else "",
                                                channel.message_encoding, metadata=dict(channel.metadata))
            if self.summary.statistics is not None:
                chunk_count = self.summary.statistics.chunk_count
        header = self.header
        return RecordingInfo(str(self.path), self.path.stat().st_size, self.complete,
                             header.profile if header else "", header.library if header else "",
                             start or 0, end or 0, total, chunk_count,
                             sorted(by_id.values(), key=lambda c: c.topic), self.recovery_error, list(self.damage))


def is_recorded_image(schema: Schema | None, channel: Channel) -> bool:
    """Whether ``channel`` holds images the recorder stored as PNG ``CompressedImage``."""
    return (schema is not None and schema.name == COMPRESSED_TYPE
            and channel.metadata.get("ca3p_original_type") == IMAGE_TYPE)


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def _stamp(ns: int) -> str:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return f"{sec}.{nsec:09d}"


def format_info(info: RecordingInfo) -> str:
    """A ``ros2 bag info``-like text of ``info``."""
    lines = [f"Files:          {info.path}",
             f"Bag size:       {_size(info.file_bytes)}",
             "Storage id:     mcap" + ("" if info.complete else "  (INCOMPLETE: no summary, recovered)"),
             f"Profile:        {info.profile}   library: {info.library}",
             f"Duration:       {info.duration_s:.3f} s",
             f"Start:          {_stamp(info.start_ns)}",
             f"End:            {_stamp(info.end_ns)}",
             f"Messages:       {info.message_count}",
             f"Chunks:         {info.chunk_count if info.complete else '?'}"]
    if info.recovery_error:
        lines.append(f"Recovery:       {info.recovery_error}")
    chunks, messages = info.damaged_chunks, info.damaged_messages
    if not info.damage:
        lines.append("Damage:         none (chunk CRCs and images checked)")
    else:
        lost = sum(d.lost or 0 for d in chunks)
        lines.append(f"Damage:         {len(chunks)} damaged chunk(s) ({lost} messages lost), "
                     f"{len(messages)} damaged message(s)")
        lines += [f"  {d.describe()}" for d in info.damage]
    lines.append("Topic information:")
    width = max([len(c.topic) for c in info.channels] + [5])
    type_width = max([len(c.type_name) for c in info.channels] + [4])
    for c in info.channels:
        rate = c.count / info.duration_s if info.duration_s > 0 else 0.0
        lines.append(f"  Topic: {c.topic:<{width}} | Type: {c.type_name:<{type_width}} | Count: {c.count:>6} | "
                     f"Size: {_size(c.bytes):>10} | {rate:7.2f} Hz | Serialization: {c.message_encoding}")
    return "\n".join(lines)
