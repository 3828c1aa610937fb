"""The process helper: environment, log file, stop escalation, process groups, shared-memory clean-up."""

from __future__ import annotations

import fcntl
import json
import os
import re
import signal
import sys
import threading
import time
from pathlib import Path

import pytest
from ca3p_msgs_py.environment import BOOTSTRAP_GUARD, fastdds_profile_path, ros_environment
from ca3p_msgs_py.process import (
    StopEvent,
    clean_shared_memory,
    flock_holders,
    held_shared_memory,
    lock_held,
    resolve_executable,
    start_node,
)
from ca3p_msgs_py.testing import ProcessGroup

HERE = Path(__file__).resolve().parent
PY = sys.executable


def test_profile_is_shipped_with_a_16_mb_segment():
    text = fastdds_profile_path().read_text()
    assert re.search(r"<type>SHM</type>\s*<segment_size>16777216</segment_size>", text)
    assert 'is_default_profile="true"' in text


def test_ros_environment():
    base = {BOOTSTRAP_GUARD: "1", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "5", "HOME": "/x"}
    env = ros_environment(base, domain_id=17)
    assert BOOTSTRAP_GUARD not in env and BOOTSTRAP_GUARD in base  # the base is not changed
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(fastdds_profile_path())
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert env["ROS_DOMAIN_ID"] == "17" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["HOME"] == "/x"
    assert ros_environment(base)["ROS_DOMAIN_ID"] == "5"
    for bad in (102, -1, "3", True):
        with pytest.raises(ValueError, match="domain_id"):
            ros_environment(base, domain_id=bad)


def test_child_gets_the_ros_environment_and_its_log(tmp_path):
    code = "import json, os; print(json.dumps(dict(os.environ))); print('to stderr', file=__import__('sys').stderr)"
    env = dict(os.environ, **{BOOTSTRAP_GUARD: "1"})
    # -S: no .pth, so no bootstrap re-exec that would set the guard in the child itself
    with start_node([PY, "-S", "-c", code], name="env/dump", env=env, domain_id=33, log_dir=tmp_path) as p:
        assert p.wait(20) == 0
    assert p.log_path == tmp_path / "env_dump.log"
    lines = p.log_path.read_text().splitlines()
    child = json.loads(lines[0])
    assert BOOTSTRAP_GUARD not in child and child["ROS_DOMAIN_ID"] == "33"
    assert child["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(fastdds_profile_path())
    assert "to stderr" in lines[1:]
    again = start_node([PY, "-S", "-c", "pass"], name="env/dump", log_dir=tmp_path)
    assert again.wait(20) == 0
    assert again.stop() == 0 and again.log_path.name == "env_dump.2.log"


def test_console_script_is_found_next_to_the_interpreter(tmp_path):
    assert resolve_executable("ca3p-scene") == str(Path(PY).parent / "ca3p-scene")
    with start_node("ca3p-scene", name="scene_cli", log_dir=tmp_path) as p:  # no sub-command: argparse exits 2
        assert p.wait(30) == 2
    with pytest.raises(FileNotFoundError, match="no-such-node"):
        start_node("no-such-node", name="x", log_dir=tmp_path)


STUBBORN = """
import signal, sys, time
mode = sys.argv[1]
if mode == "handles_int":
    signal.signal(signal.SIGINT, lambda *a: sys.exit(3))
if mode in ("ignores_int", "ignores_all"):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
if mode == "ignores_all":
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
print("ready", flush=True)
time.sleep(60)
"""


@pytest.mark.parametrize("mode,code,killed", [("handles_int", 3, False), ("ignores_int", -signal.SIGTERM, False),
                                              ("ignores_all", -signal.SIGKILL, True)])
def test_stop_escalates_sigint_sigterm_sigkill(tmp_path, mode, code, killed):
    with ProcessGroup(log_dir=tmp_path) as group:
        p = group.start([PY, "-c", STUBBORN, mode], name=mode)
        assert p.wait_for_output("ready"), group.logs()
        assert p.poll() is None
        assert p.stop(timeout=0.5, term_timeout=0.5) == code
        assert p.killed is killed and p.returncode == code
        assert p.stop() == code  # stopping again is harmless


def test_stop_ends_the_whole_process_group(tmp_path):
    code = ("import subprocess, sys, time; c = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']);"
            "print(c.pid, flush=True); time.sleep(60)")
    with ProcessGroup(log_dir=tmp_path) as group:
        p = group.start([PY, "-c", code], name="parent")
        deadline = time.monotonic() + 20
        while not p.log_text().strip() and time.monotonic() < deadline:
            time.sleep(0.05)
        grandchild = int(p.log_text().split()[0])
        assert os.getpgid(grandchild) == p.pid != os.getpgid(0)  # its own group, shared with its children
        p.stop(timeout=5)
    for _ in range(100):
        try:
            os.kill(grandchild, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"grandchild {grandchild} outlived its group")


def _touch(path: Path, age_s: float = 60.0, size: int = 0) -> None:
    path.write_bytes(b"x" * size)
    t = time.time() - age_s
    os.utime(path, (t, t))


def test_clean_shared_memory_removes_only_unlocked_files(tmp_path):
    stale, live, young = "fastrtps_0123456789abcdef", "fastrtps_fedcba9876543210", "fastrtps_00000000000000aa"
    for seg in (stale, live, young):
        _touch(tmp_path / seg, size=300_000)
        _touch(tmp_path / f"{seg}_el", age_s=0.0 if seg == young else 60.0)
    for port in ("fastrtps_port7411", "fastrtps_port7413"):
        for suffix in ("", "_el"):
            _touch(tmp_path / f"{port}{suffix}")
        _touch(tmp_path / f"sem.{port}_mutex")
    _touch(tmp_path / "unrelated_file")
    holder = ProcessGroup(log_dir=tmp_path / "logs")
    try:
        code = ("import fcntl, sys, time; fs = [open(p, 'ab') for p in sys.argv[1:]];"
                "[fcntl.flock(f, fcntl.LOCK_SH) for f in fs]; print('locked', flush=True); time.sleep(60)")
        p = holder.start([PY, "-c", code, str(tmp_path / f"{live}_el"), str(tmp_path / "fastrtps_port7413_el")],
                         name="holder")
        assert holder.wait_for_log(p, "locked"), holder.logs()
        result = clean_shared_memory(shm_dir=tmp_path)
        removed = {x.name for x in result}
        assert removed == {stale, f"{stale}_el", "fastrtps_port7411", "fastrtps_port7411_el",
                           "sem.fastrtps_port7411_mutex"}
        assert result.nbytes == 300_000
        assert result.message() == "removed 5 stale Fast DDS shared-memory files (0.3 MB)"
        left = set(os.listdir(tmp_path))
        assert {live, f"{live}_el", young, f"{young}_el", "fastrtps_port7413", "unrelated_file"} <= left
        with open(tmp_path / f"{live}_el", "ab") as f, pytest.raises(OSError):
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)  # still held by the live process
    finally:
        holder.stop_all()
    assert {x.name for x in clean_shared_memory(shm_dir=tmp_path, min_age_s=0.0)} >= {live, young}


