"""Test client process for the /plan burst test: sends COUNT requests at once and counts the answers.

``_plan_burst_client.py INDEX COUNT GO_FILE``. Request j of client INDEX has the goal
``burst_goal(INDEX * COUNT + j)``, unique, so its planner status (matched by ``goal_x``) tells it apart.
First a probe request (a goal outside the workspace, answered at once) is repeated until its status
arrives: then /plan and this process's /diagnostics subscription are both matched. It prints ``READY``,
waits for GO_FILE to exist, sends the COUNT requests without waiting between them (default client QoS,
as any ROS caller would), waits for every response and every status, and prints
``RESULT {json}``: ``answers`` (responses received), and per request its goal_x, path length and the
code of its status (None when no status came).
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from pathlib import Path

import rclpy
from ca3p_msgs_py.codecs.diagnostics import PLANNER_STATUS_NAME, find_status, values_from_status
from ca3p_msgs_py.codecs.plan_request import make_plan_request
from ca3p_msgs_py.ros.spin import SpinThread
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.srv import GetPlan
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ca3p_msgs_py import names

#: This test's subscriber keeps every status of a burst (the contract's profile keeps the last 10).
STATUS_SUB_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                            history=HistoryPolicy.KEEP_LAST, depth=1000)
ANSWER_WAIT_S = 300.0  # a request that is planned (not busy) may take tens of seconds on a loaded machine


def burst_goal(k: int) -> tuple[float, float, float]:
    """The k-th burst goal (k = 0..49): the paper scenes' goal, moved 2 mm per k along x (inside the workspace)."""
    return (0.2 + 0.002 * k, 0.45, math.pi / 2)


def key(x: float) -> float:
    return round(float(x), 6)


def main() -> int:
    index, count, go_file = int(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node(f"ca3p_test_burst_client_{index}")
    statuses: dict[float, str] = {}
    lock = threading.Lock()

    def on_diag(msg: DiagnosticArray) -> None:
        st = find_status(msg, PLANNER_STATUS_NAME)
        if st is not None:
            v = values_from_status(st)
            if isinstance(v.get("goal_x"), float) and math.isfinite(v["goal_x"]):
                with lock:
                    statuses[key(v["goal_x"])] = v["code"]

    node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, on_diag, STATUS_SUB_QOS)
    client = node.create_client(GetPlan, names.PLAN_SERVICE)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spin = SpinThread(executor)
    try:
        if not client.wait_for_service(timeout_sec=60.0):
            print("ERROR: /plan did not appear", flush=True)
            return 1
        probe_seen, attempt = False, 0
        deadline = time.monotonic() + 120.0
        while not probe_seen and time.monotonic() < deadline:
            probe_x = 10.0 + index + 0.001 * attempt  # far outside the workspace: refused at once
            attempt += 1
            client.call_async(make_plan_request((probe_x, 0.45, math.pi / 2)))
            until = time.monotonic() + 5.0
            while time.monotonic() < until:
                with lock:
                    probe_seen = any(k >= 10.0 for k in statuses)
                if probe_seen:
                    break
                time.sleep(0.05)
        if not probe_seen:
            print("ERROR: no status of the probe request", flush=True)
            return 1
        print("READY", flush=True)
        while not go_file.exists():
            time.sleep(0.02)
        goals = [burst_goal(index * count + j) for j in range(count)]
        futures = [client.call_async(make_plan_request(g)) for g in goals]
        deadline = time.monotonic() + ANSWER_WAIT_S
        while not all(f.done() for f in futures) and time.monotonic() < deadline:
            time.sleep(0.05)
        deadline = time.monotonic() + 30.0  # the status of an answered request follows it on /diagnostics
        while time.monotonic() < deadline:
            with lock:
                if all(key(g[0]) in statuses for g, f in zip(goals, futures) if f.done()):
                    break
            time.sleep(0.05)
        with lock:
            requests = [{"goal_x": key(g[0]), "answered": f.done(),
                         "poses": len(f.result().plan.poses) if f.done() else None,
                         "code": statuses.get(key(g[0]))} for g, f in zip(goals, futures)]
        print("RESULT " + json.dumps({"answers": sum(f.done() for f in futures), "requests": requests}), flush=True)
        return 0
    finally:
        spin.stop()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
