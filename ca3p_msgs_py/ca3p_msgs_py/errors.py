"""Errors and failure codes shared by every package (the codes travel on /diagnostics)."""

from __future__ import annotations

import enum


class PlanCode(str, enum.Enum):  # noqa: UP042 - str() and format() kept as they are
    """Outcome of a planning request. The value is the ``code`` key of the planner status."""

    OK = "ok"
    INVALID_START = "invalid_start"  # start outside the workspace, NaN, or in a fixed obstacle
    INVALID_GOAL = "invalid_goal"  # goal outside the workspace, NaN, or in a fixed obstacle
    INVALID_FRAME = "invalid_frame"  # a pose not in the world frame
    INVALID_SCENE = "invalid_scene"  # the scene breaks the ca3p-scene/1 format
    NO_SCENE = "no_scene"  # no scene state received (and file poses not allowed)
    STALE_SCENE = "stale_scene"  # the target's (or an obstacle's) last measurement is too old
    BUSY = "busy"  # a plan is already running and the queue is full
    WORKER_DIED = "worker_died"  # the planner's worker process died (and the one restarted for the request too)
    TIMEOUT = "timeout"  # the time limit passed without a plan
    NO_PATH = "no_path"  # the node cap passed without a plan
    INVALID_PLANNER = "invalid_planner"  # a planner name (the action's planner_id) the node does not have
    CANCELLED = "cancelled"  # the caller cancelled the request (the action's cancel): the search was stopped


class SceneError(ValueError):
    """A scene file or scene value that breaks the ``ca3p-scene/1`` format.

    ``source`` names the file (or ``<dict>``), ``field`` the offending field as a dotted path
    such as ``obstacles[2].shape.vertices``, or ``<file>``, ``<name>``, ``<encoding>`` or ``<json>``
    when the file cannot be found, read, decoded as UTF-8 or parsed. Every CA3P tool exits 2 on it.
    """

    def __init__(self, source: str, field: str, message: str):
        self.source, self.field, self.reason = source, field, message
        super().__init__(f"{source}: {field}: {message}")


class PlanningError(Exception):
    """A planning request that cannot be served; ``code`` is a :class:`PlanCode`."""

    def __init__(self, code: PlanCode, message: str):
        self.code, self.message = PlanCode(code), message
        super().__init__(f"{self.code.value}: {message}")


class CodecError(ValueError):
    """A ROS message that breaks the CA3P contract (wrong frame, NaN, bad column labels, ...).

    ``field`` names the offending message field as a dotted path such as ``header.frame_id``,
    ``pose.orientation`` or ``points[3].positions``.
    """

    def __init__(self, field: str, message: str):
        self.field, self.reason = field, message
        super().__init__(f"{field}: {message}")
