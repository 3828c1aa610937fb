"""ca3p-plan and ca3p-bench command lines: files written, bad input refused with a message."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from ca3p_msgs_py.plan import PLAN_FORMAT, Plan
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.validator import validate_plan

BIN = Path(sys.executable).parent


def run(tool: str, *args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / tool), *map(str, args)], capture_output=True, text=True, timeout=240, cwd=cwd)


def test_plan_cli_writes_plan_json_and_png(tmp_path):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    r = run("ca3p-plan", "--scene", "paper_scene4", "--seed", "0", "--out", out, "--png", png, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["ok"] is True and summary["code"] == "ok"
    d = json.loads(out.read_text())
    assert d["format"] == PLAN_FORMAT and d["planner"] == "ca3p" and d["seed"] == 0
    for key in ("planning_time_s", "nodes", "path_length_m", "face_switches", "obstacles_moved",
                "max_obstacle_displacement_m", "final_position_error_m", "final_angle_error_rad"):
        assert key in d["stats"]
    p = Plan.from_json(out.read_text())
    scene = load_scene("paper_scene4")
    assert scene.goal.tolerance.accepts(p.steps[-1].pose, scene.goal.pose)
    assert validate_plan(p, scene).ok
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_plan_cli_draws_the_search_tree_with_and_without_a_plan(tmp_path):
    """``--tree-png``: the tree of a search that found a plan, and of one stopped by the node cap (exit 1, no plan
    JSON, the picture still written: it shows where the search got stuck)."""
    ok_png, cap_png = tmp_path / "tree_ok.png", tmp_path / "tree_cap.png"
    r = run("ca3p-plan", "--scene", "paper_scene2", "--seed", "0", "--out", tmp_path / "plan.json",
            "--tree-png", ok_png, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = run("ca3p-plan", "--scene", "paper_scene1", "--seed", "0", "--max-nodes", "20", "--out",
            tmp_path / "none.json", "--tree-png", cap_png, cwd=tmp_path)
    assert r.returncode == 1 and "no plan" in r.stderr, r.stderr
    assert not (tmp_path / "none.json").exists()
    for png in (ok_png, cap_png):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.parametrize("args, words", [
    (["--scene", "paper_scene9"], "unknown scene name"),
    (["--scene", "paper_scene4", "--start", "0.25", "nan", "1.57"], "invalid_start"),
    (["--scene", "paper_scene4", "--goal", "0.25", "0.6", "1.57"], "outside the workspace"),
    (["--scene", "paper_scene4", "--goal", "0.28", "0.18", "0"], "trapezoid"),
])
def test_plan_cli_bad_input(tmp_path, args, words):
    r = run("ca3p-plan", *args, "--out", tmp_path / "p.json", cwd=tmp_path)
    assert r.returncode == 2
    assert words in r.stderr
    assert not (tmp_path / "p.json").exists()


def test_plan_cli_broken_scene_file_names_the_field(tmp_path):
    scene = json.loads((Path(load_scene.__code__.co_filename).parent / "data/scenes/paper_scene4.json").read_text())
    scene["obstacles"][0]["pose"] = [0.1, "x", 0.0]
    f = tmp_path / "broken.json"
    f.write_text(json.dumps(scene))
    r = run("ca3p-plan", "--scene", f, "--out", tmp_path / "p.json", cwd=tmp_path)
    assert r.returncode == 2
    assert "obstacles[0].pose" in r.stderr


SCENE_TEXT = (Path(load_scene.__code__.co_filename).parent / "data/scenes/paper_scene4.json").read_text()


@pytest.mark.parametrize("old, new, field", [
    ('"object_height": 0.05', '"object_height": 1' + "0" * 400, "object_height"),  # OverflowError before
    ('"format"', '"x-deep": ' + "[" * 1200 + "]" * 1200 + ', "format"', "<json>"),  # RecursionError before
    ('"marker_id": 1\n', '"marker_id": 1, "mass": 1e308\n', "target.mass"),  # a traceback in the planner before
], ids=["int_1e400", "nested_1200", "mass_1e308"])
@pytest.mark.parametrize("tool", ["ca3p-plan", "ca3p-bench", "ca3p-validate"])
def test_a_bad_scene_file_exits_2_naming_file_and_field(tmp_path, tool, old, new, field):
    assert old in SCENE_TEXT
    bad = tmp_path / "bad.json"
    bad.write_text(SCENE_TEXT.replace(old, new, 1))
    args = {"ca3p-plan": ["--scene", bad, "--seed", "0", "--time-limit", "20", "--out", tmp_path / "p.json"],
            "ca3p-bench": ["--scene", bad, "--trials", "1", "--time-limit", "20", "--out", tmp_path / "bench"],
            "ca3p-validate": [tmp_path / "p.json", "--scene", bad]}[tool]
    r = run(tool, *args, cwd=tmp_path)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert f"{bad}: {field}: " in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "p.json").exists() and not (tmp_path / "bench").exists()


def test_help_documents_options():
    for tool, options in (("ca3p-plan", ["--scene", "--planner", "--seed", "--time-limit", "--max-nodes", "--out",
                                         "--png", "--tree-png", "--switch-penalty", PLAN_FORMAT]),
                          ("ca3p-bench", ["--scene", "--planner", "--trials", "--seed", "--time-limit", "--jobs",
                                          "--switch-penalty",
                                          "--out", "results.json", "table.md", "boxplots.png"])):
        r = run(tool, "--help")
        assert r.returncode == 0
        for o in options:
            assert o in r.stdout, (tool, o)


def test_bench_writes_results_table_and_boxplots(tmp_path):
    out = tmp_path / "bench"
    r = run("ca3p-bench", "--scene", "paper_scene4", "--planner", "ca3p", "--trials", "2", "--seed", "0",
            "--time-limit", "60", "--jobs", "2", "--switch-penalty", "0", "--out", out, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "results.json").read_text())
    assert doc["jobs"] == 2 and doc["caps"]["max_nodes"] == 1500 and doc["machine"]["cores"] >= 1
    assert doc["caps"]["switch_penalty_m"] == 0.0
    assert len(doc["trials"]) == 2
    for rec in doc["trials"]:
        for key in ("scene", "planner", "trial", "seed", "success", "validated", "planning_time_s", "path_length_m",
                    "nodes", "face_switches", "obstacles_moved", "final_position_error_m", "final_angle_error_rad",
                    "failure"):
            assert key in rec
        assert rec["success"] == (rec["validated"] is True)
    assert [t["seed"] for t in doc["trials"]] == [0, 1]
    table = (out / "table.md").read_text()
    assert "| Success ca3p |" in table and "(30/30)" in table and "/2" in table and "switch penalty 0.0 m" in table
    assert (out / "boxplots.png").read_bytes()[:4] == b"\x89PNG"
