"""Random cluttered scenes for benchmarks beyond the paper's five: ``ca3p-scene random``.

A random scene is the clutter-growth benchmark's layout: the target goes from the bottom of the
workspace to the top through a band of K boxes. Poses are ``(x, y, theta)`` in ``world`` (m, m, rad).

- target start ``(U(0.12, 0.38), 0.075, pi/2)``, goal ``(U(0.10, 0.40), U(0.41, 0.43), one of 0, pi/4, pi/2)``;
- K boxes, sides ``U(0.04, 0.10)`` m each, centre x ``U(0.05, 0.45)``, y ``U(0.16, 0.36)``, yaw
  ``U(-pi, pi)``; each wholly inside the workspace, at least :data:`BOX_GAP` from every other box and
  from the target's start and goal footprints grown by :data:`TARGET_CLEARANCE` (so at least
  ``BOX_GAP + TARGET_CLEARANCE`` from the footprints themselves);
- ``round(F * K)`` of them fixed (halves rounded up: F = 0.5 with K = 5 gives 3), the rest movable;
- everything else as in :data:`TEMPLATE_SCENE`: workspace, friction, object height, the target body,
  goal tolerances; the boxes take their height and mass from its first obstacle, are named ``box_1``
  ... and get marker ids counting up from that obstacle's.

Boxes are placed one at a time by rejection sampling: each candidate is a fresh draw of sides and
pose, taken when it fits, so in a crowded scene the boxes that fit are smaller on average than those
drawn (mean area about 0.0044 m^2 at 6 boxes and 0.0036 m^2 at 12, against 0.0049 m^2 drawn). After
:data:`TRIES_PER_BOX` candidates in a row that do not fit, the scene starts again (new target poses,
no boxes); :data:`MAX_ATTEMPTS` candidates in all end in a :class:`PlacementError`. Up to 12 boxes
placed for every seed tried, 13 for most, 14 for few. A scene is a function of
``(boxes, fixed_fraction, seed)`` alone (numpy ``Generator`` seeded explicitly); the layout does not
depend on ``fixed_fraction``, so the same seed with a larger F fixes more of the same boxes.
Pure: no ROS, no file writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import geometry
from .scene import FIXED, MOVABLE, Body, Scene, Shape
from .scene_io import MARKER_IDS, load_scene, scene_from_dict, scene_to_dict

#: The shipped scene whose workspace, friction, heights, masses, target, tolerances and marker ids are reused.
TEMPLATE_SCENE = "paper_scene0"
#: Target start x range (m); y and yaw fixed: the target starts lying across the bottom edge.
TARGET_START_X = (0.12, 0.38)
TARGET_START_Y = 0.075
TARGET_START_THETA = math.pi / 2
#: Goal x and y ranges (m) and the yaw choices (rad): the goal lies across the top edge.
GOAL_X = (0.10, 0.40)
GOAL_Y = (0.41, 0.43)
GOAL_THETAS = (0.0, math.pi / 4, math.pi / 2)
#: Box side range (m), each side drawn on its own: from small blocks to the target's own size.
BOX_SIDE = (0.04, 0.10)
#: Box centre ranges (m): the band between the target's start and its goal.
BOX_X = (0.05, 0.45)
BOX_Y = (0.16, 0.36)
#: Least gap (m) between boxes, and between a box and the grown target footprints: no two bodies start in
#: contact, so a push moves one body before it reaches the next.
BOX_GAP = 0.012
#: Growth (m) of the target's start and goal footprints that the boxes keep BOX_GAP from.
TARGET_CLEARANCE = 0.010
#: Candidates in a row that do not fit before the scene starts again: enough for the last box of 12 to find its gap.
TRIES_PER_BOX = 4_096
#: Candidates in all before a scene is given up: a few restarts at 12 boxes, a few seconds of work.
MAX_ATTEMPTS = 100_000
#: Candidates drawn and checked at once (numpy over the batch): the per-call overhead shared by many.
BATCH = 256
#: Decimals kept of every drawn value (micrometres, microradians), as in the paper scenes' files; the
#: checks run on the rounded values, the ones the file holds.
DECIMALS = 6


class PlacementError(ValueError):
    """The boxes asked for could not all be placed within :data:`MAX_ATTEMPTS` draws."""

    def __init__(self, boxes: int, attempts: int, most_placed: int):
        self.boxes, self.attempts, self.most_placed = boxes, attempts, most_placed
        super().__init__(f"cannot place {boxes} boxes: {attempts} attempts gave at most {most_placed} boxes "
                         f"{BOX_GAP * 1000:.0f} mm apart and clear of the target's footprints; ask for fewer boxes")


@dataclass(frozen=True)
class RandomSceneSpec:
    """What makes one random scene: box count, fraction of them fixed (0-1) and seed (>= 0)."""

    boxes: int
    fixed_fraction: float = 0.0  # all movable: the clutter-growth benchmark's setting
    seed: int = 1

    def __post_init__(self):
        if isinstance(self.boxes, bool) or not isinstance(self.boxes, int) or self.boxes < 0:
            raise ValueError(f"boxes must be an integer >= 0, got {self.boxes!r}")
        if not 0.0 <= self.fixed_fraction <= 1.0:
            raise ValueError(f"fixed_fraction must be in [0, 1], got {self.fixed_fraction!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")

    @property
    def fixed(self) -> int:
        """Number of fixed boxes: F * K rounded, halves up."""
        return math.floor(self.fixed_fraction * self.boxes + 0.5)

    @property
    def name(self) -> str:
        """The scene's name and file stem, e.g. ``random_b06_f0.00_s0001``: sorts by K, F, seed."""
        return f"random_b{self.boxes:02d}_f{self.fixed_fraction:.2f}_s{self.seed:04d}"


