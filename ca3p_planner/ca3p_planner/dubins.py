"""Dubins paths (shortest curvature-bounded paths of a forward-only car): the Python face of
:mod:`ca3p_planner.kernels.dubins`.

Poses ``(x, y, heading)`` in metres and radians; ``rho`` the minimum turning radius (m). The six
words LSL, RSR, LSR, RSL, RLR, LRL follow Shkel & Lumelsky (2001) in the form of A. Walker's
``dubins`` library; segment lengths are returned in metres (arc length along the path).
``L`` turns counter-clockwise (heading increases), ``R`` clockwise. Batched functions make one kernel call.
"""

from __future__ import annotations

import math

import numpy as np
from ca3p_msgs_py.arrays import flat_batch, kernel_array

from .kernels import dubins as kernels

WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
_TURN = {"L": 1, "S": 0, "R": -1}


def _pairs(q0, q1, rho):
    """The batch shape of poses ``q0``, ``q1 (..., 3)`` and radii ``rho``, and the three as flat kernel inputs."""
    q0, q1 = np.broadcast_arrays(np.asarray(q0, float), np.asarray(q1, float))
    rho = np.asarray(rho, float)
    shape = np.broadcast_shapes(q0.shape[:-1], rho.shape)
    return shape, flat_batch(q0, shape, 3), flat_batch(q1, shape, 3), flat_batch(rho, shape)


def _turns(words) -> np.ndarray:
    """Turn codes ``(C, 3)`` (+1 L, 0 S, -1 R) of three-letter words."""
    return np.array([[_TURN[k] for k in w] for w in words], dtype=np.int64).reshape(-1, 3)


def word_lengths(q0, q1, rho) -> np.ndarray:
    """Segment lengths (m) of all six words from ``q0 (..., 3)`` to ``q1 (..., 3)``: ``(..., 6, 3)``.

    ``rho`` may be an array broadcasting with the poses' leading axes. Infeasible words get ``inf``.
    """
    shape, *args = _pairs(q0, q1, rho)
    return kernels.word_lengths(*args).reshape(shape + (6, 3))


def shortest_length(q0, q1, rho: float) -> np.ndarray:
    """Length (m) of the shortest Dubins path from each ``q0`` to ``q1`` (broadcasts)."""
    shape, *args = _pairs(q0, q1, rho)
    return kernels.shortest_words(*args)[2].reshape(shape)


def shortest_path(q0, q1, rho: float) -> tuple[str, np.ndarray]:
    """The shortest word and its three segment lengths (m) from pose ``q0`` to ``q1``."""
    words, lengths = shortest_paths(q0, q1, rho)
    return words[0], lengths[0]


def shortest_paths(q0, q1, rho) -> tuple[list[str], np.ndarray]:
    """:func:`shortest_path` of each pose in ``q0 (..., 3)`` (flattened, broadcast with ``q1`` and ``rho``):
    the words and their segment lengths ``(N, 3)`` (m)."""
    _, *args = _pairs(q0, q1, rho)
    k, lengths, _ = kernels.shortest_words(*args)
    return [WORDS[i] for i in k], lengths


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
    """Poses every ``ds`` (m) along a Dubins path, both ends included: ``(N, 3)``."""
    return sample_paths(np.asarray(q0, float)[None], [word], np.asarray(lengths, float)[None], [rho], ds)[0]


def sample_paths(q0, words, lengths, rho, ds: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sample_path` of ``C`` paths in one batch: start poses ``q0 (C, 3)``, ``words`` (C), segment lengths
    ``(C, 3)`` (m), radii ``rho (C,)`` (m). Returns the poses of every path one after the other ``(N, 3)`` and
    the index of each pose's path ``(N,)``."""
    q0 = kernel_array(q0).reshape(-1, 3)
    return kernels.sample_paths(q0, _turns(words), kernel_array(lengths).reshape(-1, 3),
                                flat_batch(np.asarray(rho, float), (len(q0),)), float(ds))


def point_at(q0, word: str, lengths, rho: float, dist: float) -> np.ndarray:
    """Pose at arc length ``dist`` (m) along a Dubins path."""
    return kernels.point_at(kernel_array(q0), _turns([word])[0], kernel_array(lengths), float(rho), float(dist))


def segment_at(word: str, lengths, dist: float) -> str:
    """Segment kind ('L', 'S' or 'R') that covers arc length ``dist`` (m)."""
    acc = 0.0
    for kind, seg in zip(word, lengths):
        acc += float(seg)
        if dist < acc:
            return kind
    return word[-1]
