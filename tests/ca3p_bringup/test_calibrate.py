"""``ca3p-calibrate`` on a real sim node's camera over DDS: the written camera pose is tabletop.yaml's."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")

pytestmark = pytest.mark.ros


def _calibrate(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ca3p_bringup.calibrate", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_calibrate_writes_the_sim_cameras_pose_and_refuses_bad_input(tmp_path):
    from ca3p_msgs_py.process import start_node
    from ca3p_msgs_py.tabletop import CameraSpec, default_tabletop_path, load_tabletop
    from ca3p_perception.calibration import pose_difference
    from ca3p_perception.pose import camera_pose_from_spec

    # nothing publishes yet: no CameraInfo within the timeout
    none = _calibrate("--out", str(tmp_path / "none.yaml"), "--frames", "3", "--timeout", "3")
    assert none.returncode == 2 and "no CameraInfo on camera/camera_info within 3 s" in none.stderr, none.stderr
    assert not (tmp_path / "none.yaml").exists()

    sim = start_node("ca3p-sim-node", name="sim", log_dir=tmp_path, ros_args=[
        "-p", "scene_file:=paper_scene0", "-p", "camera_rate:=10.0", "-p", "renderer:=tiny"])
    try:
        out = tmp_path / "camera.yaml"
        run = _calibrate("--out", str(out), "--frames", "10", "--timeout", "120")
        assert run.returncode == 0, run.stdout + run.stderr + sim.log_text()[-2000:]
        assert "mean reprojection error" in run.stdout
        cam = yaml.safe_load(out.read_text())["camera"]
        spec = CameraSpec(np.array(cam["position"]), np.array(cam["look_at"]), cam["width"], cam["height"],
                          cam["fx"], cam["fy"], cam["cx"], cam["cy"], cam["frame_id"], cam["roll"])
        truth = load_tabletop().camera
        dpos, drot = pose_difference(camera_pose_from_spec(spec), camera_pose_from_spec(truth))
        print(f"ca3p-calibrate vs tabletop.yaml's camera: {dpos:.2f} mm, {drot:.4f} deg\n{run.stdout}")
        assert dpos < 3.0 and drot < 0.2, (dpos, drot)  # mm, deg, the camera 0.92 m from the table
        assert abs(math.degrees(cam["roll"])) < 0.1 and abs(cam["look_at"][2]) < 1e-9
        assert (cam["width"], cam["height"], cam["fx"]) == (truth.width, truth.height, truth.fx)

        # markers the camera cannot see: no pose, exit 2 naming them
        doc = yaml.safe_load(default_tabletop_path().read_text())
        doc["aruco"]["references"] = [{"id": 60, "size": 0.05, "pose": [0.25, 0.25, 0.0]}]
        other = tmp_path / "tabletop_unseen.yaml"
        other.write_text(yaml.safe_dump(doc))
        bad = _calibrate("--out", str(tmp_path / "bad.yaml"), "--frames", "3", "--timeout", "120",
                         "--tabletop", str(other))
        assert bad.returncode == 2 and "none of the reference markers [60] was detected" in bad.stderr, bad.stderr
    finally:
        sim.stop()
