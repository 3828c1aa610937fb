"""What a plan's execution goes through and reports: its phases, its failures, what the node hands over each
tick (:class:`Measurement`) and what the executor answers (:class:`Command`). World frame, SI; no ROS."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class Phase(enum.StrEnum):
    """Where the execution of a plan is (see :mod:`~ca3p_controller.executor`)."""

    APPROACH = "approach"
    CONTACT = "contact"
    PUSH = "push"
    SWITCH = "switch"
    RETREAT = "retreat"
    DONE = "done"
    FAILED = "failed"


class Failure(enum.StrEnum):
    """Why an execution failed; every failure asks for a new plan (:attr:`Command.replan_needed`)."""

    TRACKING_ERROR = "tracking_error"  # error to the nominal above the threshold
    CONTACT_LOST = "contact_lost"  # rod away from the face for too long, or beyond its end
    OBSTACLE_DEVIATION = "obstacle_deviation"  # an obstacle far from where the plan predicted it
    NO_CONTACT = "no_contact"  # the slow approach travelled its limit without touching
    STALE_PERCEPTION = "stale_perception"  # no camera frame for too long
    BLOCKED = "blocked"  # free motion (or the slow approach) commanded but the rod does not move


@dataclass
class Measurement:
    """What the node hands over each tick: rod tip (x, y, z) m in world; new camera frames (each with
    ``stamp`` s and target ``pose``); latest measured obstacle poses by name (optional)."""

    rod: np.ndarray
    frames: list = field(default_factory=list)
    obstacles: dict = field(default_factory=dict)


@dataclass
class Command:
    """Rod velocity to send (``velocity`` (3,) m/s, world) and the executor's report for this tick."""

    t: float
    velocity: np.ndarray
    phase: Phase
    segment: int
    position_error: float = 0.0  #: m, to the nominal (push phase)
    angle_error: float = 0.0  #: rad
    contact_offset: float = 0.0
    gap: float = float("inf")
    mode: str = ""
    fallback: bool = False
    solve_time: float = 0.0  #: s, MPC tick (wall)
    solve_cpu_time: float = 0.0  #: s, MPC tick (CPU time of the thread)
    compute_time: float = 0.0  #: s, whole tick
    missed_deadline: bool = False
    replan_needed: bool = False
    failure: Failure | None = None
    message: str = ""

    @property
    def done(self) -> bool:
        return self.phase is Phase.DONE
