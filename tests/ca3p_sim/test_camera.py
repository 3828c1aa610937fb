"""The rendered image against the pinhole model that CameraInfo publishes, and marker visibility."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from ca3p_msgs_py.scene_io import load_scene
from ca3p_sim.world import split_seg
from sim_helpers import scene_with

from ca3p_sim import markers


def _renderers():
    import pkgutil

    return ["tiny", "egl"] if pkgutil.get_loader("eglRenderer") is not None else ["tiny"]


def _polygon_centroid(uv: np.ndarray) -> np.ndarray:
    x, y = uv[:, 0], uv[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    a = c.sum() / 2
    return np.array([((x + xn) * c).sum() / (6 * a), ((y + yn) * c).sum() / (6 * a)])


@pytest.mark.parametrize("renderer", _renderers())
def test_marker_pixels_sit_where_camera_info_projects_them(worlds, renderer):
    w = worlds(load_scene("paper_scene1"), renderer=renderer)
    assert w.renderer == renderer
    info = w.camera.camera_info_fields()
    k = np.array(info["k"]).reshape(3, 3)
    rgb, seg = w.render()
    assert rgb.shape == (info["height"], info["width"], 3) and rgb.dtype == np.uint8
    body, _ = split_seg(seg)
    errors = []
    for mid, uid in w.marker_ids.items():
        pos, orn = w.pb.getBasePositionAndOrientation(uid)
        r = np.array(w.pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        quad = markers.marker_corners_local(markers.quad_side(w.marker_size[mid])) @ r.T + np.asarray(pos)
        pc = w.camera.to_optical(quad)  # project with CameraInfo's K only
        uv = (pc @ k.T)[:, :2] / pc[:, 2:3]
        if np.any(uv < 2) or np.any(uv[:, 0] > w.camera.width - 3) or np.any(uv[:, 1] > w.camera.height - 3):
            continue  # clipped by the image border
        vs, us = np.nonzero(body == uid)
        errors.append(np.array([us.mean(), vs.mean()]) - _polygon_centroid(uv))
    errors = np.array(errors)
    assert len(errors) >= 6
    assert np.max(np.abs(errors)) < 0.5  # px
    assert np.max(np.abs(errors.mean(axis=0))) < 0.15  # no half-pixel bias


@pytest.mark.parametrize("renderer", _renderers())
def test_aruco_detector_finds_every_body_marker_at_its_projected_corners(worlds, renderer):
    w = worlds(load_scene("paper_scene1"), renderer=renderer)
    rgb, _ = w.render()
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(markers.dictionary("DICT_4X4_50"), params)
    corners, ids, _ = det.detectMarkers(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    found = {int(i): c.reshape(4, 2) for c, i in zip(corners, np.ravel(ids))}
    assert {b.marker_id for b in w.scene.bodies} <= set(found)
    for mid, c in found.items():
        err = np.linalg.norm(c - w.camera.project(w.marker_corners_world(mid)), axis=1)
        assert np.mean(err) < 1.0  # px: corner order and placement agree (detector noise included)


def test_resolution_change_scales_the_intrinsics(worlds):
    w = worlds(scene_with("paper_scene0"), width=320, height=240)
    rgb, seg = w.render()
    assert rgb.shape == (240, 320, 3) and seg.shape == (240, 320)
    full = worlds(scene_with("paper_scene0"))
    p = np.array([[0.25, 0.25, 0.0], [0.1, 0.4, 0.05]])
    assert np.allclose((full.camera.project(p) + 0.5) / 2.0 - 0.5, w.camera.project(p), atol=1e-9)


@pytest.mark.parametrize("name", ["paper_scene0", "ur5_tabletop"])
def test_target_marker_stays_visible_while_the_rod_pushes_it_across(worlds, name):
    base = load_scene(name)
    scene = dataclasses.replace(base, obstacles=())
    w = worlds(scene)
    x, y, _ = scene.target.pose
    half = 0.5 * scene.target.shape.size[0]  # target yaw pi/2: its body x runs along world y
    w.move_rod_to((x, y - half - 0.0075 - 0.003, 0.02))
    w.set_pusher_velocity((0.0, 0.1, 0.0))
    fractions, y_end = [], scene.goal.pose[1]
    while w.body_poses()["target"][1] < y_end:
        w.advance(0.1)
        _, seg = w.render()
        fractions.append(w.marker_visibility(seg)[scene.target.marker_id])
        assert len(fractions) < 80, "the push did not get across"
    fractions = np.array(fractions)
    assert w.body_poses()["target"][1] - y > 0.3  # it did cross the workspace
    assert np.mean(fractions > 0.95) >= 0.8
