"""CPU seconds of process trees, read from ``/proc`` (pure: no rclpy; Linux).

A node's CPU is that of its whole process tree: the node and every process it started (the
planner's worker). :class:`CpuMeter` counts each process by its own ``utime + stime``, keeping the
newest reading of every process it has seen, so a process that ends between two readings keeps
the figure it had when last seen (a reaped child's time is never taken from its parent's
``cutime``, which would count it twice). Where ``/proc`` is missing (not Linux) nothing is counted.

The bringup names each tree by its node key (``summary.json``'s ``cpu``); :mod:`ca3p_bringup.cpu_table`
names the processes of any command by their command lines, for the same table on an older commit.
"""

from __future__ import annotations

import os
import resource
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

PROC = Path("/proc")
TICK_S = 1.0 / os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 0.01  #: one clock tick of /proc, s
SELF = "bringup"  #: the name under which :meth:`CpuMeter.read` counts the calling process itself


@dataclass(frozen=True)
class ProcStat:
    """The fields of ``/proc/PID/stat`` used here: parent pid and CPU times (s)."""

    pid: int
    ppid: int
    own_s: float  # utime + stime
    reaped_s: float  # cutime + cstime: children already waited for


def read_stat(pid: int) -> ProcStat | None:
    """``/proc/PID/stat`` of one process, or None where it has gone (or /proc is missing)."""
    try:
        text = (PROC / str(pid) / "stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # the command name, in parentheses, may hold spaces
    ticks = [int(v) for v in fields[11:15]]  # utime stime cutime cstime (fields 14-17 of stat(5))
    return ProcStat(pid, int(fields[1]), (ticks[0] + ticks[1]) * TICK_S, (ticks[2] + ticks[3]) * TICK_S)


def all_stats() -> dict[int, ProcStat]:
    """Every process's :class:`ProcStat` by pid (empty where /proc is missing)."""
    out = {}
    try:
        entries = [e for e in os.listdir(PROC) if e.isdigit()]
    except OSError:
        return out
    for entry in entries:
        st = read_stat(int(entry))
        if st is not None:
            out[st.pid] = st
    return out


def descendants(root: int, stats: dict[int, ProcStat]) -> list[int]:
    """``root`` and every living process below it (empty if ``root`` has gone)."""
    if root not in stats:
        return []
    children: dict[int, list[int]] = {}
    for st in stats.values():
        children.setdefault(st.ppid, []).append(st.pid)
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo.extend(children.get(pid, ()))
    return out


def self_cpu_s() -> float:
    """CPU seconds of the calling process alone (its threads included)."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def trees(roots: dict[str, int]) -> Callable[[dict[int, ProcStat]], dict[int, str]]:
    """A naming for :class:`CpuMeter`: every process of the tree below ``roots[name]`` is ``name``."""
    def name_of(stats: dict[int, ProcStat]) -> dict[int, str]:
        return {pid: name for name, root in roots.items() for pid in descendants(root, stats)}
    return name_of


@dataclass
class CpuMeter:
    """CPU seconds per name over a span (see the module docstring).

    ``name_of`` maps the processes to count, by pid, to their names; the calling process is counted
    as :data:`SELF` where ``include_self``."""

    name_of: Callable[[dict[int, ProcStat]], dict[int, str]]
    include_self: bool = True
    start: dict[int, float] = field(default_factory=dict)  # pid -> own CPU s at the span's start
    last: dict[int, tuple[str, float]] = field(default_factory=dict)  # pid -> (name, newest own CPU s)
    started: bool = False

    def _read(self) -> dict[int, tuple[str, float]]:
        stats = all_stats()
        now = {pid: (name, stats[pid].own_s) for pid, name in self.name_of(stats).items()}
        if self.include_self:
            now[os.getpid()] = (SELF, self_cpu_s())
        return now

    def begin(self) -> None:
        """Start the span: each process seen now counts from here, one first seen later from 0."""
        self.last = self._read()
        self.start = {pid: v for pid, (_, v) in self.last.items()}
        self.started = True

    def sample(self) -> None:
        """Keep the newest reading of each process (call it often, and once just before the processes end)."""
        if self.started:
            self.last.update(self._read())

    def table(self) -> dict[str, float]:
        """CPU seconds per name over the span, rounded to 0.01 s (empty before :meth:`begin`)."""
        out: dict[str, float] = {}
        for pid, (name, v) in self.last.items():
            out[name] = out.get(name, 0.0) + v - self.start.get(pid, 0.0)
        return {name: round(v, 2) for name, v in out.items()}


def cpu_report(table: dict[str, float], sim_s: float | None, wall_s: float | None) -> dict:
    """The ``cpu`` block of a run's summary: per-process CPU seconds, their total, and its rates."""
    total = round(sum(table.values()), 2)
    return {"span": "goal sent to the end of the run", "per_process_s": dict(sorted(table.items())),
            "total_s": total, "sim_s": sim_s, "wall_s": wall_s,
            "cpu_per_sim_s": round(total / sim_s, 3) if sim_s else None,
            "sim_per_wall": round(sim_s / wall_s, 3) if sim_s and wall_s else None}


def cpu_line(report: dict | None) -> str:
    """One line of a :func:`cpu_report`: total, its rates, and each process, largest first ('' if none)."""
    if not report or report.get("total_s") is None:
        return ""
    per = sorted(report["per_process_s"].items(), key=lambda kv: -kv[1])
    rate = "-" if report.get("cpu_per_sim_s") is None else f"{report['cpu_per_sim_s']:.2f}"
    speed = "-" if report.get("sim_per_wall") is None else f"{report['sim_per_wall']:.2f}"
    return (f"CPU {report['total_s']:.1f} s ({rate} per sim s, sim/wall {speed}): "
            + ", ".join(f"{k} {v:.1f}" for k, v in per))
