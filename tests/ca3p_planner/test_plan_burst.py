"""A burst of /plan requests from several processes: every request gets an answer and a status."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")  # installed by make test; a clear skip reason otherwise

from ca3p_msgs_py.testing import ProcessGroup  # noqa: E402

pytestmark = pytest.mark.ros
HERE = Path(__file__).resolve().parent
CLIENTS, PER_CLIENT = 5, 10


def _result(proc) -> dict | None:
    for line in proc.log_text().splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    return None


def test_a_burst_of_50_requests_from_5_processes_gets_50_answers_each_with_a_status(tmp_path):
    """Seen: 30 requests in flight from 3 clients, 16-19 never answered (the service's default request queue keeps
    the last 10). Now each is answered, ``busy`` at once while a plan runs, and each has its status."""
    go = tmp_path / "go"
    with ProcessGroup(log_dir=tmp_path) as group:
        planner = group.start("ca3p-planner-node", name="planner",
                              ros_args=["-p", "scene_file:=paper_scene0", "-p", "seed:=1", "-p", "time_limit:=20.0"])
        assert planner.wait_for_output("planner_node ready", 60.0), group.logs()
        clients = [group.start([sys.executable, str(HERE / "_plan_burst_client.py"), str(k), str(PER_CLIENT), str(go)],
                               name=f"burst_client_{k}") for k in range(CLIENTS)]
        for c in clients:
            assert c.wait_for_output("READY", 180.0), group.logs()
        go.touch()  # all five send their ten requests now
        deadline = time.monotonic() + 420.0
        while any(c.poll() is None for c in clients) and time.monotonic() < deadline:
            time.sleep(0.2)
        results = [_result(c) for c in clients]
        assert all(r is not None for r in results), group.logs()
        assert planner.poll() is None, group.logs()  # the node is still up
    requests = [q for r in results for q in r["requests"]]
    assert len(requests) == CLIENTS * PER_CLIENT
    unanswered = [q["goal_x"] for q in requests if not q["answered"]]
    assert sum(r["answers"] for r in results) == CLIENTS * PER_CLIENT, f"no answer to goals x = {unanswered}"
    no_status = [q["goal_x"] for q in requests if q["code"] is None]
    assert not no_status, f"answered without a status on /diagnostics: goals x = {no_status}"
    refused = [q for q in requests if q["poses"] == 0]
    assert refused, "no request was refused: the burst did not overlap a running plan"
    assert all(q["code"] != "ok" for q in refused), refused  # an empty path is a failure with its code
    assert all(q["code"] == "ok" for q in requests if q["poses"]), requests
    assert sum(q["code"] == "busy" for q in requests) >= 1
