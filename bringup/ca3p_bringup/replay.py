"""Replay an MCAP recording onto ROS 2 topics (console script ``ca3p-replay`` / ``replay``).

``ca3p-replay run.mcap [--rate R] [--topics T ...] [--loop] [--info]`` republishes every message
at its recorded log time (scaled by ``1/R``) on its recorded topic, as serialized bytes (no
round trip), with the QoS the recorded publishers offered (:func:`ca3p_bringup.ros_qos.offer_for_recorded`).

- Images the recorder stored as PNG (``<topic>/compressed`` channels with ``ca3p_original_topic``
  metadata, :mod:`ca3p_bringup.record_node`) are decoded and published as ``sensor_msgs/Image`` on
  the original topic, bit-exact to what was recorded (``--no-decode-images``: publish the
  ``CompressedImage`` on ``<topic>/compressed`` instead).
- ``/clock``: a recorded ``/clock`` is republished as it was; a recording without one gets a
  ``rosgraph_msgs/Clock`` synthesised from the log times at ``--clock-hz`` (100 Hz), so nodes with
  ``use_sim_time`` run on the recording's time.
- ``--topics`` takes recorded topic names or the original image topic; ``--wait-for T ...`` waits
  until those topics have a subscriber before playing (discovery can take seconds), then ``--delay``.
- ``--info`` prints duration, topics, types, message counts and sizes, and exits (no ROS); it checks
  every chunk's CRC and decodes every recorded image, and lists each damaged chunk or message.
- A file whose recorder was killed (no summary) replays up to its last complete chunk.
- A damaged chunk (its CRC or compression fails) is skipped whole, a recorded image that does not
  decode is skipped alone; each is reported on stderr when found, counted at the end, and
  everything else is published (:mod:`ca3p_bringup.bag_reader`).

Exit codes: 0 done (``--info``: no damage found), 2 bad arguments or not a readable MCAP file,
3 damage found (``--info``: listed; replay: the damaged parts were skipped, the rest published).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

from ca3p_msgs_py.process import StopEvent

from .bag_reader import Damage, Recording, format_info
from .qos_yaml import profiles_from_yaml

EXIT_DAMAGED = 3  # the file has damaged chunks or messages (reported, skipped)
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
IMAGE_TYPE = "sensor_msgs/msg/Image"


@dataclass
class PlayStats:
    """What one :meth:`Player.play` published: messages per topic, clock ticks synthesised, passes;
    and what it skipped as damaged: chunks (with the messages lost in them) and single messages."""

    published: dict[str, int] = field(default_factory=dict)
    clock_ticks: int = 0
    passes: int = 0
    wall_s: float = 0.0
    damaged_chunks: int = 0
    lost_messages: int = 0
    damaged_messages: int = 0


def _import_type(type_name: str):
    package, namespace, name = type_name.split("/")
    return getattr(__import__(f"{package}.{namespace}", fromlist=[name]), name)


class Player:
    """Publishes a :class:`Recording` through ``node`` (an rclpy Node the caller owns and spins or not)."""

    def __init__(self, node, recording: Recording, *, rate: float = 1.0, topics: list[str] | None = None,
                 clock_hz: float = 100.0, decode_images: bool = True):
        if not rate > 0:
            raise ValueError(f"rate must be positive, got {rate}")
        if clock_hz < 0:
            raise ValueError(f"clock_hz must be >= 0, got {clock_hz}")
        self.node, self.recording, self.rate = node, recording, float(rate)
        self.topics = None if topics is None else {t if t.startswith("/") else "/" + t for t in topics}
        self.clock_hz, self.decode_images = float(clock_hz), bool(decode_images)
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
        from .ros_qos import offer_for_recorded

        qos = offer_for_recorded(profiles_from_yaml(channel.metadata.get("offered_qos_profiles", "")))
        decode = self.decode_images and channel.metadata.get("ca3p_original_type") == IMAGE_TYPE
        topic = channel.metadata["ca3p_original_topic"] if decode else channel.topic
        type_name = IMAGE_TYPE if decode else schema.name
        if type_name.count("/") == 1:
            type_name = type_name.replace("/", "/msg/")
        pub = self.node.create_publisher(_import_type(type_name), topic, qos)
        entry = self._publishers[channel.id] = (pub, decode, topic)
        return entry

    def _publish(self, schema, channel, message, stats: PlayStats) -> None:
        if schema is None:  # no schema: no type to publish it as
            return
        pub, decode, topic = self._publisher(schema, channel)
        if decode:
            try:
                image = _decode_image(bytes(message.data))
            except Exception as exc:  # noqa: BLE001 - a damaged payload fails in CDR or in PNG decoding
                self.recording.add_damage(Damage("message", -1, f"image does not decode: {exc}", 1,
                                                 {channel.topic: 1}, message.log_time, channel.topic))
                return
            pub.publish(image)
        else:
            pub.publish(bytes(message.data))
        stats.published[topic] = stats.published.get(topic, 0) + 1

    def _tick(self, stamp_ns: int, stats: PlayStats) -> None:
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(stamp_ns // 1_000_000_000), int(stamp_ns % 1_000_000_000)
        self._clock_pub.publish(msg)
        stats.clock_ticks += 1

    def prepare(self) -> None:
        """Create every publisher now (so subscribers can match before the first message)."""
        from rosgraph_msgs.msg import Clock

        from .ros_qos import DEFAULT_DEPTH
        topics = set()
        for schema, channel in self.recording.channels():
            topics.add(channel.topic)
            if self._selected(channel) and schema is not None:
                self._publisher(schema, channel)
        self._has_clock = CLOCK_TOPIC in topics and (self.topics is None or CLOCK_TOPIC in self.topics)
        if not self._has_clock and self.clock_hz > 0:
            from rclpy.qos import QoSProfile
            self._clock_pub = self.node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=DEFAULT_DEPTH))

    def wait_for_subscribers(self, topics: list[str], timeout_s: float = 30.0,
                             stop: threading.Event | None = None) -> list[str]:
        """Wait until the publisher of each of ``topics`` has a matched subscriber; returns those still without."""
        stop = stop or threading.Event()
        pubs = {topic: pub for pub, _, topic in self._publishers.values()}
        if self._clock_pub is not None:
            pubs[CLOCK_TOPIC] = self._clock_pub
        wanted = [t if t.startswith("/") else "/" + t for t in topics]
        unknown = [t for t in wanted if t not in pubs]
        if unknown:
            raise ValueError(f"--wait-for topics {unknown} are not published by this replay ({sorted(pubs)})")
        deadline = time.monotonic() + timeout_s
        while True:
            missing = [t for t in wanted if pubs[t].get_subscription_count() == 0]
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
            start_ns, wall0 = None, time.monotonic()
            period = 1.0 / self.clock_hz if self._clock_pub is not None else None
            next_tick = wall0
            for schema, channel, message in self.recording.iter_messages():
                if stop.is_set():
                    break
                if not self._selected(channel):
                    continue
                if start_ns is None:
                    start_ns = message.log_time
                target = wall0 + (message.log_time - start_ns) * 1e-9 / self.rate
                while period is not None and next_tick <= target and not stop.is_set():
                    if stop.wait(max(0.0, next_tick - time.monotonic())):
                        break
                    self._tick(start_ns + int((next_tick - wall0) * self.rate * 1e9), stats)
                    next_tick += period
                if stop.wait(max(0.0, target - time.monotonic())):
                    break
                self._publish(schema, channel, message, stats)
                self._report_damage()
            self._report_damage()
            stats.passes += 1
            if not loop or start_ns is None:
                break
        stats.wall_s = time.monotonic() - t_begin
        chunks = [d for d in self.recording.damage if d.kind == "chunk"]
        stats.damaged_chunks, stats.lost_messages = len(chunks), sum(d.lost or 0 for d in chunks)
        stats.damaged_messages = len(self.recording.damage) - len(chunks)
        return stats

    def _report_damage(self) -> None:
        """Log each damaged part of the recording once, when reading finds it."""
        for d in self.recording.damage[self._reported:]:
            self.node.get_logger().warning(f"skipped damaged {d.describe()}")
        self._reported = len(self.recording.damage)


def _decode_image(payload: bytes):
    from .image_msgs import decompress_serialized
    return decompress_serialized(payload)


def _strip_ros_args(argv: list[str]) -> list[str]:
    """``argv`` without ``--ros-args ... [--]`` sections (as rclpy's ``remove_ros_args``, without importing rclpy)."""
    out, inside = [], False
    for arg in argv:
        if arg == "--ros-args":
            inside = True
        elif inside and arg == "--":
            inside = False
        elif not inside:
            out.append(arg)
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ca3p-replay", description="Replay an MCAP recording onto ROS 2 topics.",
                                epilog="exit codes: 0 done (--info: no damage), 2 bad arguments or file, "
                                       "3 damaged chunks or messages found (listed; replay skips them)")
    p.add_argument("file", help="the .mcap recording")
    p.add_argument("--rate", "-r", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--topics", nargs="+", default=None, help="only these topics (recorded or original image names)")
    p.add_argument("--info", action="store_true",
                   help="print what the file holds, check every chunk CRC and image, list the damage, exit")
    p.add_argument("--loop", "-l", action="store_true", help="start again at the end")
    p.add_argument("--clock-hz", type=float, default=100.0, help="rate of the synthesised /clock (0: none)")
    p.add_argument("--no-decode-images", action="store_true", help="publish recorded CompressedImage as it is")
    p.add_argument("--delay", type=float, default=0.5, help="seconds between creating publishers and playing")
    p.add_argument("--wait-for", nargs="+", default=(), metavar="TOPIC",
                   help="before playing, wait (up to --wait-timeout s) until these topics have a subscriber")
    p.add_argument("--wait-timeout", type=float, default=30.0)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(_strip_ros_args(argv)[1:])
    try:
        recording = Recording(args.file)
    except (FileNotFoundError, ValueError) as exc:
        print(f"ca3p-replay: {exc}", file=sys.stderr)
        return 2
    if args.info:
        info = recording.info()
        print(format_info(info))
        return EXIT_DAMAGED if info.damage else 0
    if not args.rate > 0 or args.clock_hz < 0:
        print(f"ca3p-replay: --rate must be > 0 and --clock-hz >= 0 (got {args.rate}, {args.clock_hz})",
              file=sys.stderr)
        return 2
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = StopEvent()  # set by the signal handlers
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = rclpy.create_node("ca3p_replay")
    try:
        player = Player(node, recording, rate=args.rate, topics=args.topics, clock_hz=args.clock_hz,
                        decode_images=not args.no_decode_images)
        player.prepare()
        if args.wait_for:
            try:
                missing = player.wait_for_subscribers(list(args.wait_for), args.wait_timeout, stop)
            except ValueError as exc:
                print(f"ca3p-replay: {exc}", file=sys.stderr)
                return 2
            if missing:
                print(f"ca3p-replay: no subscriber on {missing} after {args.wait_timeout} s; playing anyway",
                      file=sys.stderr, flush=True)
        print(f"replaying {args.file} at rate {args.rate}", flush=True)
        stop.wait(max(0.0, args.delay))
        stats = player.play(stop, loop=args.loop)
        print(f"done: {stats.passes} pass(es) in {stats.wall_s:.2f} s, clock ticks {stats.clock_ticks}, "
              f"published {dict(sorted(stats.published.items()))}", flush=True)
        if stats.damaged_chunks or stats.damaged_messages:
            print(f"ca3p-replay: skipped {stats.damaged_chunks} damaged chunk(s) ({stats.lost_messages} messages) "
                  f"and {stats.damaged_messages} damaged message(s) of {args.file}", file=sys.stderr, flush=True)
        stop.wait(0.3)  # let the last messages leave
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return EXIT_DAMAGED if stats.damaged_chunks or stats.damaged_messages else 0


if __name__ == "__main__":
    sys.exit(main())
