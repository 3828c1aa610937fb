"""colcon (from PyPI) builds the six ament_python packages the way a ROS 2 Jazzy machine would.

In a temporary workspace (the package folders symlinked into ``src/``) ``colcon build`` must produce
``install/<pkg>/lib/<pkg>/<executable>`` for every console script each ``setup.py`` declares and for every
ros2-run name in the package's ``scripts/`` (what ``ros2 run <pkg> <executable>`` runs, found through the ament
index), the ros2-run names must start from the install space, and the installed ``ca3p-scene`` must run there
with the installed package data.

The fast tests here hold the naming rule: a virtual environment's PATH gets the ``ca3p-*`` console scripts, one
name per entry point, and the generic ros2-run names (``planner_node``, ``bringup``, ...) live in ``scripts/``
only, which setup.py installs into ``lib/<pkg>/``.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ca3p_msgs_py.environment import BOOTSTRAP_GUARD

REPO = Path(__file__).resolve().parents[2]
PACKAGE_FOLDERS = ["ca3p_msgs_py", "ca3p_planner", "ca3p_controller", "ca3p_perception", "ca3p_sim", "bringup"]
VENV = Path(sys.prefix)
VENV_PY = Path(sys.executable)
PY_SITE = f"python{sys.version_info.major}.{sys.version_info.minor}"

#: The ros2-run names of each package folder (``ros2 run <pkg> <name>``) and the console script each stands for.
ROS2_RUN_NAMES = {
    "ca3p_planner": {"planner_node": "ca3p-planner-node"},
    "ca3p_controller": {"controller_node": "ca3p-controller-node"},
    "ca3p_perception": {"perception_node": "ca3p-perception-node"},
    "ca3p_sim": {"sim_node": "ca3p-sim-node"},
    "bringup": {"bringup": "ca3p-bringup", "record": "ca3p-record", "replay": "ca3p-replay"},
}


def package_name(folder: Path) -> str:
    return ET.parse(folder / "package.xml").getroot().findtext("name").strip()


def console_scripts(folder: Path) -> list[str]:
    """Executable names in ``entry_points["console_scripts"]`` of the folder's setup.py (parsed, not run)."""
    return list(console_script_targets(folder))


