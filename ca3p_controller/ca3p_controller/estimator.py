"""State estimation for execution: camera poses (late, at camera rate) fused with the model between frames.

The estimate is the target's scene body-frame pose in ``world`` plus the contact offset, which is
**measured from the rod tip**: the rod axis (known from the arm) projected onto the face, in the body frame
of the estimated pose (:func:`face_coordinates`). Between camera frames the pose is propagated with the
MPC's model (:mod:`ca3p_msgs_py.mechanics`): the rod's actual displacement, inverted into an input with
:meth:`PushedBody.input_for_pusher_velocity`, moves the body (only while the rod touches the face). A
camera frame stamped ``t_m`` (capture time, in the past by the latency) is blended into the estimate at
``t_m`` (re-propagated from history) and then propagated forward to now through the rod history.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.mechanics import ROD_RADIUS, PushedBody


def face_coordinates(body: PushedBody, centroid_pose, point_xy):
    """Where a world point lies relative to each face: ``(outside, along)`` arrays (n_faces,), m.

    ``outside`` = distance of the point outside the face's line (positive outside the body); ``along`` =
    offset of its projection from the face midpoint along the face tangent (the contact offset ``s``).
    ``centroid_pose`` is the centroid-frame pose in world.
    """
    x = np.asarray(centroid_pose, float)
    c, s = np.cos(x[2]), np.sin(x[2])
    d = np.asarray(point_xy, float)[:2] - x[:2]
    p = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    mid = np.array([f.midpoint for f in body.faces])
    tan = np.array([f.tangent for f in body.faces])
    nrm = np.array([f.normal_in for f in body.faces])
    q = p[None, :] - mid
    return -np.sum(q * nrm, 1), np.sum(q * tan, 1)


@dataclass
class Estimate:
    """Estimated state at ``t`` (s): ``pose`` scene body frame (m, m, rad); ``s`` and ``gap`` on ``face``.

    ``gap`` = distance from the rod disc to the face line (m; <= 0 touching); ``frame_age`` = now minus the
    last fused frame's stamp (s; inf before the first).
    """

    t: float
    pose: np.ndarray
    face: int | None
    s: float
    gap: float
    frame_age: float


class StateEstimator:
    """Fuses camera frames (``gain`` 0..1 per frame) with model propagation through the rod's history."""

    def __init__(self, body: PushedBody, gain: float = 0.3, contact_gap: float = 0.001, history: float = 1.0):
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"estimator gain must be in (0, 1], got {gain!r}")
        self.body, self.gain, self.contact_gap, self.history = body, float(gain), float(contact_gap), float(history)
        self._x_hist: list[tuple[float, np.ndarray]] = []  # (t, centroid pose)
        self._rod_hist: list[tuple[float, np.ndarray]] = []  # (t, rod xyz)
        self.face: int | None = None
        self.last_stamp = -np.inf
        self.height = np.inf  # rod z below which the rod touches the body

    def reset(self, t: float, pose, rod, object_height: float):
        """Start from a measured ``pose`` (scene body frame) at ``t``, rod tip at ``rod`` (x, y, z)."""
        pose = np.asarray(pose, float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"estimator: pose must be 3 finite numbers, got {pose!r}")
        self._x_hist = [(float(t), self.body.centroid_pose(pose))]
        self._rod_hist = [(float(t), np.asarray(rod, float).reshape(3).copy())]
        self.height = float(object_height)
        self.last_stamp = float(t)

    @property
    def started(self) -> bool:
        return bool(self._x_hist)

    @property
    def pose(self) -> np.ndarray:
        """The latest estimated target pose (scene body frame, world; m, m, rad): the model carries it while
        no camera frame arrives."""
        return self.body.body_pose(self._x_hist[-1][1])

    def set_face(self, face: int | None):
        """The face the executor pushes (None: the rod is not meant to touch the target)."""
        self.face = face

    def _propagate(self, x, t0: float, t1: float) -> np.ndarray:
        """Move centroid pose ``x`` from ``t0`` to ``t1`` through the rod history (model, contact only)."""
        x = np.array(x, float)
        if self.face is None or t1 <= t0:
            return x
        hist = self._rod_hist
        for (ta, ra), (tb, rb) in zip(hist, hist[1:]):
            lo, hi = max(ta, t0), min(tb, t1)
            if hi <= lo or tb <= ta:
                continue
            v = (rb - ra) / (tb - ta)
            r_lo = ra + v * (lo - ta)
            if r_lo[2] >= self.height:
                continue
            out, along = face_coordinates(self.body, x, r_lo)
            f = self.face
            if out[f] - ROD_RADIUS > self.contact_gap or abs(along[f]) > self.body.faces[f].half_length:
                continue
            c, s = np.cos(x[2]), np.sin(x[2])
            vb = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])
            fn, ft, _, mode = self.body.input_for_pusher_velocity(f, along[f], vb)
            if mode == "separate":
                continue
            xi = self.body.twist(f, along[f], fn, ft)
            h = hi - lo
            x = x + h * np.array([c * xi[0] - s * xi[1], s * xi[0] + c * xi[1], xi[2]])
        return x

    def update(self, t: float, rod, frames=()) -> Estimate:
        """Advance to ``t`` with the rod tip at ``rod`` (x, y, z) and fuse delivered camera ``frames``.

        Each frame has ``stamp`` (s) and ``pose`` (scene body frame); frames older than the last fused one
        or older than the kept history are ignored.
        """
        if not self.started:
            raise RuntimeError("StateEstimator.update before reset")
        rod = np.asarray(rod, float).reshape(3)
        if not np.all(np.isfinite(rod)):
            raise ValueError(f"estimator: rod position must be finite, got {rod}")
        t_prev, x_prev = self._x_hist[-1]
        self._rod_hist.append((float(t), rod.copy()))
        x_now = self._propagate(x_prev, t_prev, t)
        self._x_hist.append((float(t), x_now))
        for fr in sorted(frames, key=lambda f: f.stamp):
            stamp = float(fr.stamp)
            if stamp <= self.last_stamp or stamp < self._x_hist[0][0]:
                continue
            j = max(i for i, (ti, _) in enumerate(self._x_hist) if ti <= stamp)
            tj, xj = self._x_hist[j]
            x_pred = self._propagate(xj, tj, stamp)
            z = self.body.centroid_pose(np.asarray(fr.pose, float))
            innov = z - x_pred
            innov[2] = wrap_angle(innov[2])
            x_m = x_pred + self.gain * innov
            x_now = self._propagate(x_m, stamp, t)
            self._x_hist = self._x_hist[: j + 1] + [(stamp, x_m), (float(t), x_now)]
            self.last_stamp = stamp
        keep = t - self.history
        while len(self._x_hist) > 2 and self._x_hist[1][0] < keep:
            self._x_hist.pop(0)
        while len(self._rod_hist) > 2 and self._rod_hist[1][0] < keep:
            self._rod_hist.pop(0)
        return self.estimate(t, rod)

    def estimate(self, t: float, rod) -> Estimate:
        x = self._x_hist[-1][1]
        face = self.face
        s, gap = 0.0, np.inf
        if face is not None:
            out, along = face_coordinates(self.body, x, rod)
            s, gap = float(along[face]), float(out[face] - ROD_RADIUS)
        return Estimate(t=float(t), pose=self.body.body_pose(x), face=face, s=s, gap=gap,
                        frame_age=float(t - self.last_stamp))

    def mpc_state(self, est: Estimate) -> np.ndarray:
        """MPC state ``(X, Y, theta, s)``: centroid-frame pose and the measured contact offset."""
        x = self.body.centroid_pose(est.pose)
        return np.array([x[0], x[1], x[2], est.s])
