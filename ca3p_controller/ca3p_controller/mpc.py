"""Linear time-varying MPC of the pusher-slider with a family of contact modes (Hogan & Rodriguez): the solve loop.

The model is :mod:`~ca3p_controller.mpc_model` (state ``(X, Y, theta, s)``, input ``(f_n, f_t, slide_rate)``),
linearised every tick about a reference trajectory (the nominal by default, see ``linearise_about``); the
one-step residual of that trajectory enters the dynamics rows' bounds, so an inconsistent nominal is tracked as
well as it can be. The QP is :class:`~ca3p_controller.mpc_problem.MPCProblem`.

One QP per mode of the first step (``stick``, ``slide_up``, ``slide_down``; later steps follow the
nominal's mode, i.e. sticking for a sticking nominal) is **set up once** with a fixed sparsity pattern. All
three share the constraint matrix (the modes differ only in bounds), so each tick computes one ``Ax`` and
per-mode ``l``/``u`` and calls ``update`` + ``solve`` (warm started by OSQP from its previous solution).
Each QP has OSQP's ``time_limit``; the cheapest solved mode is applied (with a hysteresis in favour of the
nominal's own mode); when none solves, the shifted previous solution is used (:attr:`MPCResult.fallback`).

The defaults (:class:`MPCConfig`) were tuned with ``ca3p-mpc-bench`` against plants with mu and c off by
+-20 %, a late noisy camera and the executor's default replan thresholds; where they depart from the
published controller (docs/paper_notes.md#mpc-settings) each field says why, and docs/results.md ("Controller tuning
history") keeps the measurements behind them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import osqp
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.mechanics import F_MAX, SLIDE_RATE_MAX, PushedBody

from .mpc_model import NU, NX, linearise
from .mpc_problem import MODES, MPCProblem

_OK = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)


@dataclass
class MPCConfig:
    """MPC settings, state order (x, y, theta, s); one line of why per default (see the module docstring)."""

    #: steps: 20 x 0.04 s = 0.8 s looks far enough ahead and corrects offsets sooner (and cheaper) than ~1 s
    horizon: int = 20
    dt: float = 0.04  #: s per MPC step: one step per 25 Hz control tick
    #: stage weights: a 1 cm lateral error weighs as much as 2.6 deg, so correcting the angle does not let the
    #: lateral error grow past the 2 cm replan threshold
    q: tuple = (200.0, 200.0, 10.0, 0.0)
    q_final: tuple = (40000.0, 40000.0, 2000.0, 0.0)  #: terminal weights, 200 * q: the horizon ends on the nominal
    #: input weights: a lighter slide rate chattered between the sliding modes under camera noise
    r: tuple = (0.5, 0.5, 0.2)
    time_limit: float = 0.006  #: s, OSQP time limit per QP (wall clock): three QPs fit the tick budget
    tick_budget: float = 0.02  #: s; modes not yet solved when this has passed are skipped (deadline 0.04 s)
    eps_abs: float = 1e-5  #: OSQP absolute tolerance: three orders below ``f_min``
    eps_rel: float = 1e-3  #: OSQP relative tolerance
    max_iter: int = 2000  #: OSQP iterations per QP at most (the bound of runs without time limits)
    #: OSQP's Ruiz scaling iterations (OSQP's default 10); 0: a third of the iterations on these problems
    scaling: int = 0
    f_max: float = F_MAX  #: largest normal force (m/s, normalised): the model's
    #: smallest normal force (m/s) on steps where the nominal pushes: the rod keeps pressing (with 0 it may
    #: graze the face and separate after a kick)
    f_min: float = 0.01
    slide_rate_max: float = SLIDE_RATE_MAX  #: m/s: the model's
    #: linearisation point: ``"prediction"`` = the previous tick's predicted trajectory shifted by one step and
    #: started at the measured state (real-time iteration), ``"nominal"`` = the nominal (falls back to it after a
    #: reset or a fallback). "nominal": with "prediction" the rod stopped short of segment ends while settling
    linearise_about: str = "nominal"
    #: steps at the start of the horizon that the sliding modes keep on the cone edge (as Hogan & Rodriguez):
    #: more pushed the slider along the cone edge too long and failed most offset cases
    slide_steps: int = 1
    #: another mode must be this fraction cheaper than the nominal's own first-step mode (usually sticking) to be
    #: chosen: hysteresis against mode chatter under measurement noise (0 = the plain cheapest)
    stick_preference: float = 0.15
    #: and by this much in absolute cost (before ``cost_scale``): near convergence the costs are tiny and their
    #: ratios noise, and a sliding step then jolts the angle by ~1 deg
    stick_margin: float = 0.005
    #: the QP's P (and linear term) are multiplied by this (conditioning only; the minimiser is the same): a
    #: third of the OSQP iterations of 1.0
    cost_scale: float = 0.01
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


class FamilyMPC(MPCProblem):
    """The family-of-modes LTV MPC; build once per target body, call :meth:`solve` every tick.

    One OSQP problem per mode of :class:`~ca3p_controller.mpc_problem.MPCProblem`, set up once; each tick
    updates their values and bounds, solves them within the tick budget and applies the cheapest.
    """

    def __init__(self, body: PushedBody, config: MPCConfig | None = None):
        cfg = config or MPCConfig()
        super().__init__(body, cfg)
        n = self.N
        A0, B0, _ = linearise(body, 0, np.zeros((n, NX)), np.zeros((n, NU)), cfg.dt)
        ax0, (l0, u0) = self._ax_values(A0, B0), self._bounds_template()
        self.problems = {}
        for mode in MODES:
            prob = osqp.OSQP()
            prob.setup(self._P, self._q, self._csc(ax0), l0, u0, verbose=False, warm_starting=True,
                       polishing=False, eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel, max_iter=cfg.max_iter,
                       time_limit=cfg.time_limit,
                       **({"check_termination": 10, "scaling": int(cfg.scaling)} | cfg.osqp_settings))
            self.problems[mode] = prob
        self._prev_u: np.ndarray | None = None
        self._prev_x: np.ndarray | None = None  # predicted states of the last solved tick (linearisation point)
        self._prev_face: int | None = None
        self.iterations: dict = {}  # mode -> OSQP iterations of the last tick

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
        for mode in MODES:
            if time.perf_counter() - t0 > cfg.tick_budget:
                statuses[mode] = "skipped"
                continue
            lm, um = l.copy(), u.copy()
            steps = np.asarray(ks if mode != "stick" else (0,))
            self._mode_rows(lm, um, steps, mode, ul[steps])
            prob = self.problems[mode]
            prob.update(q=q, l=lm, u=um, Ax=ax)
            res = prob.solve(raise_error=False)
            self.iterations[mode] = int(res.info.iter)
            status = osqp.SolverStatus(res.info.status_val)
            statuses[mode] = status.name
            if status in _OK and np.all(np.isfinite(res.x)):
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
