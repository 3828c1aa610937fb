"""LCP solver: residuals on a battery, exact solutions by basis enumeration, the fallback path."""

import itertools

import numpy as np
import pytest
from ca3p_planner.contact_lcp import PUSHER, TARGET, BodyState, Contact, build_lcp

from ca3p_planner import lcp


def enumerate_solutions(M, q):
    """Every solution of a small LCP, by trying all 2^n complementary bases."""
    n = len(q)
    out = []
    for basic in itertools.product([False, True], repeat=n):
        b = np.array(basic)
        z = np.zeros(n)
        if b.any():
            try:
                z[b] = np.linalg.solve(M[np.ix_(b, b)], -q[b])
            except np.linalg.LinAlgError:
                continue
        w = M @ z + q
        if np.all(z >= -1e-12) and np.all(w >= -1e-12):
            out.append(z)
    return out


def planted(M, rng):
    """A q for which the LCP (M, q) has a solution: pick complementary z*, w* and set q = w* - M z*."""
    n = len(M)
    z = np.where(rng.random(n) < 0.5, rng.random(n), 0.0)
    w = np.where(z > 0, 0.0, rng.random(n))
    return w - M @ z


def p_matrix(rng, n):
    if rng.random() < 0.5:  # positive definite, nonsymmetric
        B = rng.normal(size=(n, n))
        return B @ B.T + 0.5 * np.eye(n) + (B - B.T)
    # triangular with a positive diagonal: every principal minor > 0, far from symmetric
    return np.triu(rng.normal(size=(n, n)) * 3.0, 1) + np.diag(rng.uniform(0.2, 2.0, n))


