"""``ca3p-perception-bench``: pose accuracy, detection rate and time per frame on rendered layouts.

For each paper scene, ``--layouts`` random valid layouts (every body at a random pose inside the
workspace, yaw over the full circle, no overlap) are rendered by ``ca3p_sim.world.SimWorld`` with the
arm and rod in view (the rod tip at a random point near the target, hovering or on the table beside
it). It lives in bringup, where sim and perception meet: perception itself never needs the simulator.
Which markers are visible comes from the sim's segmentation mask (a marker counts as visible
when at least ``--visible`` of its quad shows), never from the detector. Each render is used twice:
the clean set, and a degraded set (sensor noise, Gaussian blur, darker or brighter exposure).

Per set the bench prints the position and yaw errors against the sim's ground truth (mean, p95,
max), the detection rate of the visible body markers, and the time per frame of the node path
(wall clock, mean and p95, and the process CPU time, which is steadier on a shared machine):
decode a ``sensor_msgs/Image``-like rgb8 byte buffer, detect, pose, encode the scene-state
``MarkerArray`` (``ca3p_msgs_py.codecs.scene_markers``). The body tracks are reset between layouts
(they are independent, not a motion). ``--json`` writes the figures to a file.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from ca3p_msgs_py.scene_io import load_scene  # noqa: E402
from ca3p_msgs_py.tabletop import load_tabletop  # noqa: E402
from ca3p_perception.image_conv import image_to_gray, rgb_to_image_fields  # noqa: E402
from ca3p_perception.pipeline import PerceptionConfig, ScenePerception  # noqa: E402
from ca3p_perception.synthetic import degrade  # noqa: E402
from ca3p_perception.world_frame import WORLD_FRAME_SOURCES, WorldFrameConfig  # noqa: E402

from ca3p_msgs_py import geometry  # noqa: E402

TARGETS = {"pos_mean_mm": 1.0, "yaw_mean_deg": 0.5, "pos_p95_mm": 2.0, "yaw_p95_deg": 1.5,
           "detection_rate": 0.99, "ms_per_frame": 15.0}


def random_layout(scene, rng: np.random.Generator, margin: float = 0.005, tries: int = 500) -> dict:
    """Random non-overlapping poses of every body, footprints inside the workspace, any yaw."""
    (x0, x1), (y0, y1) = scene.workspace_x, scene.workspace_y
    for _ in range(50):
        polys, poses = [], {}
        for b in scene.bodies:
            for _ in range(tries):
                pose = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)), float(rng.uniform(-math.pi, math.pi)))
                p = b.polygon(pose)
                if scene.in_workspace(p, margin).all() and all(not geometry.polygons_overlap(p, q, margin)
                                                               for q in polys):
                    polys.append(p)
                    poses[b.name] = pose
                    break
            else:
                break
        if len(poses) == len(scene.bodies):
            return poses
    raise RuntimeError(f"no valid random layout found for scene {scene.name!r}")


def rod_point(scene, poses: dict, rng: np.random.Generator, rod_radius: float) -> tuple[float, float, float]:
    """A rod-tip point near the target: on the table where free, else hovering above the bodies."""
    target = scene.target
    c = target.centroid_world(poses[target.name])
    for _ in range(50):
        r, a = rng.uniform(0.04, 0.12), rng.uniform(-math.pi, math.pi)
        p = np.array([c[0] + r * math.cos(a), c[1] + r * math.sin(a)])
        if not scene.in_workspace(p[None], rod_radius)[0]:
            continue
        free = all(not geometry.polygons_overlap(b.polygon(poses[b.name]), _disc(p, rod_radius + 0.005))
                   for b in scene.bodies)
        z = 0.01 if free and rng.random() < 0.5 else max(b.height for b in scene.bodies) + 0.01
        return float(p[0]), float(p[1]), float(z)
    return float(c[0]), float(c[1]), max(b.height for b in scene.bodies) + 0.02


def _disc(p, r, n: int = 12) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([p[0] + r * np.cos(a), p[1] + r * np.sin(a)])


def degraded(rgb: np.ndarray, rng: np.random.Generator, k: int) -> np.ndarray:
    """The degraded copy: Gaussian blur sigma 0.5-1.0 px, gain 0.55 (darker) or 1.5 (brighter, clipped)
    alternating, then sensor noise of 4 grey levels (:func:`ca3p_perception.synthetic.degrade`)."""
    return degrade(rgb, rng, noise_sigma=4.0, blur_sigma=float(rng.uniform(0.5, 1.0)),
                   gain=0.55 if k % 2 == 0 else 1.5)


def node_path(core: ScenePerception, scene, rgb: np.ndarray, stamp_ns: int, encode):
    """What the node does per image, from the message buffer to the encoded MarkerArray; returns
    ``(result, wall seconds, process CPU seconds)`` (the buffer is built before the clock starts, as
    DDS would deliver it)."""
    f = rgb_to_image_fields(rgb)
    c0, t0 = time.process_time(), time.perf_counter()
    gray = image_to_gray(f.encoding, f.height, f.width, f.step, f.data)
    res = core.process(gray, stamp_ns)
    if res.ok:
        est = res.bodies
        encode(scene.with_poses({n: e.pose for n, e in est.items()}), {n: int(e.stamp_ns) for n, e in est.items()},
               {n: float(e.confidence) for n, e in est.items()})
    return res, time.perf_counter() - t0, time.process_time() - c0


def summarise(errs: list, seen: int, visible: int, times: list, cpu: list) -> dict:
    e = np.array(errs, float).reshape(-1, 2)
    out = {"n_poses": len(e), "visible": visible, "detected": seen,
           "detection_rate": seen / visible if visible else float("nan"),
           "ms_per_frame_mean": 1e3 * float(np.mean(times)), "ms_per_frame_p95": 1e3 * float(np.percentile(times, 95)),
           "cpu_ms_per_frame_mean": 1e3 * float(np.mean(cpu))}
    for k, col, unit in (("pos", 0, "mm"), ("yaw", 1, "deg")):
        out[f"{k}_mean_{unit}"] = float(e[:, col].mean()) if len(e) else float("nan")
        out[f"{k}_p95_{unit}"] = float(np.percentile(e[:, col], 95)) if len(e) else float("nan")
        out[f"{k}_max_{unit}"] = float(e[:, col].max()) if len(e) else float("nan")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="ca3p-perception-bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", default="paper_scene0,paper_scene1,paper_scene2,paper_scene3,paper_scene4")
    ap.add_argument("--layouts", type=int, default=200, help="layouts per scene (default 200)")
    ap.add_argument("--renderer", default="auto", choices=("auto", "egl", "tiny"))
    ap.add_argument("--world-frame", default=WorldFrameConfig.source, choices=WORLD_FRAME_SOURCES,
                    help="where the camera pose comes from (default: the perception node's, %(default)s)")
    ap.add_argument("--tabletop", default="", help="tabletop file (default: the active one): reference markers, camera")
    ap.add_argument("--visible", type=float, default=0.98, help="unoccluded fraction for a marker to count visible")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default="", help="write the results to this file")
    args = ap.parse_args(argv)

    from ca3p_msgs_py.codecs.scene_markers import scene_to_markers
    from ca3p_sim.world import SimWorld

    tabletop = load_tabletop(args.tabletop or None)
    rng = np.random.default_rng(args.seed)
    results = {"machine": f"{platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cpus",
               "world_frame": args.world_frame, "layouts_per_scene": args.layouts, "sets": {}}
    acc = {s: {"errs": [], "seen": 0, "visible": 0, "times": [], "cpu": []} for s in ("clean", "degraded")}
    t_start = time.perf_counter()
    for name in args.scenes.split(","):
        scene = load_scene(name)
        cfg = PerceptionConfig.from_tabletop(tabletop, marker_thickness=0.0005,
                                             world=WorldFrameConfig(source=args.world_frame))
        cores = {s: ScenePerception(scene, cfg, tabletop) for s in acc}
        with SimWorld(scene, tabletop, renderer=args.renderer, seed=args.seed) as world:
            for core in cores.values():
                core.set_intrinsics(world.camera.K)
            for k in range(args.layouts):
                poses = random_layout(scene, rng)
                for n, p in poses.items():
                    world.set_body_pose(n, p)
                try:
                    world.move_rod_to(rod_point(scene, poses, rng, tabletop.rod_radius), settle=False)
                except ValueError:
                    pass  # out of the arm's reach: keep the previous arm pose
                truth = world.body_poses()
                rgb, seg = world.render()
                vis = world.marker_visibility(seg)
                visible = {b.name for b in scene.bodies if vis.get(b.marker_id, 0.0) >= args.visible}
                for sname, img in (("clean", rgb), ("degraded", degraded(rgb, rng, k))):
                    core = cores[sname]
                    core.reset_tracks()
                    res, dt, dcpu = node_path(core, scene, img, (k + 1) * 10**8, scene_to_markers)
                    a = acc[sname]
                    a["times"].append(dt)
                    a["cpu"].append(dcpu)
                    a["visible"] += len(visible)
                    for n, e in res.bodies.items():
                        if not e.seen_now:
                            continue
                        a["seen"] += n in visible
                        tx, ty, tth = truth[n]
                        a["errs"].append((1e3 * math.hypot(e.pose[0] - tx, e.pose[1] - ty),
                                          math.degrees(abs(math.remainder(e.pose[2] - tth, 2 * math.pi)))))
        print(f"  {name}: {args.layouts} layouts done ({time.perf_counter() - t_start:.0f} s)", file=sys.stderr)
    print(f"ca3p-perception-bench: {results['machine']}; world frame from {args.world_frame}; "
          f"{args.layouts} layouts x {len(args.scenes.split(','))} scenes, 640x480 {args.renderer} renders; "
          f"load average at the end {os.getloadavg()[0]:.1f}")
    hdr = (f"{'set':9s} {'poses':>6s} {'pos mean':>9s} {'p95':>6s} {'max':>6s} {'yaw mean':>9s} {'p95':>6s} "
           f"{'max':>6s} {'detected':>13s} {'ms/frame':>9s} {'p95':>6s} {'cpu ms':>7s}")
    print(hdr)
    print(f"{'':9s} {'':>6s} {'mm':>9s} {'mm':>6s} {'mm':>6s} {'deg':>9s} {'deg':>6s} {'deg':>6s}")
    for sname, a in acc.items():
        s = summarise(a["errs"], a["seen"], a["visible"], a["times"], a["cpu"])
        results["sets"][sname] = s
        print(f"{sname:9s} {s['n_poses']:6d} {s['pos_mean_mm']:9.3f} {s['pos_p95_mm']:6.3f} {s['pos_max_mm']:6.2f} "
              f"{s['yaw_mean_deg']:9.3f} {s['yaw_p95_deg']:6.3f} {s['yaw_max_deg']:6.2f} "
              f"{s['detected']:5d}/{s['visible']:5d} {100 * s['detection_rate']:5.1f}% "
              f"{s['ms_per_frame_mean']:6.2f} {s['ms_per_frame_p95']:6.2f} {s['cpu_ms_per_frame_mean']:7.2f}")
    d = results["sets"]["degraded"]
    checks = {"pos_mean_mm": d["pos_mean_mm"] < TARGETS["pos_mean_mm"],
              "yaw_mean_deg": d["yaw_mean_deg"] < TARGETS["yaw_mean_deg"],
              "pos_p95_mm": d["pos_p95_mm"] < TARGETS["pos_p95_mm"],
              "yaw_p95_deg": d["yaw_p95_deg"] < TARGETS["yaw_p95_deg"],
              "detection_rate": d["detection_rate"] >= TARGETS["detection_rate"],
              "cpu_ms_per_frame": d["cpu_ms_per_frame_mean"] < TARGETS["ms_per_frame"]}
    results["targets_met_degraded"] = checks
    print("targets on the degraded set (mean < 1 mm, < 0.5 deg; p95 < 2 mm, < 1.5 deg; detection >= 99 %; "
          "< 15 ms of CPU per frame; the wall time is shown too, it grows with the machine's load): "
          + ", ".join(f"{k} {'ok' if v else 'MISSED'}" for k, v in checks.items()))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
