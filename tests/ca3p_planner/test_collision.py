"""Convex polygon and disc geometry checked against hand-computed distances and contacts."""

import math

import numpy as np
import pytest

from ca3p_msgs_py import geometry as g
from ca3p_planner import collision as col

SQ = g.box_vertices(0.1, 0.1)  # 10 cm square centred at 0


def test_penetration_and_direction_match_shared_geometry():
    q = SQ + [0.08, 0.01]  # overlaps by 2 cm along x, 9 cm along y
    depth, direction = col.sat_penetration(SQ, q)
    assert depth == pytest.approx(0.02) and depth == pytest.approx(g.penetration_depth(SQ, q))
    assert direction == pytest.approx([1.0, 0.0])  # move q along +x to separate
    depth, direction = col.sat_penetration(q, SQ)
    assert direction == pytest.approx([-1.0, 0.0])
    depth, _ = col.sat_penetration(SQ, SQ + [0.13, 0.0])
    assert depth == pytest.approx(-0.03)


def test_translating_out_along_mtv_separates():
    rng = np.random.default_rng(3)
    for _ in range(50):
        pose = (rng.uniform(-0.08, 0.08), rng.uniform(-0.08, 0.08), rng.uniform(-np.pi, np.pi))
        q = g.transform(g.box_vertices(0.07, 0.12), pose)
        depth, direction = col.sat_penetration(SQ, q)
        if depth <= 0:
            continue
        moved = q + depth * direction
        assert g.penetration_depth(SQ, moved) == pytest.approx(0.0, abs=1e-12)
        assert col.polygon_distance(SQ, moved) == pytest.approx(0.0, abs=1e-12)


def test_exact_distance_vertex_to_vertex_and_edge():
    assert col.polygon_distance(SQ, SQ + [0.13, 0.04]) == pytest.approx(0.03)  # edge-edge gap
    assert col.polygon_distance(SQ, SQ + [0.13, 0.14]) == pytest.approx(0.05)  # corner-corner: 3-4-5
    diamond = g.transform(SQ, (0.0, 0.0, math.pi / 4))
    # diamond's vertex at +x is at 0.05*sqrt(2); a square 2 cm beyond it
    q = SQ + [0.05 * math.sqrt(2) + 0.02 + 0.05, 0.0]
    assert col.polygon_distance(diamond, q) == pytest.approx(0.02)
    assert col.polygon_distance(diamond, diamond + [0.01, 0.0]) < 0


def test_batched_distances_equal_one_by_one_and_padding():
    tri = np.array([[0.0, 0.0], [0.05, 0.0], [0.0, 0.05]])
    polys = [SQ + [0.2, 0.0], tri + [0.0, 0.09], g.transform(SQ, (0.03, -0.04, 0.3))]
    stack = col.pad_polygons(polys)
    assert stack.shape == (3, 4, 2)
    batched = col.polygon_distance(SQ[None], stack)
    single = [float(col.polygon_distance(SQ, p)) for p in polys]
    assert batched == pytest.approx(single)
    assert single[0] == pytest.approx(0.1) and single[1] == pytest.approx(0.04)
    assert single[2] < 0


def test_disc_polygon_distance():
    r = 0.0075
    assert col.disc_polygon_distance([0.06, 0.0], r, SQ) == pytest.approx(0.01 - r)
    assert col.disc_polygon_distance([0.06, 0.06], r, SQ) == pytest.approx(math.hypot(0.01, 0.01) - r)
    assert col.disc_polygon_distance([0.01, 0.0], r, SQ) == pytest.approx(-0.04 - r)
    many = col.disc_polygon_distance(np.array([0.06, 0.0]), r, col.pad_polygons([SQ, SQ + [0.1, 0.0]]))
    assert many == pytest.approx([0.01 - r, -0.01 - r])  # the second holds the centre 1 cm deep


def test_bounding_circles_hold_the_polygons():
    polys = col.pad_polygons([SQ + [0.3, 0.1], g.box_vertices(0.07, 0.12)])
    c, r = col.bounding_circles(polys)
    assert c[0] == pytest.approx([0.3, 0.1]) and r[0] == pytest.approx(0.05 * math.sqrt(2))
    assert r[1] == pytest.approx(math.hypot(0.035, 0.06))


