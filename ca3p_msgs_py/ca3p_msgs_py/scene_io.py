"""Reader and writer of ``ca3p-scene/1`` files (JSON), with checks that name the field.

A file's stem is the scene's name. Shipped scenes (``paper_scene0`` ... ``paper_scene4`` and
``ur5_tabletop``) are addressed by name; anything else is a path. Unknown fields are errors,
except extension fields whose names start with ``x-`` or ``x_`` (kept on write).
"""

from __future__ import annotations

import difflib
import json
import math
from pathlib import Path

import numpy as np

from . import geometry
from .errors import SceneError
from .paths import DATA_DIR
from .scene import FIXED, MOVABLE, TARGET, Body, Friction, Goal, Scene, Shape, Tolerance

FORMAT = "ca3p-scene/1"
#: The scene ``make demo`` runs: the UR5 tabletop modelled on the paper's robot experiment.
DEFAULT_SCENE = "ur5_tabletop"
MARKER_IDS = range(1, 50)

_TOP = {"format", "name", "description", "units", "workspace", "friction", "object_height", "target",
        "goal", "obstacles", "robot"}
_TOP_REQUIRED = {"workspace", "friction", "object_height", "target", "goal", "obstacles"}
_BODY = {"name", "shape", "pose", "marker_id", "movable", "height", "mass"}
_FRICTION = ("pusher_slider", "slider_obstacle", "object_table")


def shipped_scene_names() -> list[str]:
    """Names of the scenes shipped as package data."""
    root = DATA_DIR / "scenes"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".json"))


def scene_path(name_or_path: str | Path) -> Path:
    """Resolve a shipped scene name or a file path; raises ``SceneError`` when neither exists."""
    p = Path(name_or_path)
    if p.suffix == ".json" or p.exists() or "/" in str(name_or_path):
        if not p.is_file():
            raise SceneError(str(p), "<file>", "no such scene file")
        return p
    root = DATA_DIR / "scenes"
    candidate = root / f"{name_or_path}.json"
    if not candidate.is_file():
        names = shipped_scene_names()
        hint = difflib.get_close_matches(str(name_or_path), names, n=1)
        raise SceneError(str(name_or_path), "<name>", "unknown scene name"
                         + (f" (did you mean {hint[0]!r}?)" if hint else f"; shipped scenes: {', '.join(names)}"))
    return Path(str(candidate))


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a shipped scene by name or any ``ca3p-scene/1`` file by path."""
    path = scene_path(name_or_path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise SceneError(str(path), "<json>", f"not valid JSON: {exc}") from None
    return scene_from_dict(data, source=str(path), name=path.stem)


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write ``scene`` as a ``ca3p-scene/1`` file; the scene is checked first."""
    data = scene_to_dict(scene)
    scene_from_dict(data, source=str(path), name=Path(path).stem)  # refuse to write a broken scene
    Path(path).write_text(json.dumps(data, indent=2) + "\n")
    return Path(path)


def scene_to_dict(scene: Scene) -> dict:
    d = {
        "format": FORMAT,
        "name": scene.name,
        "description": scene.description,
        "units": "SI: metres, radians; poses are [x, y, theta] of the body frame in the world (table) frame",
        "workspace": {"x": list(scene.workspace_x), "y": list(scene.workspace_y)},
        "friction": {k: getattr(scene.friction, k) for k in _FRICTION},
        "object_height": scene.object_height,
        "target": scene.target.to_dict(),
        "goal": {
            "pose": list(scene.goal.pose),
            "tolerance": {"position": scene.goal.tolerance.position, "angle": scene.goal.tolerance.angle},
            "execution_tolerance": {"position": scene.goal.execution_tolerance.position,
                                    "angle": scene.goal.execution_tolerance.angle},
        },
        "obstacles": [b.to_dict() for b in scene.obstacles],
    }
    if scene.robot_base_pose is not None:
        d["robot"] = {"base_pose": list(scene.robot_base_pose)}
    d.update(scene.extras)
    return d


