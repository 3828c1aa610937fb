"""``ca3p-scene``: list and check the shipped scenes; a bad file is exit 2 with "FILE: field: message"."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from ca3p_msgs_py.paths import DATA_DIR

BIN = Path(sys.executable).parent
SCENE_TEXT = (DATA_DIR / "scenes" / "paper_scene1.json").read_text()


def run(*args) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "ca3p-scene"), *map(str, args)], capture_output=True, text=True, timeout=120)


def test_every_listed_scene_checks_ok():
    r = run("list")
    names = r.stdout.split()
    assert r.returncode == 0 and "paper_scene0" in names and "ur5_tabletop" in names
    for name in names:
        r = run("check", name)
        assert r.returncode == 0 and r.stdout.strip() == f"{name}: ok", r.stderr


def test_shipped_scene_files_by_path_check_ok():
    for path in sorted((DATA_DIR / "scenes").glob("*.json")):
        r = run("check", path)
        assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("old, new, field", [
    ('"object_height": 0.05', '"object_height": ' + "7" * 5000, "object_height"),  # a traceback before
    ('"marker_id": 1\n', '"marker_id": 1, "mass": 1e308\n', "target.mass"),  # passed before
    ('"movable": true', '"movable": 1', "obstacles[0].movable"),  # exit 1 before
], ids=["int_5000_digits", "mass_1e308", "movable_not_bool"])
def test_check_a_bad_file_exits_2_naming_file_and_field(tmp_path, old, new, field):
    assert old in SCENE_TEXT
    bad = tmp_path / "bad.json"
    bad.write_text(SCENE_TEXT.replace(old, new, 1))
    r = run("check", bad)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert f"{bad}: {field}: " in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert r.stdout == ""


def test_check_help_names_exit_code_2():
    r = run("check", "--help")
    assert r.returncode == 0 and "exit 2" in r.stdout, r.stdout
