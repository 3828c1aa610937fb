"""The ``/plan`` service (``nav_msgs/srv/GetPlan``) request, and the pusher command (``TwistStamped``).

Request conventions (``docs/contract.md`` section 6): ``start`` and ``goal`` are ``PoseStamped`` in
``world``; a start with an all-zero quaternion means "the target's current pose"; ``tolerance`` (m)
is the goal position tolerance, 0 for the scene file's. :func:`parse_plan_request` checks the frame,
NaNs and quaternions (normalised; zero only in the start; too large nowhere) and raises
:class:`~ca3p_msgs_py.errors.PlanningError` with the matching :class:`~ca3p_msgs_py.errors.PlanCode`
(workspace and obstacle checks need the scene: see ``scene_io.target_placement_problem``).

Example::

    from ca3p_msgs_py.codecs.plan_request import make_plan_request, parse_plan_request
    req = make_plan_request(goal=(0.25, 0.45, 1.5708))           # start: the current pose
    try:
        r = parse_plan_request(req)     # PlanRequest(start=None, goal=(...), tolerance=0.0)
    except PlanningError as exc:
        exc.code                        # PlanCode.INVALID_FRAME, INVALID_START or INVALID_GOAL
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from geometry_msgs.msg import TwistStamped
from nav_msgs.srv import GetPlan

from ..errors import CodecError, PlanCode, PlanningError
from ..names import WORLD_FRAME
from .pose import current_pose_request, planar_from_pose_stamped, pose_stamped
from .time import ns_to_time, time_to_ns


@dataclass(frozen=True)
class PlanRequest:
    """A decoded /plan request: planar poses in ``world`` (``start`` None = current pose), tolerance m."""

    start: tuple[float, float, float] | None
    goal: tuple[float, float, float]
    tolerance: float = 0.0


def make_plan_request(goal, start=None, tolerance: float = 0.0, stamp_ns: int = 0) -> GetPlan.Request:
    """A ``GetPlan.Request`` (``start=None``: the target's current pose)."""
    req = GetPlan.Request()
    req.start = current_pose_request() if start is None else pose_stamped(start, stamp_ns)
    req.start.header.stamp = ns_to_time(stamp_ns)
    req.goal = pose_stamped(goal, stamp_ns)
    req.tolerance = float(tolerance)
    return req


def parse_plan_request(req: GetPlan.Request, frame_id: str = WORLD_FRAME) -> PlanRequest:
    """Decode and check a request; ``PlanningError`` (code and a message naming the field) when invalid."""
    poses = {}
    for which, code in (("start", PlanCode.INVALID_START), ("goal", PlanCode.INVALID_GOAL)):
        try:
            poses[which] = planar_from_pose_stamped(getattr(req, which), frame_id, field=which,
                                                    zero_is_current=which == "start")
        except CodecError as exc:
            frame = exc.field.endswith("header.frame_id")
            zero = which == "goal" and "zero quaternion" in exc.reason
            why = f"{exc}; it is only allowed for the start (current pose)" if zero else str(exc)
            raise PlanningError(PlanCode.INVALID_FRAME if frame else code, why) from None
    tol = float(req.tolerance)
    if not math.isfinite(tol) or tol < 0.0:
        raise PlanningError(PlanCode.INVALID_GOAL, f"tolerance: must be a finite value >= 0 m, got {tol}")
    return PlanRequest(poses["start"], poses["goal"], tol)


#: what a refused start that is the message default says (a caller who left ``start`` unset meant "from here")
DEFAULT_START_HINT = ("; this start is PoseStamped's default (the origin, identity quaternion): to plan from the "
                      "target's current pose send a start with an all-zero quaternion (orientation.w = 0)")


def is_default_pose(msg) -> bool:
    """Whether a ``PoseStamped``'s pose is the message default: the origin with the identity quaternion."""
    p, q = msg.pose.position, msg.pose.orientation
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def default_start_hint(code: PlanCode, start) -> str:
    """:data:`DEFAULT_START_HINT` when a request refused with ``invalid_start`` had the default start, else ``""``."""
    return DEFAULT_START_HINT if PlanCode(code) is PlanCode.INVALID_START and is_default_pose(start) else ""


def twist_command(velocity, stamp_ns: int, frame_id: str = WORLD_FRAME) -> TwistStamped:
    """The pusher command: rod tip velocity ``(vx, vy)`` or ``(vx, vy, vz)`` in m/s, ``world`` frame."""
    v = [float(c) for c in velocity] + [0.0] * (3 - len(velocity))
    if len(v) != 3 or not all(math.isfinite(c) for c in v):
        raise ValueError(f"velocity must be 2 or 3 finite numbers (m/s), got {list(velocity)}")
    msg = TwistStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = v
    return msg


def velocity_from_twist(msg: TwistStamped, frame_id: str = WORLD_FRAME) -> tuple[tuple[float, float, float], int]:
    """``((vx, vy, vz) m/s, stamp ns)`` of a pusher command; ``CodecError`` on another frame or NaN."""
    frame = msg.header.frame_id.lstrip("/") or WORLD_FRAME
    if frame != frame_id:
        raise CodecError("header.frame_id", f"must be {frame_id!r}, got {msg.header.frame_id!r}")
    v = (float(msg.twist.linear.x), float(msg.twist.linear.y), float(msg.twist.linear.z))
    for name, c in zip(("x", "y", "z"), v):
        if not math.isfinite(c):
            raise CodecError(f"twist.linear.{name}", f"must be finite, got {c}")
    return v, time_to_ns(msg.header.stamp)
