"""Planar poses ⇄ ``geometry_msgs/Pose`` / ``PoseStamped`` (the goal, /plan's start and goal).

A planar pose ``(x, y, theta)`` (m, m, rad) maps to position ``(x, y, z)`` and the yaw
quaternion ``(0, 0, sin(theta/2), cos(theta/2))``. Decoding normalises the quaternion first (a
sender's ``(0, 0, 5, 5)`` is 90 deg like ``(0, 0, 0.7071, 0.7071)``), then projects its rotation on
yaw: :func:`yaw_from_quaternion` is the one reader of a quaternion, and every decoder uses it.

Refused with :class:`~ca3p_msgs_py.errors.CodecError` naming the field: NaN or infinite values, a
zero quaternion (norm below :data:`ZERO_QUATERNION_NORM`) and one whose norm exceeds
:data:`MAX_QUATERNION_NORM` (components such as 1e300 are a corrupt message, not a scaled rotation).
The one exception is the /plan start, where an all-zero quaternion is the contract's "the target's
current pose": ``planar_from_pose(..., zero_is_current=True)`` returns ``None`` for it.

Example::

    from ca3p_msgs_py.codecs.pose import pose_stamped, planar_from_pose_stamped
    goal = pose_stamped((0.25, 0.45, 1.5708), stamp_ns=0)          # what RViz's 2D Goal Pose sends
    pose = planar_from_pose_stamped(goal)                          # (0.25, 0.45, 1.5708)
    start = planar_from_pose_stamped(request.start, zero_is_current=True)   # None: "current pose"
"""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import Pose, PoseStamped, Quaternion

from ..errors import CodecError
from ..names import WORLD_FRAME
from .time import ns_to_time

#: Quaternions with a norm below this are "zero": no rotation can be read from them (the /plan start's
#: "current pose" convention).
ZERO_QUATERNION_NORM = 1e-6
#: Largest accepted quaternion norm: beyond it the squared norm overflows float64 (about 1.3e154), where no
#: sender's arithmetic produces a rotation; such components are refused rather than normalised.
MAX_QUATERNION_NORM = math.sqrt(sys.float_info.max)


def yaw_quaternion(theta: float) -> Quaternion:
    """Unit quaternion of a rotation ``theta`` (rad) about +z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(float(theta) / 2.0), w=math.cos(float(theta) / 2.0))


def quaternion_norm(q: Quaternion, field: str = "orientation") -> float:
    """The norm of ``q``, computed without overflow (``math.hypot``); ``CodecError`` naming
    ``<field>.x`` ... when a component is NaN or infinite."""
    comps = (float(q.x), float(q.y), float(q.z), float(q.w))
    for name, v in zip("xyzw", comps):
        if not math.isfinite(v):
            raise CodecError(f"{field}.{name}", f"must be finite, got {v}")
    return math.hypot(*comps)


def unit_quaternion(q: Quaternion, field: str = "orientation") -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of ``q`` scaled to norm 1; ``CodecError`` naming ``field`` when it is not finite, zero
    (norm < :data:`ZERO_QUATERNION_NORM`) or too large (norm > :data:`MAX_QUATERNION_NORM`)."""
    norm = quaternion_norm(q, field)
    if norm < ZERO_QUATERNION_NORM:
        raise CodecError(field, f"the zero quaternion (norm {norm:.3g}) is no rotation")
    if norm > MAX_QUATERNION_NORM:
        raise CodecError(field, f"quaternion norm {norm:.3g} exceeds {MAX_QUATERNION_NORM:.3g}: not a rotation")
    return float(q.x) / norm, float(q.y) / norm, float(q.z) / norm, float(q.w) / norm


def yaw_from_quaternion(q: Quaternion, field: str = "orientation") -> float:
    """Yaw (rad, in [-pi, pi]) of a quaternion of any non-zero norm (normalised first: its rotation's heading
    about +z); ``CodecError`` naming ``field`` as :func:`unit_quaternion`."""
    x, y, z, w = unit_quaternion(q, field)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose_from_planar(pose, z: float = 0.0) -> Pose:
    """``Pose`` of a planar pose ``(x, y, theta)`` at height ``z`` (m)."""
    x, y, theta = (float(v) for v in pose)
    out = Pose()
    out.position.x, out.position.y, out.position.z = x, y, float(z)
    out.orientation = yaw_quaternion(theta)
    return out


def planar_from_pose(pose: Pose, field: str = "pose", zero_is_current: bool = False
                     ) -> tuple[float, float, float] | None:
    """``(x, y, theta)`` (m, m, rad) of a ``Pose``; ``CodecError`` naming the field on a NaN, a bad quaternion
    (:func:`unit_quaternion`), or a zero one unless ``zero_is_current`` (then ``None``: "the current pose")."""
    p = pose.position
    for name, v in (("position.x", p.x), ("position.y", p.y), ("position.z", p.z)):
        if not math.isfinite(v):
            raise CodecError(f"{field}.{name}", f"must be finite, got {v}")
    if zero_is_current and quaternion_norm(pose.orientation, f"{field}.orientation") < ZERO_QUATERNION_NORM:
        return None
    return float(p.x), float(p.y), yaw_from_quaternion(pose.orientation, f"{field}.orientation")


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
                             field: str = "pose", zero_is_current: bool = False) -> tuple[float, float, float] | None:
    """``(x, y, theta)`` of a ``PoseStamped`` (see :func:`planar_from_pose`; ``None`` only for a zero quaternion
    with ``zero_is_current``).

    Raises ``CodecError`` (field ``<field>.header.frame_id``) when ``expected_frame`` is given and
    the frame differs (an empty frame id counts as ``world``), and as :func:`planar_from_pose`.
    """
    frame = msg.header.frame_id.lstrip("/") or WORLD_FRAME
    if expected_frame is not None and frame != expected_frame:
        raise CodecError(f"{field}.header.frame_id", f"must be {expected_frame!r}, got {msg.header.frame_id!r}")
    return planar_from_pose(msg.pose, f"{field}.pose", zero_is_current)
