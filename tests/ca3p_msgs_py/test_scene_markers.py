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
