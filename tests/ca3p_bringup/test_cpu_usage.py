"""CPU seconds per process tree from /proc (:mod:`ca3p_bringup.cpu_usage`) and ``ca3p-cpu-table``: real processes
that burn a known amount of CPU time (not wall time, so load cannot change what they burn)."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from ca3p_bringup import cpu_table
from ca3p_bringup.cpu_usage import SELF, CpuMeter, cpu_line, cpu_report, trees

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="needs Linux /proc")

BURN = "import time\ndef burn(s):\n    t = time.process_time()\n    while time.process_time() - t < s:\n        pass\n"
#: a parent that burns 0.3 CPU s while its child burns 0.3 CPU s; each lingers after, so a reading sees its end
TREE = BURN + textwrap.dedent("""
    import subprocess, sys
    child = subprocess.Popen([sys.executable, "-c", {child!r}])
    burn(0.3)
    child.wait()
    time.sleep(1.0)
""").format(child=BURN + "burn(0.3)\ntime.sleep(2.0)\n")


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def test_a_tree_is_counted_once_with_a_child_that_ended_before_it():
    before = _children_cpu_s()
    proc = subprocess.Popen([sys.executable, "-c", TREE])
    meter = CpuMeter(trees({"x": proc.pid}))
    meter.begin()
    while proc.poll() is None:
        meter.sample()
        time.sleep(0.05)
    table = meter.table()
    whole = _children_cpu_s() - before  # the kernel's own total for the tree, both processes reaped
    assert set(table) == {"x", SELF}
    assert 0.55 <= table["x"] <= whole + 0.03, (table, whole)  # both burns, and no time counted twice


def test_a_meter_that_never_began_counts_nothing_and_a_gone_root_is_skipped():
    meter = CpuMeter(trees({"gone": 2 ** 22 + 12345}))  # above the default pid_max: no such process
    meter.sample()
    assert meter.table() == {}
    meter.begin()
    assert set(meter.table()) == {SELF}


def test_report_rates_and_line():
    report = cpu_report({"sim": 30.0, "recorder": 10.0, "bringup": 2.0}, sim_s=20.0, wall_s=40.0)
    assert report["total_s"] == 42.0 and report["cpu_per_sim_s"] == 2.1 and report["sim_per_wall"] == 0.5
    assert cpu_line(report) == "CPU 42.0 s (2.10 per sim s, sim/wall 0.50): sim 30.0, recorder 10.0, bringup 2.0"
    assert cpu_report({}, None, None)["cpu_per_sim_s"] is None and cpu_line(None) == ""


@pytest.mark.parametrize("words,name", [
    (["/v/bin/python", "/v/bin/ca3p-sim-node", "--ros-args", "-p", "x:=ca3p-planner-node"], "sim"),
    (["/usr/bin/python3", "-m", "ca3p_planner.node", "--ros-args"], "planner"),
    (["/v/bin/python", "/v/bin/ca3p-record", "--out", "runs/a/run.mcap"], "recorder"),
    (["/v/bin/python", "/v/bin/ca3p-bringup", "--scene", "ur5_tabletop"], "bringup"),
    (["/usr/bin/python3", "-c", "from multiprocessing.spawn import spawn_main"], None),
])
def test_processes_are_named_by_their_executable_before_ros_args(words, name):
    assert cpu_table.name_of_cmdline(words) == name


def test_cpu_table_measures_a_command_from_goal_sent_to_its_last_node(tmp_path, capsys):
    node = tmp_path / "ca3p-sim-node"  # named as the sim's console script: its CPU is "sim"
    node.write_text(f"#!{sys.executable}\n" + BURN + "burn(0.3)\ntime.sleep(1.0)\n")
    node.chmod(0o755)
    bringup = BURN + textwrap.dedent(f"""
        import subprocess
        print("[bringup] goal sent: (0.1, 0.2, 0.3)", flush=True)
        node = subprocess.Popen([{str(node)!r}])
        print("sim t=   4.00 s  phase=push", flush=True)
        node.wait()
        print("sim t=   5.00 s  phase=done", flush=True)
        burn(0.3)  # after the last node: not in the span
    """)
    out = tmp_path / "cpu.json"
    assert cpu_table.main(["--period", "0.05", "--json", str(out), "--", sys.executable, "-c", bringup]) == 0
    report = json.loads(out.read_text())
    assert report["sim_s"] == 5.0
    assert 0.25 <= report["per_process_s"]["sim"] <= 0.5, report
    assert report["per_process_s"].get("other", 0.0) < 0.25, report  # the burn after the last node is left out
    assert "goal sent" in capsys.readouterr().out  # the command's output is passed through


def test_cpu_table_without_a_goal_line_exits_2(capsys):
    assert cpu_table.main(["--period", "0.05", "--", sys.executable, "-c", "print('hello')"]) == 2
    assert "no 'goal sent' line" in capsys.readouterr().err
