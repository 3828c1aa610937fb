"""``ca3p-mpc-bench --quick`` runs end to end (console script, real OSQP) and its tracking results hold.

Only what does not depend on the machine's load is asserted: convergence from an offset, the curved segment's
final error, contact kept under kicks (all in the bench's sim time). Solve times and missed deadlines are the
bench's to print, not a test's to judge.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from ca3p_msgs_py.environment import ros_environment
from ca3p_msgs_py.process import resolve_executable


def test_quick_mpc_bench_runs_and_tracks(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([resolve_executable("ca3p-mpc-bench"), "--quick", "--no-paper",
                           "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "targets (issue 7)" in proc.stdout
    result = json.loads(out.read_text())
    assert result["machine"] and result["solve_time"] and result["closed_loop"]
    assert all(case["outcome"] == "done" for case in result["closed_loop"]), \
        [(c["case"], c["outcome"], c["message"]) for c in result["closed_loop"] if c["outcome"] != "done"]
    targets = result["targets"]
    for name in ("offset_converged_s_worst", "curved_final_mm_worst", "kick_contact_losses"):
        assert targets[name]["met"], (name, targets[name])
    assert targets["solve_p99_ms_cpu"]["value"] > 0.0


def test_shipped_paper_plan_loads_without_the_planner():
    """The bench reads its paper plans from package data: no planner is imported, the plan is of its scene."""
    code = ("import sys; from ca3p_controller.bench import PAPER_PLANS, load_paper_plans; "
            "plans = load_paper_plans([], PAPER_PLANS, 'paper_scene4'); "
            "print(len(plans), plans[0][0], len(plans[0][1].steps), "
            "any(m.startswith('ca3p_planner') for m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env=ros_environment(dict(os.environ)))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["1", "paper_scene4", "s0", "39", "False"]


@pytest.mark.slow
def test_shipped_paper_plan_is_what_ca3p_plan_makes(tmp_path):
    """The shipped plan is valid and is the plan ``ca3p-plan`` makes today on the same seed (else regenerate it:
    ``ca3p-plan --scene paper_scene4 --seed 0 --time-limit 60 --out
    ca3p_controller/ca3p_controller/data/plans/paper_scene4_s0.json``)."""
    from ca3p_controller.bench import PLANS_DIR
    from ca3p_msgs_py.plan import Plan
    from ca3p_msgs_py.scene_io import load_scene
    from ca3p_planner.validator import validate_plan

    shipped = Plan.from_json((PLANS_DIR / "paper_scene4_s0.json").read_text())
    assert shipped.seed == 0 and shipped.scene == "paper_scene4"
    assert validate_plan(shipped, load_scene("paper_scene4")).ok
    out = tmp_path / "plan.json"
    proc = subprocess.run([resolve_executable("ca3p-plan"), "--scene", "paper_scene4", "--seed", "0", "--time-limit",
                           "60", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert Plan.from_json(out.read_text()).steps == shipped.steps
