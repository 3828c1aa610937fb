"""Linear time-varying MPC of the pusher-slider with a family of contact modes (Hogan & Rodriguez).

State ``x = (X, Y, theta, s)``: the target's **centroid-frame** pose in ``world`` (m, m, rad; see
:meth:`ca3p_planner.mechanics.PushedBody.centroid_pose`) and the contact offset ``s`` on the pushed face
(m, from the face midpoint along its tangent). Input ``u = (f_n, f_t, slide_rate)`` (normalised forces in
m/s, and ds/dt in m/s), as in docs/step_model.md. Dynamics (the suite's one model,
:mod:`ca3p_planner.mechanics`): ``X' = R(theta) A J_c(s)^T f``, ``s' = slide_rate``; discretised with one
explicit Euler step of ``dt`` and linearised (:func:`linearise`) about a reference trajectory (see the defaults
below: the shifted previous prediction, else the nominal); the one-step residual of
that trajectory enters the dynamics rows' bounds, so an inconsistent nominal is tracked as well as it can be.

One QP per mode of the first step (``stick``, ``slide_up``, ``slide_down``; later steps follow the
nominal's mode, i.e. sticking for a sticking nominal) is **set up once** with a fixed sparsity pattern. All
three share the constraint matrix (the modes differ only in bounds), so each tick computes one ``Ax`` and
per-mode ``l``/``u`` and calls ``update`` + ``solve`` (warm started by OSQP from its previous solution).
Each QP has OSQP's ``time_limit``; the cheapest solved mode is applied (with a hysteresis in favour of the
nominal's own mode); when none solves, the shifted previous solution is used (:attr:`MPCResult.fallback`).

Defaults (:class:`MPCConfig`), where they depart from docs/paper_notes.md#mpc-settings (tuned on ca3p-mpc-bench against
plants with mu and c off by +-20 %, a late noisy camera and the executor's default replan thresholds): horizon 20 x
0.04 s (the reference's 35 x 0.03 s spans ~1 s; one step per 25 Hz tick; 0.8 s corrects offsets sooner than 1 s, see
below), stage weights diag(200, 200, 10, 0) and terminal 200 x those (the reference's 10 diag(3, 3, 0.1, 0): a 1 cm
lateral error then weighs as much as 2.6 deg; with the reference's ratio the MPC first cancels the angle, the lateral
error of a 1 cm / 15 deg start meanwhile grows past the 2 cm replan threshold; theta 0.1 -> 10 per unit: 15 deg
offsets settle within 1 deg in < 3 s), input weights 0.5 diag(1, 1, 0.4) (0.01 on the slide rate chattered between the
sliding modes under camera noise; 0.05 with the doubled position weights let single sliding ticks jolt the converged
angle by ~1 deg on the mu x 1.2 / c x 0.8 plant), OSQP without Ruiz scaling (a third of the iterations on these
problems), a hysteresis for the nominal's own mode (another must be 15 % and 0.005 cheaper: with a relative margin
alone, converged ticks chattered into sliding and jolted the angle by ~1 deg), ``f_min >= 0.01`` wherever the nominal
pushes and in the sliding modes (a rod at zero force grazes the face and loses it after small angle errors).
Linearisation about the nominal by default; ``linearise_about="prediction"`` linearises about the previous tick's
prediction shifted by one step and started at the measured state (real-time iteration: against a plant whose friction
differs the contact offset drifts centimetres from the nominal's, and a model linearised at the nominal's offset
predicts the wrong lever arm; the linear term of the cost then carries the nominal). It is off because in the pybullet
face-switch test it stopped 12.6 mm short of a segment end.

Issue 7 retune (closed loop as ``ca3p-mpc-bench --no-time-limits``, plant noise seed 0; "conv" = the worst time to < 2
mm / < 1 deg over the offset cases x 4 plants, "curved" = the worst final error of the curved case; "hard" = only the
offset 1cm+15deg / -1cm-15deg cases). Before: horizon 25, q (100, 100, 10), r (0.5, 0.5, 0.05), scaling 10: conv 3.08
s, curved 2.39 mm, solve-time table CPU p99 10.5 ms (2140 OSQP iterations p99 per tick, no time limits). Steps:
scaling 0 alone: CPU p99 3.4 ms (490 iterations), hard conv 3.56 s, curved 2.43 mm; + q (200, 200, 10): hard 3.08 s,
curved 1.68 mm; + horizon 20: hard 2.64 s, curved 1.41 mm, but 3.48 s on offset -1cm+15deg (single sliding ticks after
convergence); + r (0.5, 0.5, 0.2): conv 2.68 s, curved 1.55 mm, solve-time table CPU p99 2.5-3.5 ms (load). With noise
seeds 1 / 2 instead: conv 3.08 / 2.92 s, curved 2.08 / 1.63 mm (the old defaults: 3.04 / 3.68 s, 1.96 / 2.54 mm): the
convergence time is decided by late single-tick jolts and stays near the 3 s target. r (0.3, 0.3, 0.2) was about as
good (seeds 0 / 1 / 2: 2.56 / 2.84 / 3.00 s, <= 1.76 / 2.12 / 1.65 mm) but put a 2.2 s glitch into the straight case.
Tried and not taken (scaling 0): dt 0.05 (hard 3.52 s), horizon 32 (hard 3.64 s), q (400, 400, 20) (hard 3.12 s), q
(300, 300, 10) (hard 3.56 s), q (100, 100, 5) (hard 3.52 s); with horizon 20 and q (200, 200, 10): stick_margin 0.01 /
0.02 / 0.04 (conv 3.56 / 3.56 / 3.52 s), r (0.5, 0.5, 0.5) (conv 3.48 s).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import osqp
import scipy.sparse as sp
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_planner.mechanics import F_MAX, SLIDE_RATE_MAX, PushedBody

MODES = ("stick", "slide_up", "slide_down")
NX, NU = 4, 3
_OK = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)


@dataclass
class MPCConfig:
    """MPC settings, state order (x, y, theta, s); where the defaults depart from docs/paper_notes.md#mpc-settings:
    see the module docstring."""

    #: steps (the reference: 35 x 0.03 s). 20 x 0.04 s = 0.8 s, one step per 25 Hz tick. Was 25 (~1 s): with the weights
    #: below the shorter horizon corrects offsets sooner (bench, no time limits, worst of the 1cm+15deg / -1cm-15deg
    #: offsets on the 4 plants: 25 steps 3.08 s, 20 steps 2.64 s; see the module docstring) and is cheaper
    horizon: int = 20
    dt: float = 0.04  #: s per MPC step
    #: stage weights diag(200, 200, 10, 0) (see the module docstring; bench: (30, 30, 10) let the lateral error of
    #: a 1 cm / 15 deg start pass the 2 cm replan threshold on two of the four mismatched plants; (100, 100, 10)
    #: left the curved case 2.4 mm from its end on mu x 1.2 / c x 0.8, (200, 200, 10) 1.7 mm (horizon 25, scaling 0))
    q: tuple = (200.0, 200.0, 10.0, 0.0)
    q_final: tuple = (40000.0, 40000.0, 2000.0, 0.0)  #: terminal weights, 200 * q
    #: input weights 0.5 diag(1, 1, 0.4): 0.01 on the slide rate (the reference's) chattered under noise; 0.05
    #: with the position weights above made single sliding ticks after convergence (a ~1 deg jolt of the angle:
    #: the true plant's cone differs) that pushed the offset cases' convergence time past 3 s (bench: 3.48 s)
    r: tuple = (0.5, 0.5, 0.2)
    time_limit: float = 0.006  #: s, OSQP time limit per QP (wall clock)
    tick_budget: float = 0.02  #: s; modes not yet solved when this has passed are skipped (deadline 0.04 s)
    eps_abs: float = 1e-5
    eps_rel: float = 1e-3
    max_iter: int = 2000
    #: OSQP's Ruiz scaling iterations (OSQP's default 10). 0: the solve-time table took a third of the iterations
    #: (p99 3 warm QPs per tick 490 instead of 2140, CPU p99 3.4 ms instead of 10.5 ms, no time limits)
    scaling: int = 0
    f_max: float = F_MAX  #: largest normal force (m/s, normalised)
    #: smallest normal force (m/s) on steps where the nominal pushes: the rod keeps pressing (with 0 it may
    #: graze the face and separate after a kick)
    f_min: float = 0.01
    slide_rate_max: float = SLIDE_RATE_MAX  #: m/s
    shift_warm_start: bool = False  #: warm start from the shifted previous solution (else OSQP's own)
    #: linearisation point: ``"prediction"`` = the previous tick's predicted trajectory shifted by one step and
    #: started at the measured state (real-time iteration: the contact offset and angle the slider really has,
    #: not the nominal's), ``"nominal"`` = the nominal (falls back to it after a reset or a fallback)
    #: Default "nominal": with "prediction" the sim's face-switch test stopped 12.6 mm short of a segment end (the
    #: rod held still while settling; the bench's paper-plan cases failed the same way), with "nominal" it passes.
    linearise_about: str = "nominal"
    #: steps at the start of the horizon that the sliding modes keep on the cone edge (the reference: 1; bench: 4
    #: or 8 pushed the slider along the cone edge too long and failed 10 of 12 offset cases)
    slide_steps: int = 1
    #: ``|slide_rate| <= slide_ratio * f_n`` on every step: the contact slides only while the rod pushes (at
    #: ``f_n = f_min`` a sliding mode otherwise glides the rod along the face at full rate without closing the
    #: gap; the bench then saw the nominal run 6 mm ahead before contact). Off by default: with 2.0 the bench
    #: converged from 15 deg in 4.4 s instead of 2.5 s (sliding at low force is how the MPC turns the slider).
    slide_ratio: float = float("inf")
    #: another mode must be this fraction cheaper than the nominal's own first-step mode (usually sticking) to be
    #: chosen: hysteresis against mode chatter under measurement noise (0 = the reference's plain cheapest)
    stick_preference: float = 0.15  #: (0.3 before the position weights were raised; 0.15 converged faster)
    #: and by this much in absolute cost (before ``cost_scale``): near convergence the costs are tiny and their
    #: ratios noise, and a sliding step then jolts the angle by ~1 deg (bench: single glitches after convergence)
    stick_margin: float = 0.005
    #: the QP's P (and linear term) are multiplied by this (conditioning only; the minimiser is the same): 0.01 took
    #: a third of the OSQP iterations of 1.0 with the weights above (p99 CPU per tick 6 ms instead of 9 ms)
    cost_scale: float = 0.01
    #: ticks after :meth:`FamilyMPC.reset` (a new contact) that only the sticking QP is solved: the executor starts
    #: pushing at an estimated gap <= 1 mm, and a sliding mode at ``f_min`` then glides the rod along a face it
    #: does not touch yet while the nominal runs away (bench: 6 mm of lag in 3 ticks from a 1 cm / 15 deg start).
    #: Off by default: with 1-3 the clock lag vanished but the lateral error of adverse 1 cm / 15 deg starts on the
    #: c x 1.2 plants then passed the 2 cm replan threshold (sliding at once is how the MPC turns the slider back)
    stick_first_ticks: int = 0
    osqp_settings: dict = field(default_factory=dict)  #: further OSQP settings (rho, sigma, scaling, ...)


@dataclass
class MPCResult:
    """One tick's outcome. ``u`` absolute first input ``(f_n, f_t, slide_rate)``; ``u_seq`` (N, 3) absolute."""

    u: np.ndarray
    mode: str
    fallback: bool
    solve_time: float  #: s, wall time of the whole tick (matrix updates + all QPs)
    cpu_time: float = 0.0  #: s, CPU time of this thread over the same span (immune to preemption)
    statuses: dict = field(default_factory=dict)  #: mode -> OSQP status string (or 'skipped')
    objectives: dict = field(default_factory=dict)  #: mode -> full cost (x cost_scale) of a solved mode
    u_seq: np.ndarray | None = None
    x_pred: np.ndarray | None = None  #: (N+1, 4) predicted absolute states (None on fallback)


