"""Quasi-static pusher-slider mechanics checked against hand-derived physics (docs/paper_notes.md#pushing-mechanics)."""

import math

import numpy as np
import pytest
from ca3p_msgs_py.geometry import box_vertices
from ca3p_msgs_py.scene import MOVABLE, TARGET, Body, Shape

from ca3p_msgs_py import mechanics as m

BACK = 2  # the box's -x face: pushing on it drives the slider along +body x


def box_body(a=0.07, b=0.12, mass=0.5, kind=TARGET, vertices=None, pose=(0.0, 0.0, 0.0)):
    shape = Shape.box(a, b) if vertices is None else Shape.polygon(vertices)
    return Body("b", kind, shape, pose, 1, 0.05, mass)


@pytest.fixture
def slider():
    return m.PushedBody.from_body(box_body(), target_mass=0.5, mu=0.3)


def test_faces_of_a_box(slider):
    back = slider.faces[BACK]
    assert back.midpoint == pytest.approx([-0.035, 0.0])
    assert back.tangent == pytest.approx([0.0, -1.0])
    assert back.normal_in == pytest.approx([1.0, 0.0])
    assert back.half_length == pytest.approx(0.06)
    assert slider.faces[1].normal_in == pytest.approx([0.0, -1.0])  # +y face pushes towards -y
    assert 1.0 / slider.c**2 == pytest.approx(726.1, abs=0.1)
    assert slider.A == pytest.approx(np.diag([1.0, 1.0, 726.1]), rel=1e-4)


def test_centred_back_push_translates_straight(slider):
    pose = np.array([0.25, 0.05, math.pi / 2])
    new, s = slider.rollout(pose, BACK, 0.0, 0.2, 0.0, 0.0)
    # body +x is world +y at theta = pi/2: 0.2 m/s for 0.05 s = 10 mm
    assert new == pytest.approx([0.25, 0.06, math.pi / 2], abs=1e-12)
    assert s == 0.0
    assert slider.twist(BACK, 0.0, 0.2, 0.0) == pytest.approx([0.2, 0.0, 0.0])


def test_off_centre_push_turns_clockwise(slider):
    # s = -0.03 on the back face (tangent -y) is the contact at body y = +0.03: a push along +x there
    # has torque p x f = -0.03 * 0.2 < 0, so the slider turns clockwise.
    assert slider.contact_point(BACK, -0.03) == pytest.approx([-0.035, 0.03])
    xi = slider.twist(BACK, -0.03, 0.2, 0.0)
    assert xi == pytest.approx([0.2, 0.0, -0.03 * 0.2 / slider.c**2])
    new, _ = slider.rollout([0.0, 0.0, 0.0], BACK, -0.03, 0.2, 0.0, 0.0)
    assert new[2] < -0.1  # about -0.2 rad in one step
    assert new[0] > 0.0


def test_twist_matches_q_b_formula_inside_cone(slider):
    s = np.array([-0.04, -0.01, 0.0, 0.02, 0.05])
    q = slider.face_frame_point(BACK, s)  # the back face frame is the body frame
    assert q[:, 0] == pytest.approx(-0.035)
    assert q[:, 1] == pytest.approx(-s)
    g_t, g_b = slider.motion_cone(BACK, s)
    slope = 0.3 * g_t + 0.7 * g_b  # inside the cone
    v_face = np.stack([np.full_like(s, 0.05), 0.05 * slope], -1)
    f_n, f_t, rate, mode = slider.input_for_pusher_velocity(BACK, s, v_face)
    assert list(mode) == ["stick"] * 5 and np.all(rate == 0.0)
    assert np.all(np.abs(f_t) <= 0.3 * f_n)
    expected = m.sticking_twist_from_velocity(slider.c, q[:, 0], q[:, 1], v_face[:, 0], v_face[:, 1])
    assert slider.twist(BACK, s, f_n, f_t) == pytest.approx(expected, rel=1e-10, abs=1e-14)
    assert slider.pusher_velocity(BACK, s, f_n, f_t, 0.0) == pytest.approx(v_face, abs=1e-14)


