"""The parameter table (pure part): checks by type, range and choice; the plain ``--help`` text."""

from __future__ import annotations

import math

import pytest
from ca3p_msgs_py.parameters import Param, ParamTable, help_text, plain_text

TABLE = ParamTable("ca3p_demo", (
    Param("time_limit", 50.0, "planning time limit, wall clock", "s", 0.1, 3600.0),
    Param("max_nodes", 1500, "tree node cap", "", 10, 1_000_000),
    Param("planner", "ca3p", "planner variant", choices=("ca3p", "rrtc")),
    Param("use_file_poses", True, "plan with the file's poses"),
    Param("scene_topic", "scene/state", "scene-state topic", read_only=True),
))


@pytest.mark.parametrize(("name", "value", "words"), [
    ("time_limit", -1.0, "below 0.1 s"),
    ("time_limit", 7200.0, "above 3600.0 s"),
    ("time_limit", math.nan, "not a finite number"),
    ("time_limit", 50, "expected a float"),
    ("max_nodes", 5, "below 10"),
    ("max_nodes", True, "expected a int"),
    ("planner", "bogus", "'bogus' is not one of ca3p, rrtc"),
    ("use_file_poses", 1, "expected a bool"),
])
def test_a_value_out_of_type_range_or_choices_is_refused_with_the_reason(name, value, words):
    reason = TABLE.check(name, value)
    assert reason is not None and reason.startswith(f"{name}: ") and words in reason, reason


def test_good_values_pass_and_names_outside_the_table_are_not_its_business():
    assert TABLE.check_all({"time_limit": 0.1, "max_nodes": 1_000_000, "planner": "rrtc", "use_sim_time": 3}) == []
    assert TABLE.check_all({"time_limit": 0.0, "planner": "x"}) == [TABLE.check("time_limit", 0.0),
                                                                    TABLE.check("planner", "x")]
    assert TABLE.defaults() == {"time_limit": 50.0, "max_nodes": 1500, "planner": "ca3p", "use_file_poses": True,
                                "scene_topic": "scene/state"}


def test_a_table_refuses_a_default_that_breaks_its_own_row_and_a_name_given_twice():
    with pytest.raises(ValueError, match="default breaks its own rule"):
        Param("rate", 0.0, "a rate", "Hz", 1.0, 10.0)
    with pytest.raises(ValueError, match="both ends"):
        Param("rate", 1.0, "a rate", "Hz", 1.0, None)
    with pytest.raises(TypeError, match="choices need a string"):
        Param("n", 1, "n", choices=("1",))
    with pytest.raises(ValueError, match="named twice: a"):
        ParamTable("x", (Param("a", 1, "a"), Param("a", 2, "a")))


def test_help_lists_every_parameter_with_type_default_unit_range_and_start_up_only():
    text = TABLE.help_text()
    assert "time_limit (float, default 50.0 s, 0.1 .. 3600.0)" in text
    assert "max_nodes (int, default 1500, 10 .. 1000000)" in text
    assert "planner (string, default 'ca3p', one of: ca3p, rrtc)" in text
    assert "use_file_poses (bool, default true)" in text
    assert "scene_topic (string, default 'scene/state', read at start-up only)" in text
    assert "      planning time limit, wall clock" in text


def test_help_text_has_no_sphinx_markup():
    doc = """``planner_node``: the :class:`~ca3p_planner.service.PlanningService` behind ``/plan``.

    See :mod:`ca3p_planner.node` and :func:`markers_to_scene`. Example::

        planner_node --help
    """
    text = help_text(doc, "planner_node [--ros-args ...]", TABLE)
    assert text.startswith("planner_node: the PlanningService behind /plan.")
    assert "See ca3p_planner.node and markers_to_scene. Example:\n" in text
    for markup in ("``", ":class:", ":mod:", ":func:", "`", "::"):
        assert markup not in text, markup
    assert "usage: planner_node [--ros-args ...]" in text and "time_limit (float" in text
    assert plain_text(":meth:`Node.declare <rclpy.node.Node.declare_parameter>`") == "Node.declare"
