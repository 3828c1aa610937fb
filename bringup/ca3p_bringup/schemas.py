"""Complete ``ros2msg`` schema texts for MCAP channels, from the installed interface files (pure: no rclpy).

A ``ros2msg`` schema (MCAP ``ros2`` profile) is the root type's ``.msg`` text followed, for every
type it depends on (recursively, each once), by a line of 80 ``=``, a line ``MSG: pkg/Type`` and
that type's text. The order is the one rosbag2 writes (``LocalMessageDefinitionSource``): a
depth-first walk from the root where each type's dependencies are visited in sorted order of
their names and a name already written is skipped; each section is preceded by ``"\\n"``.

Interface files are looked up in ``<prefix>/share/<pkg>/{msg,srv}/`` for every prefix of
``AMENT_PREFIX_PATH`` and for ``sys.prefix`` (the virtual environment of the PyPI ROS wheels).
Service types (``pkg/srv/Name_Request`` and ``_Response``) take their half of ``Name.srv``
(rosbag2 falls back to IDL there); ``pkg/srv/Name_Event`` (service introspection) is built as
``service_msgs/ServiceEventInfo info``, ``Name_Request[<=1] request``, ``Name_Response[<=1] response``.

Example::

    from ca3p_bringup.schemas import schema_text, normalize_type
    normalize_type("sensor_msgs/Image")      # 'sensor_msgs/msg/Image'
    text = schema_text("sensor_msgs/msg/Image")
    text.split("\\n=")[1].splitlines()[1]    # 'MSG: std_msgs/Header'
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

SCHEMA_ENCODING = "ros2msg"
DELIMITER = "=" * 80
# rosbag2's regexes and primitive set (rosbag2_cpp local_message_definition_source.cpp)
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                         "int32", "uint32", "int64", "uint64", "string"})
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_2 = re.compile(rf"^({_NAME})/({_NAME})$")
_TYPE_3 = re.compile(rf"^({_NAME})/({_NAME})/({_NAME})$")
_MAX_DEPTH = 50


class SchemaError(LookupError):
    """A type name that is malformed or whose interface file is not installed."""


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type`` (``pkg/srv/X`` kept); ``SchemaError`` if malformed."""
    if m := _TYPE_2.match(type_name):
        return f"{m[1]}/msg/{m[2]}"
    if m := _TYPE_3.match(type_name):
        return type_name
    raise SchemaError(f"type name {type_name!r} is not 'pkg/Type' or 'pkg/msg/Type'")


def share_prefixes() -> list[Path]:
    """``<prefix>/share`` folders searched for interface files, in search order."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    seen, out = set(), []
    for p in prefixes:
        share = Path(p) / "share"
        if share not in seen and share.is_dir():
            seen.add(share)
            out.append(share)
    return out


def _find_file(package: str, namespace: str, stem: str, ext: str) -> Path | None:
    for share in share_prefixes():
        path = share / package / namespace / f"{stem}{ext}"
        if path.is_file():
            return path
    return None


@functools.lru_cache(maxsize=512)
def definition_text(type_name: str) -> str:
    """The text of one type as its interface file has it (``pkg/msg/Type`` or a service part)."""
    package, namespace, name = normalize_type(type_name).split("/")
    if namespace == "msg":
        path = _find_file(package, "msg", name, ".msg")
        if path is None:
            raise SchemaError(f"no {package}/msg/{name}.msg under {[str(s) for s in share_prefixes()]}")
        return path.read_text()
    if namespace == "srv":
        for suffix in ("_Request", "_Response", "_Event"):
            if name.endswith(suffix):
                service = name[: -len(suffix)]
                break
        else:
            raise SchemaError(f"service type {type_name!r} must end in _Request, _Response or _Event")
        if suffix == "_Event":
            return (f"service_msgs/ServiceEventInfo info\n{service}_Request[<=1] request\n"
                    f"{service}_Response[<=1] response\n")
        path = _find_file(package, "srv", service, ".srv")
        if path is None:
            raise SchemaError(f"no {package}/srv/{service}.srv under {[str(s) for s in share_prefixes()]}")
        parts = re.split(r"^---\s*$\n?", path.read_text(), maxsplit=1, flags=re.MULTILINE)
        if len(parts) != 2:
            raise SchemaError(f"{path} has no '---' line between request and response")
        return parts[0] if suffix == "_Request" else parts[1]
    raise SchemaError(f"type {type_name!r}: namespace must be msg or srv, not {namespace!r}")


def dependencies(text: str, package: str, namespace: str = "msg") -> list[str]:
    """Sorted names of the non-primitive field types of one definition (as rosbag2 parses them).

    A name without a package gets ``package`` (and in a service, ``package/srv/``)."""
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        name = m[1]
        if name in _PRIMITIVES:
            continue
        if "/" not in name:
            name = f"{package}/srv/{name}" if namespace == "srv" and re.search(r"_(Request|Response)$", name) \
                else f"{package}/{name}"
        deps.add(name)
    return sorted(deps)


def _label(type_name: str) -> str:
    """How a dependency is named after ``MSG:``: ``pkg/Type`` for messages, full name for service parts."""
    parts = type_name.split("/")
    return f"{parts[0]}/{parts[2]}" if len(parts) == 3 and parts[1] == "msg" else type_name


@functools.lru_cache(maxsize=256)
def schema_text(type_name: str) -> str:
    """The complete ``ros2msg`` schema of ``type_name`` (``pkg/msg/Type``, ``pkg/Type`` or a service part)."""
    root = normalize_type(type_name)
    seen: set[str] = set()

    def walk(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError(f"dependency recursion deeper than {_MAX_DEPTH} resolving {root}")
        full = normalize_type(name)
        text = definition_text(full)
        package, namespace, _ = full.split("/")
        out = text
        for dep in dependencies(text, package, namespace):
            key = normalize_type(dep)
            if key not in seen:
                seen.add(key)
                out += "\n" + DELIMITER + "\nMSG: " + _label(key) + "\n" + walk(key, depth - 1)
        return out

    return walk(root, _MAX_DEPTH)


def split_schema(text: str) -> dict[str, str]:
    """``{type label: its text}`` of a ``ros2msg`` schema; the root's label is ``""``."""
    sections = re.split(rf"\n{DELIMITER}\nMSG: ([^\n]+)\n", text)
    out = {"": sections[0]}
    for i in range(1, len(sections) - 1, 2):
        out[sections[i]] = sections[i + 1]
    return out


def type_hash(type_name: str) -> str | None:
    """The RIHS01 type hash of an installed type (from its ``.json`` type description), else None."""
    package, namespace, name = normalize_type(type_name).split("/")
    stem = name
    if namespace == "srv":
        stem = re.sub(r"_(Request|Response|Event)$", "", name)
    path = _find_file(package, namespace, stem, ".json")
    if path is None:
        return None
    try:
        hashes = json.loads(path.read_text()).get("type_hashes", [])
    except (OSError, ValueError):
        return None
    full = f"{package}/{namespace}/{name}"
    return next((h["hash_string"] for h in hashes if h.get("type_name") == full), None)
