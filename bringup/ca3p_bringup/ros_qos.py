"""Between rclpy QoS profiles and the recorded :class:`ca3p_bringup.qos_yaml.QosRecord` (imports rclpy.qos).

:func:`request_for_offers` is rosbag2's rule for a recorder's subscription: reliable only when
every publisher is reliable, transient local only when every publisher is (then latched messages
sent before the recorder started are recorded too), otherwise best effort / volatile, which
matches any publisher. :func:`offer_for_recorded` is rosbag2's rule for a player's publisher: the
recorded offer when all recorded publishers agreed on it, else the default (reliable, volatile).
:func:`player_offer` is what ``ca3p-replay`` offers: that, made reliable and deeper (see there).
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from .qos_yaml import INFINITE_NS, QosRecord

#: subscription depth of the recorder and publisher depth of the player
DEFAULT_DEPTH = 10
#: KEEP_LAST depth of the player's volatile publishers: a reliable subscriber may fall this many messages
#: (2 s of 15 Hz images) behind before the oldest unacknowledged one is dropped for it
PLAYER_DEPTH = 30


def _name(policy) -> str:
    return policy.name.lower()


def _ns(duration) -> int:
    ns = int(duration.nanoseconds) if duration is not None else INFINITE_NS
    return INFINITE_NS if ns >= INFINITE_NS or ns < 0 else ns


def record_from_profile(profile: QoSProfile) -> QosRecord:
    """What rosbag2 writes for an offered ``profile``."""
    return QosRecord(history=_name(profile.history), depth=int(profile.depth),
                     reliability=_name(profile.reliability), durability=_name(profile.durability),
                     deadline_ns=_ns(profile.deadline), lifespan_ns=_ns(profile.lifespan),
                     liveliness=_name(profile.liveliness),
                     liveliness_lease_duration_ns=_ns(profile.liveliness_lease_duration),
                     avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def _duration(ns: int) -> Duration:
    return Duration(nanoseconds=0) if ns >= INFINITE_NS else Duration(nanoseconds=int(ns))  # 0 = unspecified


def profile_from_record(record: QosRecord, depth: int | None = None) -> QoSProfile:
    """A publisher profile that offers what ``record`` says (``depth`` overrides the history depth)."""
    def policy(enum, name, default):
        try:
            member = enum[name.upper()]
        except KeyError:
            return default
        return default if member.name in ("UNKNOWN", "SYSTEM_DEFAULT", "BEST_AVAILABLE") else member

    history = policy(HistoryPolicy, record.history, HistoryPolicy.KEEP_LAST)
    return QoSProfile(history=history, depth=max(1, int(depth if depth is not None else record.depth or 1)),
                      reliability=policy(ReliabilityPolicy, record.reliability, ReliabilityPolicy.RELIABLE),
                      durability=policy(DurabilityPolicy, record.durability, DurabilityPolicy.VOLATILE),
                      deadline=_duration(record.deadline_ns), lifespan=_duration(record.lifespan_ns),
                      liveliness=policy(LivelinessPolicy, record.liveliness, LivelinessPolicy.AUTOMATIC),
                      liveliness_lease_duration=_duration(record.liveliness_lease_duration_ns))


def request_for_offers(offers: list[QoSProfile], depth: int = DEFAULT_DEPTH) -> QoSProfile:
    """The recorder's subscription profile for a topic whose publishers offer ``offers``."""
    reliable = bool(offers) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offers)
    latched = bool(offers) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offers)
    best_effort = bool(offers) and not reliable
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def offer_for_recorded(records: list[QosRecord]) -> QoSProfile:
    """The player's publisher profile for a channel recorded with ``records``."""
    if not records:
        return QoSProfile(depth=DEFAULT_DEPTH)
    first = records[0]
    same = all((r.reliability, r.durability, r.deadline_ns, r.liveliness, r.liveliness_lease_duration_ns)
               == (first.reliability, first.durability, first.deadline_ns, first.liveliness,
                   first.liveliness_lease_duration_ns) for r in records)
    if not same:
        return QoSProfile(depth=DEFAULT_DEPTH)
    # a latched topic keeps its depth so a late subscriber gets as much as it would have; else default depth
    depth = max(1, first.depth) if first.durability == "transient_local" else DEFAULT_DEPTH
    return profile_from_record(first, depth=depth)


def player_offer(records: list[QosRecord]) -> QoSProfile:
    """The replay's publisher profile for a channel recorded with ``records``: :func:`offer_for_recorded`,
    but always reliable (a reliable offer matches best-effort and reliable subscribers alike, where a
    recorded best-effort offer, the camera's, leaves a reliable subscriber unmatched: a lossless
    subscriber can count every message played; best-effort subscribers still get best-effort
    delivery) and, unless latched, :data:`PLAYER_DEPTH` deep at least."""
    qos = offer_for_recorded(records)
    qos.reliability = ReliabilityPolicy.RELIABLE
    if qos.durability != DurabilityPolicy.TRANSIENT_LOCAL:
        qos.depth = max(int(qos.depth), PLAYER_DEPTH)
    return qos
