"""Helpers of the ca3p_sim tests: scenes with only some bodies, rotations."""

from __future__ import annotations

import dataclasses

import numpy as np
from ca3p_msgs_py.scene_io import load_scene


def scene_with(name: str = "paper_scene0", keep=(), **target_changes):
    """A shipped scene with only the obstacles named in ``keep`` (and target fields changed)."""
    s = load_scene(name)
    target = dataclasses.replace(s.target, **target_changes)
    return dataclasses.replace(s, target=target, obstacles=tuple(b for b in s.obstacles if b.name in keep))


def rot(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
