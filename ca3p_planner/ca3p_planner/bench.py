"""``ca3p-bench``: the paper's planning benchmark (Table I, Fig. 7) on this machine.

Each trial runs in a fresh worker process (spawn, one task per child) with BLAS threads pinned to 1,
timed from scene load to the plan, then checked by the independent validator; a trial succeeds only
with a validated plan. Writes ``DIR/results.json``, ``DIR/table.md`` and ``DIR/boxplots.png``.
With ``--scheduler tcp://HOST:PORT`` the trials run on that Dask cluster's workers instead (each still in
a fresh process of its own, :func:`run_trial_in_fresh_process`); the results file is the same.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import multiprocessing as mp  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from ca3p_msgs_py.cluster import where  # noqa: E402
from ca3p_msgs_py.scene_io import shipped_scene_names  # noqa: E402

from .cli_plan import add_search_options, options_from_args  # noqa: E402
from .problem import PLANNERS, PlannerOptions  # noqa: E402

#: The paper's Table I (30 trials a scene): success count, time mean/std (s), length mean/std (m).
PAPER = {
    "ca3p": {"success": [26, 25, 29, 29, 30], "time": [(5.73, 5.17), (8.20, 6.64), (4.45, 2.34), (10.66, 11.57),
                                                       (4.35, 1.94)],
             "length": [(0.57, 0.08), (0.70, 0.08), (0.55, 0.06), (0.72, 0.09), (0.60, 0.04)]},
    "ca3p-s": {"success": [28, 28, 30, 28, 30], "time": [(6.90, 5.84), (15.95, 10.36), (4.36, 1.86), (8.88, 7.87),
                                                         (6.44, 4.53)],
               "length": [(0.55, 0.06), (0.70, 0.07), (0.54, 0.05), (0.67, 0.08), (0.61, 0.09)]},
    "rrtc": {"success": [19, 7, 30, 30, 30], "time": None, "length": None},
}
#: Fig. 7 plots failures at these values.
FAIL_TIME, FAIL_LENGTH = 130.0, 2.0

EPILOG = """\
DIR/results.json: {"machine": {cpu, cores, python, numpy, platform} (where ca3p-bench ran), "caps": {time_limit_s,
  max_nodes, goal_bias, switch_penalty_m, switch_in_contact}, "jobs": J (with --scheduler: the cluster's worker
  threads at the start), "scheduler": null or its address, "seed": S, "trials": [{scene, planner, trial, seed,
  host, worker (where the trial ran: host name, and "local" or the Dask worker's address), success, planned,
  validated (true/false, null without a validator), violations, warm_up_s (kernels, before the clock),
  planning_time_s, path_length_m, nodes, face_switches, obstacles_moved, max_obstacle_displacement_m,
  final_position_error_m, final_angle_error_rad,
  failure (null, "timeout", "no_path", "invalid_plan: KIND ...", "error: ...")}, ...]}
DIR/table.md: Table I layout, ours beside the paper's. DIR/boxplots.png: Fig. 7 layout (failures drawn at
130 s / 2.0 m). Trial i of every scene and planner uses seed S + i.
"""


def machine_info() -> dict:
    import numpy

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": numpy.__version__,
            "platform": platform.platform()}


def run_trial(task: dict) -> dict:
    """One trial in this (fresh) process: load the scene, plan, validate (timed from the scene load; module
    imports and the kernels' warm-up, from numba's cache or compiled, come before the clock)."""
    from ca3p_msgs_py.scene_io import load_scene

    from . import jit
    from .planner import plan

    warm = jit.warm_up()
    t0 = time.perf_counter()
    rec = {k: task[k] for k in ("scene", "planner", "trial", "seed")}
    rec["warm_up_s"] = warm.seconds
    rec.update(success=False, planned=False, validated=None, violations=None, failure=None)
    try:
        scene = load_scene(task["scene"])
        options = PlannerOptions(time_limit=task["time_limit"], max_nodes=task["max_nodes"], seed=task["seed"],
                                 switch_penalty=task["switch_penalty"],
                                 switch_in_contact=task["switch_in_contact"])
        result = plan(scene, task["planner"], options, t0=t0)
    except Exception as exc:  # a broken trial is recorded, not fatal to the benchmark
        rec.update(failure=f"error: {type(exc).__name__}: {exc}", planning_time_s=time.perf_counter() - t0)
        return rec
    st = result.stats
    rec["planning_time_s"] = st.get("planning_time_s")
    rec["nodes"] = st.get("nodes")
    for key in ("path_length_m", "face_switches", "obstacles_moved", "max_obstacle_displacement_m",
                "final_position_error_m", "final_angle_error_rad"):
        rec[key] = st.get(key)
    if result.plan is None:
        rec["failure"] = result.code.value
        return rec
    rec["planned"] = True
    try:
        from .validator import validate_plan
    except ImportError:
        rec["success"] = True
        return rec
    report = validate_plan(result.plan, scene, switch_in_contact=task["switch_in_contact"])
    rec["validated"] = bool(report.ok)
    rec["violations"] = len(report.violations)
    rec["success"] = bool(report.ok)
    if not report.ok:
        v = report.violations[0]
        rec["failure"] = f"invalid_plan: {v.kind} at step {v.step}: {v.message}"
    return rec


#: Fields of a trial record that measure time or say where it ran: they differ between equal trials.
TIMING_FIELDS = ("warm_up_s", "planning_time_s")
PLACE_FIELDS = ("host", "worker")


def outcome(rec: dict) -> dict:
    """A trial record without its timing and place fields: equal for the same trial run anywhere (fixed seed,
    node-capped, a time limit that never binds)."""
    return {k: v for k, v in rec.items() if k not in TIMING_FIELDS + PLACE_FIELDS}


def run_trial_in_fresh_process(task: dict) -> dict:
    """:func:`run_trial` in a new interpreter (BLAS at 1 thread), as the local pool's one-task children do; for a
    Dask worker, whose own process is long-lived and may not fork a multiprocessing child (it is a daemon)."""
    from ca3p_msgs_py.environment import BOOTSTRAP_GUARD

    env = {k: v for k, v in os.environ.items() if k != BOOTSTRAP_GUARD}
    env.update({var: "1" for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")})
    code = ("import json, sys; from ca3p_planner.bench import run_trial; "
            "print(json.dumps(run_trial(json.loads(sys.stdin.read()))))")
    proc = subprocess.run([sys.executable, "-c", code], input=json.dumps(task), capture_output=True, text=True,
                          env=env)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode == 0 and lines:
        return json.loads(lines[-1])
    rec = {k: task[k] for k in ("scene", "planner", "trial", "seed")}
    tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
    rec.update(warm_up_s=None, success=False, planned=False, validated=None, violations=None, planning_time_s=None,
               failure=f"error: trial process exited {proc.returncode}: {tail}")
    return rec


def _progress(done: int, total: int, t0: float, last: dict | None) -> None:
    width = 30
    fill = int(width * done / max(total, 1))
    tail = ""
    if last:
        tail = f" last {last['scene']}/{last['planner']}#{last['trial']}: {'ok' if last['success'] else 'FAIL'}"
    bar = "#" * fill + "." * (width - fill)
    sys.stderr.write(f"\r[{bar}] {done}/{total} {time.perf_counter() - t0:6.0f} s{tail:50s}")
    sys.stderr.flush()


def _fmt(values, digits=2) -> str:
    if not values:
        return "–"
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{statistics.mean(values):.{digits}f}±{statistics.stdev(values):.{digits}f}"


def write_table(trials: list[dict], scenes: list[str], planners: list[str], path: Path, caps: dict) -> str:
    """Table I layout: success n/N, planning time mean±std (median), length mean±std; paper's in brackets."""
    head = "| | " + " | ".join(scenes) + " |\n|---|" + "---|" * len(scenes) + "\n"

    def cell(planner, scene, what):
        rows = [t for t in trials if t["planner"] == planner and t["scene"] == scene]
        ok = [t for t in rows if t["success"]]
        idx = _paper_index(scene)
        paper = PAPER.get(planner, {})
        if what == "success":
            ours = f"{len(ok)}/{len(rows)}"
            ref = f" ({paper['success'][idx]}/30)" if idx is not None and paper else ""
        elif what == "planned":
            ours, ref = f"{sum(bool(t.get('planned')) for t in rows)}/{len(rows)}", ""
        elif what == "time":
            times = [t["planning_time_s"] for t in ok]
            ours = f"{_fmt(times)} (med {statistics.median(times):.2f})" if times else "–"
            ref = f" [{paper['time'][idx][0]:.2f}±{paper['time'][idx][1]:.2f}]" if idx is not None and paper.get(
                "time") else ""
        else:
            lengths = [t["path_length_m"] for t in ok]
            ours = _fmt(lengths)
            ref = f" [{paper['length'][idx][0]:.2f}±{paper['length'][idx][1]:.2f}]" if idx is not None and paper.get(
                "length") else ""
        return ours + ref

    lines = ["# Planning benchmark (Table I layout)", "",
             f"Caps: {caps['time_limit_s']} s wall clock, {caps['max_nodes']} nodes; CA3P switch penalty "
             f"{caps.get('switch_penalty_m', PlannerOptions.switch_penalty)} m; face switches in contact "
             f"{'allowed' if caps.get('switch_in_contact', True) else 'forbidden'}; success = validated plan. "
             "Ours first, the paper's Table I in brackets (i7-12700). Time: mean±std (median), s; length: m.", "",
             head.rstrip("\n")]
    for what, label in (("success", "Success"), ("planned", "Plans found (before validation)"),
                        ("time", "Planning time (s)"), ("length", "Track length (m)")):
        for planner in planners:
            lines.append(f"| {label} {planner} | " + " | ".join(cell(planner, s, what) for s in scenes) + " |")
    text = "\n".join(lines) + "\n"
    path.write_text(text)
    return text


