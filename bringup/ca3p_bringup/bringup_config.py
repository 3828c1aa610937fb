"""Command line and configuration of ``ca3p-bringup`` (pure: no rclpy).

:func:`parse_command_line` merges ``config/bringup.yaml`` (the defaults) with the command line into a
:class:`BringupConfig`; :func:`node_launch` gives the argv (installed executable, console script, else
``python -m``: :mod:`~ca3p_bringup.executables`) and
the ``--ros-args`` of one node: its package's parameter file (``--params-file``), then the bringup's
own settings (``scene_file`` on every node of the set, seed, ``use_sim_time``, the sim's rate options),
then ``--param`` overrides.
A bad option, scene or override raises :class:`BringupError` (exit code 2).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from ca3p_msgs_py.parameters import SCENE_FILE

from .executables import ExecutableNotFound
from .executables import node_command as find_node_command

NODE_KEYS = ("sim", "perception", "planner", "controller")


class BringupError(ValueError):
    """A bad command line, configuration or scene (exit code 2)."""


def package_config_dir(package: str, probe_module: str = "") -> Path | None:
    """``config/`` of a package: next to its source folder (editable/pip install), else its ament share.

    ``probe_module`` (a module of the package, e.g. ``ca3p_sim.node``) is looked up first: a bare
    package name can resolve to a namespace folder of the same name (``tests/ca3p_sim`` under pytest).
    """
    for module in (probe_module, package):
        if not module:
            continue
        try:
            spec = importlib.util.find_spec(module)
        except (ImportError, ValueError):
            spec = None
        if spec is not None and spec.origin and spec.origin not in ("built-in", "frozen"):
            candidate = Path(spec.origin).resolve().parent.parent / "config"
            if candidate.is_dir():
                return candidate
    try:
        from ament_index_python.packages import get_package_share_directory

        candidate = Path(get_package_share_directory(package)) / "config"
        if candidate.is_dir():
            return candidate
    except Exception:  # noqa: BLE001 - not registered in any ament index
        pass
    candidate = Path(sys.prefix) / "share" / package / "config"
    return candidate if candidate.is_dir() else None


@dataclass
class NodeSpec:
    """How one node is started and when it is ready (see ``config/bringup.yaml``)."""

    key: str
    package: str
    executable: str
    module: str
    node_name: str
    params_file: str = ""
    seed_param: str = ""
    sim_time: bool = False
    sim_params: dict = field(default_factory=dict)  # parameters it gets when the sim is started too
    publishes: list[str] = field(default_factory=list)
    subscribes: list[str] = field(default_factory=list)
    services: list[str] = field(default_factory=list)

    @classmethod
    def from_dict(cls, key: str, d: dict) -> NodeSpec:
        ready = d.get("ready") or {}
        try:
            return cls(key=key, package=str(d["package"]), executable=str(d.get("executable") or ""),
                       module=str(d.get("module") or ""), node_name=str(d["node_name"]),
                       params_file=str(d.get("params_file") or ""), seed_param=str(d.get("seed_param") or ""),
                       sim_time=bool(d.get("sim_time", False)), sim_params=dict(d.get("sim_params") or {}),
                       publishes=list(ready.get("publishes") or []), subscribes=list(ready.get("subscribes") or []),
                       services=list(ready.get("services") or []))
        except KeyError as exc:
            raise BringupError(f"node_specs.{key}: missing field {exc.args[0]!r}") from None


@dataclass
class BringupConfig:
    """Everything one bringup run needs (times in s: sim time unless ``wall``)."""

    scene: str
    seed: int | None
    nodes: list[str]
    specs: dict[str, NodeSpec]
    out: Path
    record: Path | None
    time_limit: float
    real_time_factor: float
    camera_rate: float
    headless: bool
    ready_timeout: float
    goal_wait: float
    settle: float
    finish_wait: float
    stop_timeout: float
    progress_period: float
    pose_rate: float
    gif: dict
    overrides: dict[str, list[tuple[str, str]]]  # node key -> [(parameter, value text)]
    argv: list[str] = field(default_factory=list)


def load_defaults(path: str | Path | None = None) -> dict:
    """``bringup.yaml`` as a dict (default: the package's ``config/bringup.yaml``)."""
    if path is None:
        cfg_dir = package_config_dir("ca3p_bringup", __name__)
        if cfg_dir is None or not (cfg_dir / "bringup.yaml").is_file():
            raise BringupError("config/bringup.yaml of ca3p_bringup not found (give --config FILE)")
        path = cfg_dir / "bringup.yaml"
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise BringupError(f"cannot read the bringup configuration {path}: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("node_specs"), dict):
        raise BringupError(f"{path}: expected a mapping with 'node_specs'")
    return data


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ca3p-bringup",
        description="Start the CA3P node set (each node its own process), send the scene's goal on goal_pose, "
                    "follow the run to its end, record it and write the results.",
        epilog="exit codes: 0 goal reached, 1 goal not reached / controller failed / time limit, 2 bad arguments "
               "or scene, 3 a node died, 4 a node never came up, 130 interrupted (SIGINT/SIGTERM)")
    p.add_argument("--scene", help="shipped scene name or ca3p-scene/1 file (default: bringup.yaml's)")
    p.add_argument("--seed", type=int, help="random seed given to the sim and the planner")
    p.add_argument("--headless", action="store_true",
                   help="no viewer windows (the sim renders offscreen in every mode; accepted for scripts)")
    p.add_argument("--rtf", type=float, help="the sim's real-time factor (0 = as fast as possible)")
    p.add_argument("--camera-rate", type=float, help="camera images per sim second (0 = no camera)")
    p.add_argument("--nodes", help=f"comma-separated nodes to start (default: {','.join(NODE_KEYS)}); one left "
                                   "out is not started, e.g. to use a real robot or camera")
    rec = p.add_mutually_exclusive_group()
    rec.add_argument("--record", metavar="FILE", help="record every topic to this MCAP file (relative: in --out)")
    rec.add_argument("--no-record", action="store_true", help="do not record")
    p.add_argument("--out", help="output folder (default: runs/<scene>-<UTC time>)")
    p.add_argument("--time-limit", type=float, help="sim s from the goal until the run fails")
    p.add_argument("--ready-timeout", type=float, help="wall s for the nodes to come up")
    p.add_argument("--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
                   help="parameter override, NODE = sim|perception|planner|controller or its package/node name "
                        "(e.g. planner:time_limit:=20.0, ca3p_sim:lockstep:=true); repeatable")
    p.add_argument("--config", help="bringup YAML (default: the package's config/bringup.yaml)")
    return p


def parse_param_override(text: str, specs: dict[str, NodeSpec]) -> tuple[str, str, str]:
    """``NODE:NAME:=VALUE`` → ``(node key, NAME, VALUE)``; NODE is a key, package or node name."""
    head, sep, value = text.partition(":=")
    node, colon, name = head.partition(":")
    if not sep or not colon or not node or not name:
        raise BringupError(f"--param {text!r}: expected NODE:NAME:=VALUE (e.g. planner:time_limit:=20.0)")
    for key, spec in specs.items():
        if node in (key, spec.package, spec.node_name):
            return key, name, value
    raise BringupError(f"--param {text!r}: unknown node {node!r} (one of {', '.join(specs)})")


_ROS_TRUE = {"y", "Y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"}
_ROS_FALSE = {"n", "N", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"}


def ros_value(text: str) -> bool | int | float | str:
    """``VALUE`` of ``--ros-args -p NAME:=VALUE`` as rcl reads it: a quoted string, a bool word, an int, a
    float, else the text (so ``20`` is an int, which a float parameter refuses)."""
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    if text in _ROS_TRUE or text in _ROS_FALSE:
        return text in _ROS_TRUE
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def check_override(spec: NodeSpec, name: str, text: str) -> None:
    """``BringupError`` where node ``spec`` would refuse ``name:=text`` at start (an unknown name, a wrong
    type, a value out of range) instead of dying with exit 2. A package without a parameter table
    (``<package>.parameters.TABLE``: the recorder) is not checked."""
    if not text:
        raise BringupError(f"--param {spec.key}:{name}:=: no value (rcl refuses an empty one; quote it: '')")
    try:
        table = importlib.import_module(f"{spec.package}.parameters").TABLE
    except (ImportError, AttributeError):
        return
    if name not in table:
        raise BringupError(f"--param {spec.key}:{name}:={text}: {table.node} has no parameter {name!r} "
                           f"(its parameters: {', '.join(table.names)})")
    value = ros_value(text)
    if problem := table.check(name, value):
        default = table[name].default
        hint = " (write it with a decimal point, e.g. 20.0)" if isinstance(default, float) and \
            isinstance(value, int) and not isinstance(value, bool) else \
            " (a string: quote it, e.g. :='1')" if isinstance(default, str) else ""
        raise BringupError(f"--param {spec.key}:{name}:={text}: {problem}{hint}")


def _positive(name: str, v: float, allow_zero: bool = False) -> float:
    v = float(v)
    if not (v >= 0 if allow_zero else v > 0) or v != v or v == float("inf"):
        raise BringupError(f"{name} must be {'>= 0' if allow_zero else '> 0'} and finite, got {v}")
    return v


def parse_command_line(argv: list[str] | None = None, now: float | None = None) -> BringupConfig:
    """Parse the command line over the YAML defaults; ``BringupError`` on a bad value."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    d = load_defaults(args.config)
    specs = {k: NodeSpec.from_dict(k, v) for k, v in d["node_specs"].items()}
    nodes = [s.strip() for s in args.nodes.split(",") if s.strip()] if args.nodes is not None else list(d["nodes"])
    bad = [n for n in nodes if n not in specs or n == "recorder"]
    if bad:
        raise BringupError(f"--nodes: unknown node(s) {bad}; choose from {', '.join(NODE_KEYS)}")
    if len(set(nodes)) != len(nodes):
        raise BringupError(f"--nodes: a node is named twice in {nodes}")
    scene = args.scene or str(d["scene"])
    if Path(scene).suffix == ".json" or os.sep in scene:
        if not Path(scene).is_file():
            raise BringupError(f"--scene {scene!r}: no such file")
        scene = str(Path(scene).resolve())
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(now))
    out = Path(args.out) if args.out else Path("runs") / f"{Path(scene).stem}-{stamp}"
    record = None
    if not args.no_record and (args.record or d.get("record", True)):
        record = Path(args.record or d.get("record_file", "run.mcap"))
        record = record if record.is_absolute() else out / record
    overrides: dict[str, list[tuple[str, str]]] = {}
    for text in args.param:
        key, name, value = parse_param_override(text, specs)
        check_override(specs[key], name, value)
        overrides.setdefault(key, []).append((name, value))
    seed = args.seed if args.seed is not None else d.get("seed")
    return BringupConfig(
        scene=scene, seed=None if seed is None else int(seed), nodes=nodes, specs=specs, out=out, record=record,
        time_limit=_positive("--time-limit", args.time_limit if args.time_limit is not None else d["time_limit"]),
        real_time_factor=_positive("--rtf", args.rtf if args.rtf is not None else d["real_time_factor"], True),
        camera_rate=_positive("--camera-rate", args.camera_rate if args.camera_rate is not None else d["camera_rate"],
                              True),
        headless=bool(args.headless),
        ready_timeout=_positive("--ready-timeout", args.ready_timeout if args.ready_timeout is not None
                                else d.get("ready_timeout", 90.0)),
        goal_wait=float(d.get("goal_wait", 10.0)), settle=float(d.get("settle", 0.5)),
        finish_wait=float(d.get("finish_wait", 5.0)),
        stop_timeout=float(d.get("stop_timeout", 10.0)), progress_period=float(d.get("progress_period", 5.0)),
        pose_rate=float(d.get("pose_rate", 20.0)), gif=dict(d.get("gif") or {}), overrides=overrides, argv=argv)


def _param_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


@dataclass
class NodeLaunch:
    """What :func:`ca3p_msgs_py.process.start_node` gets for one node, and notes for the log."""

    key: str
    argv: list[str]
    ros_args: list[str]
    params_file: Path | None
    notes: list[str] = field(default_factory=list)


def node_command(spec: NodeSpec) -> list[str]:
    """argv of a node: its colcon-installed executable, its console script, else ``python -m <module>``
    (:func:`ca3p_bringup.executables.node_command`); ``BringupError`` when none exists."""
    try:
        return find_node_command(spec.package, spec.executable, spec.module)
    except ExecutableNotFound as exc:
        raise BringupError(f"node {spec.key!r}: {exc}") from None


def node_launch(cfg: BringupConfig, key: str) -> NodeLaunch:
    """argv and ``--ros-args`` of node ``key`` (parameter file, bringup settings, overrides)."""
    spec = cfg.specs[key]
    notes = []
    argv = node_command(spec)
    if argv[0] == sys.executable:
        notes.append(f"console script {spec.executable!r} not installed: running python -m {spec.module}")
    ros_args: list[str] = []
    params_file = None
    if spec.params_file:
        cfg_dir = package_config_dir(spec.package, spec.module)
        candidate = cfg_dir / spec.params_file if cfg_dir is not None else None
        if candidate is not None and candidate.is_file():
            params_file = candidate
            ros_args += ["--params-file", str(candidate)]
        else:
            notes.append(f"no parameter file {spec.package}/config/{spec.params_file}: the node's defaults")
    settings: list[tuple[str, object]] = []
    if key in NODE_KEYS:  # every node of the set takes its scene by one name (the recorder none)
        settings.append((SCENE_FILE, cfg.scene))
    if spec.seed_param and cfg.seed is not None:
        settings.append((spec.seed_param, int(cfg.seed)))
    if "sim" in cfg.nodes:
        settings += ([("use_sim_time", True)] if spec.sim_time else []) + list(spec.sim_params.items())
    if key == "sim":
        settings += [("real_time_factor", float(cfg.real_time_factor)), ("camera_rate", float(cfg.camera_rate))]
    settings += cfg.overrides.get(key, [])
    for name, value in settings:
        ros_args += ["-p", f"{name}:={_param_text(value)}"]
    return NodeLaunch(key, argv, ros_args, params_file, notes)


def ready_requirements(cfg: BringupConfig, key: str) -> dict[str, list[str]]:
    """Resolved names (root namespace) a node must offer to count as ready: publishes/subscribes/services."""
    spec = cfg.specs[key]

    def resolve(names):
        return ["/" + n.lstrip("/") for n in names]

    publishes = resolve(spec.publishes)
    if key == "sim" and cfg.camera_rate <= 0:
        publishes = [t for t in publishes if not t.startswith("/camera/")]
    return {"publishes": publishes, "subscribes": resolve(spec.subscribes), "services": resolve(spec.services)}
