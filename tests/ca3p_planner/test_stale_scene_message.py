"""The planning service's stale-target message says so when the stamps look like sim time on a wall clock."""

import pytest
from ca3p_msgs_py.errors import PlanCode, PlanningError
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.service import PlanningService, ServiceSettings

WALL_NOW_S = 1_766_000_000.0  # a wall clock in December 2025


def _stale_message(stamp_s: float, now_s: float) -> str:
    scene = load_scene("paper_scene0")
    service = PlanningService(scene, ServiceSettings())
    target = scene.target.name
    service.update({target: scene.poses()[target]}, {target: stamp_s})
    with pytest.raises(PlanningError) as err:
        service.planning_scene(now_s)
    assert err.value.code is PlanCode.STALE_SCENE
    return str(err.value)


def test_stale_target_message_names_use_sim_time_for_sim_stamps_on_a_wall_clock():
    message = _stale_message(12.5, WALL_NOW_S)
    assert "last measurement is" in message and "set use_sim_time" in message
    assert "use_sim_time" not in _stale_message(WALL_NOW_S - 5.0, WALL_NOW_S)
