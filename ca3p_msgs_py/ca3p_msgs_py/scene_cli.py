"""``ca3p-scene``: list, check and show ``ca3p-scene/1`` files, and write random ones.

Exit status: 0 ok, 2 a bad scene (unknown name, a file that breaks the format: "FILE: field: message" on
stderr), boxes that ``random`` cannot place, or a bad command line, the code every CA3P tool gives a bad
scene.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import random_scenes
from .errors import SceneError
from .scene_io import DEFAULT_SCENE, load_scene, save_scene, shipped_scene_names


def describe(scene) -> str:
    lines = [f"scene {scene.name}: {scene.description}".rstrip(),
             f"  workspace x {list(scene.workspace_x)} m, y {list(scene.workspace_y)} m; friction "
             f"pusher-slider {scene.friction.pusher_slider}, slider-obstacle {scene.friction.slider_obstacle}",
             f"  goal {list(scene.goal.pose)} within {scene.goal.tolerance.position} m / "
             f"{scene.goal.tolerance.angle} rad "
             f"(execution {scene.goal.execution_tolerance.position} m / {scene.goal.execution_tolerance.angle} rad)"]
    for b in scene.bodies:
        size = f"box {b.shape.size[0]}x{b.shape.size[1]}" if b.shape.kind == "box" else f"{len(b.shape.vertices)}-gon"
        lines.append(f"  {b.kind:8s} {b.name:12s} marker {b.marker_id:2d} {size:16s} "
                     f"pose {[round(v, 4) for v in b.pose]} "
                     f"c={b.shape.limit_surface_c * 1000:.1f} mm")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="ca3p-scene", description="List, check and show ca3p-scene/1 scene files.",
                                 epilog="exit status: 0 ok; 2 a bad scene (FILE: field: message on stderr) or "
                                        "command line")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="names of the shipped scenes")
    for name in ("show", "check"):
        p = sub.add_parser(name, help="print the scene" if name == "show" else "check a scene file, exit 2 if broken",
                           description=None if name == "show" else "Check a scene file: 'NAME: ok' and exit 0, or "
                           "'FILE: field: message' on stderr and exit 2.")
        p.add_argument("scene", nargs="?", default=DEFAULT_SCENE, help="a shipped scene name or a .json path")
        if name == "show":
            p.add_argument("--png", type=Path, help="also save a top-down picture to this file")
    _add_random_parser(sub)
    args = ap.parse_args(argv)
    if args.cmd == "random":
        return _write_random(args)
    if args.cmd == "list":
        print("\n".join(shipped_scene_names()))
        return 0
    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(f"ca3p-scene: error: {exc}", file=sys.stderr)
        return 2
    if args.cmd == "check":
        print(f"{args.scene}: ok")
        return 0
    print(describe(scene))
    if args.png:
        from .plotting import save_scene_png

        args.png.parent.mkdir(parents=True, exist_ok=True)
        save_scene_png(scene, args.png)
        print(f"picture: {args.png}")
    return 0


def _u(lo_hi) -> str:
    return f"U({lo_hi[0]:.2f}, {lo_hi[1]:.2f})"


def _fraction(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text}")
    return value


def _at_least(low: int):
    def parse(text: str) -> int:
        value = int(text)
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {text}")
        return value
    return parse


def _add_random_parser(sub) -> None:
    rs = random_scenes
    p = sub.add_parser(
        "random", help="write random cluttered scenes (benchmarks beyond the paper's five)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=f"""Write N random ca3p-scene/1 files into DIR, one per seed S, S+1, ...: the target crosses a band
of K boxes from the bottom of the workspace to the top.
  target start  x {_u(rs.TARGET_START_X)}, y {rs.TARGET_START_Y}, yaw pi/2
  goal          x {_u(rs.GOAL_X)}, y {_u(rs.GOAL_Y)}, yaw one of 0, pi/4, pi/2
  boxes         sides {_u(rs.BOX_SIDE)} m, centre x {_u(rs.BOX_X)}, y {_u(rs.BOX_Y)}, any yaw; inside the
                workspace, at least {rs.BOX_GAP * 1000:.0f} mm from each other and from the target's start
                and goal footprints grown by {rs.TARGET_CLEARANCE * 1000:.0f} mm; round(F*K) fixed (halves up),
                the rest movable
  the rest      workspace, friction, heights, masses, tolerances, marker ids: as in {rs.TEMPLATE_SCENE}
Rejection sampling, at most {rs.MAX_ATTEMPTS} candidate boxes a scene. A file's name says what it is
and is its scene's name: random_b06_f0.00_s0001.json is K=6, F=0.00 (F to two decimals), seed 1. The
same K, F and seed give the same file, byte for byte, so --seed S --count 1 remakes any one file.
Existing files of the same name are overwritten.""",
        epilog="exit status: 0 ok (one line per file written); 2 when the boxes cannot all be placed (the "
               "message names K and the attempts) or a bad command line")
    p.add_argument("--boxes", "-k", type=_at_least(0), required=True, metavar="K",
                   help="number of boxes (at most one per marker id the template leaves free; "
                        "up to 12 place for every seed tried)")
    p.add_argument("--fixed-fraction", "-f", type=_fraction, default=0.0, metavar="F",
                   help="fraction of the boxes that are fixed, 0-1 (default 0: all movable)")
    p.add_argument("--seed", "-s", type=_at_least(0), default=1, metavar="S",
                   help="seed of the first scene; scene i has seed S+i (default 1)")
    p.add_argument("--count", "-n", type=_at_least(1), default=1, metavar="N", help="number of scenes (default 1)")
    p.add_argument("--out", "-o", type=Path, required=True, metavar="DIR",
                   help="folder to write the files into (made if missing)")


def _write_random(args) -> int:
    template = load_scene(random_scenes.TEMPLATE_SCENE)
    try:
        specs = random_scenes.specs(args.boxes, args.fixed_fraction, args.seed, args.count)
        scenes = [random_scenes.random_scene(spec, template) for spec in specs]
    except ValueError as exc:  # PlacementError included
        print(f"ca3p-scene random: error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    for scene in scenes:
        print(save_scene(scene, args.out / f"{scene.name}.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
