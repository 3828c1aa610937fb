"""Exact solvers of the linear complementarity problem ``w = M z + q >= 0, z >= 0, z . w = 0``.

Two finite (pivoting / enumeration) methods, no iterative or Newton method:

- :func:`lemke`: Lemke's complementary pivoting with covering vector 1 and the lexicographic
  minimum-ratio rule (no cycling on degenerate problems).
- :func:`enumerate_bases`: tries every complementary basis (2^n of them; for n <= 16).
- :func:`enumerate_contact_modes`: for the contact LCP (4 rows per contact), tries every combination
  of contact modes (5^nc complementary bases).

:func:`solve_lcp` runs Lemke, checks the answer, and falls back on enumeration for small problems.
"""

from __future__ import annotations

import itertools

import numpy as np

#: Feasibility / complementarity tolerance used to accept a solution.
TOL = 1e-9
#: :func:`solve_lcp` enumerates the contact modes of LCPs with up to this many contacts when Lemke ends on a ray
#: (5^7 = 78125 square solves, about 1 s; a pushed chain of boxes gives 7: the rod and six body contacts).
MAX_ENUMERATED_CONTACTS = 7


def is_solution(M: np.ndarray, q: np.ndarray, z: np.ndarray, tol: float = TOL) -> bool:
    """True when ``z`` solves LCP(M, q): ``z, w >= -e`` and ``min(z_i, w_i) <= e`` for every i, with
    ``e = tol (1 + max |q|)`` (an absolute test, so a huge ill-conditioned ``z`` does not pass)."""
    z = np.asarray(z, float)
    w = M @ z + q
    e = tol * (1.0 + float(np.max(np.abs(q), initial=0.0)))
    return bool(np.all(np.isfinite(z)) and np.all(z >= -e) and np.all(w >= -e) and np.all(np.minimum(z, w) <= e))


def lemke(M: np.ndarray, q: np.ndarray, max_pivots: int | None = None) -> np.ndarray | None:
    """Lemke's algorithm; returns ``z`` or ``None`` on ray termination (or too many pivots)."""
    M, q = np.asarray(M, float), np.asarray(q, float)
    n = len(q)
    if np.all(q >= 0.0):
        return np.zeros(n)
    # tableau rows: [w | z | z0 | rhs] for  I w - M z - 1 z0 = q
    T = np.hstack([np.eye(n), -M, -np.ones((n, 1)), q[:, None]])
    basis = list(range(n))  # variable index in each row: w_i -> i, z_i -> n + i, z0 -> 2n
    z0 = 2 * n
    eps = 1e-10 * (1.0 + float(np.max(np.abs(T[:, :-1]))))

    def pivot(row: int, col: int) -> None:
        T[row] /= T[row, col]
        others = np.arange(n) != row
        T[others] -= np.outer(T[others, col], T[row])

    row = int(np.argmin(q))
    pivot(row, z0)
    leaving, basis[row] = basis[row], z0
    for _ in range(max_pivots or 50 * n + 100):
        entering = leaving + n if leaving < n else leaving - n
        col = T[:, entering]
        rows = np.flatnonzero(col > eps)
        if rows.size == 0:
            return None  # secondary ray
        # lexicographic minimum ratio over [rhs, B^-1 columns]
        cand = rows
        for key in [T.shape[1] - 1, *range(n)]:
            ratios = T[cand, key] / col[cand]
            m = ratios.min()
            cand = cand[ratios <= m + 1e-12 * (1.0 + abs(m))]
            if z0 in [basis[r] for r in cand]:
                cand = np.array([r for r in cand if basis[r] == z0])
            if cand.size == 1:
                break
        row = int(cand[0])
        pivot(row, entering)
        leaving, basis[row] = basis[row], entering
        if leaving == z0:
            z = np.zeros(2 * n + 1)
            for r, var in enumerate(basis):
                z[var] = T[r, -1]
            return np.maximum(z[n:2 * n], 0.0)
    return None


