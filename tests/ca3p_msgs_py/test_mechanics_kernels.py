"""The pusher-slider kernels (:mod:`ca3p_msgs_py.mechanics_kernels`) against the numpy code they replaced."""

from __future__ import annotations

import numpy as np
import pytest
from ca3p_msgs_py.mechanics import PushedBody
from reference import mechanics_numpy as ref

from ca3p_msgs_py import mechanics_kernels

TOL = 1e-12


@pytest.fixture
def bodies(scene):
    """Every body of a shipped scene as a pushed body (boxes and polygons, centroid off the body origin)."""
    return [PushedBody.from_body(b, scene.target.mass, scene.friction.pusher_slider) for b in scene.bodies]


def _inputs(rng, body, n):
    """``n`` random inputs on random faces, with the degenerate ones: ``s`` at both face ends, zero forces, no
    sliding, angles at and past +-pi."""
    face = rng.integers(body.n_faces, size=n)
    lim = body._half[face]
    s = rng.uniform(-1.0, 1.0, n) * lim
    s[:4] = [lim[0], -lim[1], 0.0, lim[3] - 1e-6]
    f_n, f_t, rate = rng.uniform(0.0, 0.3, n), rng.uniform(-0.1, 0.1, n), rng.uniform(-0.15, 0.15, n)
    f_n[4:6] = f_t[4:6] = rate[4:7] = 0.0
    pose = rng.uniform([0.0, 0.0, -np.pi], [0.5, 0.5, np.pi], (n, 3))
    pose[7:10, 2] = [np.pi, -np.pi, 3.2]
    return pose, face, s, f_n, f_t, rate


def test_rollout_matches_numpy_batched_and_one_by_one(bodies):
    rng = np.random.default_rng(3)
    for body in bodies:
        pose, face, s, f_n, f_t, rate = _inputs(rng, body, 40)
        got, got_s = body.rollout_path(pose, face, s, f_n, f_t, rate)
        want, want_s = ref.rollout_path(body, pose, face, s, f_n, f_t, rate)
        assert got.shape == want.shape and got_s.shape == want_s.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=TOL)
        np.testing.assert_allclose(got_s, want_s, rtol=0, atol=TOL)
        for i in range(0, 40, 7):
            one, one_s = body.rollout_path(pose[i], int(face[i]), s[i], f_n[i], f_t[i], rate[i], 0.03, 3)
            ref_one, ref_s = ref.rollout_path(body, pose[i], int(face[i]), s[i], f_n[i], f_t[i], rate[i], 0.03, 3)
            np.testing.assert_allclose(one, ref_one, rtol=0, atol=TOL)
            np.testing.assert_allclose(one_s, ref_s, rtol=0, atol=TOL)


def test_rollout_broadcasts_like_numpy(bodies):
    """The reachable-set layout: one pose, faces ``(F, 1)``, offsets ``(F, K)``, forces ``(1, K)``."""
    rng = np.random.default_rng(4)
    for body in bodies:
        faces = np.arange(body.n_faces)[:, None]
        s0 = rng.uniform(-0.01, 0.01, (body.n_faces, 9))
        f_t = rng.uniform(-0.1, 0.1, (1, 9))
        got = body.rollout(np.array([0.2, 0.3, -3.1]), faces, s0, 0.3, f_t, 0.0)
        want = ref.rollout_path(body, np.array([0.2, 0.3, -3.1]), faces, s0, 0.3, f_t, 0.0)
        np.testing.assert_allclose(got[0], want[0][-1], rtol=0, atol=TOL)
        np.testing.assert_allclose(got[1], want[1][-1], rtol=0, atol=TOL)


def test_zero_force_keeps_the_pose(bodies):
    for body in bodies:
        pose = np.array([0.1, 0.2, np.pi])
        end, s = body.rollout(pose, 0, 0.01, 0.0, 0.0, 0.0)
        np.testing.assert_allclose(end, pose, rtol=0, atol=TOL)
        assert s == 0.01


def test_rod_position_matches_numpy(bodies):
    rng = np.random.default_rng(5)
    for body in bodies:
        pose, face, s, *_ = _inputs(rng, body, 30)
        np.testing.assert_allclose(body.rod_position(pose, face, s), ref.rod_position(body, pose, face, s),
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(body.rod_position(pose[:, None], face[None, :5], s[None, :5]),
                                   ref.rod_position(body, pose[:, None], face[None, :5], s[None, :5]), rtol=0, atol=TOL)
        for i in range(0, 30, 6):
            np.testing.assert_allclose(body.rod_position(pose[i], int(face[i]), float(s[i])),
                                       ref.rod_position(body, pose[i], int(face[i]), float(s[i])), rtol=0, atol=TOL)


def test_warm_up_covers_every_kernel():
    mechanics_kernels.warm_up()
    assert all(k.signatures for k in mechanics_kernels.KERNELS)


def test_broadcast_and_read_only_inputs_compile_nothing_new(bodies):
    """The wrappers hand the kernels writeable C-contiguous arrays whatever they get: numba types a read-only or
    strided array apart and would compile again inside a plan."""
    mechanics_kernels.warm_up()
    counts = [len(k.signatures) for k in mechanics_kernels.KERNELS]
    body = bodies[0]
    pose = np.broadcast_to(np.array([0.1, 0.2, 0.3]), (4, 3))  # read-only
    column = np.zeros((4, 2))[:, 0]  # strided
    body.rollout(pose, np.arange(4) % body.n_faces, column, 0.2, 0.0, 0.0)
    body.rollout(pose[0], 0, 0.0, 0.2, 0.0, 0.0)
    body.rod_position(pose, 0, column)
    body.rod_position(pose[1], 1, 0.0)
    assert [len(k.signatures) for k in mechanics_kernels.KERNELS] == counts
