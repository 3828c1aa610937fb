"""The compiled LCP kernels (:mod:`ca3p_planner.kernels.lcp` through :mod:`ca3p_planner.lcp`) against the numpy
solver they replace (``tests/ca3p_planner/reference/lcp.py``) on random PSD, P- and indefinite matrices,
including the degenerate problems where Newton stalls and Lemke or the regularised retry answers.

numba's LAPACK is scipy's OpenBLAS, numpy's its own build: ``gesv`` may differ in the last bit for n >= 6.
Where the solution is unique (P-matrices, the step model's friction LCPs) the kernels give the reference's
solution to 1e-12; where it is not (rank-deficient PSD) they give a solution as good, with the same ``w``;
where none exists, the same verdict (method, residual above the tolerance)."""

import os
import sys
from collections import Counter

import numpy as np
import pytest

from ca3p_planner import lcp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "reference"))
import lcp as ref  # noqa: E402  (the numpy reference)

TOL = 1e-12


UNIQUE = (0, 2)  # the kinds of _problems with a P-matrix: one solution


def _problems(seed, count):
    """Random LCPs ``(kind, M, q)``: P-matrices, rank-deficient PSD, indefinite, singular, planted or random q."""
    rng = np.random.default_rng(seed)
    for trial in range(count):
        n = int(rng.integers(1, 16))
        kind = trial % 5
        if kind == 0:  # positive definite, nonsymmetric
            B = rng.normal(size=(n, n))
            M = B @ B.T + 0.5 * np.eye(n) + (B - B.T)
        elif kind == 1:  # rank deficient PSD
            B = rng.normal(size=(n, max(1, n // 2)))
            M = B @ B.T
        elif kind == 2:  # triangular P-matrix
            M = np.triu(rng.normal(size=(n, n)) * 3.0, 1) + np.diag(rng.uniform(0.2, 2.0, n))
        elif kind == 3:  # indefinite: Newton may stall, Lemke may fail
            M = rng.normal(size=(n, n))
        else:  # duplicated rows and columns: singular principal blocks
            B = rng.normal(size=(n, max(1, n // 3)))
            M = B @ B.T
            M[:, -1] = M[:, 0]
            M[-1] = M[0]
        if rng.random() < 0.5:
            z = np.where(rng.random(n) < 0.5, rng.random(n), 0.0)
            w = np.where(z > 0, 0.0, rng.random(n))
            q = w - M @ z
        else:
            q = rng.normal(size=n)
        yield kind, M, q


def _friction_problems():
    """Contact LCPs of the step model: two sticking points on one face (redundant friction), a jam."""
    from ca3p_planner.contact_lcp import PUSHER, TARGET, BodyState, Contact, build_lcp

    A = np.diag([1.0, 1.0, 1 / 0.03**2])
    out = []
    for gap in (0.0, 1e-4, -1e-3):
        bodies = {TARGET: BodyState(np.zeros(2), A=A),
                  PUSHER: BodyState(np.array([-0.05, 0.0]), twist=np.array([0.05, 0.0, 0.0])),
                  1: BodyState(np.array([0.1, 0.0]), twist=np.zeros(3))}
        contacts = [Contact(PUSHER, TARGET, np.array([-0.05, 0.0]), np.array([1.0, 0.0]), 0.0, 0.3),
                    Contact(TARGET, 1, np.array([0.05, 0.02]), np.array([1.0, 0.0]), gap, 0.4),
                    Contact(TARGET, 1, np.array([0.05, -0.02]), np.array([1.0, 0.0]), gap, 0.4)]
        M, q, *_ = build_lcp(contacts, bodies, 0.05)
        out.append((M, q))
    return out


def _same(a, b, unique, tol=1e-10):
    """``a`` (kernel) answers the LCP as the reference's ``b`` does (see the module docstring)."""
    assert a.method == b.method
    if unique:
        assert a.iterations == b.iterations
        np.testing.assert_allclose(a.z, b.z, rtol=0, atol=TOL)
        np.testing.assert_allclose(a.w, b.w, rtol=0, atol=TOL)
        assert a.residual == pytest.approx(b.residual, rel=1e-9, abs=TOL)
    elif b.residual < tol:
        assert a.residual < tol
        np.testing.assert_allclose(a.w, b.w, rtol=0, atol=1e-8)
    else:
        assert a.residual >= tol


def test_solve_lcp_matches_reference_and_covers_every_method():
    methods = Counter()
    cases = [*_problems(3, 400), *((0, M, q) for M, q in _friction_problems())]
    for kind, M, q in cases:
        got, want = lcp.solve_lcp(M, q), ref.solve_lcp(M, q)
        _same(got, want, kind in UNIQUE)
        methods[want.method] += 1
    assert {"trivial", "fb_newton", "lemke", "regularised"} <= set(methods), methods


def test_solve_lcp_options_match_reference():
    for kind, M, q in _problems(5, 60):
        for tol, max_iter in ((1e-6, 5), (1e-12, 80)):
            _same(lcp.solve_lcp(M, q, tol, max_iter), ref.solve_lcp(M, q, tol, max_iter), kind in UNIQUE, tol)


def test_fb_newton_polish_lemke_match_reference():
    rng = np.random.default_rng(9)
    stalled = lemke_failed = 0
    for kind, M, q in _problems(13, 200):
        z0 = rng.random(len(q)) if rng.random() < 0.5 else None
        zr, itr, str_ = ref.fb_newton(M, q, 1e-10, 50, z0)
        stalled += str_
        # polish and the residual on the same z: only gelsd's round-off apart
        atol = 1e-9 if kind in (1, 4) else TOL  # singular M_BB: the least-squares solution is ill-conditioned
        np.testing.assert_allclose(lcp.polish(M, q, zr), ref.polish(M, q, zr), rtol=0, atol=atol)
        assert lcp.lcp_residual(M, q, zr) == pytest.approx(ref.lcp_residual(M, q, zr), rel=1e-12, abs=1e-15)
        if kind in UNIQUE:
            z, it, st = lcp.fb_newton(M, q, 1e-10, 50, z0)
            assert (it, st) == (itr, str_)
            np.testing.assert_allclose(z, zr, rtol=0, atol=TOL)
        zl, pl, ok = lcp.lemke(M, q)  # elementwise pivoting, no LAPACK: the same floats
        zlr, plr, okr = ref.lemke(M, q)
        assert (pl, ok) == (plr, okr)
        if ok:
            np.testing.assert_allclose(zl, zlr, rtol=0, atol=TOL)
        else:
            assert zl is None and zlr is None
            lemke_failed += 1
    assert stalled and lemke_failed  # the degenerate paths ran


def test_empty_and_invalid_problems():
    res = lcp.solve_lcp(np.zeros((0, 0)), np.zeros(0))
    assert res.method == "trivial" and res.z.shape == (0,)
    with pytest.raises(ValueError):
        lcp.solve_lcp(np.eye(2), np.array([1.0, np.nan]))
    with pytest.raises(ValueError):
        lcp.solve_lcp(np.eye(3), np.zeros(2))
