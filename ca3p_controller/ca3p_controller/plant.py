"""Bench plant: a pushed box that is NOT the MPC's own model, with a camera that is late and noisy.

The plant uses the suite's mechanics (:class:`ca3p_msgs_py.mechanics.PushedBody`) with **perturbed
parameters** (``mu`` and ``c`` scaled, default 0.8 and 1.2), driven by the **rod velocity** the controller
commands (world, m/s; z lifts the rod). In contact, the rod velocity is inverted into an input with
:meth:`PushedBody.input_for_pusher_velocity` of the true body (sticking or sliding by its own cone);
a rod that moves away from the face (normal velocity < -0.1 mm/s) separates (contact lost). A contact that slides beyond
the face end is lost (corner check). Out of contact the rod moves freely; when its disc reaches the
footprint it makes contact on the nearest face (the slider is pushed out of overlap).

Camera: frames at ``camera_rate`` Hz; frame ``k`` captures the pose at ``t_k`` and is delivered
``latency_frames`` frames later, stamped ``t_k``, with Gaussian noise (``noise_position`` m,
``noise_angle`` rad). Poses are scene body-frame poses in ``world``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ca3p_msgs_py.mechanics import ROD_RADIUS, PushedBody

from .estimator import face_coordinates

#: Rod speed away from the face (m/s) above which the rod separates; slower is resting or grazing.
_PULL_AWAY = 1e-4


@dataclass
class PlantConfig:
    mu_scale: float = 0.8  #: true pusher-slider friction = model mu * mu_scale
    c_scale: float = 1.2  #: true limit-surface length = model c * c_scale
    camera_rate: float = 30.0  #: Hz
    latency_frames: int = 1
    noise_position: float = 3e-4  #: m (standard deviation per axis)
    noise_angle: float = np.radians(0.3)  #: rad
    substep: float = 0.002  #: s, integration step
    object_height: float = 0.05  #: m; the rod touches the body only below this height
    seed: int = 0


@dataclass
class CameraFrame:
    """A delivered camera measurement: capture ``stamp`` (s) and the noisy target ``pose`` (x, y, theta)."""

    stamp: float
    pose: np.ndarray
    obstacles: dict = field(default_factory=dict)


class BenchPlant:
    """True target + rod. ``step(v_world, dt)`` advances the world; ``frames(t)`` returns delivered frames."""

    def __init__(self, model: PushedBody, pose, rod, config: PlantConfig | None = None):
        self.cfg = cfg = config or PlantConfig()
        self.true = PushedBody(vertices=model.vertices, centroid=model.centroid, c=model.c * cfg.c_scale,
                               scale=model.scale, mu=model.mu * cfg.mu_scale)
        faces = self.true.faces
        self._nrm = np.array([f.normal_in for f in faces])
        self._half = np.array([f.half_length for f in faces])
        self.x = self.true.centroid_pose(np.asarray(pose, float))  # centroid frame, world
        self.rod = np.asarray(rod, float).reshape(3).copy()
        self.t = 0.0
        self.face: int | None = None
        self.s = 0.0
        self.contact_losses = 0
        self.corner_losses = 0
        self.ever_contact = False
        self._rng = np.random.default_rng(cfg.seed)
        self._frame_k = 0
        self._captures: list[tuple[float, np.ndarray]] = []
        self._capture_due()
        self._detect_contact()

    @property
    def pose(self) -> np.ndarray:
        """True scene body-frame pose of the target."""
        return self.true.body_pose(self.x)

    # -- geometry -------------------------------------------------------------------------------
    def _face_coords(self):
        """Per face: the rod axis's distance outside the face line and its offset along the face (m)."""
        return face_coordinates(self.true, self.x, self.rod)

    def _shift_out(self, face: int, depth: float):
        """Translate the slider along the face's inward normal by ``depth`` (m)."""
        n = self._nrm[face]
        c, s = np.cos(self.x[2]), np.sin(self.x[2])
        self.x[:2] += depth * np.array([c * n[0] - s * n[1], s * n[0] + c * n[1]])

    def _detect_contact(self):
        if self.rod[2] >= self.cfg.object_height:
            return
        out, along = self._face_coords()
        f = int(np.argmax(out))
        if out[f] <= ROD_RADIUS + 1e-9 and abs(along[f]) <= self._half[f]:
            self._shift_out(f, ROD_RADIUS - out[f])
            self.face, self.s, self.ever_contact = f, float(along[f]), True

    def _lose(self, corner: bool = False):
        self.face = None
        self.contact_losses += 1
        self.corner_losses += int(corner)

    # -- dynamics -------------------------------------------------------------------------------
    def step(self, v_world, dt: float):
        """Move the rod at ``v_world`` (3,) m/s for ``dt`` s; the target responds quasi-statically."""
        v = np.asarray(v_world, float).reshape(3)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"plant: rod velocity must be finite, got {v}")
        n = max(1, int(np.ceil(dt / self.cfg.substep - 1e-9)))
        h = dt / n
        for _ in range(n):
            self._substep(v, h)
            self.t += h
            self._capture_due()

    def _substep(self, v, h):
        if self.face is not None and self.rod[2] + h * v[2] >= self.cfg.object_height:
            self._lose()
        if self.face is None:
            self.rod += h * v
            self._detect_contact()
            return
        c, s = np.cos(self.x[2]), np.sin(self.x[2])
        vb = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])
        fn, ft, rate, mode = self.true.input_for_pusher_velocity(self.face, self.s, vb)
        self.rod += h * v
        if mode == "separate":
            if float(vb @ self._nrm[self.face]) < -_PULL_AWAY:
                self._lose()
                return
            fn = ft = 0.0  # resting or grazing along the face: no force, contact kept
        xi = self.true.twist(self.face, self.s, fn, ft)
        self.x += h * np.array([c * xi[0] - s * xi[1], s * xi[0] + c * xi[1], xi[2]])
        out, along = self._face_coords()
        f = self.face
        if abs(along[f]) > self._half[f]:
            self._lose(corner=True)
            return
        self.s = float(along[f])
        self._shift_out(f, ROD_RADIUS - out[f])  # the rod is rigid: no drift into or away from the face

    def kick(self, dtheta: float):
        """Angular disturbance: rotate the slider by ``dtheta`` (rad) about its centroid, then resolve overlap."""
        self.x[2] += float(dtheta)
        if self.face is not None:
            out, along = self._face_coords()
            f = self.face
            if abs(along[f]) > self._half[f]:
                self._lose(corner=True)
            elif out[f] > ROD_RADIUS + 1e-4:
                self._lose()
            else:
                self.s = float(along[f])
                self._shift_out(f, ROD_RADIUS - out[f])
        else:
            self._detect_contact()

    # -- camera ---------------------------------------------------------------------------------
    def _capture_due(self):
        period = 1.0 / self.cfg.camera_rate
        while self._frame_k * period <= self.t + 1e-12:
            self._captures.append((self._frame_k * period, self.pose.copy()))
            self._frame_k += 1

    def frames(self) -> list[CameraFrame]:
        """Frames delivered by now (each once): captured ``latency_frames`` periods ago or earlier."""
        period = 1.0 / self.cfg.camera_rate
        out = []
        while self._captures and self._captures[0][0] + self.cfg.latency_frames * period <= self.t + 1e-12:
            stamp, pose = self._captures.pop(0)
            noise = self._rng.normal(0.0, [self.cfg.noise_position, self.cfg.noise_position, self.cfg.noise_angle])
            out.append(CameraFrame(stamp=stamp, pose=pose + noise))
        return out

    def rod_position(self) -> np.ndarray:
        """Rod tip (x, y, z) in world, m: known exactly from the arm's kinematics."""
        return self.rod.copy()
