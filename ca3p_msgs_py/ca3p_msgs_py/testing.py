"""Test support (pure: no rclpy): a group of node processes that all end together.

Example (a pytest fixture; the lead's ``tests/conftest.py`` provides it as ``processes``)::

    @pytest.fixture
    def processes(tmp_path):
        with ProcessGroup(log_dir=tmp_path) as group:
            yield group

    def test_sim_starts(processes):
        sim = processes.start("ca3p-sim", name="sim")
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
        """Wait until ``text`` appears in the process's log; False on timeout or when it exits."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in proc.log_text():
                return True
            if proc.poll() is not None:
                return text in proc.log_text()
            time.sleep(0.05)
        return False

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

    def __enter__(self) -> "ProcessGroup":
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()