def test_motion_cone_edges_are_the_friction_cone_edges(slider):
    s = 0.025
    g_t, g_b = slider.motion_cone(BACK, s)
    up = slider.pusher_velocity(BACK, s, 1.0, -0.3, 0.0)  # f_t = -mu f_n -> face-frame +y edge
    down = slider.pusher_velocity(BACK, s, 1.0, 0.3, 0.0)
    assert up[1] / up[0] == pytest.approx(g_t, rel=1e-12)
    assert down[1] / down[0] == pytest.approx(g_b, rel=1e-12)
    assert g_b < g_t
    g_t0, g_b0 = slider.motion_cone(BACK, 0.0)  # centred: symmetric cone, slope mu (c^2 + p_x^2) / c^2
    assert g_t0 == pytest.approx(-g_b0) and g_t0 == pytest.approx(0.3 * (slider.c**2 + 0.035**2) / slider.c**2)


@pytest.mark.parametrize("face", [0, 1, 2, 3])
def test_inverse_of_pusher_velocity_stick_and_slide(slider, face):
    rng = np.random.default_rng(face)
    lim = slider.offset_limit(face)
    s = rng.uniform(-lim, lim, 200)
    f_n = rng.uniform(0.01, 0.3, 200)
    f_t = rng.uniform(-1, 1, 200) * 0.3 * f_n
    rate = np.where(rng.random(200) < 0.5, 0.0, rng.uniform(-0.15, 0.15, 200))
    f_t = np.where(rate != 0.0, 0.3 * f_n * np.sign(rate), f_t)  # sliding only on the cone edge
    v = slider.pusher_velocity(face, s, f_n, f_t, rate)
    f_n2, f_t2, rate2, mode = slider.input_for_pusher_velocity(face, s, v)
    assert f_n2 == pytest.approx(f_n, rel=1e-9)
    assert f_t2 == pytest.approx(f_t, rel=1e-9, abs=1e-12)
    assert rate2 == pytest.approx(rate, abs=1e-12)
    assert np.all(mode[rate == 0.0] == "stick")
    assert np.all(mode[rate > 0.0] == "slide_down") and np.all(mode[rate < 0.0] == "slide_up")


def test_sliding_sign_rule(slider):
    # a pusher velocity with too much -y (= +t on the back face) slides the contact towards +t,
    # with the force leaning towards +t: f_t = +mu f_n, slide_rate > 0.
    f_n, f_t, rate, mode = slider.input_for_pusher_velocity(BACK, 0.0, np.array([0.05, -0.05]))
    assert mode == "slide_down" and rate > 0.0
    assert f_t == pytest.approx(0.3 * f_n) and f_n > 0
    # the body moves as if pushed along the cone edge: v_y/v_x of the twist is -mu (face-frame)
    xi = slider.twist(BACK, 0.0, f_n, f_t)
    assert xi[1] / xi[0] == pytest.approx(-0.3)
    f_n, f_t, rate, mode = slider.input_for_pusher_velocity(BACK, 0.0, np.array([0.05, 0.05]))
    assert mode == "slide_up" and rate < 0.0 and f_t == pytest.approx(-0.3 * f_n)
    assert slider.input_for_pusher_velocity(BACK, 0.0, np.array([-0.01, 0.0]))[3] == "separate"


def test_mass_scaling_halves_twist():
    light = m.PushedBody.from_body(box_body(mass=0.5), target_mass=0.5, mu=0.3)
    heavy = m.PushedBody.from_body(box_body(mass=1.0, kind=MOVABLE), target_mass=0.5, mu=0.3)
    assert heavy.scale == 0.5 and m.limit_surface_scale(1.0, 0.5) == 0.5
    xi_l = light.twist(BACK, 0.02, 0.2, 0.03)
    assert heavy.twist(BACK, 0.02, 0.2, 0.03) == pytest.approx(0.5 * xi_l)
    with pytest.raises(ValueError, match="mass"):
        m.limit_surface_scale(0.0, 0.5)


def test_minimum_turning_radius_at_cone_edge(slider):
    # docs/paper_notes.md#rrtc-baseline: the flat output c^2/r ahead of the centre turns with radius c^2/(mu r) = 0.131
    r = 0.035
    radius = slider.c**2 / (0.3 * r)
    assert radius == pytest.approx(0.131, abs=5e-4)
    pose = np.zeros(3)
    pts = []
    for _ in range(30):
        th = pose[2]
        pts.append(pose[:2] + slider.c**2 / r * np.array([math.cos(th), math.sin(th)]))
        pose, _ = slider.rollout(pose, BACK, 0.0, 0.1, 0.03, 0.0)  # f_t = +mu f_n, centred
    pts = np.array(pts)
    # circle through three far-apart points of the flat output's path
    a, b, c = pts[0], pts[15], pts[29]
    ab, bc, ca = np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c)
    area = abs((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0]) / 2
    assert ab * bc * ca / (4 * area) == pytest.approx(radius, rel=2e-3)  # Euler sub-steps: small error
    # f_t along +t = -y at the back (p = (-r, 0)): torque -r * (-0.3 f_n) > 0, counter-clockwise
    assert pose[2] > 0