class _Reader:
    """Walks the JSON tree and raises ``SceneError`` naming the field at fault."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, message: str):
        raise SceneError(self.source, field, message)

    def obj(self, d, field: str, allowed: set, required: set) -> dict:
        if not isinstance(d, dict):
            self.fail(field or "<root>", f"must be an object, got {type(d).__name__}")
        for key in d:
            if key not in allowed and not str(key).startswith(("x-", "x_")):
                hint = difflib.get_close_matches(key, sorted(allowed), n=1)
                self.fail(_join(field, key), "unknown field" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        for key in sorted(required):
            if key not in d:
                self.fail(_join(field, key), "missing field")
        return d

    def number(self, v, field: str, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(field, f"must be a number, got {json.dumps(v)}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(field, f"must be finite, got {v}")
        if positive and v <= 0.0:
            self.fail(field, f"must be positive, got {v}")
        if nonneg and v < 0.0:
            self.fail(field, f"must not be negative, got {v}")
        return v

    def vector(self, v, field: str, n: int | None = None) -> list[float]:
        if not isinstance(v, list) or (n is not None and len(v) != n):
            self.fail(field, f"must be a list of {n} numbers" if n else "must be a list")
        return [self.number(x, f"{field}[{i}]") for i, x in enumerate(v)]

    def interval(self, v, field: str) -> tuple[float, float]:
        lo, hi = self.vector(v, field, 2)
        if not lo < hi:
            self.fail(field, f"lower bound {lo} must be below upper bound {hi}")
        return lo, hi

    def shape(self, d, field: str) -> Shape:
        if not isinstance(d, dict) or "type" not in d:
            self.fail(_join(field, "type"), "missing field")
        kind = d["type"]
        if kind == "box":
            self.obj(d, field, {"type", "size"}, {"type", "size"})
            a, b = self.vector(d["size"], _join(field, "size"), 2)
            if a <= 0 or b <= 0:
                self.fail(_join(field, "size"), f"box sides must be positive, got {[a, b]}")
            return Shape.box(a, b)
        if kind == "polygon":
            self.obj(d, field, {"type", "vertices"}, {"type", "vertices"})
            vf = _join(field, "vertices")
            verts = d["vertices"]
            if not isinstance(verts, list) or len(verts) < 3:
                self.fail(vf, "a polygon needs at least 3 vertices")
            v = np.array([self.vector(p, f"{vf}[{i}]", 2) for i, p in enumerate(verts)])
            if geometry.signed_area(v) <= 0:
                self.fail(vf, "vertices must be counter-clockwise (the signed area is not positive)")
            if not geometry.is_convex_ccw(v):
                self.fail(vf, "polygon must be convex, with no repeated or collinear vertices")
            return Shape.polygon(v)
        self.fail(_join(field, "type"), f"unknown shape type {kind!r} (expected 'box' or 'polygon')")

    def tolerance(self, d, field: str) -> Tolerance:
        self.obj(d, field, {"position", "angle"}, {"position", "angle"})
        return Tolerance(self.number(d["position"], _join(field, "position"), positive=True),
                         self.number(d["angle"], _join(field, "angle"), positive=True))

    def body(self, d, field: str, kind: str | None, object_height: float, default_mass: float | None) -> Body:
        required = {"name", "shape", "pose", "marker_id"} | ({"movable"} if kind is None else set())
        self.obj(d, field, _BODY - ({"movable"} if kind == TARGET else set()), required)
        name = d["name"]
        if not isinstance(name, str) or not name.strip() or "/" in name:
            self.fail(_join(field, "name"), f"must be a non-empty string without '/', got {json.dumps(name)}")
        if kind is None:
            if not isinstance(d["movable"], bool):
                self.fail(_join(field, "movable"), "must be true or false")
            kind = MOVABLE if d["movable"] else FIXED
        mid = d["marker_id"]
        if isinstance(mid, bool) or not isinstance(mid, int) or mid not in MARKER_IDS:
            self.fail(_join(field, "marker_id"), f"must be an integer in 1-49, got {json.dumps(mid)}")
        height = self.number(d.get("height", object_height), _join(field, "height"), positive=True)
        mass = d.get("mass", default_mass if default_mass is not None else 1.0)
        mass = self.number(mass, _join(field, "mass"), positive=True)
        pose = tuple(self.vector(d["pose"], _join(field, "pose"), 3))
        return Body(name, kind, self.shape(d["shape"], _join(field, "shape")), pose, mid, height, mass)


def _join(field: str, key) -> str:
    return f"{field}.{key}" if field else str(key)


def scene_from_dict(data: dict, source: str = "<dict>", name: str | None = None) -> Scene:
    """Build and check a scene from its JSON dictionary; raises ``SceneError``."""
    r = _Reader(source)
    r.obj(data, "", _TOP, _TOP_REQUIRED)
    if "format" in data and data["format"] != FORMAT:
        r.fail("format", f"unsupported format {data['format']!r} (expected {FORMAT!r})")
    ws = r.obj(data["workspace"], "workspace", {"x", "y"}, {"x", "y"})
    wx, wy = r.interval(ws["x"], "workspace.x"), r.interval(ws["y"], "workspace.y")
    fr = r.obj(data["friction"], "friction", set(_FRICTION), set(_FRICTION))
    friction = Friction(*(r.number(fr[k], f"friction.{k}", nonneg=True) for k in _FRICTION))
    object_height = r.number(data["object_height"], "object_height", positive=True)
    target = r.body(data["target"], "target", TARGET, object_height, None)
    if not isinstance(data["obstacles"], list):
        r.fail("obstacles", "must be a list")
    obstacles = tuple(r.body(o, f"obstacles[{i}]", None, object_height, target.mass)
                      for i, o in enumerate(data["obstacles"]))
    g = r.obj(data["goal"], "goal", {"pose", "tolerance", "execution_tolerance"},
              {"pose", "tolerance", "execution_tolerance"})
    goal = Goal(tuple(r.vector(g["pose"], "goal.pose", 3)), r.tolerance(g["tolerance"], "goal.tolerance"),
                r.tolerance(g["execution_tolerance"], "goal.execution_tolerance"))
    base = None
    if "robot" in data:
        rb = r.obj(data["robot"], "robot", {"base_pose"}, {"base_pose"})
        base = tuple(r.vector(rb["base_pose"], "robot.base_pose", 3))
    description = data.get("description", "")
    if not isinstance(description, str):
        r.fail("description", "must be a string")
    extras = {k: v for k, v in data.items() if str(k).startswith(("x-", "x_"))}
    scene = Scene(name or str(data.get("name", "scene")), wx, wy, friction, object_height, target, goal,
                  obstacles, description, base, extras)
    _check_consistency(r, scene)
    return scene


def _check_consistency(r: _Reader, scene: Scene) -> None:
    seen_ids: dict[int, str] = {}
    seen_names: set[str] = set()
    for i, b in enumerate(scene.bodies):
        field = "target" if i == 0 else f"obstacles[{i - 1}]"
        if b.marker_id in seen_ids:
            r.fail(f"{field}.marker_id", f"duplicate marker id {b.marker_id} (also used by {seen_ids[b.marker_id]!r})")
        seen_ids[b.marker_id] = b.name
        if b.name in seen_names:
            r.fail(f"{field}.name", f"duplicate body name {b.name!r}")
        seen_names.add(b.name)
    problem = target_placement_problem(scene, scene.target.pose, fixed_only=False)
    if problem:
        r.fail("target.pose", f"target start {problem}")
    problem = target_placement_problem(scene, scene.goal.pose, fixed_only=True)
    if problem:
        r.fail("goal.pose", f"goal {problem}")


def target_placement_problem(scene: Scene, pose, fixed_only: bool) -> str | None:
    """Why the target cannot stand at ``pose`` (None when it can).

    Checks: finite values, the whole footprint inside the workspace, no overlap with a fixed
    obstacle (and, unless ``fixed_only``, with any obstacle).
    """
    pose = np.asarray(pose, float)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        return f"{pose.tolist()} is not a finite [x, y, theta]"
    poly = scene.target.polygon(pose)
    outside = ~scene.in_workspace(poly)
    if outside.any():
        corner = poly[np.argmax(outside)]
        return (f"at {np.round(pose, 4).tolist()} puts the footprint outside the workspace "
                f"x {list(scene.workspace_x)}, "
                f"y {list(scene.workspace_y)} (corner at {np.round(corner, 4).tolist()})")
    for b in scene.obstacles:
        if fixed_only and b.kind != FIXED:
            continue
        if geometry.polygons_overlap(poly, b.polygon()):
            return f"at {np.round(pose, 4).tolist()} overlaps the {b.kind} obstacle {b.name!r}"
    return None
