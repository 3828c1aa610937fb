"""Time :meth:`InteractionModel.step` on a shipped scene: ``python -m ca3p_planner.interaction_timing``.

Prints a JSON table: per-call microseconds (wall median, p90; mean CPU time) for free steps (no
obstacle in reach), a step 2 cm short of an obstacle (broadphase hit, no contact), steps with an
LCP, the free-motion rollout alone and the face-switch predicates, plus the machine.
BLAS threads are pinned to 1 before numpy loads.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402

from .interaction import InteractionModel  # noqa: E402


def _time(fn, n):
    """Wall-clock median and p90 per call, and the mean CPU time per call (less hit by a busy machine)."""
    out = []
    cpu = time.process_time()
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    cpu = (time.process_time() - cpu) / n
    us = np.array(out) * 1e6
    return {"median_us": round(float(np.median(us)), 1), "p90_us": round(float(np.percentile(us, 90)), 1),
            "cpu_mean_us": round(cpu * 1e6, 1), "n": n}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="paper_scene0")
    ap.add_argument("-n", type=int, default=300)
    args = ap.parse_args(argv)
    scene = load_scene(args.scene)
    model = InteractionModel(scene)
    one_way = InteractionModel(scene, two_way=False)
    op = model.initial_obstacle_poses()
    tp = np.array(scene.target.pose)
    # a pose next to the first obstacle: back it off along the obstacle's -x face normal, pushing into it
    ob = scene.obstacles[0]
    th = ob.pose[2]
    ahead = np.array(ob.pose[:2]) - (ob.shape.size[0] / 2 + scene.target.shape.size[0] / 2 + 0.001) * np.array(
        [np.cos(th), np.sin(th)])
    contact_pose = np.array([ahead[0], ahead[1], th])
    rows = {
        "rollout_only": _time(lambda: model.target.rollout(tp, 2, 0.0, 0.2, 0.02, 0.0), args.n),
        "step_free": _time(lambda: model.step(tp, op, 2, 0.0, 0.2, 0.02, 0.0), args.n),
        "step_one_way_free": _time(lambda: one_way.step(tp, op, 2, 0.01, 0.2, -0.02, 0.0), args.n),
        "rod_fits": _time(lambda: model.rod_fits(tp, op, 1, 0.0), args.n),
        "target_touches_obstacle": _time(lambda: model.target_touches_obstacle(tp, op), args.n),
    }
    near_pose = contact_pose - np.array([0.02 * np.cos(th), 0.02 * np.sin(th), 0.0])  # 2 cm short of it
    out = model.step(near_pose, op, 2, 0.0, 0.2, 0.0, 0.0)
    assert out.ok and out.lcp_method is None
    rows["step_near_no_contact"] = _time(lambda: model.step(near_pose, op, 2, 0.0, 0.2, 0.0, 0.0), args.n)
    for name, m in (("step_contact", model), ("step_one_way_contact", one_way)):
        out = m.step(contact_pose, op, 2, 0.0, 0.2, 0.0, 0.0)
        rows[name] = _time(lambda m=m: m.step(contact_pose, op, 2, 0.0, 0.2, 0.0, 0.0), args.n)
        rows[name].update(n_contacts=out.n_contacts, lcp_method=out.lcp_method, ok=out.ok)
    print(json.dumps({"scene": args.scene, "machine": {"cpu": platform.processor() or platform.machine(),
                                                       "cores": os.cpu_count(), "python": platform.python_version()},
                      "timings": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
