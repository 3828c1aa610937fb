"""``nav2_msgs/action/ComputePathToPose`` (navigation2's ``jazzy`` definition) ⇄ the planner's request and outcome.

Goal: ``goal`` and, when ``use_start``, ``start`` are ``PoseStamped`` in ``world``, checked as the ``/plan``
request's (:func:`~ca3p_msgs_py.codecs.plan_request.parse_plan_request`); ``use_start`` false means the target's
current pose; ``planner_id`` names the planner (``ca3p``, ``ca3p-s``, ``rrtc``; empty: the node's ``planner``).
Result: the plan's ``nav_msgs/Path`` (empty on failure), ``planning_time``, and ``error_code`` /
``error_msg`` from the :class:`~ca3p_msgs_py.errors.PlanCode` by :func:`nav2_error_code` (the table in
``docs/contract.md``); ``error_msg`` is ``"<code>: <message>"``, so a code Nav2 lacks (``busy``, ``stale_scene``)
still names itself under ``UNKNOWN``.

Example::

    from ca3p_msgs_py.codecs.nav2 import compute_path_result, parse_compute_path_goal
    request = parse_compute_path_goal(goal_handle.request)      # ComputePathRequest(start, goal, planner)
    result = compute_path_result(PlanCode.NO_PATH, "no plan within the node cap", None, 2.5)
    result.error_code                                            # ComputePathToPose.Result.NO_VALID_PATH
"""

from __future__ import annotations

from dataclasses import dataclass

from nav2_msgs.action import ComputePathToPose
from nav_msgs.msg import Path

from ..errors import CodecError, PlanCode, PlanningError
from ..names import WORLD_FRAME
from .pose import planar_from_pose_stamped
from .time import s_to_duration

Result = ComputePathToPose.Result

#: PlanCode -> Nav2 error code; a pair is (code when the message says the pose overlaps an obstacle, code
#: otherwise), for the two causes Nav2 tells apart and PlanCode does not
NAV2_ERROR_CODES: dict[PlanCode, int | tuple[int, int]] = {
    PlanCode.OK: Result.NONE,
    PlanCode.INVALID_START: (Result.START_OCCUPIED, Result.START_OUTSIDE_MAP),
    PlanCode.INVALID_GOAL: (Result.GOAL_OCCUPIED, Result.GOAL_OUTSIDE_MAP),
    PlanCode.INVALID_FRAME: Result.TF_ERROR,  # the suite transforms nothing: poses must be in world
    PlanCode.INVALID_PLANNER: Result.INVALID_PLANNER,
    PlanCode.TIMEOUT: Result.TIMEOUT,
    PlanCode.NO_PATH: Result.NO_VALID_PATH,
}
#: the phrases of the planner's messages that tell the causes of an invalid start or goal apart
OCCUPIED_PHRASE, OUTSIDE_PHRASE = "overlaps", "outside the workspace"


@dataclass(frozen=True)
class ComputePathRequest:
    """A decoded goal: planar poses in ``world`` (``start`` None = current pose); ``planner`` None = the node's."""

    start: tuple[float, float, float] | None
    goal: tuple[float, float, float]
    planner: str | None


def nav2_error_code(code: PlanCode, message: str = "") -> int:
    """The Nav2 ``error_code`` of an outcome (``UNKNOWN`` for codes Nav2 lacks). An invalid start or goal is
    ``*_OCCUPIED`` when ``message`` says it overlaps an obstacle, ``*_OUTSIDE_MAP`` when it says it leaves the
    workspace, else ``UNKNOWN`` (a NaN)."""
    mapped = NAV2_ERROR_CODES.get(PlanCode(code), Result.UNKNOWN)
    if isinstance(mapped, tuple):
        occupied, outside = mapped
        return occupied if OCCUPIED_PHRASE in message else outside if OUTSIDE_PHRASE in message else Result.UNKNOWN
    return mapped


def parse_compute_path_goal(goal: ComputePathToPose.Goal, frame_id: str = WORLD_FRAME) -> ComputePathRequest:
    """Decode and check a goal; ``PlanningError`` (``invalid_frame``, ``invalid_start``, ``invalid_goal``, naming
    the field) when invalid."""
    poses = {}
    wanted = (("goal", PlanCode.INVALID_GOAL),) + ((("start", PlanCode.INVALID_START),) if goal.use_start else ())
    for which, code in wanted:
        try:
            poses[which] = planar_from_pose_stamped(getattr(goal, which), frame_id, field=which)
        except CodecError as exc:
            raise PlanningError(PlanCode.INVALID_FRAME if exc.field.endswith("header.frame_id") else code,
                                str(exc)) from None
    return ComputePathRequest(poses.get("start"), poses["goal"], goal.planner_id.strip() or None)


def compute_path_result(code: PlanCode, message: str, path: Path | None, planning_time_s: float) -> Result:
    """The action result of an outcome: ``path`` (an empty one in ``world`` when None), ``planning_time`` (s),
    ``error_code`` by :func:`nav2_error_code`, ``error_msg`` = ``"<code>: <message>"`` (empty on success)."""
    out = Result()
    if path is None:
        path = Path()
        path.header.frame_id = WORLD_FRAME
    out.path = path
    out.planning_time = s_to_duration(max(0.0, float(planning_time_s)))
    out.error_code = int(nav2_error_code(code, message))
    out.error_msg = "" if PlanCode(code) is PlanCode.OK else f"{PlanCode(code).value}: {message}"
    return out
