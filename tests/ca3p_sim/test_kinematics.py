"""The UR5 model in pybullet against the DH model, and the rod tip's velocity tracking."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet
import pytest
from ca3p_msgs_py.scene_io import load_scene, shipped_scene_names
from sim_helpers import scene_with

from ca3p_sim import motion, reach, ur5


def test_dh_frames_match_a_hand_computed_pose():
    # q = 0: the arm stretched along base x; with the UR5 DH table the flange sits at
    # (a2 + a3, -(d4 + d6), d1 - d5)
    f = ur5.forward(np.zeros(6))
    assert np.allclose(f[:3, 3], [ur5.A[1] + ur5.A[2], -(ur5.D[3] + ur5.D[5]), ur5.D[0] - ur5.D[4]], atol=1e-12)


def test_pybullet_forward_kinematics_equal_the_dh_model(worlds):
    w = worlds(scene_with("paper_scene0"))
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(25):
        q = rng.uniform(-np.pi, np.pi, 6)
        for j, v in zip(w.joint_ids, q):
            w.pb.resetJointState(w.robot_id, j, float(v))
        flange = w.pb.getLinkState(w.robot_id, w.rod_link - 1, computeForwardKinematics=True)
        tip = w.pb.getLinkState(w.robot_id, w.tip_link, computeForwardKinematics=True)
        model = w.T_world_base @ ur5.forward(q)
        rot = np.array(pybullet.getMatrixFromQuaternion(flange[5])).reshape(3, 3)
        worst = max(worst, np.max(np.abs(np.array(flange[4]) - model[:3, 3])),
                    np.max(np.abs(np.array(tip[4]) - (model[:3, 3] + w.rod_length * model[:3, 2]))))
        assert np.allclose(rot, model[:3, :3], atol=1e-6)
    assert worst < 1e-6


def test_jacobian_matches_pybullet_calculate_jacobian_rotated_into_world(worlds):
    w = worlds(scene_with("paper_scene0"))
    q = np.array([2.0, -1.4, 1.7, -1.9, -1.5, 0.4])
    for j, v in zip(w.joint_ids, q):
        w.pb.resetJointState(w.robot_id, j, float(v))
    zeros = [0.0] * 6
    lin, ang = w.pb.calculateJacobian(w.robot_id, w.tip_link, [0.0, 0.0, 0.0], list(q), zeros, zeros)
    r = w.T_world_base[:3, :3]  # calculateJacobian answers in the base frame
    ours = motion.world_jacobian(q, w.rod_length, r)
    assert np.allclose(r @ np.array(lin), ours[:3], atol=1e-6)
    assert np.allclose(r @ np.array(ang), ours[3:], atol=1e-6)


def _distinct_workspaces():
    seen, out = set(), []
    for name in shipped_scene_names():
        s = load_scene(name)
        key = (s.workspace_x, s.workspace_y, s.robot_base_pose)
        if key not in seen:
            seen.add(key)
            out.append(name)
    return out


@pytest.mark.parametrize("name", _distinct_workspaces())
def test_tip_follows_a_velocity_profile_over_the_whole_workspace(worlds, name):
    """Corners of the workspace (5 mm in), its centre and the lift height, at up to 0.15 m/s."""
    scene = dataclasses.replace(load_scene(name), obstacles=())  # nothing in the way
    w = worlds(dataclasses.replace(scene, target=dataclasses.replace(scene.target, pose=(
        scene.workspace_x[1] + 0.3, scene.workspace_y[1] + 0.3, 0.0))))
    (x0, x1), (y0, y1) = scene.workspace_x, scene.workspace_y
    z_lo, z_hi = 0.02, max(b.height for b in scene.bodies) + reach.LIFT_CLEARANCE
    m = 0.005
    waypoints = [(x0 + m, y0 + m, z_lo), (x1 - m, y0 + m, z_lo), (x1 - m, y1 - m, z_lo), (x0 + m, y1 - m, z_lo),
                 (x0 + m, y1 - m, z_hi), (0.5 * (x0 + x1), 0.5 * (y0 + y1), z_hi), (x1 - m, y1 - m, z_lo),
                 (x0 + m, y0 + m, z_lo)]
    w.move_rod_to(waypoints[0])
    ref = np.array(waypoints[0], float)
    worst = 0.0
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        d = np.subtract(b, a)
        speed = 0.15 if abs(d[2]) < 1e-9 else 0.1
        steps = int(round(np.linalg.norm(d) / speed / w.dt))
        v = d / (steps * w.dt)
        w.set_pusher_velocity(v)
        for _ in range(steps):
            w.step()
            ref += v * w.dt
            worst = max(worst, float(np.linalg.norm(w.rod_tip() - ref)))
            assert np.all(np.abs(w.joint_velocities()) <= ur5.QD_MAX + 1e-6)
    assert worst < 1e-3
    assert np.linalg.norm(w.rod_tip() - waypoints[-1]) < 1e-3
    assert abs(w.rod_axis() @ np.array([0.0, 0.0, -1.0]) - 1.0) < 1e-6  # the rod stayed vertical


def test_joint_speed_limit_and_table_clearance(worlds):
    w = worlds(scene_with("paper_scene0"))
    w.move_rod_to((0.25, 0.25, 0.05))
    w.set_pusher_velocity((3.0, 0.0, 0.0))  # far beyond what 180 deg/s allows
    peak = 0.0
    for _ in range(24):
        w.step()
        peak = max(peak, float(np.max(np.abs(w.joint_velocities()))))
    assert peak <= np.pi * (1 + 1e-6) and peak > 0.9 * np.pi  # saturated, not exceeded
    w.move_rod_to((0.25, 0.25, 0.05))
    w.set_pusher_velocity((0.0, 0.0, -0.2))
    w.advance(1.0)
    tip = w.rod_tip()
    assert tip[2] >= w.limits.tip_z_min - 5e-4 and tip[2] < w.limits.tip_z_min + 2e-3


def test_unreachable_workspace_is_refused_naming_the_point():
    scene = dataclasses.replace(load_scene("paper_scene0"), workspace_x=(0.0, 1.2))
    with pytest.raises(reach.ReachError, match=r"rod-tip point \(1\.\d+, "):
        reach.check_reachable(scene, (0.275, -0.18, np.pi / 2), 0.25)


def test_reset_restores_the_initial_state(worlds):
    w = worlds(load_scene("paper_scene1"))
    initial = w.body_poses()
    tip0 = w.rod_tip()
    w.move_rod_to((0.25, 0.05 - 0.035 - 0.01, 0.02))
    w.set_pusher_velocity((0.0, 0.05, 0.0))
    w.advance(1.0)
    assert np.hypot(*np.subtract(w.body_poses()["target"][:2], initial["target"][:2])) > 0.02
    w.reset()
    assert np.allclose(w.rod_tip(), tip0, atol=1e-6)
    assert np.allclose(w.pusher_velocity, 0.0)
    for name, pose in initial.items():
        assert np.allclose(w.body_poses()[name], pose, atol=1e-6)
