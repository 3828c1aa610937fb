"""``ca3p-plan-latency`` through a real planner node: every request answered with a plan, the figures written."""

import json
import subprocess
import sys

import pytest

pytest.importorskip("rclpy")

pytestmark = pytest.mark.ros


def test_plan_latency_times_every_request_and_writes_the_figures(tmp_path):
    out = tmp_path / "latency.json"
    run = subprocess.run([sys.executable, "-m", "ca3p_bringup.plan_latency", "--scene", "paper_scene4",
                          "--requests", "2", "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    doc = json.loads(out.read_text())
    assert doc["requests"] == 2 and doc["answered_with_plan"] == 2, doc
    assert [r["seed"] for r in doc["rows"]] == [1, 2]
    assert all(r["seconds"] > 0 and r["poses"] > 1 for r in doc["rows"]), doc
    assert "median" in run.stdout and "planner node ready" in run.stderr
