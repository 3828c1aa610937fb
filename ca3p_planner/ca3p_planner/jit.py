"""Compiled kernels: found, warmed before the clock starts, and their cache use reported.

numba compiles a kernel the first time it is called with a new signature and, with ``cache=True``, stores the
machine code beside the source (``__pycache__``) or, where that folder is read-only (a system or colcon
install), in the user's cache directory; ``NUMBA_CACHE_DIR`` overrides both. :func:`warm_up` pays that cost
once per process, before the planner's clock and before the node answers its first ``/plan``.
"""

from __future__ import annotations

import importlib
import pkgutil
import time
from dataclasses import dataclass

#: Kernel modules outside :mod:`ca3p_planner.kernels` (the shared pusher-slider model).
SHARED_KERNEL_MODULES = ("ca3p_msgs_py.mechanics_kernels",)


@dataclass(frozen=True)
class WarmUp:
    """What :func:`warm_up` did: wall seconds, and per kernel (``module.name``) the signatures it now holds,
    how many of them came from numba's cache and how many were compiled."""

    seconds: float
    signatures: dict[str, int]
    cache_hits: dict[str, int]
    compiled: dict[str, int]

    def summary(self) -> str:
        return (f"{len(self.signatures)} kernels warm in {self.seconds:.2f} s "
                f"({sum(self.cache_hits.values())} signatures from the cache, {sum(self.compiled.values())} compiled)")


def kernel_modules() -> list:
    """Every kernel module, imported: those of :mod:`ca3p_planner.kernels` and :data:`SHARED_KERNEL_MODULES`."""
    from ca3p_planner import kernels

    names = [f"{kernels.__name__}.{m.name}" for m in pkgutil.iter_modules(kernels.__path__)]
    mods = []
    for name in [*SHARED_KERNEL_MODULES, *sorted(names)]:
        try:
            mods.append(importlib.import_module(name))
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
    return mods


def dispatchers() -> dict[str, object]:
    """``{"module.kernel": numba dispatcher}`` for every kernel of every kernel module."""
    return {f"{m.__name__}.{k.__name__}": k for m in kernel_modules() for k in getattr(m, "KERNELS", ())}


def signature_counts() -> dict[str, int]:
    """How many compiled signatures each kernel holds in this process."""
    return {name: len(k.signatures) for name, k in dispatchers().items()}


def warm_up() -> WarmUp:
    """Call every kernel module's ``warm_up()``; return the wall time and the cache's part in it."""
    t0 = time.perf_counter()
    for m in kernel_modules():
        if hasattr(m, "warm_up"):
            m.warm_up()
    seconds = time.perf_counter() - t0
    ks = dispatchers()
    return WarmUp(seconds=seconds, signatures=signature_counts(),
                  cache_hits={n: sum(k.stats.cache_hits.values()) for n, k in ks.items()},
                  compiled={n: sum(k.stats.cache_misses.values()) for n, k in ks.items()})


def main(argv=None) -> int:
    """``python -m ca3p_planner.jit [--json]``: warm (compile or load) every kernel and say what it took."""
    import argparse
    import dataclasses
    import json

    p = argparse.ArgumentParser(prog="python -m ca3p_planner.jit", description=main.__doc__)
    p.add_argument("--json", action="store_true", help="print the WarmUp record as one JSON line")
    args = p.parse_args(argv)
    report = warm_up()
    if args.json:
        print(json.dumps(dataclasses.asdict(report)))
    else:
        print(f"ca3p_planner.jit: {report.summary()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
