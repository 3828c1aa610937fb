"""Node status ⇄ ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics``; the planner status.

A status is a name (``"<package>: <what>"``), a level (OK/WARN/ERROR/STALE), a message and key
values. Values are written as text: ``bool`` → ``true``/``false``, ``int`` → decimal, ``float`` →
``repr`` (round-trips exactly, ``nan``/``inf`` allowed), enums → their value, ``None`` → empty,
lists/dicts → JSON. :func:`values_from_status` types them back by their text (so a string that
looks like a number comes back as a number).

The planner publishes one status named :data:`PLANNER_STATUS_NAME` per /plan request with the
keys :data:`PLANNER_KEYS` (see ``docs/contract.md``); ``code`` is a
:class:`~ca3p_msgs_py.errors.PlanCode` value; level OK for ``ok``, ERROR otherwise.

Example::

    from ca3p_msgs_py.codecs.diagnostics import diagnostic_array, planner_status, find_status, values_from_status
    pub.publish(diagnostic_array([make_status("ca3p_sim: physics", OK, "running", {"rtf": 14.2})], now_ns))
    pub.publish(planner_status(PlanCode.NO_PATH, "node cap reached", request_id=3, goal=(0.25, 0.45, 1.57),
                               stamp_ns=now_ns, stats={"planning_time_s": 4.1, "nodes": 20000}))
    st = find_status(msg, PLANNER_STATUS_NAME); values_from_status(st)["code"]  # "no_path"
"""

from __future__ import annotations

import enum
import json
import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ..errors import PlanCode
from .time import ns_to_time

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}

PLANNER_STATUS_NAME = "ca3p_planner: plan"
#: Keys of the planner status, in order. request_id counts /plan requests from 1; goal_* is the
#: request's goal (NaN when it had none); plan_id is the header.stamp (ns) of the plan's messages
#: (0 on failure); statistics are present on success.
PLANNER_KEYS = ("code", "request_id", "goal_x", "goal_y", "goal_theta", "plan_id", "planning_time_s", "nodes",
                "path_length_m", "face_switches", "obstacles_moved", "scene_source")


def value_to_text(v) -> str:
    """The text of one key value (see the module docstring)."""
    if isinstance(v, enum.Enum):
        v = v.value
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(int(v))
    if isinstance(v, float):
        return repr(float(v))
    if isinstance(v, str):
        return v
    if hasattr(v, "item") and not hasattr(v, "__len__"):  # numpy scalar
        return value_to_text(v.item())
    if hasattr(v, "tolist"):
        v = v.tolist()
    return json.dumps(v)


def text_to_value(s: str):
    """Type a key value's text back: bool, int, float, JSON list/dict, None for empty, else str."""
    if s == "":
        return None
    if s in ("true", "false"):
        return s == "true"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        f = float(s)
        if math.isfinite(f) or s.lower() in ("nan", "inf", "-inf"):
            return f
    except ValueError:
        pass
    if s[:1] in "[{":
        try:
            return json.loads(s)
        except json.JSONDecodeError:
            pass
    return s


def make_status(name: str, level: int, message: str, values: dict | None = None,
                hardware_id: str = "") -> DiagnosticStatus:
    """One ``DiagnosticStatus`` with ``values`` (a dict, order kept) as key values."""
    if level not in LEVEL_NAMES:
        raise ValueError(f"level must be one of {LEVEL_NAMES}, got {level!r}")
    st = DiagnosticStatus(name=name, message=message, hardware_id=hardware_id, level=bytes([int(level)]))
    st.values = [KeyValue(key=str(k), value=value_to_text(v)) for k, v in (values or {}).items()]
    return st


def status_level(st: DiagnosticStatus) -> int:
    """The level of a status as an int (``level`` is an octet, bytes in rclpy)."""
    lv = st.level
    return lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)


def values_from_status(st: DiagnosticStatus) -> dict:
    """The key values of a status, typed (see :func:`text_to_value`)."""
    return {kv.key: text_to_value(kv.value) for kv in st.values}


def diagnostic_array(statuses, stamp_ns: int, frame_id: str = "") -> DiagnosticArray:
    """A ``DiagnosticArray`` of the given statuses stamped ``stamp_ns``."""
    msg = DiagnosticArray(status=list(statuses))
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame_id
    return msg


def find_status(msg: DiagnosticArray, name: str) -> DiagnosticStatus | None:
    """The status of that name in an array (None when absent)."""
    return next((s for s in msg.status if s.name == name), None)


def planner_status(code: PlanCode, message: str, request_id: int, goal, stamp_ns: int, plan_id: int = 0,
                   stats: dict | None = None, scene_source: str = "") -> DiagnosticArray:
    """The planner's status of one /plan request (``goal`` = planar pose or None).

    ``stats`` adds keys after ``plan_id`` (``planning_time_s``, ``nodes``, ...); it cannot override
    ``code``, ``request_id``, the goal, ``plan_id`` or ``scene_source``.
    """
    code = PlanCode(code)
    gx, gy, gt = (math.nan,) * 3 if goal is None else (float(v) for v in goal)
    values = {"code": code, "request_id": int(request_id), "goal_x": gx, "goal_y": gy, "goal_theta": gt,
              "plan_id": int(plan_id)}
    values.update({k: v for k, v in (stats or {}).items() if k not in values and k != "scene_source"})
    values["scene_source"] = scene_source
    level = OK if code is PlanCode.OK else ERROR
    return diagnostic_array([make_status(PLANNER_STATUS_NAME, level, message, values)], stamp_ns)
