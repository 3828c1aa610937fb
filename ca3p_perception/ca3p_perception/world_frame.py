"""Where the camera is in ``world``: from the reference marker, or from ``tabletop.yaml`` (pure).

Source ``"tabletop"``: the camera pose written in ``tabletop.yaml`` (an extrinsic calibration).

Source ``"reference"`` (no extrinsic calibration): in each frame where the reference marker is seen

1. IPPE-square on the reference marker gives a first camera pose (ambiguity resolved explicitly,
   see :func:`ca3p_perception.pose.camera_from_reference`);
2. a joint least-squares refinement (``scipy.optimize.least_squares``) of the camera pose and the
   planar pose of every body marker seen, minimising the reprojection error of all corners, with
   the reference marker fixed on the table and each body marker on its known top-face plane.
   A 50 mm reference alone fixes the camera tilt poorly (mm-level errors across the workspace);
   the body markers, on known planes with a known size, spread over the workspace, fix it well;
3. the camera is static: the per-frame estimates are averaged over the last ``window`` frames
   (rotation vector and translation); once ``window`` estimates are in, only one frame in ``every``
   is solved (the time per frame drops from ~25 ms to ~3 ms); an estimate more than ``reset_m`` /
   ``reset_rad`` away from the average for 3 frames in a row restarts the average (the camera was moved).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

from .detector import marker_object_points
from .pose import Camera, camera_from_reference, invert, measure_marker_on_plane, planar_transform

WORLD_FRAME_SOURCES = ("tabletop", "reference")  #: where the camera's pose in world comes from


@dataclass(frozen=True)
class WorldFrameConfig:
    #: "tabletop": the camera pose of tabletop.yaml (0.1 mm in the sim); "reference": solved from the reference
    #: marker on the table (no extrinsic calibration needed, mm-level)
    source: str = "tabletop"
    use_prior_for_ambiguity: bool = True  # tabletop camera normal picks between the IPPE solutions
    refine_with_bodies: bool = True
    window: int = 30  # frames averaged (static camera)
    every: int = 10  # once the window is full, solve one frame in this many (the camera is static)
    reset_m: float = 0.02
    reset_rad: float = 0.035


def _pose_vec(T: np.ndarray) -> np.ndarray:
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    return np.concatenate([rvec.reshape(3), T[:3, 3]])


def _vec_pose(v: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], _ = cv2.Rodrigues(np.asarray(v[:3], float))
    T[:3, 3] = v[3:6]
    return T


def refine_camera(K: np.ndarray, D: np.ndarray, T0: np.ndarray, ref_corners: np.ndarray, ref_world: np.ndarray,
                  bodies: list[tuple[np.ndarray, float, float]]) -> np.ndarray:
    """Joint refinement of ``T_world_optical`` (start ``T0``) from the reference corners ``(4, 2)`` at
    world points ``ref_world (4, 3)`` and body markers ``[(corners (4, 2), size, z)]``.

    Unknowns: the camera pose and each body marker's (x, y, yaw). (A shared edge-bias unknown, for
    squares shrunk by clipped highlights, was tried: 6 -> 3 mm on the degraded set but 0.35 -> 2 mm
    on clean renders; left out.)"""
    cam0 = Camera(K, D, T0)
    init, models, obs = [], [], [ref_corners.reshape(-1)]
    for corners, size, z in bodies:
        m = measure_marker_on_plane(cam0, corners, size, z)
        if m is None:
            continue
        init += [m.centre[0], m.centre[1], m.yaw]
        models.append((marker_object_points(size), z))
        obs.append(corners.reshape(-1))
    obs = np.concatenate(obs)
    Dk = D if np.size(D) else None

    def points(x):
        pts = [ref_world]
        for j, (model, z) in enumerate(models):
            cx, cy, yaw = x[6 + 3 * j: 9 + 3 * j]
            c, s = np.cos(yaw), np.sin(yaw)
            xy = model @ np.array([[c, -s], [s, c]]).T + [cx, cy]
            pts.append(np.column_stack([xy, np.full(len(xy), z)]))
        return np.vstack(pts)

    def residual(x):
        T = invert(_vec_pose(x[:6]))
        rvec, _ = cv2.Rodrigues(T[:3, :3])
        px, _ = cv2.projectPoints(points(x).reshape(-1, 1, 3), rvec, T[:3, 3], K, Dk)
        return px.reshape(-1) - obs

    x0 = np.concatenate([_pose_vec(T0), np.asarray(init, float)])
    sol = least_squares(residual, x0, method="lm", xtol=1e-10, ftol=1e-10, max_nfev=200)
    return _vec_pose(sol.x[:6])


class WorldFrameEstimator:
    """The camera pose in world, kept across frames (see the module docstring)."""

    def __init__(self, config: WorldFrameConfig, reference_size: float, reference_pose, prior_T: np.ndarray | None):
        if config.source not in WORLD_FRAME_SOURCES:
            raise ValueError(f"world_frame.source must be one of {', '.join(WORLD_FRAME_SOURCES)}, "
                             f"got {config.source!r}")
        if config.source == "tabletop" and prior_T is None:
            raise ValueError("world_frame.source 'tabletop' needs the camera pose of tabletop.yaml")
        self.config, self.reference_size, self.reference_pose = config, float(reference_size), tuple(reference_pose)
        self.prior_T = prior_T
        self.samples: list[np.ndarray] = []
        self.outliers = 0
        self.frames = 0
        self.last_reference_px = float("nan")
        self.last_choice = ""
        ref_xy = marker_object_points(self.reference_size)
        Tm = planar_transform(*self.reference_pose)
        self.ref_world = (np.column_stack([ref_xy, np.zeros(4), np.ones(4)]) @ Tm.T)[:, :3]

    def reset(self) -> None:
        self.samples.clear()
        self.outliers = 0

    def current(self) -> np.ndarray | None:
        """``T_world_optical`` now, or None before the reference marker was ever seen."""
        if self.config.source == "tabletop":
            return self.prior_T
        if not self.samples:
            return None
        v = np.mean(self.samples, axis=0)
        return _vec_pose(v)

    def update(self, K, D, ref_corners: np.ndarray | None, bodies: list[tuple[np.ndarray, float, float]]) -> str:
        """Feed one frame (``ref_corners`` None when the reference is not seen). Returns what happened:
        ``"tabletop"``, ``"not_seen"``, ``"kept"`` (window full, frame skipped), ``"no_solution"``,
        ``"updated"``, ``"outlier"`` or ``"restarted"``."""
        if self.config.source == "tabletop":
            return "tabletop"
        if ref_corners is None:
            return "not_seen"
        self.frames += 1
        if len(self.samples) >= self.config.window and self.outliers == 0 and self.frames % self.config.every:
            return "kept"
        prior = self.prior_T if self.config.use_prior_for_ambiguity else None
        sol = camera_from_reference(ref_corners, K, D, self.reference_size, self.reference_pose, prior)
        if sol is None:
            return "no_solution"
        self.last_reference_px, self.last_choice = sol.reprojection_px, sol.choice
        T = sol.T_world_optical
        if self.config.refine_with_bodies and bodies:
            T = refine_camera(K, D, T, ref_corners, self.ref_world, bodies)
        v = _pose_vec(T)
        if self.samples:
            mean = np.mean(self.samples, axis=0)
            if (np.linalg.norm(v[3:] - mean[3:]) > self.config.reset_m
                    or np.linalg.norm(v[:3] - mean[:3]) > self.config.reset_rad):
                self.outliers += 1
                if self.outliers < 3:
                    return "outlier"
                self.samples.clear()
                self.outliers = 0
                self.samples.append(v)
                return "restarted"
        self.outliers = 0
        self.samples.append(v)
        del self.samples[: -self.config.window]
        return "updated"
