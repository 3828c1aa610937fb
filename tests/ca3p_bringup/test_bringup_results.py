"""Results (summary.json, paths.png, camera.gif) and the bringup's command line, pure: no ROS graph."""

import json
import math
import sys

import numpy as np
import pytest
from ca3p_bringup import bringup as bringup_main
from ca3p_bringup import bringup_config as bc
from ca3p_bringup.results import FrameSampler, downscale, plot_paths, write_gif, write_summary
from ca3p_msgs_py.scene_io import load_scene
from PIL import Image

SCENE = load_scene("ur5_tabletop")


def test_summary_json_is_strict(tmp_path):
    path = write_summary(tmp_path / "a" / "summary.json",
                         {"err": math.nan, "inf": math.inf, "v": np.float64(0.25), "n": np.int64(3),
                          "poses": {"target": (0.1, 0.2, 0.3)}, "arr": np.arange(3), "p": tmp_path})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    d = json.loads(text)
    assert d == {"err": None, "inf": None, "v": 0.25, "n": 3, "poses": {"target": [0.1, 0.2, 0.3]},
                 "arr": [0, 1, 2], "p": str(tmp_path)}


def _colour_pixels(path, rgb, tol=12) -> int:
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return int(np.all(np.abs(img - np.array(rgb)) <= tol, axis=2).sum())


def test_paths_png_draws_executed_and_planned(tmp_path):
    x0, y0, _ = SCENE.target.pose
    gx, gy, _ = SCENE.goal.pose
    s = np.linspace(0.0, 1.0, 50)
    executed = [(float(k), x0 + (gx - x0) * v, y0 + (gy - y0) * v, 0.0) for k, v in enumerate(s)]
    plan = [(x0 - 0.05 * math.sin(math.pi * v), y0 + (gy - y0) * v, 0.0) for v in s]
    bare = plot_paths(SCENE, tmp_path / "bare.png")
    full = plot_paths(SCENE, tmp_path / "paths.png", executed, [plan[:10], plan], {"cylinder": (0.3, 0.25, 0.0)})
    with Image.open(full) as im:
        assert im.format == "PNG" and im.size == (720, 720)
    red, blue = (0xD6, 0x27, 0x28), (0x1F, 0x77, 0xB4)
    # the executed line is solid red and the plans dashed blue: both add many pixels of their colour
    assert _colour_pixels(full, red) > _colour_pixels(bare, red) + 200
    assert _colour_pixels(full, blue) > _colour_pixels(bare, blue) + 100


def test_frame_sampler_keeps_the_whole_run_in_at_most_max_frames():
    fs = FrameSampler(period_s=0.1, max_frames=60, width=160)
    frame = np.zeros((480, 640, 3), np.uint8)
    frame[:, 320:] = 255
    t, offered = 0.0, 0
    while t < 30.0:
        if fs.due(t):
            fs.add(t, frame)
            offered += 1
        t = round(t + 1 / 30, 9)  # 30 Hz camera
    assert 30 <= len(fs.frames) <= 60 and offered > 60
    assert fs.times[0] == 0.0 and fs.times[-1] > 25.0  # spans the run
    assert fs.period_s == pytest.approx(0.8)  # 0.1 s doubled three times: 300 -> 150 -> 75 -> 38 frames
    assert fs.frames[0].shape == (120, 160, 3) and fs.frames[0][0, 0, 0] == 0 and fs.frames[0][0, 100, 0] == 255
    assert all(b - a >= 0.1 - 1e-9 for a, b in zip(fs.times, fs.times[1:]))


def test_downscale_and_bad_frames():
    assert downscale(np.zeros((480, 641, 3), np.uint8), 160).shape == (96, 129, 3)  # stride 5
    assert downscale(np.zeros((100, 100, 3), np.uint8), 160).shape == (100, 100, 3)
    with pytest.raises(ValueError, match="shape"):
        downscale(np.zeros((10, 10)), 160)
    with pytest.raises(ValueError, match="max_frames"):
        FrameSampler(max_frames=1)


