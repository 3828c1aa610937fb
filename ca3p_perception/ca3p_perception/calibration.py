"""The camera's pose in ``world`` from the reference markers on the table, over many frames (pure).

What ``ca3p-calibrate`` (package ``ca3p_bringup``, the ROS side) solves: each grey frame is searched for
the reference markers of ``tabletop.yaml`` (``aruco.references``); each frame that shows one gives a
camera pose (:meth:`ca3p_perception.world_frame.WorldFrameEstimator.solve`, on the reference corners
alone: the calibration knows no scene); the poses are averaged (rotation vector and translation).
The result is written in ``tabletop.yaml``'s camera format (:func:`camera_yaml`): position, the point
the optical axis meets the table (``look_at``), the roll about that axis, and the intrinsics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from ca3p_msgs_py.tabletop import Tabletop, roll_free_rotation

from .detector import MarkerDetector
from .pipeline import PerceptionConfig
from .pose import camera_pose_from_spec
from .world_frame import WorldFrameConfig, WorldFrameEstimator, _pose_vec, _vec_pose


class CalibrationError(ValueError):
    """No camera pose: no reference marker in any frame, or no valid solution."""


@dataclass(frozen=True)
class CameraCalibration:
    """The averaged camera pose and how well the frames agree with it."""

    T_world_optical: np.ndarray  # 4x4, optical frame (REP 103) in world
    frames: int  # frames given
    frames_used: int  # frames that gave a pose
    reprojection_px: float  # mean over the used frames of the RMS reference-corner reprojection error
    spread_mm: float  # RMS distance of the per-frame camera positions from the mean (mm)
    marker_frames: dict[int, int] = field(default_factory=dict)  # reference id -> frames it was seen in


class CameraCalibrator:
    """Feed grey frames with :meth:`add`; :meth:`result` averages the poses found."""

    def __init__(self, tabletop: Tabletop, K: np.ndarray, D: np.ndarray | None = None,
                 marker_thickness: float = PerceptionConfig.marker_thickness):
        """``K``, ``D``: the camera's intrinsics (CameraInfo); ``marker_thickness``: the markers' face above
        the table (m)."""
        self.K, self.D = np.asarray(K, float), (np.zeros(0) if D is None else np.asarray(D, float))
        self.detector = MarkerDetector(tabletop.dictionary)
        self.reference_ids = {r.id for r in tabletop.references}
        # the tabletop camera only picks between the two IPPE solutions of the first marker
        self.world = WorldFrameEstimator(WorldFrameConfig(source="reference", refine_with_bodies=False),
                                         tabletop.references, camera_pose_from_spec(tabletop.camera),
                                         float(marker_thickness))
        self.poses: list[np.ndarray] = []
        self.errors: list[float] = []
        self.frames = 0
        self.marker_frames = {i: 0 for i in sorted(self.reference_ids)}

    def add(self, gray: np.ndarray) -> list[int]:
        """One ``(H, W)`` uint8 frame; returns the reference ids seen in it."""
        self.frames += 1
        det = self.detector.detect(gray)
        ids, counts = np.unique(det.ids, return_counts=True)
        once = set(ids[counts == 1].tolist())
        refs = {int(m): c for m, c in zip(det.ids.tolist(), det.corners) if m in self.reference_ids and m in once}
        for m in refs:
            self.marker_frames[m] += 1
        if refs:
            T = self.world.solve(self.K, self.D, refs, [])
            if T is not None:
                self.poses.append(_pose_vec(T))
                self.errors.append(self.world.last_reference_px)
        return sorted(refs)

    def result(self) -> CameraCalibration:
        """The averaged pose; :class:`CalibrationError` when no frame gave one."""
        if not self.poses:
            seen = [i for i, n in self.marker_frames.items() if n]
            raise CalibrationError(
                f"no camera pose from {self.frames} frame(s): "
                + (f"reference marker(s) {seen} seen but no pose facing the camera" if seen else
                   f"none of the reference markers {sorted(self.reference_ids)} was detected"))
        v = np.mean(self.poses, axis=0)
        spread = float(np.sqrt(np.mean(np.sum((np.array(self.poses)[:, 3:] - v[3:]) ** 2, axis=1))))
        return CameraCalibration(_vec_pose(v), self.frames, len(self.poses), float(np.mean(self.errors)),
                                 1e3 * spread, dict(self.marker_frames))


def look_at_and_roll(T_world_optical: np.ndarray) -> tuple[np.ndarray, float]:
    """``(look_at, roll)`` of ``tabletop.yaml``'s camera format for a pose: the point where the optical
    axis meets the table (z = 0; 1 m along the axis if it does not), and the rotation (rad) about the
    optical axis from the roll-free orientation (:func:`ca3p_msgs_py.tabletop.roll_free_rotation`)."""
    R, p = T_world_optical[:3, :3], T_world_optical[:3, 3]
    z = R[:, 2]
    lam = -p[2] / z[2] if z[2] < -1e-6 else 1.0
    look = p + lam * z
    R0 = roll_free_rotation(p, look)
    x_in_0 = R0.T @ R[:, 0]  # the optical x axis in the roll-free frame: (cos roll, sin roll, 0)
    return look, float(math.atan2(x_in_0[1], x_in_0[0]))


def camera_yaml(T_world_optical: np.ndarray, K: np.ndarray, width: int, height: int, frame_id: str) -> dict:
    """The ``camera`` mapping of ``tabletop.yaml`` for this pose and intrinsics (plain floats, m, rad, px)."""
    look, roll = look_at_and_roll(T_world_optical)
    r6 = lambda v: [round(float(x), 6) for x in v]  # noqa: E731 (µm, µrad: below what a calibration resolves)
    return {"position": r6(T_world_optical[:3, 3]), "look_at": r6(look), "roll": round(roll, 6),
            "width": int(width), "height": int(height), "fx": float(K[0, 0]), "fy": float(K[1, 1]),
            "cx": float(K[0, 2]), "cy": float(K[1, 2]), "frame_id": str(frame_id)}


def pose_difference(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """``(position mm, rotation deg)`` between two 4x4 poses."""
    dR = T_a[:3, :3].T @ T_b[:3, :3]
    ang = math.acos(max(-1.0, min(1.0, 0.5 * (float(np.trace(dR)) - 1.0))))
    return 1e3 * float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), math.degrees(ang)
