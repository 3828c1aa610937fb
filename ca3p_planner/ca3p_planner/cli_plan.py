"""``ca3p-plan``: plan one retrieval on a scene and write the plan as JSON (and a PNG).

Exit status: 0 plan written, 1 no plan within the caps (timeout / no path), 2 bad input (unknown scene,
a scene that breaks the format, a start or goal that is NaN, outside the workspace or in an obstacle).
"""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import nullcontext
from pathlib import Path

from ca3p_msgs_py.errors import PlanningError, SceneError
from ca3p_msgs_py.plan import PLAN_FORMAT
from ca3p_msgs_py.scene_io import load_scene, shipped_scene_names

from . import jit
from .planner import plan
from .problem import PLANNERS, PlannerOptions
from .profiling import format_table, profiled, write_profile

EPILOG = f"""\
output (--out): a {PLAN_FORMAT} JSON file (schema: ca3p_msgs_py.plan.PLAN_JSON_SCHEMA):
  {{"format": "{PLAN_FORMAT}", "scene": NAME, "planner": "ca3p"|"ca3p-s"|"rrtc", "plan_id": NS,
   "seed": S, "step_time": 0.05, "stats": {{planning_time_s, nodes, path_length_m, face_switches,
   obstacles_moved, max_obstacle_displacement_m, final_position_error_m, final_angle_error_rad, ...}},
   "steps": [{{"t": s, "pose": [x, y, theta], "face": i, "contact_offset": m, "rod": [x, y],
              "f_n": m/s, "f_t": m/s, "slide_rate": m/s, "face_switch": bool,
              "obstacles": {{NAME: [x, y, theta], ...}}}}, ...]}}
  Step k holds the pose at k and the input applied from k to k+1; the last step has zero inputs.
  Units SI, poses in the world (table) frame; obstacles = every movable obstacle's predicted pose.
stdout: one JSON line {{"ok", "code", "warm_up_s", "planning_time_s", "nodes", "path_length_m", ...}}; warm_up_s:
  the compiled kernels loaded from numba's cache (or compiled), before the planning clock starts.
exit status: 0 plan written; 1 no plan within the caps; 2 bad input (message on stderr).
shipped scenes: {", ".join(shipped_scene_names())}
"""


def add_search_options(p: argparse.ArgumentParser, per: str = "") -> None:
    """The search caps and CA3P options of ``ca3p-plan`` and ``ca3p-bench``; ``per`` qualifies the caps."""
    p.add_argument("--time-limit", type=float, default=PlannerOptions.time_limit,
                   help=f"wall-clock limit in seconds{per} (default %(default)s)")
    p.add_argument("--max-nodes", type=int, default=PlannerOptions.max_nodes,
                   help=f"tree node cap{per} (default %(default)s)")
    p.add_argument("--switch-penalty", type=float, default=PlannerOptions.switch_penalty, metavar="M",
                   help="CA3P's face-switch penalty in the nearest query, m (default %(default)s; the paper: 0)")
    p.add_argument("--no-switch-in-contact", action="store_true",
                   help="the authors' rule: no face switch while the target touches an obstacle "
                        "(default: allowed where the rod fits)")


def options_from_args(args) -> PlannerOptions:
    """The :class:`PlannerOptions` of :func:`add_search_options`' arguments and ``--seed`` (raises ValueError)."""
    return PlannerOptions(time_limit=args.time_limit, max_nodes=args.max_nodes, seed=args.seed,
                          switch_penalty=args.switch_penalty, switch_in_contact=not args.no_switch_in_contact)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ca3p-plan", description=__doc__.splitlines()[0], epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", required=True, help="shipped scene name (e.g. paper_scene4) or a ca3p-scene/1 JSON file")
    p.add_argument("--planner", choices=PLANNERS, default="ca3p",
                   help="ca3p (two-way interaction model), ca3p-s (one-way), rrtc (Dubins RRT, never pushes)")
    p.add_argument("--seed", type=int, default=None, help="random seed (same seed and caps give the same plan)")
    add_search_options(p)
    p.add_argument("--start", type=float, nargs=3, metavar=("X", "Y", "THETA"),
                   help="target start pose in world (m, m, rad); default: the scene's target pose")
    p.add_argument("--goal", type=float, nargs=3, metavar=("X", "Y", "THETA"),
                   help="goal pose in world (m, m, rad); default: the scene's goal")
    p.add_argument("--out", required=True, type=Path, help="where to write the plan JSON")
    p.add_argument("--png", type=Path, default=None, help="also draw the plan into this PNG")
    p.add_argument("--profile", type=Path, default=None, metavar="OUT",
                   help="time each search step and each kernel call; write them as JSON to OUT and print the "
                        "table on stderr (the timers cost some planning time)")
    p.add_argument("--tree-png", type=Path, default=None,
                   help="also draw the search tree into this PNG (written with or without a plan: where it got stuck)")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        options = options_from_args(args)
    except ValueError as exc:
        print(f"ca3p-plan: {exc}", file=sys.stderr)
        return 2
    warm = jit.warm_up()
    print(f"ca3p-plan: {warm.summary()}", file=sys.stderr)
    try:
        scene = load_scene(args.scene)
        with profiled() if args.profile else nullcontext() as prof:
            result = plan(scene, args.planner, options, start=args.start, goal=args.goal,
                          keep_tree=bool(args.tree_png))
    except SceneError as exc:
        print(f"ca3p-plan: invalid scene: {exc}", file=sys.stderr)
        return 2
    except PlanningError as exc:
        print(f"ca3p-plan: {exc.code.value}: {exc.message}", file=sys.stderr)
        return 2
    summary = {"ok": result.ok, "code": result.code.value, "warm_up_s": warm.seconds,
               **{k: v for k, v in result.stats.items() if not isinstance(v, dict)}}
    if prof is not None:
        report = write_profile(prof, result.stats.get("planning_time_s", 0.0), result.stats.get("nodes", 0),
                               args.profile)
        print(format_table(report), file=sys.stderr)
    if args.tree_png:
        from .plan_plot import save_tree_png

        args.tree_png.parent.mkdir(parents=True, exist_ok=True)
        save_tree_png(result.tree, scene, args.tree_png, result.plan,
                      f"{scene.name} / {args.planner}, seed {args.seed}: {result.code.value}, {result.tree.n} nodes, "
                      f"{result.stats.get('planning_time_s', 0):.1f} s")
    if not result.ok:
        print(json.dumps(summary))
        print(f"ca3p-plan: no plan ({result.code.value}) after {result.stats.get('nodes')} nodes, "
              f"{result.stats.get('planning_time_s', 0):.1f} s", file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(result.plan.to_json())
    if args.png:
        from .plan_plot import save_plan_png

        args.png.parent.mkdir(parents=True, exist_ok=True)
        save_plan_png(result.plan, scene, args.png)
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
