"""docs/contract.md documents every name, code, key and column the code defines."""

from __future__ import annotations

from pathlib import Path

from ca3p_msgs_py.codecs.diagnostics import PLANNER_KEYS, PLANNER_STATUS_NAME
from ca3p_msgs_py.errors import PlanCode
from ca3p_msgs_py.ros.qos import TOPIC_QOS

from ca3p_msgs_py import names

DOC = (Path(__file__).resolve().parents[2] / "docs" / "contract.md").read_text()


def test_every_topic_and_service_is_documented_by_its_resolved_name():
    services = [names.PLAN_SERVICE, names.SIM_RESET, names.CONTROLLER_STOP, names.CONTROLLER_PAUSE,
                names.COMPUTE_PATH_TO_POSE_ACTION]
    for name in [*TOPIC_QOS, *services]:
        assert f"`/{name.lstrip('/')}`" in DOC, name


def test_every_code_key_and_column_is_documented():
    for code in PlanCode:
        assert f"| `{code.value}` |" in DOC, code
    for key in PLANNER_KEYS:
        assert f"`{key}`" in DOC, key
    assert PLANNER_STATUS_NAME in DOC
    for col in names.CONTROL_COLUMNS:
        assert f"`{col}`" in DOC, col
    for ns in (names.NS_TARGET, names.NS_MOVABLE, names.NS_FIXED, names.WORLD_FRAME, names.CAMERA_OPTICAL_FRAME,
               names.ROBOT_BASE_FRAME, names.ROD_TIP_FRAME, names.SIM_ROD_TIP_FRAME):
        assert f"`{ns}`" in DOC, ns
