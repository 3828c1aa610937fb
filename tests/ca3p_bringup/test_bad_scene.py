"""A bad scene file: the bringup and every node stop at start with exit 2 and "FILE: field: message".

The nodes get the file the way the bringup passes it (its scene parameter); each is a real process.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from ca3p_bringup import bringup_config as bc
from ca3p_msgs_py.paths import DATA_DIR
from ca3p_msgs_py.testing import ProcessGroup

pytest.importorskip("rclpy")

BIN = Path(sys.executable).parent
SCENE_TEXT = (DATA_DIR / "scenes" / "paper_scene0.json").read_text()


#: Object heights that broke the reader before: a ValueError (5000 digits) and an OverflowError (1e400).
HEIGHTS = {"int_5000_digits": "9" * 5000, "int_1e400": "1" + "0" * 400}


def _bad_scene(folder: Path, height: str) -> Path:
    """paper_scene0 with the object height written as ``height``."""
    assert '"object_height": 0.05' in SCENE_TEXT
    path = folder / "bad.json"
    path.write_text(SCENE_TEXT.replace('"object_height": 0.05', f'"object_height": {height}', 1))
    return path


@pytest.mark.parametrize("height", HEIGHTS.values(), ids=HEIGHTS.keys())
def test_bringup_with_a_bad_scene_exits_2_naming_file_and_field(tmp_path, height):
    bad = _bad_scene(tmp_path, height)
    r = subprocess.run([str(BIN / "ca3p-bringup"), "--scene", str(bad), "--headless", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert f"{bad}: object_height: " in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "o").exists()


@pytest.mark.ros
@pytest.mark.parametrize("height", HEIGHTS.values(), ids=HEIGHTS.keys())
@pytest.mark.parametrize("key", bc.NODE_KEYS)
def test_a_node_given_a_bad_scene_file_exits_2_naming_file_and_field(tmp_path, key, height):
    bad = _bad_scene(tmp_path, height)
    cfg = bc.parse_command_line(["--scene", str(bad), "--headless", "--out", str(tmp_path / "o")])
    launch = bc.node_launch(cfg, key)
    assert f"scene_file:={bad}" in launch.ros_args
    with ProcessGroup(log_dir=tmp_path) as group:
        proc = group.start(launch.argv, name=key, ros_args=launch.ros_args)
        code = proc.wait(90)
        log = proc.log_text()
    assert code == 2, log[-3000:]
    assert f"{bad}: object_height: " in log and "Traceback" not in log, log[-3000:]
