"""Frames to ``tf2_msgs/TFMessage`` (``ca3p_msgs_py.codecs.tf``) and the rotations under it (pure, no ROS graph)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ca3p_msgs_py.codecs.tf import (
    matrix_from_transform,
    scene_transforms,
    tf_message,
    transform_from_matrix,
    transform_from_planar,
)
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.testing import cdr_round_trip
from ca3p_msgs_py.transforms import matrix_from_quaternion, quaternion_from_matrix

from ca3p_msgs_py import names


def _random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def test_quaternion_and_matrix_round_trip_for_random_and_half_turn_rotations():
    rng = np.random.default_rng(3)
    rotations = [_random_rotation(rng) for _ in range(200)] + [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]
    for r in rotations:
        q = quaternion_from_matrix(r)
        assert math.isclose(np.linalg.norm(q), 1.0, abs_tol=1e-12)
        assert np.allclose(matrix_from_quaternion(q), r, atol=1e-12)
    assert np.allclose(matrix_from_quaternion((0.0, 0.0, 5.0, 5.0)), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)


def test_a_planar_pose_is_a_yaw_about_z_on_the_table_top():
    t = transform_from_planar("box_1", 1_500_000_000, (0.25, -0.1, math.pi / 2))
    assert (t.header.frame_id, t.child_frame_id) == (names.WORLD_FRAME, "box_1")
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (1, 500_000_000)
    assert np.allclose(matrix_from_transform(t), [[0, -1, 0, 0.25], [1, 0, 0, -0.1], [0, 0, 1, 0], [0, 0, 0, 1]])


def test_a_matrix_survives_the_wire():
    rng = np.random.default_rng(5)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = _random_rotation(rng), (0.1, -0.2, 0.9)
    msg = cdr_round_trip(tf_message([transform_from_matrix(names.CAMERA_OPTICAL_FRAME, 7, T)]))
    (t,) = msg.transforms
    assert t.child_frame_id == names.CAMERA_OPTICAL_FRAME and np.allclose(matrix_from_transform(t), T, atol=1e-12)


def test_scene_transforms_one_per_body_or_only_those_stamped():
    scene = load_scene("paper_scene3")
    every = scene_transforms(scene, 42, names.ground_truth_frame)
    assert [t.child_frame_id for t in every] == [f"sim/{b.name}" for b in scene.bodies]
    for t, b in zip(every, scene.bodies):
        T = matrix_from_transform(t)
        assert (T[0, 3], T[1, 3], T[2, 3]) == pytest.approx((b.pose[0], b.pose[1], 0.0), abs=1e-15)
        assert math.remainder(math.atan2(T[1, 0], T[0, 0]) - b.pose[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    some = scene_transforms(scene, {scene.target.name: 5, scene.bodies[-1].name: 9})
    assert [(t.child_frame_id, t.header.stamp.nanosec) for t in some] == [
        (scene.target.name, 5), (scene.bodies[-1].name, 9)]
