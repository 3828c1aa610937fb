"""``ca3p-cpu-table -- COMMAND ...``: CPU seconds per node of a bringup run, sampled from ``/proc`` (pure).

The bringup's ``summary.json`` lists them itself (its ``cpu`` block); this script gives the same table
for a command that does not, such as the bringup of an older commit run from its own worktree::

    ca3p-cpu-table --json before.json -- /path/to/old/.venv/bin/ca3p-bringup --scene ur5_tabletop --headless

It runs the command, passes its output through, and reads ``/proc`` every ``--period`` s. The span,
as in the summary, starts at the bringup's ``goal sent`` line and ends when the last node has gone; its sim time
is the last ``sim t=`` of the progress lines. Each process is named by its own or its nearest
ancestor's executable (``ca3p-sim-node`` or ``ca3p_sim.node`` is ``sim``, ...); the rest is ``other``.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

from .cpu_usage import PROC, CpuMeter, ProcStat, cpu_line, cpu_report, descendants

#: process name -> the executable or module names that make it (the first word before ``--ros-args``)
NAMES = {
    "recorder": ("ca3p-record", "ca3p_bringup.record_node"),
    "sim": ("ca3p-sim-node", "ca3p_sim.node"),
    "perception": ("ca3p-perception-node", "ca3p_perception.node"),
    "planner": ("ca3p-planner-node", "ca3p_planner.node"),
    "controller": ("ca3p-controller-node", "ca3p_controller.node"),
    "bringup": ("ca3p-bringup", "ca3p_bringup.bringup"),
}
GOAL_SENT = "goal sent"
SIM_T = re.compile(r"\b(?:sim|wall) t=\s*([0-9.]+) s")


def name_of_cmdline(words: list[str]) -> str | None:
    """The process name of a command line (its words before ``--ros-args``), or None."""
    if "--ros-args" in words:
        words = words[:words.index("--ros-args")]
    base = {Path(w).name for w in words}
    for name, exes in NAMES.items():
        if base.intersection(exes):
            return name
    return None


def _cmdline(pid: int) -> list[str]:
    try:
        return (PROC / str(pid) / "cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return []


class CommandTree:
    """A naming for :class:`CpuMeter`: the processes below ``root``, each named by its nearest named ancestor."""

    def __init__(self, root: int):
        self.root = root
        self.names: dict[int, str | None] = {}  # pid -> its own name from its command line (cached)

    def __call__(self, stats: dict[int, ProcStat]) -> dict[int, str]:
        out = {}
        for pid in descendants(self.root, stats):
            if pid not in self.names:
                self.names[pid] = name_of_cmdline(_cmdline(pid))
            at, name = pid, self.names[pid]
            while name is None and at != self.root and at in stats:
                at = stats[at].ppid
                name = self.names.get(at)
            out[pid] = name or "other"
        return out


def nodes_alive(meter: CpuMeter) -> bool:
    """Whether a node process (not the bringup, not ``other``) of the meter's last reading still runs."""
    return any(name not in ("bringup", "other") and (PROC / str(pid)).is_dir() for pid, (name, _) in meter.last.items())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ca3p-cpu-table", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--period", type=float, default=0.25, help="seconds between /proc readings (default 0.25)")
    ap.add_argument("--json", type=Path, help="also write the table (the summary's cpu block) here")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="-- COMMAND [ARGS...]")
    args = ap.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        ap.error("give the command to run after --")
    if not PROC.is_dir():
        print("ca3p-cpu-table: /proc is missing (Linux only)", file=sys.stderr)
        return 2
    try:
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    except OSError as exc:
        print(f"ca3p-cpu-table: cannot run {command[0]!r}: {exc}", file=sys.stderr)
        return 2
    meter = CpuMeter(CommandTree(proc.pid), include_self=False)
    goal = threading.Event()
    sim_s: list[float] = []
    wall0: list[float] = []

    def watch() -> None:
        for line in proc.stdout:
            sys.stdout.write(line)
            if not goal.is_set() and GOAL_SENT in line:
                meter.begin()
                wall0.append(time.monotonic())
                goal.set()
            elif goal.is_set() and (m := SIM_T.search(line)):
                sim_s.append(float(m.group(1)))

    reader = threading.Thread(target=watch, daemon=True)
    reader.start()
    wall_end = None
    while proc.poll() is None:
        if goal.is_set() and wall_end is None:
            meter.sample()
            if not nodes_alive(meter):  # the run is over: what follows (figures, video) is not in the span
                wall_end = time.monotonic()
        time.sleep(args.period)
    reader.join(timeout=5.0)
    if not goal.is_set():
        print(f"ca3p-cpu-table: no {GOAL_SENT!r} line in the command's output: nothing measured "
              f"(exit {proc.returncode})", file=sys.stderr)
        return 2
    report = cpu_report(meter.table(), sim_s[-1] if sim_s else None, (wall_end or time.monotonic()) - wall0[0])
    report["command"] = command
    print(f"[ca3p-cpu-table] {cpu_line(report)}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
