"""The ``offered_qos_profiles`` channel metadata of the MCAP ``ros2`` profile (pure: no rclpy).

rosbag2 (Jazzy, metadata version 9) stores, for every channel, the QoS profiles the topic's
publishers offered as a YAML sequence with policy names as strings and durations as
``sec``/``nsec`` (infinite = 9223372036 s 854775807 ns)::

    - history: keep_last
      depth: 10
      reliability: reliable
      durability: volatile
      deadline:
        sec: 9223372036
        nsec: 854775807
      ...
      avoid_ros_namespace_conventions: false

:func:`profiles_to_yaml` writes exactly that layout (what yaml-cpp's ``Dump`` gives);
:func:`profiles_from_yaml` reads it back, also the older integer enums (version < 9).
"""

from __future__ import annotations

from dataclasses import dataclass

import yaml

#: rmw's "infinite" duration (RMW_DURATION_INFINITE) in nanoseconds.
INFINITE_NS = 9223372036854775807
_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"}


@dataclass(frozen=True)
class QosRecord:
    """One offered QoS profile; policies by rmw's string names, durations in ns."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False


def _duration_lines(key: str, ns: int) -> list[str]:
    ns = min(max(int(ns), 0), INFINITE_NS)
    return [f"  {key}:", f"    sec: {ns // 1_000_000_000}", f"    nsec: {ns % 1_000_000_000}"]


def profiles_to_yaml(profiles: list[QosRecord]) -> str:
    """The YAML text rosbag2 writes for ``profiles`` (``""`` for none, as rosbag2 does)."""
    lines: list[str] = []
    for p in profiles:
        lines += [f"- history: {p.history}", f"  depth: {int(p.depth)}", f"  reliability: {p.reliability}",
                  f"  durability: {p.durability}"]
        lines += _duration_lines("deadline", p.deadline_ns) + _duration_lines("lifespan", p.lifespan_ns)
        lines += [f"  liveliness: {p.liveliness}"]
        lines += _duration_lines("liveliness_lease_duration", p.liveliness_lease_duration_ns)
        lines += [f"  avoid_ros_namespace_conventions: {'true' if p.avoid_ros_namespace_conventions else 'false'}"]
    return "\n".join(lines)


def _policy(value, table: dict[int, str], field: str) -> str:
    if isinstance(value, bool):
        raise ValueError(f"offered_qos_profiles: {field} must be a name or an integer, got {value!r}")
    if isinstance(value, int):
        if value not in table:
            raise ValueError(f"offered_qos_profiles: {field} = {value} is not a known policy value")
        return table[value]
    if isinstance(value, str) and value in table.values():
        return value
    raise ValueError(f"offered_qos_profiles: {field} = {value!r} is not one of {sorted(table.values())}")


def _duration(node, field: str) -> int:
    if node is None:
        return INFINITE_NS
    try:
        ns = int(node["sec"]) * 1_000_000_000 + int(node["nsec"])
    except (TypeError, KeyError, ValueError) as exc:
        raise ValueError(f"offered_qos_profiles: {field} must have integer sec and nsec, got {node!r}") from exc
    # Foxy-era "infinite" values become rmw's infinite, as rosbag2 does.
    foxy_infinite = ((0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF))
    if ns >= INFINITE_NS or (int(node["sec"]), int(node["nsec"])) in foxy_infinite:
        return INFINITE_NS
    return ns


def profiles_from_yaml(text: str) -> list[QosRecord]:
    """Parse an ``offered_qos_profiles`` value; ``ValueError`` naming the field that is wrong."""
    if not text or not text.strip():
        return []
    data = yaml.safe_load(text)
    if not isinstance(data, list):
        raise ValueError(f"offered_qos_profiles must be a YAML sequence, got {type(data).__name__}")
    out = []
    for item in data:
        if not isinstance(item, dict):
            raise ValueError(f"offered_qos_profiles: each profile must be a mapping, got {item!r}")
        out.append(QosRecord(
            history=_policy(item.get("history", 1), _HISTORY, "history"),
            depth=int(item.get("depth", 10)),
            reliability=_policy(item.get("reliability", 1), _RELIABILITY, "reliability"),
            durability=_policy(item.get("durability", 2), _DURABILITY, "durability"),
            deadline_ns=_duration(item.get("deadline"), "deadline"),
            lifespan_ns=_duration(item.get("lifespan"), "lifespan"),
            liveliness=_policy(item.get("liveliness", 1), _LIVELINESS, "liveliness"),
            liveliness_lease_duration_ns=_duration(item.get("liveliness_lease_duration"), "liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(item.get("avoid_ros_namespace_conventions", False)),
        ))
    return out