def test_gif_round_trip(tmp_path):
    colours = [(255, 0, 0), (0, 255, 0), (0, 0, 255)]
    frames = [np.full((30, 40, 3), c, np.uint8) for c in colours]
    path = write_gif(frames, tmp_path / "camera.gif", frame_s=0.1)
    with Image.open(path) as im:
        assert im.format == "GIF" and im.size == (40, 30) and im.n_frames == 3
        assert im.info["duration"] == 100
        for k, c in enumerate(colours):
            im.seek(k)
            assert np.allclose(np.asarray(im.convert("RGB"))[15, 20], c, atol=8)
    assert write_gif([], tmp_path / "none.gif") is None and not (tmp_path / "none.gif").exists()


# ---------------------------------------------------------------- command line and configuration
def test_defaults_and_out_folder(tmp_path):
    cfg = bc.parse_command_line([], now=0.0)
    assert cfg.nodes == ["sim", "perception", "planner", "controller"] and cfg.scene == "ur5_tabletop"
    assert str(cfg.out) == "runs/ur5_tabletop-19700101T000000Z" and cfg.record == cfg.out / "run.mcap"
    cfg = bc.parse_command_line(["--no-record", "--nodes", "sim,planner", "--out", str(tmp_path), "--seed", "4"])
    assert cfg.record is None and cfg.nodes == ["sim", "planner"] and cfg.seed == 4
    cfg = bc.parse_command_line(["--record", "x.mcap", "--out", str(tmp_path)])
    assert cfg.record == tmp_path / "x.mcap"


@pytest.mark.parametrize("argv, match", [
    (["--nodes", "sim,camera"], "unknown node"),
    (["--nodes", "sim,sim"], "twice"),
    (["--time-limit", "0"], "time-limit"),
    (["--rtf", "-1"], "rtf"),
    (["--scene", "/nonexistent/scene.json"], "no such file"),
    (["--param", "planner:time_limit=3"], "NODE:NAME:=VALUE"),
    (["--param", "robot:speed:=3"], "unknown node"),
    (["--param", "planner:time_limit:=20"], "expected a float, got 20 .*decimal point"),
    (["--param", "planner:time_limt:=20.0"], "ca3p_planner has no parameter 'time_limt'"),
    (["--param", "planner:time_limit:=-1.0"], "time_limit: -1.0 is below 0.1 s"),
    (["--param", "perception:world_frame_source:=somewhere"], "is not one of"),
    (["--param", "sim:lockstep:="], "no value"),
])
def test_bad_command_lines(argv, match):
    with pytest.raises(bc.BringupError, match=match):
        bc.parse_command_line(argv)


def test_node_launch_parameters_and_overrides(tmp_path):
    cfg = bc.parse_command_line(["--out", str(tmp_path), "--rtf", "2", "--camera-rate", "0", "--seed", "7",
                                 "--param", "ca3p_sim:lockstep:=true", "--param", "sim:real_time_factor:=3.0",
                                 "--param", "planner:time_limit:=20.0"])
    sim = bc.node_launch(cfg, "sim")
    args = sim.ros_args
    assert args[:2] == ["--params-file", str(sim.params_file)] and sim.params_file.name == "sim.yaml"
    p = [args[i + 1] for i, a in enumerate(args) if a == "-p"]
    assert p == ["scene_file:=ur5_tabletop", "seed:=7", "real_time_factor:=2.0", "camera_rate:=0.0", "lockstep:=true",
                 "real_time_factor:=3.0"]  # overrides last: they win
    planner = bc.node_launch(cfg, "planner")
    pp = [planner.ros_args[i + 1] for i, a in enumerate(planner.ros_args) if a == "-p"]
    assert pp == ["scene_file:=ur5_tabletop", "seed:=7", "use_sim_time:=true", "time_limit:=20.0"]
    assert bc.ready_requirements(cfg, "sim")["publishes"] == ["/clock", "/sim/scene/ground_truth"]  # no camera
    assert bc.ready_requirements(cfg, "planner")["services"] == ["/plan"]
    no_sim = bc.parse_command_line(["--out", str(tmp_path), "--nodes", "planner"])
    assert "use_sim_time:=true" not in bc.node_launch(no_sim, "planner").ros_args


