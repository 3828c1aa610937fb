"""Search-tree storage: one row per node in preallocated numpy arrays.

Node ``i`` holds the target's pose ``(x, y, theta)`` (world, scene body frame), the face and contact
offset of the step that reached it (``face``, ``s_start`` at the start of that step, ``s`` at its
end, m along the face from its midpoint), the parent index (-1 for the root), the input of that step
``(f_n, f_t, slide_rate)`` (m/s), the planning scene = every movable obstacle's pose ``(M, 3)``, and
the reachable-set data the nearest query reads (``reach``: per face and input sample the pose change
over one full-force step, ``reach_norm``: each of those changes' weighted squared length, ``face_ok``:
which faces the node may push on, ``ray_ok``: which samples are not known to be blocked).
"""

from __future__ import annotations

import numpy as np


class Tree:
    """A growing tree with fixed capacity ``capacity`` nodes."""

    def __init__(self, capacity: int, n_obstacles: int, n_faces: int, n_samples: int):
        self.capacity = int(capacity)
        self.n = 0
        self.pose = np.zeros((capacity, 3))
        self.face = np.zeros(capacity, dtype=np.int64)
        self.s_start = np.zeros(capacity)
        self.s = np.zeros(capacity)
        self.parent = np.full(capacity, -1, dtype=np.int64)
        self.inputs = np.zeros((capacity, 3))
        self.obstacles = np.zeros((capacity, n_obstacles, 3))
        self.touching = np.zeros(capacity, dtype=bool)
        self.face_ok = np.zeros((capacity, n_faces), dtype=bool)
        self.reach = np.zeros((capacity, n_faces, n_samples, 3))
        self.reach_norm = np.ones((capacity, n_faces, n_samples))
        self.ray_ok = np.zeros((capacity, n_faces, n_samples), dtype=bool)
        self.depth = np.zeros(capacity, dtype=np.int64)
        self._children: dict[tuple, int] = {}  # (parent, face, s_start, f_n, f_t, slide_rate) -> child

    def child_with(self, parent: int, face: int, s_start: float, inputs) -> int | None:
        """The child of ``parent`` reached by exactly this step (face, start offset, ``(f_n, f_t, slide_rate)``),
        or None. The model is deterministic: the same step from the same node gives the same node again."""
        return self._children.get(_step_key(parent, face, s_start, inputs))

    @property
    def full(self) -> bool:
        return self.n >= self.capacity

    def add(self, pose, face: int, s_start: float, s: float, parent: int, inputs, obstacles,
            touching: bool, face_ok, reach, ray_ok=True, reach_norm=1.0) -> int:
        """Append a node; returns its index."""
        if self.full:
            raise IndexError("tree is full")
        i = self.n
        self.pose[i] = pose
        self.face[i] = face
        self.s_start[i] = s_start
        self.s[i] = s
        self.parent[i] = parent
        self.inputs[i] = inputs
        self.obstacles[i] = obstacles
        self.touching[i] = touching
        self.face_ok[i] = face_ok
        self.reach[i] = reach
        self.reach_norm[i] = reach_norm
        self.ray_ok[i] = ray_ok
        self.depth[i] = 0 if parent < 0 else self.depth[parent] + 1
        if parent >= 0:
            self._children.setdefault(_step_key(parent, face, s_start, inputs), i)
        self.n += 1
        return i

    def path_to(self, i: int) -> list[int]:
        """Node indices from the root to node ``i``."""
        out = []
        while i >= 0:
            out.append(int(i))
            i = int(self.parent[i])
        return out[::-1]


def _step_key(parent, face, s_start, inputs) -> tuple:
    return (int(parent), int(face), float(s_start), *(float(v) for v in inputs))
