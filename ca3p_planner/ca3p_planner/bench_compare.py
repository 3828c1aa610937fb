r"""``ca3p-bench-compare``: ``ca3p-bench`` results of several code versions side by side, as ratios.

Each ``LABEL=DIR`` is one ``ca3p-bench`` output folder (its ``results.json``); the first is the reference.
Per scene and planner: validated trials, median planning time (s) and its ratio to the reference's
(reference / this: above 1 is faster), median ms per node, mean path length of the validated trials, and
whether the trials found the same plans as the reference's (same seed: equal node count and path length to
1e-9 m). Several folders with the same label (repeated runs of one version) pool their times per trial: a
trial's time is then its median over the runs. ``--group REGEX`` pools scenes by the part of their name the
pattern matches (``random_b\d+`` puts the random scenes of one box count together). Prints a Markdown table;
``--json`` writes the figures.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from pathlib import Path


def load_runs(specs: list[str], group: str | None = None) -> dict[str, list[dict]]:
    """``{label: [trial, ...]}`` from ``LABEL=DIR`` specs; repeated labels are pooled (per-trial median time).
    With ``group`` (a regex) each trial's ``scene`` becomes the part of the scene's name it matches, and its
    ``seed`` the pair (scene file, seed), so trials of different scenes stay apart."""
    pooled: dict[str, dict[tuple, list[dict]]] = {}
    for spec in specs:
        label, sep, folder = spec.partition("=")
        if not sep or not label:
            raise ValueError(f"expected LABEL=DIR, got {spec!r}")
        doc = json.loads((Path(folder) / "results.json").read_text())
        for t in doc["trials"]:
            if group:
                name = Path(t["scene"]).stem
                match = re.search(group, name)
                t = dict(t, scene=match.group(0) if match else name, seed=(name, t["seed"]))
            pooled.setdefault(label, {}).setdefault((t["scene"], t["planner"], t["seed"]), []).append(t)
    out = {}
    for label, trials in pooled.items():
        rows = []
        for runs in trials.values():
            t = dict(runs[0])
            times = [r["planning_time_s"] for r in runs if r.get("planning_time_s") is not None]
            t["planning_time_s"] = statistics.median(times) if times else None
            t["runs"] = len(runs)
            rows.append(t)
        out[label] = rows
    return out


def _same(a: dict, b: dict) -> bool:
    if a.get("nodes") != b.get("nodes") or bool(a.get("planned")) != bool(b.get("planned")):
        return False
    la, lb = a.get("path_length_m"), b.get("path_length_m")
    return (la is None and lb is None) or (la is not None and lb is not None and abs(la - lb) <= 1e-9)


def compare(runs: dict[str, list[dict]]) -> list[dict]:
    """One row per (label, scene, planner) with the figures of the module docstring."""
    labels = list(runs)
    ref = {(t["scene"], t["planner"], t["seed"]): t for t in runs[labels[0]]}
    cells = sorted({(t["scene"], t["planner"]) for t in runs[labels[0]]})
    rows = []
    for scene, planner in cells:
        ref_trials = [t for t in runs[labels[0]] if (t["scene"], t["planner"]) == (scene, planner)]
        ref_median = statistics.median(t["planning_time_s"] for t in ref_trials)
        for label in labels:
            trials = [t for t in runs[label] if (t["scene"], t["planner"]) == (scene, planner)]
            if not trials:
                continue
            times = [t["planning_time_s"] for t in trials]
            ok = [t for t in trials if t["success"]]
            per_node = [1e3 * t["planning_time_s"] / t["nodes"] for t in trials if t.get("nodes")]
            same = [_same(t, ref[(scene, planner, t["seed"])]) for t in trials if (scene, planner, t["seed"]) in ref]
            median = statistics.median(times)
            rows.append({"label": label, "scene": Path(scene).stem, "planner": planner, "trials": len(trials),
                         "runs": max(t["runs"] for t in trials), "validated": len(ok), "median_s": median,
                         "ratio": ref_median / median if median > 0 else None,
                         "median_ms_per_node": statistics.median(per_node) if per_node else None,
                         "median_nodes": statistics.median(t["nodes"] for t in trials if t.get("nodes") is not None),
                         "mean_length_m": statistics.mean(t["path_length_m"] for t in ok) if ok else None,
                         "same_plans": sum(same)})
    return rows


def markdown(rows: list[dict]) -> str:
    head = ("| scene | planner | code | validated | median s | speed-up | ms/node | median nodes | mean length m "
            "| same plans |\n|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        length = f"{r['mean_length_m']:.4f}" if r["mean_length_m"] is not None else "–"
        ms = f"{r['median_ms_per_node']:.2f}" if r["median_ms_per_node"] is not None else "–"
        lines.append(f"| {r['scene']} | {r['planner']} | {r['label']} | {r['validated']}/{r['trials']} | "
                     f"{r['median_s']:.3f} | {r['ratio']:.1f}x | {ms} | {r['median_nodes']:g} | {length} | "
                     f"{r['same_plans']}/{r['trials']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="ca3p-bench-compare", description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", metavar="LABEL=DIR", help="ca3p-bench output folders; the first is the reference")
    p.add_argument("--group", default=None, metavar="REGEX",
                   help="pool scenes by the part of their name REGEX matches (e.g. 'random_b\\d+')")
    p.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = p.parse_args(argv)
    try:
        rows = compare(load_runs(args.runs, args.group))
    except (OSError, ValueError, KeyError) as exc:
        print(f"ca3p-bench-compare: {exc}", file=sys.stderr)
        return 2
    print(markdown(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
