"""The parameters of ``controller_node`` (one table; defaults from
:class:`~ca3p_controller.executor.ExecutorConfig` and :class:`~ca3p_controller.supervisor.SupervisorConfig`).

The scene, the tabletop, the control rate and the topics are read at start-up only. The others change
at run time: the supervisor's limits at once, the execution settings from the next plan on.
"""

from __future__ import annotations

from dataclasses import replace

from ca3p_msgs_py.parameters import Param, ParamTable, Value, scene_file_param, tabletop_file_param

from ca3p_msgs_py import names

from .executor import ExecutorConfig
from .supervisor import SupervisorConfig

NODE_NAME = "ca3p_controller"

_E, _S = ExecutorConfig, SupervisorConfig
TABLE = ParamTable(NODE_NAME, (
    scene_file_param("geometry of the target and the obstacles, the workspace, the execution tolerance"),
    tabletop_file_param("the camera position (clear_view)"),
    Param("control_rate", 1.0 / _E.control_period, "MPC ticks, pusher commands and status, of the node's clock",
          "Hz", 1.0, 500.0, read_only=True),
    Param("push_speed", _E.push_speed, "rod speed of the re-timed nominal while pushing", "m/s", 0.001, 0.2),
    Param("arrival_distance", _E.arrival_distance, "rod travel before the plan's end over which the push slows "
          "down to arrival_speed (0 = no slowing down)", "m", 0.0, 0.2),
    Param("arrival_speed", _E.arrival_speed, "rod speed at the plan's end (the goal is judged on camera frames "
          "up to two periods old)", "m/s", 0.001, 0.2),
    Param("free_speed", _E.free_speed, "rod speed in free motion (approach, face switch, retreat)", "m/s",
          0.001, 0.5),
    Param("max_position_error", _E.max_position_error, "tracking error to the nominal that asks for a new plan",
          "m", 0.001, 1.0),
    Param("max_angle_error", _E.max_angle_error, "tracking error to the nominal that asks for a new plan", "rad",
          0.01, 3.14),
    Param("max_obstacle_deviation", _E.max_obstacle_deviation, "obstacle distance from its planned pose that asks "
          "for a new plan", "m", 0.001, 1.0),
    Param("max_lag", _E.max_lag, "tracking errors are measured to the nearest nominal point at most this far behind "
          "the nominal's clock (0 = to the clock's)", "s", 0.0, 60.0),
    Param("goal_stop_fraction", _S.goal_stop_fraction, "a fresh target pose within this fraction of the execution "
          "tolerance ends the plan early (0 = never)", "", 0.0, 1.0),
    Param("near_goal_radius", _S.near_goal_radius, "a plan that ends this close to the goal, outside the execution "
          "tolerance, is followed by a correcting plan rather than a replan", "m", 0.0, 1.0),
    Param("max_corrections", _S.max_corrections, "correcting plans per run before it ends goal_not_reached (each "
          "must bring the target closer)", "", 0, 20),
    Param("correction_tolerance", _S.correction_tolerance, "goal tolerance of a correcting plan's request, as a "
          "fraction of the execution tolerance's position", "", 0.05, 1.0),
    Param("correction_horizon", _S.correction_horizon, "longest target path of a correcting plan; a longer one is "
          "refused and asked for again (it counts as a correction)", "m", 0.005, 1.0),
    Param("max_replans", _S.max_replans, "replans per run (after execution failures) before the run fails", "",
          0, 100),
    Param("max_plan_failures", _S.max_plan_failures, "failed /plan answers per run before the run fails", "",
          1, 100),
    Param("plan_timeout", _S.plan_timeout_s, "a /plan request unanswered this long counts as failed", "s",
          1.0, 3600.0),
    Param("stale_time", _E.stale_time, "target measurement age that stops the pusher while it touches the target "
          "(the model carries the estimate until then)", "s", 0.05, 10.0),
    Param("clear_view", _S.clear_view, "before each /plan request, move the rod out of the camera's view of the "
          "target and wait for a fresh pose"),
    Param("view_distance", _S.view_distance, "distance of the rod's parking spot from the target while it clears "
          "the view", "m", 0.02, 1.0),
    Param("view_wait", _S.view_wait_s, "wait for a fresh target pose after clearing the view before asking /plan "
          "anyway", "s", 0.0, 60.0),
    Param("scene_topic", names.SCENE_STATE, "scene-state MarkerArray topic (perception's; the sim's ground truth: "
          "sim/scene/ground_truth)", read_only=True),
    Param("rod_topic", names.ROD_TIP_POSE, "rod tip PoseStamped topic (world)", read_only=True),
))


def executor_config(values: dict[str, Value], base: ExecutorConfig | None = None) -> ExecutorConfig:
    """``base`` (else the defaults) with the execution settings of the node's parameter values."""
    return replace(base or ExecutorConfig(), push_speed=float(values["push_speed"]),
                   free_speed=float(values["free_speed"]), control_period=1.0 / float(values["control_rate"]),
                   max_position_error=float(values["max_position_error"]),
                   max_angle_error=float(values["max_angle_error"]),
                   max_obstacle_deviation=float(values["max_obstacle_deviation"]),
                   stale_time=float(values["stale_time"]), max_lag=float(values["max_lag"]),
                   arrival_distance=float(values["arrival_distance"]), arrival_speed=float(values["arrival_speed"]))


def supervisor_config(values: dict[str, Value], base: SupervisorConfig) -> SupervisorConfig:
    """``base`` (its scene- and camera-derived fields kept) with the node's parameter values."""
    return replace(base, max_replans=int(values["max_replans"]), max_plan_failures=int(values["max_plan_failures"]),
                   plan_timeout_s=float(values["plan_timeout"]), stale_time_s=float(values["stale_time"]),
                   clear_view=bool(values["clear_view"]), view_distance=float(values["view_distance"]),
                   view_wait_s=float(values["view_wait"]), goal_stop_fraction=float(values["goal_stop_fraction"]),
                   near_goal_radius=float(values["near_goal_radius"]), max_corrections=int(values["max_corrections"]),
                   correction_tolerance=float(values["correction_tolerance"]),
                   correction_horizon=float(values["correction_horizon"]),
                   executor=executor_config(values, base.executor))
