"""The run supervisor's state and configuration: its run states, camera frames, settings and tick output.

Apart from the state machine (:mod:`ca3p_controller.supervisor`), as :mod:`ca3p_controller.execution_types` is
from the executor. Times are sim seconds; velocities m/s and positions m in ``world``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from .execution_types import Command
from .executor import ExecutorConfig


class RunState(enum.StrEnum):
    IDLE = "idle"
    CLEARING = "clearing"  # moving the rod out of the camera's view of the target, waiting for a fresh pose
    PLANNING = "planning"  # a /plan request is out
    WAITING_PLAN = "waiting_plan"  # the response came; waiting for the matching control sequence
    EXECUTING = "executing"
    VERIFYING = "verifying"  # the plan has ended: the rod stopped out of the camera's view, a fresh pose judged
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    STOPPED = "stopped"


@dataclass(frozen=True)
class Frame:
    """A camera measurement of the target: ``stamp`` s (image time), ``pose`` (x, y, theta) in world."""

    stamp: float
    pose: tuple[float, float, float]


@dataclass
class SupervisorConfig:
    #: replans after execution failures before the run fails (a cluttered scene may need several: a push that
    #: loses contact or an obstacle that slides off its prediction each costs one)
    max_replans: int = 12
    #: failed /plan answers (per run) before the run fails (a timeout or a stale scene may pass)
    max_plan_failures: int = 5
    plan_wait_s: float = 10.0  #: s (sim) to wait for the control sequence of an answered request
    plan_timeout_s: float = 120.0  #: s (sim) to wait for a /plan answer before counting a failed request
    retry_delay_s: float = 1.0  #: s (sim) between a failed /plan request and the next one
    stale_time_s: float = 3.0  #: s without a target measurement that stops the pusher while it touches the target
    rod_stale_time_s: float = 0.5  #: s without a rod pose that stops the pusher (always)
    #: clear the camera's view of the target and wait for a fresh target pose before each /plan request (the
    #: rod hides the target's marker while it pushes: a plan from a stale pose starts off the target)
    clear_view: bool = True
    camera_position: tuple[float, float, float] | None = None  #: m, world; None: no occlusion check
    marker_height: float = 0.05  #: m, height of the target's marker (its top face) above the table
    #: ((x_lo, x_hi), (y_lo, y_hi)) m the rod's parking spot stays inside; None: anywhere
    workspace: tuple | None = None
    view_distance: float = 0.1  #: m from the target's centre to the rod's parking spot
    view_wait_s: float = 3.0  #: s (sim) waited for a fresh target pose at the spot before asking anyway
    clear_timeout_s: float = 10.0  #: s (sim) the clearing motion may take before asking anyway
    #: (position m, angle rad) the target must end within, else the executed plan counts as failed
    #: and a new one is asked for; None: the plan's end is success
    goal_tolerance: tuple[float, float] | None = None
    #: while pushing, a fresh target measurement (at most ``goal_stop_age_s`` old) within this fraction of
    #: ``goal_tolerance`` ends the plan early: the rod retreats and the goal is judged (the rest of the plan
    #: could only carry the target out again); 0: never
    goal_stop_fraction: float = 0.7
    goal_stop_age_s: float = 0.2
    #: m; a plan that ends this close to the goal but outside ``goal_tolerance`` has left an error its last push
    #: could not remove (a lateral one): a short correcting plan, not a full replan, follows (farther: a replan)
    near_goal_radius: float = 0.03
    #: correcting plans per run; then, or when one brings the target no closer, the run ends ``goal_not_reached``
    max_corrections: int = 3
    #: a correcting plan's goal tolerance (the /plan request's), as a fraction of ``goal_tolerance``'s position:
    #: the rest of the execution tolerance is left for the short push's tracking and perception error
    correction_tolerance: float = 0.3
    #: m; a correcting plan whose target path is longer is refused and asked for again, counting as a correction
    #: (a correction moves the target about ``near_goal_radius``, not around the table)
    correction_horizon: float = 0.06
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)


@dataclass
class Tick:
    """What the node does after a tick: send ``velocity``; call /plan if ``request_plan``.

    ``request_id`` numbers that request; hand it back with its answer (:meth:`RunSupervisor.on_plan_answer`);
    ``tolerance`` goes into the request (a correcting plan's tight one).
    """

    velocity: np.ndarray
    request_plan: bool = False
    command: Command | None = None
    request_id: int = 0
    tolerance: float = 0.0  #: m, the request's goal position tolerance (0: the planner's own)
