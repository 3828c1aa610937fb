"""The tabletop rig (``tabletop.yaml``): robot base, rod, camera, ArUco markers. One loader for all.

Which file a process uses: the one named by the environment variable ``CA3P_TABLETOP``, else the shipped
one (:func:`active_tabletop_path`). The rod radius is used deep inside the model, the planner and the
validator, which read it once at import (:func:`active_rod_radius`); a node's ``tabletop_file`` parameter may
name another file for the rest of the rig, but not one with another rod (:func:`load_tabletop` refuses it),
so set ``CA3P_TABLETOP`` to change the rod (docs/contract.md "Tabletop").
"""

from __future__ import annotations

import functools
import math
import os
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
    roll: float = 0.0  # rad about the optical axis (0: image x parallel to the table; what a calibration measures)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def rotation_world_from_optical(self) -> np.ndarray:
        """3x3 rotation of the optical frame (z forward, x right, y down) in ``world``: z towards
        ``look_at``, then turned by ``roll`` about z from :func:`roll_free_rotation`."""
        c, s = np.cos(self.roll), np.sin(self.roll)
        return roll_free_rotation(self.position, self.look_at) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def roll_free_rotation(position: np.ndarray, look_at: np.ndarray) -> np.ndarray:
    """3x3 optical-frame rotation in ``world`` looking from ``position`` at ``look_at`` with the image
    x axis horizontal (parallel to the table): x = z x world up (world x if the camera looks straight down)."""
    z = np.asarray(look_at, float) - np.asarray(position, float)
    z = z / np.linalg.norm(z)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))  # image right
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)  # image down
    return np.stack([x, y, z], axis=1)


@dataclass(frozen=True)
class ReferenceMarker:
    """An ArUco marker fixed on the table top (z = 0) that defines ``world`` for the camera."""

    id: int
    size: float  # m, side of the black square
    pose: tuple[float, float, float]  # (x, y, yaw) of its centre and x axis in world (m, rad)


