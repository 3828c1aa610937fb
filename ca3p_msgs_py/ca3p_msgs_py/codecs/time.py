"""Time helpers: integer nanoseconds ⇄ ``builtin_interfaces/Time``, seconds ⇄ ``Duration``.

Example::

    from ca3p_msgs_py.codecs.time import ns_to_time, time_to_ns
    msg.header.stamp = ns_to_time(plan.plan_id)
    assert time_to_ns(msg.header.stamp) == plan.plan_id
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time

NS = 1_000_000_000


def ns_to_time(ns: int) -> Time:
    """A ``Time`` of ``ns`` nanoseconds since the epoch (or since sim start); ``ns >= 0``."""
    ns = int(ns)
    if ns < 0:
        raise ValueError(f"a time stamp must not be negative, got {ns} ns")
    return Time(sec=ns // NS, nanosec=ns % NS)


def time_to_ns(t: Time) -> int:
    """Nanoseconds of a ``Time`` (or ``Duration``)."""
    return int(t.sec) * NS + int(t.nanosec)


def ns_to_duration(ns: int) -> Duration:
    """A ``Duration`` of ``ns`` nanoseconds (negative durations normalise to ``nanosec`` in 0..1e9)."""
    ns = int(ns)
    return Duration(sec=ns // NS, nanosec=ns % NS)


def s_to_duration(seconds: float) -> Duration:
    """A ``Duration`` of ``seconds``, rounded to the nanosecond."""
    return ns_to_duration(round(float(seconds) * NS))


def duration_to_s(d: Duration) -> float:
    """Seconds of a ``Duration`` (or ``Time``)."""
    return time_to_ns(d) / NS


def s_to_ns(seconds: float) -> int:
    """Seconds to integer nanoseconds, rounded."""
    return round(float(seconds) * NS)
