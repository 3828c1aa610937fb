"""Small-array helpers for the hot paths of the model and the planner (arrays of a few elements, where
numpy's call overhead rules)."""

from __future__ import annotations

import numpy as np


def stack_last(*parts) -> np.ndarray:
    """``np.stack(np.broadcast_arrays(*parts), axis=-1)`` as float64, with less overhead: the parts (arrays or
    scalars) broadcast to one shape ``S``; returns ``S + (len(parts),)``."""
    shapes = [np.shape(p) for p in parts]
    shape = shapes[0] if all(s == shapes[0] for s in shapes) else np.broadcast_shapes(*shapes)
    out = np.empty(shape + (len(parts),))
    for i, part in enumerate(parts):
        out[..., i] = part
    return out


def flat_batch(a, shape: tuple, *tail: int, dtype=np.float64) -> np.ndarray:
    """``a`` broadcast to ``shape + tail`` as one flat C-contiguous batch ``(prod(shape), *tail)`` of ``dtype``:
    the form compiled kernels take (one argument type whatever the caller's shapes)."""
    a = np.asarray(a, dtype)
    if a.shape != shape + tail:
        a = np.broadcast_to(a, shape + tail)
    return np.ascontiguousarray(a.reshape((-1, *tail)))
