"""The perception core on images rendered by ca3p_sim.world.SimWorld (pybullet), against its ground truth."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest
from ca3p_bringup.perception_bench import degraded, random_layout, rod_point
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.tabletop import ReferenceMarker, load_tabletop
from ca3p_perception.pipeline import PerceptionConfig, ScenePerception
from ca3p_perception.pose import camera_pose_from_spec
from ca3p_perception.world_frame import WorldFrameConfig

SimWorld = pytest.importorskip("ca3p_sim.world").SimWorld

TT = load_tabletop()
S = 1_000_000_000


def _core(scene, source="tabletop", tabletop=TT):
    core = ScenePerception(scene, PerceptionConfig.from_tabletop(
        tabletop, marker_thickness=0.0005, world=WorldFrameConfig(source=source)), tabletop)
    core.set_intrinsics(TT.camera.K)
    return core


def _gray(rgb):
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def _errors(res, truth):
    out = []
    for n, e in res.bodies.items():
        if e.seen_now:
            tx, ty, tth = truth[n]
            out.append((1e3 * math.hypot(e.pose[0] - tx, e.pose[1] - ty),
                        math.degrees(abs(math.remainder(e.pose[2] - tth, 2 * math.pi)))))
    return out


@pytest.fixture(scope="module")
def world3():
    scene = load_scene("paper_scene3")  # polygons, fixed and movable bodies
    with SimWorld(scene, TT, seed=0) as w:
        yield scene, w


def test_poses_within_bounds_on_clean_and_degraded_renders(world3):
    """The camera of tabletop.yaml on clean and degraded renders, and the world frame from the reference
    markers (one estimator across the layouts: a static camera) on the same degraded renders."""
    scene, w = world3
    rng = np.random.default_rng(7)
    cores = {"clean": _core(scene), "degraded": _core(scene), "markers": _core(scene, "reference")}
    errs = {k: [] for k in cores}
    visible_total, seen = 0, {k: 0 for k in cores}
    for k in range(12):
        poses = random_layout(scene, rng)
        for n, p in poses.items():
            w.set_body_pose(n, p)
        try:
            w.move_rod_to(rod_point(scene, poses, rng, TT.rod_radius), settle=False)
        except ValueError:
            pass
        truth = w.body_poses()
        rgb, seg = w.render()
        vis = w.marker_visibility(seg)
        visible = {b.name for b in scene.bodies if vis[b.marker_id] >= 0.98}
        visible_total += len(visible)
        images = {"clean": rgb, "degraded": degraded(rgb, rng, k)}
        for name, core in cores.items():
            img = images["clean" if name == "clean" else "degraded"]
            core.reset_tracks()
            res = core.process(_gray(img), (k + 1) * S)
            assert res.ok, res.status
            errs[name] += _errors(res, truth)
            seen[name] += len(visible & {n for n, e in res.bodies.items() if e.seen_now})
    for name, e in errs.items():
        e = np.array(e)
        assert len(e) >= 0.9 * visible_total
        assert e[:, 0].mean() < 1.0 and np.percentile(e[:, 0], 95) < 2.0, name  # mm
        assert e[:, 1].mean() < 0.5 and np.percentile(e[:, 1], 95) < 1.5, name  # deg
        assert seen[name] >= 0.97 * visible_total, name
    # the targets for the marker-based world frame on degraded renders (mean over the bodies)
    e = np.array(errs["markers"])
    assert e[:, 0].mean() <= 1.0 and e[:, 1].mean() <= 0.2, (e[:, 0].mean(), e[:, 1].mean())
    est, truth_T = cores["markers"].world.current(), camera_pose_from_spec(TT.camera)
    assert np.linalg.norm(est[:3, 3] - truth_T[:3, 3]) < 0.003  # m: the camera itself, 0.9 m from the table
    assert math.degrees(math.acos(min(1.0, (np.trace(est[:3, :3].T @ truth_T[:3, :3]) - 1) / 2))) < 0.1


def test_marker_hidden_by_the_rod_keeps_its_last_pose_and_stamp(world3):
    scene, w = world3
    w.reset()
    w.move_rod_to((0.25, -0.05, 0.12), settle=False)  # rod out of the way
    core = _core(scene)
    first = core.process(_gray(w.render()[0]), 1 * S)
    target = scene.target
    assert first.bodies[target.name].seen_now
    # hover the rod right above the target's marker: the sim's mask says it is hidden
    c = target.centroid_world(w.body_poses()[target.name])
    w.move_rod_to((c[0], c[1] - 0.004, target.height + 0.006), settle=False)
    rgb, seg = w.render()
    assert w.marker_visibility(seg)[target.marker_id] < 0.9
    second = core.process(_gray(rgb), 2 * S)
    est = second.bodies[target.name]
    assert target.name in second.hidden and not est.seen_now
    assert est.stamp_ns == 1 * S  # the stamp of its last measurement, not of this image
    assert est.pose == first.bodies[target.name].pose
    others = [n for n, e in second.bodies.items() if e.seen_now]
    assert others and all(second.bodies[n].stamp_ns == 2 * S for n in others)


def test_reference_frame_matches_ground_truth_and_missing_reference_is_a_status(world3):
    scene, w = world3
    w.reset()
    w.move_rod_to((0.25, -0.05, 0.12), settle=False)
    rgb = w.render()[0]
    truth = w.body_poses()
    core = _core(scene, "reference", TT)
    res = core.process(_gray(rgb), 1 * S)
    assert res.ok and res.reference_seen, res.status
    assert res.references_seen == sorted(TT.reference_ids), res.status  # all of them in view
    e = np.array(_errors(res, truth))
    assert e[:, 0].max() < 3.0 and e[:, 1].max() < 1.0  # mm, deg: one clean frame, no averaging

    # the perception believes the reference is somewhere the camera does not see
    lost = _core(scene, "reference", dataclasses.replace(TT, references=(ReferenceMarker(45, 0.05, (0.0, 0.0, 0.0)),)))
    res = lost.process(_gray(rgb), 1 * S)
    assert not res.ok and "no reference marker (45) in view" in res.status
    assert res.bodies == {} and sorted(res.missing) == sorted(b.name for b in scene.bodies)
    assert 0 in res.unknown_ids  # the marker with id 0 is now nobody's


def test_unknown_marker_ids_are_reported_and_skipped(world3):
    scene, w = world3
    w.reset()
    w.move_rod_to((0.25, -0.05, 0.12), settle=False)
    rgb = w.render()[0]
    dropped = scene.obstacles[-1]
    partial = dataclasses.replace(scene, obstacles=scene.obstacles[:-1])
    core = _core(partial)
    res = core.process(_gray(rgb), 1 * S)
    assert res.ok
    assert dropped.marker_id in res.unknown_ids and dropped.name not in res.bodies
    assert f"unknown ids [{dropped.marker_id}]" in res.status
    assert len(res.bodies) == len(partial.bodies)


def test_no_intrinsics_yet_is_a_status_not_a_crash():
    scene = load_scene("paper_scene0")
    core = ScenePerception(scene, PerceptionConfig.from_tabletop(TT, marker_thickness=0.0,  # the old default
                                                                 world=WorldFrameConfig(source="tabletop")), TT)
    res = core.process(np.zeros((480, 640), np.uint8), 5)
    assert not res.ok and "CameraInfo" in res.status
    core.set_intrinsics(TT.camera.K)
    res = core.process(np.zeros((480, 640), np.uint8), 6)  # a black frame: nothing seen, nothing known
    assert res.ok and res.bodies == {} and len(res.missing) == len(scene.bodies)
