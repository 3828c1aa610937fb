"""``ca3p-mpc-bench``: MPC solve times and closed-loop tracking against a plant that is not the model.

Run: ``ca3p-mpc-bench [--json PATH] [--plan PLAN.json ...] [--no-paper] [--quick]``. BLAS threads are pinned to 1 before
numpy loads. Prints the machine, a solve-time table (per tick: 3 warm-started QPs; reference: one cold
OSQP set-up + solve of the same problem in the same run) and a closed-loop table (the whole executor:
approach, contact, push, retreat) over straight, curved and paper-plan nominals, initial offsets and
angular kicks (Moura et al.: ``dtheta = omega * 0.1 s``), for four plants (mu, c scaled by 0.8 or 1.2 each; ``--quick``:
mu 0.8 / c 1.2 only), all with the executor's default replan thresholds; then issue 7's targets, met or not.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
from dataclasses import dataclass, field, replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from ca3p_msgs_py.geometry import wrap_angle  # noqa: E402
from ca3p_msgs_py.mechanics import PushedBody  # noqa: E402
from ca3p_msgs_py.plan import Plan  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402

from .executor import ExecutorConfig, Measurement, Phase, PlanExecutor  # noqa: E402
from .plant import BenchPlant, PlantConfig  # noqa: E402
from .retime import plan_from_inputs  # noqa: E402

CONVERGED_POSITION = 0.002  #: m
CONVERGED_ANGLE = np.radians(1.0)  #: rad


@dataclass
class Case:
    """One closed-loop run: a plan, the target's offset from its start, kicks ``(push time s, dtheta rad)``."""

    name: str
    plan: Plan
    offset: tuple = (0.0, 0.0, 0.0)  #: (dx, dy, dtheta) of the true start in the plan start's body frame
    kicks: list = field(default_factory=list)
    note: str = ""
    overrides: dict = field(default_factory=dict)  #: ExecutorConfig fields changed for this case


#: Paper plans executed by default: ``ca3p-plan/1`` files shipped in ``data/plans/`` (package data), each made once
#: by ``ca3p-plan --scene SCENE --seed SEED --time-limit 60`` (the bench runs no planner: it imports only the model).
PAPER_PLANS = ("paper_scene4_s0.json",)
#: Where the shipped plans are.
PLANS_DIR = Path(__file__).resolve().parent / "data" / "plans"
#: Targets of issue 7 ("Must show"): p99 solve time per tick (ms), convergence from the offsets (s, to < 2 mm and
#: < 1 deg), curved final error (mm), kicks up to this angular speed (rad/s) without contact loss.
TARGET_P99_MS, TARGET_CONVERGE_S, TARGET_CURVED_MM, TARGET_KICK = 10.0, 3.0, 2.0, 1.0


def box_body(scene_name: str = "paper_scene4") -> tuple[PushedBody, float]:
    """The target of a shipped scene as the MPC's model, and the scene's object height."""
    scene = load_scene(scene_name)
    return PushedBody.target_of(scene), scene.object_height


def straight_plan(body: PushedBody, length: float = 0.2, face: int = 2, pose=(0.1, 0.25, 0.0)) -> Plan:
    """Straight push of ``length`` m on ``face`` from ``pose`` (sticking, f_n = 0.05 m/s)."""
    k = int(round(length / (0.05 * 0.05)))
    return plan_from_inputs(body, pose, face, 0.0, np.tile([0.05, 0.0, 0.0], (k, 1)))


