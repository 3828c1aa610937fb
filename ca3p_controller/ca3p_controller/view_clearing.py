"""Clearing the camera's view of the target: before each /plan request and before the goal is judged at a plan's
end, the run supervisor lifts the rod off the bodies and, if it hides the target's marker from the camera, moves
it level to a spot from which it hides nothing (:func:`~ca3p_controller.rod_motion.view_clearing_waypoints`),
then waits for a target measurement taken after the rod stopped there (at most ``view_wait_s``; if none comes,
once, the rod parks ``view_distance`` behind the target as the camera sees it and waits again). Pure; sim
seconds, m in ``world``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from .rod_motion import away_from_camera, follow_waypoints, view_clearing_waypoints
from .supervisor_types import SupervisorConfig


class Clearing(enum.StrEnum):
    """Where a view clearing is after a tick (:meth:`ViewClearing.tick`)."""

    MOVING = "moving"  # the rod is on its way (send the velocity)
    WAITING = "waiting"  # the rod is there; no target measurement taken since
    FRESH = "fresh"  # a target measurement taken after the rod stopped has come
    NO_FRESH = "no_fresh"  # none came within ``view_wait_s`` (after parking once)


@dataclass
class ViewClearing:
    """One view clearing at a time: :meth:`begin`, then :meth:`tick` until FRESH or NO_FRESH."""

    object_height: float  #: m, the tallest body's height (the rod moves ``clearance`` above it)
    waypoints: list | None = None  #: None: not computed yet
    started: float | None = None  #: sim s the clearing began
    done: float | None = None  #: sim s the rod got to its spot (and stopped)
    parked: bool = False  #: the rod went to the spot behind the target after no fresh pose came

    def begin(self) -> None:
        self.waypoints, self.started, self.done, self.parked = None, None, None, False

    def tick(self, cfg: SupervisorConfig, t: float, rod: np.ndarray, guess, newest_stamp: float | None,
             message: str, move: bool = True, paused: bool = False) -> tuple[Clearing, np.ndarray | None, str]:
        """(where it is, the rod velocity (3,) m/s to send while MOVING, the status ``message`` updated).

        ``cfg``: the supervisor's settings (they may change between ticks); ``guess``: where the target is thought
        to be (x, y, theta; None: unknown); ``newest_stamp``: the newest target measurement's capture time (None:
        none); ``move`` False: the rod stays (only the wait).
        """
        msg = message
        if self.waypoints is None:
            self.started = float(t)
            self.waypoints = [] if not move else view_clearing_waypoints(
                rod, None if guess is None else (guess[0], guess[1], cfg.marker_height), cfg.camera_position,
                self.object_height + cfg.executor.clearance, cfg.executor.free_speed, cfg.workspace,
                cfg.view_distance)
            what = ("lifting the rod off the bodies and out of the camera's view of the target" if self.waypoints
                    else "waiting for a fresh target pose")
            msg = f"{message}; {what}" if message else what
        if paused:
            return Clearing.WAITING, None, msg
        if t - self.started > cfg.clear_timeout_s:
            self.waypoints = []
        v = follow_waypoints(self.waypoints, rod, cfg.executor.waypoint_tol, cfg.executor.control_period)
        if v is not None:
            return Clearing.MOVING, v, msg
        if self.done is None:
            self.done, msg = float(t), "waiting for a fresh target pose"
        if newest_stamp is not None and newest_stamp >= self.done:
            return Clearing.FRESH, None, msg
        if t - self.done <= cfg.view_wait_s:
            return Clearing.WAITING, None, msg
        if not self.parked and move and self._park(cfg, rod, guess):
            return Clearing.WAITING, None, (f"no fresh target pose within {cfg.view_wait_s} s: moving the rod "
                                            "behind the target")
        return Clearing.NO_FRESH, None, msg

    def _park(self, cfg: SupervisorConfig, rod: np.ndarray, guess) -> bool:
        """No fresh pose came at the clearing spot (the guess of the target was off): move the rod, at its
        height, ``view_distance`` behind the guessed target as the camera sees it, where it cannot be between
        the camera and the marker; then wait ``view_wait_s`` again. False when there is nothing to do."""
        self.parked = True
        if guess is None or cfg.camera_position is None:
            return False
        spot = np.asarray(guess[:2], float) + cfg.view_distance * away_from_camera(guess, cfg.camera_position)
        if cfg.workspace is not None:
            (xl, xh), (yl, yh) = cfg.workspace
            spot = np.clip(spot, [xl, yl], [xh, yh])
        self.waypoints = [(np.array([spot[0], spot[1], rod[2]]), cfg.executor.free_speed)]
        self.done = None
        return True
