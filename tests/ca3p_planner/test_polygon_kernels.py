"""The compiled polygon kernels (through :mod:`ca3p_planner.collision` and called directly) held against the numpy
code they replaced (``reference/collision_numpy.py``) on random convex polygons and on degenerate contacts."""

from __future__ import annotations

import sys
from pathlib import Path

import ca3p_planner.collision as col
import numpy as np
import pytest
from ca3p_planner.kernels import polygon_contact as kc
from ca3p_planner.kernels import polygons as kp
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent / "reference"))
import collision_numpy as ref  # noqa: E402

ATOL = 1e-12  # m: the kernels round as the reference does; this leaves room for another BLAS's rounding


def close(actual, expected) -> None:
    np.testing.assert_allclose(np.asarray(actual, float), np.asarray(expected, float), rtol=0.0, atol=ATOL)


def random_polygon(rng, k: int | None = None) -> np.ndarray:
    """A convex CCW polygon of 3-8 vertices, 1-10 cm across, any yaw, within 5 cm of the origin."""
    k = int(rng.integers(3, 9)) if k is None else k
    ang = np.sort(rng.uniform(0.0, 2 * np.pi, k))
    v = np.c_[np.cos(ang), np.sin(ang) * rng.uniform(0.3, 1.0)] * rng.uniform(0.005, 0.05)
    th = rng.uniform(-np.pi, np.pi)
    rot = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
    return v @ rot + rng.uniform(-0.05, 0.05, 2)


def box(w: float, h: float, x: float = 0.0, y: float = 0.0) -> np.ndarray:
    return np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]) + [x, y]


def rotated(poly, theta: float, about=(0.0, 0.0)) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return (np.asarray(poly) - about) @ np.array([[c, s], [-s, c]]) + about


# dyadic sizes, so that touching is exact in floats
SQ = box(0.0625, 0.0625)
DIAMOND = np.array([[0.0, -0.03125], [0.03125, 0.0], [0.0, 0.03125], [-0.03125, 0.0]])
TRI = np.array([[0.0, 0.0], [0.0625, 0.0], [0.0, 0.0625]])
#: Degenerate pairs (p, q): touching, vertex on vertex, edge on vertex, zero-area overlap, identical, padded.
DEGENERATE = {
    "parallel_edges_touching": (SQ, SQ + [0.0625, 0.0]),
    "parallel_edges_touching_offset": (SQ, SQ + [0.0625, 0.03125]),
    "parallel_edges_overlapping": (SQ, SQ + [0.0625 - 2**-20, 0.015625]),
    "parallel_edges_gap": (SQ, SQ + [0.0625 + 2**-10, -0.015625]),
    "vertex_on_vertex": (SQ, SQ + [0.0625, 0.0625]),
    "vertex_near_vertex": (SQ, SQ + [0.0625 + 2**-12, 0.0625 + 2**-11]),
    "vertex_vertex_diagonal": (SQ, rotated(SQ, np.pi / 4) + [0.125, 0.125]),
    "edge_on_vertex": (SQ, DIAMOND + [0.0625 + 0.03125, 0.03125]),
    "edge_on_corner_vertex": (SQ, DIAMOND + [0.0625 + 0.03125, 0.0625]),
    "vertex_into_edge": (SQ, DIAMOND + [0.0625 + 0.03125 - 2**-10, 0.03125]),
    "zero_area_overlap_collinear": (SQ, box(0.0625, 0.0625, 0.0625, 0.0)),
    "triangle_hypotenuse_touching": (TRI, rotated(TRI, np.pi, (0.03125, 0.03125))),
    "identical": (SQ, SQ.copy()),
    "identical_random": (random_polygon(np.random.default_rng(5)),) * 2,
    "contained": (SQ, SQ * 0.5 + 0.015625),
    "padded_touching": (ref.pad_polygons([SQ, np.zeros((6, 2))])[0],
                        ref.pad_polygons([SQ, np.zeros((6, 2))])[0] + [0.0625, 0.0]),
    "repeated_middle_vertex": (np.array([[0.0, 0.0], [0.0625, 0.0], [0.0625, 0.0], [0.0625, 0.0625], [0.0, 0.0625]]),
                               SQ + [0.0625, 0.03125]),
}


