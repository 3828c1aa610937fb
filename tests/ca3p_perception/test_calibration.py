"""The reference-marker set of tabletop.yaml and the camera format ca3p-calibrate writes (pure)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml
from ca3p_msgs_py.tabletop import CameraSpec, default_tabletop_path, load_tabletop
from ca3p_perception.calibration import camera_yaml, pose_difference
from ca3p_perception.pose import Camera, camera_pose_from_spec, project
from ca3p_perception.world_frame import reference_world_corners

TT = load_tabletop()


def test_shipped_reference_markers_lie_outside_the_workspace_and_inside_the_image():
    assert len(TT.references) >= 3 and all(not 1 <= r.id <= 49 for r in TT.references)
    cam = Camera(TT.camera.K, np.zeros(0), camera_pose_from_spec(TT.camera))
    for r in TT.references:
        quad = reference_world_corners(dataclasses.replace(r, size=r.size * 4 / 3))  # with the white quiet zone
        assert np.all((quad[:, 0] < 0.0) | (quad[:, 0] > 0.55) | (quad[:, 1] < 0.0)), r  # ur5_tabletop's 0..0.55
        px = project(cam, quad)
        assert np.all((px > 5) & (px < [TT.camera.width - 5, TT.camera.height - 5])), (r, px)


@pytest.mark.parametrize("edit, message", [
    (lambda a: a.update(references=[{"id": 7, "size": 0.05, "pose": [0, 0, 0]}]), "bodies' range 1-49"),
    (lambda a: a.update(references=[]), "at least one reference marker"),
    (lambda a: a.update(references=[{"id": 0, "size": 0.05, "pose": [0, 0, 0]}] * 2), "not unique"),
    (lambda a: a.update(references=[{"id": 0, "size": -1, "pose": [0, 0, 0]}]), "needs size > 0"),
])
def test_bad_reference_markers_are_refused_by_name(tmp_path, edit, message):
    doc = yaml.safe_load(default_tabletop_path().read_text())
    edit(doc["aruco"])
    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=message):
        load_tabletop(p)


def test_a_single_reference_of_older_files_still_loads(tmp_path):
    doc = yaml.safe_load(default_tabletop_path().read_text())
    del doc["aruco"]["references"]
    doc["aruco"]["reference"] = {"id": 0, "size": 0.05, "pose": [-0.06, 0.5, 0.0]}
    p = tmp_path / "old.yaml"
    p.write_text(yaml.safe_dump(doc))
    refs = load_tabletop(p).references
    assert [(r.id, r.size, r.pose) for r in refs] == [(0, 0.05, (-0.06, 0.5, 0.0))]


@pytest.mark.parametrize("roll", [0.0, 0.03, -0.4])
def test_camera_yaml_round_trips_a_rolled_camera(roll):
    spec = dataclasses.replace(TT.camera, position=np.array([0.3, 0.75, 0.7]), look_at=np.array([0.2, 0.2, 0.0]),
                               roll=roll)
    T = camera_pose_from_spec(spec)
    cam = camera_yaml(T, spec.K, spec.width, spec.height, spec.frame_id)
    back = CameraSpec(np.array(cam["position"]), np.array(cam["look_at"]), cam["width"], cam["height"], cam["fx"],
                      cam["fy"], cam["cx"], cam["cy"], cam["frame_id"], cam["roll"])
    dpos, drot = pose_difference(camera_pose_from_spec(back), T)
    assert dpos < 1e-3 and drot < 1e-3 and math.isclose(cam["roll"], roll, abs_tol=1e-6)
    assert abs(cam["look_at"][2]) < 1e-9  # the optical axis meets the table there
