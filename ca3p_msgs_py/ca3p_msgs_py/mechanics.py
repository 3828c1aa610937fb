"""Quasi-static pusher-slider mechanics: the one model of the suite (docs/step_model.md).

A body's dynamics are about its footprint's area centroid. Its ellipsoidal limit surface maps a
body-frame wrench ``w = (F_x, F_y, tau)`` (normalised units, m/s) to the body twist
``xi = (v_x, v_y, omega) = A w`` with ``A = scale * diag(1, 1, 1/c^2)``, ``scale = m_target / m_body``.
World velocity of the centroid frame = ``R(theta) xi``.

Frames and names used throughout:

* **scene body frame**: the body frame of the scene file (``Body.pose``); **centroid frame**: the same
  axes shifted to the area centroid. ``PushedBody.vertices``, contact points, Jacobians and twists are
  in the centroid frame; poses given to :meth:`PushedBody.rollout` are scene body-frame poses.
* **face i** runs from vertex ``i`` to ``i + 1`` (boxes: 0 = +x, 1 = +y, 2 = -x, 3 = -y); its tangent
  ``t`` is the counter-clockwise edge direction, its inward normal ``n = rot(+90 deg) t``. The contact
  offset ``s`` (m) is measured from the face midpoint along ``t``.
* **face frame** (docs/paper_notes.md#pushing-mechanics): x axis = ``n``, y axis = ``rot(+90 deg) n = -t``. For the back
  face (2, body -x) of a box it is the body frame. Motion-cone slopes ``v_t / v_n`` and the ``Q, b``
  formula use this frame, so the face-frame tangential component is *minus* the component along ``t``.
* Input ``u = (f_n, f_t, slide_rate)``: ``f_n`` along ``n``, ``f_t`` along ``t`` (both m/s, normalised),
  ``slide_rate`` = ds/dt (m/s). Sliding requires ``f_t = mu f_n sign(slide_rate)``.

This module is the suite's one pusher-slider model, below planner and controller (both import it, neither
imports the other); its forward simulation and rod position run as compiled kernels
(:mod:`ca3p_msgs_py.mechanics_kernels`).

Every array-capable function broadcasts over arrays of ``s``, ``f_n``, ``f_t``, ``slide_rate`` (and of
``face`` given as an integer array) with numpy rules; vector results carry a trailing axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import geometry
from . import mechanics_kernels as kernels
from .arrays import flat_batch, kernel_array, stack_last
from .scene import Body
from .tabletop import active_rod_radius

#: Rod (pusher disc) radius (m): half the rod diameter of the active ``tabletop.yaml``, read once at import
#: (:func:`ca3p_msgs_py.tabletop.active_tabletop_path`; docs/contract.md "Tabletop").
ROD_RADIUS = active_rod_radius()
#: Contact kept this far from a face's corners (m): ``|s| <= half_length - CORNER_MARGIN``.
CORNER_MARGIN = 0.005
#: Largest normal force (normalised, m/s).
F_MAX = 0.3
#: Largest contact slide rate |ds/dt| (m/s).
SLIDE_RATE_MAX = 0.15
#: Duration of one plan step (s).
STEP_TIME = 0.05
#: Explicit Euler sub-steps per plan step.
SUBSTEPS = 5

#: Relative tolerance on the friction cone when classifying sticking inputs.
_CONE_TOL = 1e-9


def _cross(a, b):
    """z component of the planar cross product ``a x b`` over the last axis."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _rot90(v):
    """Rotate vectors ``(..., 2)`` by +90 degrees."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def limit_surface_scale(body_mass: float, target_mass: float) -> float:
    """Limit-surface scale ``m_target / m_body`` of a body (dimensionless); 1 for the target."""
    if not (body_mass > 0.0 and target_mass > 0.0) or not np.isfinite(body_mass * target_mass):
        raise ValueError(f"masses must be positive and finite, got body {body_mass!r}, target {target_mass!r}")
    return float(target_mass) / float(body_mass)


def sticking_twist_from_velocity(c, px, py, vn, vt):
    """Sticking body twist ``(v_x, v_y, omega)`` for a pusher velocity (docs/paper_notes.md#pushing-mechanics).

    ``c`` limit-surface length (m), ``(px, py)`` contact point in the face frame (m), ``(vn, vt)`` the
    pusher velocity along the face frame's x (inward normal) and y axes (m/s). Returns
    ``[Q; b] (vn, vt)`` with ``Q = [[c^2+px^2, px py], [px py, c^2+py^2]] / D``, ``b = [-py, px] / D``,
    ``D = c^2+px^2+py^2``: the twist in the face frame (m/s, m/s, rad/s). Independent of the body's
    mass scale. Broadcasts; returns ``(..., 3)``.
    """
    c2 = np.asarray(c, float) ** 2
    px, py, vn, vt = (np.asarray(a, float) for a in (px, py, vn, vt))
    d = c2 + px * px + py * py
    vx = ((c2 + px * px) * vn + px * py * vt) / d
    vy = (px * py * vn + (c2 + py * py) * vt) / d
    om = (-py * vn + px * vt) / d
    return np.stack(np.broadcast_arrays(vx, vy, om), axis=-1)


@dataclass(frozen=True, eq=False)
class Face:
    """One contact face, in the centroid frame (m): midpoint, unit tangent, unit inward normal."""

    index: int
    midpoint: np.ndarray
    tangent: np.ndarray
    normal_in: np.ndarray
    half_length: float

    @property
    def offset_limit(self) -> float:
        """Largest allowed ``|s|`` (m): half length less the corner margin."""
        return self.half_length - CORNER_MARGIN


@dataclass(frozen=True, eq=False)
class PushedBody:
    """A body's footprint and limit surface, ready for pushing computations.

    ``vertices`` (N, 2): counter-clockwise footprint in the centroid frame (m); ``centroid`` (2,): the
    area centroid in the scene body frame (m); ``c`` limit-surface length (m); ``scale`` =
    ``m_target / m_body``; ``mu`` pusher-slider friction coefficient.
    """

    vertices: np.ndarray
    centroid: np.ndarray
    c: float
    scale: float
    mu: float
    faces: tuple[Face, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        v = np.asarray(self.vertices, float)
        if v.ndim != 2 or v.shape[1] != 2 or not geometry.is_convex_ccw(v):
            raise ValueError("PushedBody.vertices must be a convex counter-clockwise (N, 2) polygon")
        for name in ("c", "scale", "mu"):
            val = getattr(self, name)
            if not np.isfinite(val) or val < 0 or (name != "mu" and val == 0):
                raise ValueError(f"PushedBody.{name} must be finite and positive, got {val!r}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "centroid", np.asarray(self.centroid, float).reshape(2))
        object.__setattr__(self, "_cxy", (float(self.centroid[0]), float(self.centroid[1])))
        w = np.roll(v, -1, axis=0)
        e = w - v
        length = np.linalg.norm(e, axis=1)
        tan = e / length[:, None]
        nrm = _rot90(tan)
        mid = 0.5 * (v + w)
        object.__setattr__(self, "_mid", mid)
        object.__setattr__(self, "_tan", tan)
        object.__setattr__(self, "_nrm", nrm)
        object.__setattr__(self, "_half", 0.5 * length)
        faces = tuple(Face(i, mid[i], tan[i], nrm[i], float(0.5 * length[i])) for i in range(len(v)))
        # the body as the kernels take it: faces, centroid, limit surface
        object.__setattr__(self, "_kernel_body", (np.ascontiguousarray(mid), np.ascontiguousarray(tan), *self._cxy,
                                                  float(self.scale), 1.0 / float(self.c) ** 2))
        object.__setattr__(self, "faces", faces)

    @classmethod
    def from_body(cls, body: Body, target_mass: float, mu: float) -> PushedBody:
        """Build from a scene body; ``target_mass`` (kg) sets the scale, ``mu`` the pusher-slider friction."""
        shape = body.shape
        return cls(
            vertices=shape.vertices - shape.centroid,
            centroid=np.array(shape.centroid, float),
            c=float(shape.limit_surface_c),
            scale=limit_surface_scale(body.mass, target_mass),
            mu=float(mu),
        )

    @classmethod
    def target_of(cls, scene) -> PushedBody:
        """The ``scene``'s target as the pushed body, at the scene's pusher-slider friction."""
        return cls.from_body(scene.target, scene.target.mass, scene.friction.pusher_slider)

    @property
    def A(self) -> np.ndarray:
        """Limit-surface matrix ``scale * diag(1, 1, 1/c^2)`` (3, 3)."""
        return self.scale * np.diag([1.0, 1.0, 1.0 / self.c**2])

    @property
    def kernel_body(self) -> tuple:
        """The body as the kernels of :mod:`ca3p_msgs_py.mechanics_kernels` take it: face midpoints and unit tangents
        ``(F, 2)`` (centroid frame, m), the centroid ``cx, cy`` (scene body frame, m), the limit-surface scale and
        ``1 / c^2`` (1/m^2)."""
        return self._kernel_body

    @property
    def n_faces(self) -> int:
        return len(self.vertices)

    def offset_limit(self, face) -> np.ndarray:
        """Largest allowed ``|s|`` on ``face`` (m)."""
        return self._half[face] - CORNER_MARGIN

    # -- contact geometry ------------------------------------------------------------------------
    def contact_point(self, face, s) -> np.ndarray:
        """Contact point ``midpoint + s t`` (centroid frame, m), shape ``(..., 2)``."""
        return self._mid[face] + np.asarray(s, float)[..., None] * self._tan[face]

    @staticmethod
    def contact_jacobian(point, normal) -> np.ndarray:
        """Contact Jacobian ``J_c`` (..., 2, 3): rows = normal and tangent ``t = rot(-90 deg) n``.

        ``J_c xi`` is the velocity of the body point ``point`` along ``(n, t)``; ``J_c^T f`` the wrench
        ``(F_x, F_y, p x f)`` of a force ``f = (f_n, f_t)`` at ``point``.
        """
        p = np.asarray(point, float)
        n = np.asarray(normal, float)
        p, n = np.broadcast_arrays(p, n)
        t = np.stack([n[..., 1], -n[..., 0]], axis=-1)
        row_n = np.concatenate([n, _cross(p, n)[..., None]], axis=-1)
        row_t = np.concatenate([t, _cross(p, t)[..., None]], axis=-1)
        return np.stack([row_n, row_t], axis=-2)

    def _face_arms(self, face, s):
        """``(p x n, p x t)`` (m) for the contact at ``s`` on ``face``, and ``n``, ``t``."""
        n, t = self._nrm[face], self._tan[face]
        p = self.contact_point(face, s)
        return _cross(p, n), _cross(p, t), n, t

    def contact_compliance(self, face, s) -> np.ndarray:
        """``K = J_c A J_c^T`` (..., 2, 2) in the (n, t) basis: pusher velocity per unit sticking force."""
        a, b, _, _ = self._face_arms(face, s)
        ic2 = 1.0 / self.c**2
        knn = self.scale * (1.0 + a * a * ic2)
        knt = self.scale * (a * b * ic2)
        ktt = self.scale * (1.0 + b * b * ic2)
        return np.stack([np.stack([knn, knt], -1), np.stack([knt, ktt], -1)], -2)

    # -- forward model ---------------------------------------------------------------------------
    def twist(self, face, s, f_n, f_t) -> np.ndarray:
        """Body twist ``A J_c^T f`` (centroid frame: m/s, m/s, rad/s), shape ``(..., 3)``."""
        a, b, n, t = self._face_arms(face, s)
        f_n = np.asarray(f_n, float)
        f_t = np.asarray(f_t, float)
        fx = f_n[..., None] * n + f_t[..., None] * t
        tau = (f_n * a + f_t * b) / self.c**2
        shape = np.broadcast_shapes(fx.shape[:-1], tau.shape)
        fx = np.broadcast_to(fx, shape + (2,))
        tau = np.broadcast_to(tau, shape)[..., None]
        return self.scale * np.concatenate([fx, tau], axis=-1)

    def pusher_velocity(self, face, s, f_n, f_t, slide_rate) -> np.ndarray:
        """Rod velocity in the centroid frame (m/s): ``J_c xi + slide_rate t``, shape ``(..., 2)``."""
        xi = self.twist(face, s, f_n, f_t)
        p = self.contact_point(face, s)
        v = xi[..., :2] + xi[..., 2:3] * _rot90(p)  # velocity of the body point p
        return v + np.asarray(slide_rate, float)[..., None] * self._tan[face]

    def face_frame_point(self, face, s) -> np.ndarray:
        """Contact point in the face frame (x = n, y = -t), m, shape ``(..., 2)``."""
        p = self.contact_point(face, s)
        n = self._nrm[face]
        return np.stack([np.sum(p * n, -1), np.sum(p * _rot90(n), -1)], axis=-1)

    def motion_cone(self, face, s):
        """Motion-cone slopes ``(gamma_t, gamma_b)`` of ``v_y / v_n`` (docs/paper_notes.md#pushing-mechanics).

        The pusher sticks iff ``gamma_b <= v_y / v_n <= gamma_t``, with ``v_y`` the pusher velocity along
        the face frame's y axis (= ``-t``). ``gamma_t`` is reached with ``f_t = -mu f_n``, ``gamma_b`` with
        ``f_t = +mu f_n``. Dimensionless; broadcasts over ``s``.
        """
        q = self.face_frame_point(face, s)
        px, py = q[..., 0], q[..., 1]
        c2, mu = self.c**2, self.mu
        gamma_t = (mu * c2 - px * py + mu * px * px) / (c2 + py * py - mu * px * py)
        gamma_b = (-mu * c2 - px * py - mu * px * px) / (c2 + py * py + mu * px * py)
        return gamma_t, gamma_b

    def input_for_pusher_velocity(self, face, s, v_body):
        """Invert :meth:`pusher_velocity`: the input that makes the rod move at ``v_body`` (m/s, centroid frame).

        Returns ``(f_n, f_t, slide_rate, mode)``. Inside the motion cone: sticking (``slide_rate = 0``,
        mode ``'stick'``). Outside: the force lies on the cone edge ``f_t = mu f_n sign(slide_rate)`` and
        the rest of the velocity is contact sliding; mode ``'slide_up'`` when the contact slides towards
        the face frame's +y (``slide_rate < 0``, above ``gamma_t``) and ``'slide_down'`` towards ``+t``
        (``slide_rate > 0``). A velocity with no approaching normal part (``v . n <= 0``) gives
        ``'separate'``: zero force and ``slide_rate = v . t`` (not an inverse). Forces are not clipped to
        :data:`F_MAX`. ``mode`` is a string for scalar input, else an array of strings.
        """
        v = np.asarray(v_body, float)
        n, t = self._nrm[face], self._tan[face]
        vn = np.sum(v * n, -1)
        vt = np.sum(v * t, -1)
        k = self.contact_compliance(face, s)
        knn, knt, ktt = k[..., 0, 0], k[..., 0, 1], k[..., 1, 1]
        vn, vt, knn, knt, ktt = np.broadcast_arrays(vn, vt, knn, knt, ktt)
        det = knn * ktt - knt * knt
        # sticking: K f = v
        fn_s = (ktt * vn - knt * vt) / det
        ft_s = (knn * vt - knt * vn) / det
        mu = self.mu
        sigma = np.sign(ft_s)
        fn_e = vn / (knn + sigma * mu * knt)
        ft_e = sigma * mu * fn_e
        rate_e = vt - (knt * fn_e + ktt * ft_e)
        separate = vn <= 1e-12
        stick = ~separate & (np.abs(ft_s) <= mu * fn_s * (1.0 + _CONE_TOL) + 1e-15)
        f_n = np.where(separate, 0.0, np.where(stick, fn_s, fn_e))
        f_t = np.where(separate, 0.0, np.where(stick, ft_s, ft_e))
        rate = np.where(separate, vt, np.where(stick, 0.0, rate_e))
        mode = np.where(separate, "separate", np.where(stick, "stick", np.where(sigma < 0, "slide_up", "slide_down")))
        if mode.ndim == 0:
            return float(f_n), float(f_t), float(rate), str(mode)
        return f_n, f_t, rate, mode

    # -- poses -----------------------------------------------------------------------------------
    def centroid_pose(self, pose) -> np.ndarray:
        """Centroid-frame pose ``(x, y, theta)`` in world from a scene body-frame pose (broadcasts)."""
        p = np.asarray(pose, float)
        cx, cy = self._cxy
        if p.ndim == 1:
            if cx == 0.0 and cy == 0.0:
                return p.copy()
            c, s = math.cos(p[2]), math.sin(p[2])
            return np.array([p[0] + c * cx - s * cy, p[1] + s * cx + c * cy, p[2]])
        c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
        return stack_last(p[..., 0] + c * cx - s * cy, p[..., 1] + s * cx + c * cy, p[..., 2])

    def body_pose(self, centroid_pose) -> np.ndarray:
        """Scene body-frame pose from a centroid-frame pose (inverse of :meth:`centroid_pose`)."""
        p = np.asarray(centroid_pose, float)
        cx, cy = self._cxy
        if p.ndim == 1:
            if cx == 0.0 and cy == 0.0:
                return p.copy()
            c, s = math.cos(p[2]), math.sin(p[2])
            return np.array([p[0] - c * cx + s * cy, p[1] - s * cx - c * cy, p[2]])
        c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
        return stack_last(p[..., 0] - c * cx + s * cy, p[..., 1] - s * cx - c * cy, p[..., 2])

    def rollout(self, pose, face, s, f_n, f_t, slide_rate, dt: float = STEP_TIME, substeps: int = SUBSTEPS):
        """Free motion of the pushed body over ``dt`` (s): step 1 of docs/step_model.md.

        ``pose``: scene body-frame pose ``(x, y, theta)`` in world (..., 3). Integrates
        ``X' = R(theta) A J_c(s)^T f`` (centroid frame) and ``s' = slide_rate`` with ``substeps`` explicit
        Euler sub-steps (the contact point moves with ``s``). Returns ``(pose, s)`` at ``t + dt``, the pose
        again in the scene body frame. ``s`` is not clipped to the face.
        """
        poses, offsets = self.rollout_path(pose, face, s, f_n, f_t, slide_rate, dt, substeps)
        return poses[-1], offsets[-1]

    def rollout_path(self, pose, face, s, f_n, f_t, slide_rate, dt: float = STEP_TIME, substeps: int = SUBSTEPS):
        """:meth:`rollout` with every sub-step: ``(poses (substeps+1, ..., 3), s (substeps+1, ...))``.

        ``poses[0]`` is the start pose and ``poses[-1]`` exactly what :meth:`rollout` returns. One kernel call
        (:func:`ca3p_msgs_py.mechanics_kernels.euler_rollout`) for the whole broadcast batch.
        """
        if np.ndim(pose) == 1 and all(np.ndim(v) == 0 for v in (face, s, f_n, f_t, slide_rate)):
            path, offsets = self.rollout_batch(kernel_array(pose).reshape(1, 3), np.array([face], np.int64),
                                               np.array([[s, f_n, f_t, slide_rate]], float), dt, substeps)
            return path[:, 0], offsets[:, 0]  # one input: no broadcasting
        pose, face = np.asarray(pose, float), np.asarray(face, np.int64)
        inputs = stack_last(s, f_n, f_t, slide_rate)
        shape = np.broadcast_shapes(pose.shape[:-1], face.shape, inputs.shape[:-1])
        path, offsets = self.rollout_batch(flat_batch(pose, shape, 3), flat_batch(face, shape, dtype=np.int64),
                                           flat_batch(inputs, shape, 4), dt, substeps)
        return path.reshape((substeps + 1,) + shape + (3,)), offsets.reshape((substeps + 1,) + shape)

    def rollout_batch(self, poses, faces, inputs, dt: float = STEP_TIME, substeps: int = SUBSTEPS):
        """:meth:`rollout_path` of ``N`` flat inputs, no broadcasting: ``poses (N, 3)``, ``faces (N,)`` int64,
        ``inputs (N, 4)`` rows ``(s, f_n, f_t, slide_rate)``, each as :func:`ca3p_msgs_py.arrays.kernel_array`
        gives. Returns ``(poses (substeps+1, N, 3), s (substeps+1, N))``."""
        return kernels.euler_rollout(poses, faces, inputs, *self._kernel_body, float(dt), int(substeps))

    def rod_position(self, pose, face, s) -> np.ndarray:
        """Rod axis in world (m): contact point ``- ROD_RADIUS n``, for a scene body-frame ``pose`` (broadcasts)."""
        mid, tan, cx, cy, _, _ = self._kernel_body
        if np.ndim(pose) == 1 and np.ndim(face) == 0 and np.ndim(s) == 0:
            return kernels.rod_positions(kernel_array(pose).reshape(1, 3), np.array([face], np.int64),
                                         np.array([s], float), mid, tan, cx, cy, ROD_RADIUS)[0]
        pose, face, s = np.asarray(pose, float), np.asarray(face, np.int64), np.asarray(s, float)
        shape = np.broadcast_shapes(pose.shape[:-1], face.shape, s.shape)
        rod = kernels.rod_positions(flat_batch(pose, shape, 3), flat_batch(face, shape, dtype=np.int64),
                                    flat_batch(s, shape), mid, tan, cx, cy, ROD_RADIUS)
        return rod.reshape(shape + (2,))

    def world_twist(self, pose, xi) -> np.ndarray:
        """Rotate a centroid-frame twist ``xi`` (..., 3) into world for a scene body-frame ``pose``."""
        th = np.asarray(pose, float)[..., 2]
        xi = np.asarray(xi, float)
        c, s = np.cos(th), np.sin(th)
        return np.stack([c * xi[..., 0] - s * xi[..., 1], s * xi[..., 0] + c * xi[..., 1], xi[..., 2]], -1)
