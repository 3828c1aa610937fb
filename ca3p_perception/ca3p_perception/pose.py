"""Marker geometry: the world frame from the reference marker and planar body poses (pure).

Frames: ``world`` is the table frame (z = 0 on the table top, z up); the camera's optical frame
follows REP 103 (z forward, x right, y down). ``T_world_optical`` is the 4x4 pose of the optical
frame in ``world`` (it maps optical-frame points into world). Pixels: x right, y down.

Body pose (:func:`measure_marker_on_plane`): each detected corner's viewing ray is intersected with
the plane ``z = height`` of the body's top face; the marker square (known side) is fitted to the 4
points by least squares (2-D Procrustes: centre and yaw in closed form, all markers of a frame at
once). This uses the known height instead of PnP depth, which for a 20-px marker is several times less accurate.

World frame (:func:`camera_from_reference`): ``solvePnPGeneric`` with ``SOLVEPNP_IPPE_SQUARE`` gives
the two poses of a planar square that explain its image (the planar-pose ambiguity). The choice is
explicit: a solution whose marker normal points away from the camera is impossible; of the rest,
with a prior camera pose (``tabletop.yaml``) the one whose normal is closest to the prior table
normal is taken, otherwise the one with the lower reprojection error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .detector import marker_object_points


@dataclass(frozen=True)
class Camera:
    """A calibrated camera: intrinsics ``K``, distortion ``D`` (OpenCV order) and its pose in world."""

    K: np.ndarray
    D: np.ndarray
    T_world_optical: np.ndarray

    @property
    def T_optical_world(self) -> np.ndarray:
        return invert(self.T_world_optical)


@dataclass(frozen=True)
class MarkerMeasurement:
    """One marker measured on a known plane: centre (m, world), yaw (rad), quality figures."""

    centre: np.ndarray  # (2,) world x, y of the marker centre
    yaw: float  # marker x axis angle about world z
    reprojection_px: float  # RMS distance of the fitted square's projected corners to the detected ones
    side: float  # mean side length of the intersected quadrilateral (m)


@dataclass(frozen=True)
class ReferenceSolution:
    """The camera pose solved from the reference marker and how the ambiguity was resolved."""

    T_world_optical: np.ndarray
    reprojection_px: float
    other_reprojection_px: float  # the rejected IPPE solution's error (inf if only one)
    choice: str  # "prior_normal", "lowest_error", "only_facing"


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def planar_transform(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    """4x4 pose of a frame at ``(x, y, z)`` rotated by ``yaw`` about world z."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = [x, y, z]
    return T


def camera_pose_from_spec(spec) -> np.ndarray:
    """``T_world_optical`` of a :class:`ca3p_msgs_py.tabletop.CameraSpec` (position and look-at point)."""
    T = np.eye(4)
    T[:3, :3] = spec.rotation_world_from_optical()
    T[:3, 3] = spec.position
    return T