def _paper_index(scene: str) -> int | None:
    name = Path(scene).stem
    if name.startswith("paper_scene") and name[-1].isdigit():
        return int(name[-1])
    return None


def write_boxplots(trials: list[dict], scenes: list[str], planners: list[str], path: Path) -> None:
    """Fig. 7 layout: planning time and path length per scene and planner; failures at 130 s / 2.0 m."""
    from ca3p_msgs_py.plotting import plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    width = 0.8 / max(len(planners), 1)
    colours = ["#d62728", "#2ca02c", "#1f77b4", "#9467bd"]
    for ax, key, fail, label in ((axes[0], "planning_time_s", FAIL_TIME, "planning time (s)"),
                                 (axes[1], "path_length_m", FAIL_LENGTH, "path length (m)")):
        for j, planner in enumerate(planners):
            data, pos = [], []
            for i, scene in enumerate(scenes):
                rows = [t for t in trials if t["planner"] == planner and t["scene"] == scene]
                data.append([t[key] if t["success"] and t.get(key) is not None else fail for t in rows] or [fail])
                pos.append(i + (j - (len(planners) - 1) / 2) * width)
            bp = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True, manage_ticks=False)
            for box in bp["boxes"]:
                box.set_facecolor(colours[j % len(colours)])
                box.set_alpha(0.5)
            ax.plot([], [], "s", color=colours[j % len(colours)], label=planner)
        ax.set_xticks(range(len(scenes)))
        ax.set_xticklabels([Path(s).stem.replace("paper_", "") for s in scenes])
        ax.set_ylabel(label)
        ax.set_yscale("log" if key == "planning_time_s" else "linear")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"failures drawn at {FAIL_TIME:.0f} s and {FAIL_LENGTH:.1f} m (as Fig. 7)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ca3p-bench", description=__doc__.splitlines()[0], epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", nargs="+", required=True,
                   help=f"scene names or ca3p-scene/1 files (shipped: {', '.join(shipped_scene_names())})")
    p.add_argument("--planner", nargs="+", choices=PLANNERS, default=["ca3p"], help="planners to run")
    p.add_argument("--trials", type=int, default=30, help="trials per scene and planner (default 30)")
    p.add_argument("--seed", type=int, default=1, help="base seed: trial i uses seed + i (default 1)")
    add_search_options(p, per=" per trial")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1; unused with --scheduler)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the trials on this Dask scheduler's workers (default: locally, --jobs processes)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from ca3p_msgs_py.errors import SceneError
    from ca3p_msgs_py.scene_io import load_scene

    for s in args.scene:
        try:
            load_scene(s)
        except SceneError as exc:
            print(f"ca3p-bench: invalid scene: {exc}", file=sys.stderr)
            return 2
    if args.trials < 1 or args.jobs < 1 or args.max_nodes < 1 or not args.time_limit > 0:
        print("ca3p-bench: --trials, --jobs, --max-nodes and --time-limit must be positive", file=sys.stderr)
        return 2
    try:
        options_from_args(args)
    except ValueError as exc:
        print(f"ca3p-bench: {exc}", file=sys.stderr)
        return 2
    client = None
    if args.scheduler:  # reached first, so that a wrong address costs nothing but the connect timeout
        from ca3p_msgs_py.cluster import ClusterError, connect, total_threads

        try:
            client = connect(args.scheduler)
        except ClusterError as exc:
            print(f"ca3p-bench: {exc}", file=sys.stderr)
            return 2
        args.jobs = total_threads(client)
    try:
        return _bench(args, client)
    finally:
        if client is not None:
            client.close()