def specs(boxes: int, fixed_fraction: float, seed: int, count: int) -> list[RandomSceneSpec]:
    """The ``count`` scenes of one ``ca3p-scene random`` run: scene i has seed ``seed + i``."""
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    return [RandomSceneSpec(boxes, fixed_fraction, seed + i) for i in range(count)]


def max_boxes(template: Scene) -> int:
    """Most boxes a scene can hold by marker ids: they count up from the template's first obstacle id."""
    return MARKER_IDS.stop - _first_box_marker(template)


def random_scene(spec: RandomSceneSpec, template: Scene | None = None) -> Scene:
    """The random scene of ``spec``, checked as :func:`~ca3p_msgs_py.scene_io.load_scene` checks a file.

    Raises :class:`PlacementError` when the boxes do not fit, and ``ValueError`` when the template's
    marker ids cannot number them.
    """
    template = load_scene(TEMPLATE_SCENE) if template is None else template
    layout_seed, fixed_seed = np.random.SeedSequence([spec.seed, spec.boxes]).spawn(2)
    start, goal, boxes = _layout(spec.boxes, template, np.random.default_rng(layout_seed))
    if spec.boxes > max_boxes(template):  # far beyond what fits the band: kept for another template
        raise ValueError(f"boxes must be at most {max_boxes(template)} (marker ids "
                         f"{_first_box_marker(template)}-{MARKER_IDS.stop - 1}), got {spec.boxes}")
    fixed = set(np.random.default_rng(fixed_seed).permutation(spec.boxes)[:spec.fixed].tolist())
    like = template.obstacles[0]
    first_id = _first_box_marker(template)
    obstacles = tuple(Body(f"box_{i + 1}", FIXED if i in fixed else MOVABLE, Shape.box(a, b), pose, first_id + i,
                           like.height, like.mass) for i, (a, b, pose) in enumerate(boxes))
    scene = replace(template, name=spec.name, target=template.target.with_pose(start),
                    goal=replace(template.goal, pose=goal), obstacles=obstacles,
                    description=f"Random clutter: {spec.boxes} boxes ({spec.fixed} fixed), seed {spec.seed}; "
                                f"made by ca3p-scene random from {template.name}.",
                    extras={"x-random": {"boxes": spec.boxes, "fixed_fraction": spec.fixed_fraction,
                                         "seed": spec.seed, "template": template.name}})
    return scene_from_dict(scene_to_dict(scene), source=spec.name, name=spec.name)


def _first_box_marker(template: Scene) -> int:
    """The boxes' marker ids count up from the template's first obstacle's (2 in the paper scenes)."""
    return template.obstacles[0].marker_id


def _uniform(rng: np.random.Generator, lo_hi, size: int | None = None):
    """Uniform draws on ``lo_hi`` kept to :data:`DECIMALS` decimals (a float, or an array of ``size``)."""
    v = np.round(rng.uniform(*lo_hi, size=size), DECIMALS)
    return float(v) if size is None else v