def dynamics(body: PushedBody, face: int, x, u) -> np.ndarray:
    """Continuous dynamics ``x' = f(x, u)`` (..., 4) for states (..., 4) and inputs (..., 3)."""
    x, u = np.asarray(x, float), np.asarray(u, float)
    xi = body.twist(face, x[..., 3], u[..., 0], u[..., 1])
    c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
    return np.stack([c * xi[..., 0] - s * xi[..., 1], s * xi[..., 0] + c * xi[..., 1], xi[..., 2], u[..., 2]], -1)


def linearise(body: PushedBody, face: int, xs, us, dt: float, h: float = 1e-6):
    """Discrete Jacobians of ``x+ = x + dt f(x, u)`` about ``(xs, us)`` (N, 4), (N, 3).

    Returns ``A`` (N, 4, 4), ``B`` (N, 4, 3) and ``d`` (N, 4) = ``x_k + dt f(x_k, u_k)`` (the one-step
    prediction). Derivatives in ``theta`` and the inputs are exact (the twist is linear in the forces);
    the derivative in ``s`` is a central difference of the model's twist.
    """
    xs, us = np.atleast_2d(np.asarray(xs, float)), np.atleast_2d(np.asarray(us, float))
    n = len(xs)
    s, th = xs[:, 3], xs[:, 2]
    c, sn = np.cos(th), np.sin(th)
    rot = np.stack([np.stack([c, -sn], -1), np.stack([sn, c], -1)], -2)  # (N, 2, 2)
    drot = np.stack([np.stack([-sn, -c], -1), np.stack([c, -sn], -1)], -2)
    # one vectorised twist call (the per-tick Python cost): at (s, u), s +- h, and the unit forces
    one, zero = np.ones(n), np.zeros(n)
    tw = body.twist(face, np.concatenate([s, s + h, s - h, s, s]),
                    np.concatenate([us[:, 0], us[:, 0], us[:, 0], one, zero]),
                    np.concatenate([us[:, 1], us[:, 1], us[:, 1], zero, one])).reshape(5, n, 3)
    xi, dxi_ds = tw[0], (tw[1] - tw[2]) / (2 * h)
    xi_n, xi_t = tw[3], tw[4]  # d xi / d f_n, d xi / d f_t
    jx = np.zeros((n, NX, NX))
    jx[:, 0:2, 2] = np.einsum("nij,nj->ni", drot, xi[:, :2])
    jx[:, 0:2, 3] = np.einsum("nij,nj->ni", rot, dxi_ds[:, :2])
    jx[:, 2, 3] = dxi_ds[:, 2]
    ju = np.zeros((n, NX, NU))
    ju[:, 0:2, 0] = np.einsum("nij,nj->ni", rot, xi_n[:, :2])
    ju[:, 0:2, 1] = np.einsum("nij,nj->ni", rot, xi_t[:, :2])
    ju[:, 2, 0] = xi_n[:, 2]
    ju[:, 2, 1] = xi_t[:, 2]
    ju[:, 3, 2] = 1.0
    A = np.eye(NX)[None] + dt * jx
    B = dt * ju
    f = np.stack([c * xi[:, 0] - sn * xi[:, 1], sn * xi[:, 0] + c * xi[:, 1], xi[:, 2], us[:, 2]], -1)
    d = xs + dt * f  # = xs + dt * dynamics(body, face, xs, us)
    return A, B, d