def test_residual_below_1e8_on_random_psd_and_p_matrices():
    rng = np.random.default_rng(7)
    for trial in range(120):
        n = int(rng.integers(2, 20))
        if trial % 2:
            B = rng.normal(size=(n, max(1, n // 2)))
            M = B @ B.T  # positive semidefinite, rank deficient
        else:
            M = p_matrix(rng, n)
        q = planted(M, rng)
        res = lcp.solve_lcp(M, q)
        assert res.residual < 1e-8, (trial, res.method)
        assert res.residual == pytest.approx(lcp.lcp_residual(M, q, res.z))
        assert np.all(res.z >= 0) and np.allclose(res.w, M @ res.z + q)


def test_p_matrix_solution_equals_enumeration():
    rng = np.random.default_rng(11)
    for _ in range(40):
        n = int(rng.integers(2, 7))
        M = p_matrix(rng, n)
        q = rng.normal(size=n)
        exact = enumerate_solutions(M, q)
        assert len(exact) == 1  # a P-matrix LCP has exactly one solution
        res = lcp.solve_lcp(M, q)
        assert res.z == pytest.approx(exact[0], abs=1e-9)


def test_known_small_problem():
    # w1 = 2 z1 + z2 - 5, w2 = z1 + 2 z2 - 6: both basic -> z = (4/3, 7/3), w = 0
    res = lcp.solve_lcp(np.array([[2.0, 1.0], [1.0, 2.0]]), np.array([-5.0, -6.0]))
    assert res.z == pytest.approx([4 / 3, 7 / 3]) and res.w == pytest.approx([0, 0], abs=1e-12)
    triv = lcp.solve_lcp(np.eye(2), np.array([1.0, 0.0]))
    assert triv.method == "trivial" and np.all(triv.z == 0)


def friction_problem(rng):
    """A pusher-box-box (or box-fixed) chain like the interaction model builds: nonsymmetric M."""
    a = 1.0 / 726.1
    A = np.diag([1.0, 1.0, 1.0 / a])
    n = np.array([1.0, 0.0])
    dy = rng.uniform(-0.05, 0.05)
    bodies = {PUSHER: BodyState(np.array([0.0, dy]), twist=np.array([rng.uniform(0.01, 0.2),
                                                                     rng.uniform(-0.05, 0.05), 0.0])),
              TARGET: BodyState(np.array([0.035, 0.0]), A=A),
              1: BodyState(np.array([0.105, rng.uniform(-0.05, 0.05)]), A=A * rng.uniform(0.3, 2.0))}
    contacts = [Contact(PUSHER, TARGET, np.array([0.0, dy]), n, 0.0, 0.3),
                Contact(TARGET, 1, np.array([0.07, rng.uniform(-0.06, 0.0)]), n, 0.0, 0.3),
                Contact(TARGET, 1, np.array([0.07, rng.uniform(0.0, 0.06)]), n, rng.uniform(0, 0.002), 0.3)]
    if rng.random() < 0.5:
        bodies[2] = BodyState(np.array([0.175, 0.0]), A=A)
        contacts.append(Contact(1, 2, np.array([0.14, rng.uniform(-0.06, 0.06)]),
                                np.array([np.cos(0.1), np.sin(0.1)]), rng.uniform(0, 0.003), 0.3))
    M, q, *_ = build_lcp(contacts, bodies, 0.05)
    return M, q


def test_friction_contact_problems():
    rng = np.random.default_rng(5)
    for _ in range(60):
        M, q = friction_problem(rng)
        assert not np.allclose(M, M.T)  # the friction rows make it nonsymmetric
        res = lcp.solve_lcp(M, q)
        assert res.residual < 1e-8, res.method


def test_fallback_when_newton_is_cut_short():
    # Murty's hard problem for pivoting, and a degenerate one; with one Newton iteration the
    # Newton method cannot finish: a fallback must deliver the solution.
    n = 8
    M = np.triu(2.0 * np.ones((n, n)), 1) + np.eye(n)
    q = -np.ones(n)
    res = lcp.solve_lcp(M, q, max_iter=1)
    assert res.method in ("lemke", "regularised")
    assert res.residual < 1e-8
    assert res.z == pytest.approx(enumerate_solutions(M, q)[0], abs=1e-9)


def test_lemke_alone_and_stalling_newton():
    # degenerate: M singular, many solutions (z1 + z2 = 1 on a segment); FB Newton stalls at the kink
    M = np.array([[1.0, 1.0], [1.0, 1.0]])
    q = np.array([-1.0, -1.0])
    z, pivots, ok = lcp.lemke(M, q)
    assert ok and lcp.lcp_residual(M, q, z) < 1e-12 and pivots >= 1
    res = lcp.solve_lcp(M, q)
    assert res.residual < 1e-10 and res.z.sum() == pytest.approx(1.0)
    # no solution (w1 = -z1 - 1 < 0 always): the best attempt reports a large residual
    bad = lcp.solve_lcp(np.array([[-1.0]]), np.array([-1.0]))
    assert bad.residual > 0.1


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="NaN"):
        lcp.solve_lcp(np.eye(2), np.array([np.nan, 1.0]))
    with pytest.raises(ValueError, match="M"):
        lcp.solve_lcp(np.eye(3), np.ones(2))


def test_newton_stalls_on_a_p_matrix_and_lemke_takes_over():
    # an upper-triangular P-matrix (unique solution) on which the damped Newton method stalls far away
    M = np.array([[2.0, -4.0, -1.0, 1.0, 3.0, -1.0], [0.0, 2.0, 4.0, -9.0, 6.0, 4.0],
                  [0.0, 0.0, 1.0, -9.0, 8.0, 4.0], [0.0, 0.0, 0.0, 2.0, -7.0, 0.0],
                  [0.0, 0.0, 0.0, 0.0, 2.0, 6.0], [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
    q = np.array([-3.0, -3.0, -3.0, 4.0, -3.0, -3.0])
    z, _, stalled = lcp.fb_newton(M, q)
    assert stalled and lcp.lcp_residual(M, q, z) > 1.0
    res = lcp.solve_lcp(M, q)
    assert res.method == "lemke" and res.residual < 1e-10
    assert res.z == pytest.approx(enumerate_solutions(M, q)[0], abs=1e-9)
