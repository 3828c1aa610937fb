"""The Dubins and reachable-set kernels (:mod:`ca3p_planner.kernels.dubins`, :mod:`ca3p_planner.kernels.reachable`)
against the numpy code they replaced (tests/ca3p_planner/reference)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ca3p_msgs_py.mechanics import PushedBody
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.kernels import dubins as dubins_kernels
from ca3p_planner.kernels import reachable as reachable_kernels
from ca3p_planner.kernels import steer as steer_kernels
from ca3p_planner.reachable import FINE_RATIOS, ReachableSets
from ca3p_planner.steer import FlatSteer
from reference import dubins_numpy, reachable_numpy, steer_numpy

from ca3p_planner import dubins

TOL = 1e-12


def _pose_pairs(rng, n):
    """Random start/goal pairs and radii, with the degenerate ones: the goal on the start, straight ahead of it
    (a straight word), behind it, and headings at and past +-pi."""
    q0 = rng.uniform([-0.5, -0.5, -4.0], [0.5, 0.5, 4.0], (n, 3))
    q1 = rng.uniform([-0.5, -0.5, -4.0], [0.5, 0.5, 4.0], (n, 3))
    rho = rng.uniform(0.05, 0.2, n)
    q1[:10] = q0[:10]
    ahead = np.stack([np.cos(q0[10:30, 2]), np.sin(q0[10:30, 2])], 1)
    q1[10:30, :2], q1[10:30, 2] = q0[10:30, :2] + 0.3 * ahead, q0[10:30, 2]
    q1[30:40, :2], q1[30:40, 2] = q0[30:40, :2] - 0.3 * ahead[:10], q0[30:40, 2]
    q0[40:50, 2], q1[40:50, 2] = np.pi, -np.pi
    return q0, q1, rho


def _arc_close(a, b, rho):
    """Segment lengths equal up to TOL, where an arc of ~0 may come out as a full turn ``2 pi rho`` (the heading
    difference's sign at the last bit decides which: libm's atan2 and numpy's may differ there)."""
    both_inf = np.isinf(a) & np.isinf(b)
    d = np.abs(np.where(both_inf, 0.0, a) - np.where(both_inf, 0.0, b))
    turn = 2 * np.pi * rho
    return (d <= TOL) | (np.abs(d - turn) <= TOL * 10)


def test_word_lengths_match_numpy():
    rng = np.random.default_rng(11)
    q0, q1, rho = _pose_pairs(rng, 3000)
    got, want = dubins.word_lengths(q0, q1, rho), dubins_numpy.word_lengths(q0, q1, rho)
    assert got.shape == want.shape == (3000, 6, 3)
    assert np.array_equal(np.isinf(got), np.isinf(want))
    assert _arc_close(got, want, rho[:, None, None]).all()
    assert dubins.word_lengths(q0[0], q1[0], 0.1).shape == (6, 3)


def test_shortest_paths_match_numpy():
    rng = np.random.default_rng(12)
    q0, q1, rho = _pose_pairs(rng, 3000)
    np.testing.assert_allclose(dubins.shortest_length(q0, q1, rho), dubins_numpy.shortest_length(q0, q1, rho),
                               rtol=0, atol=TOL)
    words, lengths = dubins.shortest_paths(q0, q1, rho)
    ref_words, ref_lengths = dubins_numpy.shortest_paths(q0, q1, rho)
    same = np.array([a == b for a, b in zip(words, ref_words)])
    assert same[50:].mean() > 0.999  # a tie between words of one length may break the other way
    np.testing.assert_allclose(lengths.sum(-1), ref_lengths.sum(-1), rtol=0, atol=TOL)
    assert _arc_close(lengths[same], ref_lengths[same], rho[same, None]).all()


def test_sample_path_and_point_at_match_numpy():
    rng = np.random.default_rng(13)
    q0, q1, rho = _pose_pairs(rng, 200)
    for i in range(200):
        word, seg = dubins_numpy.shortest_path(q0[i], q1[i], rho[i])
        for ds in (0.01, 0.037):
            np.testing.assert_allclose(dubins.sample_path(q0[i], word, seg, rho[i], ds),
                                       dubins_numpy.sample_path(q0[i], word, seg, rho[i], ds), rtol=0, atol=TOL)
        for dist in (0.0, 0.5 * float(np.sum(seg)), float(np.sum(seg)), 10.0):
            np.testing.assert_allclose(dubins.point_at(q0[i], word, seg, rho[i], dist),
                                       dubins_numpy.point_at(q0[i], word, seg, rho[i], dist), rtol=0, atol=TOL)


def test_batched_samples_are_the_paths_one_after_the_other():
    rng = np.random.default_rng(14)
    q0, q1, rho = _pose_pairs(rng, 60)
    words, seg = dubins.shortest_paths(q0, q1, rho)
    poses, owner = dubins.sample_paths(q0, words, seg, rho, 0.01)
    for i in range(60):
        np.testing.assert_allclose(poses[owner == i], dubins_numpy.sample_path(q0[i], words[i], seg[i], rho[i], 0.01),
                                   rtol=0, atol=TOL)


@pytest.fixture(scope="module")
def reach():
    return ReachableSets(PushedBody.target_of(load_scene("paper_scene1")))


def _tree(reach, rng, n):
    poses = rng.uniform([0.0, 0.0, -np.pi], [0.5, 0.5, np.pi], (n, 3))
    poses[0, 2] = np.pi - 1e-12  # angle wrap at +-pi
    rays = np.array([reach.vertices(p, int(rng.integers(reach.n_faces)), float(rng.uniform(-0.01, 0.01)))[0]
                     for p in poses])
    return poses, rays, reach.ray_norms(rays)


def test_project_matches_numpy(reach):
    rng = np.random.default_rng(15)
    for trial in range(60):
        n = int(rng.integers(1, 40))
        poses, rays, norms = _tree(reach, rng, n)
        ok = rng.random(rays.shape[:3]) < 0.7
        faces = rng.integers(reach.n_faces, size=n)
        q = rng.uniform([0.0, 0.0, -np.pi], [0.5, 0.5, np.pi])
        if trial % 4 == 0:
            q = poses[int(rng.integers(n))].copy()  # the sample on a node
        if trial % 4 == 1:
            q[2] = -np.pi
        for args in ((faces, 0.01), (None, 0.0), (faces, 0.0)):
            got = reach.project(q, poses, rays, ok, *args, norms=norms)
            want = reachable_numpy.project(reach, q, poses, rays, ok, *args, norms=norms)
            assert got[:3] == want[:3]
            assert got.alpha == pytest.approx(want.alpha, abs=TOL) and got.d2 == pytest.approx(want.d2, abs=TOL)
        want = reachable_numpy.project(reach, q, poses, rays, ok)
        assert reach.project(q, poses, rays, ok, norms=None)[:3] == want[:3]
    none = reach.project(q, poses, rays, np.zeros(rays.shape[:3], bool))
    assert none == reachable_numpy.project(reach, q, poses, rays, np.zeros(rays.shape[:3], bool))
    assert math.isinf(none.d2)


def test_refine_matches_numpy(reach):
    rng = np.random.default_rng(16)
    for _ in range(200):
        pose = rng.uniform([0.0, 0.0, -np.pi], [0.5, 0.5, np.pi])
        q = pose + rng.normal(0.0, [0.02, 0.02, 0.3])
        face, s0, sample = int(rng.integers(reach.n_faces)), float(rng.uniform(-0.02, 0.02)), int(rng.integers(9))
        push, end, d2 = reach.refine(q, pose, face, s0, sample)
        ref_push, ref_end, ref_d2 = reachable_numpy.refine(reach, q, pose, face, s0, sample, FINE_RATIOS)
        assert push.face == ref_push.face and push.s0 == ref_push.s0
        np.testing.assert_allclose([push.f_n, push.f_t, push.slide_rate],
                                   [ref_push.f_n, ref_push.f_t, ref_push.slide_rate], rtol=0, atol=TOL)
        np.testing.assert_allclose(end, ref_end, rtol=0, atol=TOL)
        assert d2 == pytest.approx(ref_d2, abs=TOL)
    push, _, d2 = reach.refine(pose, pose, 0, 0.0, 3)  # the sample on the node: the shortest step
    assert d2 == pytest.approx(reachable_numpy.refine(reach, pose, pose, 0, 0.0, 3, FINE_RATIOS)[2], abs=TOL)


def test_vertices_and_end_poses_match_numpy(reach):
    rng = np.random.default_rng(36)
    limit = reach.body.offset_limit(0)
    for _ in range(40):
        pose = rng.uniform([-0.5, -0.5, -4.0], [0.5, 0.5, 4.0])
        face = int(rng.integers(reach.n_faces))
        s = float(rng.choice([0.0, limit, -limit, rng.uniform(-limit, limit)]))  # midpoint, corners, anywhere
        for got, want in zip(reach.vertices(pose, face, s), reachable_numpy.vertices(reach, pose, face, s)):
            np.testing.assert_allclose(got, want, rtol=0, atol=TOL)
        faces = rng.integers(reach.n_faces, size=(2, 5))
        s0, ratios = rng.uniform(-limit, limit, (2, 5)), rng.uniform(-1.0, 1.0, 5)
        slides, scale = rng.choice([-1.0, 0.0, 1.0], 5), float(rng.uniform(0.5, 1.0))
        got = reach.end_poses(pose, faces, s0, ratios, slides, scale)
        want = reachable_numpy.end_poses(reach, pose, faces, s0, ratios, slides, scale)
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, np.broadcast_to(w, np.shape(g)), rtol=0, atol=TOL)