def rod_velocity_world(body: PushedBody, face: int, x, u) -> np.ndarray:
    """Rod velocity in ``world`` (m/s, (..., 2)) that realises input ``u`` at state ``x``.

    ``R(theta) (J_c A J_c^T f + slide_rate t)`` (docs/paper_notes.md#pushing-mechanics); the
    rod axis is rigidly offset from the contact point along the normal, so it moves with it.
    """
    x, u = np.asarray(x, float), np.asarray(u, float)
    v = body.pusher_velocity(face, x[..., 3], u[..., 0], u[..., 1], u[..., 2])
    c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)


class FamilyMPC:
    """The family-of-modes LTV MPC; build once per target body, call :meth:`solve` every tick.

    Decision variables ``z = (dx_0..dx_N, du_0..du_{N-1})``: deviations from the linearisation point (the
    shifted previous prediction, or the nominal; the cost's linear term measures them from the nominal). Rows: initial
    state (4), dynamics (4N), per step ``f_n`` bounds, the two friction-cone faces ``f_t -/+ mu f_n``,
    ``slide_rate`` bounds (4N), contact-offset bounds for steps 1..N (N), ``slide_rate -/+ slide_ratio f_n`` (2N).
    """

    def __init__(self, body: PushedBody, config: MPCConfig | None = None):
        self.body = body
        self.cfg = cfg = config or MPCConfig()
        n = self.N = int(cfg.horizon)
        if n < 2 or cfg.dt <= 0:
            raise ValueError(f"MPCConfig: horizon must be >= 2 and dt > 0, got {cfg.horizon}, {cfg.dt}")
        self.nz = NX * (n + 1) + NU * n
        self._iu0 = NX * (n + 1)
        self._r_in = NX * (n + 1)
        self._r_s = self._r_in + 4 * n
        self._r_k = self._r_s + n  # per step: slide_rate - k f_n <= 0, slide_rate + k f_n >= 0 (if k is finite)
        self.m = self._r_k + (2 * n if np.isfinite(cfg.slide_ratio) else 0)
        self._build_pattern()
        p = sp.diags(cfg.cost_scale * np.concatenate([np.tile(cfg.q, n), cfg.q_final, np.tile(cfg.r, n)])).tocsc()
        p.data = np.maximum(p.data, 0.0)
        self._P = sp.triu(p, format="csc")
        self._q = np.zeros(self.nz)
        A0, B0, _ = linearise(body, 0, np.zeros((n, NX)), np.zeros((n, NU)), cfg.dt)
        self._Ax0 = self._ax_values(A0, B0)
        l0, u0 = self._bounds_template()
        self.problems = {}
        for mode in MODES:
            prob = osqp.OSQP()
            prob.setup(self._P, self._q, self._csc(self._Ax0), l0, u0, verbose=False, warm_starting=True,
                       polishing=False, eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel, max_iter=cfg.max_iter,
                       time_limit=cfg.time_limit,
                       **({"check_termination": 10, "scaling": int(cfg.scaling)} | cfg.osqp_settings))
            self.problems[mode] = prob
        self._prev_u: np.ndarray | None = None
        self._prev_x: np.ndarray | None = None  # predicted states of the last solved tick (linearisation point)
        self._prev_face: int | None = None
        self._wdiag = cfg.cost_scale * np.concatenate([np.tile(cfg.q, n), cfg.q_final, np.tile(cfg.r, n)])
        self._last: dict = {}  # mode -> (primal, dual) of its last solved QP
        self._ticks = 0  # solves since the last reset
        self.iterations: dict = {}  # mode -> OSQP iterations of the last tick

    # -- structure --------------------------------------------------------------------------------
    def ix(self, k: int) -> int:
        return NX * k

    def iu(self, k: int) -> int:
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
        self._nA = ra.size
        self._nB = rb.size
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
        ratio = float(self.cfg.slide_ratio)
        for kk in range(n if np.isfinite(ratio) else 0):
            r0, c0 = self._r_k + 2 * kk, self._iu0 + NU * kk
            for r, c, v in ((r0, c0 + 2, 1.0), (r0, c0, -ratio), (r0 + 1, c0 + 2, 1.0), (r0 + 1, c0, ratio)):
                rows.append(r)
                cols.append(c)
                fixed_vals.append(v)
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

    # -- per tick ---------------------------------------------------------------------------------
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
        if np.isfinite(cfg.slide_ratio):
            rk = self._r_k + 2 * np.arange(n)
            u[rk] = -(sr - cfg.slide_ratio * fn)
            l[rk + 1] = -(sr + cfg.slide_ratio * fn)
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

    def _linearisation_point(self, x0, xs, us, face: int):
        """``(xl, ul)``: the previous prediction shifted by one step and started at ``x0``, or the nominal."""
        xl, ul = xs.copy(), us.copy()
        if (self.cfg.linearise_about == "prediction" and self._prev_x is not None and self._prev_u is not None
                and self._prev_face == face):
            xl[:-1] = self._prev_x[1:]
            xl[-1] = self._prev_x[-1] + (xs[-1] - xs[-2])
            ul[:-1] = self._prev_u[1:]
            # the shifted prediction follows the nominal's angle branch (no wrap between them) and is moved to
            # start at the measured state (a disturbance since the last tick moves the whole prediction)
            xl[:, 2] = xs[:, 2] + wrap_angle(xl[:, 2] - xs[:, 2])
            delta = np.asarray(x0, float) - xl[0]
            delta[2] = wrap_angle(delta[2])
            xl += delta
            lim = float(self.body.offset_limit(face))
            xl[1:, 3] = np.clip(xl[1:, 3], -lim, lim)
        xl[0] = x0
        xl[0, 2] = xs[0, 2] + wrap_angle(float(x0[2]) - xs[0, 2])
        return xl, ul

    def solve(self, x0, xs, us, face: int, nominal_modes=None) -> MPCResult:
        """One tick: state ``x0`` (4,), nominal states ``xs`` (N+1, 4) and inputs ``us`` (N, 3) on ``face``.

        ``nominal_modes`` (N strings, default all ``'stick'``) fixes the mode of steps ``slide_steps``..N-1.
        """
        t0, c0 = time.perf_counter(), time.thread_time()
        cfg, n = self.cfg, self.N
        xs, us = np.asarray(xs, float), np.asarray(us, float)
        x0 = np.asarray(x0, float)
        if xs.shape != (n + 1, NX) or us.shape != (n, NU) or x0.shape != (NX,):
            raise ValueError(f"MPC.solve: expected x0 (4,), xs ({n + 1}, 4), us ({n}, 3); got "
                             f"{x0.shape}, {xs.shape}, {us.shape}")
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(xs)) and np.all(np.isfinite(us))):
            raise ValueError("MPC.solve: state or nominal holds NaN/inf")
        modes_nom = list(nominal_modes) if nominal_modes is not None else ["stick"] * n
        xl, ul = self._linearisation_point(x0, xs, us, face)
        A, B, d = linearise(self.body, face, xl[:-1], ul, cfg.dt)
        ax = self._ax_values(A, B)
        l, u = self._bounds(x0, xl, ul, us, d, face, modes_nom)
        off = np.concatenate([(xl - xs).ravel(), (ul - us).ravel()])  # linearisation point - nominal
        q = self._wdiag * off
        const = 0.5 * float(off @ q)  # cost of the linearisation point itself: objectives are full costs
        ks = range(max(1, min(int(cfg.slide_steps), n)))
        best, statuses, objectives = None, {}, {}
        fresh = self._ticks < cfg.stick_first_ticks
        self._ticks += 1
        for mode in MODES:
            if time.perf_counter() - t0 > cfg.tick_budget or (fresh and mode != "stick"):
                statuses[mode] = "skipped"
                continue
            lm, um = l.copy(), u.copy()
            steps = np.asarray(ks if mode != "stick" else (0,))
            self._mode_rows(lm, um, steps, mode, ul[steps])
            prob = self.problems[mode]
            prob.update(q=q, l=lm, u=um, Ax=ax)
            if cfg.shift_warm_start and mode in self._last:
                prob.warm_start(x=self._shift_primal(self._last[mode][0]), y=self._shift_dual(self._last[mode][1]))
            res = prob.solve(raise_error=False)
            self.iterations[mode] = int(res.info.iter)
            status = osqp.SolverStatus(res.info.status_val)
            statuses[mode] = status.name
            if status in _OK and np.all(np.isfinite(res.x)):
                self._last[mode] = (np.array(res.x), np.array(res.y))
                objectives[mode] = float(res.info.obj_val) + const
                ranked = objectives[mode]
                if mode == modes_nom[0]:
                    ranked = ranked * (1.0 - cfg.stick_preference) - cfg.stick_margin * cfg.cost_scale
                if best is None or ranked < best[2]:
                    best = (mode, np.array(res.x), ranked)
        if best is None:
            return self._fallback(t0, c0, us, statuses)
        mode, z, _ = best
        du = z[self._iu0:].reshape(n, NU)
        dx = z[: self._iu0].reshape(n + 1, NX)
        u_seq = ul + du
        u_seq[:, 0] = np.clip(u_seq[:, 0], 0.0, cfg.f_max)  # solver tolerance only
        x_pred = xl + dx
        self._prev_u, self._prev_x, self._prev_face = u_seq, x_pred, face
        return MPCResult(u=u_seq[0].copy(), mode=mode, fallback=False, solve_time=time.perf_counter() - t0,
                         cpu_time=time.thread_time() - c0, statuses=statuses, objectives=objectives, u_seq=u_seq,
                         x_pred=x_pred)

    def _fallback(self, t0, c0, us, statuses) -> MPCResult:
        """Shifted previous solution (or the nominal's first input when there is none)."""
        if self._prev_u is None:
            u_seq = np.array(us, float)
        else:
            u_seq = np.vstack([self._prev_u[1:], self._prev_u[-1:]])
        self._prev_u, self._prev_x = u_seq, None
        return MPCResult(u=u_seq[0].copy(), mode="fallback", fallback=True, solve_time=time.perf_counter() - t0,
                         cpu_time=time.thread_time() - c0, statuses=statuses, u_seq=u_seq)

    def reset(self):
        """Forget the previous solution (call at a new contact segment)."""
        self._prev_u = self._prev_x = self._prev_face = None
        self._last = {}
        self._ticks = 0

    @staticmethod
    def _shift_blocks(v: np.ndarray, width: int) -> np.ndarray:
        """Shift a stack of per-step blocks of ``width`` by one step (the last block repeated)."""
        b = v.reshape(-1, width)
        return np.vstack([b[1:], b[-1:]]).ravel()

    def _shift_primal(self, z: np.ndarray) -> np.ndarray:
        """The previous solution one step later: valid when the nominal advanced by ``dt`` since."""
        return np.concatenate([self._shift_blocks(z[: self._iu0], NX), self._shift_blocks(z[self._iu0:], NU)])

    def _shift_dual(self, y: np.ndarray) -> np.ndarray:
        r0, r1, r2, r3 = NX, self._r_in, self._r_s, self._r_k
        return np.concatenate([y[:r0], self._shift_blocks(y[r0:r1], NX), self._shift_blocks(y[r1:r2], 4),
                               self._shift_blocks(y[r2:r3], 1), self._shift_blocks(y[r3:], 2)])

    def set_time_limit(self, seconds: float):
        """Change OSQP's time limit of every mode's QP (s)."""
        self.cfg.time_limit = float(seconds)
        for prob in self.problems.values():
            prob.update_settings(time_limit=float(seconds))

    def cold_solve(self, x0, xs, us, face: int, mode: str = "stick") -> tuple[float, str]:
        """Reference timing: set up a fresh OSQP problem of one mode and solve it cold; returns (s, status)."""
        t0 = time.perf_counter()
        n = self.N
        xl, ul = np.asarray(xs, float), np.asarray(us, float)  # about the nominal (q = 0)
        A, B, d = linearise(self.body, face, xl[:-1], ul, self.cfg.dt)
        l, u = self._bounds(x0, xl, ul, us, d, face, ["stick"] * n)
        self._mode_rows(l, u, 0, mode, us[0])
        prob = osqp.OSQP()
        prob.setup(self._P, self._q, self._csc(self._ax_values(A, B)), l, u, verbose=False, polishing=False,
                   eps_abs=self.cfg.eps_abs, eps_rel=self.cfg.eps_rel, max_iter=self.cfg.max_iter)
        res = prob.solve(raise_error=False)
        return time.perf_counter() - t0, osqp.SolverStatus(res.info.status_val).name
