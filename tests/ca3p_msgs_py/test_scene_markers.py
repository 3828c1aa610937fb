"""Scene state ⇄ MarkerArray through CDR, decoded against the scene file template."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ca3p_msgs_py.codecs.scene_markers import markers_to_scene, scene_to_markers
from ca3p_msgs_py.codecs.time import time_to_ns
from ca3p_msgs_py.geometry import wrap_angle
from ca3p_msgs_py.testing import cdr_round_trip
from visualization_msgs.msg import Marker

from ca3p_msgs_py import names


def moved(scene):
    """The scene with every body shifted and turned (what perception would measure)."""
    return scene.with_poses({b.name: (b.pose[0] + 0.01 * (i + 1), b.pose[1] - 0.004 * i, b.pose[2] + 0.3 * i - 2.0)
                             for i, b in enumerate(scene.bodies)})


def test_every_body_round_trips_with_its_stamp_and_confidence(scene):
    measured = moved(scene)
    stamps = {b.name: 1_000_000_000 * (i + 3) + 17 for i, b in enumerate(scene.bodies)}
    conf = {b.name: 1.0 - 0.1 * i for i, b in enumerate(scene.bodies)}
    msg = cdr_round_trip(scene_to_markers(measured, stamps, conf))
    assert len(msg.markers) == len(scene.bodies)
    out = markers_to_scene(msg, scene)  # decoded against the file template (old poses)
    assert out.problems == [] and out.unknown_ids == []
    for b in measured.bodies:
        m = out.bodies[b.name]
        assert m.stamp_ns == stamps[b.name] and m.confidence == pytest.approx(conf[b.name], abs=1e-7)  # float32 alpha
        assert m.pose[:2] == pytest.approx(b.pose[:2], abs=1e-15)
        assert float(wrap_angle(m.pose[2] - b.pose[2])) == pytest.approx(0.0, abs=1e-12)
    back = out.apply(scene)
    assert back.target.pose[:2] == pytest.approx(measured.target.pose[:2])
    assert back.obstacles == tuple(o.with_pose(back.body(o.name).pose) for o in measured.obstacles)


def test_marker_fields_follow_the_contract(scene):
    msg = cdr_round_trip(scene_to_markers(scene, 5))
    for m, b in zip(msg.markers, scene.bodies, strict=True):
        assert (m.id, m.ns, m.text, m.action) == (b.marker_id, b.kind, b.name, Marker.ADD)
        assert m.ns in (names.NS_TARGET, names.NS_MOVABLE, names.NS_FIXED)
        assert m.header.frame_id == "world" and time_to_ns(m.header.stamp) == 5
        assert m.pose.position.z == pytest.approx(b.height / 2)
        assert (m.pose.orientation.z, m.pose.orientation.w) == pytest.approx(
            (math.sin(b.pose[2] / 2), math.cos(b.pose[2] / 2)))
        if b.shape.kind == "box":
            assert m.type == Marker.CUBE
            assert (m.scale.x, m.scale.y, m.scale.z) == pytest.approx((*b.shape.size, b.height))
        else:
            assert m.type == Marker.TRIANGLE_LIST and len(m.points) % 3 == 0
            pts = np.array([[p.x, p.y, p.z] for p in m.points])
            nv = len(b.shape.vertices)
            assert len(pts) == 3 * (2 * (nv - 2) + 2 * nv)  # top and bottom fans, two per side
            assert np.abs(pts[:, 2]).max() == pytest.approx(b.height / 2)
            # the triangles tile the footprint: the top ones add up to the polygon's area
            top = pts.reshape(-1, 3, 3)
            top = top[np.all(top[:, :, 2] > 0, axis=1)][:, :, :2]
            e1, e2 = top[:, 1] - top[:, 0], top[:, 2] - top[:, 0]
            areas = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
            assert np.all(areas > 0) and areas.sum() == pytest.approx(b.shape.area, rel=1e-12)


def test_never_measured_bodies_are_left_out(scene):
    only = {scene.target.name: 7, scene.obstacles[0].name: 9}
    out = markers_to_scene(cdr_round_trip(scene_to_markers(scene, only)), scene)
    assert set(out.bodies) == set(only)
    assert out.missing(scene) == [b.name for b in scene.obstacles[1:]]


def test_unknown_ids_and_bad_markers_are_reported_not_raised(scene):
    msg = scene_to_markers(scene, 1)
    stranger = Marker(id=42, ns="movable", action=Marker.ADD, text="stranger")
    stranger.header.frame_id = "world"
    stranger.pose.orientation.w = 1.0
    msg.markers.append(stranger)
    msg.markers[0].header.frame_id = "camera_optical_frame"
    msg.markers[1].pose.position.x = math.nan
    msg.markers.append(Marker(action=Marker.DELETEALL))
    out = markers_to_scene(cdr_round_trip(msg), scene)
    assert out.unknown_ids == [42]
    assert scene.target.name not in out.bodies and scene.obstacles[0].name not in out.bodies
    assert set(out.bodies) == {b.name for b in scene.obstacles[1:]}
    text = "\n".join(out.problems)
    assert "header.frame_id" in text and "position.x" in text and "42" in text


def test_confidence_outside_unit_interval_is_refused(scene):
    with pytest.raises(ValueError, match="confidence"):
        scene_to_markers(scene, 1, {scene.target.name: 1.5})


def test_a_marker_stamped_ahead_of_the_receivers_clock_is_refused(scene):
    """Seen: a target stamped in 2038, then silence, stayed fresh for ever. Beyond MAX_FUTURE_STAMP_S ahead of
    the receiver's clock a measurement is refused and reported; within it (clock jitter) it is taken."""
    from ca3p_msgs_py.codecs.scene_markers import MAX_FUTURE_STAMP_S

    now = 1_000 * 1_000_000_000
    ahead = now + int((MAX_FUTURE_STAMP_S + 0.01) * 1e9)
    near = now + int((MAX_FUTURE_STAMP_S - 0.01) * 1e9)
    year_2038 = 2_145_916_800 * 1_000_000_000
    stamps = {scene.target.name: year_2038, scene.obstacles[0].name: ahead, scene.obstacles[1].name: near}
    out = markers_to_scene(cdr_round_trip(scene_to_markers(scene, stamps)), scene, now_ns=now)
    assert set(out.bodies) == {scene.obstacles[1].name}
    text = "\n".join(out.problems)
    assert "header.stamp" in text and "ahead" in text and scene.target.name in text
    assert len(out.problems) == 2
    # without a clock (a recording read offline) the stamps are taken as they are
    assert set(markers_to_scene(scene_to_markers(scene, stamps), scene).bodies) == set(stamps)


