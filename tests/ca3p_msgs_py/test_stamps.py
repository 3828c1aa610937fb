"""The sim-time hint of stale-measurement messages."""

import pytest
from ca3p_msgs_py.stamps import SIM_TIME_HINT, time_base_hint

WALL_NOW_S = 1_766_000_000.0  # a wall clock in December 2025


@pytest.mark.parametrize("stamp_s, now_s, hinted", [
    (12.5, WALL_NOW_S, True),  # a sim stamp read on the wall clock
    (0.0, WALL_NOW_S, True),
    (WALL_NOW_S - 5.0, WALL_NOW_S, False),  # merely old, same base
    (12.5, 40.0, False),  # sim on both sides
    (WALL_NOW_S, 40.0, False),  # a wall stamp on sim time looks from the future, never stale
])
def test_time_base_hint(stamp_s, now_s, hinted):
    assert time_base_hint(stamp_s, now_s) == (SIM_TIME_HINT if hinted else "")
    assert "use_sim_time" in SIM_TIME_HINT