def test_lock_holders_are_read_from_proc_locks_without_locking(tmp_path):
    """The liveness check of a Fast DDS lock file reads /proc/locks: it names the holder and takes no lock itself
    (a trial flock, as ``fastdds shm clean`` does, makes a participant that locks the file at that moment fail)."""
    lock = tmp_path / "fastrtps_0123456789abcdef_el"
    lock.write_bytes(b"")
    code = ("import fcntl, sys, time; f = open(sys.argv[1], 'ab'); fcntl.flock(f, fcntl.LOCK_EX);"
            "print('locked', flush=True); time.sleep(60)")
    with ProcessGroup(log_dir=tmp_path / "logs") as group:
        p = group.start([PY, "-c", code, str(lock)], name="holder")
        assert group.wait_for_log(p, "locked"), group.logs()
        st = lock.stat()
        holders = flock_holders()
        assert holders is not None and p.pid in holders[(os.major(st.st_dev), os.minor(st.st_dev), st.st_ino)]
        assert lock_held(lock) and held_shared_memory(p.pid, shm_dir=tmp_path) == [lock]
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10)
    assert not lock_held(lock) and held_shared_memory(p.pid, shm_dir=tmp_path) == []


def _segments_of(pid: int) -> set[str]:
    """The Fast DDS segments (``fastrtps_<16 hex>``) whose lock files process ``pid`` holds: its own, whatever
    other processes on the machine create meanwhile."""
    names = {re.sub(r"_[es]l$", "", p.name) for p in held_shared_memory(pid)}
    return {n for n in names if re.fullmatch(r"fastrtps_[0-9a-z]{16}", n)}


def _segments() -> set[str]:
    return {n for n in os.listdir("/dev/shm") if re.fullmatch(r"fastrtps_[0-9a-z]{16}", n)}


@pytest.mark.ros
def test_killed_node_leaves_shared_memory_that_is_cleaned_and_a_live_one_keeps_its_own(tmp_path):
    script = [PY, str(HERE / "_scene_pub.py"), "paper_scene0"]
    with ProcessGroup(log_dir=tmp_path) as group:
        doomed = group.start(script, name="doomed")
        assert group.wait_for_log(doomed, "publishing"), group.logs()
        survivor = group.start(script, name="survivor")
        assert group.wait_for_log(survivor, "publishing"), group.logs()
        time.sleep(0.5)
        doomed_segments, survivor_segments = _segments_of(doomed.pid), _segments_of(survivor.pid)
        assert doomed_segments and survivor_segments, f"no Fast DDS segments held\n{group.logs()}"
        os.killpg(doomed.pid, signal.SIGKILL)
        doomed.wait(10)
        assert doomed_segments <= _segments()  # SIGKILL leaves them behind
        time.sleep(2.5)  # older than clean_shared_memory's min_age_s (so others' just-created files stay alone)
        clean_shared_memory()
        assert not (doomed_segments & _segments())
        assert survivor_segments <= _segments() and survivor.poll() is None
        assert survivor.stop() == 0, group.logs()


def test_a_stop_event_can_be_set_by_a_handler_that_interrupts_set_or_wait():
    """A signal handler runs in the main thread between two bytecodes, possibly while that thread holds the event's
    lock (inside ``set`` or ``wait``). There ``threading.Event.set`` blocks forever; ``StopEvent.set`` does not."""
    def handler_inside_set(event):
        with event._cond:  # the main thread inside set() or wait(), holding the lock
            event.set()  # the handler of a signal that arrived just then

    for event, hangs in ((threading.Event(), True), (StopEvent(), False)):
        thread = threading.Thread(target=handler_inside_set, args=(event,), daemon=True)
        thread.start()
        thread.join(1.0)
        assert thread.is_alive() is hangs, type(event).__name__
    event = StopEvent()
    threading.Timer(0.1, event.set).start()
    assert event.wait(5.0) and event.is_set()  # and it still wakes a waiting thread
