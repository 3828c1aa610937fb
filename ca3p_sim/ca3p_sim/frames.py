"""Small 3-D helpers for the node's messages (pure numpy): quaternions and the arm's drawing segments."""

from __future__ import annotations

import numpy as np
from ca3p_msgs_py.transforms import quaternion_from_matrix

__all__ = ["arm_segments", "quaternion_from_matrix"]


def arm_segments(frames_world: np.ndarray, rod_length: float) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """Segments ``(start, end, part)`` that draw the UR5 and the rod in ``world`` (m).

    ``frames_world``: the DH frames 0..6 in world (7, 4, 4). Each DH step is drawn as its ``d``
    part (along the previous z) and its ``a`` part; ``part`` is ``"arm"`` or ``"rod"``.
    """
    out = []
    for i in range(6):
        a, b = frames_world[i], frames_world[i + 1]
        corner = a[:3, 3] + a[:3, 2] * float(np.dot(b[:3, 3] - a[:3, 3], a[:3, 2]))
        for p, q in ((a[:3, 3], corner), (corner, b[:3, 3])):
            if np.linalg.norm(q - p) > 1e-6:
                out.append((p.copy(), q.copy(), "arm"))
    f = frames_world[6]
    out.append((f[:3, 3].copy(), f[:3, 3] + rod_length * f[:3, 2], "rod"))
    return out
