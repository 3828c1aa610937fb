import math

import numpy as np
import pytest

from ca3p_msgs_py import geometry as g


@pytest.mark.parametrize("a,b,inv_c2", [(0.07, 0.12, 726.1), (0.06, 0.12, 789.3), (0.06, 0.06, 1897.7)])
def test_limit_surface_c_matches_reference_rectangles(a, b, inv_c2):
    c = g.limit_surface_c(g.box_vertices(a, b))
    assert 1.0 / c**2 == pytest.approx(inv_c2, abs=0.1)
    p, q = a / 2, b / 2
    d = math.hypot(p, q)
    closed = (2 * p * q * d + p**3 * math.log((q + d) / p) + q**3 * math.log((p + d) / q)) / (6 * p * q)
    assert c == pytest.approx(closed, rel=1e-12)


def test_limit_surface_c_of_polygon_against_monte_carlo():
    tri = np.array([[0.0, 0.0], [0.1, 0.0], [0.02, 0.07]])
    rng = np.random.default_rng(0)
    u = rng.random((400000, 2))
    flip = u.sum(axis=1) > 1
    u[flip] = 1 - u[flip]
    pts = tri[0] + u[:, :1] * (tri[1] - tri[0]) + u[:, 1:] * (tri[2] - tri[0])
    centroid = g.area_centroid(tri)
    mc = np.linalg.norm(pts - centroid, axis=1).mean()
    assert g.limit_surface_c(tri) == pytest.approx(mc, rel=2e-3)
    assert centroid == pytest.approx(tri.mean(axis=0))


def test_area_and_centroid_of_offset_polygon():
    sq = g.box_vertices(0.1, 0.2) + [0.3, -0.1]
    assert g.signed_area(sq) == pytest.approx(0.02)
    assert g.area_centroid(sq) == pytest.approx([0.3, -0.1])
    assert g.signed_area(sq[::-1]) == pytest.approx(-0.02)


def test_convexity():
    assert g.is_convex_ccw(g.box_vertices(1, 1))
    assert not g.is_convex_ccw(g.box_vertices(1, 1)[::-1])
    assert not g.is_convex_ccw(np.array([[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]]))
    assert not g.is_convex_ccw(np.array([[0, 0], [1, 0], [2, 0], [1, 1]]))  # collinear


def test_overlap_and_penetration():
    a = g.box_vertices(0.1, 0.1)
    b = a + [0.09, 0.0]
    assert g.penetration_depth(a, b) == pytest.approx(0.01)
    assert g.polygons_overlap(a, b)
    touching = a + [0.1, 0.0]
    assert not g.polygons_overlap(a, touching)
    rotated = g.transform(a, (0.0, 0.125, math.pi / 4))
    assert not g.polygons_overlap(a, rotated)  # corner 0.0707 below centre: gap 0.0043
    assert g.polygons_overlap(a, g.transform(a, (0.0, 0.115, math.pi / 4)))


def test_transform_round_trip():
    pts = np.array([[0.1, 0.2], [-0.3, 0.05]])
    pose = (0.4, -0.2, 2.1)
    assert g.inverse_transform(g.transform(pts, pose), pose) == pytest.approx(pts)
    assert g.wrap_angle(3 * math.pi) == pytest.approx(-math.pi)


def test_polygon_distance_exact_gap_and_depth():
    a = g.box_vertices(0.1, 0.1)
    assert g.polygon_distance(a, a + [0.15, 0.0]) == pytest.approx(0.05)  # edge to edge
    assert g.polygon_distance(a, a + [0.15, 0.15]) == pytest.approx(0.05 * math.sqrt(2))  # corner to corner
    # a corner against an edge: the SAT gap is only a lower bound there, the distance is exact
    diamond = g.transform(a, (0.0, 0.125, math.pi / 4))
    assert g.polygon_distance(a, diamond) == pytest.approx(0.125 - 0.05 - 0.05 * math.sqrt(2))
    assert g.polygon_distance(a, a + [0.09, 0.0]) == pytest.approx(-g.penetration_depth(a, a + [0.09, 0.0]))
    assert g.polygon_distance(a, a + [0.1, 0.0]) == pytest.approx(0.0, abs=1e-12)


def test_polygon_distances_broadcast_as_one_by_one():
    rng = np.random.default_rng(3)
    polys = np.array([g.transform(g.box_vertices(*rng.uniform(0.02, 0.1, 2)),
                                  (*rng.uniform(0, 0.3, 2), rng.uniform(-3, 3))) for _ in range(9)])
    table = g.polygon_distances(polys[:, None], polys[None, :])
    assert table.shape == (9, 9)
    for i in range(9):
        for j in range(9):
            assert table[i, j] == pytest.approx(g.polygon_distance(polys[i], polys[j]), abs=1e-15)
            assert table[i, j] == pytest.approx(table[j, i], abs=1e-15)
            if table[i, j] > 0:  # apart: no pair of boundary points is nearer than the distance
                def boundary(v):
                    return [v[k] + t * (v[(k + 1) % 4] - v[k]) for k in range(4) for t in np.linspace(0, 1, 201)]

                nearest = min(np.linalg.norm(p - q) for p in polys[i] for q in boundary(polys[j]))
                nearest = min(nearest, min(np.linalg.norm(p - q) for p in polys[j] for q in boundary(polys[i])))
                assert table[i, j] <= nearest + 1e-12 and nearest - table[i, j] < 2e-3
