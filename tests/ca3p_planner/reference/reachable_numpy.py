"""The numpy end poses, vertices, nearest query and refinement that :mod:`ca3p_planner.kernels.reachable`
replaced, kept as the tests' reference: plain functions of a :class:`ca3p_planner.reachable.ReachableSets` with
the arguments and results its methods ``end_poses``, ``vertices``, ``project`` and ``refine`` had.
Units and frames as in :mod:`ca3p_planner.reachable`."""

from __future__ import annotations

import numpy as np
from ca3p_msgs_py.mechanics import F_MAX, SUBSTEPS
from ca3p_planner.reachable import MIN_STEP_ALPHA, NO_NEAREST_POINT, NearestPoint, Push, wrapped_diff


def end_poses(rs, pose, faces, s0, ratios, slides, scale=1.0):
    """End poses of one step from ``pose``: arrays broadcast over faces x samples."""
    f_n = F_MAX * np.asarray(scale, float)
    f_t = rs.mu * np.asarray(ratios, float) * f_n
    rate = rs.slide_rates(faces, s0, np.asarray(slides, float))
    end, _ = rs.body.rollout(np.asarray(pose, float), faces, s0, f_n, f_t, rate, rs.tau, SUBSTEPS)
    return end, f_n, f_t, rate


def vertices(rs, pose, face: int, s: float):
    """The node's reachable-set vertices: pose changes ``(F, K, 3)``, end poses ``(F, K, 3)``, rods ``(F, K, 2)``."""
    faces = rs._faces[:, None]
    s0 = rs.start_offsets(face, s)[:, None] * np.ones(rs.n_samples)
    end, _, _, rate = end_poses(rs, pose, faces, s0, rs.sample_ratio[None, :], rs.sample_slide[None, :])
    rod = rs.body.rod_position(end, faces, s0 + rate * rs.tau)
    return wrapped_diff(end, np.asarray(pose, float)), end, rod


def project(rs, q, poses, reach, ray_ok, current_face=None, switch_penalty: float = 0.0,
            slide_penalty: float = 1e-6, norms=None) -> NearestPoint:
    """Project sample ``q`` onto the rays of ``n`` nodes: ``poses (n, 3)``, ``reach (n, F, K, 3)``."""
    diff = wrapped_diff(np.asarray(q, float)[None, :], poses)  # (n, 3)
    wd = diff * rs.w2
    num = (reach @ wd[:, None, :, None])[..., 0]  # (n, F, K)
    den = rs.ray_norms(reach) if norms is None else norms
    alpha = np.minimum(np.maximum(num / den, 0.0), 1.0)
    d0 = np.sum(diff * wd, axis=-1)
    dist2 = d0[:, None, None] - 2.0 * alpha * num + alpha * alpha * den
    rank = np.sqrt(np.maximum(dist2, 0.0)) + slide_penalty * (rs.sample_slide != 0)[None, None, :]
    if current_face is not None and switch_penalty:
        rank = rank + switch_penalty * (rs._faces[None, :] != np.asarray(current_face)[:, None])[:, :, None]
    rank = np.where(ray_ok, rank, np.inf)
    flat = int(np.argmin(rank))
    n, f, k = np.unravel_index(flat, dist2.shape)
    if not np.isfinite(rank[n, f, k]):
        return NO_NEAREST_POINT
    return NearestPoint(int(n), int(f), int(k), float(alpha[n, f, k]), float(dist2[n, f, k]))


def refine(rs, q, pose, face: int, s0: float, sample: int, fine_ratios) -> tuple[Push, np.ndarray, float]:
    """Best input on one face towards ``q``: ``fine_ratios`` sticking ratios, or the chosen sliding sample."""
    pose = np.asarray(pose, float)
    if rs.sample_slide[sample] != 0:
        ratios = np.array([rs.sample_ratio[sample]])
        slides = np.array([rs.sample_slide[sample]])
    else:
        ratios, slides = fine_ratios, np.zeros_like(fine_ratios)
    end, _, _, _ = end_poses(rs, pose, face, s0, ratios, slides)
    delta = wrapped_diff(end, pose)
    diff = wrapped_diff(np.asarray(q, float), pose)
    num = delta @ (rs.w2 * diff)
    den = rs.ray_norms(delta)
    alpha = np.clip(num / den, MIN_STEP_ALPHA, 1.0)
    j = int(np.argmin(diff @ (rs.w2 * diff) - 2 * alpha * num + alpha**2 * den))
    a = float(alpha[j])
    end, f_n, f_t, rate = end_poses(rs, pose, face, s0, ratios[j], slides[j], scale=a)
    res = wrapped_diff(np.asarray(q, float), end)
    push = Push(face, float(s0), float(f_n), float(f_t), float(rate))
    return push, end, float(res @ (rs.w2 * res))
