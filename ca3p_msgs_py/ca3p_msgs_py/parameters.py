"""Node parameter tables (pure: no rclpy): one row per parameter, the checks and the ``--help`` text.

Every node of the suite declares its ROS parameters from one :class:`ParamTable`: each :class:`Param`
row holds the name, the default (read from the package's config dataclass, so a default is written
once), the description, the unit, the range (numbers) or the choices (strings) and whether the
parameter is read only at start-up. :mod:`ca3p_msgs_py.ros.parameters` declares a table on a node and
checks every change against it; ``--help`` prints :meth:`ParamTable.help_text`; tests read the tables
to check the ``config/*.yaml`` files.

Example::

    TABLE = ParamTable("ca3p_planner", (
        Param("time_limit", ServiceSettings.time_limit_s, "planning time limit, wall clock", "s", 0.1, 3600.0),
        Param("planner", "ca3p", "planner variant", choices=("ca3p", "rrtc")),
    ))
    TABLE.check("time_limit", -1.0)   # 'time_limit: -1.0 is below 0.1 s'
"""

from __future__ import annotations

import math
import re
import textwrap
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

from .scene_io import DEFAULT_SCENE

Value = bool | int | float | str

#: one name for one thing on every node: its scene (a shipped scene name or a ca3p-scene/1 path) and its
#: tabletop.yaml ('' = the active one: $CA3P_TABLETOP or the shipped one), so one ``/**:`` parameter file sets
#: them for the whole node set
SCENE_FILE = "scene_file"
TABLETOP_FILE = "tabletop_file"

HELP_WIDTH = 100  #: columns of the ``--help`` text's descriptions
_TYPE_NAMES = {bool: "bool", int: "int", float: "float", str: "string"}


def _type_of(value: Value) -> type:
    return bool if isinstance(value, bool) else type(value)


@dataclass(frozen=True)
class Param:
    """One node parameter. ``default``'s Python type is the parameter's type (ROS: no dynamic typing);
    ``low``/``high`` bound an int or float (inclusive); ``choices`` list a string's allowed values;
    ``read_only``: read at start-up only (``--ros-args -p`` or a parameter file sets it)."""

    name: str
    default: Value
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def __post_init__(self):
        if _type_of(self.default) not in _TYPE_NAMES:
            raise TypeError(f"parameter {self.name}: default {self.default!r} is not a bool, int, float or str")
        if (self.low is not None or self.high is not None) and _type_of(self.default) not in (int, float):
            raise TypeError(f"parameter {self.name}: a range needs an int or float default")
        if (self.low is None) != (self.high is None):
            raise ValueError(f"parameter {self.name}: give both ends of the range or neither")
        if self.choices and not isinstance(self.default, str):
            raise TypeError(f"parameter {self.name}: choices need a string default")
        problem = self.check(self.default)
        if problem:
            raise ValueError(f"parameter {self.name}: its default breaks its own rule: {problem}")

    @property
    def type_name(self) -> str:
        return _TYPE_NAMES[_type_of(self.default)]

    def check(self, value: object) -> str | None:
        """Why ``value`` is refused for this parameter, or None when it is accepted."""
        want = _type_of(self.default)
        if _type_of(value) is not want:
            return f"{self.name}: expected a {self.type_name}, got {value!r}"
        if want is float and not math.isfinite(value):
            return f"{self.name}: {value} is not a finite number"
        unit = f" {self.unit}" if self.unit else ""
        if self.low is not None and value < self.low:
            return f"{self.name}: {value} is below {self.low}{unit} (range {self.range_text()})"
        if self.high is not None and value > self.high:
            return f"{self.name}: {value} is above {self.high}{unit} (range {self.range_text()})"
        if self.choices and value not in self.choices:
            return f"{self.name}: {value!r} is not one of {', '.join(self.choices)}"
        return None

    def range_text(self) -> str:
        """``'0.1 .. 3600.0'``, ``'one of: a, b'`` or ``''``."""
        if self.low is not None:
            return f"{self.low} .. {self.high}"
        if self.choices:
            return "one of: " + ", ".join(self.choices)
        return ""

    def full_description(self) -> str:
        """The description with its unit, as ROS tools show it (``ParameterDescriptor.description``)."""
        return f"{self.description} [{self.unit}]" if self.unit else self.description

    def help_lines(self) -> list[str]:
        default = repr(self.default) if isinstance(self.default, str) else str(self.default).lower() \
            if isinstance(self.default, bool) else str(self.default)
        facts = [self.type_name, f"default {default}{' ' + self.unit if self.unit else ''}"]
        if self.range_text():
            facts.append(self.range_text())
        if self.read_only:
            facts.append("read at start-up only")
        return [f"  {self.name} ({', '.join(facts)})",
                *textwrap.wrap(self.description, HELP_WIDTH, initial_indent=" " * 6, subsequent_indent=" " * 6)]