def console_script_targets(folder: Path) -> dict[str, str]:
    """``{name: "module:function"}`` of ``entry_points["console_scripts"]`` in the folder's setup.py (parsed)."""
    tree = ast.parse((folder / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            for kw in node.keywords:
                if kw.arg == "entry_points":
                    try:
                        entries = ast.literal_eval(kw.value)
                    except ValueError as exc:
                        raise AssertionError(f"{folder}/setup.py: entry_points must be a literal dict") from exc
                    pairs = [e.split("=", 1) for e in entries.get("console_scripts", []) if e.strip()]
                    return {name.strip(): target.strip() for name, target in pairs}
            return {}
    raise AssertionError(f"{folder}/setup.py: no setup(...) call")


def ros2_run_scripts(folder: Path) -> list[str]:
    """The ros2-run names a package folder ships: the files of its ``scripts/`` (installed into lib/<pkg>/)."""
    scripts = folder / "scripts"
    return sorted(p.name for p in scripts.iterdir()) if scripts.is_dir() else []


def test_console_script_parser_reads_the_declared_names():
    assert "ca3p-scene" in console_scripts(REPO / "ca3p_msgs_py")
    assert console_script_targets(REPO / "ca3p_planner")["ca3p-plan"] == "ca3p_planner.cli_plan:main"
    assert package_name(REPO / "bringup") == "ca3p_bringup"


def test_console_scripts_are_the_ca3p_names_one_per_entry_point():
    seen: dict[str, str] = {}
    for folder in PACKAGE_FOLDERS:
        for name, target in console_script_targets(REPO / folder).items():
            assert name.startswith("ca3p-"), f"{folder}/setup.py: console script {name!r} is not a ca3p-* name"
            assert target not in seen, f"{name!r} and {seen[target]!r} both run {target}: one name per entry point"
            seen[target] = name


def test_the_ros2_run_names_are_scripts_for_lib_pkg_only_each_running_its_console_scripts_entry_point():
    for folder in PACKAGE_FOLDERS:
        expected = ROS2_RUN_NAMES.get(folder, {})
        assert ros2_run_scripts(REPO / folder) == sorted(expected), folder
        targets = console_script_targets(REPO / folder)
        for name, console_name in expected.items():
            script = REPO / folder / "scripts" / name
            assert os.access(script, os.X_OK), f"{script} is not executable"
            text = script.read_text()
            assert text.startswith("#!/usr/bin/env python3\n"), script
            module, function = targets[console_name].split(":")
            assert f"from {module} import {function}\n" in text, (script, targets[console_name])
        # a virtual environment's PATH holds the console scripts, never a generic name
        bin_dir = VENV / "bin"
        assert not [n for n in expected if (bin_dir / n).exists()], f"generic names on {bin_dir}"
        assert all((bin_dir / n).is_file() for n in targets), f"console scripts of {folder} missing in {bin_dir}"


def build_env(workspace: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != BOOTSTRAP_GUARD and not k.startswith("COLCON")}
    env["AMENT_PREFIX_PATH"] = str(VENV)
    env["VIRTUAL_ENV"] = str(VENV)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["COLCON_HOME"] = str(workspace / ".colcon")  # ignore a user's colcon defaults
    env.pop("PYTHONPATH", None)
    return env


@pytest.mark.slow
def test_colcon_build_installs_every_console_script_where_ros2_run_finds_it(tmp_path):
    colcon = VENV / "bin" / "colcon"
    assert colcon.is_file(), f"colcon is not installed in {VENV} (requirements.txt: colcon-common-extensions)"
    src = tmp_path / "src"
    src.mkdir()
    expected: dict[str, list[str]] = {}
    for folder in PACKAGE_FOLDERS:
        (src / folder).symlink_to(REPO / folder, target_is_directory=True)
        expected[package_name(REPO / folder)] = console_scripts(REPO / folder) + ros2_run_scripts(REPO / folder)
    env = build_env(tmp_path)
    build = subprocess.run(
        [str(colcon), "--log-base", "log", "build", "--base-paths", "src", "--build-base", "build",
         "--install-base", "install", "--event-handlers", "console_cohesion+", "summary+", "status-"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, f"colcon build failed\n{build.stdout[-6000:]}\n{build.stderr[-3000:]}"
    assert f"{len(PACKAGE_FOLDERS)} packages finished" in build.stdout, build.stdout[-3000:]
    install = tmp_path / "install"
    missing = [f"install/{pkg}/lib/{pkg}/{exe}" for pkg, exes in expected.items() for exe in exes
               if not os.access(install / pkg / "lib" / pkg / exe, os.X_OK)]
    assert not missing, f"not installed (or not executable): {missing}"

    # in the sourced install space: the ament index resolves each package to its install prefix, as ros2 run does
    probe = ("import json; from ament_index_python.packages import get_package_prefix; "
             f"print(json.dumps({{p: get_package_prefix(p) for p in {sorted(expected)!r}}}))")
    shell = f"source install/setup.bash && {VENV_PY} -c {_quote(probe)}"
    found = subprocess.run(["bash", "-c", shell], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    prefixes = json.loads(found.stdout.strip().splitlines()[-1])
    assert prefixes == {p: str(install / p) for p in expected}

    exe = install / "ca3p_msgs_py" / "lib" / "ca3p_msgs_py" / "ca3p-scene"
    shell = (f"source install/setup.bash && {exe} --help && {exe} list && "
             f"{VENV_PY} -c 'import ca3p_msgs_py.scene_io as m; print(m.__file__)'")
    run = subprocess.run(["bash", "-c", shell], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, f"{run.stdout}\n{run.stderr}"
    out = run.stdout.splitlines()
    assert out[0].startswith("usage: ca3p-scene"), run.stdout
    assert {"paper_scene0", "paper_scene4", "ur5_tabletop"} <= set(out)  # package data installed
    site = install / "ca3p_msgs_py" / "lib" / PY_SITE / "site-packages"
    assert out[-1].startswith(str(site)), f"ca3p_msgs_py imported from {out[-1]}, not from the install space"

    # every ros2-run name starts from the install space (its --help: the module it imports is found there)
    for folder, names in ROS2_RUN_NAMES.items():
        pkg = package_name(REPO / folder)
        for name in names:
            exe = install / pkg / "lib" / pkg / name
            run = subprocess.run(["bash", "-c", f"source install/setup.bash && {exe} --help"], cwd=tmp_path, env=env,
                                 capture_output=True, text=True, timeout=120)
            assert run.returncode == 0 and "usage" in run.stdout.lower(), f"{pkg}/{name}\n{run.stdout}\n{run.stderr}"


def _quote(s: str) -> str:
    return "'" + s.replace("'", "'\"'\"'") + "'"