def curved_plan(body: PushedBody, duration: float = 5.0, face: int = 2, pose=(0.1, 0.25, 0.0)) -> Plan:
    """Curved push: sticking with the force at half the cone (f_t = 0.5 mu f_n), then straight."""
    k = int(round(duration / 0.05))
    u = np.tile([0.05, 0.5 * body.mu * 0.05, 0.0], (k, 1))
    u[k // 2:, 1] *= -1.0  # an S-curve
    return plan_from_inputs(body, pose, face, 0.0, u)


def two_face_plan(body: PushedBody, pose=(0.1, 0.25, 0.0)) -> Plan:
    """Face 2 (push +x) for 0.1 m, a face switch, then face 3 (push +y in the body frame) for 0.1 m."""
    a = straight_plan(body, 0.1, 2, pose)
    b = straight_plan(body, 0.1, 3, a.steps[-1].pose)
    t_end = a.steps[-1].t
    steps = a.steps[:-1] + [replace(st, t=st.t + t_end) for st in b.steps]
    steps[len(a.steps) - 1].face_switch = True
    return Plan(scene="bench", planner="ca3p", steps=steps, step_time=a.step_time, plan_id=a.plan_id)


def run_case(body: PushedBody, height: float, case: Case, plant_cfg: PlantConfig, exec_cfg: ExecutorConfig,
             t_max: float | None = None) -> dict:
    """Run one case to completion; returns its metrics (true tracking errors, from the plant)."""
    plan = case.plan
    p0 = np.asarray(plan.steps[0].pose, float)
    dx, dy, dth = case.offset
    c, s = np.cos(p0[2]), np.sin(p0[2])
    true0 = p0 + np.array([c * dx - s * dy, s * dx + c * dy, dth])
    seg_face = plan.steps[0].face
    contact = body.rod_position(p0, seg_face, plan.steps[0].contact_offset)
    n = body.faces[seg_face].normal_in
    n_w = np.array([c * n[0] - s * n[1], s * n[0] + c * n[1]])
    rod0 = np.array([*(contact - 0.02 * n_w), exec_cfg.push_height])
    plant = BenchPlant(body, true0, rod0, plant_cfg)
    exec_cfg = replace(exec_cfg, **case.overrides)
    ex = PlanExecutor(body, plan, height, exec_cfg, expected_plan_id=plan.plan_id)
    ex.start(0.0, true0, rod0)
    dt = exec_cfg.control_period
    t_max = t_max or (sum(sg.duration for sg in ex.segments) + 10.0 + 6.0 * len(ex.segments))
    kicks = sorted(case.kicks)
    errs, solve, solve_cpu, losses, push_start, conv_time = [], [], [], 0, None, None
    missed, fallbacks, t, cmd = 0, 0, 0.0, None
    seg0_end = None
    while t < t_max:
        cmd = ex.tick(t, Measurement(rod=plant.rod_position(), frames=plant.frames()))
        missed += int(cmd.missed_deadline)
        if cmd.phase in (Phase.DONE, Phase.FAILED):
            break
        in_push = cmd.phase is Phase.PUSH
        if in_push:
            push_start = t if push_start is None else push_start
            nom = ex.nominal_state(t)  # the re-timed nominal by the clock
            ref, lag = reference_state(ex, t, nom)  # the nominal point the executor tracks
            xt = plant.true.centroid_pose(plant.pose)
            pe, ae = float(np.hypot(*(xt[:2] - ref[:2]))), abs(float(wrap_angle(xt[2] - ref[2])))
            pc, ac = float(np.hypot(*(xt[:2] - nom[:2]))), abs(float(wrap_angle(xt[2] - nom[2])))
            errs.append((t - push_start, pe, ae, cmd.segment, pc, ac, lag))
            if cmd.solve_time > 0:
                solve.append(cmd.solve_time)
                solve_cpu.append(cmd.solve_cpu_time)
            fallbacks += int(cmd.fallback)
            while kicks and t - push_start >= kicks[0][0]:
                plant.kick(kicks.pop(0)[1])
        before = plant.contact_losses
        plant.step(cmd.velocity, dt)
        if in_push and cmd.phase is Phase.PUSH:
            losses += plant.contact_losses - before
        t += dt
    e = np.array(errs) if errs else np.zeros((0, 7))
    first = e[e[:, 3] == 0] if len(e) else e
    if case.kicks:  # recovery: from the last kick
        first = first[first[:, 0] >= max(k[0] for k in case.kicks)] if len(first) else first
        if len(first):
            first = np.column_stack([first[:, 0] - first[0, 0], first[:, 1:]])
    conv_clock = None
    if len(first):
        seg0_end = first[-1, 0]
        conv_time = _converged(first[:, 0], first[:, 1], first[:, 2])
        conv_clock = _converged(first[:, 0], first[:, 4], first[:, 5])
    goal = np.asarray(plan.steps[-1].pose, float)
    fin = plant.pose
    return {
        "case": case.name, "note": case.note, "plant": f"mu x{plant_cfg.mu_scale:g}, c x{plant_cfg.c_scale:g}",
        "outcome": (cmd.phase.value if cmd else "none") + (f" ({cmd.failure.value})" if cmd and cmd.failure else ""),
        "message": cmd.message if cmd else "", "segments": len(ex.segments),
        "rms_position_mm": float(np.sqrt(np.mean(e[:, 1] ** 2)) * 1e3) if len(e) else None,
        "rms_angle_deg": float(np.degrees(np.sqrt(np.mean(e[:, 2] ** 2)))) if len(e) else None,
        "final_position_mm": float(np.hypot(*(fin[:2] - goal[:2])) * 1e3),
        "final_angle_deg": float(np.degrees(abs(wrap_angle(fin[2] - goal[2])))),
        "segment_rms_mm": [float(np.sqrt(np.mean(e[e[:, 3] == k, 1] ** 2)) * 1e3) for k in np.unique(e[:, 3])],
        "rms_position_clock_mm": float(np.sqrt(np.mean(e[:, 4] ** 2)) * 1e3) if len(e) else None,
        "max_lag_s": float(np.max(e[:, 6])) if len(e) else None,
        "converged_s": conv_time, "converged_clock_s": conv_clock, "segment0_s": seg0_end,
        "contact_losses": int(losses),
        "missed_deadlines": int(missed), "fallbacks": int(fallbacks), "ticks": len(solve),
        "solve_ms_median": float(np.median(solve) * 1e3) if solve else None,
        "solve_ms_p99": float(np.percentile(solve, 99) * 1e3) if solve else None,
        "_solve_times": solve, "_solve_cpu": solve_cpu,
    }


def reference_state(ex: PlanExecutor, t: float, nom: np.ndarray) -> tuple[np.ndarray, float]:
    """The nominal point the executor tracks this tick and its lag behind the clock (s): with path following
    (``ExecutorConfig.max_lag``) the executor's reference, else the clock's nominal ``nom``."""
    tracked = ex.tracked_state(t) if ex.cfg.max_lag > 0 else None
    return (nom, 0.0) if tracked is None else tracked


def _converged(t, pos, ang) -> float | None:
    """Time after which ``pos`` < 2 mm and ``ang`` < 1 deg hold to the end of ``t`` (None: not at the end)."""
    bad = np.nonzero((pos >= CONVERGED_POSITION) | (ang >= CONVERGED_ANGLE))[0]
    return 0.0 if len(bad) == 0 else (float(t[bad[-1] + 1]) if bad[-1] + 1 < len(t) else None)


def solve_time_table(body: PushedBody, plan: Plan, exec_cfg: ExecutorConfig, ticks: int = 300) -> dict:
    """Per-tick solve times of the warm-started family on a curved nominal with noise, and cold references."""
    ex = PlanExecutor(body, plan, 0.05, exec_cfg)
    seg, mpc = ex.segments[0], ex.mpc
    rng = np.random.default_rng(0)
    warm, warm_cpu, cold = [], [], []
    period = exec_cfg.control_period
    for k in range(ticks):
        tau = (k * period) % max(seg.duration - 0.5, period)
        xs, us, modes = seg.sample(tau, mpc.cfg.dt, mpc.N)
        x0 = xs[0] + rng.normal(0, [0.003, 0.003, 0.05, 0.003])
        r = mpc.solve(x0, xs, us, seg.face, modes)
        warm.append(r.solve_time)
        warm_cpu.append(r.cpu_time)
        if k % 10 == 0:
            cold.append(mpc.cold_solve(x0, xs, us, seg.face)[0])
    w, wc, c = np.array(warm) * 1e3, np.array(warm_cpu) * 1e3, np.array(cold) * 1e3

    def stats(a):
        return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
                "p99": float(np.percentile(a, 99)), "max": float(np.max(a)), "n": int(len(a))}
    return {"variables": mpc.nz, "rows": mpc.m, "horizon": mpc.N, "dt": mpc.cfg.dt,
            "warm_3qp_per_tick_ms": stats(w), "warm_3qp_per_tick_cpu_ms": stats(wc),
            "cold_1qp_setup_solve_ms": stats(c),
            "missed_25hz": int(np.sum(w > period * 1e3))}