def random_pairs(seed: int, n: int):
    """``n`` random pairs, from far apart to deeply overlapping, a third of them padded to 8 vertices."""
    rng = np.random.default_rng(seed)
    pairs = []
    for i in range(n):
        p, q = random_polygon(rng), random_polygon(rng)
        q = q + (p.mean(0) - q.mean(0)) * rng.uniform(0.0, 1.2)
        if i % 3 == 0:
            p, q = ref.pad_polygons([p, np.zeros((8, 2))])[0], ref.pad_polygons([q, np.zeros((8, 2))])[0]
        pairs.append((p, q))
    return pairs


ALL_PAIRS = list(DEGENERATE.values()) + random_pairs(1, 300)
PAIR_IDS = list(DEGENERATE) + [f"random{i}" for i in range(300)]


@pytest.fixture(scope="module", autouse=True)
def _warm():
    kp.warm_up()
    kc.warm_up()


def test_batched_sat_and_distances_match_reference():
    rng = np.random.default_rng(2)
    ps = [random_polygon(rng) for _ in range(200)]
    qs = [p + rng.uniform(-0.06, 0.06, 2) for p in ps[::-1]]
    p, q = col.pad_polygons(ps), col.pad_polygons(qs)
    for name in ("sat_depth", "separation_distance", "polygon_distance"):
        close(getattr(col, name)(p, q), getattr(ref, name)(p, q))
    for a, b in ((p, q), (p[:1], q), (p[:20, None], q[None, :10]), (p[0], q[0])):  # broadcast like the callers
        got, want = col.sat_penetration(a, b), ref.sat_penetration(a, b)
        assert got[0].shape == np.shape(want[0]) and got[1].shape == np.shape(want[1])
        close(got[0], want[0])
        close(got[1], want[1])
        close(col.sat_depth(a, b), ref.sat_depth(a, b))
        close(col.polygon_distance(a, b), ref.polygon_distance(a, b))
    assert list(col.overlaps(p, q)) == list(ref.overlaps(p, q))
    with pytest.raises(ValueError):
        col.sat_depth(p[:3], q[:4])
    empty = p[:0]
    assert col.sat_depth(empty, q[:0]).shape == (0,) and col.separation_distance(q[:1], empty).shape == (0,)


@pytest.mark.parametrize("pair", ALL_PAIRS, ids=PAIR_IDS)
def test_pair_kernels_match_reference(pair):
    p, q = (np.ascontiguousarray(a, dtype=float) for a in pair)
    for a, b in ((p, q), (q, p)):
        close(kp.sat_depth_pair(a, b), ref.sat_depth(a, b))
        depth, dx, dy = kp.sat_penetration_pair(a, b)
        want_depth, want_dir = ref.sat_penetration(a, b)
        close(depth, want_depth)
        close([dx, dy], want_dir)
        close(kp.separation_distance_pair(a, b), ref.separation_distance(a, b))
        close(kp.polygon_distance_pair(a, b), ref.polygon_distance(a, b))


@pytest.mark.parametrize("pair", ALL_PAIRS, ids=PAIR_IDS)
def test_contact_manifold_matches_reference(pair):
    p, q = pair
    for a, b in ((p, q), (q, p)):
        for tol in (0.1, 0.5):
            got, want = col.contact_manifold(a, b, tol), ref.contact_manifold(a, b, tol)
            assert got.kind == want.kind
            assert got.points.shape == want.points.shape and got.gaps.shape == want.gaps.shape
            close(got.points, want.points)
            close(got.normal, want.normal)
            close(got.gaps, want.gaps)


def test_contact_manifold_covers_every_kind():
    kinds = {col.contact_manifold(*DEGENERATE[name]).kind
             for name in ("parallel_edges_touching", "edge_on_vertex", "vertex_near_vertex")}
    assert kinds == {"edge_edge", "vertex_edge", "vertex_vertex"}


