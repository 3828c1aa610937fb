"""The MCAP player behind ``ca3p-replay`` (:mod:`ca3p_bringup.replay`): :class:`Player` publishes a
:class:`~ca3p_bringup.bag_reader.Recording` through an rclpy node the caller owns.

A reader thread reads the messages of the time window (``start_offset_s``, ``duration_s``), decodes the
recorded PNG images back to serialized ``sensor_msgs/Image`` and queues them, at most
:data:`QUEUE_SIZE` ahead; the publishing loop only waits for each message's time (log time scaled by
``1/rate``) and publishes the bytes, so decoding never makes it late. Publishers offer reliable
(:func:`ca3p_bringup.ros_qos.player_offer`); ``remap`` renames the published topics.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass, field

from .bag_reader import Damage, Recording
from .qos_yaml import profiles_from_yaml

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
IMAGE_TYPE = "sensor_msgs/msg/Image"
QUEUE_SIZE = 200  # messages read and decoded ahead of the publishing loop (about 0.5 s of a run's traffic)
LATE_S = 0.05  # a message published more than this after its time counts as late
_END = object()  # the reader thread's end of a pass


@dataclass
class PlayStats:
    """What one :meth:`Player.play` published: messages per topic, clock ticks synthesised, passes;
    and what it skipped as damaged: chunks (with the messages lost in them) and single messages."""

    published: dict[str, int] = field(default_factory=dict)
    clock_ticks: int = 0
    passes: int = 0
    wall_s: float = 0.0
    late: int = 0  # messages published more than LATE_S after their time
    max_late_s: float = 0.0
    damaged_chunks: int = 0
    lost_messages: int = 0
    damaged_messages: int = 0


def parse_remaps(remaps: list[str] | tuple = ()) -> dict[str, str]:
    """``["FROM:=TO", ...]`` -> ``{"/FROM": "/TO"}``; ``ValueError`` naming a malformed one."""
    out = {}
    for text in remaps:
        src, sep, dst = text.partition(":=")
        if not sep or not src.strip() or not dst.strip() or " " in text:
            raise ValueError(f"--remap {text!r} is not FROM:=TO")
        src, dst = ("/" + name.strip().lstrip("/") for name in (src, dst))
        if src in out:
            raise ValueError(f"--remap {text!r}: {src} is remapped twice")
        out[src] = dst
    return out


def _import_type(type_name: str):
    package, namespace, name = type_name.split("/")
    return getattr(__import__(f"{package}.{namespace}", fromlist=[name]), name)


class Player:
    """Publishes a :class:`Recording` through ``node`` (an rclpy Node the caller owns and spins or not)."""

    def __init__(self, node, recording: Recording, *, rate: float = 1.0, topics: list[str] | None = None,
                 clock_hz: float = 100.0, decode_images: bool = True, start_offset_s: float = 0.0,
                 duration_s: float | None = None, remap: dict[str, str] | None = None):
        if not rate > 0:
            raise ValueError(f"rate must be positive, got {rate}")
        if clock_hz < 0:
            raise ValueError(f"clock_hz must be >= 0, got {clock_hz}")
        if not start_offset_s >= 0:
            raise ValueError(f"start_offset_s must be >= 0, got {start_offset_s}")
        if duration_s is not None and not duration_s > 0:
            raise ValueError(f"duration_s must be positive, got {duration_s}")
        self.node, self.recording, self.rate = node, recording, float(rate)
        self.topics = None if topics is None else {t if t.startswith("/") else "/" + t for t in topics}
        self.clock_hz, self.decode_images = float(clock_hz), bool(decode_images)
        self.start_offset_s, self.duration_s = float(start_offset_s), duration_s
        self.remap = dict(remap or {})
        self._window = (0, 0)  # log times [from, to) played, set by prepare()
        self._publishers: dict[int, tuple] = {}  # channel id -> (publisher, decode?, topic)
        self._has_clock = None
        self._clock_pub = None
        self._reported = 0  # damage entries of the recording already logged

    def _selected(self, channel) -> bool:
        if self.topics is None:
            return True
        return channel.topic in self.topics or channel.metadata.get("ca3p_original_topic") in self.topics

    def _publisher(self, schema, channel):
        entry = self._publishers.get(channel.id)
        if entry is not None:
            return entry
        from .ros_qos import player_offer

        qos = player_offer(profiles_from_yaml(channel.metadata.get("offered_qos_profiles", "")))
        decode = self.decode_images and channel.metadata.get("ca3p_original_type") == IMAGE_TYPE
        topic = channel.metadata["ca3p_original_topic"] if decode else channel.topic
        topic = self.remap.get(topic, topic)
        type_name = IMAGE_TYPE if decode else schema.name
        if type_name.count("/") == 1:
            type_name = type_name.replace("/", "/msg/")
        pub = self.node.create_publisher(_import_type(type_name), topic, qos)
        entry = self._publishers[channel.id] = (pub, decode, topic)
        return entry

    def _payload(self, schema, channel, message):
        """``(publisher, topic, serialized bytes)`` of one message (an image decoded), None if it cannot be."""
        if schema is None:  # no schema: no type to publish it as
            return None
        pub, decode, topic = self._publisher(schema, channel)
        if not decode:
            return pub, topic, bytes(message.data)
        try:
            data = _decode_image(bytes(message.data))
        except Exception as exc:  # noqa: BLE001 - a damaged payload fails in CDR or in PNG decoding
            self.recording.add_damage(Damage("message", -1, f"image does not decode: {exc}", 1,
                                             {channel.topic: 1}, message.log_time, channel.topic))
            return None
        return pub, topic, data

    def _tick(self, stamp_ns: int, stats: PlayStats) -> None:
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(stamp_ns // 1_000_000_000), int(stamp_ns % 1_000_000_000)
        self._clock_pub.publish(msg)
        stats.clock_ticks += 1

    def prepare(self) -> None:
        """Create every publisher now (so subscribers can match before the first message); ``ValueError``
        for a remap of a topic the recording does not have."""
        from rosgraph_msgs.msg import Clock

        from .ros_qos import DEFAULT_DEPTH
        topics = set()
        for _schema, channel in self.recording.channels():
            topics.update({channel.topic, channel.metadata.get("ca3p_original_topic", channel.topic)})
        unknown = sorted(set(self.remap) - topics - {CLOCK_TOPIC})
        if unknown:
            raise ValueError(f"--remap of {unknown}: no such topic in {self.recording.path} ({sorted(topics)})")
        for schema, channel in self.recording.channels():
            if self._selected(channel) and schema is not None:
                self._publisher(schema, channel)
        self._has_clock = CLOCK_TOPIC in topics and (self.topics is None or CLOCK_TOPIC in self.topics)
        if not self._has_clock and self.clock_hz > 0:
            from rclpy.qos import QoSProfile
            self._clock_pub = self.node.create_publisher(Clock, self.remap.get(CLOCK_TOPIC, CLOCK_TOPIC),
                                                         QoSProfile(depth=DEFAULT_DEPTH))
        first = self._first_log_time()
        begin = first + int(round(self.start_offset_s * 1e9))
        self._window = (begin, begin + int(round(self.duration_s * 1e9)) if self.duration_s is not None else 2**63)

    def _first_log_time(self) -> int:
        """Log time of the recording's first message (any topic), ns; 0 for an empty one."""
        stats = self.recording.summary.statistics if self.recording.summary is not None else None
        if stats is not None and stats.message_count:
            return int(stats.message_start_time)
        return next((m.log_time for _s, _c, m in self.recording.iter_messages()), 0)

    def wait_for_subscribers(self, topics: list[str], timeout_s: float = 30.0,
                             stop: threading.Event | None = None, count: int = 1) -> list[str]:
        """Wait until the publisher of each of ``topics`` has ``count`` matched subscribers; returns those
        still without."""
        stop = stop or threading.Event()
        pubs = {topic: pub for pub, _, topic in self._publishers.values()}
        if self._clock_pub is not None:
            pubs[self._clock_pub.topic_name] = self._clock_pub
        wanted = [t if t.startswith("/") else "/" + t for t in topics]
        unknown = [t for t in wanted if t not in pubs]
        if unknown:
            raise ValueError(f"--wait-for topics {unknown} are not published by this replay ({sorted(pubs)})")
        deadline = time.monotonic() + timeout_s
        while True:
            missing = [t for t in wanted if pubs[t].get_subscription_count() < count]
            if not missing or time.monotonic() > deadline or stop.wait(0.05):
                return missing

    def play(self, stop: threading.Event | None = None, loop: bool = False) -> PlayStats:
        """Publish the recording in real time / ``rate``; returns when done (or when ``stop`` is set)."""
        stop = stop or threading.Event()
        if self._has_clock is None:
            self.prepare()
        stats = PlayStats()
        t_begin = time.monotonic()
        while not stop.is_set():
            played = self._play_pass(stop, stats)
            self._report_damage()
            stats.passes += 1
            if not loop or not played:
                break
        stats.wall_s = time.monotonic() - t_begin
        chunks = [d for d in self.recording.damage if d.kind == "chunk"]
        stats.damaged_chunks, stats.lost_messages = len(chunks), sum(d.lost or 0 for d in chunks)
        stats.damaged_messages = len(self.recording.damage) - len(chunks)
        return stats

    def _read(self, out: queue.Queue, stop: threading.Event) -> None:
        """The reader thread: every message of the window, decoded, into ``out``; then :data:`_END`."""
        def put(item) -> bool:
            while not stop.is_set():
                try:
                    out.put(item, timeout=0.1)
                    return True
                except queue.Full:
                    pass
            return False

        try:
            begin, end = self._window
            for schema, channel, message in self.recording.iter_messages():
                if stop.is_set() or message.log_time >= end:
                    break
                if message.log_time < begin or not self._selected(channel):
                    continue
                payload = self._payload(schema, channel, message)
                if payload is not None and not put((message.log_time, *payload)):
                    break
        finally:
            put(_END)

    def _play_pass(self, stop: threading.Event, stats: PlayStats) -> bool:
        """One pass over the window; True if it published anything."""
        ahead: queue.Queue = queue.Queue(maxsize=QUEUE_SIZE)
        done = threading.Event()
        reader = threading.Thread(target=self._read, args=(ahead, done), name="ca3p_replay_reader", daemon=True)
        reader.start()
        start_ns, wall0 = self._window[0], time.monotonic()
        period = 1.0 / self.clock_hz if self._clock_pub is not None else None
        next_tick, played = wall0, False
        try:
            while not stop.is_set():
                item = ahead.get()
                if item is _END:
                    break
                log_ns, pub, topic, data = item
                target = wall0 + (log_ns - start_ns) * 1e-9 / self.rate
                while period is not None and next_tick <= target and not stop.is_set():
                    if stop.wait(max(0.0, next_tick - time.monotonic())):
                        break
                    self._tick(start_ns + int((next_tick - wall0) * self.rate * 1e9), stats)
                    next_tick += period
                if stop.wait(max(0.0, target - time.monotonic())):
                    break
                pub.publish(data)
                late = time.monotonic() - target
                stats.late += late > LATE_S
                stats.max_late_s = max(stats.max_late_s, late)
                stats.published[topic] = stats.published.get(topic, 0) + 1
                played = True
                self._report_damage()
        finally:
            done.set()
            reader.join(timeout=5.0)
        return played

    def wait_for_acknowledgements(self, timeout_s: float = 2.0) -> bool:
        """Wait until every reliable subscriber acknowledged every message (so none is lost when the
        publishers go); False if some did not within ``timeout_s``."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        pubs = [pub for pub, _, _ in self._publishers.values()]
        return all(pub.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic()))) for pub in pubs)

    def _report_damage(self) -> None:
        """Log each damaged part of the recording once, when reading finds it."""
        for d in self.recording.damage[self._reported:]:
            self.node.get_logger().warning(f"skipped damaged {d.describe()}")
        self._reported = len(self.recording.damage)


def _decode_image(payload: bytes) -> bytes:
    """A recorded (serialized) PNG ``CompressedImage`` -> the serialized ``Image`` it holds."""
    from rclpy.serialization import serialize_message

    from .image_msgs import decompress_serialized
    return serialize_message(decompress_serialized(payload))
