"""Every node's parameters come from one table: the shipped parameter files hold only overrides of its
defaults, the defaults are the config dataclasses', one name (``scene_file``, ``tabletop_file``) means
one thing on every node, and ``--help`` lists the table without starting ROS."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from ca3p_bringup import bringup_config as bc
from ca3p_controller.supervisor import SupervisorConfig
from ca3p_msgs_py.environment import ros_environment
from ca3p_msgs_py.parameters import SCENE_FILE, TABLETOP_FILE
from ca3p_msgs_py.tabletop import load_tabletop
from ca3p_perception.pipeline import PerceptionConfig
from ca3p_planner.service import ServiceSettings

from ca3p_controller import parameters as controller_params
from ca3p_perception import parameters as perception_params
from ca3p_planner import parameters as planner_params
from ca3p_sim import parameters as sim_params

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
#: bringup node key -> (parameters module, executable on the venv's PATH)
NODES = {"planner": (planner_params, "ca3p-planner-node"), "controller": (controller_params, "ca3p-controller-node"),
         "perception": (perception_params, "ca3p-perception-node"), "sim": (sim_params, "ca3p-sim-node")}
#: parameters rclpy declares on every node itself (not in the tables)
RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")


def _params_file(key: str) -> tuple[str, dict]:
    spec = _specs()[key]
    path = ROOT / spec.package / "config" / spec.params_file
    data = yaml.safe_load(path.read_text())
    assert list(data) == [spec.node_name], f"{path}: one section, the node's name {spec.node_name}"
    return str(path), data[spec.node_name]["ros__parameters"] or {}


def _specs() -> dict[str, bc.NodeSpec]:
    d = bc.load_defaults(ROOT / "bringup" / "config" / "bringup.yaml")
    return {k: bc.NodeSpec.from_dict(k, v) for k, v in d["node_specs"].items()}


@pytest.mark.parametrize("key", NODES)
def test_each_shipped_parameter_file_holds_only_overrides_of_its_nodes_table(key):
    module, _ = NODES[key]
    table = module.TABLE
    assert _specs()[key].node_name == table.node
    path, values = _params_file(key)
    for name, value in values.items():
        assert name in table or name in RCLPY_PARAMETERS, f"{path}: {name} is no parameter of {table.node}"
        if name in table:
            assert table.check(name, value) is None, f"{path}: {table.check(name, value)}"
            assert value != table[name].default, f"{path}: {name} = {value!r} is the default: leave it out"


def test_the_parameters_the_bringup_sets_exist_on_the_nodes():
    specs = _specs()
    assert "scene_param" not in (ROOT / "bringup" / "config" / "bringup.yaml").read_text()
    for key, (module, _) in NODES.items():
        if specs[key].seed_param:
            assert specs[key].seed_param in module.TABLE, key
    for name in ("real_time_factor", "camera_rate"):  # the bringup's own options for the sim
        assert name in sim_params.TABLE


def test_one_name_for_the_scene_and_the_tabletop_on_every_node():
    for key, (module, _) in NODES.items():
        names = module.TABLE.names
        assert SCENE_FILE in names and "scene" not in names and "tabletop" not in names, key
        assert module.TABLE[SCENE_FILE].read_only, key
        if key != "planner":  # the planner reads no tabletop
            assert TABLETOP_FILE in names, key


def test_the_node_defaults_are_the_config_dataclasses_defaults():
    assert planner_params.settings_from(planner_params.TABLE.defaults()) == ServiceSettings()
    base = SupervisorConfig()
    assert controller_params.supervisor_config(controller_params.TABLE.defaults(), base) == base
    assert (base.max_replans, base.max_plan_failures, base.clear_view) == (12, 5, True)  # the node's, issue 19
    tabletop = load_tabletop()
    assert perception_params.core_config(perception_params.TABLE.defaults(), tabletop) == \
        PerceptionConfig.from_tabletop(tabletop)
    assert sim_params.loop_config(sim_params.TABLE.defaults()) == sim_params.SimLoopConfig()


@pytest.mark.parametrize("key", NODES)
def test_node_help_lists_its_parameters_plainly_and_starts_no_ros(key, tmp_path):
    module, exe = NODES[key]
    log_dir = tmp_path / "ros_log"
    log_dir.mkdir()
    env = ros_environment()
    env["ROS_LOG_DIR"] = str(log_dir)
    r = subprocess.run([str(BIN / exe), "--help"], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    out = r.stdout
    for p in module.TABLE:
        assert f"\n  {p.name} ({p.type_name}, default " in out, p.name
        if p.unit:
            assert f" {p.unit}" in out.split(f"\n  {p.name} (")[1].split("\n")[0], p.name
        if p.range_text():
            assert p.range_text() in out, p.name
    for markup in ("``", ":class:", ":mod:", ":func:", ":meth:", "pybullet build time"):
        assert markup not in out + r.stderr, markup
    assert list(log_dir.iterdir()) == [], "--help must not initialise ROS (rclpy.init writes a log here)"


def test_docs_contract_lists_every_node_parameter_with_its_node():
    doc = (ROOT / "docs" / "contract.md").read_text()
    for module, _ in NODES.values():
        table = module.TABLE
        row = next((line for line in doc.splitlines() if line.startswith(f"| `{table.node}` (")), None)
        assert row is not None, table.node
        start_up, run_time = row.split(" | ")[1:3]
        for p in table:
            assert f"`{p.name}`" in (start_up if p.read_only else run_time), (table.node, p.name)
