"""A hint about the time base of message stamps (s since the epoch on a wall clock, s since start in sim).

Pure (no rclpy). A measurement that looks enormously old usually means that its stamps come from a
simulation clock while the node runs on the wall clock (``use_sim_time`` false on this node only).
The reverse (wall stamps, sim clock) makes measurements look from the future, never stale.
"""

from __future__ import annotations

#: s; a stamp below this is read as sim time (about 3 years after the epoch: no simulation runs that long)
SIM_TIME_MAX_S = 1e8
#: s; a stamp above this is read as wall time (2001-09-09: every wall clock in use is past it)
WALL_TIME_MIN_S = 1e9

SIM_TIME_HINT = " (the stamps look like sim time and this node runs on the wall clock: set use_sim_time)"


def time_base_hint(stamp_s: float, now_s: float) -> str:
    """The hint to append to a stale-measurement message, or "" unless the stamp looks like sim time and
    the clock like wall time.

    ``stamp_s`` is the measurement's stamp and ``now_s`` the node's clock, both in s."""
    if stamp_s < SIM_TIME_MAX_S and now_s > WALL_TIME_MIN_S:
        return SIM_TIME_HINT
    return ""
