"""Test publisher process: the suite's topic types at a fixed rate, deterministic content.

Round i (i = 0..count-1, at --rate Hz, after every publisher has a subscriber): a 640x480 rgb8
``Image`` (``synthetic_frame(i)``, stamp sec 1000 + i) on /camera/image_raw (sensor QoS), a
``MarkerArray`` on /scene/state, a ``DiagnosticArray`` on /diagnostics, a ``TwistStamped`` on
/pusher/cmd_vel, a ``Clock`` of i * 0.1 s on /clock and, every 5th round, a latched
``JointTrajectory`` on /plan/control. Prints ``SENT {json counts}`` at the end.
"""

import argparse
import array
import json
import sys
import time

import rclpy
from builtin_interfaces.msg import Duration
from ca3p_bringup.benchmark import synthetic_frame
from ca3p_msgs_py.ros.qos import CLOCK_QOS, LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

TOPICS = {"/camera/image_raw": (Image, SENSOR_QOS), "/scene/state": (MarkerArray, RELIABLE_QOS),
          "/diagnostics": (DiagnosticArray, RELIABLE_QOS), "/pusher/cmd_vel": (TwistStamped, RELIABLE_QOS),
          "/clock": (Clock, CLOCK_QOS), "/plan/control": (JointTrajectory, LATCHED_QOS)}


def messages(i: int) -> dict:
    img = Image(height=480, width=640, encoding="rgb8", step=640 * 3)
    img.header.stamp.sec, img.header.frame_id = 1000 + i, "camera_optical_frame"
    img.data = array.array("B", synthetic_frame(i).tobytes())
    markers = MarkerArray(markers=[Marker(id=k, ns="movable", type=Marker.CUBE, text=f"box{k}") for k in range(3)])
    for k, m in enumerate(markers.markers):
        m.header.frame_id = "world"
        m.pose.position.x, m.pose.orientation.w = float(0.01 * i + k), 1.0
    diag = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.OK, name="planner", message=f"round {i}",
                                                    values=[KeyValue(key="round", value=str(i))])])
    twist = TwistStamped()
    twist.header.frame_id, twist.twist.linear.x = "world", float(0.001 * i)
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = i // 10, (i % 10) * 100_000_000
    out = {"/camera/image_raw": img, "/scene/state": markers, "/diagnostics": diag, "/pusher/cmd_vel": twist,
           "/clock": clock}
    if i % 5 == 0:
        traj = JointTrajectory(joint_names=["x", "y", "theta"])
        traj.header.stamp.sec = i
        traj.points = [JointTrajectoryPoint(positions=[float(i), 0.5, -0.25], time_from_start=Duration(sec=s))
                       for s in range(3)]
        out["/plan/control"] = traj
    return out


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--count", type=int, default=20)
    p.add_argument("--rate", type=float, default=10.0)
    p.add_argument("--linger", type=float, default=1.5)
    p.add_argument("--wait-for", nargs="+", default=list(TOPICS), help="topics that must have a subscriber first")
    args = p.parse_args()
    rclpy.init()
    node = rclpy.create_node("ca3p_test_publisher")
    pubs = {t: node.create_publisher(cls, t, qos) for t, (cls, qos) in TOPICS.items()}
    deadline = time.monotonic() + 30.0
    while any(pubs[t].get_subscription_count() == 0 for t in args.wait_for):
        if time.monotonic() > deadline:
            print("NO SUBSCRIBER on", [t for t in args.wait_for if pubs[t].get_subscription_count() == 0], flush=True)
            return 1
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)
    print("publishing", flush=True)
    sent = {t: 0 for t in TOPICS}
    t0 = time.monotonic()
    for i in range(args.count):
        for topic, msg in messages(i).items():
            pubs[topic].publish(msg)
            sent[topic] += 1
        time.sleep(max(0.0, t0 + (i + 1) / args.rate - time.monotonic()))
    time.sleep(args.linger)
    print("SENT " + json.dumps(sent), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
