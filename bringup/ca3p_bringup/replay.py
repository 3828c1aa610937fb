"""Replay an MCAP recording onto ROS 2 topics (console script ``ca3p-replay`` / ``replay``).

``ca3p-replay RUN [--rate R] [--topics T ...] [--start-offset S] [--duration S] [--remap FROM:=TO ...]
[--loop] [--info]`` (``RUN``: the ``.mcap`` file or its bag folder) republishes every message at its
recorded log time (scaled by ``1/R``) on its recorded topic, as serialized bytes (no round trip),
with the QoS the recorded publishers offered made reliable (:func:`ca3p_bringup.ros_qos.player_offer`:
a reliable offer also matches best-effort subscribers, and lets a reliable subscriber count every
message). Reading and image decoding run in a thread of their own, a bounded queue ahead of the
publishing loop, so a slow decode does not make publishing late; the process uses the shipped Fast DDS
profile (large images over shared memory: with Fast DDS's default 512 KB segment most best-effort
frames were lost).

- Images the recorder stored as PNG (``<topic>/compressed`` channels with ``ca3p_original_topic``
  metadata, :mod:`ca3p_bringup.record_node`) are decoded and published as ``sensor_msgs/Image`` on
  the original topic, bit-exact to what was recorded (``--no-decode-images``: publish the
  ``CompressedImage`` on ``<topic>/compressed`` instead, which perception also takes).
- ``/clock``: a recorded ``/clock`` is republished as it was; a recording without one gets a
  ``rosgraph_msgs/Clock`` synthesised from the log times at ``--clock-hz`` (100 Hz), so nodes with
  ``use_sim_time`` run on the recording's time.
- ``--start-offset S`` skips the first ``S`` seconds (log time) of the recording, ``--duration S``
  plays ``S`` seconds from there; ``--remap FROM:=TO`` (repeatable) publishes topic ``FROM`` (a
  recorded name, the original image topic or ``/clock``) on ``TO``.
- ``--topics`` takes recorded topic names or the original image topic; ``--wait-for T ...`` waits
  until those (published, remapped) topics have a subscriber before playing, then ``--delay``.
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

from ca3p_msgs_py.process import StopEvent

from .bag_metadata import storage_file_of
from .bag_reader import Recording, format_info
from .player import LATE_S, Player, PlayStats, _import_type, parse_remaps  # noqa: F401 - the player's API here too

EXIT_DAMAGED = 3  # the file has damaged chunks or messages (reported, skipped)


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
    p.add_argument("file", help="the .mcap recording, or its bag (run) folder")
    p.add_argument("--rate", "-r", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="start S seconds (log time) after the recording's first message")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="play S seconds (log time), then stop")
    p.add_argument("--remap", action="append", default=[], metavar="FROM:=TO",
                   help="publish topic FROM (recorded, original image topic or /clock) on TO; repeatable")
    p.add_argument("--topics", nargs="+", default=None, help="only these topics (recorded or original image names)")
    p.add_argument("--info", action="store_true",
                   help="print what the file holds, check every chunk CRC and image, list the damage, exit")
    p.add_argument("--loop", "-l", action="store_true", help="start again at the end")
    p.add_argument("--clock-hz", type=float, default=100.0, help="rate of the synthesised /clock (0: none)")
    p.add_argument("--no-decode-images", action="store_true", help="publish recorded CompressedImage as it is")
    p.add_argument("--delay", type=float, default=0.5, help="seconds between creating publishers and playing")
    p.add_argument("--wait-for", nargs="+", default=(), metavar="TOPIC",
                   help="before playing, wait (up to --wait-timeout s) until these topics have a subscriber")
    p.add_argument("--wait-count", type=int, default=1, metavar="N",
                   help="with --wait-for: wait until each of those topics has N subscribers (default 1)")
    p.add_argument("--wait-timeout", type=float, default=30.0)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(_strip_ros_args(argv)[1:])
    try:
        recording = Recording(storage_file_of(args.file))
    except (FileNotFoundError, ValueError) as exc:
        print(f"ca3p-replay: {exc}", file=sys.stderr)
        return 2
    if args.info:
        info = recording.info()
        print(format_info(info))
        return EXIT_DAMAGED if info.damage else 0
    try:
        remap = parse_remaps(args.remap)
        if not args.rate > 0 or args.clock_hz < 0 or not args.start_offset >= 0 or \
                (args.duration is not None and not args.duration > 0):
            raise ValueError(f"--rate and --duration must be > 0, --clock-hz and --start-offset >= 0 (got "
                             f"{args.rate}, {args.duration}, {args.clock_hz}, {args.start_offset})")
    except ValueError as exc:
        print(f"ca3p-replay: {exc}", file=sys.stderr)
        return 2
    import rclpy
    from ca3p_msgs_py.environment import apply_to_current_process
    from rclpy.signals import SignalHandlerOptions

    stop = StopEvent()  # set by the signal handlers
    apply_to_current_process()  # the shipped Fast DDS profile: 640x480 images over shared memory
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = rclpy.create_node("ca3p_replay")
    try:
        player = Player(node, recording, rate=args.rate, topics=args.topics, clock_hz=args.clock_hz,
                        decode_images=not args.no_decode_images, start_offset_s=args.start_offset,
                        duration_s=args.duration, remap=remap)
        try:
            player.prepare()
        except ValueError as exc:
            print(f"ca3p-replay: {exc}", file=sys.stderr)
            return 2
        if args.wait_for:
            try:
                missing = player.wait_for_subscribers(list(args.wait_for), args.wait_timeout, stop,
                                                      args.wait_count)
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
              f"published {dict(sorted(stats.published.items()))}, late by > {LATE_S:g} s {stats.late} "
              f"(at most {stats.max_late_s:.3f} s)", flush=True)
        if stats.damaged_chunks or stats.damaged_messages:
            print(f"ca3p-replay: skipped {stats.damaged_chunks} damaged chunk(s) ({stats.lost_messages} messages) "
                  f"and {stats.damaged_messages} damaged message(s) of {args.file}", file=sys.stderr, flush=True)
        stop.wait(0.3)  # let the last messages leave (best-effort subscribers acknowledge nothing)
        if not player.wait_for_acknowledgements():
            print("ca3p-replay: some reliable subscribers did not acknowledge the last messages", file=sys.stderr)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return EXIT_DAMAGED if stats.damaged_chunks or stats.damaged_messages else 0


if __name__ == "__main__":
    sys.exit(main())
