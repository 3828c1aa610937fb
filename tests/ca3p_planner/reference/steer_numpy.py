"""The numpy flat-output transforms that :mod:`ca3p_planner.kernels.steer` replaced, kept as the tests' reference:
the methods ``flat_pose`` and ``pose_from_flat`` of :class:`ca3p_planner.steer.FlatSteer` as they were, plain
functions of a steer (``self``). Units and frames as in :mod:`ca3p_planner.steer`."""

from __future__ import annotations

import numpy as np
from ca3p_msgs_py.arrays import stack_last


def flat_pose(self, pose, face) -> np.ndarray:
    """Flat-output pose ``(x, y, heading)`` in world for face ``face`` (broadcasts over poses)."""
    c = self.body.centroid_pose(pose)
    th = c[..., 2]
    off = self.ahead[face][..., None] * self.normal[face]
    cs, sn = np.cos(th), np.sin(th)
    x = c[..., 0] + cs * off[..., 0] - sn * off[..., 1]
    y = c[..., 1] + sn * off[..., 0] + cs * off[..., 1]
    return stack_last(x, y, th + self.heading[face])


def pose_from_flat(self, flat, face) -> np.ndarray:
    """Target scene body-frame pose from a flat-output pose (inverse of :func:`flat_pose`)."""
    flat = np.asarray(flat, float)
    th = flat[..., 2] - self.heading[face]
    off = self.ahead[face][..., None] * self.normal[face]
    cs, sn = np.cos(th), np.sin(th)
    x = flat[..., 0] - (cs * off[..., 0] - sn * off[..., 1])
    y = flat[..., 1] - (sn * off[..., 0] + cs * off[..., 1])
    return self.body.body_pose(stack_last(x, y, th))
