"""ca3p_bringup.sweep: per-scene figures from runs' summary.json (pure: no run, no ROS)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
from ca3p_bringup.sweep import (
    RunRecord,
    bringup_command,
    main,
    progress_line,
    read_run,
    run_dir,
    scene_rows,
    stalled_for,
    write_figure,
)
from PIL import Image

BIN = Path(sys.executable).parent


def _summary(d, *, scene, success, t=None, dp=0.004, da=0.02, replans=0, switches=1, moved=0, reason=None,
             controller_log=""):
    d.mkdir(parents=True)
    (d / "logs").mkdir()
    (d / "logs" / "controller.log").write_text(controller_log)
    s = {"scene": scene, "success": success, "reason": reason or ("goal_reached" if success else "time_limit"),
         "message": "m", "exit_code": 0 if success else 1, "time_to_goal_s": t, "sim_time_s": t or 90.0,
         "final_position_error_m": dp, "final_angle_error_rad": da, "replans": replans, "face_switches": switches,
         "obstacles_moved": moved, "plans_received": 1 + replans, "controller_phase": "retreat",
         "wall_time_s": 50.0, "recording": None, "node_logs": {"controller": str(d / "logs" / "controller.log")}}
    (d / "summary.json").write_text(json.dumps(s))


def test_rows_medians_maxima_and_failures(tmp_path):
    _summary(run_dir(tmp_path, "paper_scene0", 0), scene="paper_scene0", success=True, t=30.0, dp=0.002, da=0.01)
    _summary(run_dir(tmp_path, "paper_scene0", 1), scene="paper_scene0", success=True, t=40.0, dp=0.006, da=0.05,
             replans=2, moved=2)
    _summary(run_dir(tmp_path, "paper_scene0", 2), scene="paper_scene0", success=False, dp=0.3, da=2.0, replans=1,
             controller_log="[INFO] a\n[WARN] x: stale_perception\n[INFO] target not measured: pusher stopped\n")
    recs = [read_run("paper_scene0", n, run_dir(tmp_path, "paper_scene0", n)) for n in range(3)]
    (row,) = scene_rows(recs)
    assert (row["runs"], row["successes"]) == (3, 2)
    assert row["time_to_goal_s_median"] == 35.0  # over successes only
    assert math.isclose(row["position_error_mm_median"], 6.0) and math.isclose(row["position_error_mm_max"], 300.0)
    assert math.isclose(row["angle_error_deg_max"], math.degrees(2.0))
    assert math.isclose(row["replans_mean"], 1.0) and math.isclose(row["obstacles_moved_mean"], 2 / 3)
    assert row["failures"] == {"seed 2": "time_limit"}
    assert "stale_perception" in recs[2].detail and "pusher stopped" in recs[2].detail


def test_missing_summary_is_a_failed_run(tmp_path):
    d = run_dir(tmp_path, "ur5_tabletop", 3)
    d.mkdir(parents=True)
    rec = read_run("ur5_tabletop", 3, d, exit_code=4)
    assert not rec.success and rec.reason == "no_summary" and rec.exit_code == 4


def test_tabulate_writes_json_and_markdown_in_scene_order(tmp_path, capsys):
    _summary(run_dir(tmp_path, "ur5_tabletop", 0), scene="ur5_tabletop", success=True, t=21.0)
    _summary(run_dir(tmp_path, "paper_scene1", 0), scene="paper_scene1", success=False, reason="node_died: planner")
    assert main(["--scenes", "paper_scene1", "ur5_tabletop", "--seeds", "0", "--out", str(tmp_path),
                 "--tabulate"]) == 0
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert [r["scene"] for r in data["scenes"]] == ["paper_scene1", "ur5_tabletop"]
    md = (tmp_path / "sweep.md").read_text()
    assert "| paper_scene1 | 0/1 |" in md and "| ur5_tabletop | 1/1 | 21.0 |" in md and "node_died: planner × 1" in md
    assert md in capsys.readouterr().out
    assert (tmp_path / "sweep.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def test_bringup_command_passes_scene_seed_and_extra(tmp_path):
    argv = bringup_command("paper_scene2", 4, tmp_path, 90.0, ["--param", "x:y:=1"])
    i = argv.index("--scene")
    assert argv[i + 1] == "paper_scene2" and argv[argv.index("--seed") + 1] == "4"
    assert argv[argv.index("--time-limit") + 1] == "90" and argv[-2:] == ["--param", "x:y:=1"]


def _line(t, phase, dist, angle, replans=0):
    return f"sim t={t:7.2f} s  phase={phase:<8}  dist={dist} m  angle={angle} rad  replans={replans}  plans=1"


def test_stall_measured_only_while_the_target_stands_outside_planning():
    stuck = [_line(10.0, "push", "0.300", "0.40"), *(_line(15.0 + 5 * i, "approach", "0.323", "2.15", 1)
                                                     for i in range(8))]
    assert stalled_for(stuck) == 35.0  # 15 s .. 50 s: same phase, replans and pose
    moving = [_line(5.0 * i, "push", f"{0.3 - 0.01 * i:.3f}", "0.40") for i in range(10)]
    assert stalled_for(moving) == 0.0
    planning = [_line(5.0 * i, "planning", "0.323", "2.15") for i in range(10)]
    assert stalled_for(planning) == 0.0  # a long planning call is not a stall
    assert stalled_for(["[bringup] ready", _line(3.0, "idle", "  ?  ", " ? ")]) == 0.0


def _record(scene, seed, success, t=None, wall=80.0, reason=None):
    return RunRecord(scene=scene, seed=seed, out=f"runs/{scene}-seed{seed}", exit_code=0 if success else 1,
                     success=success, reason=reason or ("goal_reached" if success else "time_limit"), message="m",
                     time_to_goal_s=t, sim_time_s=t or 150.0, final_position_error_m=0.004,
                     final_angle_error_rad=0.02, replans=1, face_switches=2, obstacles_moved=1, plans_received=2,
                     controller_phase="retreat", wall_time_s=wall, recording_bytes=None)


def test_figure_is_a_png_from_run_records_with_a_failure(tmp_path):
    recs = [_record("paper_scene0", 0, True, 30.0), _record("paper_scene0", 1, True, 41.5),
            _record("paper_scene0", 2, True, 36.2), _record("ur5_tabletop", 0, True, 22.0),
            _record("ur5_tabletop", 1, False)]
    path = tmp_path / "sweep.png"
    write_figure(recs, path, ["paper_scene0", "ur5_tabletop"])
    assert path.read_bytes().startswith(b"\x89PNG\r\n\x1a\n") and path.stat().st_size > 20_000
    with Image.open(path) as im:
        assert im.size[0] > 800 and im.size[1] > 300
        pixels = np.asarray(im.convert("RGB")).reshape(-1, 3)
        assert len(np.unique(pixels, axis=0)) > 50  # drawn, not a blank canvas
    only_failures = tmp_path / "failed.png"
    write_figure([_record("paper_scene3", 20, False, reason="invalid_start")], only_failures)  # no box to draw
    assert only_failures.stat().st_size > 10_000


def test_progress_line_names_the_run_its_outcome_and_the_count():
    ok = progress_line(_record("paper_scene1", 7, True, 48.25, wall=131.4), 3, 12)
    assert ok == "[sweep] 3/12 done: paper_scene1 seed 7 ok, time to goal 48.2 sim s, wall 131 s (sim 48.2 s, exit 0)"
    bad = progress_line(_record("paper_scene3", 20, False, reason="stalled"), 12, 12)
    assert bad.startswith("[sweep] 12/12 done: paper_scene3 seed 20 FAILED stalled, time to goal – sim s, wall 80 s")


def test_console_script_help_from_the_venv():
    r = subprocess.run([str(BIN / "ca3p-sweep"), "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith("usage: ca3p-sweep")
    for option in ("--scenes", "--seeds", "--out", "--tabulate", "--stall", "sweep.png"):
        assert option in r.stdout, option


def test_a_local_run_gets_a_ros_domain_of_its_own_with_localhost_discovery(monkeypatch, tmp_path):
    import os

    from ca3p_bringup import sweep

    seen = []
    monkeypatch.setattr(sweep, "run_one", lambda **job: seen.append(job["env"]) or "record")
    jobs = [{"scene": "paper_scene0", "seed": s, "out": tmp_path} for s in (0, 1)]
    assert [rec for _where, rec in sweep._run_round(None, jobs, 0, 2)] == ["record", "record"]
    for env in seen:
        assert env["ROS_DOMAIN_ID"] != os.environ.get("ROS_DOMAIN_ID"), env["ROS_DOMAIN_ID"]
        assert int(env["ROS_DOMAIN_ID"]) in range(1, 102) and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
