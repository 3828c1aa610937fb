"""Test subscriber process: records what arrives on an image topic and /clock into a JSON file.

For each ``sensor_msgs/Image``: its stamp sec, encoding, size, step and the SHA-256 of its data;
for each ``/clock``: the time in ns; with ``--diagnostics``, the first status message of each
``/diagnostics`` array. ``--reliable`` subscribes reliably (a lossless count; ``--keep-all`` with
KEEP_ALL history, so a burst cannot push a frame out of its queue either). Prints ``ready``
once subscribed; exits after --seconds or after --images images and one more second, or on
SIGINT/SIGTERM, writing --out.
"""

import argparse
import hashlib
import json
import signal
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--out", required=True)
    p.add_argument("--topic", default="/camera/image_raw")
    p.add_argument("--images", type=int, default=10)
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--reliable", action="store_true", help="reliable image and diagnostics subscriptions")
    p.add_argument("--keep-all", action="store_true", help="with --reliable: KEEP_ALL history")
    p.add_argument("--diagnostics", action="store_true", help="also record /diagnostics")
    args = p.parse_args()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    node = rclpy.create_node("ca3p_test_subscriber")
    images, clocks = [], []
    best_effort = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
    image_qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE) if args.reliable else best_effort
    if args.reliable and args.keep_all:
        image_qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    diagnostics = []

    def on_image(msg):
        images.append({"sec": msg.header.stamp.sec, "nanosec": msg.header.stamp.nanosec, "encoding": msg.encoding,
                       "width": msg.width, "height": msg.height, "step": msg.step,
                       "sha256": hashlib.sha256(bytes(msg.data)).hexdigest()})

    node.create_subscription(Image, args.topic, on_image, image_qos)
    if args.diagnostics:
        node.create_subscription(DiagnosticArray, "/diagnostics",
                                 lambda m: diagnostics.append(m.status[0].message if m.status else ""), image_qos)
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
                             best_effort)
    print("ready", flush=True)
    deadline = time.monotonic() + args.seconds
    done_at = None
    while time.monotonic() < (done_at or deadline) and not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
        if done_at is None and len(images) >= args.images:
            done_at = time.monotonic() + 1.0
    with open(args.out, "w") as f:
        json.dump({"images": images, "clock_ns": clocks, "diagnostics": diagnostics}, f)
    print(f"wrote {len(images)} images, {len(clocks)} clocks", flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
