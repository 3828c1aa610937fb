"""``ca3p-mpc-bench``: MPC solve times and closed-loop tracking against a plant that is not the model.

Run: ``ca3p-mpc-bench [--json PATH] [--plan PLAN.json] [--quick]``. BLAS threads are pinned to 1 before
numpy loads. Prints the machine, a solve-time table (per tick: 3 warm-started QPs; reference: one cold
OSQP set-up + solve of the same problem in the same run) and a closed-loop table (the whole executor:
approach, contact, push, retreat) over straight, curved and paper-plan nominals, initial offsets and
angular kicks (Moura et al.: ``dtheta = omega * 0.1 s``), for two plants (mu, c scaled 0.8/1.2 and 1.2/0.8).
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

import numpy as np  # noqa: E402
from ca3p_msgs_py.geometry import wrap_angle  # noqa: E402
from ca3p_msgs_py.plan import Plan  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402
from ca3p_planner.mechanics import PushedBody  # noqa: E402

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


#: Offset cases start beyond the default tracking thresholds (a real run would ask for a new plan at once);
#: the bench raises them to see the MPC converge.
RELAXED = {"max_position_error": 0.05, "max_angle_error": 0.5}


def box_body(scene_name: str = "paper_scene4") -> tuple[PushedBody, float]:
    """The target of a shipped scene as the MPC's model, and the scene's object height."""
    scene = load_scene(scene_name)
    return PushedBody.from_body(scene.target, scene.target.mass, scene.friction.pusher_slider), scene.object_height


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
            nom = ex.nominal_state(t)
            xt = plant.true.centroid_pose(plant.pose)
            pe, ae = float(np.hypot(*(xt[:2] - nom[:2]))), abs(float(wrap_angle(xt[2] - nom[2])))
            errs.append((t - push_start, pe, ae, cmd.segment))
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
    e = np.array(errs) if errs else np.zeros((0, 4))
    first = e[e[:, 3] == 0] if len(e) else e
    if case.kicks:  # recovery: from the last kick
        first = first[first[:, 0] >= max(k[0] for k in case.kicks)] if len(first) else first
        if len(first):
            first = np.column_stack([first[:, 0] - first[0, 0], first[:, 1:]])
    if len(first):
        seg0_end = first[-1, 0]
        bad = np.nonzero((first[:, 1] >= CONVERGED_POSITION) | (first[:, 2] >= CONVERGED_ANGLE))[0]
        conv_time = 0.0 if len(bad) == 0 else (float(first[bad[-1] + 1, 0]) if bad[-1] + 1 < len(first) else None)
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
        "converged_s": conv_time, "segment0_s": seg0_end, "contact_losses": int(losses),
        "missed_deadlines": int(missed), "fallbacks": int(fallbacks), "ticks": len(solve),
        "solve_ms_median": float(np.median(solve) * 1e3) if solve else None,
        "solve_ms_p99": float(np.percentile(solve, 99) * 1e3) if solve else None,
        "_solve_times": solve, "_solve_cpu": solve_cpu,
    }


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


def cases(body: PushedBody, plan_path: str | None, quick: bool) -> list[Case]:
    out = [Case("straight", straight_plan(body)),
           Case("offset 1cm", straight_plan(body), (0.0, 0.01, 0.0), overrides=RELAXED),
           Case("offset -1cm", straight_plan(body), (0.0, -0.01, 0.0), overrides=RELAXED),
           Case("offset 15deg", straight_plan(body), (0.0, 0.0, np.radians(15)), overrides=RELAXED),
           Case("offset -15deg", straight_plan(body), (0.0, 0.0, -np.radians(15)), overrides=RELAXED),
           Case("offset 1cm+15deg", straight_plan(body), (0.0, 0.01, np.radians(15)), overrides=RELAXED),
           Case("offset 1cm-15deg", straight_plan(body), (0.0, 0.01, -np.radians(15)), overrides=RELAXED),
           Case("offset 1cm+15deg dflt", straight_plan(body), (0.0, 0.01, np.radians(15)),
                note="default thresholds: expected to ask for a replan"),
           Case("two faces (switch)", two_face_plan(body)),
           Case("curved", curved_plan(body))]
    for w in (0.5, 1.0, 1.5):
        out.append(Case(f"kick {w} rad/s", straight_plan(body), kicks=[(1.5, w * 0.1)]))
        if not quick:
            out.append(Case(f"kick -{w} rad/s", straight_plan(body), kicks=[(1.5, -w * 0.1)]))
    if plan_path:
        out.append(Case(f"paper plan {os.path.basename(plan_path)}", Plan.from_json(open(plan_path).read()),
                        note="ca3p-plan output, all face segments"))
    return out


def _fmt(v, f="{:.2f}"):
    return "-" if v is None else (f.format(v) if isinstance(v, float) else str(v))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="ca3p-mpc-bench", description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results as JSON to this path")
    ap.add_argument("--plan", help="a ca3p-plan/1 file whose face segments to execute as one more case")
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
    plants = [PlantConfig(mu_scale=0.8, c_scale=1.2)] + ([] if a.quick else [PlantConfig(mu_scale=1.2, c_scale=0.8)])
    results = []
    for pc in plants:
        for case in cases(body, a.plan, a.quick):
            results.append(run_case(body, height, case, pc, replace(cfg)))
    hdr = (f"{'case':24s}{'plant':16s}{'outcome':26s}{'rms mm':>7s}{'rms deg':>8s}{'fin mm':>7s}{'fin deg':>8s}"
           f"{'conv s':>7s}{'losses':>7s}{'missed':>7s}{'fallbk':>7s}{'p99 ms':>7s}")
    print("\nclosed loop (true errors vs the re-timed nominal; conv s = time after which the error stays < 2 mm and "
          "< 1 deg until the first segment ends, from its first push tick, or from the kick; offsets use raised "
          "replan thresholds):")
    print(hdr)
    for r in results:
        print(f"{r['case'][:24]:24s}{r['plant']:16s}{r['outcome'][:26]:26s}{_fmt(r['rms_position_mm']):>7s}"
              f"{_fmt(r['rms_angle_deg']):>8s}{_fmt(r['final_position_mm']):>7s}{_fmt(r['final_angle_deg']):>8s}"
              f"{_fmt(r['converged_s']):>7s}{r['contact_losses']:7d}{r['missed_deadlines']:7d}{r['fallbacks']:7d}"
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
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"machine": platform.node(), "solve_time": st, "closed_loop": results,
                       "closed_loop_solve_ms": cl, "load_average": os.getloadavg()}, fh, indent=1)
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
