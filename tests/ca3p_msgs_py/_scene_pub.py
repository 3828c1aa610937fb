"""Helper process for test_dds: publishes ``moved_scene(<scene>)`` as scene state at 10 Hz until stopped."""

import sys

import rclpy
from ca3p_msgs_py.codecs.scene_markers import scene_to_markers
from ca3p_msgs_py.ros.qos import qos_for
from ca3p_msgs_py.ros.spin import spin_until_shutdown
from ca3p_msgs_py.scene_io import load_scene
from rclpy.executors import SingleThreadedExecutor
from visualization_msgs.msg import MarkerArray

from ca3p_msgs_py import names


def moved_scene(name: str):
    """The scene every body shifted and turned; stamps and confidences by body index."""
    scene = load_scene(name)
    scene = scene.with_poses({b.name: (b.pose[0] + 0.003 * (i + 1), b.pose[1] + 0.002 * i, b.pose[2] - 0.1 * i)
                              for i, b in enumerate(scene.bodies)})
    stamps = {b.name: 2_000_000_000 + 1000 * i for i, b in enumerate(scene.bodies) if i != 2}  # body 2 never seen
    conf = {b.name: 1.0 - 0.125 * i for i, b in enumerate(scene.bodies)}
    return scene, stamps, conf


def main() -> int:
    scene, stamps, conf = moved_scene(sys.argv[1])
    msg = scene_to_markers(scene, stamps, conf)
    rclpy.init()
    node = rclpy.create_node("ca3p_test_scene_pub")
    pub = node.create_publisher(MarkerArray, names.SCENE_STATE, qos_for(names.SCENE_STATE))
    node.create_timer(0.1, lambda: pub.publish(msg))
    print("publishing", len(msg.markers), "markers", flush=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spin_until_shutdown(executor)  # Ctrl-C, SIGTERM or shutdown: a clean end (the test asserts exit 0)
    node.destroy_node()
    rclpy.try_shutdown()
    print("stopped cleanly", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
