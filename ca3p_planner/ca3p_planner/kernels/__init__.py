"""The planner's compiled kernels (numba ``njit(cache=True)``), one module per concern.

Every kernel module here (and the pusher-slider kernels in :mod:`ca3p_msgs_py.mechanics_kernels`) defines

- ``KERNELS``: a tuple of its numba dispatchers, and
- ``warm_up()``: calls each kernel once with the argument types the planner passes (C-contiguous float64
  arrays, int64 indices, Python floats), so that no compilation happens while a plan is searched.

:mod:`ca3p_planner.jit` finds the modules, warms them and reports what was compiled or loaded from the cache.
"""
