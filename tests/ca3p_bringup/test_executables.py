"""Where the bringup finds a node's executable: a colcon install first, then the console script, then python -m."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from ca3p_bringup.executables import ExecutableNotFound, installed_executable, node_command


def _exe(path: Path, executable: bool = True) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("#!/bin/sh\n")
    path.chmod(0o755 if executable else 0o644)
    return path


def test_a_colcon_install_comes_before_the_console_script_and_python_m(tmp_path):
    isolated = _exe(tmp_path / "ws/install/ca3p_sim/lib/ca3p_sim/ca3p-sim-node")
    env = {"AMENT_PREFIX_PATH": os.pathsep.join([str(tmp_path / "other"), str(tmp_path / "ws/install/ca3p_sim")])}
    assert node_command("ca3p_sim", "ca3p-sim-node", "ca3p_sim.node", env) == [str(isolated)]
    # the console script of the running interpreter's environment when no install prefix has it
    assert node_command("ca3p_sim", "ca3p-sim-node", "ca3p_sim.node", {}) == [
        str(Path(sys.executable).parent / "ca3p-sim-node")]
    # COLCON_PREFIX_PATH (a sourced workspace's install/): isolated layout, then a merged one
    assert installed_executable("ca3p_sim", "ca3p-sim-node", {"COLCON_PREFIX_PATH": str(tmp_path / "ws/install")}) \
        == str(isolated)
    merged = _exe(tmp_path / "merged/lib/ca3p_sim/ca3p-sim-node")
    assert installed_executable("ca3p_sim", "ca3p-sim-node", {"COLCON_PREFIX_PATH": str(tmp_path / "merged")}) \
        == str(merged)


def test_a_file_without_the_execute_bit_is_not_an_executable_and_python_m_is_the_last_resort(tmp_path):
    _exe(tmp_path / "lib/pkg/no-such-node-xyz", executable=False)
    env = {"AMENT_PREFIX_PATH": str(tmp_path)}
    assert installed_executable("pkg", "no-such-node-xyz", env) is None
    assert node_command("pkg", "no-such-node-xyz", "json", env) == [sys.executable, "-m", "json"]
    with pytest.raises(ExecutableNotFound, match="no-such-node-xyz"):
        node_command("pkg", "no-such-node-xyz", "no_such_module_xyz", env)
