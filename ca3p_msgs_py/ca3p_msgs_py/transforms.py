"""3-D rotations for the frames the suite publishes (pure numpy).

Quaternions are ``(x, y, z, w)`` as in ``geometry_msgs/Quaternion``; matrices are 3x3 rotations or 4x4
homogeneous transforms ``T_parent_child`` (a point in the child frame times ``T`` is the point in the parent).
"""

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


def matrix_from_quaternion(q) -> np.ndarray:
    """3x3 rotation matrix of a quaternion ``(x, y, z, w)`` of any non-zero norm (normalised first)."""
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(np.asarray(q, float))
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
