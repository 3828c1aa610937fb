"""Codecs between the CA3P types and standard ROS 2 messages (see ``docs/contract.md``).

They import message packages, numpy and the pure contract only, never rclpy node APIs, so they
work in any process (nodes, tests, the MCAP recorder) without a ROS graph.

- :mod:`.time`: ns ⇄ ``builtin_interfaces/Time``, seconds ⇄ ``Duration``.
- :mod:`.pose`: planar pose ⇄ ``geometry_msgs/Pose``/``PoseStamped`` (goal, /plan start and goal).
- :mod:`.scene_markers`: scene ⇄ ``visualization_msgs/MarkerArray`` (scene state).
- :mod:`.plan_msgs`: plan ⇄ ``nav_msgs/Path`` and ⇄ ``trajectory_msgs/JointTrajectory``.
- :mod:`.diagnostics`: key values ⇄ ``diagnostic_msgs/DiagnosticArray``; the planner status.
- :mod:`.plan_markers`: plan visualisation ``MarkerArray``.
- :mod:`.plan_request`: the ``/plan`` request (``nav_msgs/srv/GetPlan``) and the pusher command
  (``TwistStamped``).

Errors are :class:`ca3p_msgs_py.errors.CodecError` naming the message field.
"""
