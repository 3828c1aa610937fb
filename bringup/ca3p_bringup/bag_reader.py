"""Read an MCAP recording, also one whose writer was killed (pure: no rclpy).

A complete file (footer and summary present) is read with the ``mcap`` seeking reader. A file
without a summary (the recorder was killed, the disk filled) is read record by record from the
start (``mcap.stream_reader.StreamReader``, what the non-seeking reader uses) up to the last
record that reads whole: every complete chunk, which :class:`ca3p_bringup.recorder.Recorder`
writes at least every ``flush_period_s``. :attr:`Recording.recovery_error` says where and why the
read stopped.

Example::

    rec = Recording("run.mcap")
    print(format_info(rec.info()))
    for schema, channel, message in rec.iter_messages(topics=["/clock"]):
        ...
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader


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
        self.summary = None
        self.header: Header | None = None
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f)
                self.header = reader.get_header()
                self.summary = reader.get_summary()
        except (McapError, ValueError, EOFError, OSError, KeyError):
            self.summary = None
        self.complete = self.summary is not None

    # ------------------------------------------------------------------ messages
    def _stream_records(self):
        """Records from the start; stops quietly (setting ``recovery_error``) at an unreadable tail."""
        with open(self.path, "rb") as f:
            reader = StreamReader(f, validate_crcs=True)
            it = iter(reader.records)
            while True:
                try:
                    record = next(it)
                except StopIteration:
                    return
                except Exception as exc:  # noqa: BLE001 - a truncated tail raises many kinds
                    self.recovery_error = f"stopped at byte {f.tell()} of {self.path.stat().st_size}: " \
                                          f"{type(exc).__name__}: {exc}"
                    return
                yield record
                if isinstance(record, Footer):
                    return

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
        """``(schema, channel, message)`` of every readable message (of ``topics`` if given)."""
        topics = None if topics is None else set(topics)
        if self.complete:
            with open(self.path, "rb") as f:
                yield from make_reader(f).iter_messages(topics=topics, log_time_order=log_time_order)
            return
        messages = self._recovered(topics)
        if log_time_order:
            messages.sort(key=lambda t: t[2].log_time)
        yield from messages

    # ------------------------------------------------------------------ info
    def info(self) -> RecordingInfo:
        """Duration, channels, counts and sizes (reads every message once for the sizes)."""
        by_id: dict[int, ChannelSummary] = {}
        start, end, total = None, None, 0
        for schema, channel, message in self.iter_messages(log_time_order=False):
            cs = by_id.get(channel.id)
            if cs is None:
                cs = by_id[channel.id] = ChannelSummary(channel.topic, schema.name if schema else "",
                                                        channel.message_encoding, metadata=dict(channel.metadata))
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
                             sorted(by_id.values(), key=lambda c: c.topic), self.recovery_error)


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
    lines.append("Topic information:")
    width = max([len(c.topic) for c in info.channels] + [5])
    type_width = max([len(c.type_name) for c in info.channels] + [4])
    for c in info.channels:
        rate = c.count / info.duration_s if info.duration_s > 0 else 0.0
        lines.append(f"  Topic: {c.topic:<{width}} | Type: {c.type_name:<{type_width}} | Count: {c.count:>6} | "
                     f"Size: {_size(c.bytes):>10} | {rate:7.2f} Hz | Serialization: {c.message_encoding}")
    return "\n".join(lines)
