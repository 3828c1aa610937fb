"""ca3p-sweep --scheduler: each bringup runs on a Dask worker (a real LocalCluster of two worker processes), its
folder is written there, and the record it returns carries the table's figures and where it ran. The runs are
real ``ca3p-bringup`` processes refused at once (an unknown --param node), so the test stays short."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from ca3p_bringup.sweep import rounds, run_dir

distributed = pytest.importorskip("distributed")

BIN = Path(sys.executable).parent


def test_runs_go_to_the_workers_and_come_back_with_where_they_ran(tmp_path):
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        workers = set(cluster.scheduler_info["workers"])
        r = subprocess.run([str(BIN / "ca3p-sweep"), "--scheduler", cluster.scheduler_address, "--scenes",
                            "paper_scene0", "paper_scene4", "--seeds", "0", "1", "--out", str(tmp_path), "--",
                            "--param", "nosuchnode:x:=1"], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "sweep.json").read_text())
    assert doc["meta"]["scheduler"] == cluster.scheduler_address
    runs = doc["runs"]
    assert sorted((x["scene"], x["seed"]) for x in runs) == [("paper_scene0", 0), ("paper_scene0", 1),
                                                             ("paper_scene4", 0), ("paper_scene4", 1)]
    for x in runs:
        assert x["worker"] in workers and x["host"] == socket.gethostname(), x
        assert x["exit_code"] == 2 and not x["success"] and x["reason"] == "no_summary", x
        d = run_dir(tmp_path, x["scene"], x["seed"])
        assert x["out"] == str(d)
        assert "unknown node 'nosuchnode'" in (d / "bringup.out").read_text()
    assert "| **all** | 0/4 |" in (tmp_path / "sweep.md").read_text()


def test_an_unreachable_scheduler_is_one_line_naming_it(tmp_path):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    r = subprocess.run([str(BIN / "ca3p-sweep"), "--scheduler", address, "--scenes", "paper_scene0", "--seeds", "0",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().startswith(f"ca3p-sweep: cannot reach the Dask scheduler at {address} within 10 s")
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "paper_scene0-seed0").exists()


def test_rounds_are_one_per_seed_or_one_in_all():
    pairs = [("a", 0), ("b", 0), ("a", 1), ("b", 1)]
    assert rounds(pairs, "seed") == [[("a", 0), ("b", 0)], [("a", 1), ("b", 1)]]
    assert rounds(pairs, "scene") == [pairs]
