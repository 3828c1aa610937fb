"""Run ``ca3p-bringup`` over scenes x seeds, one run at a time, and tabulate the runs' ``summary.json``.

``ca3p-sweep --scenes paper_scene0 ur5_tabletop --seeds 0 1 2 --out DIR`` runs
``ca3p-bringup --scene S --seed N --headless --out DIR/S-seedN`` for every pair (sequentially: the
node set of one run already uses every core of a small machine), each under a wall-clock limit
(``--run-timeout``; the bringup gets SIGINT, then SIGTERM / SIGKILL, when it passes), prints a progress
line as each run ends (:func:`progress_line`), then prints a table per scene: successes/N, time to goal
(sim s, median over successes), final position and angle error of the target (median, max over all runs
with a pose), replans, face switches, obstacles moved (mean), and wall time per run (median); and the
failures with their reason. It writes ``DIR/sweep.json`` (every run's key figures and the per-scene rows),
``DIR/sweep.md`` (the table) and ``DIR/sweep.png`` (success per scene and time-to-goal boxes,
:func:`~ca3p_bringup.sweep_figure.write_figure`). ``--tabulate`` only reads the ``summary.json`` files
already in ``DIR`` (no run). Each run has a ROS domain of its own, reserved on this host, with LOCALHOST
discovery (:func:`run_isolated`): no other ROS process of the machine, a second sim's ``/clock`` above all, reaches
a run (one such ``/clock`` sent a run's clock 22 s back and it failed).

``--scheduler tcp://HOST:PORT`` runs them on that Dask cluster's workers instead, a seed round (or, with
``--order scene``, the whole sweep) at a time, each run isolated as here (runs that share a worker's host must not
hear each other, and domain reservations are per host); a run's folder is then written on its worker's machine
(the same absolute path), and the record it returns carries everything the table needs. Every record says where
it ran (``host``, ``worker``).

Pure (no rclpy): the runs are subprocesses; the tabulation is :func:`scene_rows` / :func:`markdown`.
"""

from __future__ import annotations

import argparse
import calendar
import json
import math
import os
import re
import signal
import statistics
import subprocess
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

from ca3p_msgs_py.cluster import ClusterError, where
from ca3p_msgs_py.environment import BOOTSTRAP_GUARD

from .sweep_figure import write_figure

DEFAULT_SCENES = ["paper_scene0", "paper_scene1", "paper_scene2", "paper_scene3", "paper_scene4", "ur5_tabletop"]


@dataclass
class RunRecord:
    """Key figures of one bringup run (from its ``summary.json``; units SI, times in s)."""

    scene: str
    seed: int
    out: str
    exit_code: int | None
    success: bool
    reason: str
    message: str
    time_to_goal_s: float | None
    sim_time_s: float | None
    final_position_error_m: float | None
    final_angle_error_rad: float | None
    replans: int | None
    face_switches: int | None
    obstacles_moved: int | None
    plans_received: int | None
    controller_phase: str
    wall_time_s: float | None  # the sweep's wall clock for the whole bringup process (start-up included)
    recording_bytes: int | None
    detail: str = ""  # failed run: the last warning/error line of the node logs that explains it
    host: str = ""  # where it ran: host name ("" when only tabulated)
    worker: str = ""  # "local", or the Dask worker's address


