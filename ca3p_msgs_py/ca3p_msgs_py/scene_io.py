"""Reader and writer of ``ca3p-scene/1`` files (JSON), with checks that name the field.

A file's stem is the scene's name. Shipped scenes (``paper_scene0`` ... ``paper_scene4`` and
``ur5_tabletop``) are addressed by name; anything else is a path. Unknown fields are errors,
except extension fields whose names start with ``x-`` or ``x_`` (kept on write).

:func:`load_scene` is the one reader of scene files: every way a file can be broken (not UTF-8,
not JSON, nested too deep, a number out of range, a body that breaks the checks) is a
:class:`SceneError` "FILE: field: message", never another exception.
"""

from __future__ import annotations

import difflib
import itertools
import json
import math
import re
from pathlib import Path

import numpy as np

from . import geometry
from .errors import SceneError
from .paths import DATA_DIR
from .scene import FIXED, MOVABLE, TARGET, Body, Friction, Goal, Scene, Shape, Tolerance
from .tolerances import FIXED_OVERLAP

FORMAT = "ca3p-scene/1"
#: The scene ``make demo`` runs: the UR5 tabletop modelled on the paper's robot experiment.
DEFAULT_SCENE = "ur5_tabletop"
MARKER_IDS = range(1, 50)

_TOP = {"format", "name", "description", "units", "workspace", "friction", "object_height", "target",
        "goal", "obstacles", "robot"}
_TOP_REQUIRED = {"workspace", "friction", "object_height", "target", "goal", "obstacles"}
_BODY = {"name", "shape", "pose", "marker_id", "movable", "height", "mass"}
_FRICTION = ("pusher_slider", "slider_obstacle", "object_table")
#: Every number of a scene lies within this magnitude (m, rad or dimensionless): far beyond any
#: tabletop, and small enough that sums, squares and areas of scene values stay finite.
MAX_MAGNITUDE = 1000.0
#: Body masses lie in (0, MAX_MASS] kg: anything a rod can push on a table, with room to spare.
MAX_MASS = 1000.0
#: JSON nesting deeper than this is refused: a scene needs 6 levels, and Python's parser recurses per level.
MAX_DEPTH = 64
#: A JSON string (skipped whole) or a bracket: the tokens that count the nesting depth.
_NESTING_TOKEN = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"|[\[\]{}]', re.DOTALL)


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
    """Load a shipped scene by name or any ``ca3p-scene/1`` file by path; raises ``SceneError`` only."""
    path = scene_path(name_or_path)
    return scene_from_dict(_read_json(path), source=str(path), name=path.stem)


