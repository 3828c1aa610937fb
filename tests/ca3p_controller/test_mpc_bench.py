"""``ca3p-mpc-bench --quick`` runs end to end (console script, real OSQP) and its tracking results hold.

Only what does not depend on the machine's load is asserted: convergence from an offset, the curved segment's
final error, contact kept under kicks (all in the bench's sim time). Solve times and missed deadlines are the
bench's to print, not a test's to judge.
"""

from __future__ import annotations

import json
import subprocess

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
