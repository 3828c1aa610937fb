"""Test support: a group of node processes that all end together; a synthetic plan; CDR round trips.

Pure (no rclpy at import; :func:`cdr_round_trip` imports ``rclpy.serialization`` when called).

Example (a pytest fixture; the lead's ``tests/conftest.py`` provides it as ``processes``)::

    @pytest.fixture
    def processes(tmp_path):
        with ProcessGroup(log_dir=tmp_path) as group:
            yield group

    def test_sim_starts(processes):
        sim = processes.start("ca3p-sim-node", name="sim")
        ...

On exit every process is stopped (SIGINT, SIGTERM, SIGKILL), stale Fast DDS shared memory is
cleaned, and :meth:`ProcessGroup.logs` gives each process's log for a failure message.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from .plan import Plan, PlanStep
from .process import NodeProcess, clean_shared_memory, start_node
from .scene import Scene


class ProcessGroup:
    """Starts node processes with :func:`start_node` and stops all of them on :meth:`stop_all`.

    ``log_dir``, ``env`` and ``domain_id`` are defaults for every :meth:`start`.
    """

    def __init__(self, log_dir: str | Path | None = None, env: dict | None = None, domain_id: int | None = None):
        self.log_dir, self.env, self.domain_id = log_dir, env, domain_id
        self.processes: list[NodeProcess] = []

    def start(self, command: str | list[str], *, name: str, **kwargs) -> NodeProcess:
        """Start one node (arguments as :func:`start_node`, defaults from the group)."""
        kwargs.setdefault("log_dir", self.log_dir)
        kwargs.setdefault("env", self.env)
        kwargs.setdefault("domain_id", self.domain_id)
        proc = start_node(command, name=name, **kwargs)
        self.processes.append(proc)
        return proc

    def wait_for_log(self, proc: NodeProcess, text: str, timeout: float = 20.0) -> bool:
        """Wait until ``text`` appears in the process's log (:meth:`NodeProcess.wait_for_output`)."""
        return proc.wait_for_output(text, timeout)

    def logs(self) -> str:
        """Every process's log, each under a header line: for assertion messages."""
        return "\n".join(f"----- {p.name} ({p.argv[0]}) exit {p.returncode} -----\n{p.log_text()}"
                         for p in self.processes)

    def stop_all(self, timeout: float = 10.0) -> dict[str, int]:
        """Stop every process (latest first); returns ``{name: exit code}``."""
        codes = {}
        for proc in reversed(self.processes):
            codes[proc.name] = proc.stop(timeout)
        if any(p.killed for p in self.processes):
            clean_shared_memory()
        return codes

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()


def spin_until(executor, predicate, timeout: float) -> bool:
    """Spin ``executor`` in 20 ms slices until ``predicate()`` holds or ``timeout`` (wall s) passes."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
        if predicate():
            return True
    return predicate()


def wait_until(cond, timeout: float, what: str, logs=None) -> None:
    """Poll ``cond()`` every 20 ms (another thread spins the node) until it holds; past ``timeout`` (wall s)
    raise ``AssertionError`` naming ``what``, with the tail of ``logs()`` when given."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out ({timeout} s) waiting for {what}" + (f"\n{logs()[-6000:]}" if logs else ""))


def cdr_round_trip(msg):
    """The message after real CDR serialization and back (what crosses DDS)."""
    from rclpy.serialization import deserialize_message, serialize_message

    data = serialize_message(msg)
    if not isinstance(data, bytes) or not data:
        raise AssertionError(f"serialize_message gave {type(data).__name__} of length {len(data)}")
    return deserialize_message(data, type(msg))


def synthetic_plan(scene: Scene, n: int = 12, plan_id: int = 1_765_000_123_456_789_012) -> Plan:
    """A plan-shaped value for codec and plumbing tests (not physics): the target moves along +y
    turning slowly and switches from face 0 to face 3 halfway; every movable obstacle drifts; every
    control field holds a distinct value."""
    x0, y0, th0 = scene.target.pose
    steps = []
    for k in range(n):
        face = 0 if k < n // 2 else 3
        pose = (x0 + 0.001 * k, y0 + 0.01 * k, th0 + 0.02 * k)
        obstacles = {b.name: (b.pose[0] + 0.002 * k, b.pose[1] - 0.001 * k, b.pose[2] + 0.01 * k)
                     for b in scene.movable_obstacles}
        steps.append(PlanStep(t=0.05 * k, pose=pose, face=face, contact_offset=0.003 * math.sin(k),
                              rod=(pose[0] - 0.04, pose[1] - 0.0675), f_n=0.02 + 0.001 * k, f_t=-0.004 + 0.0005 * k,
                              slide_rate=0.0001 * k, obstacles=obstacles, face_switch=k == n // 2))
    return Plan(scene=scene.name, planner="ca3p", steps=steps, step_time=0.05, plan_id=plan_id)