@dataclass(frozen=True)
class ParamTable:
    """The parameters of one node (``node``: its ROS name)."""

    node: str
    params: tuple[Param, ...]

    def __post_init__(self):
        names = [p.name for p in self.params]
        doubled = sorted({n for n in names if names.count(n) > 1})
        if doubled:
            raise ValueError(f"{self.node}: parameters named twice: {', '.join(doubled)}")

    def __iter__(self) -> Iterator[Param]:
        return iter(self.params)

    def __contains__(self, name: object) -> bool:
        return any(p.name == name for p in self.params)

    def __getitem__(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(f"{self.node} has no parameter {name!r}")

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.params]

    def defaults(self) -> dict[str, Value]:
        return {p.name: p.default for p in self.params}

    def check(self, name: str, value: object) -> str | None:
        """Why ``name := value`` is refused, or None (a name not in the table is not this table's business)."""
        return self[name].check(value) if name in self else None

    def check_all(self, values: Mapping[str, object]) -> list[str]:
        """The reasons every value of ``values`` (name -> value) that is refused is refused."""
        return [r for r in (self.check(n, v) for n, v in values.items()) if r]

    def help_text(self) -> str:
        """Every parameter with its type, default, unit, range and description, plain text."""
        lines = [f"parameters of {self.node} (--ros-args -p NAME:=VALUE, or --params-file FILE):"]
        for p in self.params:
            lines += p.help_lines()
        return "\n".join(lines)


def scene_file_param(use: str) -> Param:
    """Every node's ``scene_file`` row (read at start-up); ``use``: what the node takes from the scene."""
    return Param(SCENE_FILE, DEFAULT_SCENE, f"a shipped scene name (paper_scene0..4, ur5_tabletop) or a "
                 f"ca3p-scene/1 path: {use}", read_only=True)


def tabletop_file_param(use: str) -> Param:
    """Every node's ``tabletop_file`` row (read at start-up); ``use``: what the node takes from it."""
    return Param(TABLETOP_FILE, "", f"tabletop.yaml path ('' = $CA3P_TABLETOP or the shipped one; its rod "
                 f"must be the active file's): {use}", read_only=True)


_ROLE = re.compile(r":[a-z]+(?::[a-z]+)?:`(~?)([^`]+)`")


def plain_text(doc: str) -> str:
    """A docstring without Sphinx / reStructuredText markup: roles (``:class:`~a.B``` -> ``B``, a titled
    role -> its title),
    double back-quotes and ``::`` literal-block markers; for ``--help``."""
    def role(m: re.Match) -> str:
        body = m.group(2)
        if "<" in body:  # :role:`title <target>`: the title
            return body.split("<")[0].strip()
        return body.rsplit(".", 1)[-1] if m.group(1) else body
    text = _ROLE.sub(role, doc)
    text = text.replace("``", "")
    return re.sub(r"(\S)::$", r"\1:", text, flags=re.MULTILINE).strip()


def help_text(doc: str, usage: str, table: ParamTable | None) -> str:
    """A node's ``--help``: its docstring in plain text, the usage line, its parameter table."""
    parts = [plain_text(doc)]
    if usage:
        parts.append(f"usage: {usage}")
    if table is not None:
        parts.append(table.help_text())
    return "\n\n".join(parts)
