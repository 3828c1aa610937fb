"""MPC core: linearisation vs the model, forces -> rod speed, the OSQP family and its fallback."""

from __future__ import annotations

import numpy as np
import pytest
from ca3p_controller.mpc import FamilyMPC, MPCConfig
from ca3p_controller.mpc_model import dynamics, linearise, rod_velocity_world
from ca3p_msgs_py.mechanics import PushedBody
from ca3p_msgs_py.scene import Body, Shape


def _box() -> PushedBody:
    body = Body("target", "target", Shape.box(0.07, 0.12), (0.0, 0.0, 0.0), 1, 0.05, 0.2)
    return PushedBody.from_body(body, 0.2, 0.3)


def _polygon() -> PushedBody:
    """A pentagon whose area centroid is not at the body origin (tests the frame conversion)."""
    v = [[0.0, 0.0], [0.09, 0.0], [0.11, 0.05], [0.05, 0.09], [-0.01, 0.05]]
    body = Body("target", "target", Shape.polygon(v), (0.0, 0.0, 0.0), 1, 0.05, 0.2)
    return PushedBody.from_body(body, 0.2, 0.3)


def _euler_step(body, face, x, u, dt):
    """One explicit Euler step through the model's own rollout (scene body-frame poses)."""
    pose = body.body_pose(x[:3])
    p, s = body.rollout(pose, face, x[3], u[0], u[1], u[2], dt=dt, substeps=1)
    return np.array([*body.centroid_pose(p), s])


@pytest.mark.parametrize("make", [_box, _polygon])
def test_linearisation_matches_finite_differences_of_rollout(make):
    body = make()
    rng = np.random.default_rng(3)
    dt, h = 0.04, 1e-6
    for face in range(body.n_faces):
        lim = float(body.offset_limit(face))
        x = np.array([0.2, 0.1, rng.uniform(-np.pi, np.pi), rng.uniform(-lim, lim)])
        u = np.array([0.06, 0.3 * 0.06 * rng.uniform(-1, 1), rng.uniform(-0.05, 0.05)])
        A, B, d = linearise(body, face, x[None], u[None], dt)
        np.testing.assert_allclose(d[0], _euler_step(body, face, x, u, dt), atol=1e-12)
        for j in range(4):
            e = np.zeros(4)
            e[j] = h
            fd = (_euler_step(body, face, x + e, u, dt) - _euler_step(body, face, x - e, u, dt)) / (2 * h)
            np.testing.assert_allclose(A[0, :, j], fd, atol=1e-7)
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            fd = (_euler_step(body, face, x, u + e, dt) - _euler_step(body, face, x, u - e, dt)) / (2 * h)
            np.testing.assert_allclose(B[0, :, j], fd, atol=1e-7)
        # the theta column is not trivial: a rotated push moves the body differently
        assert np.linalg.norm(A[0, :2, 2]) > 1e-4


@pytest.mark.parametrize("make", [_box, _polygon])
def test_rod_velocity_reproduces_the_model_twist(make):
    body = make()
    rng = np.random.default_rng(5)
    modes = set()
    for face in range(body.n_faces):
        lim = float(body.offset_limit(face))
        for kind in ("stick", "slide_down", "slide_up"):
            th, s, fn = rng.uniform(-3, 3), rng.uniform(-lim, lim), rng.uniform(0.02, 0.1)
            if kind == "stick":
                u = np.array([fn, 0.8 * body.mu * fn * rng.uniform(-1, 1), 0.0])
            else:
                sign = 1.0 if kind == "slide_down" else -1.0
                u = np.array([fn, sign * body.mu * fn, sign * rng.uniform(0.01, 0.1)])
            x = np.array([0.1, 0.2, th, s])
            v_world = rod_velocity_world(body, face, x, u)
            c, sn = np.cos(th), np.sin(th)
            v_body = np.array([c * v_world[0] + sn * v_world[1], -sn * v_world[0] + c * v_world[1]])
            f_n, f_t, rate, mode = body.input_for_pusher_velocity(face, s, v_body)
            modes.add(mode)
            assert mode == kind
            np.testing.assert_allclose(body.twist(face, s, f_n, f_t), body.twist(face, s, u[0], u[1]), atol=1e-12)
            assert rate == pytest.approx(u[2], abs=1e-12)
            # and the world twist the MPC integrates is the model's
            f = dynamics(body, face, x, u)
            np.testing.assert_allclose(f[:3], body.world_twist(x, body.twist(face, s, u[0], u[1])), atol=1e-12)
    assert modes == {"stick", "slide_down", "slide_up"}