@pytest.mark.parametrize("scene", ["paper_scene1", "ur5_tabletop"])
def test_flat_poses_match_numpy(scene):
    steer = FlatSteer(PushedBody.target_of(load_scene(scene)))
    rng = np.random.default_rng(37)
    n_faces = steer.body.n_faces
    poses = rng.uniform([-0.5, -0.5, -4.0], [0.5, 0.5, 4.0], (30, 3))
    poses[:3, 2] = [0.0, np.pi, -np.pi]
    faces = rng.integers(n_faces, size=30)
    cases = [(poses, faces), (poses[0], 1), (poses[:, None, :], np.arange(n_faces)[None, :]), (poses[3], faces)]
    for pose, face in cases:
        got = steer.flat_pose(pose, face)
        np.testing.assert_allclose(got, steer_numpy.flat_pose(steer, pose, face), rtol=0, atol=TOL)
        np.testing.assert_allclose(steer.pose_from_flat(got, face), steer_numpy.pose_from_flat(steer, got, face),
                                   rtol=0, atol=TOL)


def test_steer_samples_match_numpy_path_by_path():
    scene = load_scene("paper_scene0")
    steer = FlatSteer(PushedBody.target_of(scene))
    rng = np.random.default_rng(17)
    poses = rng.uniform([0.1, 0.1, -np.pi], [0.4, 0.4, np.pi], (8, 3))
    faces = rng.integers(4, size=8)
    got, owner = steer.sample_poses(poses, faces, np.asarray(scene.goal.pose, float))
    q0, q1 = steer.flat_pose(poses, faces), steer.flat_pose(np.asarray(scene.goal.pose, float), faces)
    for i in range(8):
        word, seg = dubins_numpy.shortest_path(q0[i], q1[i], float(steer.rho[faces[i]]))
        flat = dubins_numpy.sample_path(q0[i], word, seg, float(steer.rho[faces[i]]), 0.01)
        np.testing.assert_allclose(got[owner == i], steer.pose_from_flat(flat, faces[i]), rtol=0, atol=TOL)


def test_warm_up_covers_every_kernel():
    for module in (dubins_kernels, reachable_kernels, steer_kernels):
        module.warm_up()
        assert all(k.signatures for k in module.KERNELS)