@pytest.mark.parametrize("x", [-1e300, -1.2, 2.0, math.inf])
def test_a_pose_far_from_the_workspace_is_refused_with_a_message(scene, x):
    """Seen: a fixed block reported at -1e300 was accepted and silently left the plan."""
    from ca3p_msgs_py.codecs.scene_markers import MAX_WORKSPACE_DISTANCE_M

    (xl, xh) = scene.workspace_x
    assert x < xl - MAX_WORKSPACE_DISTANCE_M or x > xh + MAX_WORKSPACE_DISTANCE_M
    far = scene.obstacles[-1]
    msg = scene_to_markers(scene, 5)
    marker = next(m for m in msg.markers if m.id == far.marker_id)
    marker.pose.position.x = x
    out = markers_to_scene(cdr_round_trip(msg), scene)
    assert far.name not in out.bodies and set(out.bodies) == {b.name for b in scene.bodies} - {far.name}
    text = "\n".join(out.problems)
    assert "pose.position" in text and far.name in text


def test_a_pose_just_off_the_workspace_is_still_a_measurement(scene):
    """A body pushed over the edge (or the rod's reach beyond it) is up to a few cm out: kept."""
    msg = scene_to_markers(scene, 5)
    msg.markers[0].pose.position.x = scene.workspace_x[0] - 0.3
    msg.markers[0].pose.position.y = scene.workspace_y[1] + 0.3
    out = markers_to_scene(msg, scene)
    assert out.problems == [] and len(out.bodies) == len(scene.bodies)
