"""The simulated push against the quasi-static model of ca3p_msgs_py.mechanics.

The rod pushes the paper's target box (0.07 x 0.12 m, 1 kg, mu = 0.3 everywhere) on its back
face at 0.05 m/s in world +y; every 0.1 s the model predicts the body twist from the measured
contact offset and pose, and the sums of measured and predicted motion are compared.
"""

from __future__ import annotations

import numpy as np
import pytest
from ca3p_msgs_py.mechanics import ROD_RADIUS, PushedBody
from ca3p_sim.world import PUSH_TIP_Z
from sim_helpers import rot, scene_with

PUSH_SPEED = 0.05  # m/s
TIP_Z = PUSH_TIP_Z  # m: the rod's contact band (tip + 20 mm) straddles the boxes' mid height
FACE = 2  # body -x: the target (yaw pi/2) is pushed towards world +y


def _push(world, body_name: str, pushed: PushedBody, offset: float, windows: int = 12, dt: float = 0.1):
    """Push ``body_name`` on FACE at ``offset``; returns (measured, predicted) centroid motion sums
    (dx, dy, dtheta) and the mean rod contact force (N)."""
    f = pushed.faces[FACE]
    x, y, th = world.body_poses()[body_name]
    start = np.array([x, y]) + rot(th) @ (pushed.centroid + f.midpoint + offset * f.tangent
                                          - (ROD_RADIUS + 0.003) * f.normal_in)
    world.move_rod_to((start[0], start[1], TIP_Z))
    v = np.array([0.0, PUSH_SPEED, 0.0])
    world.set_pusher_velocity(v)
    world.advance(0.4)  # contact made, transient over
    meas, pred, force = np.zeros(3), np.zeros(3), []
    uid = world.body_ids[body_name]
    for _ in range(windows):
        c0 = pushed.centroid_pose(np.array(world.body_poses()[body_name]))
        r = rot(c0[2])
        s = float((r.T @ (world.rod_tip()[:2] - c0[:2]) - f.midpoint) @ f.tangent)
        fn, ft, _, _ = pushed.input_for_pusher_velocity(FACE, s, r.T @ v[:2])
        xi = pushed.twist(FACE, s, fn, ft)
        world.advance(dt)
        c1 = pushed.centroid_pose(np.array(world.body_poses()[body_name]))
        meas += c1 - c0
        pred += np.r_[r @ xi[:2], xi[2]] * dt
        force.append(sum(c[9] for c in world.pb.getContactPoints(world.robot_id, uid)))
    return meas, pred, float(np.mean(force))


def _angle_deg(a, b) -> float:
    return abs(float(np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))))


@pytest.mark.parametrize("offset", [0.0, 0.02, 0.03])
def test_push_matches_the_limit_surface_model(worlds, offset):
    scene = scene_with("paper_scene0")
    w = worlds(scene)
    pushed = PushedBody.target_of(scene)
    meas, pred, force = _push(w, "target", pushed, offset)
    assert np.hypot(*meas[:2]) > 0.025  # m over 1.2 s: it did move with the rod
    assert _angle_deg(meas[:2], pred[:2]) < 5.0
    if offset == 0.0:
        assert abs(meas[2]) < 0.03  # rad over 1.2 s: a centre push hardly turns the box
        # sticking centre push: the rod carries the whole table friction mu m g
        assert force == pytest.approx(0.3 * scene.target.mass * 9.81, rel=0.15)
    else:
        assert meas[2] == pytest.approx(pred[2], rel=0.15)


def test_twice_the_mass_moves_alike_with_twice_the_force(worlds):
    light = scene_with("paper_scene0")
    heavy = scene_with("paper_scene0", mass=2.0)
    out = {}
    for scene in (light, heavy):
        w = worlds(scene)
        pushed = PushedBody.from_body(scene.target, 1.0, scene.friction.pusher_slider)
        assert pushed.scale == pytest.approx(1.0 / scene.target.mass)
        out[scene.target.mass] = _push(w, "target", pushed, 0.02)
    (m1, _, f1), (m2, p2, f2) = out[1.0], out[2.0]
    # the limit surface scales with the mass: the same motion for the same pusher velocity ...
    assert _angle_deg(m2[:2], p2[:2]) < 5.0
    assert m2[2] == pytest.approx(p2[2], rel=0.15)
    assert m2[2] == pytest.approx(m1[2], rel=0.15)
    # ... needs twice the force
    assert f2 / f1 == pytest.approx(2.0, rel=0.15)


