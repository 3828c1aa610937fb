"""``ca3p-scene random``: every file it writes loads, keeps the layout rules of issue 20 item 6, and is the same
file for the same K, F and seed.

The layout rules are written here again as numbers (not read from the generator) and the gaps are measured
with a distance of the test's own (segment against segment), so a wrong constant or a wrong distance in the
generator fails the test.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ca3p_msgs_py.random_scenes import RandomSceneSpec, random_scene
from ca3p_msgs_py.scene_io import load_scene

BIN = Path(sys.executable).parent
#: The layout of issue 20 item 6 (m, rad).
WORKSPACE = (0.0, 0.5)
TARGET_SIZE = (0.07, 0.12)
START_X, START_Y, START_THETA = (0.12, 0.38), 0.075, math.pi / 2
GOAL_X, GOAL_Y, GOAL_THETAS = (0.10, 0.40), (0.41, 0.43), (0.0, math.pi / 4, math.pi / 2)
SIDE, BOX_X, BOX_Y = (0.04, 0.10), (0.05, 0.45), (0.16, 0.36)
GAP, GROWTH = 0.012, 0.010
#: Values are written to 6 decimals: a drawn value may sit this far outside its range's open ends.
ROUNDING = 0.5e-6


def run(*args) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "ca3p-scene"), *map(str, args)], capture_output=True, text=True, timeout=300)


def corners(size, pose) -> np.ndarray:
    """World corners, counter-clockwise, of an ``a`` x ``b`` box at ``pose``; written apart from the package's."""
    a, b = size
    x, y, t = pose
    local = [(a / 2, -b / 2), (a / 2, b / 2), (-a / 2, b / 2), (-a / 2, -b / 2)]
    return np.array([(x + u * math.cos(t) - v * math.sin(t), y + u * math.sin(t) + v * math.cos(t)) for u, v in local])


def point_segment(p, a, b) -> float:
    ab, ap = b - a, p - a
    t = min(1.0, max(0.0, float(ap @ ab) / float(ab @ ab)))
    return float(np.linalg.norm(ap - t * ab))


def cross(o, a, b) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def segments_cross(a, b, c, d) -> bool:
    """Proper crossing (touching ends give a zero point-segment distance instead)."""
    return cross(a, b, c) * cross(a, b, d) < 0.0 and cross(c, d, a) * cross(c, d, b) < 0.0


def inside(p, poly) -> bool:
    return all(cross(poly[i], poly[(i + 1) % len(poly)], p) >= 0.0 for i in range(len(poly)))


def distance(p, q) -> float:
    """Distance (m) between two convex polygons; 0 when they touch or overlap."""
    if any(inside(v, q) for v in p) or any(inside(v, p) for v in q):
        return 0.0
    best = math.inf
    for i in range(len(p)):
        a, b = p[i], p[(i + 1) % len(p)]
        for j in range(len(q)):
            c, d = q[j], q[(j + 1) % len(q)]
            if segments_cross(a, b, c, d):
                return 0.0
            best = min(best, point_segment(a, c, d), point_segment(b, c, d), point_segment(c, a, b),
                       point_segment(d, a, b))
    return best


def test_independent_distance_of_the_test():
    sq = corners((0.1, 0.1), (0, 0, 0))
    assert distance(sq, corners((0.1, 0.1), (0.15, 0, 0))) == pytest.approx(0.05)
    assert distance(sq, corners((0.1, 0.1), (0.15, 0.15, 0))) == pytest.approx(0.05 * math.sqrt(2))
    assert distance(sq, corners((0.02, 0.02), (0.01, 0, 0.3))) == 0.0  # inside
    assert distance(sq, corners((0.1, 0.1), (0.09, 0.0, 0))) == 0.0


def within(value, lo_hi) -> bool:
    return lo_hi[0] - ROUNDING <= value <= lo_hi[1] + ROUNDING


def check_layout(scene) -> None:
    """Every rule of the layout on one loaded scene."""
    paper = load_scene("paper_scene0")
    assert (scene.workspace_x, scene.workspace_y) == (WORKSPACE, WORKSPACE)
    assert scene.friction == paper.friction and scene.object_height == paper.object_height
    assert scene.goal.tolerance == paper.goal.tolerance
    assert scene.goal.execution_tolerance == paper.goal.execution_tolerance
    assert scene.target.shape.size == TARGET_SIZE and scene.target.marker_id == paper.target.marker_id
    sx, sy, st = scene.target.pose
    assert within(sx, START_X) and sy == START_Y and st == pytest.approx(START_THETA, abs=ROUNDING)
    gx, gy, gt = scene.goal.pose
    assert within(gx, GOAL_X) and within(gy, GOAL_Y)
    assert min(abs(gt - t) for t in GOAL_THETAS) <= ROUNDING, gt
    footprints = [corners(TARGET_SIZE, scene.target.pose), corners(TARGET_SIZE, scene.goal.pose)]
    boxes = []
    for i, b in enumerate(scene.obstacles):
        assert b.name == f"box_{i + 1}" and b.marker_id == paper.obstacles[0].marker_id + i
        assert b.height == paper.obstacles[0].height and b.mass == paper.obstacles[0].mass
        assert b.shape.kind == "box" and all(within(s, SIDE) for s in b.shape.size), b.shape.size
        assert within(b.pose[0], BOX_X) and within(b.pose[1], BOX_Y) and -math.pi <= b.pose[2] <= math.pi
        poly = corners(b.shape.size, b.pose)
        assert np.all((poly >= WORKSPACE[0]) & (poly <= WORKSPACE[1])), (b.name, poly)
        for f in footprints:
            assert distance(poly, f) >= GAP + GROWTH - 1e-9, (b.name, distance(poly, f))
        for name, other in boxes:
            assert distance(poly, other) >= GAP - 1e-9, (b.name, name, distance(poly, other))
        boxes.append((b.name, poly))


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("random")
    r = run("random", "--boxes", 6, "--fixed-fraction", 0.5, "--seed", 1, "--count", 4, "--out", out)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == [str(out / f"random_b06_f0.50_s{s:04d}.json") for s in range(1, 5)]
    return out


