"""Start and stop ROS node processes the way tests and bringup both need (pure: no rclpy).

A node runs in its own process group (``start_new_session``) with :func:`ros_environment`
(the Fast DDS profile, optional private ``ROS_DOMAIN_ID``, no bootstrap guard variable); its
stdout and stderr go to one log file (:attr:`NodeProcess.log_path`). :meth:`NodeProcess.stop`
sends SIGINT to the group, then SIGTERM, then SIGKILL, and returns the exit code; a node that had
to be killed leaves its Fast DDS shared memory behind, which :func:`clean_shared_memory` removes
(only segments and ports whose lock files no live process holds).

Example::

    from ca3p_msgs_py.process import start_node

    with start_node("ca3p-sim-node", name="sim", domain_id=42, ros_args=["-p", "scene_file:=paper_scene0"]) as sim:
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

    ``command``: a console-script name (``"ca3p-sim-node"``) or a full argv list. ``name`` labels the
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


PROC_LOCKS = Path("/proc/locks")


def flock_holders(proc_locks: Path = PROC_LOCKS) -> dict[tuple[int, int, int], set[int]] | None:
    """Every ``flock`` lock on this machine: ``(device major, minor, inode) -> holder pids``.

    Read from ``/proc/locks`` (one line per lock or waiter: ``1: FLOCK ADVISORY WRITE 7042
    00:1c:3172 0 EOF``; waiters, marked ``->``, hold nothing and are left out). Reading it takes no
    lock, so a check never gets in the way of a process that is locking the file at that moment
    (a trial ``flock`` would: Fast DDS gives up on a lock file it cannot lock). A pid is 0 for a holder
    outside this pid namespace. None when ``/proc/locks`` cannot be read.
    """
    try:
        text = proc_locks.read_text()
    except OSError:
        return None
    holders: dict[tuple[int, int, int], set[int]] = {}
    for line in text.splitlines():
        fields = line.split()
        if len(fields) < 6 or fields[1] == "->" or fields[1] != "FLOCK":
            continue
        try:
            major, minor, inode = fields[5].split(":")
            key = (int(major, 16), int(minor, 16), int(inode))
            holders.setdefault(key, set()).add(int(fields[4]))
        except ValueError:
            continue
    return holders


def _file_key(path: Path) -> tuple[int, int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return os.major(st.st_dev), os.minor(st.st_dev), st.st_ino


def _trial_lock_held(path: Path) -> bool:
    """Whether a non-blocking exclusive ``flock`` on ``path`` fails (where ``/proc/locks`` is missing)."""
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


def lock_held(path: Path, holders: dict | None = None) -> bool:
    """True when some live process holds a ``flock`` on ``path`` (how Fast DDS marks a live file).

    Fast DDS keeps an exclusive (``_el``) or shared (``_sl``) ``flock`` on a lock file beside each
    segment and port for as long as the owning process lives; the kernel drops it when the process
    dies, even by SIGKILL. Looked up in ``holders`` (:func:`flock_holders`, read now when None);
    without ``/proc/locks`` a trial ``flock`` decides. False when the file is gone; never created.
    """
    key = _file_key(path)
    if key is None:
        return False
    if holders is None:
        holders = flock_holders()
    if holders is None:
        return _trial_lock_held(path)
    return key in holders


def held_shared_memory(pid: int, shm_dir: Path = SHM_DIR) -> list[Path]:
    """The Fast DDS lock files (``fastrtps_*_el``/``_sl``) in ``shm_dir`` that process ``pid`` holds now."""
    holders = flock_holders() or {}
    out = []
    for entry in sorted(os.listdir(shm_dir)):
        if _SEGMENT_LOCK.match(entry) or _PORT_LOCK.match(entry):
            key = _file_key(shm_dir / entry)
            if key is not None and pid in holders.get(key, ()):
                out.append(shm_dir / entry)
    return out


class RemovedFiles(list):
    """The paths :func:`clean_shared_memory` removed (a list of ``Path``) and their total size."""

    def __init__(self, paths=(), nbytes: int = 0):
        super().__init__(paths)
        self.nbytes = int(nbytes)  # bytes, as ``stat`` gave them just before removal

    def message(self) -> str:
        """``removed N stale Fast DDS shared-memory files (X MB)`` (MB = 1e6 bytes)."""
        return f"removed {len(self)} stale Fast DDS shared-memory files ({self.nbytes / 1e6:.1f} MB)"


def _unlink(path: Path, removed: RemovedFiles) -> None:
    try:
        size = path.stat().st_size
        path.unlink()
    except FileNotFoundError:
        return
    removed.append(path)
    removed.nbytes += size


def clean_shared_memory(only_unlocked: bool = True, min_age_s: float = 2.0, shm_dir: Path = SHM_DIR) -> RemovedFiles:
    """Remove stale Fast DDS shared-memory files; returns the removed paths (:class:`RemovedFiles`).

    A segment ``fastrtps_<16 hex>`` and a port ``fastrtps_port<N>`` (with ``sem.fastrtps_port<N>_mutex``)
    are stale when no process holds any of their ``_el``/``_sl`` lock files (:func:`lock_held`, the rule
    ``fastdds shm clean`` applies to each lock file) and every lock file is older than ``min_age_s`` (a
    participant creates its lock file, then locks it: a younger one may belong to a process that is just
    starting). Files of a live process are never touched. ``only_unlocked=False`` removes every
    ``fastrtps_*`` file whatever its
    lock: only for a machine where no DDS process runs.
    """
    removed = RemovedFiles()
    try:
        entries = sorted(os.listdir(shm_dir))
    except FileNotFoundError:
        return removed
    holders = flock_holders() if only_unlocked else None
    locks: dict[str, list[Path]] = {}  # segment or port file name -> its lock files
    for entry in entries:
        if _SEGMENT_LOCK.match(entry) or _PORT_LOCK.match(entry):
            locks.setdefault(entry[:-3], []).append(shm_dir / entry)
    now = time.time()
    for base, lock_files in locks.items():
        if only_unlocked:
            try:
                if any(now - lock.stat().st_mtime < min_age_s for lock in lock_files):
                    continue
            except FileNotFoundError:  # its owner is closing it right now
                continue
            if any(lock_held(lock, holders) for lock in lock_files):
                continue
        _unlink(shm_dir / base, removed)
        for lock in lock_files:
            _unlink(lock, removed)
        if base.startswith("fastrtps_port"):
            _unlink(shm_dir / f"sem.{base}_mutex", removed)
    if not only_unlocked:
        for entry in entries:
            if entry.startswith(("fastrtps_", "sem.fastrtps_")):
                _unlink(shm_dir / entry, removed)
    return removed