@pytest.mark.parametrize("kind", ["fixed", "movable"])
def test_fixed_obstacle_does_not_move(worlds, kind):
    import dataclasses

    from ca3p_msgs_py.scene import Body, Shape

    base = scene_with("paper_scene0")
    # a 6 cm cube 5 mm in front of the target's leading face (target: y 0.05, half length 0.035)
    cube = Body("cube", kind, Shape.box(0.06, 0.06), (0.25, 0.05 + 0.035 + 0.005 + 0.03, 0.0), 5, 0.05, 1.0)
    scene = dataclasses.replace(base, obstacles=(cube,))
    w = worlds(scene)
    start = w.body_poses()["cube"]
    w.move_rod_to((0.25, 0.05 - 0.035 - ROD_RADIUS - 0.003, TIP_Z))
    w.set_pusher_velocity((0.0, PUSH_SPEED, 0.0))
    w.advance(1.5)
    end = w.body_poses()["cube"]
    moved = np.hypot(end[0] - start[0], end[1] - start[1])
    target_y = w.body_poses()["target"][1]
    if kind == "fixed":
        assert moved < 1e-9 and abs(end[2] - start[2]) < 1e-9
        assert target_y < 0.05 + 0.005 + 0.002  # the target stopped at the cube
        assert w.rod_tip()[1] < 0.05 - 0.035 - ROD_RADIUS + 0.005 + 0.003  # so did the rod
    else:
        assert moved > 0.04  # the same push moves a movable cube (the check above can fail)


def test_friction_coefficients_multiply_to_the_scene_pairs(worlds):
    from ca3p_sim.bodies import FrictionCoefficients

    scene = scene_with("paper_scene0")
    c = FrictionCoefficients.from_scene(scene.friction)
    assert c.body * c.body == pytest.approx(scene.friction.slider_obstacle)
    assert c.body * c.table == pytest.approx(scene.friction.object_table)
    assert c.body * c.rod == pytest.approx(scene.friction.pusher_slider)
    # physics: a sliding box decelerates at mu_object_table * g
    w = worlds(scene)
    uid = w.body_ids["target"]
    w.pb.resetBaseVelocity(uid, [0.0, 0.6, 0.0], [0.0, 0.0, 0.0])
    w.step(2)
    v0 = w.pb.getBaseVelocity(uid)[0][1]
    w.advance(0.1)
    v1 = w.pb.getBaseVelocity(uid)[0][1]
    assert (v0 - v1) / 0.1 == pytest.approx(scene.friction.object_table * 9.81, rel=0.1)


@pytest.mark.parametrize("table_y_max", [0.80, 0.20])
def test_a_body_pushed_past_the_table_edge_falls_to_the_floor(worlds, table_y_max):
    """The sim's table top ends where ``tabletop.yaml``'s ``world.table`` says: the target pushed 0.25 m along +y
    stays on the shipped table (to y = 0.80) and falls to the floor from one that ends at y = 0.20."""
    import dataclasses

    from ca3p_msgs_py.tabletop import load_tabletop
    from ca3p_sim.world import TABLE_HEIGHT

    tabletop = dataclasses.replace(load_tabletop(), table_y=(-0.35, table_y_max))
    scene = scene_with("paper_scene0")
    w = worlds(scene, tabletop=tabletop)
    uid = w.body_ids["target"]
    z0 = w.pb.getBasePositionAndOrientation(uid)[0][2]
    w.move_rod_to((0.25, 0.05 - 0.035 - ROD_RADIUS - 0.003, TIP_Z))
    w.set_pusher_velocity((0.0, 0.1, 0.0))
    w.advance(2.5)
    w.set_pusher_velocity((0.0, 0.0, 0.0))
    w.advance(1.0)
    z = w.pb.getBasePositionAndOrientation(uid)[0][2]
    if table_y_max > 0.5:
        assert z == pytest.approx(z0, abs=2e-3) and w.body_poses()["target"][1] > 0.25
    else:
        assert -TABLE_HEIGHT < z < -TABLE_HEIGHT + 0.1  # fell off and lies on the floor