def test_disc_polygon_distance_matches_reference():
    rng = np.random.default_rng(3)
    polys = col.pad_polygons([random_polygon(rng) for _ in range(100)] + [SQ, SQ, SQ, DIAMOND])
    centres = np.r_[rng.uniform(-0.08, 0.08, (100, 2)), [[0.0, 0.0], [0.03125, -0.0078125], [0.09375, 0.09375],
                                                          [0.0, 0.0]]]  # corner, outside an edge, diagonal, centre
    for radius in (0.0, 0.005):
        close(col.disc_polygon_distance(centres, radius, polys), ref.disc_polygon_distance(centres, radius, polys))
        close(col.disc_polygon_distance(centres[:, None], radius, polys[None, :7]),
              ref.disc_polygon_distance(centres[:, None], radius, polys[None, :7]))
        for c, poly in zip(centres, polys):
            close(kp.disc_polygon_distance_pair(c[0], c[1], radius, poly), ref.disc_polygon_distance(c, radius, poly))


def test_transform_and_point_segment_distance_match_reference():
    rng = np.random.default_rng(4)
    verts = col.pad_polygons([random_polygon(rng) for _ in range(6)])
    poses = np.concatenate((rng.uniform(-0.3, 0.3, (5, 6, 2)), rng.uniform(-7.0, 7.0, (5, 6, 1))), axis=-1)
    for v, pose in ((verts, poses), (verts[0], poses[0]), (verts[2], poses[1, 1]), (verts[None], poses)):
        close(col.transform_many(v, pose), ref.transform_many(v, pose))
    pts = rng.uniform(-0.05, 0.05, (4, 5, 2))
    a, b = rng.uniform(-0.05, 0.05, (4, 7, 2)), rng.uniform(-0.05, 0.05, (4, 7, 2))
    b[:, 0] = a[:, 0]  # zero-length segments
    close(col.point_segment_distance(pts, a, b), ref.point_segment_distance(pts, a, b))
    close(col.point_segment_distance(pts[0], a, b), ref.point_segment_distance(pts[0], a, b))


def test_circle_broadphase_matches_reference():
    rng = np.random.default_rng(6)
    points, centres, radii = rng.uniform(0, 0.5, (40, 2)), rng.uniform(0, 0.5, (12, 2)), rng.uniform(0, 0.1, 12)
    points[0] = centres[0] + [radii[0] + 0.02, 0.0]  # exactly on the reach
    for got, want in zip(col.circle_pairs_near(points, 0.02, centres, radii),
                         ref.circle_pairs_near(points, 0.02, centres, radii)):
        assert got.dtype == np.int64 and np.array_equal(got, want)
    assert np.array_equal(col.circles_near(points[3], 0.05, centres, radii),
                          ref.circles_near(points[3], 0.05, centres, radii))
    assert col.circle_pairs_near(points[:0], 0.02, centres, radii)[0].shape == (0,)


def _paths(rng):
    """Body paths (S+1, 3) that sweep through the test polygons: straight, turning, spinning in place."""
    yield np.c_[np.linspace(-0.15, 0.15, 9), np.zeros(9), np.linspace(0.0, 1.0, 9)]
    yield np.c_[np.linspace(-0.1, 0.1, 5), np.linspace(0.1, -0.05, 5), np.full(5, 0.3)]
    yield np.c_[np.zeros(7), np.zeros(7), np.linspace(0.0, 2.0, 7)]
    for _ in range(6):
        a, b = rng.uniform(-0.12, 0.12, (2, 3))
        s = int(rng.integers(1, 10))
        yield a + np.linspace(0.0, 1.0, s + 1)[:, None] * (b - a)