def _layout(n: int, template: Scene, rng: np.random.Generator):
    """Target start, goal and ``n`` boxes ``(a, b, pose)`` by rejection sampling; see the module docstring.

    Candidate boxes (sides and pose) are drawn :data:`BATCH` at a time and checked together; the
    first that fits is taken, and every candidate up to it counts as an attempt.
    """
    attempts = most = 0
    while attempts < MAX_ATTEMPTS:
        start = (_uniform(rng, TARGET_START_X), TARGET_START_Y, round(TARGET_START_THETA, DECIMALS))
        goal = (_uniform(rng, GOAL_X), _uniform(rng, GOAL_Y),
                round(GOAL_THETAS[int(rng.integers(len(GOAL_THETAS)))], DECIMALS))
        room = _Room(template, [template.target.polygon(start), template.target.polygon(goal)])
        placed: list[tuple[float, float, tuple[float, float, float]]] = []
        misses = 0
        while len(placed) < n and misses < TRIES_PER_BOX and attempts < MAX_ATTEMPTS:
            sides = np.stack([_uniform(rng, BOX_SIDE, BATCH), _uniform(rng, BOX_SIDE, BATCH)], axis=1)
            poses = np.stack([_uniform(rng, BOX_X, BATCH), _uniform(rng, BOX_Y, BATCH),
                              _uniform(rng, (-math.pi, math.pi), BATCH)], axis=1)
            ok = room.fitting(sides, poses)
            taken = min(BATCH, MAX_ATTEMPTS - attempts, TRIES_PER_BOX - misses)
            if len(ok) and ok[0] < taken:
                k = int(ok[0])
                attempts += k + 1
                a, b, pose = float(sides[k, 0]), float(sides[k, 1]), tuple(float(v) for v in poses[k])
                placed.append((a, b, pose))
                room.add(geometry.transform(geometry.box_vertices(a, b), pose))
                misses = 0
            else:
                attempts += taken
                misses += taken
        most = max(most, len(placed))
        if len(placed) == n:
            return start, goal, placed
    raise PlacementError(n, attempts, most)


class _Room:
    """The bodies placed so far (world polygons) and the gap each must keep from a new box."""

    def __init__(self, template: Scene, target_footprints: list[np.ndarray]):
        self.workspace = template.workspace_x, template.workspace_y
        self.polygons: list[np.ndarray] = []
        self.gaps: list[float] = []
        for footprint in target_footprints:
            self.add(footprint, BOX_GAP + TARGET_CLEARANCE)

    def add(self, polygon: np.ndarray, gap: float = BOX_GAP) -> None:
        self.polygons.append(polygon)
        self.gaps.append(gap)

    def fitting(self, sides: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """Indices, ascending, of the candidate boxes (``sides`` ``(B, 2)`` m, ``poses`` ``(B, 3)``) that fit:
        inside the workspace, then clear of every body whose bounding circle is near (exact distance)."""
        ha, hb = sides[:, 0:1] / 2.0, sides[:, 1:2] / 2.0
        x, y = np.hstack([ha, ha, -ha, -ha]), np.hstack([-hb, hb, hb, -hb])  # geometry.box_vertices' order
        c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
        polys = np.stack([c * x - s * y + poses[:, 0:1], s * x + c * y + poses[:, 1:2]], axis=-1)  # (B, 4, 2)
        inside = geometry.point_in_box(polys.reshape(-1, 2), *self.workspace).reshape(len(poses), 4).all(axis=1)
        cand = np.flatnonzero(inside)
        others, gaps = np.array(self.polygons), np.array(self.gaps)
        centres = others.mean(axis=1)
        radii = np.linalg.norm(others - centres[:, None], axis=-1).max(axis=1)
        reach = np.hypot(ha[cand, 0], hb[cand, 0])[:, None] + (radii + gaps)[None]
        near_c, near_o = np.nonzero(np.linalg.norm(poses[cand, None, :2] - centres[None], axis=-1) < reach)
        too_close = geometry.polygon_distances(polys[cand[near_c]], others[near_o]) < gaps[near_o]
        blocked = np.zeros(len(cand), bool)
        blocked[near_c[too_close]] = True
        return cand[~blocked]
