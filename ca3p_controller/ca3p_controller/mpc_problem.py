"""The MPC's quadratic program: variable and row layout, the fixed sparsity pattern of its constraint matrix,
the cost, and the bounds of each contact mode (the solve loop is :class:`~ca3p_controller.mpc.FamilyMPC`).

Decision variables ``z = (dx_0..dx_N, du_0..du_{N-1})``: deviations from the linearisation point (the
previous prediction shifted by one step, or the nominal; the cost's linear term measures them from the
nominal). Rows: initial state (4), dynamics (4N), per step ``f_n`` bounds, the two friction-cone faces
``f_t -/+ mu f_n`` and ``slide_rate`` bounds (4N), contact-offset bounds for steps 1..N (N). The modes
(``stick``, ``slide_up``, ``slide_down``) share the matrix and differ only in bounds. Pure numpy/scipy, no ROS.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.mechanics import PushedBody

from .mpc_model import NU, NX

if TYPE_CHECKING:
    from .mpc import MPCConfig

MODES = ("stick", "slide_up", "slide_down")


class MPCProblem:
    """The QP of one target body and :class:`~ca3p_controller.mpc.MPCConfig`: its layout (``nz`` variables,
    ``m`` rows, horizon ``N``), the CSC pattern that every tick's linearisation fills, the cost ``P`` and
    the bounds. Built once; per tick only the matrix values and the bounds change."""

    def __init__(self, body: PushedBody, cfg: MPCConfig):
        self.body, self.cfg = body, cfg
        n = self.N = int(cfg.horizon)
        if n < 2 or cfg.dt <= 0:
            raise ValueError(f"MPCConfig: horizon must be >= 2 and dt > 0, got {cfg.horizon}, {cfg.dt}")
        self.nz = NX * (n + 1) + NU * n
        self._iu0 = NX * (n + 1)  # first input variable
        self._r_in = NX * (n + 1)  # first input row (after the initial-state and dynamics rows)
        self._r_s = self._r_in + 4 * n  # first contact-offset row
        self.m = self._r_s + n
        self._build_pattern()
        #: cost weights per variable (x cost_scale): stage q, terminal q_final, input r
        self._wdiag = cfg.cost_scale * np.concatenate([np.tile(cfg.q, n), cfg.q_final, np.tile(cfg.r, n)])
        p = sp.diags(self._wdiag).tocsc()
        p.data = np.maximum(p.data, 0.0)
        self._P = sp.triu(p, format="csc")
        self._q = np.zeros(self.nz)

    def iu(self, k: int) -> int:
        """Index of step ``k``'s first input variable in ``z``."""
        return self._iu0 + NU * k

    def _build_pattern(self):
        n, mu = self.N, self.body.mu
        rows, cols = [], []
        rows += list(range(NX))
        cols += list(range(NX))  # initial state: dx_0 (value 1)
        # dynamics rows 4 + 4k + i: A_k (dense 4x4) dx_k + B_k (dense 4x3) du_k - dx_{k+1}
        k = np.arange(n)
        ri = NX + NX * k[:, None, None] + np.arange(NX)[None, :, None]
        ca = NX * k[:, None, None] + np.arange(NX)[None, None, :]
        cb = self._iu0 + NU * k[:, None, None] + np.arange(NU)[None, None, :]
        ra = np.broadcast_to(ri, (n, NX, NX))
        rb = np.broadcast_to(ri, (n, NX, NU))
        rows += list(ra.ravel()) + list(rb.ravel())
        cols += list(np.broadcast_to(ca, (n, NX, NX)).ravel()) + list(np.broadcast_to(cb, (n, NX, NU)).ravel())
        rm = NX + NX * k[:, None] + np.arange(NX)[None, :]
        rows += list(rm.ravel())
        cols += list((NX * (k[:, None] + 1) + np.arange(NX)[None, :]).ravel())  # -dx_{k+1}
        fixed_vals = []  # (value) for the rows after the dynamics, in order
        for kk in range(n):
            r0, c0 = self._r_in + 4 * kk, self._iu0 + NU * kk
            entries = [(r0, c0, 1.0), (r0 + 1, c0 + 1, 1.0), (r0 + 1, c0, -mu), (r0 + 2, c0 + 1, -1.0),
                       (r0 + 2, c0, -mu), (r0 + 3, c0 + 2, 1.0)]
            for r, c, v in entries:
                rows.append(r)
                cols.append(c)
                fixed_vals.append(v)
        for kk in range(1, n + 1):
            rows.append(self._r_s + kk - 1)
            cols.append(NX * kk + 3)
            fixed_vals.append(1.0)
        rows, cols = np.asarray(rows), np.asarray(cols)
        order = np.lexsort((rows, cols))  # CSC order: by column, then row
        if len(np.unique(cols * self.m + rows)) != len(rows):
            raise RuntimeError("MPC pattern has duplicate entries")
        self._pattern_rows, self._pattern_cols = rows[order], cols[order]
        self._perm = np.empty_like(order)
        self._perm[order] = np.arange(len(order))  # entry (in build order) -> position in CSC data
        self._fixed = np.concatenate([np.ones(NX), np.full(NX * n, -1.0), np.asarray(fixed_vals)])
        indptr = np.searchsorted(self._pattern_cols, np.arange(self.nz + 1))
        self._indptr, self._indices = indptr, self._pattern_rows

    def _ax_values(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """CSC data vector for the linearisation ``A`` (N, 4, 4), ``B`` (N, 4, 3)."""
        build = np.concatenate([self._fixed[:NX], A.ravel(), B.ravel(), self._fixed[NX:]])
        out = np.empty_like(build)
        out[self._perm] = build
        return out

    def _csc(self, data: np.ndarray) -> sp.csc_matrix:
        return sp.csc_matrix((data, self._indices, self._indptr), shape=(self.m, self.nz))

    def _bounds_template(self):
        l, u = np.full(self.m, -np.inf), np.full(self.m, np.inf)
        l[: self._r_in] = u[: self._r_in] = 0.0
        return l, u

    def _bounds(self, x0, xl, ul, us, d, face: int, nominal_modes):
        """Common bounds and the per-mode overrides, for deviations from the linearisation point ``(xl, ul)``.

        ``us`` is the nominal's input (where it pushes, ``f_n >= f_min``); ``d`` the one-step predictions of
        ``(xl, ul)``."""
        cfg, mu, n = self.cfg, self.body.mu, self.N
        l, u = self._bounds_template()
        e0 = np.asarray(x0, float) - xl[0]
        e0[2] = wrap_angle(e0[2])
        l[:NX] = u[:NX] = e0
        res = -(d - xl[1:])  # A dx + B du - dx+ = -(x_k + dt f - x_{k+1})
        l[NX: self._r_in] = u[NX: self._r_in] = res.ravel()
        fn, ft, sr = ul[:, 0], ul[:, 1], ul[:, 2]
        r = self._r_in + 4 * np.arange(n)
        l[r], u[r] = np.minimum(cfg.f_min, us[:, 0]) - fn, cfg.f_max - fn  # f_min only where the nominal pushes
        u[r + 1] = -(ft - mu * fn)
        u[r + 2] = -(-ft - mu * fn)
        l[r + 3], u[r + 3] = -cfg.slide_rate_max - sr, cfg.slide_rate_max - sr
        steps = np.arange(1, n)
        self._mode_rows(l, u, steps, nominal_modes[1:n], ul[steps])  # later steps: the nominal's mode
        lim = float(self.body.offset_limit(face))
        rs = self._r_s + np.arange(n)
        # a contact already beyond the limit (measured) may stay where it is, not further out
        lim_k = np.maximum(lim, np.abs(float(x0[3])))
        l[rs], u[rs] = -lim_k - xl[1:, 3], lim_k - xl[1:, 3]
        return l, u

    def _mode_rows(self, l, u, ks, modes, uks):
        """Bounds of steps ``ks`` (an index or an array of distinct ones) for contact ``modes`` (one per step, or
        one for all), as deviations from the linearisation inputs ``uks`` ((3,) or (len(ks), 3)), vectorised."""
        cfg, mu = self.cfg, self.body.mu
        k = np.atleast_1d(np.asarray(ks, int))
        m = np.broadcast_to(np.asarray(modes), k.shape)
        bad = ~np.isin(m, MODES)
        if np.any(bad):
            raise ValueError(f"unknown contact mode {m[bad][0]!r}")
        uk = np.asarray(uks, float).reshape(len(k), 3)
        fn, ft, sr = uk[:, 0], uk[:, 1], uk[:, 2]
        r = self._r_in + 4 * k
        st, dn, up = m == "stick", m == "slide_down", m == "slide_up"
        l[r[st] + 3] = u[r[st] + 3] = -sr[st]
        sl = ~st  # sliding needs a force on the cone edge, not a force-free glide
        l[r[sl]] = np.maximum(l[r[sl]], cfg.f_min - fn[sl])
        # slide_down: slide_rate >= 0 with f_t = +mu f_n; slide_up: slide_rate <= 0 with f_t = -mu f_n
        l[r[dn] + 1] = u[r[dn] + 1] = -(ft[dn] - mu * fn[dn])
        l[r[dn] + 3], u[r[dn] + 3] = -sr[dn], cfg.slide_rate_max - sr[dn]
        l[r[up] + 2] = u[r[up] + 2] = -(-ft[up] - mu * fn[up])
        l[r[up] + 3], u[r[up] + 3] = -cfg.slide_rate_max - sr[up], -sr[up]
