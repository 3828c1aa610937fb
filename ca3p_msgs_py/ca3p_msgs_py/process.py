"""Start and stop ROS node processes the way tests and bringup both need (pure: no rclpy).

A node runs in its own process group (``start_new_session``) with :func:`ros_environment`
(the Fast DDS profile, optional private ``ROS_DOMAIN_ID``, no bootstrap guard variable); its
stdout and stderr go to one log file (:attr:`NodeProcess.log_path`). :meth:`NodeProcess.stop`
sends SIGINT to the group, then SIGTERM, then SIGKILL, and returns the exit code; a node that had
to be killed leaves its Fast DDS shared memory behind, which :func:`clean_shared_memory` removes
(only segments and ports whose lock files no live process holds).

Example::

    from ca3p_msgs_py.process import start_node

    with start_node("ca3p-sim", name="sim", domain_id=42, ros_args=["-p", "scene:=paper_scene0"]) as sim:
        ...                       # talk to it over DDS
        assert sim.poll() is None  # still running
    print(sim.returncode, sim.log_path.read_text())

A console-script name is looked up next to the running interpreter first (the venv's ``bin``),
then on ``PATH``; a list is run as given (``[sys.executable, "-m", "pkg.node"]``).
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from .environment import ros_environment

SHM_DIR = Path("/dev/shm")
_SEGMENT_LOCK = re.compile(r"^fastrtps_[0-9a-z]{16}_(el|sl)$")
_PORT_LOCK = re.compile(r"^fastrtps_port\d{1,5}_(el|sl)$")


class StopEvent(threading.Event):
    """A ``threading.Event`` that a signal handler may set (``signal.signal(SIGTERM, lambda *_: stop.set())``).

    ``Event.set`` and ``Event.wait`` hold a plain lock, and a Python signal handler runs in the main thread
    between two bytecodes. A handler that sets the event while the main thread holds that lock (inside ``wait``,
    or inside a first handler's ``set`` when a second signal arrives) blocks on it forever. Seen on 14 Dec 2026: a
    ``ca3p-record`` killed by SIGTERM from its dying parent plus its process group's signals hung with six nested
    handlers in ``Event.set``, ignoring every later SIGTERM. Here the lock is reentrant.
    """

    def __init__(self):
        super().__init__()
        self._cond = threading.Condition(threading.RLock())


def resolve_executable(command: str) -> str:
    """Full path of a console script: next to ``sys.executable`` first, then on ``PATH``."""
    local = Path(sys.executable).parent / command
    if local.is_file() and os.access(local, os.X_OK):
        return str(local)
    found = shutil.which(command)
    if found is None:
        raise FileNotFoundError(f"no executable {command!r} next to {sys.executable} or on PATH")
    return found


class NodeProcess:
    """One node process in its own process group. Use :func:`start_node` to make one."""

    def __init__(self, argv: list[str], *, name: str, env: dict, log_path: Path):
        self.argv, self.name, self.log_path = list(argv), name, Path(log_path)
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in stop()
        self.popen = subprocess.Popen(self.argv, env=env, stdin=subprocess.DEVNULL, stdout=self._log,
                                      stderr=subprocess.STDOUT, start_new_session=True)
        self.pid = self.popen.pid
        self.killed = False  # True when stop() had to use SIGKILL (on the node or on what it left)
        self._stopped = False

    @property
    def returncode(self) -> int | None:
        return self.popen.returncode

    def poll(self) -> int | None:
        """Exit code, or None while the process runs."""
        return self.popen.poll()

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the process to end by itself; raises ``subprocess.TimeoutExpired``."""
        return self.popen.wait(timeout)

    def log_text(self) -> str:
        """What the process has written so far (stdout and stderr)."""
        return self.log_path.read_text(errors="replace")

    def wait_for_output(self, text: str, timeout: float = 20.0) -> bool:
        """Wait until ``text`` appears in the log; False on timeout or when the process ends without it."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.log_text():
                return True
            if self.popen.poll() is not None:
                return text in self.log_text()
            time.sleep(0.05)
        return False

    def _signal_group(self, sig: int) -> bool:
        """Signal the process group; False when no member is left."""
        try:
            os.killpg(self.pid, sig)
            return True
        except (ProcessLookupError, PermissionError):
            return False

    def stop(self, timeout: float = 10.0, term_timeout: float = 5.0) -> int:
        """End the process group: SIGINT, after ``timeout`` s SIGTERM, after ``term_timeout`` s SIGKILL.

        Returns the exit code (negative: the signal that ended it, as in ``subprocess``). The
        group's other members (children of the node) get the same signals. When SIGKILL was
        needed the stale Fast DDS shared memory is cleaned.
        """
        if self._stopped:  # once only: the group id could be reused by now
            return self.popen.returncode
        if self.popen.poll() is None:
            for sig, wait_s in ((signal.SIGINT, timeout), (signal.SIGTERM, term_timeout), (signal.SIGKILL, None)):
                self._signal_group(sig)
                self.killed = sig == signal.SIGKILL
                try:
                    self.popen.wait(wait_s)
                    break
                except subprocess.TimeoutExpired:
                    continue
        self.killed = self.killed or self.popen.returncode == -signal.SIGKILL
        if self._signal_group(signal.SIGKILL):  # leftovers of the group (grandchildren)
            self.killed = True
        self._stopped = True
        if not self._log.closed:
            self._log.close()
        if self.killed:
            clean_shared_memory()
        return self.popen.returncode

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def __repr__(self) -> str:
        state = "running" if self.popen.poll() is None else f"exit {self.popen.returncode}"
        return f"NodeProcess({self.name!r}, pid {self.pid}, {state}, log {self.log_path})"


def start_node(command: str | list[str], *, name: str, env: dict | None = None, domain_id: int | None = None,
               log_dir: str | Path | None = None, ros_args: list[str] | None = None) -> NodeProcess:
    """Start a node process.

    ``command``: a console-script name (``"ca3p-sim"``) or a full argv list. ``name`` labels the
    process and its log file ``<log_dir>/<name>.log`` (default log dir: ``$ROS_LOG_DIR``, else a new
    temp folder); it is not a node-name remap (pass ``ros_args=["-r", "__node:=x"]`` for that).
    ``env`` is the base environment (default ``os.environ``), made ready by :func:`ros_environment`
    with ``domain_id``. ``ros_args`` are appended after ``--ros-args``.
    """
    argv = [resolve_executable(command)] if isinstance(command, str) else list(command)
    if not argv:
        raise ValueError("command is empty")
    if ros_args:
        argv += ["--ros-args", *ros_args]
    child_env = ros_environment(env, domain_id)
    if log_dir is None:
        log_dir = child_env.get("ROS_LOG_DIR") or tempfile.mkdtemp(prefix="ca3p_logs_")
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    child_env.setdefault("ROS_LOG_DIR", str(log_dir))
    child_env.setdefault("PYTHONUNBUFFERED", "1")
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "node"
    log_path = log_dir / f"{safe}.log"
    n = 1
    while log_path.exists():
        n += 1
        log_path = log_dir / f"{safe}.{n}.log"
    return NodeProcess(argv, name=name, env=child_env, log_path=log_path)


def lock_held(path: Path) -> bool:
    """True when some process holds a ``flock`` on ``path`` (how Fast DDS marks a live file).

    False when the file is free or gone; the file is never created.
    """
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:
        return False
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)


def clean_shared_memory(only_unlocked: bool = True, min_age_s: float = 2.0, shm_dir: Path = SHM_DIR) -> list[Path]:
    """Remove stale Fast DDS shared-memory files; returns the removed paths.

    A segment ``fastrtps_<16 hex>`` and a port ``fastrtps_port<N>`` (with ``sem.fastrtps_port<N>_mutex``)
    are stale when no process holds their ``_el``/``_sl`` lock file (``flock``, as ``fastdds shm
    clean`` checks) and the lock file is older than ``min_age_s`` (so a participant that is just
    being created is left alone). ``only_unlocked=False`` removes every ``fastrtps_*`` file whatever
    its lock: only for a machine where no DDS process runs.
    """
    try:
        entries = sorted(os.listdir(shm_dir))
    except FileNotFoundError:
        return []
    removed: list[Path] = []
    now = time.time()
    for entry in entries:
        is_segment, is_port = bool(_SEGMENT_LOCK.match(entry)), bool(_PORT_LOCK.match(entry))
        if not (is_segment or is_port):
            continue
        lock = shm_dir / entry
        if only_unlocked:
            try:
                if now - lock.stat().st_mtime < min_age_s:
                    continue
            except FileNotFoundError:
                continue
            if lock_held(lock):
                continue
        base = entry[:-3]
        victims = [shm_dir / base, lock]
        if is_port:
            victims.append(shm_dir / f"sem.{base}_mutex")
        for v in victims:
            try:
                v.unlink()
                removed.append(v)
            except FileNotFoundError:
                pass
    if not only_unlocked:
        for entry in entries:
            if entry.startswith(("fastrtps_", "sem.fastrtps_")):
                p = shm_dir / entry
                try:
                    p.unlink()
                    removed.append(p)
                except FileNotFoundError:
                    pass
    return removed