def normalized_rays(K: np.ndarray, D: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Viewing rays ``(N, 3)`` (z = 1) in the optical frame of the pixels ``(N, 2)`` (undistorted)."""
    px = np.asarray(pixels, float).reshape(-1, 1, 2)
    if D is not None and np.size(D) and np.any(np.asarray(D) != 0.0):
        uv = cv2.undistortPoints(px, K, D).reshape(-1, 2)
    else:
        uv = (px.reshape(-1, 2) - K[:2, 2]) / np.array([K[0, 0], K[1, 1]])
    return np.column_stack([uv, np.ones(len(uv))])


def intersect_plane(camera: Camera, pixels: np.ndarray, z) -> np.ndarray:
    """World points ``(N, 3)`` where the pixels' rays meet the planes ``z`` (scalar or ``(N,)``, m);
    NaN where a ray is parallel to its plane or meets it behind the camera."""
    rays = normalized_rays(camera.K, camera.D, pixels) @ camera.T_world_optical[:3, :3].T
    origin = camera.T_world_optical[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (z - origin[2]) / rays[:, 2]
    lam = np.where(lam > 0.0, lam, np.nan)
    return origin + lam[:, None] * rays


def project(camera: Camera, points_world: np.ndarray) -> np.ndarray:
    """Pixels ``(N, 2)`` of world points ``(N, 3)`` (with distortion)."""
    T = camera.T_optical_world
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    px, _ = cv2.projectPoints(np.asarray(points_world, float).reshape(-1, 1, 3), rvec, T[:3, 3], camera.K,
                              camera.D if np.size(camera.D) else None)
    return px.reshape(-1, 2)


def measure_markers_on_planes(camera: Camera, corners: np.ndarray, size: float,
                              z: np.ndarray) -> list[MarkerMeasurement | None]:
    """Markers' centres and yaws from their image ``corners (N, 4, 2)`` (ArUco order), each on its
    plane ``z[i]`` (m), in one vectorised pass. None where a corner ray misses its plane."""
    c = np.asarray(corners, float).reshape(-1, 4, 2)
    n = len(c)
    if n == 0:
        return []
    zz = np.repeat(np.asarray(z, float).reshape(n), 4)
    pts = intersect_plane(camera, c.reshape(-1, 2), zz)[:, :2].reshape(n, 4, 2)
    model = marker_object_points(size)  # centred on the origin
    pc = pts.mean(axis=1)
    dp = pts - pc[:, None, :]
    yaw = np.arctan2(np.sum(model[:, 0] * dp[..., 1] - model[:, 1] * dp[..., 0], axis=1),
                     np.sum(model[:, 0] * dp[..., 0] + model[:, 1] * dp[..., 1], axis=1))
    cs, sn = np.cos(yaw), np.sin(yaw)
    fx = pc[:, None, 0] + cs[:, None] * model[:, 0] - sn[:, None] * model[:, 1]
    fy = pc[:, None, 1] + sn[:, None] * model[:, 0] + cs[:, None] * model[:, 1]
    fitted = np.stack([fx, fy, zz.reshape(n, 4)], axis=2).reshape(-1, 3)
    if np.size(camera.D) and np.any(np.asarray(camera.D) != 0.0):
        px = project(camera, fitted)
    else:
        T = camera.T_optical_world
        q = fitted @ T[:3, :3].T + T[:3, 3]
        px = (q[:, :2] / q[:, 2:3]) * np.array([camera.K[0, 0], camera.K[1, 1]]) + camera.K[:2, 2]
    err = np.sqrt(np.mean(np.sum((px.reshape(n, 4, 2) - c) ** 2, axis=2), axis=1))
    side = np.mean(np.linalg.norm(pts - np.roll(pts, -1, axis=1), axis=2), axis=1)
    ok = np.all(np.isfinite(pts.reshape(n, -1)), axis=1)
    return [MarkerMeasurement(pc[i], float(yaw[i]), float(err[i]), float(side[i])) if ok[i] else None
            for i in range(n)]


def measure_marker_on_plane(camera: Camera, corners: np.ndarray, size: float, z: float) -> MarkerMeasurement | None:
    """Marker centre and yaw from its 4 image ``corners`` (ArUco order) on the plane ``z`` (m).

    None when a corner ray does not meet the plane in front of the camera.
    """
    return measure_markers_on_planes(camera, np.asarray(corners, float)[None], size, np.array([z]))[0]


def camera_from_reference(corners: np.ndarray, K: np.ndarray, D: np.ndarray, size: float,
                          reference_pose: tuple[float, float, float],
                          prior_T_world_optical: np.ndarray | None = None) -> ReferenceSolution | None:
    """Camera pose in world from the reference marker's image ``corners`` (ArUco order).

    ``reference_pose``: ``(x, y, yaw)`` of the reference marker on the table (z = 0). The two IPPE
    solutions are disambiguated as described in the module docstring. None if no solution faces
    the camera.
    """
    obj = np.column_stack([marker_object_points(size), np.zeros(4)])
    ok, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, np.asarray(corners, float).reshape(4, 1, 2), K,
                                                 D if np.size(D) else None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok:
        return None
    cands = []
    for rvec, tvec, err in zip(rvecs, tvecs, np.asarray(errs).reshape(-1)):
        R, _ = cv2.Rodrigues(rvec)
        t = np.asarray(tvec, float).reshape(3)
        if float(R[:, 2] @ t) >= 0.0:  # marker normal points away from the camera: impossible
            continue
        T_opt_marker = np.eye(4)
        T_opt_marker[:3, :3], T_opt_marker[:3, 3] = R, t
        cands.append((float(err), T_opt_marker))
    if not cands:
        return None
    cands.sort(key=lambda c: c[0])
    choice = "only_facing" if len(cands) == 1 else "lowest_error"
    if len(cands) == 2 and prior_T_world_optical is not None:
        table_normal_opt = prior_T_world_optical[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        cands.sort(key=lambda c: -float(c[1][:3, 2] @ table_normal_opt))
        choice = "prior_normal"
    err, T_opt_marker = cands[0]
    other = cands[1][0] if len(cands) > 1 else math.inf
    T_world_marker = planar_transform(*reference_pose)
    return ReferenceSolution(T_world_marker @ invert(T_opt_marker), err, other, choice)
