"""The ROS-facing part of the contract (imports rclpy): QoS profiles. See ``docs/contract.md``."""
