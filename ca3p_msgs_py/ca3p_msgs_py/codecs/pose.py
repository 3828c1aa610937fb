"""Planar poses ⇄ ``geometry_msgs/Pose`` / ``PoseStamped`` (the goal, /plan's start and goal).

A planar pose ``(x, y, theta)`` (m, m, rad) maps to position ``(x, y, z)`` and the yaw
quaternion ``(0, 0, sin(theta/2), cos(theta/2))``. Decoding projects any quaternion on yaw.
An all-zero quaternion is the contract's "no pose / the target's current pose" (the /plan start):
:func:`planar_from_pose` returns ``None`` for it. NaN or infinite values raise
:class:`~ca3p_msgs_py.errors.CodecError` naming the field.

Example::

    from ca3p_msgs_py.codecs.pose import pose_stamped, planar_from_pose_stamped
    goal = pose_stamped((0.25, 0.45, 1.5708), stamp_ns=0)          # what RViz's 2D Goal Pose sends
    pose = planar_from_pose_stamped(goal)                          # (0.25, 0.45, 1.5708)
    start = planar_from_pose_stamped(request.start)                # None: "current pose"
"""

from __future__ import annotations

import math

from geometry_msgs.msg import Pose, PoseStamped, Quaternion

from ..errors import CodecError
from ..names import WORLD_FRAME
from .time import ns_to_time

#: Quaternions with a norm below this are "zero" (the current-pose convention).
ZERO_QUATERNION_NORM = 1e-6


def yaw_quaternion(theta: float) -> Quaternion:
    """Unit quaternion of a rotation ``theta`` (rad) about +z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(float(theta) / 2.0), w=math.cos(float(theta) / 2.0))


def yaw_from_quaternion(q: Quaternion) -> float:
    """Yaw (rad, in [-pi, pi]) of any quaternion (its rotation's heading about +z)."""
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose_from_planar(pose, z: float = 0.0) -> Pose:
    """``Pose`` of a planar pose ``(x, y, theta)`` at height ``z`` (m)."""
    x, y, theta = (float(v) for v in pose)
    out = Pose()
    out.position.x, out.position.y, out.position.z = x, y, float(z)
    out.orientation = yaw_quaternion(theta)
    return out


def planar_from_pose(pose: Pose, field: str = "pose") -> tuple[float, float, float] | None:
    """``(x, y, theta)`` of a ``Pose``; ``None`` for an all-zero quaternion; ``CodecError`` on NaN."""
    p, q = pose.position, pose.orientation
    for name, v in (("position.x", p.x), ("position.y", p.y), ("position.z", p.z),
                    ("orientation.x", q.x), ("orientation.y", q.y), ("orientation.z", q.z), ("orientation.w", q.w)):
        if not math.isfinite(v):
            raise CodecError(f"{field}.{name}", f"must be finite, got {v}")
    if math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) < ZERO_QUATERNION_NORM:
        return None
    return float(p.x), float(p.y), yaw_from_quaternion(q)


def pose_stamped(pose, stamp_ns: int = 0, frame_id: str = WORLD_FRAME, z: float = 0.0) -> PoseStamped:
    """``PoseStamped`` of a planar pose in ``frame_id`` (default ``world``)."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.pose = pose_from_planar(pose, z)
    return msg


def current_pose_request(frame_id: str = WORLD_FRAME) -> PoseStamped:
    """The /plan start that means "the target's current pose": all-zero quaternion."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.pose.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    return msg


def planar_from_pose_stamped(msg: PoseStamped, expected_frame: str | None = WORLD_FRAME,
                             field: str = "pose") -> tuple[float, float, float] | None:
    """``(x, y, theta)`` of a ``PoseStamped``; ``None`` for a zero quaternion.

    Raises ``CodecError`` (field ``<field>.header.frame_id``) when ``expected_frame`` is given and
    the frame differs (an empty frame id counts as ``world``), and on NaN values.
    """
    frame = msg.header.frame_id.lstrip("/") or WORLD_FRAME
    if expected_frame is not None and frame != expected_frame:
        raise CodecError(f"{field}.header.frame_id", f"must be {expected_frame!r}, got {msg.header.frame_id!r}")
    return planar_from_pose(msg.pose, f"{field}.pose")
