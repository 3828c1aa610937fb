"""Test process for the interface packages built at set-up (tf2_msgs, nav2_msgs).

Publishes one latched ``tf2_msgs/msg/TFMessage`` (world -> probe, x = 0.25 m) on ``ca3p_test/tf`` and serves
``nav2_msgs/action/ComputePathToPose`` on ``ca3p_test/compute_path_to_pose``: the result's path is
[start, goal] of the request, ``error_code`` NONE and ``error_msg`` the planner_id it was given.
Prints ``ready`` once both exist; runs until SIGINT.
"""

import rclpy
from ca3p_msgs_py.ros.qos import LATCHED_QOS
from ca3p_msgs_py.ros.spin import spin_until_shutdown
from geometry_msgs.msg import TransformStamped
from nav2_msgs.action import ComputePathToPose
from rclpy.action import ActionServer
from rclpy.executors import SingleThreadedExecutor
from tf2_msgs.msg import TFMessage


def execute(goal_handle):
    request = goal_handle.request
    result = ComputePathToPose.Result()
    result.path.header.frame_id = request.goal.header.frame_id
    result.path.poses = [request.start, request.goal]
    result.planning_time.nanosec = 1000
    result.error_code = ComputePathToPose.Result.NONE
    result.error_msg = request.planner_id
    goal_handle.succeed()
    return result


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("ca3p_test_iface_node")
    pub = node.create_publisher(TFMessage, "ca3p_test/tf", LATCHED_QOS)
    transform = TransformStamped()
    transform.header.frame_id, transform.child_frame_id = "world", "probe"
    transform.transform.translation.x, transform.transform.rotation.w = 0.25, 1.0
    pub.publish(TFMessage(transforms=[transform]))
    ActionServer(node, ComputePathToPose, "ca3p_test/compute_path_to_pose", execute)
    print("ready", flush=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        spin_until_shutdown(executor)  # Ctrl-C, SIGTERM or shutdown: a clean end
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
