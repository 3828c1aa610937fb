"""The recorder node: subscribes topics raw and writes them to MCAP (console script ``ca3p-record`` / ``record``).

It subscribes every requested topic, or with ``--all`` every topic it discovers
(``get_topic_names_and_types``, re-scanned every ``rescan_period_s``; hidden topics and
``/rosout``, ``/parameter_events`` left out), once the topic has a publisher, with the QoS
rosbag2 chooses for the publishers' offers (:func:`ca3p_bringup.ros_qos.request_for_offers`). Messages are
taken as serialized bytes (``raw=True``) and written as they came: no deserialize/serialize
round trip. ``log_time`` is when the message arrived: the node's clock at that moment when it runs
with ``use_sim_time`` (sim time, as ``ros2 bag record --use-sim-time``; the bringup sets it when the
sim runs), else the DDS receive time (wall clock); ``publish_time`` is the DDS source time stamp.

Bag: on close it writes ``metadata.yaml`` (rosbag2 Jazzy, :mod:`ca3p_bringup.bag_metadata`) beside
the file, so the folder opens as a rosbag2 bag (``rosbags``; ``ros2 bag info``/``play`` expected to
as well), unless a ``metadata.yaml`` there describes another file or ``--no-bag-metadata`` is given.

Images: by default a ``sensor_msgs/msg/Image`` topic ``<topic>`` is stored losslessly as
``sensor_msgs/msg/CompressedImage`` on ``<topic>/compressed`` (image_transport's
``compressed`` topic) with format ``"<encoding>; png compressed <coded>"``, e.g.
``"rgb8; png compressed bgr8"`` (:mod:`ca3p_bringup.image_codec`); its channel metadata
``ca3p_original_topic`` / ``ca3p_original_type`` tell the player to decode it back to
``sensor_msgs/Image`` on ``<topic>``. An encoding PNG cannot hold (32FC1, Bayer) is recorded raw on
``<topic>``. ``compress_images=False`` records every image raw.

In-process use (the bringup starts it next to its nodes)::

    from ca3p_bringup.record_node import start_recording
    rec = start_recording("run.mcap", topics=None)   # all topics; rclpy must be initialised
    ...
    rec.stop()                                       # closes the file (summary written)

As a process: ``ca3p-record --out run.mcap [--topics /a /b] [--all]``; SIGINT or SIGTERM closes
the file cleanly; a SIGKILL leaves every chunk written up to about one flush period before.

When the file cannot be written (a full disk, an I/O error) the node stops recording, the file is
closed at its last complete chunk (:class:`ca3p_bringup.recorder.WriteFailed`), the error says how
much it keeps, and ``ca3p-record`` exits with ``4`` (disk full: ENOSPC, EDQUOT) or ``3`` (another
write error), without a traceback. Other exit codes: 0 closed cleanly, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import functools
import os
import re
import signal
import sys
import threading
import time

import rclpy
from ca3p_msgs_py.environment import apply_to_current_process
from ca3p_msgs_py.process import StopEvent
from ca3p_msgs_py.ros.spin import SpinThread
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .image_codec import UnsupportedEncoding
from .image_msgs import compress_serialized
from .recorder import EXIT_DISK_FULL, EXIT_WRITE_FAILED, Recorder, WriteFailed
from .ros_qos import record_from_profile, request_for_offers

IMAGE_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_TYPE = "sensor_msgs/msg/CompressedImage"
DEFAULT_EXCLUDE = ("/rosout", "/parameter_events")
#: Bound on a CA3P run's recording: MCAP file bytes (every topic) per recorded camera image (PNG, 640x480).
#: Per image, not per sim minute: the images are most of the file and their number per sim second is fixed,
#: while the machine's load changes how much wall-timed traffic a sim second holds. Above the largest PNG image
#: (85 kB) with nothing gained by zstd; a raw rgb8 image (922 kB) or the debug image recorded too breaks it
#: (docs/results.md#bringup-history).
MAX_RECORDING_BYTES_PER_FRAME = 100_000


class _Entry:
    """One subscribed topic."""

    def __init__(self, topic: str, type_name: str, channel: int, compress: bool, qos_records: list):
        self.topic, self.type_name, self.channel, self.compress = topic, type_name, channel, compress
        self.qos_records = qos_records
        self.raw_channel: int | None = None  # for images PNG cannot hold
        self.subscription = None
        self.received = 0


class RecordNode(Node):
    """Records ``topics`` (absolute or relative names; ``None`` = every topic) to the MCAP file ``path``.

    ``recorder``: an open :class:`Recorder` to write to instead of creating one at ``path``
    (then this node does not close it). ``exclude``: regular expressions of topics never recorded.
    ``compress_images``, ``png_level``: image storage (module docstring). ``recorder_options``:
    keyword arguments of :class:`Recorder` (``chunk_size``, ``flush_period_s``, ``compression``,
    ``bag_metadata``: write ``metadata.yaml`` on close, default on when this node opens the file).
    """

    def __init__(self, path=None, topics: list[str] | None = None, *, recorder: Recorder | None = None,
                 exclude: tuple[str, ...] = (), compress_images: bool = True, png_level: int = 3,
                 rescan_period_s: float = 1.0, node_name: str = "ca3p_recorder",
                 recorder_options: dict | None = None, **node_kwargs):
        super().__init__(node_name, **node_kwargs)
        if (path is None) == (recorder is None):
            raise ValueError("give exactly one of path and recorder")
        self._owns_recorder = recorder is None
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        options = {"bag_metadata": True, **(recorder_options or {})}
        options["metadata"] = {"log_time": "sim" if self.sim_time else "wall", **options.get("metadata", {})}
        self.recorder = recorder or Recorder(path, **options)
        self.requested = None if topics is None else {self.resolve_topic_name(t) for t in topics}
        self._exclude = [re.compile(p) for p in exclude]
        self.compress_images, self.png_level = bool(compress_images), int(png_level)
        self.entries: dict[str, _Entry] = {}
        self._unrecordable: set[str] = set()
        self.encode_s = 0.0  # time spent PNG-coding images
        self.images_coded = 0
        self._closed = False
        self.failure: WriteFailed | None = None  # set when the file could not be written: recording stopped
        self._lock = threading.Lock()
        self.scan()
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # discovery and flushing go on before the first /clock
        self.create_timer(float(rescan_period_s), self.scan, clock=steady)
        self.create_timer(max(0.05, self.recorder.flush_period_s / 2.0), self._maybe_flush, clock=steady)
        self.get_logger().info(f"recording to {self.recorder.path} "
                               f"({'all topics' if self.requested is None else sorted(self.requested)})")

    # ------------------------------------------------------------------ discovery
    def _wanted(self, topic: str) -> bool:
        if any(p.search(topic) for p in self._exclude):
            return False
        if self.requested is not None:
            return topic in self.requested
        return topic not in DEFAULT_EXCLUDE and not any(part.startswith("_") for part in topic.split("/"))

    def scan(self) -> None:
        """Subscribe every wanted topic that has a publisher and is not subscribed yet."""
        if self._closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self.entries or topic in self._unrecordable or not types or not self._wanted(topic):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            offers = [info.qos_profile for info in infos]
            if not offers:
                continue
            if len(types) > 1:
                self.get_logger().warning(f"{topic} has several types {types}; recording {types[0]}")
            try:
                digest = next((str(i.topic_type_hash) for i in infos if i.topic_type == types[0]), "")
                self._subscribe(topic, types[0], offers, digest)
            except (ImportError, AttributeError, LookupError, ValueError) as exc:  # type not installed here
                self.get_logger().error(f"cannot record {topic} [{types[0]}]: {exc}")
                self._unrecordable.add(topic)

    def _subscribe(self, topic: str, type_name: str, offers, type_hash: str = "") -> None:
        msg_class = _import_type(type_name)
        records = [record_from_profile(p) for p in offers]
        compress = self.compress_images and type_name == IMAGE_TYPE
        if compress:
            channel = self.recorder.add_channel(topic.rstrip("/") + "/compressed", COMPRESSED_TYPE, records,
                                                {"ca3p_original_topic": topic, "ca3p_original_type": IMAGE_TYPE})
        else:
            channel = self.recorder.add_channel(topic, type_name, records, type_hash_rihs=type_hash)
        entry = _Entry(topic, type_name, channel, compress, records)
        self.entries[topic] = entry
        qos = request_for_offers(offers)
        entry.subscription = self.create_subscription(msg_class, topic, functools.partial(self._on_message, entry),
                                                      qos, raw=True)
        self.get_logger().info(f"subscribed {topic} [{type_name}] {qos.reliability.name.lower()} "
                               f"{qos.durability.name.lower()}{' -> png' if compress else ''}")

    # ------------------------------------------------------------------ messages
    def _on_message(self, entry: _Entry, data: bytes, info: dict) -> None:
        wall_ns = int(info.get("received_timestamp") or 0) or time.time_ns()
        log_ns = self.get_clock().now().nanoseconds if self.sim_time else wall_ns
        pub_ns = int(info.get("source_timestamp") or 0) or wall_ns
        entry.received += 1
        try:
            if entry.compress:
                self._write_image(entry, data, log_ns, pub_ns)
            else:
                self.recorder.write(entry.channel, data, log_ns, pub_ns)
        except WriteFailed as exc:
            self._write_failed(exc)
        except ValueError:
            if not self.recorder.closed:
                raise

    def _maybe_flush(self) -> None:
        try:
            self.recorder.maybe_flush()
        except WriteFailed as exc:
            self._write_failed(exc)

    def _write_failed(self, exc: WriteFailed) -> None:
        """The file cannot be written: say so once and stop recording (the owner of the process ends it)."""
        if self.failure is not None:
            return
        self.failure = exc
        self.get_logger().error(f"recording stopped: {exc}")
        self.close()

    def _write_image(self, entry: _Entry, data: bytes, log_ns: int, pub_ns: int) -> None:
        t0 = time.perf_counter()
        try:
            payload = compress_serialized(data, self.png_level)
        except UnsupportedEncoding as exc:
            if entry.raw_channel is None:
                self.get_logger().warning(f"{entry.topic}: {exc}; recorded raw")
                entry.raw_channel = self.recorder.add_channel(
                    entry.topic, IMAGE_TYPE, entry.qos_records, {"ca3p_note": "encoding not PNG-codable"})
            self.recorder.write(entry.raw_channel, data, log_ns, pub_ns)
            return
        self.encode_s += time.perf_counter() - t0
        self.images_coded += 1
        self.recorder.write(entry.channel, payload, log_ns, pub_ns)

    # ------------------------------------------------------------------ end
    def close(self) -> None:
        """Stop recording: drop the subscriptions and close the file (if this node opened it)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        for entry in self.entries.values():
            if entry.subscription is not None:
                self.destroy_subscription(entry.subscription)
                entry.subscription = None
        if self._owns_recorder:
            try:
                self.recorder.close()
            except WriteFailed as exc:  # no room for the summary: the file ends at its last chunk
                if self.failure is None:
                    self.failure = exc
                    self.get_logger().error(f"recording stopped: {exc}")
            if self.recorder.metadata_path is not None:
                self.get_logger().info(f"bag metadata {self.recorder.metadata_path}")
            elif self.recorder.metadata_error:
                self.get_logger().warning(self.recorder.metadata_error)

    def summary(self) -> str:
        """One line per channel: topic, type, messages written, bytes."""
        lines = [f"{c.topic} [{c.type_name}] {c.count} messages, {c.bytes} bytes" for c in self.recorder.channels]
        if self.failure is not None:
            lines.insert(0, f"written before the failure (the file keeps the first {self.failure.kept_messages}):")
        if self.images_coded:
            lines.append(f"PNG coding: {1e3 * self.encode_s / self.images_coded:.2f} ms per image "
                         f"({self.images_coded} images)")
        return "\n".join(lines)


