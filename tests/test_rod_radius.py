"""One rod radius: ``tabletop.yaml`` (selected by ``CA3P_TABLETOP``) moves the rod of every component at once.

Each component runs in its own process (``_rod_probe.py``) with a temporary tabletop file whose rod is 20 mm
thick, and reports the radius it uses: planner, validator, plan markers, sim (the rod's collision cylinder in
pybullet) and controller must all use 10 mm.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from ca3p_msgs_py.environment import ros_environment
from ca3p_msgs_py.tabletop import TABLETOP_ENV, default_tabletop_path, load_tabletop

PROBE = Path(__file__).resolve().parent / "_rod_probe.py"
RADIUS = 0.010  #: m, half the temporary file's 20 mm rod
SHIPPED = load_tabletop(default_tabletop_path()).rod_radius  #: m, the shipped rod's (7.5 mm)


def write_tabletop(path: Path, diameter: float) -> Path:
    """The shipped tabletop file with another rod diameter (m)."""
    d = yaml.safe_load(default_tabletop_path().read_text())
    d["robot"]["rod"]["diameter"] = diameter
    path.write_text(yaml.safe_dump(d))
    return path


def probe(component: str, tabletop: Path | None, plan_path: Path) -> dict:
    env = ros_environment(dict(os.environ))
    env.pop(TABLETOP_ENV, None)
    if tabletop is not None:
        env[TABLETOP_ENV] = str(tabletop)
    proc = subprocess.run([sys.executable, str(PROBE), component, str(plan_path)], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def thick(tmp_path_factory):
    """The temporary tabletop file (20 mm rod), the plan the planner makes under it, and the planner's probe."""
    tmp = tmp_path_factory.mktemp("rod")
    tabletop, plan_path = write_tabletop(tmp / "tabletop.yaml", 2 * RADIUS), tmp / "plan.json"
    return tabletop, plan_path, probe("planner", tabletop, plan_path)


def test_planner_uses_the_tabletop_rod(thick):
    out = thick[2]
    assert out["modules"] == pytest.approx([RADIUS] * 3)
    assert out["plan_rod_gap_min"] == pytest.approx(RADIUS, abs=1e-6)  # every rod point 10 mm off the target
    assert out["plan_rod_gap_max"] == pytest.approx(RADIUS, abs=1e-6)


def test_validator_uses_the_tabletop_rod(thick):
    tabletop, plan_path, _ = thick
    out = probe("validator", tabletop, plan_path)
    assert out["modules"] == pytest.approx([RADIUS])
    assert out["violations"] == []
    # the same plan against the shipped rod: every rod point is 2.5 mm off where a 7.5 mm rod would be
    assert "bad_rod" in probe("validator", None, plan_path)["violations"]


def test_plan_markers_use_the_tabletop_rod(thick):
    tabletop, plan_path, _ = thick
    assert probe("markers", tabletop, plan_path)["drawn_radius"] == pytest.approx(RADIUS)
    assert probe("markers", None, plan_path)["drawn_radius"] == pytest.approx(SHIPPED)


def test_sim_rod_collides_with_the_tabletop_radius(thick):
    tabletop, plan_path, _ = thick
    out, shipped = probe("sim", tabletop, plan_path), probe("sim", None, plan_path)
    assert out["tabletop_rod_radius"] == pytest.approx(RADIUS)
    # rays measure the radius plus Bullet's collision margin (about 1 mm): the thick rod is 2.5 mm wider all round
    assert out["collision_radius_max"] - out["collision_radius_min"] < 1e-4
    assert out["collision_radius_min"] - shipped["collision_radius_max"] == pytest.approx(RADIUS - SHIPPED, abs=2e-4)
    assert RADIUS <= out["collision_radius_min"] < RADIUS + 0.0015


def test_controller_uses_the_tabletop_rod(thick):
    tabletop, plan_path, _ = thick
    out = probe("controller", tabletop, plan_path)
    assert out["modules"] == pytest.approx([RADIUS] * 4)
    assert out["plan_rod_gap_min"] == pytest.approx(RADIUS, abs=1e-6)
    assert out["plan_rod_gap_max"] == pytest.approx(RADIUS, abs=1e-6)
    assert probe("controller", None, plan_path)["modules"] == pytest.approx([SHIPPED] * 4)


def test_a_file_with_another_rod_is_refused_unless_active(tmp_path, monkeypatch):
    """A node's tabletop file may not give the rod another radius than the model's: it names both files."""
    monkeypatch.delenv(TABLETOP_ENV, raising=False)
    other = write_tabletop(tmp_path / "thick.yaml", 2 * RADIUS)
    with pytest.raises(ValueError, match=f"rod diameter 0.02 m differs.*{TABLETOP_ENV}="):
        load_tabletop(other)
    same = write_tabletop(tmp_path / "moved_camera.yaml", 2 * SHIPPED)
    assert load_tabletop(same).rod_radius == pytest.approx(SHIPPED)


@pytest.mark.ros
def test_a_node_refuses_a_tabletop_file_with_another_rod(tmp_path):
    """The controller node given ``tabletop_file`` with a 20 mm rod while the active file's is 15 mm: exit code 2,
    the reason (both files, the variable to set) on stderr."""
    from ca3p_msgs_py.process import resolve_executable

    other = write_tabletop(tmp_path / "thick.yaml", 2 * RADIUS)
    env = ros_environment(dict(os.environ))
    env.pop(TABLETOP_ENV, None)
    proc = subprocess.run([resolve_executable("ca3p-controller-node"), "--ros-args", "-p", f"tabletop_file:={other}"],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert "differs" in proc.stderr and TABLETOP_ENV in proc.stderr and str(other) in proc.stderr