def cases(body: PushedBody, paper_plans, quick: bool) -> list[Case]:
    """The bench's cases; every one runs with the executor's default thresholds (no overrides)."""
    out = [Case("straight", straight_plan(body)),
           Case("offset 1cm", straight_plan(body), (0.0, 0.01, 0.0), note="offset"),
           Case("offset -1cm", straight_plan(body), (0.0, -0.01, 0.0), note="offset"),
           Case("offset 15deg", straight_plan(body), (0.0, 0.0, np.radians(15)), note="offset"),
           Case("offset -15deg", straight_plan(body), (0.0, 0.0, -np.radians(15)), note="offset"),
           Case("offset 1cm+15deg", straight_plan(body), (0.0, 0.01, np.radians(15)), note="offset"),
           Case("offset 1cm-15deg", straight_plan(body), (0.0, 0.01, -np.radians(15)), note="offset"),
           Case("offset -1cm+15deg", straight_plan(body), (0.0, -0.01, np.radians(15)), note="offset"),
           Case("offset -1cm-15deg", straight_plan(body), (0.0, -0.01, -np.radians(15)), note="offset"),
           Case("two faces (switch)", two_face_plan(body)),
           Case("curved", curved_plan(body))]
    for w in (0.5, 1.0, 1.5):
        out.append(Case(f"kick {w} rad/s", straight_plan(body), kicks=[(1.5, w * 0.1)], note=f"kick {w}"))
        if not quick:
            out.append(Case(f"kick -{w} rad/s", straight_plan(body), kicks=[(1.5, -w * 0.1)], note=f"kick {w}"))
    for name, plan in paper_plans or []:
        out.append(Case(f"paper {name}", plan, note="paper"))
    return out