def test_perception_takes_the_sims_camera_with_the_sim_and_the_markers_without(tmp_path):
    def p_args(argv):
        launch = bc.node_launch(bc.parse_command_line(["--out", str(tmp_path)] + argv), "perception")
        return [launch.ros_args[i + 1] for i, a in enumerate(launch.ros_args) if a == "-p"]

    assert "world_frame_source:=tabletop" in p_args([])  # the sim renders with tabletop.yaml's camera
    assert not any(a.startswith("world_frame_source") for a in p_args(["--nodes", "perception,planner"]))
    over = p_args(["--param", "perception:world_frame_source:=reference"])
    assert over.index("world_frame_source:=reference") > over.index("world_frame_source:=tabletop")  # override wins


def test_missing_node_executable():
    spec = bc.NodeSpec(key="controller", package="nope", executable="no-such-node-xyz", module="no_such_module_xyz",
                       node_name="x")
    with pytest.raises(bc.BringupError, match="no-such-node-xyz"):
        bc.node_command(spec)
    spec.module = "json"  # any importable module runs as python -m
    assert bc.node_command(spec) == [sys.executable, "-m", "json"]


def test_main_bad_scene_exits_2_before_starting_anything(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "ca3p-scene/1"}')
    assert bringup_main.main(["--scene", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "error" in capsys.readouterr().err and not (tmp_path / "o").exists()
    assert bringup_main.main(["--scene", "no_such_scene", "--out", str(tmp_path / "o")]) == 2


def test_format_summary_and_log_tail(tmp_path):
    from ca3p_bringup.results import format_summary, log_tail
    from ca3p_bringup.run_monitor import RunMonitor

    mon = RunMonitor(SCENE, time_limit_s=30.0)
    mon.start(0.0)
    mon.on_poses(12.5, {"target": SCENE.goal.pose})
    mon.on_controller(12.5, {"phase": "done", "result": "success", "replans": 2, "face_switches": 1})
    assert mon.update(12.5).success
    (tmp_path / "run.mcap").write_bytes(b"x")
    write_summary(tmp_path / "summary.json", {})
    s = mon.summary(wall_time_s=40.0, recording=str(tmp_path / "run.mcap"), time_source="sim")
    text = format_summary(s, tmp_path)
    assert "success (goal_reached), exit 0" in text and "time to goal 12.5 s (sim time)" in text
    assert "replans 2, face switches 1" in text and "summary.json, run.mcap, logs/" in text
    log = tmp_path / "n.log"
    log.write_text("\n".join(f"line {k}" for k in range(40)))
    assert log_tail(log, 3).splitlines() == ["    line 37", "    line 38", "    line 39"]
    assert log_tail(tmp_path / "missing.log") == ""


def test_override_values_are_read_as_rcl_reads_them():
    """``ros_value`` against rclpy itself: the type rcl gives each ``-p`` text is the one the check sees."""
    rclpy = pytest.importorskip("rclpy")
    from rclpy.context import Context
    from rclpy.node import Node

    texts = {"i": "20", "f": "20.0", "e": "1e3", "b": "yes", "c": "Off", "s": "abc", "q": "'1'", "n": "-3"}
    context = Context()
    rclpy.init(args=["--ros-args", *[a for k, t in texts.items() for a in ("-p", f"{k}:={t}")]], context=context)
    try:
        node = Node("override_types", context=context, allow_undeclared_parameters=True,
                    automatically_declare_parameters_from_overrides=True)
        for name, text in texts.items():
            got = node.get_parameter(name).value
            assert bc.ros_value(text) == got and type(bc.ros_value(text)) is type(got), (text, got)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)