def _straight(body, n, dt, fn=0.05):
    xs = np.zeros((n + 1, 4))
    xs[:, 0] = fn * dt * np.arange(n + 1)
    return xs, np.tile([fn, 0.0, 0.0], (n, 1))


def test_family_on_nominal_applies_the_nominal_and_corrects_a_lag():
    body = _box()
    mpc = FamilyMPC(body, MPCConfig(time_limit=1.0, tick_budget=10.0))
    xs, us = _straight(body, mpc.N, mpc.cfg.dt)
    r = mpc.solve(xs[0], xs, us, 2)
    assert not r.fallback and r.mode == "stick"
    np.testing.assert_allclose(r.u, us[0], atol=1e-4)
    r = mpc.solve(xs[0] - [0.002, 0, 0, 0], xs, us, 2)  # 2 mm behind: push harder
    assert r.u[0] > us[0, 0] + 0.005
    assert set(r.statuses) == {"stick", "slide_up", "slide_down"}
    # the prediction starts at the measured state (to OSQP's eps_abs on the initial-state rows: the deviation
    # variables are relative to a linearisation point that itself starts there) and obeys the contact offset bound
    np.testing.assert_allclose(r.x_pred[0], xs[0] - [0.002, 0, 0, 0], atol=2e-5)
    assert np.all(np.abs(r.x_pred[:, 3]) <= body.offset_limit(2) + 1e-5)


def test_sparsity_pattern_is_fixed_and_updates_need_no_setup():
    body = _box()
    mpc = FamilyMPC(body)
    xs, us = _straight(body, mpc.N, mpc.cfg.dt)
    A, B, _ = linearise(body, 2, xs[:-1], us, mpc.cfg.dt)
    A0, B0, _ = linearise(body, 0, np.zeros((mpc.N, 4)), np.zeros((mpc.N, 3)), mpc.cfg.dt)
    m1, m0 = mpc._csc(mpc._ax_values(A, B)), mpc._csc(mpc._ax_values(A0, B0))
    assert m1.nnz == m0.nnz and np.array_equal(m1.indices, m0.indices) and np.array_equal(m1.indptr, m0.indptr)
    dense = m1.toarray()
    k = 3  # block of step k: A_k at (rows 4 + 4k, cols 4k), B_k at (rows 4 + 4k, cols iu(k))
    np.testing.assert_allclose(dense[4 + 4 * k: 8 + 4 * k, 4 * k: 4 * k + 4], A[k])
    np.testing.assert_allclose(dense[4 + 4 * k: 8 + 4 * k, mpc.iu(k): mpc.iu(k) + 3], B[k])
    np.testing.assert_allclose(dense[4 + 4 * k: 8 + 4 * k, 4 * k + 4: 4 * k + 8], -np.eye(4))


def test_timeout_falls_back_to_the_shifted_previous_solution():
    body = _box()
    mpc = FamilyMPC(body, MPCConfig(time_limit=1.0, tick_budget=10.0))
    xs, us = _straight(body, mpc.N, mpc.cfg.dt)
    good = mpc.solve(xs[0] + [0, 0.003, 0.02, 0], xs, us, 2)
    assert not good.fallback
    mpc.set_time_limit(1e-9)
    r = mpc.solve(xs[0] + [0, 0.004, 0.03, 0], xs, us, 2)
    assert r.fallback and r.mode == "fallback"
    assert all(s == "OSQP_TIME_LIMIT_REACHED" for s in r.statuses.values()), r.statuses
    np.testing.assert_allclose(r.u, good.u_seq[1])
    r2 = mpc.solve(xs[0], xs, us, 2)  # again: shifted once more
    np.testing.assert_allclose(r2.u, good.u_seq[2])
    mpc.set_time_limit(1.0)
    assert not mpc.solve(xs[0], xs, us, 2).fallback


def test_fallback_without_history_uses_the_nominal_and_bad_input_is_refused():
    body = _box()
    mpc = FamilyMPC(body, MPCConfig(tick_budget=-1.0))  # every mode skipped
    xs, us = _straight(body, mpc.N, mpc.cfg.dt)
    r = mpc.solve(xs[0], xs, us, 2)
    assert r.fallback and set(r.statuses.values()) == {"skipped"}
    np.testing.assert_allclose(r.u, us[0])
    with pytest.raises(ValueError, match="NaN"):
        mpc.solve(np.array([np.nan, 0, 0, 0]), xs, us, 2)
    with pytest.raises(ValueError, match="expected"):
        mpc.solve(xs[0], xs[:-1], us, 2)


