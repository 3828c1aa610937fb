"""``ca3p-sim-bench``: real-time factor of the simulation, physics alone and with the camera.

For each renderer (EGL where the plugin loads, and the CPU TinyRenderer) and camera rate
(none, 10, 15, 30 Hz by default) the rod pushes the target for ``--duration`` s of sim time at
240 Hz physics, rendering 640x480 frames at the camera rate; the real-time factor is sim time
over wall time (above 1: faster than real time). Prints a table, then one JSON line (or writes
``--json``). Timings are noisy on a loaded machine: the machine and its load are printed too.
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402


def _machine() -> dict:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "load_avg_1min": round(load[0], 2),
            "python": platform.python_version()}


def run_case(scene_name: str, renderer: str, camera_hz: float, duration: float, width: int, height: int) -> dict:
    """One measurement: returns the case with its wall time, real-time factor and frame time."""
    from ca3p_msgs_py.scene_io import load_scene

    from .world import SimWorld

    scene = load_scene(scene_name)
    w = SimWorld(scene, renderer=renderer, width=width, height=height)
    try:
        x, y, _ = scene.target.pose
        half = 0.5 * (scene.target.shape.size[0] if scene.target.shape.size else 2 * scene.target.shape.radius)
        w.move_rod_to((x, y - half - 0.011, 0.02))
        w.render()  # warm up the renderer (first EGL frame compiles shaders)
        w.set_pusher_velocity((0.0, 0.05, 0.0))
        steps = int(round(duration / w.dt))
        every = int(round(1.0 / (camera_hz * w.dt))) if camera_hz > 0 else 0
        frames, render_s = 0, 0.0
        t0 = time.perf_counter()
        for k in range(1, steps + 1):
            w.step()
            if every and k % every == 0:
                r0 = time.perf_counter()
                w.render()
                render_s += time.perf_counter() - r0
                frames += 1
        wall = time.perf_counter() - t0
        return {"renderer": w.renderer, "camera_hz": camera_hz, "width": width, "height": height,
                "sim_s": round(steps * w.dt, 3), "wall_s": round(wall, 3),
                "real_time_factor": round(steps * w.dt / wall, 2),
                "frames": frames, "ms_per_frame": round(1e3 * render_s / frames, 1) if frames else None,
                "physics_ms_per_step": round(1e3 * (wall - render_s) / steps, 3)}
    finally:
        w.close()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="ca3p-sim-bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="ur5_tabletop", help="scene name or path (default ur5_tabletop)")
    ap.add_argument("--duration", type=float, default=3.0, help="sim seconds per case (default 3)")
    ap.add_argument("--rates", default="0,10,15,30", help="camera rates in Hz, 0 = physics alone")
    ap.add_argument("--renderers", default="egl,tiny", help="renderers to measure (egl is skipped if it fails)")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--json", default="", help="write the JSON results to this file instead of stdout")
    a = ap.parse_args(argv)
    rates = [float(r) for r in a.rates.split(",") if r.strip()]
    results = []
    for renderer in [r.strip() for r in a.renderers.split(",") if r.strip()]:
        for hz in rates:
            if hz == 0 and results and any(r["camera_hz"] == 0 for r in results):
                continue  # physics alone does not depend on the renderer
            try:
                results.append(run_case(a.scene, renderer, hz, a.duration, a.width, a.height))
            except RuntimeError as exc:
                print(f"# {renderer}: {exc}")
                break
    machine = _machine()
    print(f"# ca3p-sim-bench on {machine['cpu']} ({machine['cores']} cores, load {machine['load_avg_1min']}), "
          f"scene {a.scene}, {a.duration} s sim per case, 240 Hz physics")
    print(f"{'renderer':>8} {'camera':>7} {'size':>9} {'RTF':>7} {'ms/frame':>9} {'ms/step':>8}")
    for r in results:
        cam = f"{r['camera_hz']:.0f} Hz" if r["camera_hz"] else "none"
        mspf = f"{r['ms_per_frame']:.1f}" if r["ms_per_frame"] is not None else "-"
        print(f"{r['renderer'] if r['camera_hz'] else 'physics':>8} {cam:>7} {r['width']}x{r['height']:<4}"
              f"{r['real_time_factor']:>7.2f} {mspf:>9} {r['physics_ms_per_step']:>8.3f}")
    doc = {"benchmark": "ca3p-sim-bench", "machine": machine, "scene": a.scene, "results": results}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(doc, f, indent=2)
        print(f"# JSON written to {a.json}")
    else:
        print(json.dumps(doc))


if __name__ == "__main__":
    main()