def _read_json(path: Path):
    """The JSON value of a file; ``SceneError`` (field ``<file>``, ``<encoding>`` or ``<json>``) when unreadable.

    Integers too long to be exact floats are read as floats (``inf`` when out of range), so that the
    field checks name them instead of Python's 4300-digit limit or an ``OverflowError``.
    """
    src = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SceneError(src, "<file>", f"cannot read the file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line, col = _line_column(raw, exc.start, b"\n")
        raise SceneError(src, "<encoding>", f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at line {line}, "
                                            f"column {col}") from None
    depth = 0
    for token in _NESTING_TOKEN.finditer(text):
        c = token.group()
        depth += 1 if c in "[{" else -1 if c in "]}" else 0
        if depth > MAX_DEPTH:
            line, col = _line_column(text, token.start(), "\n")
            raise SceneError(src, "<json>", f"nested deeper than {MAX_DEPTH} levels at line {line}, column {col}")
    try:
        return json.loads(text, parse_int=_parse_int)
    except json.JSONDecodeError as exc:
        raise SceneError(src, "<json>", f"not valid JSON: {exc}") from None


def _parse_int(digits: str) -> int | float:
    """A JSON integer: exact up to 20 digits (beyond any scene value), else the nearest float or inf."""
    return int(digits) if len(digits) <= 20 else float(digits)


def _line_column(text, offset: int, newline) -> tuple[int, int]:
    """1-based line and column of ``offset`` in ``text`` (str or bytes)."""
    return text.count(newline, 0, offset) + 1, offset - (text.rfind(newline, 0, offset) + 1) + 1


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
        "workspace": {"x": list(scene.workspace_x), "y": list(scene.workspace_y),
                      **({"keep_obstacles_inside": True} if scene.keep_obstacles_inside else {})},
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
        self.diagonal = math.inf  # workspace diagonal (m), the largest size of a body; set once read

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

    def number(self, v, field: str, positive: bool = False, nonneg: bool = False,
               at_most: float = MAX_MAGNITUDE) -> float:
        """A finite number of magnitude at most ``at_most``, optionally positive or not negative."""
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(field, f"must be a number, got {json.dumps(v)}")
        try:
            v = float(v)
        except OverflowError:  # an int from a dict, not a file (the file reader gives such ints as floats)
            v = math.inf if v > 0 else -math.inf
        if math.isnan(v):
            self.fail(field, f"must be finite, got {v}")
        if positive and v <= 0.0:
            self.fail(field, f"must be positive, got {v}")
        if nonneg and v < 0.0:
            self.fail(field, f"must not be negative, got {v}")
        if abs(v) > at_most:  # inf too: a literal such as 1e400, or an integer of 400 digits
            scope = "" if positive or nonneg else " in magnitude"
            self.fail(field, f"must be at most {at_most:g}{scope}, got {v:g}")
        return v

    def vector(self, v, field: str, n: int | None = None) -> list[float]:
        if not isinstance(v, list) or (n is not None and len(v) != n):
            self.fail(field, f"must be a list of {n} numbers" if n else "must be a list")
        return [self.number(x, f"{field}[{i}]") for i, x in enumerate(v)]

    def size(self, v, field: str) -> float:
        """A positive length (m) at most the workspace diagonal."""
        v = self.number(v, field, positive=True)
        if v > self.diagonal + geometry.EPS:
            self.fail(field, f"must be at most the workspace diagonal {self.diagonal:.4g} m, got {v:g}")
        return v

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
            sf = _join(field, "size")
            a, b = self.vector(d["size"], sf, 2)
            if a <= 0 or b <= 0:
                self.fail(sf, f"box sides must be positive, got {[a, b]}")
            return Shape.box(self.size(a, f"{sf}[0]"), self.size(b, f"{sf}[1]"))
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
            extent = np.ptp(v, axis=0)
            if extent.max() > self.diagonal + geometry.EPS:
                self.fail(vf, f"the polygon spans {np.round(extent, 4).tolist()} m along body x and y: each must be "
                              f"at most the workspace diagonal {self.diagonal:.4g} m")
            return Shape.polygon(v)
        self.fail(_join(field, "type"), f"unknown shape type {kind!r} (expected 'box' or 'polygon')")

    def tolerance(self, d, field: str) -> Tolerance:
        self.obj(d, field, {"position", "angle"}, {"position", "angle"})
        return Tolerance(self.size(d["position"], _join(field, "position")),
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
        height = self.size(d.get("height", object_height), _join(field, "height"))
        mass = d.get("mass", default_mass if default_mass is not None else 1.0)
        mass = self.number(mass, _join(field, "mass"), positive=True, at_most=MAX_MASS)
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
    ws = r.obj(data["workspace"], "workspace", {"x", "y", "keep_obstacles_inside"}, {"x", "y"})
    wx, wy = r.interval(ws["x"], "workspace.x"), r.interval(ws["y"], "workspace.y")
    keep_inside = ws.get("keep_obstacles_inside", False)
    if not isinstance(keep_inside, bool):
        r.fail("workspace.keep_obstacles_inside", f"must be true or false, got {json.dumps(keep_inside)}")
    r.diagonal = math.hypot(wx[1] - wx[0], wy[1] - wy[0])
    fr = r.obj(data["friction"], "friction", set(_FRICTION), set(_FRICTION))
    friction = Friction(*(r.number(fr[k], f"friction.{k}", nonneg=True) for k in _FRICTION))
    object_height = r.size(data["object_height"], "object_height")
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
                  obstacles, description, base, extras, keep_inside)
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
    obstacles = scene.obstacles
    for i, j in itertools.combinations(range(len(obstacles)), 2):
        a, b = obstacles[i], obstacles[j]
        if FIXED not in (a.kind, b.kind) or not geometry.polygons_overlap(a.polygon(), b.polygon(),
                                                                          margin=FIXED_OVERLAP):
            continue
        k, other = (i, b) if a.kind == MOVABLE else (j, a)  # name the movable one, else the later one
        r.fail(f"obstacles[{k}].pose",
               f"the {obstacles[k].kind} obstacle {obstacles[k].name!r} overlaps the fixed obstacle {other.name!r}")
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
