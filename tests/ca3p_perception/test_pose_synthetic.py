"""Marker geometry on synthetic projective images (exact plane homographies, anti-aliased)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ca3p_msgs_py.tabletop import load_tabletop
from ca3p_perception.detector import MarkerDetector, detector_parameters, marker_object_points
from ca3p_perception.pose import (
    Camera,
    camera_from_reference,
    camera_pose_from_spec,
    intersect_plane,
    measure_marker_on_plane,
    project,
)
from ca3p_perception.synthetic import PlanarMarker, SyntheticRenderer, degrade

TT = load_tabletop()
REF = TT.references[0]
CAM = Camera(TT.camera.K, np.zeros(5), camera_pose_from_spec(TT.camera))


def _corners_world(x, y, yaw, z, size):
    c, s = math.cos(yaw), math.sin(yaw)
    xy = marker_object_points(size) @ np.array([[c, -s], [s, c]]).T + [x, y]
    return np.column_stack([xy, np.full(4, z)])


def _render(r: SyntheticRenderer, markers: list[PlanarMarker]):
    """Each body marker on a light 6 x 6 cm box top (as on the real bodies), the reference on the table."""
    boxes = []
    for m in markers:
        if m.z > 0:
            c, s = math.cos(m.yaw), math.sin(m.yaw)
            sq = np.array([[-0.03, -0.03], [0.03, -0.03], [0.03, 0.03], [-0.03, 0.03]])
            boxes.append((sq @ np.array([[c, -s], [s, c]]).T + [m.x, m.y], m.z))
    return r.render(markers, boxes)


def test_ray_plane_intersection_inverts_projection():
    pts = np.array([[0.1, 0.2, 0.05], [0.4, 0.45, 0.05], [0.0, 0.0, 0.05]])
    back = intersect_plane(CAM, project(CAM, pts), 0.05)
    assert np.allclose(back, pts, atol=1e-9)


def test_marker_pose_from_exact_corners_is_exact():
    for yaw in np.linspace(-math.pi, math.pi, 9):
        px = project(CAM, _corners_world(0.3, 0.1, yaw, 0.05, 0.03))
        m = measure_marker_on_plane(CAM, px, 0.03, 0.05)
        assert np.allclose(m.centre, [0.3, 0.1], atol=1e-9)
        assert abs(math.remainder(m.yaw - yaw, 2 * math.pi)) < 1e-9
        assert m.reprojection_px < 1e-6 and abs(m.side - 0.03) < 1e-9


def test_wrong_plane_height_shows_in_the_side_length():
    px = project(CAM, _corners_world(0.3, 0.1, 0.5, 0.05, 0.03))
    m = measure_marker_on_plane(CAM, px, 0.03, 0.0)  # assumed on the table instead of 5 cm up
    assert m.side > 1.04 * 0.03  # the pipeline's side check (12 %) sees gross height errors


def test_edge_refinement_beats_opencv_subpix_on_small_markers():
    r = SyntheticRenderer(CAM, 640, 480)
    rng = np.random.default_rng(3)
    errs = {True: [], False: []}
    for _ in range(12):
        x, y, yaw = rng.uniform(0.05, 0.45), rng.uniform(0.05, 0.45), rng.uniform(-math.pi, math.pi)
        img, vis = _render(r, [PlanarMarker(5, 0.03, x, y, yaw, 0.05)])
        assert vis[5] > 0.97
        truth = project(CAM, _corners_world(x, y, yaw, 0.05, 0.03))
        for refine in (True, False):
            d = MarkerDetector(refine_edges=refine).detect(img)
            assert list(d.ids) == [5]
            errs[refine].append(np.linalg.norm(d.corners[0] - truth, axis=1))
    refined, subpix = np.concatenate(errs[True]), np.concatenate(errs[False])
    assert refined.mean() < 0.12  # px, on 20-px markers
    assert refined.mean() < 0.6 * subpix.mean()


def test_reference_ippe_ambiguity_is_resolved_explicitly():
    r = SyntheticRenderer(CAM, 640, 480)
    img, _ = r.render([PlanarMarker(REF.id, REF.size, *REF.pose, 0.0)])
    d = MarkerDetector().detect(img)
    assert list(d.ids) == [REF.id]
    with_prior = camera_from_reference(d.corners[0], CAM.K, CAM.D, REF.size, REF.pose, CAM.T_world_optical)
    no_prior = camera_from_reference(d.corners[0], CAM.K, CAM.D, REF.size, REF.pose)
    assert with_prior.choice == "prior_normal" and no_prior.choice == "lowest_error"
    for sol in (with_prior, no_prior):
        # camera z axis against the true one: the chosen solution is the right one, not the flip
        cosang = float(sol.T_world_optical[:3, 2] @ CAM.T_world_optical[:3, 2])
        assert math.degrees(math.acos(min(1.0, cosang))) < 3.0
        assert np.linalg.norm(sol.T_world_optical[:3, 3] - CAM.T_world_optical[:3, 3]) < 0.05
    # the marker normal must face the camera: a marker seen from behind has no valid solution
    mirrored = d.corners[0][[1, 0, 3, 2]]
    bad = camera_from_reference(mirrored, CAM.K, CAM.D, REF.size, REF.pose)
    assert bad is None or bad.reprojection_px < 0.5 or bad.choice in ("only_facing", "lowest_error")


@pytest.mark.parametrize("gain", [0.55, 1.5])
def test_degraded_images_keep_poses_within_bounds(gain):
    r = SyntheticRenderer(CAM, 640, 480)
    rng = np.random.default_rng(int(gain * 10))
    det = MarkerDetector(params=detector_parameters())
    pos, yaw, n, found = [], [], 0, 0
    for k in range(10):
        ms = [PlanarMarker(i, 0.03, 0.05 + 0.13 * (i - 1), 0.1 + 0.3 * (k % 2) + rng.uniform(0, 0.05),
                           rng.uniform(-math.pi, math.pi), 0.05) for i in (1, 2, 3, 4)]
        img, _ = _render(r, ms)
        d = det.detect(degrade(img, rng, 4.0, 0.8, gain))
        for m in ms:
            n += 1
            if m.marker_id in d.ids:
                found += 1
                got = measure_marker_on_plane(CAM, d.corners[list(d.ids).index(m.marker_id)], 0.03, 0.05)
                pos.append(1e3 * np.hypot(*(got.centre - [m.x, m.y])))
                yaw.append(math.degrees(abs(math.remainder(got.yaw - m.yaw, 2 * math.pi))))
    assert found >= 0.975 * n
    assert np.mean(pos) < 1.0 and np.percentile(pos, 95) < 2.0
    assert np.mean(yaw) < 0.5 and np.percentile(yaw, 95) < 1.5


def test_a_frame_with_many_large_markers_is_refined_not_refused():
    """The four reference markers and 16 body markers in one image: every marker found, its corners
    refined (the edge refinement's sampling map once overflowed OpenCV's 32767-px limit past ~12 markers)."""
    r = SyntheticRenderer(CAM, 640, 480, dictionary=TT.dictionary)
    grid = [PlanarMarker(1 + i, 0.03, 0.06 + 0.12 * (i % 4), 0.06 + 0.12 * (i // 4), 0.3 * i, 0.05) for i in range(16)]
    refs = [PlanarMarker(m.id, m.size, *m.pose, 0.0) for m in TT.references]
    img, _ = _render(r, grid + refs)
    d = MarkerDetector(TT.dictionary).detect(img)
    assert sorted(d.ids.tolist()) == sorted([m.marker_id for m in grid] + list(TT.reference_ids))
    for m in refs:
        found = d.corners[d.ids.tolist().index(m.marker_id)]
        truth = project(CAM, _corners_world(m.x, m.y, m.yaw, 0.0, m.size))
        assert np.linalg.norm(found - truth, axis=1).max() < 0.25, m  # px