def test_broadcasting_and_poses():
    tri = [[0.0, 0.0], [0.1, 0.0], [0.0, 0.08]]
    body = m.PushedBody.from_body(box_body(vertices=tri), target_mass=0.5, mu=0.3)
    assert body.centroid == pytest.approx([0.1 / 3, 0.08 / 3])
    assert body.vertices.mean(axis=0) == pytest.approx([0.0, 0.0], abs=1e-15)
    pose = np.array([0.2, 0.3, 0.7])
    cp = body.centroid_pose(pose)
    assert body.body_pose(cp) == pytest.approx(pose)
    assert np.linalg.norm(cp[:2] - pose[:2]) == pytest.approx(np.linalg.norm(body.centroid))
    s = np.linspace(-0.02, 0.02, 7)
    assert body.twist(0, s, 0.1, 0.0).shape == (7, 3)
    assert body.pusher_velocity(0, s, 0.1, np.zeros((3, 1)), 0.0).shape == (3, 7, 2)
    poses, s2 = body.rollout(pose, 0, s, 0.2, 0.0, 0.01)
    assert poses.shape == (7, 3) and s2 == pytest.approx(s + 0.0005)
    one, _ = body.rollout(pose, 0, s[3], 0.2, 0.0, 0.01)
    assert poses[3] == pytest.approx(one)
    # rod: outside face 0 by the rod radius
    rod = body.rod_position(pose, 0, 0.0)
    mid_world = np.array(cp[:2]) + np.array(
        [[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]]
    ) @ body.faces[0].midpoint
    assert np.linalg.norm(rod - mid_world) == pytest.approx(m.ROD_RADIUS)
    J = body.contact_jacobian(body.contact_point(0, s), body.faces[0].normal_in)
    assert J.shape == (7, 2, 3)
    xi = body.twist(0, s, 0.1, 0.02)
    assert np.einsum("kij,kj->ki", J, xi) == pytest.approx(body.pusher_velocity(0, s, 0.1, 0.02, 0.0) @ np.stack(
        [body.faces[0].normal_in, body.faces[0].tangent], 1))


def test_scalar_rollout_equals_array_rollout(slider):
    pose = np.array([0.2, 0.1, 0.4])
    for face in range(4):
        one, s1 = slider.rollout(pose, face, 0.013, 0.17, -0.05, 0.1)
        arr, s2 = slider.rollout(pose, face, np.array([0.013]), 0.17, -0.05, 0.1)
        assert one == pytest.approx(arr[0], abs=1e-15) and s1 == pytest.approx(s2[0], abs=1e-15)
        assert isinstance(s1, float)


def test_rollout_path_and_bad_input(slider):
    poses, offsets = slider.rollout_path([0.1, 0.2, 0.3], BACK, 0.01, 0.2, 0.02, 0.05)
    assert poses.shape == (m.SUBSTEPS + 1, 3) and len(offsets) == m.SUBSTEPS + 1
    assert poses[0] == pytest.approx([0.1, 0.2, 0.3])
    end, s_end = slider.rollout([0.1, 0.2, 0.3], BACK, 0.01, 0.2, 0.02, 0.05)
    assert np.array_equal(poses[-1], end) and offsets[-1] == s_end == pytest.approx(0.01 + 0.05 * m.STEP_TIME)
    # each sub-step moves about 0.2 m/s * 0.01 s = 2 mm
    steps = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)
    assert steps == pytest.approx(np.full(m.SUBSTEPS, 0.2 * m.STEP_TIME / m.SUBSTEPS), rel=0.05)
    with pytest.raises(ValueError, match="convex"):
        m.PushedBody(np.array([[0.0, 0.0], [0.0, 0.1], [0.1, 0.0]]), np.zeros(2), 0.03, 1.0, 0.3)  # clockwise
    with pytest.raises(ValueError, match="c must"):
        m.PushedBody(box_vertices(0.1, 0.1), np.zeros(2), float("nan"), 1.0, 0.3)