def load_paper_plans(paths, shipped, scene: str) -> list[tuple[str, Plan]]:
    """Plans to execute as whole cases: files (``--plan``) and the ``shipped`` plans (file names in
    :data:`PLANS_DIR`, named ``"SCENE sSEED"``); of the shipped ones only plans of the bench's ``scene`` (its target
    is the MPC's model)."""
    out = []
    for path in paths or []:
        out.append((os.path.basename(path), Plan.from_json(open(path).read())))
    for name in shipped or []:
        plan = Plan.from_json((PLANS_DIR / name).read_text())
        if plan.scene == scene:
            out.append((f"{plan.scene} s{plan.seed}", plan))
    return out


def targets(results: list[dict], st: dict, cl: dict) -> dict:
    """Issue 7's targets, each with its measured value and whether it is met."""
    def rows(note):
        return [r for r in results if r["note"] == note or (note == "kick" and r["note"].startswith("kick"))]
    offs = rows("offset")
    conv = [r["converged_s"] for r in offs]
    worst_conv = None if any(c is None for c in conv) else max(conv, default=0.0)
    curved = [r for r in results if r["case"] == "curved"]
    kicks = [r for r in rows("kick") if float(r["note"].split()[1]) <= TARGET_KICK + 1e-9]
    paper = rows("paper")
    out = {
        "solve_p99_ms_wall": {"value": cl["wall"]["p99"], "target": f"< {TARGET_P99_MS}",
                              "met": cl["wall"]["p99"] < TARGET_P99_MS},
        "solve_p99_ms_cpu": {"value": cl["cpu"]["p99"], "target": f"< {TARGET_P99_MS}",
                             "met": cl["cpu"]["p99"] < TARGET_P99_MS},
        "solve_table_p99_ms_wall": {"value": st["warm_3qp_per_tick_ms"]["p99"], "target": f"< {TARGET_P99_MS}",
                                    "met": st["warm_3qp_per_tick_ms"]["p99"] < TARGET_P99_MS},
        "missed_25hz_deadlines": {"value": sum(r["missed_deadlines"] for r in results) + st["missed_25hz"],
                                  "target": "0"},
        "offset_converged_s_worst": {"value": worst_conv, "target": f"< {TARGET_CONVERGE_S} on every plant",
                                     "met": all(r["outcome"] == "done" for r in offs) and worst_conv is not None
                                     and worst_conv < TARGET_CONVERGE_S,
                                     "failed_cases": [f"{r['case']} / {r['plant']}" for r in offs
                                                      if r["outcome"] != "done" or r["converged_s"] is None
                                                      or r["converged_s"] >= TARGET_CONVERGE_S]},
        "offset_converged_clock_s_worst": {
            "value": None if any(r["converged_clock_s"] is None for r in offs)
            else max((r["converged_clock_s"] for r in offs), default=0.0),
            "target": f"< {TARGET_CONVERGE_S} (strict: against the nominal's clock)",
            "met": all(r["outcome"] == "done" and r["converged_clock_s"] is not None
                       and r["converged_clock_s"] < TARGET_CONVERGE_S for r in offs)},
        "curved_final_mm_worst": {"value": max((r["final_position_mm"] for r in curved), default=None),
                                  "target": f"< {TARGET_CURVED_MM}",
                                  "met": all(r["outcome"] == "done" and r["final_position_mm"] < TARGET_CURVED_MM
                                             for r in curved)},
        "kick_contact_losses": {"value": sum(r["contact_losses"] for r in kicks),
                                "target": f"0 for |omega| <= {TARGET_KICK} rad/s",
                                "met": all(r["contact_losses"] == 0 and r["outcome"] == "done" for r in kicks)},
        "paper_plans_done": {"value": f"{sum(r['outcome'] == 'done' for r in paper)}/{len(paper)}",
                             "target": "all done", "met": bool(paper) and all(r["outcome"] == "done" for r in paper),
                             "failed_cases": [f"{r['case']} / {r['plant']}: {r['message']}" for r in paper
                                              if r["outcome"] != "done"]},
    }
    out["missed_25hz_deadlines"]["met"] = out["missed_25hz_deadlines"]["value"] == 0
    return out


