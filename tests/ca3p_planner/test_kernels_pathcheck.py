"""The path-check kernels (:mod:`ca3p_planner.kernels.pathcheck`) and PathChecker on them against the numpy code
they replaced (tests/ca3p_planner/reference/pathcheck_numpy.py)."""

from __future__ import annotations

import numpy as np
import pytest
from ca3p_msgs_py.mechanics import ROD_RADIUS, PushedBody
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.collision import transform_many
from ca3p_planner.kernels import pathcheck as kernels
from ca3p_planner.pathcheck import PathChecker
from reference import pathcheck_numpy as ref


@pytest.fixture(params=["paper_scene0", "paper_scene1", "paper_scene3", "ur5_tabletop"])
def checker(request):
    scene = load_scene(request.param)
    return PathChecker(scene, PushedBody.target_of(scene))


def _poses(rng, checker, n):
    """Poses in and around the workspace, some with the footprint's extreme vertex exactly on its edge."""
    (x0, x1), (y0, y1) = checker.x, checker.y
    poses = rng.uniform([x0 - 0.05, y0 - 0.05, -4.0], [x1 + 0.05, y1 + 0.05, 4.0], (n, 3))
    v = checker.target_vertices
    poses[:4, 2] = 0.0
    poses[0, 0], poses[1, 0] = x0 - v[:, 0].min(), x1 - v[:, 0].max()
    poses[2, 1], poses[3, 1] = y0 - v[:, 1].min(), y1 - v[:, 1].max()
    poses[4:6, 2] = [np.pi, -np.pi]
    return poses


def test_masks_match_numpy(checker):
    rng = np.random.default_rng(21)
    obstacles = np.array([b.pose for b in checker.scene.obstacles], float).reshape(-1, 3)
    for face in range(checker.body.n_faces):
        poses = _poses(rng, checker, 60)
        rods = checker.body.rod_position(poses, face, rng.uniform(-0.01, 0.01, 60))
        for fixed in (True, False):
            assert np.array_equal(checker.valid_mask(poses, rods, fixed), ref.valid_mask(checker, poses, rods, fixed))
        assert np.array_equal(checker.clear_mask(poses, face), ref.clear_mask(checker, poses, face))
        assert np.array_equal(checker.clear_mask(poses, face, obstacles, 0.003),
                              ref.clear_mask(checker, poses, face, obstacles, 0.003))
        grid = poses.reshape(10, 6, 3), rods.reshape(10, 6, 2)  # the reachable-set layout (F, K, ...)
        assert np.array_equal(checker.valid_mask(*grid), ref.valid_mask(checker, *grid))
        poly, _ = kernels.footprints_in_workspace(checker.target_vertices, poses, rods, *checker._bounds, ROD_RADIUS,
                                                  0.0)
        np.testing.assert_allclose(poly, transform_many(checker.target_vertices, poses), rtol=0, atol=1e-12)


def test_sweep_matches_numpy(checker):
    rng = np.random.default_rng(22)
    obstacles = np.array([b.pose for b in checker.scene.obstacles], float).reshape(-1, 3)
    (x0, x1), (y0, y1) = checker.x, checker.y
    verdicts = []
    for _ in range(150):
        p0 = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-np.pi, np.pi)])
        p1 = p0 + rng.normal(0.0, [0.01, 0.01, 0.2])
        p1[2] = p0[2] + 2 * np.pi - 0.1 if rng.random() < 0.1 else p1[2]  # across +-pi
        moves = rng.random((len(obstacles), 1)) < 0.3
        o1 = obstacles + moves * rng.normal(0.0, [0.01, 0.01, 0.1], obstacles.shape)
        face, s0 = int(rng.integers(checker.body.n_faces)), float(rng.uniform(-0.01, 0.01))
        s1 = s0 if rng.random() < 0.5 else s0 + float(rng.normal(0.0, 0.002))
        got = checker.sweep_ok(p0, p1, obstacles, o1, face, s0, s1)
        assert got == ref.sweep_ok(checker, p0, p1, obstacles, o1, face, s0, s1)
        verdicts.append(got)
        poses, obs, offsets, moved, d = kernels.sweep_samples(p0, p1, obstacles, o1, s0, s1, 8)
        a = (np.arange(1, 9) / 9)[:, None]
        step = p1 - p0
        step[2] = (step[2] + np.pi) % (2 * np.pi) - np.pi
        np.testing.assert_allclose(d, step, rtol=0, atol=1e-12)
        np.testing.assert_allclose(poses, p0 + a * step, rtol=0, atol=1e-12)
        np.testing.assert_allclose(offsets, s0 + a[:, 0] * (s1 - s0), rtol=0, atol=1e-12)
        assert np.array_equal(moved, np.any(np.abs(o1 - obstacles) > 1e-12, axis=1))
        assert obs.shape == (8, len(obstacles), 3)
    assert any(verdicts)


def test_warm_up_covers_every_kernel():
    kernels.warm_up()
    assert all(k.signatures for k in kernels.KERNELS)