def enumerate_bases(M: np.ndarray, q: np.ndarray, all_solutions: bool = False, tol: float = TOL):
    """Brute force: every split of the indices into ``z_i > 0`` (basic) and ``w_i > 0``.

    Returns the first solution found (fewest basic z first), or the list of all when ``all_solutions``.
    """
    M, q = np.asarray(M, float), np.asarray(q, float)
    n = len(q)
    if n > 16:
        raise ValueError(f"enumerate_bases: n = {n} is too large for 2^n bases (at most 16)")
    found = []
    for k in range(n + 1):
        for subset in itertools.combinations(range(n), k):
            z = np.zeros(n)
            if k:
                s = list(subset)
                try:
                    z[s] = np.linalg.solve(M[np.ix_(s, s)], -q[s])
                except np.linalg.LinAlgError:
                    sol, *_ = np.linalg.lstsq(M[np.ix_(s, s)], -q[s], rcond=None)
                    z[s] = sol
            if is_solution(M, q, z, tol):
                if not all_solutions:
                    return z
                found.append(z)
    return found if all_solutions else None


#: Complementary patterns of one friction contact block ``(f_n, f_t+, f_t-, lambda)``: which of the four
#: ``z`` are basic. Separation leaves ``lambda`` free (any value >= |v_t|): it is set afterwards.
_MODES = ((), (0, 1), (0, 2), (0, 1, 3), (0, 2, 3))  # separate, stick +, stick -, slide +, slide -


def enumerate_contact_modes(M: np.ndarray, q: np.ndarray,
                            max_contacts: int = MAX_ENUMERATED_CONTACTS) -> np.ndarray | None:
    """Exact solve of a friction-contact LCP (4 rows per contact: normal, +t, -t, cone) by trying every
    combination of contact modes (separate, stick either way, slide either way): ``5^nc`` square solves.

    Returns the first solution (fewest active contacts first) or ``None`` when none exists.
    """
    M, q = np.asarray(M, float), np.asarray(q, float)
    n = len(q)
    if n % 4:
        raise ValueError(f"enumerate_contact_modes: {n} rows is not 4 per contact")
    nc = n // 4
    if nc > max_contacts:
        raise ValueError(f"enumerate_contact_modes: {nc} contacts is more than {max_contacts}")
    combos = sorted(itertools.product(range(len(_MODES)), repeat=nc), key=lambda c: sum(m > 0 for m in c))
    for combo in combos:
        s = [4 * k + i for k, m in enumerate(combo) for i in _MODES[m]]
        z = np.zeros(n)
        if s:
            try:
                z[s] = np.linalg.solve(M[np.ix_(s, s)], -q[s])
            except np.linalg.LinAlgError:
                continue
        w = M @ z + q
        for k, m in enumerate(combo):
            if m == 0:  # separated: lambda must cover the tangential slip both ways
                z[4 * k + 3] = max(0.0, -w[4 * k + 1], -w[4 * k + 2])
        if any(m == 0 for m in combo):
            w = M @ z + q
        if is_solution(M, q, z):
            return z
    return None


def solve_lcp(M: np.ndarray, q: np.ndarray, contact_blocks: bool = True) -> np.ndarray | None:
    """Solve LCP(M, q) exactly: Lemke first; if it ends on a ray, enumeration: of contact modes for a
    friction-contact LCP (``contact_blocks``, up to :data:`MAX_ENUMERATED_CONTACTS` contacts), else of all
    complementary bases (n <= 12). Lemke is not complete for these (not P-) matrices: a ray does not prove a jam.

    Returns ``None`` when no solution is found (for the contact model: the bodies jam).
    """
    z = lemke(M, q)
    if z is not None and is_solution(M, q, z):
        return z
    if contact_blocks and len(q) % 4 == 0 and len(q) // 4 <= MAX_ENUMERATED_CONTACTS:
        return enumerate_contact_modes(M, q)
    if len(q) <= 12:
        return enumerate_bases(M, q)
    return None
