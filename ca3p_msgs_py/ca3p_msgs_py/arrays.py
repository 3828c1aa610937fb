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


def kernel_array(a, shape: tuple | None = None, dtype=np.float64) -> np.ndarray:
    """``a`` as compiled kernels take it: C-contiguous, writeable (numba types a read-only array apart, so a
    broadcast view would compile a second signature), of ``dtype``, broadcast to ``shape`` when given."""
    if type(a) is np.ndarray and shape is None and a.dtype == dtype and a.flags.c_contiguous and a.flags.writeable:
        return a  # already as the kernels take it (the common case on the hot paths)
    a = np.asarray(a, dtype)
    if shape is not None and a.shape != shape:
        a = np.broadcast_to(a, shape)
    if not a.flags.c_contiguous or not a.flags.writeable:
        a = np.array(a, dtype, order="C")
    return a


def flat_batch(a, shape: tuple, *tail: int, dtype=np.float64) -> np.ndarray:
    """``a`` broadcast to ``shape + tail`` as one flat batch ``(prod(shape), *tail)`` of ``dtype``, in the form
    of :func:`kernel_array` (one argument type whatever the caller's shapes)."""
    return kernel_array(kernel_array(a, shape + tail, dtype).reshape((-1, *tail)), dtype=dtype)
