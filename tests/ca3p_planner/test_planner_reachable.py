"""Reachable sets and the vectorised nearest query against brute force."""

from __future__ import annotations

import numpy as np
import pytest
from ca3p_msgs_py.mechanics import F_MAX, STEP_TIME, PushedBody
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.problem import METRIC_WEIGHTS
from ca3p_planner.reachable import ReachableSets, wrapped_diff


@pytest.fixture(scope="module")
def reach():
    scene = load_scene("paper_scene4")
    return ReachableSets(PushedBody.target_of(scene))


def test_vertices_are_full_force_step_ends(reach):
    pose = np.array([0.2, 0.1, 0.7])
    delta, end, rod = reach.vertices(pose, 2, 0.01)
    assert delta.shape == (4, reach.n_samples, 3)
    mu = reach.mu
    for f in range(4):
        s0 = 0.01 if f == 2 else 0.0  # other faces start at the midpoint (face switch)
        for k in range(reach.n_samples):
            rate = reach.slide_rates(f, s0, reach.sample_slide[k])
            ref, s1 = reach.body.rollout(pose, f, s0, F_MAX, mu * reach.sample_ratio[k] * F_MAX, rate)
            assert np.allclose(end[f, k], ref, atol=1e-12)
            assert abs(s1) <= reach.body.offset_limit(f) + 1e-9  # sliding never leaves the face
            # one step at full force moves the slider at most F_MAX * tau (A's translational block is I)
            assert np.hypot(*delta[f, k, :2]) <= F_MAX * STEP_TIME * np.sqrt(1 + mu**2) + 1e-9


def test_projection_matches_brute_force(reach):
    rng = np.random.default_rng(5)
    poses = rng.uniform([0.1, 0.1, -np.pi], [0.4, 0.4, np.pi], size=(20, 3))
    data = [reach.vertices(p, int(rng.integers(4)), 0.0)[0] for p in poses]
    rays = np.array(data)
    ok = np.ones(rays.shape[:3], bool)
    ok[3, :, :] = False
    w2 = METRIC_WEIGHTS**2
    for _ in range(20):
        q = rng.uniform([0, 0, -np.pi], [0.5, 0.5, np.pi])
        n, f, k, alpha, d2 = reach.project(q, poses, rays, ok, slide_penalty=0.0)
        assert n != 3
        a = np.linspace(0.0, 1.0, 401)[None, :, None, None, None]
        pts = poses[:, None, None, None, :] + a * rays[:, None]  # (n, A, F, K, 3)
        r = wrapped_diff(np.broadcast_to(q, pts.shape).copy(), pts)
        d = np.sum(r * r * w2, -1)
        d[3] = np.inf
        best = float(d.min())
        assert d2 <= best + 1e-9  # exact projection is never worse than the grid
        assert d2 >= best - 1e-4 * 0.02  # and the grid comes close to it
        assert 0.0 <= alpha <= 1.0
