"""Test support: a synthetic plan; CDR round trips; and, from :mod:`ca3p_msgs_py.process_group`, a group of
node processes that all end together.

Pure (no rclpy at import; :func:`cdr_round_trip` imports ``rclpy.serialization`` when called).
"""

from __future__ import annotations

import math

from .plan import Plan, PlanStep
from .process_group import ProcessGroup, spin_until, wait_until
from .scene import Scene

__all__ = ["ProcessGroup", "cdr_round_trip", "spin_until", "synthetic_plan", "wait_until"]


def cdr_round_trip(msg):
    """The message after real CDR serialization and back (what crosses DDS)."""
    from rclpy.serialization import deserialize_message, serialize_message

    data = serialize_message(msg)
    if not isinstance(data, bytes) or not data:
        raise AssertionError(f"serialize_message gave {type(data).__name__} of length {len(data)}")
    return deserialize_message(data, type(msg))


def synthetic_plan(scene: Scene, n: int = 12, plan_id: int = 1_765_000_123_456_789_012) -> Plan:
    """A plan-shaped value for codec and plumbing tests (not physics): the target moves along +y
    turning slowly and switches from face 0 to face 3 halfway; every movable obstacle drifts; every
    control field holds a distinct value."""
    x0, y0, th0 = scene.target.pose
    steps = []
    for k in range(n):
        face = 0 if k < n // 2 else 3
        pose = (x0 + 0.001 * k, y0 + 0.01 * k, th0 + 0.02 * k)
        obstacles = {b.name: (b.pose[0] + 0.002 * k, b.pose[1] - 0.001 * k, b.pose[2] + 0.01 * k)
                     for b in scene.movable_obstacles}
        steps.append(PlanStep(t=0.05 * k, pose=pose, face=face, contact_offset=0.003 * math.sin(k),
                              rod=(pose[0] - 0.04, pose[1] - 0.0675), f_n=0.02 + 0.001 * k, f_t=-0.004 + 0.0005 * k,
                              slide_rate=0.0001 * k, obstacles=obstacles, face_switch=k == n // 2))
    return Plan(scene=scene.name, planner="ca3p", steps=steps, step_time=0.05, plan_id=plan_id)