def test_family_picks_a_sliding_mode_on_the_cone_edge_when_it_is_cheaper():
    body = _box()
    mpc = FamilyMPC(body, MPCConfig(time_limit=1.0, tick_budget=10.0))
    xs, us = _straight(body, mpc.N, mpc.cfg.dt)
    margin = mpc.cfg.stick_margin * mpc.cfg.cost_scale  # absolute hysteresis, in the objectives' units
    assert margin > 0.0
    chosen = set()
    for off in ([0, 0.01, 0, 0], [0, -0.01, 0, 0], [0, 0, 0.2, 0], [0, 0, -0.2, 0], [0, 0, 0, 0.02]):
        mpc.reset()  # unrelated states, not a closed-loop sequence: no previous prediction to linearise about
        r = mpc.solve(xs[0] + off, xs, us, 2)
        assert set(r.objectives) == {"stick", "slide_up", "slide_down"}, r.statuses
        chosen.add(r.mode)
        fn, ft, rate = r.u
        assert mpc.cfg.f_min - 1e-4 <= fn <= mpc.cfg.f_max + 1e-4 and abs(ft) <= body.mu * fn + 1e-4
        if r.mode == "stick":
            assert rate == pytest.approx(0.0, abs=1e-6)
            assert all(r.objectives["stick"] * (1 - mpc.cfg.stick_preference) - margin <= v + 1e-12
                       for v in r.objectives.values())
        else:  # on the cone edge, sliding the way the mode says, and cheaper than sticking by the margin
            sign = 1.0 if r.mode == "slide_down" else -1.0
            assert ft == pytest.approx(sign * body.mu * fn, abs=1e-4) and sign * rate > 1e-4
            assert r.objectives[r.mode] < (1 - mpc.cfg.stick_preference) * r.objectives["stick"] - margin
    assert chosen & {"slide_up", "slide_down"}, chosen  # a 1 cm / 0.2 rad error makes sliding worth it


@pytest.mark.parametrize("about", ["prediction", "nominal"])
def test_closed_loop_on_the_model_converges_with_either_linearisation(about):
    """Ticks against the MPC's own model (Euler rollout of the applied input) from 5 mm / 0.15 rad off a straight
    nominal: both linearisation points converge; the prediction-based one linearises where the slider is."""
    body = _box()
    mpc = FamilyMPC(body, MPCConfig(time_limit=1.0, tick_budget=10.0, linearise_about=about))
    n, dt = mpc.N, mpc.cfg.dt
    xs_all, us_all = _straight(body, n + 80, dt)
    x = xs_all[0] + np.array([0.0, 0.005, 0.15, 0.0])
    for k in range(80):
        r = mpc.solve(x, xs_all[k: k + n + 1], us_all[k: k + n], 2)
        assert not r.fallback, r.statuses
        if about == "prediction" and k > 0:
            xl, _ = mpc._linearisation_point(x, xs_all[k + 1: k + n + 2], us_all[k + 1: k + n + 1], 2)
            np.testing.assert_allclose(xl[0], x, atol=1e-12)  # the next point starts at the state it is given
        x = _euler_step(body, 2, x, r.u, dt)
    err = x - xs_all[80]  # within the bench's convergence thresholds after 3.2 s
    assert np.hypot(err[0], err[1]) < 2e-3 and abs(err[2]) < np.radians(1.0), err


def test_mode_rows_of_all_steps_at_once_match_the_per_step_rows():
    body = _box()
    mpc = FamilyMPC(body, MPCConfig())
    rng = np.random.default_rng(11)
    n = mpc.N
    for _ in range(5):
        modes = list(rng.choice(["stick", "slide_up", "slide_down"], n))
        ul = np.column_stack([rng.uniform(0.0, 0.08, n), rng.uniform(-0.02, 0.02, n), rng.uniform(-0.05, 0.05, n)])
        l0, u0 = mpc._bounds_template()
        l0[:] = rng.uniform(-1, 0, mpc.m)
        l1, u1, l2, u2 = l0.copy(), u0.copy(), l0.copy(), u0.copy()
        mpc._mode_rows(l1, u1, np.arange(1, n), modes[1:], ul[1:])
        for k in range(1, n):
            mpc._mode_rows(l2, u2, k, modes[k], ul[k])
        np.testing.assert_array_equal(l1, l2)
        np.testing.assert_array_equal(u1, u2)
    with pytest.raises(ValueError):
        mpc._mode_rows(l1, u1, np.arange(1, n), ["glide"] * (n - 1), ul[1:])
