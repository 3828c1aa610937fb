"""Where the camera is in ``world``: from the reference markers, or from ``tabletop.yaml`` (pure).

Source ``"tabletop"``: the camera pose written in ``tabletop.yaml`` (an extrinsic calibration).

Source ``"reference"`` (no extrinsic calibration): in each frame where at least one reference marker
(``tabletop.yaml`` ``aruco.references``: markers at known poses on the table top) is seen

1. IPPE-square on the reference marker that is largest in the image gives a first camera pose
   (ambiguity resolved explicitly, see :func:`ca3p_perception.pose.camera_from_reference`);
2. a least-squares refinement (``scipy.optimize.least_squares``) of the camera pose, minimising the
   reprojection error of every reference corner seen (each marker's face ``reference_z`` above the
   table). Several reference markers spread around the workspace fix the camera well on their own
   (their corners span the image); a single small one fixes the tilt poorly, so when only one is
   seen (and ``refine_with_bodies``) the planar pose of every body marker seen on its known
   top-face plane joins the fit;
3. the camera is static: the per-frame estimates are averaged over the last ``window`` frames
   (rotation vector and translation); once ``window`` estimates are in, only one frame in ``every``
   is solved (the time per frame drops from ~25 ms to ~3 ms); an estimate more than ``reset_m`` /
   ``reset_rad`` away from the average for 3 frames in a row restarts the average (the camera was moved).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from ca3p_msgs_py.tabletop import ReferenceMarker
from scipy.optimize import least_squares

from .detector import marker_object_points
from .pose import Camera, camera_from_reference, invert, measure_marker_on_plane, planar_transform

WORLD_FRAME_SOURCES = ("tabletop", "reference")  #: where the camera's pose in world comes from


@dataclass(frozen=True)
class WorldFrameConfig:
    #: "tabletop": the camera pose of tabletop.yaml (an extrinsic calibration; what the sim renders with);
    #: "reference": solved from the reference markers on the table (no extrinsic calibration needed)
    source: str = "reference"
    use_prior_for_ambiguity: bool = True  # tabletop camera normal picks between the IPPE solutions
    #: with a single reference marker in the frame, the body markers (on known planes) join the fit; several
    #: reference markers fix the camera on their own (as well, in the bench, at less than half the CPU time)
    refine_with_bodies: bool = True
    window: int = 30  # frames averaged (static camera)
    every: int = 10  # once the window is full, solve one frame in this many (the camera is static)
    reset_m: float = 0.02  # an estimate this far from the average counts as "the camera moved"
    reset_rad: float = 0.035


def _pose_vec(T: np.ndarray) -> np.ndarray:
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    return np.concatenate([rvec.reshape(3), T[:3, 3]])


def _vec_pose(v: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], _ = cv2.Rodrigues(np.asarray(v[:3], float))
    T[:3, 3] = v[3:6]
    return T


def reference_world_corners(marker: ReferenceMarker, z: float = 0.0) -> np.ndarray:
    """``(4, 3)`` world corners (ArUco order) of a reference marker lying on the table top, its face
    ``z`` (m, the marker's thickness) above it."""
    xy = marker_object_points(marker.size)
    return (np.column_stack([xy, np.full(4, z), np.ones(4)]) @ planar_transform(*marker.pose).T)[:, :3]


def reprojection_rms(K: np.ndarray, D: np.ndarray, T_world_optical: np.ndarray, pixels: np.ndarray,
                     world: np.ndarray) -> float:
    """RMS distance (px) between ``pixels (N, 2)`` and the projections of ``world (N, 3)``."""
    T = invert(T_world_optical)
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    px, _ = cv2.projectPoints(np.asarray(world, float).reshape(-1, 1, 3), rvec, T[:3, 3], K,
                              D if np.size(D) else None)
    return float(np.sqrt(np.mean(np.sum((px.reshape(-1, 2) - np.asarray(pixels).reshape(-1, 2)) ** 2, axis=1))))


def refine_camera(K: np.ndarray, D: np.ndarray, T0: np.ndarray, ref_corners: np.ndarray, ref_world: np.ndarray,
                  bodies: list[tuple[np.ndarray, float, float]]) -> np.ndarray:
    """Refinement of ``T_world_optical`` (start ``T0``) from reference corners ``(N, 2)`` px at world
    points ``ref_world (N, 3)`` m, jointly with body markers ``[(corners (4, 2), size m, z m)]``.

    Unknowns: the camera pose and each body marker's (x, y, yaw). (A shared edge-bias unknown, for
    squares shrunk by clipped highlights, was tried with one small reference: it helped on degraded
    renders and hurt on clean ones; left out.)"""
    cam0 = Camera(K, D, T0)
    init, models, obs = [], [], [np.asarray(ref_corners, float).reshape(-1)]
    for corners, size, z in bodies:
        m = measure_marker_on_plane(cam0, corners, size, z)
        if m is None:
            continue
        init += [m.centre[0], m.centre[1], m.yaw]
        models.append((marker_object_points(size), z))
        obs.append(corners.reshape(-1))
    obs = np.concatenate(obs)
    Dk = D if np.size(D) else None
    ref_world = np.asarray(ref_world, float).reshape(-1, 3)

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


def _image_area(corners: np.ndarray) -> float:
    x, y = np.asarray(corners, float).reshape(4, 2).T
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


class WorldFrameEstimator:
    """The camera pose in world, kept across frames (see the module docstring).

    ``references``: the reference markers on the table; ``prior_T``: ``tabletop.yaml``'s
    ``T_world_optical`` (the pose itself for source ``"tabletop"``, else only to pick between the
    IPPE solutions; may be None there); ``reference_z``: the markers' face above the table (m)."""

    def __init__(self, config: WorldFrameConfig, references: tuple[ReferenceMarker, ...], prior_T: np.ndarray | None,
                 reference_z: float = 0.0):
        if config.source not in WORLD_FRAME_SOURCES:
            raise ValueError(f"world_frame.source must be one of {', '.join(WORLD_FRAME_SOURCES)}, "
                             f"got {config.source!r}")
        if config.source == "tabletop" and prior_T is None:
            raise ValueError("world_frame.source 'tabletop' needs the camera pose of tabletop.yaml")
        if not references:
            raise ValueError("world frame: at least one reference marker is needed")
        self.config, self.references = config, {r.id: r for r in references}
        self.prior_T = prior_T
        self.samples: list[np.ndarray] = []
        self.outliers = 0
        self.frames = 0
        self.last_reference_px = float("nan")  # RMS reprojection error of the reference corners, last solve
        self.last_references_seen: tuple[int, ...] = ()
        self.last_choice = ""
        self.ref_world = {r.id: reference_world_corners(r, reference_z) for r in references}

    def reset(self) -> None:
        self.samples.clear()
        self.outliers = 0

    def current(self) -> np.ndarray | None:
        """``T_world_optical`` now, or None before a reference marker was ever seen."""
        if self.config.source == "tabletop":
            return self.prior_T
        if not self.samples:
            return None
        v = np.mean(self.samples, axis=0)
        return _vec_pose(v)

    def solve(self, K, D, refs: dict[int, np.ndarray], bodies: list[tuple[np.ndarray, float, float]]):
        """One frame's camera pose from the reference corners ``refs`` (id -> ``(4, 2)`` px) and the
        body markers; None when no IPPE solution faces the camera. Sets ``last_reference_px``."""
        first = max(refs, key=lambda i: _image_area(refs[i]))
        prior = self.prior_T if self.config.use_prior_for_ambiguity else None
        r = self.references[first]
        sol = camera_from_reference(refs[first], K, D, r.size, r.pose, prior)
        if sol is None:
            return None
        self.last_choice = sol.choice
        ids = sorted(refs)
        px = np.concatenate([np.asarray(refs[i], float).reshape(4, 2) for i in ids])
        world = np.concatenate([self.ref_world[i] for i in ids])
        T = sol.T_world_optical
        T = refine_camera(K, D, T, px, world, bodies if self.config.refine_with_bodies and len(ids) == 1 else [])
        self.last_reference_px = reprojection_rms(K, D, T, px, world)
        self.last_references_seen = tuple(ids)
        return T

    def update(self, K, D, refs: dict[int, np.ndarray], bodies: list[tuple[np.ndarray, float, float]]) -> str:
        """Feed one frame (``refs``: reference id -> corners, empty when none is seen). Returns what
        happened: ``"tabletop"``, ``"not_seen"``, ``"kept"`` (window full, frame skipped),
        ``"no_solution"``, ``"updated"``, ``"outlier"`` or ``"restarted"``."""
        if self.config.source == "tabletop":
            return "tabletop"
        if not refs:
            return "not_seen"
        self.frames += 1
        if len(self.samples) >= self.config.window and self.outliers == 0 and self.frames % self.config.every:
            return "kept"
        T = self.solve(K, D, refs, bodies)
        if T is None:
            return "no_solution"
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
