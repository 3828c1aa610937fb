"""The scene model: the target, movable and fixed obstacles, the goal and the workspace.

All values are SI (m, rad, kg); poses are ``(x, y, theta)`` of a body frame in ``world``
(the table frame, z = 0 on the table top). Read and write files with
:mod:`ca3p_msgs_py.scene_io`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from . import geometry

#: Body kinds; they are also the ``ns`` of the scene-state markers.
TARGET, MOVABLE, FIXED = "target", "movable", "fixed"


@dataclass(frozen=True)
class Shape:
    """A convex footprint in the body frame: a box ``size = (a, b)`` or a polygon."""

    kind: str  # "box" or "polygon"
    vertices: np.ndarray  # (N, 2) counter-clockwise, body frame, m
    size: tuple[float, float] | None = None  # box only: a along body x, b along body y

    @staticmethod
    def box(a: float, b: float) -> Shape:
        return Shape("box", geometry.box_vertices(a, b), (float(a), float(b)))

    @staticmethod
    def polygon(vertices) -> Shape:
        return Shape("polygon", np.asarray(vertices, float))

    @cached_property
    def area(self) -> float:
        """Footprint area (m^2)."""
        return geometry.signed_area(self.vertices)

    @cached_property
    def centroid(self) -> np.ndarray:
        """Area centroid in the body frame (m): limit-surface centre, CoM and marker centre."""
        return geometry.area_centroid(self.vertices)

    @cached_property
    def limit_surface_c(self) -> float:
        """Limit-surface length c (m) about the centroid, uniform pressure."""
        return geometry.limit_surface_c(self.vertices)

    @cached_property
    def radius(self) -> float:
        """Largest distance of a vertex from the centroid (m)."""
        return float(np.max(np.linalg.norm(self.vertices - self.centroid, axis=1)))

    def to_dict(self) -> dict:
        if self.kind == "box":
            return {"type": "box", "size": [self.size[0], self.size[1]]}
        return {"type": "polygon", "vertices": self.vertices.tolist()}

    def __eq__(self, other) -> bool:  # arrays make the generated __eq__ ambiguous
        return (
            isinstance(other, Shape)
            and self.kind == other.kind
            and self.size == other.size
            and self.vertices.shape == other.vertices.shape
            and bool(np.allclose(self.vertices, other.vertices, atol=1e-12))
        )

    __hash__ = None


@dataclass(frozen=True)
class Body:
    """One body on the table. ``kind`` is ``target``, ``movable`` or ``fixed``."""

    name: str
    kind: str
    shape: Shape
    pose: tuple[float, float, float]  # body frame in world: m, m, rad
    marker_id: int  # ArUco id, 1-49
    height: float  # m
    mass: float  # kg

    @property
    def movable(self) -> bool:
        return self.kind != FIXED

    def polygon(self, pose=None) -> np.ndarray:
        """Footprint vertices in ``world`` at ``pose`` (default: the body's own pose)."""
        return geometry.transform(self.shape.vertices, self.pose if pose is None else pose)

    def centroid_world(self, pose=None) -> np.ndarray:
        """Area centroid in ``world`` (m)."""
        return geometry.transform(self.shape.centroid[None, :], self.pose if pose is None else pose)[0]

    def with_pose(self, pose) -> Body:
        return replace(self, pose=tuple(float(v) for v in pose))

    def to_dict(self, defaults: Scene | None = None) -> dict:
        d = {"name": self.name, "shape": self.shape.to_dict(), "pose": list(self.pose), "marker_id": self.marker_id}
        if self.kind != TARGET:
            d["movable"] = self.kind == MOVABLE
        d["height"] = self.height
        d["mass"] = self.mass
        return d


@dataclass(frozen=True)
class Tolerance:
    """A pose tolerance: position (m) and angle (rad)."""

    position: float
    angle: float

    def accepts(self, pose, goal) -> bool:
        """True when ``pose`` is within this tolerance of ``goal`` (angles wrapped)."""
        dp = float(np.hypot(pose[0] - goal[0], pose[1] - goal[1]))
        da = abs(float(geometry.wrap_angle(pose[2] - goal[2])))
        return dp <= self.position + 1e-12 and da <= self.angle + 1e-12


@dataclass(frozen=True)
class Goal:
    """Where the target must go: ``tolerance`` for plans, ``execution_tolerance`` for runs."""

    pose: tuple[float, float, float]
    tolerance: Tolerance
    execution_tolerance: Tolerance


@dataclass(frozen=True)
class Friction:
    """Coulomb friction coefficients (dimensionless)."""

    pusher_slider: float
    slider_obstacle: float
    object_table: float


@dataclass(frozen=True)
class Scene:
    """A ``ca3p-scene/1`` scene. Immutable: move bodies with :meth:`with_poses`."""

    name: str
    workspace_x: tuple[float, float]
    workspace_y: tuple[float, float]
    friction: Friction
    object_height: float
    target: Body
    goal: Goal
    obstacles: tuple[Body, ...]
    description: str = ""
    robot_base_pose: tuple[float, float, float] | None = None
    extras: dict = field(default_factory=dict)  # extension fields ("x-..."), kept on write
    #: ``workspace.keep_obstacles_inside``: no plan pushes a movable obstacle's footprint out of the workspace
    #: (default False: the table's edge, ``tabletop.yaml`` ``world.table``, is the only bound, as in the paper)
    keep_obstacles_inside: bool = False

    @property
    def bodies(self) -> tuple[Body, ...]:
        """The target first, then the obstacles in file order."""
        return (self.target, *self.obstacles)

    @property
    def movable_obstacles(self) -> tuple[Body, ...]:
        return tuple(b for b in self.obstacles if b.kind == MOVABLE)

    @property
    def fixed_obstacles(self) -> tuple[Body, ...]:
        return tuple(b for b in self.obstacles if b.kind == FIXED)

    def body(self, name: str) -> Body:
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(f"scene {self.name!r} has no body named {name!r}")

    def body_by_marker(self, marker_id: int) -> Body | None:
        for b in self.bodies:
            if b.marker_id == marker_id:
                return b
        return None

    def poses(self) -> dict[str, tuple[float, float, float]]:
        """Pose of every body by name."""
        return {b.name: b.pose for b in self.bodies}

    def with_poses(self, poses: dict) -> Scene:
        """A copy with the named bodies moved to new poses (others unchanged)."""
        unknown = set(poses) - {b.name for b in self.bodies}
        if unknown:
            raise KeyError(f"scene {self.name!r} has no bodies named {sorted(unknown)}")
        target = self.target.with_pose(poses[self.target.name]) if self.target.name in poses else self.target
        obstacles = tuple(b.with_pose(poses[b.name]) if b.name in poses else b for b in self.obstacles)
        return replace(self, target=target, obstacles=obstacles)

    def with_goal_pose(self, pose) -> Scene:
        return replace(self, goal=replace(self.goal, pose=tuple(float(v) for v in pose)))

    def in_workspace(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which world points ``(N, 2)`` lie in the workspace bounds shrunk by ``margin`` (m)."""
        return geometry.point_in_box(points, self.workspace_x, self.workspace_y, margin)
