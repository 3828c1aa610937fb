"""ca3p-bench --scheduler: the same trials on a Dask cluster (a real LocalCluster of two worker processes) as in
the local pool, and an unreachable scheduler refused with one line naming it."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from ca3p_planner.bench import outcome

distributed = pytest.importorskip("distributed")

BIN = Path(sys.executable).parent
#: Node-capped trials with a time limit that never binds: their outcome depends only on scene and seed.
CAPPED = ["--scene", "paper_scene4", "--planner", "ca3p", "--trials", "2", "--seed", "3",
          "--max-nodes", "150", "--time-limit", "600"]


@pytest.fixture(scope="module")
def cluster():
    """Two single-threaded worker processes, as ``dask worker --nthreads 1`` on two machines would give."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as c:
        yield c


def _bench(out: Path, *extra) -> dict:
    r = subprocess.run([str(BIN / "ca3p-bench"), *CAPPED, *extra, "--out", str(out)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "results.json").read_text())


def test_dask_trials_equal_the_local_pools(tmp_path, cluster):
    local = _bench(tmp_path / "local", "--jobs", "2")
    remote = _bench(tmp_path / "dask", "--scheduler", cluster.scheduler_address)
    key = lambda t: (t["scene"], t["planner"], t["trial"])  # noqa: E731
    assert [key(t) for t in local["trials"]] == [key(t) for t in remote["trials"]]
    assert len(local["trials"]) == 2
    for a, b in zip(local["trials"], remote["trials"]):
        assert a["failure"] != "timeout" and a["nodes"] <= 150, a  # the node cap, not the clock, ended it
        assert outcome(a) == outcome(b), (a, b)
        assert a["host"] == socket.gethostname() and a["worker"] == "local"
        assert b["host"] == socket.gethostname() and b["worker"] in cluster.scheduler_info["workers"], b
    assert set(local) == set(remote)
    assert local["scheduler"] is None and remote["scheduler"] == cluster.scheduler_address
    assert local["jobs"] == 2 and remote["jobs"] == 2  # the cluster's worker threads
    assert local["caps"] == remote["caps"]


def test_an_unreachable_scheduler_is_one_line_naming_it(tmp_path):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    r = subprocess.run([str(BIN / "ca3p-bench"), *CAPPED, "--scheduler", address, "--out", str(tmp_path / "b")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().startswith(f"ca3p-bench: cannot reach the Dask scheduler at {address} within 10 s")
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "b").exists()


def test_a_local_run_does_not_import_dask():
    code = ("import sys, ca3p_planner.bench, ca3p_bringup.sweep; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
