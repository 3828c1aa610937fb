"""``ca3p-replay-bench``: how many camera frames of a recording a replay delivers, and how many perception uses.

``ca3p-replay-bench RUN [--rate R] [--scene NAME]`` (``RUN``: a run folder, a bag folder or a ``.mcap``
file) plays the recording's camera (``/camera/image_raw``, ``/camera/camera_info``, ``/clock``) with
``ca3p-replay`` at ``--rate`` into a fresh ``ca3p-perception-node`` started as the bringup starts it
(``use_sim_time``, its parameter file; the debug image off), each its own process on a private
``ROS_DOMAIN_ID``. This process counts

- ``recorded``: camera images in the recording;
- ``delivered``: images that reached a reliable KEEP_ALL subscription of its own (what the player put
  on the wire: a reliable subscriber matches only a reliable publisher, and loses nothing);
- ``perception``: frames perception itself reports as processed (its ``ca3p_perception: markers``
  statuses with a ``time_per_frame_ms``, taken reliably, KEEP_ALL), and the frames it skipped (before
  its first CameraInfo, say).

Perception subscribes best effort with KEEP_LAST 1 (a late frame is worth nothing live): a frame that
arrives while it still works on the one before replaces the waiting one. ``--json FILE`` writes the
figures. The scene comes from ``summary.json`` beside the recording unless ``--scene`` is given.
Exit codes: 0 done, 2 bad arguments or recording, 3 the replay or perception failed.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import time
from pathlib import Path

from .bag_metadata import storage_file_of
from .bag_reader import Recording

IMAGE_TOPIC = "/camera/image_raw"
REPLAYED = (IMAGE_TOPIC, "/camera/camera_info", "/clock")
PERCEPTION_STATUS = "ca3p_perception: markers"
LINGER_S = 3.0  # wall s after the replay ends for the last frames to be processed and reported


def scene_of(mcap: Path, scene: str | None) -> str:
    """``scene``, else the ``scene_file`` of ``summary.json`` beside ``mcap``."""
    if scene:
        return scene
    summary = mcap.parent / "summary.json"
    try:
        return str(json.loads(summary.read_text())["scene_file"])
    except (OSError, ValueError, KeyError) as exc:
        raise FileNotFoundError(f"no scene: give --scene (no readable scene_file in {summary}: {exc})") from None


def recorded_stamps(recording: Recording) -> list[int]:
    """Header stamps (ns) of the camera images the recording holds (stored raw or as PNG), in log-time order."""
    out = []
    for _s, _c, m in recording.iter_messages(topics=[IMAGE_TOPIC, IMAGE_TOPIC + "/compressed"]):
        sec, nanosec = struct.unpack_from("<iI", m.data, 4)  # CDR: 4-byte encapsulation, then header.stamp
        out.append(sec * 1_000_000_000 + nanosec)
    return out


class Counter:
    """An rclpy node that counts images (reliable, KEEP_ALL) and perception's statuses."""

    def __init__(self, context):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Image

        self.node = rclpy.create_node("ca3p_replay_bench", context=context)
        keep_all = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE, depth=1)
        self.images: list[int] = []  # header stamps, ns
        self.processed = 0
        self.skipped = 0
        self.node.create_subscription(Image, IMAGE_TOPIC, self._on_image, keep_all, raw=False)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_status, keep_all)

    def _on_image(self, msg) -> None:
        self.images.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)

    def _on_status(self, msg) -> None:
        for st in msg.status:
            if st.name != PERCEPTION_STATUS:
                continue
            if any(kv.key == "time_per_frame_ms" for kv in st.values):
                self.processed += 1
            else:
                self.skipped += 1


