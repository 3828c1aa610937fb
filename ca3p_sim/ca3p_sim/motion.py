"""Rod-tip motion of the UR5: damped-least-squares velocity control and IK (pure numpy).

The task has five rows in ``world``: the rod tip's linear velocity (3) and the rod's tilt rates
(angular velocity about world x and y, 2); the rod's spin about its own (vertical) axis is free
and a weak null-space term pulls the joints towards a rest posture. Units: m, m/s, rad, rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import ur5

DOWN = np.array([0.0, 0.0, -1.0])  # the rod axis (flange z) points down


@dataclass
class MotionLimits:
    """Limits the velocity controller respects."""

    qd_max: np.ndarray = field(default_factory=lambda: ur5.QD_MAX.copy())  # rad/s per joint
    q_min: np.ndarray = field(default_factory=lambda: ur5.Q_MIN.copy())  # rad
    q_max: np.ndarray = field(default_factory=lambda: ur5.Q_MAX.copy())  # rad
    tip_z_min: float = 0.003  # m: the tip stays this far above the table
    damping: float = 0.02  # DLS damping lambda (m)


def world_jacobian(q, rod_length: float, r_world_base: np.ndarray, frames_base: np.ndarray | None = None) -> np.ndarray:
    """6x6 Jacobian of the rod tip in ``world`` (rows: v, omega): the base-frame one rotated.

    ``frames_base``: :func:`ca3p_sim.ur5.frames` of ``q`` if already computed.
    """
    jb = ur5.jacobian_from_frames(ur5.frames(q) if frames_base is None else frames_base, rod_length)
    out = np.empty_like(jb)
    out[:3] = r_world_base @ jb[:3]
    out[3:] = r_world_base @ jb[3:]
    return out


def tip_pose_world(q, rod_length: float, t_world_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rod tip position (3,) and rod axis (3,) (flange z) in ``world``."""
    f = t_world_base @ ur5.forward(q)
    return f[:3, 3] + rod_length * f[:3, 2], f[:3, 2]


def _tilt(axis) -> np.ndarray:
    """World x, y parts of ``axis x DOWN``: the rotation (rad) that brings the rod axis down."""
    return np.array([-axis[1], axis[0]])


def task_rows(jw: np.ndarray) -> np.ndarray:
    """The 5x6 task Jacobian: tip linear velocity and tilt rates (omega_x, omega_y) in world."""
    return jw[:5]


def dls(jt: np.ndarray, e: np.ndarray, damping: float) -> np.ndarray:
    """Damped least squares ``J^T (J J^T + lambda^2 I)^-1 e``."""
    m = jt @ jt.T + damping * damping * np.eye(jt.shape[0])
    return jt.T @ np.linalg.solve(m, e)


def joint_velocity(q, v_tip, tip_error, axis, jw: np.ndarray, limits: MotionLimits, dt: float,
                   q_rest=None, k_pos: float = 20.0, k_tilt: float = 10.0, k_rest: float = 0.5) -> np.ndarray:
    """Joint velocities (rad/s) that move the tip at ``v_tip`` (world, m/s) and keep the rod vertical.

    ``tip_error`` (m, world) is the reference minus the measured tip position (feedback ``k_pos``);
    ``axis`` the measured rod axis (tilt feedback ``k_tilt`` towards straight down). The result
    respects the joint speed limits (scaled as a whole, the direction kept) and position limits
    (a joint at a limit does not move further over ``dt``).
    """
    q = np.asarray(q, float)
    tilt = _tilt(axis)
    e = np.concatenate([np.asarray(v_tip, float) + k_pos * np.asarray(tip_error, float), k_tilt * tilt])
    jt = task_rows(jw)
    jpinv = jt.T @ np.linalg.inv(jt @ jt.T + limits.damping ** 2 * np.eye(5))  # damped pseudo-inverse
    qd = jpinv @ e
    if q_rest is not None:  # null-space posture term (approximate projector of the damped inverse)
        qd = qd + (np.eye(6) - jpinv @ jt) @ (k_rest * (np.asarray(q_rest) - q))
    nxt = q + qd * dt
    qd = np.where((nxt > limits.q_max) & (qd > 0) | (nxt < limits.q_min) & (qd < 0), 0.0, qd)
    peak = float(np.max(np.abs(qd) / limits.qd_max))
    if peak > 1.0:
        qd = qd / peak
    return qd


def solve_ik(p_world, q_seed, rod_length: float, t_world_base: np.ndarray, *, tol: float = 1e-7,
             iters: int = 200, q_rest=None) -> tuple[np.ndarray, float]:
    """Joint angles putting the rod tip at ``p_world`` with the rod vertical (Gauss-Newton/DLS).

    Returns ``(q, residual)``: residual is the position error (m) plus the tilt error (rad).
    """
    q = np.array(q_seed, float)
    r = t_world_base[:3, :3]
    lam = 1e-3
    res = np.inf
    for _ in range(iters):
        tip, axis = tip_pose_world(q, rod_length, t_world_base)
        e = np.concatenate([np.asarray(p_world) - tip, _tilt(axis)])
        res = float(np.linalg.norm(e[:3]) + np.linalg.norm(e[3:]))
        if res < tol:
            break
        jt = task_rows(world_jacobian(q, rod_length, r))
        dq = dls(jt, e, lam)
        if q_rest is not None and res > 1e-3:  # posture bias only while far from the solution
            jpinv = jt.T @ np.linalg.inv(jt @ jt.T + lam ** 2 * np.eye(5))
            dq = dq + (np.eye(6) - jpinv @ jt) @ (0.1 * (np.asarray(q_rest) - q))
        step = float(np.max(np.abs(dq)))
        if step > 0.3:
            dq *= 0.3 / step
        q = q + dq
    return q, res


def singularity_margin(q, rod_length: float) -> float:
    """Smallest singular value of the 5-row task Jacobian (m/rad scale): 0 at a singularity."""
    return float(np.linalg.svd(task_rows(ur5.jacobian(q, rod_length)), compute_uv=False)[-1])


def rest_posture(base_pose, target_world) -> np.ndarray:
    """A seed posture (elbow up, wrist down) facing ``target_world`` from the base."""
    x, y, yaw = base_pose
    pan = float(np.arctan2(target_world[1] - y, target_world[0] - x)) - yaw
    # UR5 frame: the arm reaches along -x of link 1 for shoulder_pan = 0; point it at the target
    return np.array([pan + np.pi, -1.9, 1.9, -0.5 * np.pi, -0.5 * np.pi, 0.0])