def _import_type(type_name: str):
    """The message class of ``pkg/msg/Type``."""
    parts = type_name.split("/")
    if len(parts) != 3:
        raise ValueError(f"type {type_name!r} is not pkg/msg/Type")
    module = __import__(f"{parts[0]}.{parts[1]}", fromlist=[parts[2]])
    return getattr(module, parts[2])


class BackgroundRecording:
    """A :class:`RecordNode` spinning in its own thread and executor; :meth:`stop` closes the file."""

    def __init__(self, path, topics: list[str] | None = None, *, context=None, **kwargs):
        self.node = RecordNode(path, topics, context=context, **kwargs)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.spin = SpinThread(self.executor, name="ca3p_recorder")

    def stop(self) -> None:
        """Stop spinning, close the recording and destroy the node."""
        self.spin.stop()
        self.node.close()
        self.node.destroy_node()

    def __enter__(self) -> BackgroundRecording:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def start_recording(path, topics: list[str] | None = None, **kwargs) -> BackgroundRecording:
    """Record ``topics`` (``None`` = all) to ``path`` in a background thread of this process."""
    return BackgroundRecording(path, topics, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ca3p-record", description="Record ROS 2 topics to an MCAP file (ros2 profile).")
    p.add_argument("--out", "-o", required=True, help="output .mcap file (overwritten)")
    p.add_argument("--topics", nargs="+", default=None, help="topics to record (default: all)")
    p.add_argument("--all", "-a", action="store_true", help="record every discovered topic (the default)")
    p.add_argument("--exclude", nargs="+", default=(), help="regular expressions of topics not to record")
    p.add_argument("--no-compress-images", action="store_true", help="record sensor_msgs/Image raw")
    p.add_argument("--png-level", type=int, default=3, choices=range(10), help="PNG zlib level 0-9 (default 3)")
    p.add_argument("--chunk-size", type=int, default=1 << 20, help="chunk size in bytes (default 1 MiB)")
    p.add_argument("--flush-period", type=float, default=1.0, help="longest time between chunk writes, s")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    p.add_argument("--rescan-period", type=float, default=1.0, help="topic discovery period, s")
    p.add_argument("--no-bag-metadata", action="store_true",
                   help="do not write metadata.yaml (rosbag2) beside the file on close")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    if args.all and args.topics:
        build_parser().error("give --topics or --all, not both")
    stop = StopEvent()  # set by the signal handlers
    apply_to_current_process()  # the shipped Fast DDS profile: big images over shared memory, not lost
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = RecordNode(args.out, args.topics, exclude=tuple(args.exclude), compress_images=not args.no_compress_images,
                      png_level=args.png_level, rescan_period_s=args.rescan_period,
                      recorder_options={"chunk_size": args.chunk_size, "flush_period_s": args.flush_period,
                                        "compression": args.compression, "bag_metadata": not args.no_bag_metadata})
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set() and node.failure is None:
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.close()
        _say(f"{'closed' if node.failure is None else 'stopped recording'} {args.out}\n{node.summary()}\n"
             f"process CPU time {time.process_time():.2f} s")
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    if node.failure is not None:
        return EXIT_DISK_FULL if node.failure.disk_full else EXIT_WRITE_FAILED
    return 0


def _say(text: str) -> None:
    """Print ``text``; where stdout is a file on the full disk, drop it (the exit code still tells)."""
    try:
        print(text, flush=True)
    except OSError:
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - else the interpreter's exit flush fails again


if __name__ == "__main__":
    sys.exit(main())
