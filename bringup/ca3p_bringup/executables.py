"""Where the bringup finds a node's executable (pure: no rclpy).

In this order (:func:`node_command`):

1. a colcon (ament) install: ``<prefix>/lib/<package>/<executable>`` for each prefix of ``AMENT_PREFIX_PATH``
   (what ``ros2 run`` searches), then of ``COLCON_PREFIX_PATH`` (an isolated install's ``<prefix>/<package>``,
   or a merged install's ``<prefix>`` itself): a sourced workspace runs what it built;
2. a console script next to the running interpreter (a virtual environment's ``bin``), then on ``PATH``;
3. ``python -m <module>`` with the running interpreter, when the module is importable.

Only a regular file with the execute bit counts.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path

from ca3p_msgs_py.process import resolve_executable


class ExecutableNotFound(LookupError):
    """Neither an installed executable nor an importable module of that name."""


def install_prefixes(package: str, env: Mapping[str, str] | None = None) -> Iterator[Path]:
    """Install prefixes that may hold ``lib/<package>/``, in search order (see the module docstring)."""
    env = os.environ if env is None else env
    for entry in (env.get("AMENT_PREFIX_PATH") or "").split(os.pathsep):
        if entry:
            yield Path(entry)
    for entry in (env.get("COLCON_PREFIX_PATH") or "").split(os.pathsep):
        if entry:
            yield Path(entry) / package  # isolated install (colcon's default): install/<package>/
            yield Path(entry)  # merged install (--merge-install)


def installed_executable(package: str, executable: str, env: Mapping[str, str] | None = None) -> str | None:
    """Path of ``lib/<package>/<executable>`` in the first install prefix that has it, else None."""
    for prefix in install_prefixes(package, env):
        candidate = prefix / "lib" / package / executable
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    return None


def node_command(package: str, executable: str, module: str, env: Mapping[str, str] | None = None) -> list[str]:
    """argv that starts a node: installed executable, console script, else ``python -m <module>``.

    Raises :class:`ExecutableNotFound` when none of them exists.
    """
    if executable:
        found = installed_executable(package, executable, env)
        if found is not None:
            return [found]
        try:
            return [resolve_executable(executable)]
        except FileNotFoundError:
            pass
    if module:
        try:
            importable = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            importable = False
        if importable:
            return [sys.executable, "-m", module]
    raise ExecutableNotFound(f"neither the executable {executable!r} (lib/{package}/ of an install prefix, "
                             f"{Path(sys.executable).parent} or PATH) nor the module {module!r} is installed")