def failure_detail(summary: dict, reason: str) -> str:
    """The log line that best explains a failure: a dead node's last line, else the controller's last warning."""
    logs = summary.get("node_logs") or {}
    key = reason.split(": ", 1)[1] if reason.startswith("node_died: ") else "controller"
    try:
        lines = [ln.strip() for ln in Path(logs.get(key, "")).read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    if key != "controller":
        return f"{key}: {lines[-1]}" if lines else ""
    warn = [ln for ln in lines if "[WARN]" in ln or "[ERROR]" in ln]
    last = lines[-1] if lines else ""
    return "controller: " + (f"{warn[-1]} ... last: {last}" if warn and warn[-1] != last else last)


def run_dir(out: Path, scene: str, seed: int) -> Path:
    """Output folder of one run: ``<out>/<scene>-seed<seed>``."""
    return Path(out) / f"{Path(scene).stem}-seed{int(seed)}"


def bringup_command(scene: str, seed: int, out: Path, time_limit: float, extra: list[str]) -> list[str]:
    """argv of one ``ca3p-bringup`` run (the console script next to this interpreter, else ``python -m``)."""
    exe = Path(sys.executable).parent / "ca3p-bringup"
    head = [str(exe)] if exe.is_file() else [sys.executable, "-m", "ca3p_bringup.bringup"]
    return head + ["--scene", scene, "--seed", str(int(seed)), "--headless", "--out", str(out),
                   "--time-limit", f"{float(time_limit):g}", *extra]


#: A progress line of ``ca3p-bringup`` (:meth:`ca3p_bringup.run_monitor.RunMonitor.progress_line`).
PROGRESS = re.compile(r"sim t=\s*(?P<t>[-\d.]+) s\s+phase=(?P<phase>\S+)\s+dist=\s*(?P<dist>[\d.?]+) m\s+"
                      r"angle=\s*(?P<angle>[\d.?]+) rad\s+replans=(?P<replans>\d+)")


def stalled_for(lines: list[str], pos_tol: float = 1e-3, ang_tol: float = 0.01) -> float:
    """Sim s for which the target has not moved (within ``pos_tol`` m / ``ang_tol`` rad) while the controller
    was in one phase other than ``planning`` with no new replan, up to the last progress line in ``lines``."""
    rows = [m.groupdict() for m in map(PROGRESS.search, lines) if m]
    if not rows or rows[-1]["phase"] == "planning" or "?" in (rows[-1]["dist"] + rows[-1]["angle"]):
        return 0.0
    last = rows[-1]
    first = last
    for r in reversed(rows):
        if (r["phase"] != last["phase"] or r["replans"] != last["replans"] or "?" in r["dist"] + r["angle"]
                or abs(float(r["dist"]) - float(last["dist"])) > pos_tol
                or abs(float(r["angle"]) - float(last["angle"])) > ang_tol):
            break
        first = r
    return float(last["t"]) - float(first["t"])


def _stop(proc: subprocess.Popen) -> None:
    """SIGINT the bringup (it stops its nodes and writes its summary), then SIGTERM, then SIGKILL."""
    for sig, wait_s in ((signal.SIGINT, 40.0), (signal.SIGTERM, 10.0), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


def run_one(scene: str, seed: int, out: Path, time_limit: float, run_timeout: float, extra: list[str],
            stall_s: float = 0.0, env: dict | None = None) -> RunRecord:
    """Run one bringup (its output goes to ``<run dir>/bringup.out``) and read its summary.

    The run is stopped (SIGINT) after ``run_timeout`` wall s, or when ``stall_s`` > 0 and the target has
    not moved for ``stall_s`` sim s outside planning (:func:`stalled_for`); both count as failures.
    ``env`` (default ``os.environ``) is the bringup's environment, less the wheels' bootstrap guard.
    """
    d = run_dir(out, scene, seed)
    d.mkdir(parents=True, exist_ok=True)
    argv = bringup_command(scene, seed, d, time_limit, extra)
    env = {k: v for k, v in (os.environ if env is None else env).items() if k != BOOTSTRAP_GUARD}
    t0 = time.monotonic()
    why = ""
    out_path = d / "bringup.out"
    with open(out_path, "wb") as log:
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                                start_new_session=True)
        while proc.poll() is None:
            if time.monotonic() - t0 > run_timeout:
                why = f"sweep_timeout: past the sweep's {run_timeout:g} s wall limit"
            elif stall_s > 0:
                stuck = stalled_for(out_path.read_text(errors="replace").splitlines()[-200:])
                if stuck >= stall_s:
                    why = f"stalled: the target did not move for {stuck:.0f} sim s outside planning"
            if why:
                _stop(proc)
                break
            time.sleep(1.0)
    wall = time.monotonic() - t0
    rec = read_run(scene, seed, d, exit_code=proc.returncode, wall_time_s=wall)
    if why:
        said = f"{rec.reason}: {rec.message}"
        rec.success = False
        rec.reason = why.split(":")[0]
        rec.message = f"{why} (stopped by the sweep; the bringup then said {said})"
    return rec


def run_isolated(job: dict) -> RunRecord:
    """:func:`run_one` (``job``: its keyword arguments) on a ROS domain reserved on this host and with LOCALHOST
    discovery: other ROS processes on the host (other runs on a Dask worker's, a user's nodes here) never reach it."""
    from ca3p_msgs_py.environment import reserve_domain_id

    with reserve_domain_id() as domain:
        env = domain.export(dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
        return run_one(**job, env=env)


def _num(d: dict, key: str):
    v = d.get(key)
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def read_run(scene: str, seed: int, d: Path, exit_code: int | None = None,
             wall_time_s: float | None = None) -> RunRecord:
    """The :class:`RunRecord` of the run in folder ``d`` (a missing or unreadable summary: a failed run)."""
    try:
        s = json.loads((Path(d) / "summary.json").read_text())
    except (OSError, ValueError) as exc:
        s = {"reason": "no_summary", "message": f"no readable summary.json: {exc}"}
    rec_path = s.get("recording")
    size = Path(rec_path).stat().st_size if rec_path and Path(rec_path).is_file() else None
    code = exit_code if exit_code is not None else s.get("exit_code")
    return RunRecord(
        scene=str(s.get("scene") or Path(scene).stem), seed=int(seed), out=str(d), exit_code=code,
        success=bool(s.get("success")) and code == 0, reason=str(s.get("reason", "?")),
        message=str(s.get("message", "")), time_to_goal_s=_num(s, "time_to_goal_s"),
        sim_time_s=_num(s, "sim_time_s"), final_position_error_m=_num(s, "final_position_error_m"),
        final_angle_error_rad=_num(s, "final_angle_error_rad"), replans=_num(s, "replans"),
        face_switches=_num(s, "face_switches"), obstacles_moved=_num(s, "obstacles_moved"),
        plans_received=_num(s, "plans_received"), controller_phase=str(s.get("controller_phase", "")),
        wall_time_s=wall_time_s if wall_time_s is not None else _num(s, "wall_time_s"), recording_bytes=size,
        detail="" if s.get("success") else failure_detail(s, str(s.get("reason", ""))))


def _median(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def _max(xs):
    xs = [x for x in xs if x is not None]
    return max(xs) if xs else None


def _mean(xs):
    xs = [x for x in xs if x is not None]
    return statistics.fmean(xs) if xs else None


def scene_rows(records: list[RunRecord], order: list[str] | None = None) -> list[dict]:
    """One row per scene (``order`` first, then first-seen): successes, medians, maxima, means, failure reasons."""
    seen = [Path(s).stem for s in (order or [])] + [r.scene for r in records]
    scenes = [s for s in dict.fromkeys(seen) if any(r.scene == s for r in records)]
    rows = []
    for scene in scenes:
        rs = [r for r in records if r.scene == scene]
        ok = [r for r in rs if r.success]
        rows.append({
            "scene": scene, "runs": len(rs), "successes": len(ok),
            "time_to_goal_s_median": _median([r.time_to_goal_s for r in ok]),
            "position_error_mm_median": _scale(_median([r.final_position_error_m for r in rs]), 1e3),
            "position_error_mm_max": _scale(_max([r.final_position_error_m for r in rs]), 1e3),
            "angle_error_deg_median": _scale(_median([r.final_angle_error_rad for r in rs]), 180 / math.pi),
            "angle_error_deg_max": _scale(_max([r.final_angle_error_rad for r in rs]), 180 / math.pi),
            "replans_mean": _mean([r.replans for r in rs]),
            "face_switches_mean": _mean([r.face_switches for r in rs]),
            "obstacles_moved_mean": _mean([r.obstacles_moved for r in rs]),
            "wall_time_s_median": _median([r.wall_time_s for r in rs]),
            "failures": {f"seed {r.seed}": r.reason for r in rs if not r.success},
            "failure_reasons": dict(Counter(r.reason for r in rs if not r.success)),
        })
    return rows


def _scale(v, k):
    return None if v is None else v * k


def _f(v, fmt: str) -> str:
    return "–" if v is None else format(v, fmt)


def markdown(rows: list[dict], records: list[RunRecord]) -> str:
    """The per-scene table, then one line per failed run, as GitHub markdown."""
    lines = ["| scene | success | time to goal (sim s, median) | pos. error mm (median / max) | "
             "angle error ° (median / max) | replans (mean) | face switches (mean) | obstacles moved (mean) | "
             "wall s per run (median) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['successes']}/{r['runs']} | {_f(r['time_to_goal_s_median'], '.1f')} | "
                     f"{_f(r['position_error_mm_median'], '.1f')} / {_f(r['position_error_mm_max'], '.1f')} | "
                     f"{_f(r['angle_error_deg_median'], '.1f')} / {_f(r['angle_error_deg_max'], '.1f')} | "
                     f"{_f(r['replans_mean'], '.1f')} | {_f(r['face_switches_mean'], '.1f')} | "
                     f"{_f(r['obstacles_moved_mean'], '.1f')} | {_f(r['wall_time_s_median'], '.0f')} |")
    total = sum(r["runs"] for r in rows)
    lines.append(f"| **all** | {sum(r['successes'] for r in rows)}/{total} | | | | | | | |")
    failed = [r for r in records if not r.success]
    if failed:
        reasons = Counter(r.reason for r in failed)
        lines += ["", "Failure reasons: " + ", ".join(f"{k} × {v}" for k, v in reasons.most_common()), "",
                  "Failures:", ""]
        for r in failed:
            lines.append(f"- {r.scene} seed {r.seed}: exit {r.exit_code}, {r.reason} (controller phase "
                         f"{r.controller_phase or '?'}, sim {_f(r.sim_time_s, '.1f')} s, replans "
                         f"{_f(r.replans, 'd')}): {r.message.splitlines()[0] if r.message else ''}  [{r.out}]")
            if r.detail:
                lines.append(f"  - `{r.detail[:300]}`")
    return "\n".join(lines) + "\n"


def progress_line(rec: RunRecord, done: int, total: int) -> str:
    """One line as a run ends: k/N done, scene, seed, outcome (reason if failed), time to goal (sim s), wall s."""
    outcome = "ok" if rec.success else f"FAILED {rec.reason}"
    return (f"[sweep] {done}/{total} done: {rec.scene} seed {rec.seed} {outcome}, time to goal "
            f"{_f(rec.time_to_goal_s, '.1f')} sim s, wall {_f(rec.wall_time_s, '.0f')} s "
            f"(sim {_f(rec.sim_time_s, '.1f')} s, exit {rec.exit_code})")


def write_results(out: Path, records: list[RunRecord], meta: dict) -> str:
    """Write ``sweep.json``, ``sweep.md`` and (with any run) ``sweep.png`` in ``out``; returns the markdown."""
    rows = scene_rows(records, meta.get("scenes"))
    md = markdown(rows, records)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps({"meta": meta, "scenes": rows, "runs": [asdict(r) for r in records]},
                                               indent=2) + "\n")
    (out / "sweep.md").write_text(md)
    if records:
        write_figure(records, out / "sweep.png", meta.get("scenes"))
    return md


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ca3p-sweep", description=__doc__.split("\n\n")[0],
                                epilog="writes OUT/sweep.json, OUT/sweep.md and OUT/sweep.png")
    p.add_argument("--scenes", nargs="+", default=DEFAULT_SCENES, help="shipped scene names or scene files")
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    p.add_argument("--out", required=True, help="output folder (one sub-folder per run)")
    p.add_argument("--time-limit", type=float, default=150.0, help="each bringup's --time-limit (sim s)")
    p.add_argument("--run-timeout", type=float, default=400.0, help="wall s per run before the sweep stops it")
    p.add_argument("--stall", type=float, default=0.0, metavar="S",
                   help="stop a run whose target has not moved for S sim s outside planning (0: never)")
    p.add_argument("--order", choices=("seed", "scene"), default="seed",
                   help="seed: every scene with seed 0, then seed 1, ... (stopping early keeps the counts equal); "
                        "scene: all seeds of a scene first")
    p.add_argument("--end-by", metavar="HH:MM", help="UTC time by which the sweep must end: with --order seed, a new "
                                                   "seed round starts only when the last round's wall time fits")
    p.add_argument("--tabulate", action="store_true", help="only tabulate the summaries already in --out")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on this Dask scheduler's workers, a seed round at a time (default: here, one by one)")
    p.add_argument("bringup_args", nargs=argparse.REMAINDER,
                   help="after --: more ca3p-bringup arguments (e.g. -- --param perception:publish_debug_image:=false)")
    return p


def _end_by(text: str) -> float:
    """``HH:MM`` (UTC, today) as a Unix time."""
    hh, _, mm = text.partition(":")
    now = time.gmtime()
    return float(calendar.timegm((now.tm_year, now.tm_mon, now.tm_mday, int(hh), int(mm), 0)))


def rounds(pairs: list[tuple[str, int]], order: str) -> list[list[tuple[str, int]]]:
    """``pairs`` in rounds: with ``order`` "seed" one round per seed (in order), else one round of all."""
    if order != "seed":
        return [pairs]
    seeds = list(dict.fromkeys(n for _, n in pairs))
    return [[p for p in pairs if p[1] == n] for n in seeds]


def _run_round(client, jobs: list[dict], done: int, total: int):
    """``(where, RunRecord)`` for each job as it ends: on the Dask cluster (``client``), else here one by one
    (``done`` of ``total`` runs ended before this round)."""
    if client is not None:
        from ca3p_msgs_py.cluster import map_unordered

        print(f"[sweep] {len(jobs)} runs submitted to {client.scheduler.address}", flush=True)
        yield from map_unordered(client, run_isolated, jobs)
        return
    for i, job in enumerate(jobs, done + 1):
        print(f"[sweep] {i}/{total} starting: {job['scene']} seed {job['seed']}", flush=True)
        yield where(), run_isolated(job)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    extra = [a for a in args.bringup_args if a != "--"]
    out = Path(args.out).absolute()  # a Dask worker writes its runs' folders at the same path on its machine
    pairs = ([(s, n) for n in args.seeds for s in args.scenes] if args.order == "seed"
             else [(s, n) for s in args.scenes for n in args.seeds])
    meta = {"scenes": args.scenes, "seeds": args.seeds, "time_limit_s": args.time_limit,
            "run_timeout_s": args.run_timeout, "stall_s": args.stall, "bringup_args": extra,
            "machine": f"{os.cpu_count()} cores", "scheduler": args.scheduler,
            "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    if args.tabulate:
        found = [(s, n, run_dir(out, s, n)) for s, n in pairs]
        records = [read_run(s, n, d) for s, n, d in found if (d / "summary.json").is_file()]
        print(write_results(out, records, meta))
        return 0
    end_by = _end_by(args.end_by) if args.end_by else None
    records: list[RunRecord] = []
    client = None
    try:
        if args.scheduler:
            from ca3p_msgs_py.cluster import connect

            client = connect(args.scheduler)
        groups = rounds(pairs, args.order)
        for k, group in enumerate(groups):
            round_start = time.time()
            jobs = [{"scene": s, "seed": n, "out": out, "time_limit": args.time_limit, "run_timeout": args.run_timeout,
                     "extra": extra, "stall_s": args.stall} for s, n in group]
            for place, rec in _run_round(client, jobs, len(records), len(pairs)):
                rec.host, rec.worker = place["host"], place["worker"]
                records.append(rec)
                print(progress_line(rec, len(records), len(pairs)), flush=True)
                write_results(out, records, meta)  # partial results survive an interrupted sweep
            last_round = time.time() - round_start
            if end_by is not None and k + 1 < len(groups) and time.time() + last_round > end_by:
                seed = groups[k + 1][0][1]
                print(f"[sweep] stopping before seed {seed}: a round takes ~{last_round:.0f} s and the sweep must "
                      f"end by {args.end_by} UTC", flush=True)
                meta["stopped_early"] = f"before seed {seed} (--end-by {args.end_by})"
                break
    except ClusterError as exc:
        print(f"ca3p-sweep: {exc}", file=sys.stderr)
        return 2
    finally:
        if client is not None:
            client.close()
    md = write_results(out, records, meta)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
