"""The numpy Dubins code that :mod:`ca3p_planner.kernels.dubins` replaced, kept as the tests' reference.

Poses ``(x, y, heading)`` in metres and radians; ``rho`` the minimum turning radius (m). The six
words LSL, RSR, LSR, RSL, RLR, LRL follow Shkel & Lumelsky (2001) in the form of A. Walker's
``dubins`` library; segment lengths are returned in metres (arc length along the path).
``L`` turns counter-clockwise (heading increases), ``R`` clockwise.
"""

from __future__ import annotations

import math

import numpy as np
from ca3p_msgs_py.arrays import stack_last

WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
TWO_PI = 2.0 * math.pi


def _mod2pi(a):
    return np.mod(a, TWO_PI)


def word_lengths(q0, q1, rho) -> np.ndarray:
    """Segment lengths (m) of all six words from ``q0 (..., 3)`` to ``q1 (..., 3)``: ``(..., 6, 3)``.

    ``rho`` may be an array broadcasting with the poses' leading axes. Infeasible words get ``inf``.
    """
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    q0, q1 = np.broadcast_arrays(q0, q1)
    rho = np.asarray(rho, float)
    dx, dy = q1[..., 0] - q0[..., 0], q1[..., 1] - q0[..., 1]
    d = np.hypot(dx, dy) / rho
    th = _mod2pi(np.arctan2(dy, dx))
    a = _mod2pi(q0[..., 2] - th)
    b = _mod2pi(q1[..., 2] - th)
    sa, sb, ca, cb = np.sin(a), np.sin(b), np.cos(a), np.cos(b)
    cab = np.cos(a - b)
    inf = np.full_like(d, np.inf)
    out = np.empty(d.shape + (6, 3))
    with np.errstate(invalid="ignore"):
        # LSL
        p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
        t1 = np.arctan2(cb - ca, d + sa - sb)
        ok = p2 >= 0
        same = p2 < 1e-14  # coincident circles: one arc (atan2 of ~0/~0 is meaningless)
        out[..., 0, 0] = np.where(same, _mod2pi(b - a), _mod2pi(t1 - a))
        out[..., 0, 1] = np.where(ok, np.sqrt(np.where(ok, p2, 0)), inf)
        out[..., 0, 2] = np.where(same, 0.0, _mod2pi(b - t1))
        # RSR
        p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
        t1 = np.arctan2(ca - cb, d - sa + sb)
        ok = p2 >= 0
        same = p2 < 1e-14
        out[..., 1, 0] = np.where(same, _mod2pi(a - b), _mod2pi(a - t1))
        out[..., 1, 1] = np.where(ok, np.sqrt(np.where(ok, p2, 0)), inf)
        out[..., 1, 2] = np.where(same, 0.0, _mod2pi(t1 - b))
        # LSR
        p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
        ok = p2 >= 0
        p = np.sqrt(np.where(ok, p2, 0))
        t0 = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
        out[..., 2, 0], out[..., 2, 1], out[..., 2, 2] = _mod2pi(t0 - a), np.where(ok, p, inf), _mod2pi(t0 - b)
        # RSL
        p2 = -2 + d * d + 2 * cab - 2 * d * (sa + sb)
        ok = p2 >= 0
        p = np.sqrt(np.where(ok, p2, 0))
        t0 = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
        out[..., 3, 0], out[..., 3, 1], out[..., 3, 2] = _mod2pi(a - t0), np.where(ok, p, inf), _mod2pi(b - t0)
        # RLR
        c0 = (6.0 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8.0
        ok = np.abs(c0) <= 1
        phi = np.arctan2(ca - cb, d - sa + sb)
        p = _mod2pi(TWO_PI - np.arccos(np.clip(c0, -1, 1)))
        t = _mod2pi(a - phi + _mod2pi(p / 2.0))
        out[..., 4, 0], out[..., 4, 1], out[..., 4, 2] = t, np.where(ok, p, inf), _mod2pi(a - b - t + p)
        # LRL
        c0 = (6.0 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8.0
        ok = np.abs(c0) <= 1
        phi = np.arctan2(ca - cb, d + sa - sb)
        p = _mod2pi(TWO_PI - np.arccos(np.clip(c0, -1, 1)))
        t = _mod2pi(-a - phi + p / 2.0)
        out[..., 5, 0], out[..., 5, 1], out[..., 5, 2] = t, np.where(ok, p, inf), _mod2pi(b - a - t + p)
    return out * rho[..., None, None]


def shortest_length(q0, q1, rho: float) -> np.ndarray:
    """Length (m) of the shortest Dubins path from each ``q0`` to ``q1`` (broadcasts)."""
    return word_lengths(q0, q1, rho).sum(-1).min(-1)


def shortest_path(q0, q1, rho: float) -> tuple[str, np.ndarray]:
    """The shortest word and its three segment lengths (m) from pose ``q0`` to ``q1``."""
    words, lengths = shortest_paths(q0, q1, rho)
    return words[0], lengths[0]


def shortest_paths(q0, q1, rho) -> tuple[list[str], np.ndarray]:
    """:func:`shortest_path` of each pose in ``q0 (..., 3)`` (flattened, broadcast with ``q1`` and ``rho``):
    the words and their segment lengths ``(N, 3)`` (m)."""
    lengths = word_lengths(q0, q1, rho).reshape(-1, 6, 3)
    k = np.argmin(lengths.sum(-1), axis=-1)
    return [WORDS[i] for i in k], lengths[np.arange(len(k)), k]


def advance(q, kind: str, length: float, rho: float) -> np.ndarray:
    """Pose after driving ``length`` (m) on one segment ``kind`` ('L', 'S', 'R') from ``q``."""
    x, y, h = (float(v) for v in q)
    if kind == "S":
        return np.array([x + length * math.cos(h), y + length * math.sin(h), h])
    sign = 1.0 if kind == "L" else -1.0
    dh = sign * length / rho
    cx, cy = x - sign * rho * math.sin(h), y + sign * rho * math.cos(h)
    h1 = h + dh
    return np.array([cx + sign * rho * math.sin(h1), cy - sign * rho * math.cos(h1), h1])


def sample_path(q0, word: str, lengths, rho: float, ds: float) -> np.ndarray:
    """Poses every ``ds`` (m) along a Dubins path, both ends included: ``(N, 3)`` (vectorised)."""
    lengths = np.asarray(lengths, float)
    total = float(np.sum(lengths))
    n = max(1, int(math.ceil(total / ds)))
    dist = np.minimum(np.arange(n + 1) * ds, total)
    out = np.empty((n + 1, 3))
    q = np.asarray(q0, float)
    acc = 0.0
    for j, (kind, seg) in enumerate(zip(word, lengths)):
        last = j == len(word) - 1
        sel = (dist >= acc) & ((dist < acc + seg) | last)
        u = dist[sel] - acc
        x, y, h = q
        if kind == "S":
            out[sel] = stack_last(x + u * math.cos(h), y + u * math.sin(h), h)
        else:
            sign = 1.0 if kind == "L" else -1.0
            cx, cy = x - sign * rho * math.sin(h), y + sign * rho * math.cos(h)
            h1 = h + sign * u / rho
            out[sel] = stack_last(cx + sign * rho * np.sin(h1), cy - sign * rho * np.cos(h1), h1)
        q = advance(q, kind, float(seg), rho)
        acc += float(seg)
    return out


def point_at(q0, word: str, lengths, rho: float, dist: float) -> np.ndarray:
    """Pose at arc length ``dist`` (m) along a Dubins path."""
    q = np.asarray(q0, float)
    for kind, seg in zip(word, lengths):
        step = min(float(seg), dist)
        q = advance(q, kind, step, rho)
        dist -= step
        if dist <= 0:
            break
    return q


def segment_at(word: str, lengths, dist: float) -> str:
    """Segment kind ('L', 'S' or 'R') that covers arc length ``dist`` (m)."""
    acc = 0.0
    for kind, seg in zip(word, lengths):
        acc += float(seg)
        if dist < acc:
            return kind
    return word[-1]
