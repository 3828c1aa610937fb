"""A full disk (a real ENOSPC, on a small tmpfs): the recorder keeps what it wrote, the bringup says why.

The recorder closes its file at the last complete chunk and exits with its documented code; the
bringup ends the run with exit code 3, reason ``disk full``, and writes ``summary.json`` where it can
(on stderr where it cannot), with no traceback anywhere.
"""

import errno
import json
import os
import subprocess
from pathlib import Path

import pytest
from ca3p_bringup.bag_reader import Recording
from ca3p_bringup.recorder import Recorder
from ca3p_msgs_py.process import resolve_executable
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import String

BASE = ["--nodes", "sim,planner", "--camera-rate", "0", "--time-limit", "600", "--ready-timeout", "90",
        "--param", "sim:renderer:=tiny"]


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs: writes beyond it fail with ENOSPC, as on a full disk."""
    mnt = tmp_path / "small_disk"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True,
                          text=True)
    if done.returncode != 0:  # needs root (CAP_SYS_ADMIN); nothing else gives a real ENOSPC on a folder
        pytest.skip(f"cannot mount a tmpfs for a full disk: {done.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(disk: Path, leave: int) -> None:
    """Fill ``disk`` with a file so that about ``leave`` bytes stay free."""
    st = os.statvfs(disk)
    size = max(0, st.f_bavail * st.f_frsize - leave)
    with open(disk / "filler", "wb") as f:
        f.write(b"\0" * size)
    if leave == 0:  # the last pages too
        with open(disk / "filler2", "wb", buffering=0) as f, pytest.raises(OSError):
            while True:
                f.write(b"\0" * 4096)


def test_recorder_on_a_full_disk_keeps_every_complete_chunk(small_disk):
    from ca3p_bringup.recorder import WriteFailed

    _fill(small_disk, 200_000)
    path = small_disk / "run.mcap"
    rec = Recorder(path, chunk_size=16_000, flush_period_s=3600.0)
    channel = rec.add_channel("/chatter", "std_msgs/msg/String")
    written = 0
    with pytest.raises(WriteFailed) as failed:
        for i in range(100_000):
            rec.write(channel, serialize_message(String(data=f"{i:06d} " + os.urandom(400).hex())), 1000 + i)
            written += 1
    err = failed.value
    assert err.disk_full and err.errno == errno.ENOSPC
    assert "disk full" in str(err) and str(path) in str(err), str(err)
    assert rec.closed
    with pytest.raises(WriteFailed):  # a later write says why, again
        rec.write(channel, serialize_message(String(data="late")), 10**9)
    rec.close()  # nothing left to do: no second error
    recording = Recording(path)
    assert not recording.complete  # no room for the summary
    got = [deserialize_message(bytes(m.data), String).data[:6] for _, _, m in recording.iter_messages()]
    assert 0 < len(got) == err.kept_messages <= written
    assert got == [f"{i:06d}" for i in range(len(got))]  # the first messages, none damaged
    assert recording.recovery_error is None and not recording.damage  # the file ends at a whole record
    assert f"{err.kept_messages} messages" in str(err)


def test_summary_on_a_full_disk_goes_to_stderr(small_disk, capsys):
    from ca3p_bringup.results import save_summary

    out = small_disk / "run"
    out.mkdir()
    _fill(small_disk, 0)
    summary = {"scene": "paper_scene0", "reason": "disk full", "exit_code": 3, "wall_time_s": float("nan")}
    assert save_summary(out, summary) is None
    assert not (out / "summary.json").exists() and not list(out.iterdir())  # no empty or partial file left
    err = capsys.readouterr().err
    assert "summary.json could not be written" in err and "No space left on device" in err, err
    assert json.loads(err[err.index("{"):]) == summary | {"wall_time_s": None}


def test_summary_is_written_whole_where_it_fits(tmp_path):
    from ca3p_bringup.results import save_summary

    summary = {"scene": "s", "reason": "goal_reached", "exit_code": 0}
    path = save_summary(tmp_path, summary)
    assert path == tmp_path / "summary.json" and json.loads(path.read_text()) == summary
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def _run_bringup(processes, out: Path, *extra: str):
    argv = [resolve_executable("ca3p-bringup"), *BASE, "--out", str(out), *extra]
    bringup = processes.start(argv, name="bringup")
    code = bringup.wait(240.0)
    return code, bringup.log_text()


@pytest.mark.ros
@pytest.mark.slow
def test_bringup_with_the_recording_on_a_full_disk_exits_3_disk_full(processes, tmp_path, small_disk):
    _fill(small_disk, 128 * 1024)
    out = tmp_path / "run"
    recording = small_disk / "run.mcap"
    code, text = _run_bringup(processes, out, "--record", str(recording))
    assert code == 3, text
    assert "Traceback" not in text, text
    s = json.loads((out / "summary.json").read_text())
    assert s["exit_code"] == 3 and s["reason"] == "disk full", s
    assert s["processes"]["recorder"]["exit_code"] == 4  # ca3p-record's documented disk-full code
    log = Path(s["processes"]["recorder"]["log"]).read_text()
    assert "disk full" in log and "Traceback" not in log, log
    rec = Recording(recording)  # what the recorder wrote before the disk filled reads back
    assert sum(1 for _ in rec.iter_messages()) > 0 and not rec.damage


@pytest.mark.ros
@pytest.mark.slow
def test_bringup_with_its_output_on_a_full_disk_exits_3_and_leaves_a_summary(processes, tmp_path, small_disk):
    _fill(small_disk, 160 * 1024)
    out = small_disk / "run"
    code, text = _run_bringup(processes, out, "--record", "run.mcap")
    assert code == 3, text
    assert "Traceback" not in text, text
    summary_file = out / "summary.json"
    if summary_file.exists():  # the recorder's cut-off tail freed room for it
        s = json.loads(summary_file.read_text())
    else:  # no room: on stderr, whole
        assert "summary.json could not be written" in text, text
        s, _ = json.JSONDecoder().raw_decode(text, text.index("{", text.index("summary.json could not be written")))
    assert s["exit_code"] == 3 and s["reason"] == "disk full", s
