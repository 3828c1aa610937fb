"""Where a plan's time goes: wall-clock timers around each search step and each compiled-kernel call.

cProfile cannot see inside numba code, and its per-call overhead distorts a search of many small calls, so
``ca3p-plan --profile OUT`` times with :func:`time.perf_counter` instead: every search step of
:data:`SEARCH_STEPS` (Algorithm 1's steps and the model calls under them; inclusive, so nested steps count
in their callers too) and every call from Python into a kernel of :func:`ca3p_planner.jit.dispatchers`
(kernels called from inside other kernels are part of their caller). What is left of the planning time
after the kernels is Python: the search itself and the glue around the kernels.
"""

from __future__ import annotations

import functools
import json
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

#: (module, class, method) timed as search steps, in the order of Algorithm 1 then the models under it.
SEARCH_STEPS = (
    ("ca3p_planner.ca3p", "CA3P", "sample"),
    ("ca3p_planner.ca3p", "CA3P", "nearest_reachable"),
    ("ca3p_planner.ca3p", "CA3P", "random_extension"),
    ("ca3p_planner.ca3p", "CA3P", "connect"),
    ("ca3p_planner.ca3p", "CA3P", "simulate_contacts"),
    ("ca3p_planner.ca3p", "CA3P", "extend"),
    ("ca3p_planner.ca3p", "CA3P", "connect_goal"),
    ("ca3p_planner.ca3p", "CA3P", "goal_directed_extension"),
    ("ca3p_planner.ca3p", "CA3P", "try_clear_goal"),
    ("ca3p_planner.ca3p", "CA3P", "_add_node"),
    ("ca3p_planner.interaction", "InteractionModel", "step"),
    ("ca3p_planner.interaction", "InteractionModel", "rods_fit"),
    ("ca3p_planner.interaction", "InteractionModel", "target_touches_obstacle"),
    ("ca3p_planner.pathcheck", "PathChecker", "sweep_ok"),
    ("ca3p_planner.pathcheck", "PathChecker", "valid_mask"),
    ("ca3p_planner.pathcheck", "PathChecker", "clear_mask"),
    ("ca3p_planner.reachable", "ReachableSets", "project"),
    ("ca3p_planner.reachable", "ReachableSets", "vertices"),
    ("ca3p_planner.steer", "FlatSteer", "plan_pushes"),
    ("ca3p_msgs_py.mechanics", "PushedBody", "rollout_path"),
)


@dataclass
class Timer:
    """Calls and inclusive wall seconds of one timed function."""

    calls: int = 0
    seconds: float = 0.0


@dataclass
class Profile:
    """The timers of one profiled run: ``steps`` (search steps) and ``kernels`` (compiled kernels), by name."""

    steps: dict[str, Timer] = field(default_factory=dict)
    kernels: dict[str, Timer] = field(default_factory=dict)

    def timed(self, table: dict[str, Timer], name: str, fn):
        timer = table.setdefault(name, Timer())

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                timer.calls += 1
                timer.seconds += time.perf_counter() - t0
        wrapper.__wrapped_for_profile__ = fn
        return wrapper

    def to_dict(self, planning_time_s: float, nodes: int) -> dict:
        def rows(table):
            return [{"name": n, "calls": t.calls, "seconds": t.seconds,
                     "us_per_call": 1e6 * t.seconds / t.calls if t.calls else 0.0,
                     "share_of_planning": t.seconds / planning_time_s if planning_time_s > 0 else 0.0}
                    for n, t in sorted(table.items(), key=lambda kv: -kv[1].seconds) if t.calls]
        kernel_s = sum(t.seconds for t in self.kernels.values())
        return {"planning_time_s": planning_time_s, "nodes": nodes,
                "ms_per_node": 1e3 * planning_time_s / nodes if nodes else None,
                "kernel_seconds": kernel_s, "python_seconds": planning_time_s - kernel_s,
                "steps": rows(self.steps), "kernels": rows(self.kernels)}


@contextmanager
def profiled():
    """Patch the timers in (search-step methods on their classes; kernel dispatchers wherever a loaded module of
    the suite holds them) for the ``with`` block, yielding the :class:`Profile`; everything is restored after."""
    import importlib

    from . import jit

    prof = Profile()
    undo: list[tuple[object, str, object]] = []
    for module, cls_name, method in SEARCH_STEPS:
        cls = getattr(importlib.import_module(module), cls_name)
        fn = cls.__dict__[method]
        undo.append((cls, method, fn))
        setattr(cls, method, prof.timed(prof.steps, f"{cls_name}.{method}", fn))
    kernels = jit.dispatchers()
    by_id = {id(k): name for name, k in kernels.items()}
    wrappers: dict[int, object] = {}
    for mod in [m for n, m in list(sys.modules.items()) if n.startswith(("ca3p_planner", "ca3p_msgs_py"))]:
        for attr, value in list(vars(mod).items()):
            name = by_id.get(id(value))
            if name is not None:
                wrapper = wrappers.setdefault(id(value), prof.timed(prof.kernels, name, value))
                undo.append((mod, attr, value))
                setattr(mod, attr, wrapper)
    try:
        yield prof
    finally:
        for owner, attr, value in reversed(undo):
            setattr(owner, attr, value)


def format_table(report: dict) -> str:
    """The profile as a plain-text table (search steps, then kernels), shares of the planning time."""
    lines = [f"planning {report['planning_time_s']:.3f} s, {report['nodes']} nodes"
             + (f", {report['ms_per_node']:.2f} ms a node" if report["ms_per_node"] else "")
             + f"; in kernels {report['kernel_seconds']:.3f} s, Python {report['python_seconds']:.3f} s"]
    for title, key in (("search steps (inclusive)", "steps"), ("kernels (calls from Python)", "kernels")):
        lines.append(f"\n{title}:\n{'name':52s} {'calls':>7s} {'total s':>9s} {'us/call':>9s} {'share':>6s}")
        for r in report[key]:
            lines.append(f"{r['name']:52s} {r['calls']:7d} {r['seconds']:9.4f} {r['us_per_call']:9.1f} "
                         f"{100 * r['share_of_planning']:5.1f}%")
    return "\n".join(lines)


def write_profile(prof: Profile, planning_time_s: float, nodes: int, out: Path) -> dict:
    """Write the profile as JSON to ``out``; return it."""
    report = prof.to_dict(planning_time_s, nodes)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1))
    return report