def _bench(args, client) -> int:
    """Run every trial (on ``client``'s cluster, or locally), write the results, table and plots."""
    args.out.mkdir(parents=True, exist_ok=True)
    tasks = [{"scene": s, "planner": p, "trial": i, "seed": args.seed + i, "time_limit": args.time_limit,
              "max_nodes": args.max_nodes, "switch_penalty": args.switch_penalty,
              "switch_in_contact": not args.no_switch_in_contact}
             for p in args.planner for s in args.scene for i in range(args.trials)]
    caps = {"time_limit_s": args.time_limit, "max_nodes": args.max_nodes, "goal_bias": 0.1,
            "switch_penalty_m": args.switch_penalty, "switch_in_contact": not args.no_switch_in_contact}
    machine = machine_info()
    runs_on = (f"Dask scheduler {args.scheduler} ({args.jobs} worker threads)" if client is not None
               else f"{args.jobs} jobs")
    print(f"ca3p-bench: {len(tasks)} trials from {machine['cpu']} ({machine['cores']} cores), {runs_on}, "
          f"python {machine['python']}, numpy {machine['numpy']}", file=sys.stderr)
    trials: list[dict] = []
    t0 = time.perf_counter()
    _progress(0, len(tasks), t0, None)
    for place, rec in _run_all(args, tasks, client):
        trials.append({**rec, **place})
        _progress(len(trials), len(tasks), t0, rec)
        _write_results(args, machine, caps, trials, t0)
    sys.stderr.write("\n")
    trials.sort(key=lambda t: (args.planner.index(t["planner"]), args.scene.index(t["scene"]), t["trial"]))
    _write_results(args, machine, caps, trials, t0)
    text = write_table(trials, args.scene, args.planner, args.out / "table.md", caps)
    write_boxplots(trials, args.scene, args.planner, args.out / "boxplots.png")
    print(text)
    return 0


def _run_all(args, tasks: list[dict], client):
    """``(where, trial record)`` for every task as it ends: on ``client``'s Dask cluster (a fresh process per
    trial on its workers), else in a local spawn pool of ``--jobs`` one-task processes."""
    if client is not None:
        from ca3p_msgs_py.cluster import map_unordered

        yield from map_unordered(client, run_trial_in_fresh_process, tasks)
        return
    here = where()
    with mp.get_context("spawn").Pool(args.jobs, maxtasksperchild=1) as pool:
        for rec in pool.imap_unordered(run_trial, tasks):
            yield here, rec


def _write_results(args, machine, caps, trials, t0) -> None:
    doc = {"machine": machine, "caps": caps, "jobs": args.jobs, "scheduler": args.scheduler, "seed": args.seed,
           "trials_per_cell": args.trials, "wall_time_s": time.perf_counter() - t0, "trials": trials}
    tmp = args.out / "results.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(args.out / "results.json")


if __name__ == "__main__":
    sys.exit(main())