@dataclass(frozen=True)
class Tabletop:
    """The rig: robot base, rod, camera, ArUco dictionary and marker placement."""

    robot_base_pose: tuple[float, float, float]
    rod_diameter: float
    rod_length: float
    camera: CameraSpec
    dictionary: str
    body_marker_size: float
    references: tuple[ReferenceMarker, ...]  # at least one; ids outside the bodies' 1-49
    #: the table top's extent in ``world`` (m): ``x`` and ``y`` as (min, max); a body pushed past it falls
    table_x: tuple[float, float]
    table_y: tuple[float, float]

    @property
    def reference_ids(self) -> tuple[int, ...]:
        """The reference markers' ids."""
        return tuple(r.id for r in self.references)

    @property
    def rod_radius(self) -> float:
        """Rod radius (m)."""
        return 0.5 * self.rod_diameter

    def base_pose_for(self, scene) -> tuple[float, float, float]:
        """The UR5 base pose for ``scene``: its ``robot.base_pose`` if given, else the rig's."""
        return scene.robot_base_pose if scene.robot_base_pose is not None else self.robot_base_pose

    def obstacle_bounds(self, scene) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` (m, ``world``): where a movable obstacle's footprint of ``scene`` must
        stay: on the table, and inside the workspace too where the scene's ``workspace.keep_obstacles_inside``."""
        x0, x1, y0, y1 = (*self.table_x, *self.table_y)
        if scene.keep_obstacles_inside:
            x0, x1 = max(x0, scene.workspace_x[0]), min(x1, scene.workspace_x[1])
            y0, y1 = max(y0, scene.workspace_y[0]), min(y1, scene.workspace_y[1])
        return (x0, x1, y0, y1)


#: Environment variable naming the tabletop file of every component of a process and its children
#: (unset or empty: the shipped one); read when a process starts, so set it before.
TABLETOP_ENV = "CA3P_TABLETOP"


def default_tabletop_path() -> Path:
    """The shipped ``tabletop.yaml``."""
    return Path(str(DATA_DIR / "tabletop.yaml"))


def active_tabletop_path() -> Path:
    """The tabletop file this process uses: ``$CA3P_TABLETOP`` if set and not empty, else the shipped one."""
    return Path(os.environ.get(TABLETOP_ENV) or default_tabletop_path())


@functools.cache
def active_tabletop() -> Tabletop:
    """The active tabletop file (:func:`active_tabletop_path`), read once per process: the planner's and the
    validator's table extent (:meth:`Tabletop.obstacle_bounds`)."""
    return _read(active_tabletop_path())


@functools.cache
def active_rod_radius() -> float:
    """Rod radius (m) of the active tabletop file (:func:`active_tabletop_path`), read once per process: the
    one source of the model's, planner's, validator's, plan markers' and sim's rod."""
    return _read(active_tabletop_path()).rod_radius


def load_tabletop(path: str | Path | None = None) -> Tabletop:
    """Load a tabletop file (default: the active one, :func:`active_tabletop_path`).

    Raises ValueError for a malformed file, and for one whose rod differs from the active file's: the
    model and planner of this process use the active file's rod (set ``CA3P_TABLETOP`` to change it).
    """
    if not path:
        return _read(active_tabletop_path())
    tabletop = _read(Path(path))
    if abs(tabletop.rod_radius - active_rod_radius()) > 1e-12:
        raise ValueError(f"{path}: rod diameter {tabletop.rod_diameter} m differs from the "
                         f"{2.0 * active_rod_radius()} m of the active tabletop file {active_tabletop_path()}, "
                         f"which the model and the planner use; set {TABLETOP_ENV}={path} to use this file's rod")
    return tabletop


def _read(p: Path) -> Tabletop:
    """Parse the tabletop file ``p``."""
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
                              float(cam["cy"]), str(cam["frame_id"]), float(cam.get("roll", 0.0))),
            dictionary=str(ar["dictionary"]),
            body_marker_size=float(ar["body_marker_size"]),
            references=_references(ar),
            **_table(p, d),
        )
    except (KeyError, TypeError, ValueError) as exc:
        if str(exc).startswith(f"{p}: "):
            raise
        raise ValueError(f"{p}: malformed tabletop file: {exc!r}") from None


def _table(p: Path, d: dict) -> dict:
    """``table_x`` and ``table_y`` from the file's ``world.table``; a ValueError naming the field when bad."""
    world = d.get("world")
    table = world.get("table") if isinstance(world, dict) else None
    if not isinstance(table, dict) or set(table) != {"x", "y"}:
        raise ValueError(f"{p}: world.table: must be {{x: [min, max], y: [min, max]}} (m), got {table!r}")
    out = {}
    for axis in ("x", "y"):
        v = table[axis]
        ok = (isinstance(v, list) and len(v) == 2 and all(isinstance(e, (int, float)) and not isinstance(e, bool)
                                                          and math.isfinite(e) for e in v) and v[0] < v[1])
        if not ok:
            raise ValueError(f"{p}: world.table.{axis}: must be [min, max], finite numbers (m) with min < max, "
                             f"got {v!r}")
        out[f"table_{axis}"] = (float(v[0]), float(v[1]))
    return out


def _references(aruco: dict) -> tuple[ReferenceMarker, ...]:
    """``aruco.references`` (a list), or the single ``aruco.reference`` of older files; checked."""
    entries = aruco["references"] if "references" in aruco else [aruco["reference"]]
    if not entries:
        raise ValueError("aruco.references is empty: at least one reference marker is needed")
    out = tuple(ReferenceMarker(int(e["id"]), float(e["size"]), tuple(float(v) for v in e["pose"]))
                for e in entries)
    for r in out:
        if 1 <= r.id <= 49:
            raise ValueError(f"aruco.references: id {r.id} is in the bodies' range 1-49")
        if not r.size > 0.0 or len(r.pose) != 3:
            raise ValueError(f"aruco.references: marker {r.id} needs size > 0 and pose [x, y, yaw], "
                             f"got size {r.size}, pose {list(r.pose)}")
    ids = [r.id for r in out]
    if len(set(ids)) != len(ids):
        raise ValueError(f"aruco.references: ids {ids} are not unique")
    return out
