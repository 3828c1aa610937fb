"""The parameters of ``sim_node``: its loop settings (:class:`SimLoopConfig`) and their table (no pybullet here).

The scene, the tabletop, the physics rate, the image size, the renderer and the seed build the world and
are read at start-up only; the rates, the pacing and the watchdog change at run time (the loop picks up
the new settings at its next step).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from ca3p_msgs_py.parameters import Param, ParamTable, Value, scene_file_param, tabletop_file_param

from .camera import RENDERERS

NODE_NAME = "ca3p_sim"
MAX_CLOCK_RATE = 100.0  #: Hz: /clock at most this often (more only loads every node with sim time)


@dataclass(frozen=True)
class SimLoopConfig:
    """The sim node's settings (rates Hz of sim time, times s of sim time unless marked wall)."""

    physics_rate: float = 240.0  #: physics steps per sim s (pybullet's default step; contacts stay stable)
    camera_rate: float = 15.0  #: images per sim s; 0: no camera (a rendered frame costs ~20-70 ms wall)
    camera_width: int = 640  #: px; K scales with it
    camera_height: int = 480  #: px
    renderer: str = "auto"  #: 'egl' (EGL plugin, Mesa software rendering), 'tiny' (CPU) or 'auto'
    real_time_factor: float = 1.0  #: sim s per wall s; 0: as fast as possible
    lockstep: bool = False  #: advance only as far as the pusher commands allow (deterministic tests)
    lockstep_period: float = 0.04  #: sim s each received command allows in lockstep (one 25 Hz control tick)
    lockstep_wait: float = 2.0  #: wall s without a command after which lockstep advances anyway; 0: never
    command_timeout: float = 0.2  #: sim s without a pusher command before the arm is stopped (5 missed ticks)
    clock_rate: float = 50.0  #: /clock per sim s: a tick every 20 ms (two per control tick), each ~1.5 ms CPU a node
    state_rate: float = 50.0  #: rod tip pose, joint states and ground truth per sim s (twice the control rate)
    markers_rate: float = 10.0  #: arm and rod markers per sim s (for the eye only)
    seed: int = 0  #: random seed of the simulation


_C = SimLoopConfig
TABLE = ParamTable(NODE_NAME, (
    scene_file_param("the bodies, their poses and masses, the UR5 base pose"),
    tabletop_file_param("the rig: UR5 base, rod, camera, markers"),
    Param("physics_rate", _C.physics_rate, "physics steps per second of sim time", "Hz", 60.0, 2000.0,
          read_only=True),
    Param("camera_rate", _C.camera_rate, "camera images per second of sim time; 0 = no camera", "Hz", 0.0, 100.0),
    Param("camera_width", _C.camera_width, "image width; K scales with it", "px", 16, 4096, read_only=True),
    Param("camera_height", _C.camera_height, "image height; K scales with it", "px", 16, 4096, read_only=True),
    Param("renderer", _C.renderer, "'egl' (EGL plugin, Mesa software rendering), 'tiny' (CPU) or 'auto' (egl where "
          "it loads)", choices=RENDERERS, read_only=True),
    Param("real_time_factor", _C.real_time_factor, "sim seconds per wall second; 0 = as fast as possible", "",
          0.0, 100.0),
    Param("lockstep", _C.lockstep, "advance only as far as the pusher commands allow (deterministic tests)"),
    Param("lockstep_period", _C.lockstep_period, "sim time each received command allows in lockstep", "s",
          0.001, 10.0),
    Param("lockstep_wait", _C.lockstep_wait, "wall seconds without a command after which lockstep advances anyway; "
          "0 = never", "s", 0.0, 3600.0),
    Param("command_timeout", _C.command_timeout, "sim seconds without a pusher command before the arm is stopped",
          "s", 0.001, 60.0),
    Param("clock_rate", _C.clock_rate, f"/clock messages per sim second (at most {MAX_CLOCK_RATE:g}); 0 = none",
          "Hz", 0.0, MAX_CLOCK_RATE),
    Param("state_rate", _C.state_rate, "rod tip pose, joint states and ground truth per sim second", "Hz",
          0.0, 1000.0),
    Param("markers_rate", _C.markers_rate, "arm and rod markers per sim second", "Hz", 0.0, 100.0),
    Param("seed", _C.seed, "random seed of the simulation", "", 0, 2**31 - 1, read_only=True),
))

_FIELDS = tuple(f.name for f in fields(SimLoopConfig))


def loop_config(values: dict[str, Value]) -> SimLoopConfig:
    """The loop settings of the node's parameter values (the scene and tabletop files are left out)."""
    return SimLoopConfig(**{k: v for k, v in values.items() if k in _FIELDS})
