"""colcon (from PyPI) builds the six ament_python packages the way a ROS 2 Jazzy machine would.

In a temporary workspace (the package folders symlinked into ``src/``) ``colcon build`` must produce
``install/<pkg>/lib/<pkg>/<executable>`` for every console script each ``setup.py`` declares (what
``ros2 run <pkg> <executable>`` runs, found through the ament index), and the installed
``ca3p-scene`` must run from the install space with the installed package data.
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

pytestmark = pytest.mark.slow


def package_name(folder: Path) -> str:
    return ET.parse(folder / "package.xml").getroot().findtext("name").strip()


def console_scripts(folder: Path) -> list[str]:
    """Executable names in ``entry_points["console_scripts"]`` of the folder's setup.py (parsed, not run)."""
    tree = ast.parse((folder / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            for kw in node.keywords:
                if kw.arg == "entry_points":
                    try:
                        entries = ast.literal_eval(kw.value)
                    except ValueError as exc:
                        raise AssertionError(f"{folder}/setup.py: entry_points must be a literal dict") from exc
                    return [e.split("=")[0].strip() for e in entries.get("console_scripts", []) if e.strip()]
            return []
    raise AssertionError(f"{folder}/setup.py: no setup(...) call")


def test_console_script_parser_reads_the_declared_names():
    assert "ca3p-scene" in console_scripts(REPO / "ca3p_msgs_py")
    assert package_name(REPO / "bringup") == "ca3p_bringup"


def build_env(workspace: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != BOOTSTRAP_GUARD and not k.startswith("COLCON")}
    env["AMENT_PREFIX_PATH"] = str(VENV)
    env["VIRTUAL_ENV"] = str(VENV)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["COLCON_HOME"] = str(workspace / ".colcon")  # ignore a user's colcon defaults
    env.pop("PYTHONPATH", None)
    return env


def test_colcon_build_installs_every_console_script_where_ros2_run_finds_it(tmp_path):
    colcon = VENV / "bin" / "colcon"
    assert colcon.is_file(), f"colcon is not installed in {VENV} (requirements.txt: colcon-common-extensions)"
    src = tmp_path / "src"
    src.mkdir()
    expected: dict[str, list[str]] = {}
    for folder in PACKAGE_FOLDERS:
        (src / folder).symlink_to(REPO / folder, target_is_directory=True)
        expected[package_name(REPO / folder)] = console_scripts(REPO / folder)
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


def _quote(s: str) -> str:
    return "'" + s.replace("'", "'\"'\"'") + "'"
