"""A group of node processes that all end together, and waits on them (pure: no rclpy at import).

Used by the tools that start nodes of their own (``ca3p-plan-latency``, ``ca3p-replay-bench``) and by the
tests (through :mod:`ca3p_msgs_py.testing`).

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

import time
from pathlib import Path

from .process import NodeProcess, clean_shared_memory, start_node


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