def run_bench(run: str | Path, rate: float = 1.0, scene: str | None = None, log_dir: Path | None = None,
              timeout_s: float = 600.0) -> dict:
    """Replay ``run`` into perception once; returns the figures (module docstring)."""
    import tempfile

    import rclpy
    from ca3p_msgs_py.environment import apply_to_current_process, reserve_domain_id
    from ca3p_msgs_py.process import resolve_executable
    from ca3p_msgs_py.process_group import ProcessGroup, spin_until
    from rclpy.executors import SingleThreadedExecutor

    from .bringup_config import node_launch, parse_command_line

    mcap = storage_file_of(run)
    recording = Recording(mcap)
    scene_name = scene_of(mcap, scene)
    stamps = recorded_stamps(recording)
    recorded = len(stamps)
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="ca3p_replay_bench_"))
    cfg = parse_command_line(["--scene", scene_name, "--out", str(log_dir), "--param",
                              "perception:publish_debug_image:=false"])
    launch = node_launch(cfg, "perception")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # the bench's traffic stays on this host
    apply_to_current_process()
    with reserve_domain_id() as domain, ProcessGroup(log_dir=log_dir, domain_id=domain.domain_id) as group:
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain.domain_id)
        executor = SingleThreadedExecutor(context=context)
        try:
            counter = Counter(context)
            executor.add_node(counter.node)
            perception = group.start(launch.argv, name="perception", ros_args=launch.ros_args, env=None)
            spin_until(executor, lambda: counter.node.count_publishers("/scene/state") > 0, 60.0)
            replay = group.start([resolve_executable("ca3p-replay"), str(mcap), "--topics", *REPLAYED,
                                  "--wait-for", IMAGE_TOPIC, "--wait-count", "2", "--delay", "1.0",
                                  "--rate", f"{rate:g}"],
                                 name="replay", env=None)
            t0 = time.monotonic()
            spin_until(executor, lambda: replay.poll() is not None, timeout_s)
            wall = time.monotonic() - t0
            spin_until(executor, lambda: False, LINGER_S)
            failed = [p.name for p in (replay, perception) if p.poll() not in (None, 0)]
            replay_code = replay.poll()
            got = set(counter.images)
            missing = [i for i, t in enumerate(stamps) if t not in got]
            result = {"recording": str(mcap), "scene": scene_name, "rate": rate, "recorded": recorded,
                      "delivered": len(counter.images), "distinct_delivered": len(got),
                      "missing_frames": missing,
                      "perception_processed": counter.processed, "perception_skipped": counter.skipped,
                      "replay_exit": replay_code, "replay_wall_s": round(wall, 2), "failed": failed,
                      "logs": str(log_dir), "domain_id": domain.domain_id}
        finally:
            executor.shutdown(timeout_sec=1.0)
            rclpy.try_shutdown(context=context)
    return result


def format_result(r: dict) -> str:
    """The bench's table."""
    def pct(n: int) -> str:
        return f"{100.0 * n / r['recorded']:.1f} %" if r["recorded"] else "-"

    return (f"replay of {r['recording']} at rate {r['rate']:g} ({r['scene']}), {r['replay_wall_s']} s wall\n"
            f"  recorded camera images         {r['recorded']:6d}\n"
            f"  delivered (reliable KEEP_ALL)  {r['delivered']:6d}  {pct(r['delivered'])}"
            f"{'  missing frames ' + str(r['missing_frames'][:20]) if r['missing_frames'] else ''}\n"
            f"  perception processed           {r['perception_processed']:6d}  {pct(r['perception_processed'])}"
            f"  (skipped {r['perception_skipped']})")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ca3p-replay-bench", description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="run folder, bag folder or .mcap recording")
    p.add_argument("--rate", type=float, default=1.0, help="ca3p-replay --rate (default 1)")
    p.add_argument("--scene", default=None, help="scene of the recording (default: summary.json's scene_file)")
    p.add_argument("--json", default=None, help="write the figures to this file")
    p.add_argument("--logs", default=None, help="folder for the processes' logs (default: a temporary one)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not args.rate > 0:
        print(f"ca3p-replay-bench: --rate must be > 0, got {args.rate}", file=sys.stderr)
        return 2
    try:
        result = run_bench(args.run, args.rate, args.scene, Path(args.logs) if args.logs else None)
    except (FileNotFoundError, ValueError) as exc:
        print(f"ca3p-replay-bench: {exc}", file=sys.stderr)
        return 2
    print(format_result(result), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    if result["failed"]:
        print(f"ca3p-replay-bench: {', '.join(result['failed'])} failed; logs in {result['logs']}", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
