"""Compiled Dubins kernels: the six words' segment lengths, the shortest word, poses along a path.

Poses ``(x, y, heading)`` in metres and radians in one plane (the planner's flat-output poses in ``world``);
``rho`` the minimum turning radius (m); segment lengths are arc lengths (m). The words are those of
:data:`ca3p_planner.dubins.WORDS` in that order (LSL, RSR, LSR, RSL, RLR, LRL); a segment's turn is coded
``+1`` for L (counter-clockwise, heading increases), ``-1`` for R and ``0`` for S. Every kernel works on a
batch and follows the arithmetic of the numpy code it replaced (tests/ca3p_planner/reference/dubins_numpy.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi
#: Turn codes of the six words (+1 L, -1 R, 0 S), rows in the order of ``ca3p_planner.dubins.WORDS``.
WORD_TURNS = np.array([[1, 0, 1], [-1, 0, -1], [1, 0, -1], [-1, 0, 1], [-1, 1, -1], [1, -1, 1]], dtype=np.int64)


@njit(cache=True)
def _words(q0, q1, rho, out):
    """Segment lengths (m) of the six words from pose ``q0`` to ``q1`` into ``out (6, 3)`` (inf: infeasible)."""
    dx, dy = q1[0] - q0[0], q1[1] - q0[1]
    d = math.hypot(dx, dy) / rho
    th = math.atan2(dy, dx) % TWO_PI
    a = (q0[2] - th) % TWO_PI
    b = (q1[2] - th) % TWO_PI
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    cab = math.cos(a - b)
    inf = math.inf
    # LSL
    p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
    t1 = math.atan2(cb - ca, d + sa - sb)
    same = p2 < 1e-14  # coincident circles: one arc (atan2 of ~0/~0 is meaningless)
    out[0, 0] = (b - a) % TWO_PI if same else (t1 - a) % TWO_PI
    out[0, 1] = math.sqrt(p2) if p2 >= 0 else inf
    out[0, 2] = 0.0 if same else (b - t1) % TWO_PI
    # RSR
    p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
    t1 = math.atan2(ca - cb, d - sa + sb)
    same = p2 < 1e-14
    out[1, 0] = (a - b) % TWO_PI if same else (a - t1) % TWO_PI
    out[1, 1] = math.sqrt(p2) if p2 >= 0 else inf
    out[1, 2] = 0.0 if same else (t1 - b) % TWO_PI
    # LSR
    p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
    p = math.sqrt(p2) if p2 >= 0 else 0.0
    t0 = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
    out[2, 0], out[2, 1], out[2, 2] = (t0 - a) % TWO_PI, p if p2 >= 0 else inf, (t0 - b) % TWO_PI
    # RSL
    p2 = -2 + d * d + 2 * cab - 2 * d * (sa + sb)
    p = math.sqrt(p2) if p2 >= 0 else 0.0
    t0 = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
    out[3, 0], out[3, 1], out[3, 2] = (a - t0) % TWO_PI, p if p2 >= 0 else inf, (b - t0) % TWO_PI
    # RLR
    c0 = (6.0 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8.0
    phi = math.atan2(ca - cb, d - sa + sb)
    p = (TWO_PI - math.acos(min(max(c0, -1.0), 1.0))) % TWO_PI
    t = (a - phi + (p / 2.0) % TWO_PI) % TWO_PI
    out[4, 0], out[4, 1], out[4, 2] = t, p if abs(c0) <= 1 else inf, (a - b - t + p) % TWO_PI
    # LRL
    c0 = (6.0 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8.0
    phi = math.atan2(ca - cb, d + sa - sb)
    p = (TWO_PI - math.acos(min(max(c0, -1.0), 1.0))) % TWO_PI
    t = (-a - phi + p / 2.0) % TWO_PI
    out[5, 0], out[5, 1], out[5, 2] = t, p if abs(c0) <= 1 else inf, (b - a - t + p) % TWO_PI
    for k in range(6):
        for j in range(3):
            out[k, j] = out[k, j] * rho


@njit(cache=True)
def word_lengths(q0, q1, rho):
    """Segment lengths (m) of all six words from each ``q0 (N, 3)`` to ``q1 (N, 3)`` with radii ``rho (N,)`` (m):
    ``(N, 6, 3)``, ``inf`` where a word is infeasible."""
    n = q0.shape[0]
    out = np.empty((n, 6, 3))
    for i in range(n):
        _words(q0[i], q1[i], rho[i], out[i])
    return out


@njit(cache=True)
def shortest_words(q0, q1, rho):
    """The shortest word of each pair ``q0 (N, 3)``, ``q1 (N, 3)``, ``rho (N,)`` (m): its index into the six
    words ``(N,)``, its segment lengths ``(N, 3)`` (m) and its total length ``(N,)`` (m). Ties go to the first
    word; a NaN total wins (as numpy's argmin)."""
    n = q0.shape[0]
    word = np.zeros(n, dtype=np.int64)
    seg = np.empty((n, 3))
    total = np.empty(n)
    w = np.empty((6, 3))
    for i in range(n):
        _words(q0[i], q1[i], rho[i], w)
        best, best_len = 0, (w[0, 0] + w[0, 1]) + w[0, 2]
        for k in range(1, 6):
            if math.isnan(best_len):
                break
            length = (w[k, 0] + w[k, 1]) + w[k, 2]
            if length < best_len or math.isnan(length):
                best, best_len = k, length
        word[i], total[i] = best, best_len
        seg[i, 0], seg[i, 1], seg[i, 2] = w[best, 0], w[best, 1], w[best, 2]
    return word, seg, total


@njit(cache=True)
def _advance(x, y, h, turn, length, rho):
    """Pose after ``length`` (m) on one segment of turn code ``turn`` from ``(x, y, h)``."""
    if turn == 0:
        return x + length * math.cos(h), y + length * math.sin(h), h
    sign = float(turn)
    dh = sign * length / rho
    cx, cy = x - sign * rho * math.sin(h), y + sign * rho * math.cos(h)
    h1 = h + dh
    return cx + sign * rho * math.sin(h1), cy - sign * rho * math.cos(h1), h1


@njit(cache=True)
def sample_paths(q0, turns, lengths, rho, ds):
    """Poses every ``ds`` (m) along each of ``C`` Dubins paths, both ends included, the paths one after the other.

    ``q0 (C, 3)`` start poses, ``turns (C, 3)`` turn codes, ``lengths (C, 3)`` segment lengths (m), ``rho (C,)``
    (m). Returns the poses ``(N, 3)`` and each pose's path ``(N,)``.
    """
    c = q0.shape[0]
    counts = np.empty(c, dtype=np.int64)
    for p in range(c):
        total = (lengths[p, 0] + lengths[p, 1]) + lengths[p, 2]
        counts[p] = max(1, int(math.ceil(total / ds))) + 1
    out = np.empty((counts.sum(), 3))
    owner = np.empty(counts.sum(), dtype=np.int64)
    row = 0
    for p in range(c):
        total = (lengths[p, 0] + lengths[p, 1]) + lengths[p, 2]
        x, y, h = q0[p, 0], q0[p, 1], q0[p, 2]
        r = rho[p]
        acc = 0.0
        for j in range(3):
            turn, seg = turns[p, j], lengths[p, j]
            sign = float(turn)
            if turn != 0:
                cx, cy = x - sign * r * math.sin(h), y + sign * r * math.cos(h)
            for i in range(counts[p]):
                dist = min(i * ds, total)
                if not (dist >= acc and (dist < acc + seg or j == 2)):
                    continue
                u = dist - acc
                if turn == 0:
                    out[row + i, 0], out[row + i, 1], out[row + i, 2] = x + u * math.cos(h), y + u * math.sin(h), h
                else:
                    h1 = h + sign * u / r
                    out[row + i, 0] = cx + sign * r * math.sin(h1)
                    out[row + i, 1] = cy - sign * r * math.cos(h1)
                    out[row + i, 2] = h1
            x, y, h = _advance(x, y, h, turn, seg, r)
            acc += seg
        owner[row: row + counts[p]] = p
        row += counts[p]
    return out, owner


@njit(cache=True)
def point_at(q0, turns, lengths, rho, dist):
    """Pose ``(3,)`` at arc length ``dist`` (m) along the Dubins path from ``q0 (3,)`` with turn codes
    ``turns (3,)``, segment lengths ``lengths (3,)`` (m) and radius ``rho`` (m)."""
    x, y, h = q0[0], q0[1], q0[2]
    for j in range(3):
        step = min(lengths[j], dist)
        x, y, h = _advance(x, y, h, turns[j], step, rho)
        dist -= step
        if dist <= 0:
            break
    return np.array([x, y, h])


KERNELS = (word_lengths, shortest_words, sample_paths, point_at)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the argument types :mod:`ca3p_planner.dubins` passes."""
    q0, q1, rho = np.zeros((1, 3)), np.array([[0.1, 0.0, 0.0]]), np.array([0.1])
    word_lengths(q0, q1, rho)
    _, seg, _ = shortest_words(q0, q1, rho)
    sample_paths(q0, WORD_TURNS[:1], seg, rho, 0.01)
    point_at(q0[0], WORD_TURNS[0], seg[0], 0.1, 0.05)
