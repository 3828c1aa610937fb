"""The supervisor's stale rod message says so when the stamps look like sim time on a wall clock."""

from ca3p_controller.supervisor import _rod_stale_message

WALL_NOW_S = 1_766_000_000.0  # a wall clock in December 2025


def test_rod_stale_message_names_use_sim_time_for_sim_stamps_on_a_wall_clock():
    assert "set use_sim_time" in _rod_stale_message(WALL_NOW_S, 12.5)
    message = _rod_stale_message(WALL_NOW_S, WALL_NOW_S - 0.75)
    assert message == "rod pose not measured for 0.75 s: pusher stopped"
