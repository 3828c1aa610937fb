"""Steering by differential flatness: sticking pushes at a face midpoint that follow a Dubins path.

With the pusher sticking at the midpoint of face ``i`` (contact point ``p = -r n_i`` from the centroid,
``r`` the centroid-to-face distance, ``n_i`` the inward normal) the slider is differentially flat
(Zhou & Mason, "Pushing revisited"): the body point ``c^2 / r`` ahead of the centroid along ``n_i``
moves along ``n_i`` at speed ``f_n`` and turns with curvature ``r (f_t / f_n) / c^2``, so with
``|f_t| <= mu' f_n`` it follows Dubins paths of minimum turning radius ``rho = c^2 / (mu' r)``.
``mu' = STICK_MARGIN * mu`` keeps the force strictly inside the friction cone.

Used by the RRTc baseline (every edge) and by CA3P's goal-directed extension. Poses ``(x, y, theta)``
are the target's scene body-frame poses in ``world``.
"""

from __future__ import annotations

import math

import numpy as np
from ca3p_msgs_py.arrays import flat_batch
from ca3p_msgs_py.mechanics import F_MAX, STEP_TIME, PushedBody

from . import dubins
from .kernels import steer as kernels
from .reachable import Push

#: Fraction of the friction cone used by the steering's turns.
STICK_MARGIN = 0.95


class FlatSteer:
    """Dubins steering of ``body`` on each of its faces (contact at the face midpoint)."""

    def __init__(self, body: PushedBody, tau: float = STEP_TIME):
        self.body = body
        self.tau = float(tau)
        c2 = body.c**2
        mu = STICK_MARGIN * body.mu
        self.mu_steer = mu
        n_faces = body.n_faces
        self.r = np.array([max(1e-6, -float(np.dot(body.faces[i].midpoint, body.faces[i].normal_in)))
                           for i in range(n_faces)])
        self.ahead = c2 / self.r
        self.rho = c2 / (mu * self.r)
        self.normal = np.array([body.faces[i].normal_in for i in range(n_faces)])
        self.heading = np.arctan2(self.normal[:, 1], self.normal[:, 0])
        self._kernel_args = (*(float(v) for v in body.centroid), self.ahead, np.ascontiguousarray(self.normal),
                             self.heading)  # the flat-output kernels' body and faces
        self.left_sign = np.array([math.copysign(1.0, float(body.twist(i, 0.0, 0.0, 1.0)[2])) for i in range(n_faces)])

    def flat_pose(self, pose, face) -> np.ndarray:
        """Flat-output pose ``(x, y, heading)`` in world for face ``face`` (broadcasts over poses and faces; one
        kernel call, :func:`ca3p_planner.kernels.steer.flat_poses`)."""
        shape = np.broadcast_shapes(np.shape(pose)[:-1], np.shape(face))
        out = kernels.flat_poses(flat_batch(pose, shape, 3), flat_batch(face, shape, dtype=np.int64),
                                 *self._kernel_args)
        return out.reshape(shape + (3,))

    def pose_from_flat(self, flat, face) -> np.ndarray:
        """Target scene body-frame pose from a flat-output pose (inverse of :meth:`flat_pose`)."""
        shape = np.broadcast_shapes(np.shape(flat)[:-1], np.shape(face))
        out = kernels.poses_from_flat(flat_batch(flat, shape, 3), flat_batch(face, shape, dtype=np.int64),
                                      *self._kernel_args)
        return out.reshape(shape + (3,))

    def sample_poses(self, poses, faces, goal, ds: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
        """Target poses every ``ds`` (m of flat-output arc) along the Dubins paths to ``goal`` from each of
        ``poses (C, 3)`` pushing on ``faces (C,)``, in one batch: the poses of every path one after the other
        ``(N, 3)``, and the index of each pose's path ``(N,)``."""
        faces = np.asarray(faces, int)
        q0 = self.flat_pose(np.asarray(poses, float), faces)
        q1 = self.flat_pose(np.asarray(goal, float), faces)
        words, lengths = dubins.shortest_paths(q0, q1, self.rho[faces])
        flat, owner = dubins.sample_paths(q0, words, lengths, self.rho[faces], ds)
        return self.pose_from_flat(flat, faces[owner]), owner

    def length(self, poses, face, goal) -> np.ndarray:
        """Dubins length (m) of the flat output from each pose to ``goal`` pushing on ``face``."""
        face = np.asarray(face)
        return dubins.shortest_length(self.flat_pose(poses, face), self.flat_pose(np.asarray(goal, float), face),
                                      self.rho[face])

    def plan_pushes(self, pose, face: int, goal, step_max: float | None = None) -> tuple[list[Push], float]:
        """Pushes that follow the shortest Dubins path of the flat output from ``pose`` to ``goal``.

        Each segment is cut into equal steps of at most ``step_max`` of arc length (default
        ``F_MAX tau``), so no step straddles two segments. Returns the pushes and the path length (m).
        """
        step_max = F_MAX * self.tau if step_max is None else step_max
        q0 = self.flat_pose(np.asarray(pose, float), face)
        q1 = self.flat_pose(np.asarray(goal, float), face)
        word, lengths = dubins.shortest_path(q0, q1, float(self.rho[face]))
        pushes = []
        for kind, seg in zip(word, lengths):
            if seg < 1e-9:
                continue
            n = int(math.ceil(seg / step_max - 1e-9))
            f_n = seg / n / self.tau
            ratio = 0.0 if kind == "S" else (self.left_sign[face] if kind == "L" else -self.left_sign[face])
            pushes += [Push(face, 0.0, f_n, float(ratio * self.mu_steer * f_n), 0.0)] * n
        return pushes, float(np.sum(lengths))
