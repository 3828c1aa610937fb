"""QoS profiles of the CA3P topics (imports ``rclpy.qos`` only).

- :data:`SENSOR_QOS`: camera image and CameraInfo: best effort, volatile, KEEP_LAST 1. A late
  frame is worth nothing; a subscriber must also be best effort or reliable-compatible
  (a reliable subscriber does not match a best-effort publisher).
- :data:`LATCHED_QOS`: plans (path, control sequence), plan markers, camera pose: reliable,
  transient local, KEEP_LAST 1: a subscriber that starts late still gets the last message.
  The subscriber must be transient local too to receive the stored message.
- :data:`RELIABLE_QOS`: commands, diagnostics, scene state, goal: reliable, volatile, KEEP_LAST 10.
- :data:`SERVICE_QOS`: the ``/plan`` server: reliable, volatile, KEEP_LAST :data:`BURST_DEPTH`.
- :data:`STATUS_QOS`: the planner's status publisher on ``/diagnostics``: :data:`RELIABLE_QOS` with
  KEEP_LAST :data:`BURST_DEPTH` (history depth is no part of QoS matching: every reliable subscriber matches).
- :data:`TF_QOS` / :data:`TF_STATIC_QOS`: ``/tf`` and ``/tf_static``, tf2_ros's broadcaster profiles
  (reliable, volatile, KEEP_LAST 100; reliable, transient local, KEEP_LAST 1).
- :data:`TOPIC_QOS`: the profile of every topic in :mod:`ca3p_msgs_py.names`.

Example::

    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from ca3p_msgs_py import names
    from ca3p_msgs_py.ros.qos import LATCHED_QOS, qos_for

    node.create_publisher(Path, names.PLAN_PATH, LATCHED_QOS)
    node.create_subscription(PoseStamped, names.GOAL_POSE, on_goal, qos_for(names.GOAL_POSE))
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import names

SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                        history=HistoryPolicy.KEEP_LAST, depth=1)
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         history=HistoryPolicy.KEEP_LAST, depth=1)
RELIABLE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                          history=HistoryPolicy.KEEP_LAST, depth=10)
#: Requests (and their statuses) a burst may hold at once. The services default (KEEP_LAST 10) let the 11th
#: request waiting in the server's queue push the oldest out, and that caller got no answer at all; every
#: request is answered within milliseconds (``busy`` while a plan runs), so this depth is never filled.
BURST_DEPTH = 1000
SERVICE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                         history=HistoryPolicy.KEEP_LAST, depth=BURST_DEPTH)
STATUS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                        history=HistoryPolicy.KEEP_LAST, depth=BURST_DEPTH)
#: /clock: what rclpy's time source subscribes with (best effort would also match).
CLOCK_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                       history=HistoryPolicy.KEEP_LAST, depth=1)
#: /tf: tf2_ros's DynamicBroadcasterQoS, so tf2 listeners and RViz match it as they match tf2_ros broadcasters.
TF_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                    history=HistoryPolicy.KEEP_LAST, depth=100)
#: /tf_static: tf2_ros's StaticBroadcasterQoS; each publisher sends all its static frames in one message.
TF_STATIC_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                           history=HistoryPolicy.KEEP_LAST, depth=1)

#: QoS of every topic of the contract, by its name in :mod:`ca3p_msgs_py.names`.
TOPIC_QOS: dict[str, QoSProfile] = {
    names.CLOCK: CLOCK_QOS,
    names.CAMERA_IMAGE: SENSOR_QOS,
    names.CAMERA_INFO: SENSOR_QOS,
    names.PERCEPTION_DEBUG_IMAGE: SENSOR_QOS,
    names.CAMERA_POSE: LATCHED_QOS,
    names.PLAN_PATH: LATCHED_QOS,
    names.PLAN_CONTROL: LATCHED_QOS,
    names.PLAN_MARKERS: LATCHED_QOS,
    names.GOAL_POSE: RELIABLE_QOS,
    names.DIAGNOSTICS: RELIABLE_QOS,
    names.SCENE_STATE: RELIABLE_QOS,
    names.SCENE_GROUND_TRUTH: RELIABLE_QOS,
    names.PUSHER_COMMAND: RELIABLE_QOS,
    names.ROD_TIP_POSE: RELIABLE_QOS,
    names.JOINT_STATES: RELIABLE_QOS,
    names.ROBOT_MARKERS: RELIABLE_QOS,
    names.TF: TF_QOS,
    names.TF_STATIC: TF_STATIC_QOS,
}


def qos_for(topic: str) -> QoSProfile:
    """The contract's QoS of ``topic`` (a name from :mod:`ca3p_msgs_py.names`, with or without a
    leading ``/``); raises ``KeyError`` naming the topic for one the contract does not define."""
    for key in (topic, topic.lstrip("/"), "/" + topic.lstrip("/")):
        if key in TOPIC_QOS:
            return TOPIC_QOS[key]
    raise KeyError(f"topic {topic!r} is not in the CA3P contract (ca3p_msgs_py.names)")