def test_first_contact_matches_reference():
    rng = np.random.default_rng(7)
    body = random_polygon(rng)
    body = body - body.mean(0)
    polys = col.pad_polygons([random_polygon(rng) for _ in range(40)] + [SQ + [0.04, -0.03125], DIAMOND])
    hits = 0
    for path in _paths(rng):
        for tol, contact in ((1e-5, 0.0), (1e-9, 0.0), (1e-5, 0.002)):
            t, poses = col.first_contact(body, path, polys, tol=tol, contact_distance=contact)
            want_t, want_poses = ref.first_contact(body, path, polys, tol=tol, contact_distance=contact)
            assert np.array_equal(np.isnan(t), np.isnan(want_t))
            close(np.nan_to_num(t), np.nan_to_num(want_t))
            close(np.nan_to_num(poses), np.nan_to_num(want_poses))
            hits += int(np.sum(t > 0.0))
        for poly in polys[:12]:
            got, want = col.swept_contact(body, path, poly), ref.swept_contact(body, path, poly)
            assert (got is None) == (want is None)
            if got is not None:
                close(got.t, want.t)
                close(got.pose, want.pose)
                assert got.manifold.kind == want.manifold.kind
                close(got.manifold.points, want.manifold.points)
                close(got.manifold.normal, want.manifold.normal)
    assert hits > 50  # most contacts are found inside a step, by the regula falsi
    assert np.all(np.isnan(col.first_contact(body, np.zeros((2, 3)), polys[:0])[0]))


@njit(cache=True)
def _from_numba(p, q, body, path):
    """The pair kernels as the object-interaction kernel calls them: from compiled code."""
    points, n, normal, gaps, kind = kc.contact_manifold_pair(p, q, 0.1)
    t, x, y, theta = kc.first_contact_pair(body, path, q, 1e-9, 0.0)
    depth, dx, dy = kp.sat_penetration_pair(p, q)
    world = np.empty(body.shape)
    kp.transform_into(body, path[-1, 0], path[-1, 1], path[-1, 2], world)
    return n, kind, normal[0], gaps[0], t, x, depth, dx, kp.sat_depth_pair(world, q)


def test_pair_kernels_are_callable_from_compiled_code():
    p, q = DEGENERATE["edge_on_vertex"]
    path = np.array([[-0.1, 0.03125, 0.0], [0.0, 0.03125, 0.0]])
    n, kind, nx, gap, t, x, depth, dx, end_depth = _from_numba(p, q, SQ, path)
    man = ref.contact_manifold(p, q)
    assert (n, kind) == (1, kc.KIND_VERTEX_EDGE) and man.kind == "vertex_edge"
    close([nx, gap], [man.normal[0], man.gaps[0]])
    want_t, want_pose = ref.first_contact(SQ, path, q[None], tol=1e-9)
    close([t, x], [want_t[0], want_pose[0, 0]])
    close([depth, dx], [ref.sat_penetration(p, q)[0], ref.sat_penetration(p, q)[1][0]])
    close(end_depth, ref.sat_depth(SQ + path[-1, :2], q))


def test_no_new_signatures_after_warm_up():
    """What the planner passes (lists, int arrays, read-only views, broadcast stacks) compiles nothing new."""
    before = {k: len(k.signatures) for k in (*kp.KERNELS, *kc.KERNELS)}
    assert set(before.values()) == {1}
    p = np.asarray(SQ.tolist())
    p.setflags(write=False)
    q = (SQ * 2).astype(int)
    stack = col.pad_polygons([SQ, TRI])
    col.sat_depth(p[None], stack[:, ::-1])
    col.sat_penetration(q, stack)
    col.polygon_distance(p, stack)
    col.separation_distance(stack[:1], stack)
    col.disc_polygon_distance([0, 0], 1, stack)
    col.transform_many(SQ, [[0, 0, 0], [1, 2, 3]])
    col.point_segment_distance(p, stack, stack)
    col.circle_pairs_near(np.zeros((2, 2)), 1, [[0, 0]], [1])
    col.first_contact(SQ.tolist(), [[0, 0, 0], [1, 0, 0]], stack, tol=1e-9, contact_distance=0)
    col.swept_contact(SQ, [[0, 0, 0], [1, 0, 0]], TRI + 0.1)
    col.first_contact(p, np.zeros((3, 3)), np.broadcast_to(p, (2, 4, 2)))
    col.contact_manifold(stack[0], stack[1] + 0.07, 1)
    assert {k: len(k.signatures) for k in before} == before
