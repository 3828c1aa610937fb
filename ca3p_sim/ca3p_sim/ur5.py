"""The UR5 model: official DH kinematics, geometric Jacobian and a primitive-link URDF (pure numpy).

Frames: ``base`` is the UR5 DH frame 0 (on the table top, z up); ``flange`` is DH frame 6
(z out of the tool flange); the rod hangs along flange +z, its tip ``rod_length`` from the flange.
Classic DH, ``T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``. Units: m, rad, kg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Official UR5 DH parameters (Universal Robots).
D = np.array([0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823])
A = np.array([0.0, -0.425, -0.39225, 0.0, 0.0, 0.0])
ALPHA = np.array([math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0])
#: Link masses (kg) of the UR5 (Universal Robots' dynamics parameters).
MASSES = np.array([3.7, 8.393, 2.275, 1.219, 1.219, 0.1879])
JOINT_NAMES = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
               "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
#: Joint position limits (rad): +-2 pi, the elbow +-pi (as the official UR5 description).
Q_MIN = np.array([-2 * math.pi, -2 * math.pi, -math.pi, -2 * math.pi, -2 * math.pi, -2 * math.pi])
Q_MAX = -Q_MIN
#: Joint speed limit (rad/s): 180 deg/s on every UR5 joint.
QD_MAX = np.full(6, math.pi)
#: Link radii (m) of the primitive visual cylinders.
_RADIUS = (0.06, 0.05, 0.04, 0.035, 0.035, 0.03)


def dh_transform(q: float, d: float, a: float, alpha: float) -> np.ndarray:
    """4x4 ``Rz(q) Tz(d) Tx(a) Rx(alpha)``."""
    cq, sq, ca, sa = math.cos(q), math.sin(q), math.cos(alpha), math.sin(alpha)
    return np.array([[cq, -sq * ca, sq * sa, a * cq],
                     [sq, cq * ca, -cq * sa, a * sq],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def frames(q) -> np.ndarray:
    """(7, 4, 4): DH frames 0..6 in the base frame (frame 0 is the identity, 6 is the flange)."""
    out = np.empty((7, 4, 4))
    out[0] = np.eye(4)
    for i in range(6):
        out[i + 1] = out[i] @ dh_transform(float(q[i]), D[i], A[i], ALPHA[i])
    return out


def forward(q) -> np.ndarray:
    """4x4 flange pose in the base frame."""
    return frames(q)[6]


def tip_in_base(q, rod_length: float) -> np.ndarray:
    """Rod tip position (3,) in the base frame (m)."""
    f = forward(q)
    return f[:3, 3] + rod_length * f[:3, 2]


def jacobian(q, point_offset: float = 0.0) -> np.ndarray:
    """6x6 geometric Jacobian in the base frame of the point ``point_offset`` along flange z.

    Rows: linear velocity (m/s) of that point, then angular velocity (rad/s); columns: joints.
    """
    return jacobian_from_frames(frames(q), point_offset)


def jacobian_from_frames(fr: np.ndarray, point_offset: float = 0.0) -> np.ndarray:
    """:func:`jacobian` from precomputed :func:`frames` (in whatever frame those are given)."""
    z = fr[:6, :3, 2]  # joint axes: z of frames 0..5
    r = fr[6, :3, 3] + point_offset * fr[6, :3, 2] - fr[:6, :3, 3]
    jac = np.empty((6, 6))
    jac[0] = z[:, 1] * r[:, 2] - z[:, 2] * r[:, 1]
    jac[1] = z[:, 2] * r[:, 0] - z[:, 0] * r[:, 2]
    jac[2] = z[:, 0] * r[:, 1] - z[:, 1] * r[:, 0]
    jac[3:] = z.T
    return jac


def base_transform(base_pose) -> np.ndarray:
    """4x4 base frame in ``world`` from the planar base pose (x, y, yaw); the base stands at z = 0."""
    x, y, yaw = (float(v) for v in base_pose)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class RodSpec:
    """The rod pusher: a cylinder along flange +z; diameter and length (m) from ``tabletop.yaml``."""

    diameter: float
    length: float
    mass: float = 0.05
    contact_band: float = 0.02  # m at the tip where the rod has its full diameter (see _rod_collision)


def _cyl_inertia(m: float, r: float, h: float) -> tuple[float, float, float]:
    ixx = m * (3 * r * r + h * h) / 12.0
    return ixx, ixx, 0.5 * m * r * r


def _inertial(m: float, xyz, r: float, h: float, rpy=(0.0, 0.0, 0.0)) -> str:
    ixx, iyy, izz = _cyl_inertia(m, r, h)
    return (f'<inertial><origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" rpy="{rpy[0]:.6f} {rpy[1]:.6f} '
            f'{rpy[2]:.6f}"/><mass value="{m:.6f}"/><inertia ixx="{ixx:.6e}" ixy="0" ixz="0" iyy="{iyy:.6e}" '
            f'iyz="0" izz="{izz:.6e}"/></inertial>')


def _segment(p0: np.ndarray, p1: np.ndarray, r: float, rgba: str) -> str:
    """A visual cylinder from ``p0`` to ``p1`` (link frame)."""
    v = p1 - p0
    h = float(np.linalg.norm(v))
    if h < 1e-6:
        return ""
    c = 0.5 * (p0 + p1)
    d = v / h
    pitch = math.acos(max(-1.0, min(1.0, d[2])))
    yaw = math.atan2(d[1], d[0])
    return (f'<visual><origin xyz="{c[0]:.6f} {c[1]:.6f} {c[2]:.6f}" rpy="0 {pitch:.6f} {yaw:.6f}"/>'
            f'<geometry><cylinder radius="{r:.4f}" length="{h:.6f}"/></geometry>'
            f'<material name="m{abs(hash(rgba)) % 1000}"><color rgba="{rgba}"/></material></visual>')


def urdf_text(rod: RodSpec) -> str:
    """URDF of the UR5 (primitive links, each with its inertia) with the rod at the flange.

    Link ``link_i`` (i = 1..6) is the frame after joint i's rotation and before its DH offsets;
    joint i+1's origin holds ``Tz(d_i) Tx(a_i) Rx(alpha_i)``. The arm links are visuals only (no
    collision shapes: they stay far above the bodies); the rod collides. Links ``flange`` and
    ``rod_tip`` mark the flange and the rod tip.
    """
    grey, blue, dark = "0.7 0.7 0.72 1", "0.25 0.45 0.75 1", "0.2 0.2 0.2 1"
    parts = ['<?xml version="1.0"?>', '<robot name="ur5_rod">',
             f'<link name="base_link">{_inertial(4.0, (0, 0, 0.03), 0.075, 0.06)}'
             f'{_segment(np.zeros(3), np.array([0, 0, 0.06]), 0.075, dark)}</link>']
    parent = "base_link"
    origin = np.eye(4)
    for i in range(6):
        # joint i rotates about z of the parent's DH frame (after the parent's offsets)
        rpy = _rpy(origin[:3, :3])
        xyz = origin[:3, 3]
        lo, hi = Q_MIN[i], Q_MAX[i]
        parts.append(f'<joint name="{JOINT_NAMES[i]}" type="revolute"><parent link="{parent}"/>'
                     f'<child link="link_{i + 1}"/><origin xyz="{xyz[0]:.9f} {xyz[1]:.9f} {xyz[2]:.9f}" '
                     f'rpy="{rpy[0]:.9f} {rpy[1]:.9f} {rpy[2]:.9f}"/><axis xyz="0 0 1"/>'
                     f'<limit lower="{lo:.6f}" upper="{hi:.6f}" effort="150" velocity="{QD_MAX[i]:.6f}"/>'
                     f'<dynamics damping="0.0" friction="0.0"/></joint>')
        # link geometry: from the joint (origin) along d_i (z) then a_i (x of the rotated frame)
        p_d = np.array([0.0, 0.0, D[i]])
        p_a = p_d + np.array([A[i], 0.0, 0.0])
        r = _RADIUS[i]
        com = 0.5 * p_a if abs(A[i]) > 0 else 0.5 * p_d
        length = max(abs(A[i]), abs(D[i]), 0.05)
        vis = _segment(np.zeros(3), p_d, r, blue if i % 2 else grey) + _segment(p_d, p_a, r, grey)
        vis += _segment(np.array([0, 0, -r]), np.array([0, 0, r]), r * 1.1, blue)  # the joint housing
        parts.append(f'<link name="link_{i + 1}">{_inertial(MASSES[i], com, r, length)}{vis}</link>')
        origin = np.eye(4)
        origin[:3, :3] = dh_transform(0.0, D[i], A[i], ALPHA[i])[:3, :3]
        origin[:3, 3] = [A[i], 0.0, D[i]]
        parent = f"link_{i + 1}"
    # flange: DH frame 6 = link_6 * Tz(d6) (a6 = alpha6 = 0, already in ``origin``)
    parts.append(f'<joint name="flange_joint" type="fixed"><parent link="link_6"/><child link="flange"/>'
                 f'<origin xyz="{origin[0, 3]:.9f} {origin[1, 3]:.9f} {origin[2, 3]:.9f}" rpy="0 0 0"/></joint>')
    parts.append(f'<link name="flange">{_inertial(0.01, (0, 0, 0), 0.01, 0.01)}</link>')
    rr, rl = 0.5 * rod.diameter, rod.length
    rod_geo = f'<geometry><cylinder radius="{rr:.6f}" length="{rl:.6f}"/></geometry>'
    parts.append('<joint name="rod_joint" type="fixed"><parent link="flange"/><child link="rod"/>'
                 '<origin xyz="0 0 0" rpy="0 0 0"/></joint>')
    parts.append(f'<link name="rod">{_inertial(rod.mass, (0, 0, rl / 2), rr, rl)}'
                 f'<visual><origin xyz="0 0 {rl / 2:.6f}"/>{rod_geo}<material name="rod"><color rgba="0.95 0.9 0.6 1"/>'
                 f'</material></visual>{_rod_collision(rod)}</link>')
    parts.append(f'<joint name="rod_tip_joint" type="fixed"><parent link="rod"/><child link="rod_tip"/>'
                 f'<origin xyz="0 0 {rl:.6f}" rpy="0 0 0"/></joint>')
    parts.append(f'<link name="rod_tip">{_inertial(0.001, (0, 0, 0), 0.002, 0.002)}</link>')
    parts.append("</robot>")
    return "\n".join(parts)


def _rod_collision(rod: RodSpec) -> str:
    """The rod's collision: full diameter over the ``contact_band`` at the tip, 1 mm thinner above.

    The thinner upper part keeps the contact with a pushed face inside the band at the tip even
    when the rod tilts slightly under load (a plain cylinder touches the face at its top edge).
    """
    rr, rl, band = 0.5 * rod.diameter, rod.length, min(rod.contact_band, rod.length)
    upper = rl - band
    return (f'<collision><origin xyz="0 0 {rl - band / 2:.6f}"/><geometry><cylinder radius="{rr:.6f}" '
            f'length="{band:.6f}"/></geometry></collision>'
            f'<collision><origin xyz="0 0 {upper / 2:.6f}"/><geometry><cylinder radius="{rr - 0.0005:.6f}" '
            f'length="{upper:.6f}"/></geometry></collision>')


def _rpy(r: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (fixed-axis x, y, z) of a rotation matrix."""
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if abs(math.cos(pitch)) < 1e-9:
        return math.atan2(-r[1, 2], r[1, 1]), pitch, 0.0
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])
