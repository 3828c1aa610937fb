"""The compiled kernels: numba's cache is used across processes, and the warm-up leaves nothing to compile.

A first process warms every kernel into a fresh ``NUMBA_CACHE_DIR`` (it compiles them); a second one on
the same folder loads every signature from the cache and compiles none. In this process: after
:func:`ca3p_planner.jit.warm_up`, planning on every shipped scene with each planner compiles no new
signature (a kernel called with a type the warm-up missed would compile inside the planner's clock).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.planner import plan
from ca3p_planner.problem import PlannerOptions

from ca3p_planner import jit

#: Kernel modules that must be found (a renamed or broken one would otherwise drop out of the warm-up).
EXPECTED_MODULES = {"ca3p_msgs_py.mechanics_kernels", "ca3p_planner.kernels.polygons"}


def _warm_in_fresh_process(cache_dir) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    out = subprocess.run([sys.executable, "-m", "ca3p_planner.jit", "--json"], env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_every_kernel_module_is_found_and_has_kernels():
    names = {m.__name__ for m in jit.kernel_modules()}
    assert EXPECTED_MODULES <= names, names
    for m in jit.kernel_modules():
        assert getattr(m, "KERNELS", ()), f"{m.__name__} has no KERNELS"
        assert callable(getattr(m, "warm_up", None)), f"{m.__name__} has no warm_up()"


def test_a_second_process_loads_every_kernel_from_the_cache_the_first_filled(tmp_path):
    first = _warm_in_fresh_process(tmp_path)
    assert first["signatures"], "no kernel was warmed"
    assert sum(first["compiled"].values()) > 0 and not any(first["cache_hits"].values()), first
    second = _warm_in_fresh_process(tmp_path)
    # the same kernels; a kernel called from another one may hold one more signature when that caller came from
    # the cache (its callee's signature is loaded with it) than when the caller was compiled
    assert second["signatures"].keys() == first["signatures"].keys()
    for name, n in second["signatures"].items():
        assert n > 0, f"{name}: no signature warmed"
        assert second["compiled"][name] == 0, f"{name}: compiled again instead of loaded from the cache"
        assert second["cache_hits"][name] == n, f"{name}: {second['cache_hits'][name]} of {n} signatures from cache"
    assert any(p.suffix == ".nbi" for p in tmp_path.rglob("*")), "no numba index file in NUMBA_CACHE_DIR"


@pytest.mark.parametrize("scene", ["paper_scene0", "paper_scene1", "paper_scene2", "paper_scene3", "paper_scene4",
                                   "ur5_tabletop"])
def test_after_the_warm_up_planning_compiles_no_new_signature(scene):
    jit.warm_up()
    before = jit.signature_counts()
    for planner in ("ca3p", "ca3p-s", "rrtc"):
        plan(load_scene(scene), planner, PlannerOptions(seed=1, max_nodes=150, time_limit=60.0))
    after = jit.signature_counts()
    grown = {k: (before[k], n) for k, n in after.items() if n != before.get(k)}
    assert not grown, f"compiled during the plan (signatures before, after): {grown}"