def test_first_contact_time_of_translating_and_rotating_square():
    path = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])  # slides 10 cm along +x
    wall = (SQ + [0.15, 0.0])[None]  # its face at x = 0.1, 5 cm ahead of the square's front
    t, pose = col.first_contact(SQ, path, wall)
    assert t[0] == pytest.approx(0.5, abs=1e-3) and pose[0] == pytest.approx([0.05, 0.0, 0.0], abs=1e-4)
    t, _ = col.first_contact(SQ, path, (SQ + [0.4, 0.0])[None])
    assert np.isnan(t[0])
    t, _ = col.first_contact(SQ, path, (SQ + [0.1, 0.0])[None])
    assert t[0] == 0.0
    # rotating in place by 45 degrees: the corner reaches 0.05*sqrt(2) = 70.7 mm
    spin = np.array([[0.0, 0.0, a] for a in np.linspace(0.0, math.pi / 4, 6)])
    wall = (g.box_vertices(0.02, 0.3) + [0.07 + 0.01, 0.0])[None]  # its face at x = 0.07
    t, pose = col.first_contact(SQ, spin, wall)
    # corner at x = 0.05 (cos a + sin a) = 0.07 -> a = pi/4 - acos(0.07 / (0.05 sqrt 2))
    a = math.pi / 4 - math.acos(0.07 / (0.05 * math.sqrt(2)))
    assert pose[0, 2] == pytest.approx(a, abs=1e-3)
    assert t[0] == pytest.approx(a / (math.pi / 4), abs=2e-3)
    t, pose = col.first_contact(SQ, spin, wall, tol=1e-10)  # just touching, to 0.1 nm
    assert -1e-10 < col.polygon_distance(g.transform(SQ, pose[0]), wall[0]) <= 0.0
    assert pose[0, 2] == pytest.approx(a, abs=1e-7)


def test_vertex_edge_contact_point():
    diamond = g.transform(SQ, (0.0, 0.0, math.pi / 4))
    q = SQ + [0.05 * math.sqrt(2) + 0.05 + 0.001, 0.01]
    man = col.contact_manifold(diamond, q)
    assert man.kind == "vertex_edge"
    assert man.points == pytest.approx(np.array([[0.05 * math.sqrt(2), 0.0]]))  # the diamond's vertex
    assert man.normal == pytest.approx([1.0, 0.0])  # the square's edge normal, pointing from p to q
    assert man.gaps == pytest.approx([0.001])


def test_edge_edge_contact_gives_clipped_segment_ends():
    q = SQ + [0.1005, 0.03]  # face to face, shifted up by 3 cm: overlap y in [-0.02, 0.05]
    man = col.contact_manifold(SQ, q)
    assert man.kind == "edge_edge"
    assert sorted(man.points[:, 1]) == pytest.approx([-0.02, 0.05])
    assert man.points[:, 0] == pytest.approx([0.0505, 0.0505])
    assert man.normal == pytest.approx([1.0, 0.0]) and man.gaps == pytest.approx([0.0005, 0.0005])
    # within the 0.1 rad parallel tolerance still two points; beyond it one vertex
    tilted = g.transform(SQ, (0.1005 + 0.003, 0.0, 0.05))
    assert col.contact_manifold(SQ, tilted).kind == "edge_edge"
    tilted = g.transform(SQ, (0.1005 + 0.01, 0.0, 0.2))
    assert col.contact_manifold(SQ, tilted).kind == "vertex_edge"
    # swapped order: the normal still points from the first polygon to the second
    assert col.contact_manifold(q, SQ).normal == pytest.approx([-1.0, 0.0])


def test_swept_contact_normal_overlap_and_broadphase():
    path = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.1, 0.0, 0.0]])
    hit = col.swept_contact(SQ, path, SQ + [0.16, 0.03])  # face at x = 0.11: touches after 6 cm of 10
    assert hit.t == pytest.approx(0.6, abs=1e-6) and hit.pose == pytest.approx([0.06, 0.0, 0.0], abs=1e-7)
    assert hit.manifold.normal == pytest.approx([1.0, 0.0]) and hit.manifold.kind == "edge_edge"
    assert col.swept_contact(SQ, path, SQ + [0.3, 0.0]) is None
    stack = col.pad_polygons([SQ + [0.09, 0.0], SQ + [0.1, 0.0], SQ + [0.0, 0.3]])
    assert list(col.overlaps(SQ[None], stack)) == [True, False, False]  # touching is not overlapping
    centres, radii = col.bounding_circles(stack)
    assert list(col.circles_near(np.zeros(2), 0.05 * math.sqrt(2), centres, radii)) == [0, 1]
    # many points at once: the origin meets circles 0 and 1, a point at (0, 0.3) only circle 2
    i, j = col.circle_pairs_near(np.array([[0.0, 0.0], [0.0, 0.3]]), 0.05 * math.sqrt(2), centres, radii)
    assert list(zip(i.tolist(), j.tolist())) == [(0, 0), (0, 1), (1, 2)]


def test_separated_corners_give_the_normal_joining_the_nearest_points():
    # a square whose corner sits 1 mm + 2 mm diagonally off SQ's (+x, +y) corner: no edge faces the other
    # body, so the normal is the corner-to-corner direction (docs/step_model.md), not an edge normal
    rot = g.box_vertices(0.1, 0.1) @ np.array([[math.cos(0.3), math.sin(0.3)], [-math.sin(0.3), math.cos(0.3)]])
    q = rot - rot[np.argmin(rot[:, 0] + rot[:, 1])] + [0.051, 0.052]
    man = col.contact_manifold(SQ, q)
    assert man.kind == "vertex_vertex"
    assert man.gaps[0] == pytest.approx(math.hypot(0.001, 0.002), abs=1e-9)
    assert man.normal == pytest.approx(np.array([1.0, 2.0]) / math.sqrt(5.0))
    assert col.polygon_distance(SQ[None], q[None])[0] == pytest.approx(man.gaps[0])
