"""``ca3p-plan-latency``: how long ``/plan`` takes to answer, through a real planner node over DDS.

Starts ``ca3p-planner-node`` on a scene (its file's poses are the planning scene; its kernels are warmed at node
start, before it says it is ready), then sends ``--requests`` ``nav_msgs/GetPlan`` requests one after the other
for the scene's goal (the node plans its request k with seed ``--seed`` + k - 1: every request is a fresh
search), and times each from the call to the answer on this process's wall clock: the first request counts
like any other. Prints per request the code and seconds, then the median, mean and max; ``--json`` writes them.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from ca3p_msgs_py.process_group import ProcessGroup, wait_until  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402

from ca3p_msgs_py import names  # noqa: E402

#: The planner node's log line once it serves /plan (kernels warm).
PLANNER_READY = "planner_node ready"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ca3p-plan-latency", description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="paper_scene1", help="shipped scene name or ca3p-scene/1 file")
    p.add_argument("--requests", type=int, default=20, help="requests, one after the other (default 20)")
    p.add_argument("--time-limit", type=float, default=20.0, help="the node's planning time limit, s (default 20)")
    p.add_argument("--seed", type=int, default=1,
                   help="the node's seed: its request k (from 1) plans with SEED + k - 1 (default 1)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.requests < 1 or not args.time_limit > 0:
        print("ca3p-plan-latency: --requests and --time-limit must be positive", file=sys.stderr)
        return 2
    scene = load_scene(args.scene)
    import rclpy
    from ca3p_msgs_py.codecs.plan_request import make_plan_request
    from ca3p_msgs_py.ros.qos import SERVICE_QOS
    from ca3p_msgs_py.ros.spin import SpinThread
    from nav_msgs.srv import GetPlan
    from rclpy.executors import SingleThreadedExecutor

    rows = []
    with tempfile.TemporaryDirectory(prefix="ca3p-plan-latency-") as logs, ProcessGroup(log_dir=logs) as group:
        planner = group.start("ca3p-planner-node", name="planner", ros_args=[
            "-p", f"scene_file:={args.scene}", "-p", f"time_limit:={args.time_limit}", "-p", f"seed:={args.seed}"])
        t_start = time.perf_counter()
        if not group.wait_for_log(planner, PLANNER_READY, 300.0):
            print(f"ca3p-plan-latency: the planner node did not start:\n{group.logs()[-4000:]}", file=sys.stderr)
            return 1
        print(f"ca3p-plan-latency: planner node ready after {time.perf_counter() - t_start:.1f} s "
              f"({planner.log_text().strip().splitlines()[-1]})", file=sys.stderr)
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node("plan_latency", context=context)
        client = node.create_client(GetPlan, names.PLAN_SERVICE, qos_profile=SERVICE_QOS)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spin = SpinThread(executor)
        try:
            wait_until(client.service_is_ready, 60.0, "the /plan service", group.logs)
            for k in range(args.requests):
                t0 = time.perf_counter()
                future = client.call_async(make_plan_request(scene.goal.pose))
                wait_until(future.done, args.time_limit + 60.0, f"the answer to request {k}", group.logs)
                seconds = time.perf_counter() - t0
                poses = len(future.result().plan.poses)
                rows.append({"request": k, "seed": args.seed + k, "seconds": seconds, "poses": poses})
                print(f"request {k:2d} (seed {args.seed + k}): {seconds:6.3f} s, {poses} poses", file=sys.stderr)
        finally:
            spin.stop()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    times = [r["seconds"] for r in rows]
    summary = {"scene": scene.name, "requests": len(rows), "answered_with_plan": sum(r["poses"] > 0 for r in rows),
               "median_s": statistics.median(times), "mean_s": statistics.mean(times), "max_s": max(times),
               "rows": rows}
    print(f"ca3p-plan-latency: {scene.name}, {len(rows)} requests ({summary['answered_with_plan']} with a plan): "
          f"median {summary['median_s']:.3f} s, mean {summary['mean_s']:.3f} s, max {summary['max_s']:.3f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
