"""Declare a :class:`~ca3p_msgs_py.parameters.ParamTable` on a node; check, then apply, every change.

The split of ros2/demos ``set_parameters_callback.py``: the ``on_set`` callback only checks (type,
range, choices; a refusal carries the reason back to the caller of ``SetParameters``), a post-set
callback hands the accepted values to the node. Ranges also go into each ``ParameterDescriptor``
(``ros2 param describe`` shows them, and rclpy refuses values out of them), read-only parameters are
marked so, and string choices are listed in ``additional_constraints``.

Example::

    values = declare_table(self, TABLE, apply=self.on_parameters)   # {name: value} at start-up

raises ``ValueError`` naming every refused start-up value (``run_node`` turns it into exit code 2).
"""

from __future__ import annotations

from collections.abc import Callable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node

from ..parameters import Param, ParamTable, Value

#: int64 ends: an int range open on one side is bounded by these
_INT_LIMITS = (-(2**63), 2**63 - 1)


def descriptor(p: Param) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of one row (description with its unit, range, choices, read-only)."""
    d = ParameterDescriptor(description=p.full_description(), read_only=p.read_only)
    if p.low is not None and isinstance(p.default, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(p.low), to_value=float(p.high))]
    elif p.low is not None:
        lo, hi = int(max(p.low, _INT_LIMITS[0])), int(min(p.high, _INT_LIMITS[1]))
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    if p.choices:
        d.additional_constraints = "one of: " + ", ".join(p.choices)
    return d


def declare_table(node: Node, table: ParamTable,
                  apply: Callable[[dict[str, Value]], None] | None = None) -> dict[str, Value]:
    """Declare every parameter of ``table`` on ``node`` and return their start-up values (name -> value).

    A start-up value the table refuses raises ``ValueError`` with every reason. Afterwards a change is
    checked against the table (refused with the reason, nothing changes) and, once accepted, handed to
    ``apply({name: value})`` (only the table's parameters; none when ``apply`` is None: then every
    parameter should be ``read_only``).
    """
    for p in table:
        node.declare_parameter(p.name, p.default, descriptor(p))
    values = {p.name: node.get_parameter(p.name).value for p in table}
    problems = table.check_all(values)
    if problems:
        raise ValueError("; ".join(problems))

    def check(params) -> SetParametersResult:
        problems = table.check_all({prm.name: prm.value for prm in params})
        return SetParametersResult(successful=not problems, reason="; ".join(problems))

    def post_set(params) -> None:
        changed = {prm.name: prm.value for prm in params if prm.name in table}
        if changed and apply is not None:
            apply(changed)

    node.add_on_set_parameters_callback(check)
    node.add_post_set_parameters_callback(post_set)
    return values