def _fmt(v, f="{:.2f}"):
    return "-" if v is None else (f.format(v) if isinstance(v, float) else str(v))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="ca3p-mpc-bench", description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results as JSON to this path")
    ap.add_argument("--plan", action="append", default=[],
                    help="a ca3p-plan/1 file whose face segments to execute as one more case (repeatable)")
    ap.add_argument("--no-paper", action="store_true",
                    help="leave out the shipped paper plans (" + ", ".join(PAPER_PLANS) + ")")
    ap.add_argument("--scene", default="paper_scene4", help="scene whose target is the pushed box")
    ap.add_argument("--quick", action="store_true", help="fewer cases and one plant (for a smoke run)")
    ap.add_argument("--ticks", type=int, default=400, help="ticks of the solve-time table")
    ap.add_argument("--no-time-limits", action="store_true",
                    help="closed loop without OSQP's wall-clock limits (control quality independent of the load)")
    a = ap.parse_args(argv)
    import osqp
    import scipy
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''} cpus={os.cpu_count()} "
          f"python {platform.python_version()} numpy {np.__version__} scipy {scipy.__version__} "
          f"osqp {osqp.__version__}; BLAS threads 1; load average {os.getloadavg()[0]:.2f}")
    body, height = box_body(a.scene)
    cfg = ExecutorConfig()
    if a.no_time_limits:
        cfg = replace(cfg, mpc=replace(cfg.mpc, time_limit=1.0, tick_budget=10.0))
    print(f"target {a.scene}: c = {body.c:.4f} m, mu = {body.mu}; MPC N = {cfg.mpc.horizon} x {cfg.mpc.dt} s, "
          f"time_limit {cfg.mpc.time_limit * 1e3:.0f} ms/QP, control {1 / cfg.control_period:.0f} Hz, "
          f"push speed {cfg.push_speed} m/s")
    st = solve_time_table(body, curved_plan(body), cfg, ticks=a.ticks)
    print(f"\nsolve time per tick ({st['variables']} variables, {st['rows']} rows):")
    print(f"{'':34s}{'median':>8s}{'p95':>8s}{'p99':>8s}{'max':>8s}{'n':>6s}")
    for k, label in (("warm_3qp_per_tick_ms", "3 warm QPs + updates, wall (ms)"),
                     ("warm_3qp_per_tick_cpu_ms", "3 warm QPs + updates, CPU (ms)"),
                     ("cold_1qp_setup_solve_ms", "reference: 1 cold setup+solve (ms)")):
        r = st[k]
        print(f"{label:34s}{r['median']:8.2f}{r['p95']:8.2f}{r['p99']:8.2f}{r['max']:8.2f}{r['n']:6d}")
    print(f"ticks over the 25 Hz period: {st['missed_25hz']}")
    plants = [PlantConfig(mu_scale=0.8, c_scale=1.2)] + ([] if a.quick else [
        PlantConfig(mu_scale=1.2, c_scale=0.8), PlantConfig(mu_scale=0.8, c_scale=0.8),
        PlantConfig(mu_scale=1.2, c_scale=1.2)])
    paper = load_paper_plans(a.plan, [] if a.no_paper else PAPER_PLANS, a.scene)
    results = []
    for pc in plants:
        for case in cases(body, paper, a.quick):
            results.append(run_case(body, height, case, pc, replace(cfg)))
    hdr = (f"{'case':24s}{'plant':16s}{'outcome':26s}{'rms mm':>7s}{'rms deg':>8s}{'fin mm':>7s}{'fin deg':>8s}"
           f"{'conv s':>7s}{'clk mm':>7s}{'clk s':>7s}{'lag s':>6s}{'losses':>7s}{'missed':>7s}{'fallbk':>7s}"
           f"{'p99 ms':>7s}")
    print("\nclosed loop (true errors vs the nominal point the executor tracks; conv s = time after which the error "
          "stays < 2 mm and < 1 deg until the first segment ends, from its first push tick, or from the kick; clk mm "
          "/ clk s = RMS error and conv s against the re-timed nominal by the clock instead; lag s = most the tracked "
          "point fell behind the clock (path following); fin = target vs the plan's last pose; every case with the "
          "executor's default replan thresholds):")
    print(hdr)
    for r in results:
        print(f"{r['case'][:24]:24s}{r['plant']:16s}{r['outcome'][:26]:26s}{_fmt(r['rms_position_mm']):>7s}"
              f"{_fmt(r['rms_angle_deg']):>8s}{_fmt(r['final_position_mm']):>7s}{_fmt(r['final_angle_deg']):>8s}"
              f"{_fmt(r['converged_s']):>7s}{_fmt(r['rms_position_clock_mm']):>7s}{_fmt(r['converged_clock_s']):>7s}"
              f"{_fmt(r['max_lag_s']):>6s}{r['contact_losses']:7d}{r['missed_deadlines']:7d}{r['fallbacks']:7d}"
              f"{_fmt(r['solve_ms_p99']):>7s}")
    all_solve = np.concatenate([r.pop("_solve_times") for r in results if r.get("_solve_times")] or [[0.0]]) * 1e3
    all_cpu = np.concatenate([r.pop("_solve_cpu") for r in results if r.get("_solve_cpu")] or [[0.0]]) * 1e3
    cl = {}
    for name, arr in (("wall", all_solve), ("cpu", all_cpu)):
        cl[name] = {"median": float(np.median(arr)), "p95": float(np.percentile(arr, 95)),
                    "p99": float(np.percentile(arr, 99)), "max": float(np.max(arr)), "n": int(len(arr))}
        print(f"closed-loop MPC ticks ({name}): n {len(arr)}, median {cl[name]['median']:.2f} ms, p95 "
              f"{cl[name]['p95']:.2f} ms, p99 {cl[name]['p99']:.2f} ms, max {cl[name]['max']:.2f} ms")
    print(f"missed 25 Hz deadlines (whole executor tick > 40 ms): {sum(r['missed_deadlines'] for r in results)}; "
          f"load average now {os.getloadavg()[0]:.2f}")
    tg = targets(results, st, cl)
    print("\ntargets (issue 7):")
    for k, v in tg.items():
        val = _fmt(v["value"]) if not isinstance(v["value"], str) else v["value"]
        print(f"  {k:28s} {val:>10s}  target {v['target']:28s} {'met' if v['met'] else 'NOT MET'}"
              + (f"  ({'; '.join(v['failed_cases'])})" if v.get("failed_cases") else ""))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"machine": platform.node(), "solve_time": st, "closed_loop": results,
                       "closed_loop_solve_ms": cl, "targets": tg, "load_average": os.getloadavg()}, fh, indent=1)
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
