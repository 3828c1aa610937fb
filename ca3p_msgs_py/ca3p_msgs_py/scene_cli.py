"""``ca3p-scene``: list, check and show ``ca3p-scene/1`` files.

Exit status: 0 ok, 2 a bad scene (unknown name, a file that breaks the format: "FILE: field: message" on
stderr) or a bad command line, the code every CA3P tool gives a bad scene.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import SceneError
from .scene_io import DEFAULT_SCENE, load_scene, shipped_scene_names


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
    args = ap.parse_args(argv)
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


if __name__ == "__main__":
    sys.exit(main())