def test_every_file_written_loads_and_keeps_the_layout(written):
    files = sorted(written.glob("*.json"))
    assert [f.stem for f in files] == [f"random_b06_f0.50_s{s:04d}" for s in range(1, 5)]
    for f in files:
        scene = load_scene(f)
        assert scene.name == f.stem and len(scene.obstacles) == 6
        assert run("check", f).returncode == 0
        check_layout(scene)


@pytest.fixture(scope="module")
def crowded() -> list:
    """Four scenes of 12 boxes: the most the benchmark asks for, where the rules bind."""
    return [random_scene(RandomSceneSpec(12, 0.0, seed)) for seed in range(1, 5)]


@pytest.mark.parametrize("boxes, seeds", [(0, [1]), (3, range(10))])
def test_scenes_of_other_box_counts_keep_the_layout(boxes, seeds):
    for seed in seeds:
        scene = random_scene(RandomSceneSpec(boxes, 0.0, seed))
        assert len(scene.obstacles) == boxes and not scene.fixed_obstacles
        check_layout(scene)


def test_crowded_scenes_keep_the_layout_and_the_gaps_are_what_was_asked(crowded):
    box_gaps, footprint_gaps = [], []
    for scene in crowded:
        assert len(scene.obstacles) == 12
        check_layout(scene)
        polys = [corners(b.shape.size, b.pose) for b in scene.obstacles]
        footprints = [corners(TARGET_SIZE, scene.target.pose), corners(TARGET_SIZE, scene.goal.pose)]
        box_gaps += [distance(p, q) for i, p in enumerate(polys) for q in polys[:i]]
        footprint_gaps += [distance(p, f) for p in polys for f in footprints]
    # the rules bind: no wider margin than asked (a generator keeping 2 mm more would fail here)
    assert min(box_gaps) < GAP + 0.001 and min(footprint_gaps) < GAP + GROWTH + 0.002, (min(box_gaps),
                                                                                         min(footprint_gaps))


def test_the_same_seed_writes_the_same_bytes(written, tmp_path):
    r = run("random", "-k", 6, "-f", 0.5, "-s", 1, "-n", 4, "-o", tmp_path / "again")
    assert r.returncode == 0, r.stderr
    for f in sorted(written.glob("*.json")):
        assert (tmp_path / "again" / f.name).read_bytes() == f.read_bytes(), f.name
    r = run("random", "--boxes", 6, "--fixed-fraction", 0.5, "--seed", 3, "--out", tmp_path / "one")
    assert r.returncode == 0, r.stderr
    only = tmp_path / "one" / "random_b06_f0.50_s0003.json"
    assert only.read_bytes() == (written / only.name).read_bytes()  # scene i of a run is seed S + i alone
    assert only.read_bytes() != (written / "random_b06_f0.50_s0004.json").read_bytes()


@pytest.mark.parametrize("boxes, fraction, fixed", [(6, 0.5, 3), (5, 0.5, 3), (6, 0.0, 0), (6, 1.0, 6), (7, 0.3, 2)])
def test_fixed_fraction_is_rounded_half_up_and_keeps_the_layout(boxes, fraction, fixed):
    scene = random_scene(RandomSceneSpec(boxes, fraction, 4))
    assert len(scene.fixed_obstacles) == fixed and len(scene.movable_obstacles) == boxes - fixed
    all_movable = random_scene(RandomSceneSpec(boxes, 0.0, 4))
    assert scene.poses() == all_movable.poses()  # F picks which boxes are fixed, not where they are


def test_the_written_fixed_fraction(written):
    for f in sorted(written.glob("*.json")):
        assert len(load_scene(f).fixed_obstacles) == 3


def test_boxes_that_cannot_be_placed_exit_2_naming_k_and_the_attempts(tmp_path):
    r = run("random", "--boxes", 60, "--seed", 1, "--out", tmp_path / "none")
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert re.search(r"cannot place 60 boxes: \d+ attempts", r.stderr), r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert not (tmp_path / "none").exists()


@pytest.mark.parametrize("args", [["--boxes", -1], ["--boxes", 6, "--fixed-fraction", 1.5],
                                  ["--boxes", 6, "--count", 0], ["--boxes", 6, "--seed", -2], ["--boxes", 6]])
def test_a_bad_command_line_exits_2(tmp_path, args):
    r = run("random", *args, *(["--out", tmp_path] if args != ["--boxes", 6] else []))
    assert r.returncode == 2 and "usage: ca3p-scene random" in r.stderr, r.stderr


def test_help_documents_every_option_and_rule():
    r = run("random", "--help")
    assert r.returncode == 0
    text = " ".join(r.stdout.split())
    for option in ("--boxes K", "--fixed-fraction F", "--seed S", "--count N", "--out DIR"):
        assert option in text, option
    for rule in ("U(0.12, 0.38)", "y 0.075", "U(0.10, 0.40)", "U(0.41, 0.43)", "0, pi/4, pi/2", "U(0.04, 0.10)",
                 "U(0.05, 0.45)", "U(0.16, 0.36)", "12 mm", "grown by 10 mm", "round(F*K) fixed (halves up)",
                 "paper_scene0", "random_b06_f0.00_s0001.json", "byte for byte", "exit status", "2 when"):
        assert rule in text, rule
    assert "random" in run("--help").stdout
