"""The tabletop rig (``tabletop.yaml``): robot base, camera, ArUco markers. One loader for all."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .paths import DATA_DIR


@dataclass(frozen=True)
class CameraSpec:
    """A pinhole camera: optical frame pose in ``world`` and intrinsics (pixels)."""

    position: np.ndarray  # (3,) m, world
    look_at: np.ndarray  # (3,) m, world
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    frame_id: str

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def rotation_world_from_optical(self) -> np.ndarray:
        """3x3 rotation of the optical frame (z forward, x right, y down) in ``world``."""
        z = self.look_at - self.position
        z = z / np.linalg.norm(z)
        up = np.array([0.0, 0.0, 1.0])
        x = np.cross(z, up)  # image right
        if np.linalg.norm(x) < 1e-9:
            x = np.array([1.0, 0.0, 0.0])
        x = x / np.linalg.norm(x)
        y = np.cross(z, x)  # image down
        return np.stack([x, y, z], axis=1)


@dataclass(frozen=True)
class Tabletop:
    """The rig: robot base, rod, camera, ArUco dictionary and marker placement."""

    robot_base_pose: tuple[float, float, float]
    rod_diameter: float
    rod_length: float
    camera: CameraSpec
    dictionary: str
    body_marker_size: float
    reference_id: int
    reference_size: float
    reference_pose: tuple[float, float, float]

    def base_pose_for(self, scene) -> tuple[float, float, float]:
        """The UR5 base pose for ``scene``: its ``robot.base_pose`` if given, else the rig's."""
        return scene.robot_base_pose if scene.robot_base_pose is not None else self.robot_base_pose


def default_tabletop_path() -> Path:
    return Path(str(DATA_DIR / "tabletop.yaml"))


def load_tabletop(path: str | Path | None = None) -> Tabletop:
    """Load ``tabletop.yaml`` (the shipped one by default)."""
    p = Path(path) if path else default_tabletop_path()
    try:
        d = yaml.safe_load(p.read_text())
        cam = d["camera"]
        ar = d["aruco"]
        return Tabletop(
            robot_base_pose=tuple(float(v) for v in d["robot"]["base_pose"]),
            rod_diameter=float(d["robot"]["rod"]["diameter"]),
            rod_length=float(d["robot"]["rod"]["length"]),
            camera=CameraSpec(np.array(cam["position"], float), np.array(cam["look_at"], float), int(cam["width"]),
                              int(cam["height"]), float(cam["fx"]), float(cam["fy"]), float(cam["cx"]),
                              float(cam["cy"]), str(cam["frame_id"])),
            dictionary=str(ar["dictionary"]),
            body_marker_size=float(ar["body_marker_size"]),
            reference_id=int(ar["reference"]["id"]),
            reference_size=float(ar["reference"]["size"]),
            reference_pose=tuple(float(v) for v in ar["reference"]["pose"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{p}: malformed tabletop file: {exc!r}") from None
