"""Small 3-D helpers for the node's messages (pure numpy): quaternions and the arm's drawing segments."""

from __future__ import annotations

import numpy as np


def quaternion_from_matrix(r: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a 3x3 rotation matrix (Shepperd's method)."""
    r = np.asarray(r, float)
    tr = float(np.trace(r))
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (r[j, i] + r[i, j]) / s
        v[k] = (r[k, i] + r[i, k]) / s
        q = (v[0], v[1], v[2], (r[k, j] - r[j, k]) / s)
    q = np.array(q, float)
    q /= np.linalg.norm(q)
    return tuple(float(c) for c in q)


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
