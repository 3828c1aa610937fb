"""The parameters of ``planner_node`` (one table; defaults from :class:`~ca3p_planner.service.ServiceSettings`).

Every parameter but the scene file and the scene topic changes at run time: the next ``/plan`` request
uses it. :func:`settings_changes` turns parameter values into ``ServiceSettings`` fields.
"""

from __future__ import annotations

from ca3p_msgs_py.parameters import SCENE_FILE, Param, ParamTable, Value, scene_file_param

from ca3p_msgs_py import names

from .problem import PLANNERS
from .service import ServiceSettings

NODE_NAME = "ca3p_planner"
FRESH_SEED = -1  #: the ``seed`` parameter's value for ``ServiceSettings.seed = None`` (a fresh seed per request)

_S = ServiceSettings
TABLE = ParamTable(NODE_NAME, (
    scene_file_param("the planning scene (geometry, friction, goal; the poses until scene state arrives)"),
    Param("planner", _S.planner, "planner variant", choices=PLANNERS),
    Param("time_limit", _S.time_limit_s, "planning time limit, wall clock", "s", 0.1, 3600.0),
    Param("max_nodes", _S.max_nodes, "tree node cap per plan", "", 10, 1_000_000),
    Param("switch_penalty", _S.switch_penalty, "CA3P: a face switch must bring the nearest reachable point this much "
          "closer to the sample than staying (the paper: 0)", "m", 0.0, 1.0),
    Param("switch_in_contact", _S.switch_in_contact, "CA3P: the pusher may switch faces while the target touches an "
          "obstacle, where the rod fits (false: the authors' rule)"),
    Param("seed", FRESH_SEED, "random seed of the planner (request k uses seed + k - 1); -1 = a fresh seed per "
          "request", "", FRESH_SEED, 2**31 - 1),
    Param("position_tolerance", _S.position_tolerance, "default goal position tolerance (0 = the scene's); a "
          "request's tolerance > 0 overrides it", "m", 0.0, 1.0),
    Param("angle_tolerance", _S.angle_tolerance, "goal angle tolerance (0 = the scene's)", "rad", 0.0, 3.14),
    Param("use_file_poses", _S.use_file_poses, "until the first scene message, plan with the scene file's poses"),
    Param("target_stale_s", _S.target_stale_s, "the target's last measurement may be at most this old", "s",
          0.0, 3600.0),
    Param("obstacle_stale_s", _S.obstacle_stale_s, "an obstacle's last measurement may be at most this old", "s",
          0.0, 1e6),
    Param("start_workspace_tolerance", _S.start_workspace_tolerance, "a start footprint at most this far out of the "
          "workspace is planned in a workspace grown to hold it and the rod behind it (0 = refused)", "m", 0.0, 0.1),
    Param("start_overlap_tolerance", _S.start_overlap_tolerance, "a start footprint at most this far inside fixed "
          "obstacles is planned from the nearest pose clear of them, in contact (0 = refused)", "m", 0.0, 0.02),
    Param("scene_topic", names.SCENE_STATE, "scene-state MarkerArray topic", read_only=True),
))

#: parameter name -> ServiceSettings field, where they differ
_FIELDS = {"time_limit": "time_limit_s"}
_STARTUP_ONLY = (SCENE_FILE, "scene_topic")


def settings_changes(values: dict[str, Value]) -> dict[str, object]:
    """``ServiceSettings`` fields for parameter values (name -> value); start-up-only names are left out."""
    out: dict[str, object] = {}
    for name, value in values.items():
        if name in _STARTUP_ONLY:
            continue
        if name == "seed":
            value = None if int(value) == FRESH_SEED else int(value)
        out[_FIELDS.get(name, name)] = value
    return out


def settings_from(values: dict[str, Value]) -> ServiceSettings:
    """The service settings of a node's start-up parameter values."""
    return ServiceSettings(**settings_changes(values))
