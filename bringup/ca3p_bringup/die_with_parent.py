"""Run a command that gets SIGTERM when the process that started it dies (pure: no rclpy; Linux).

``python -m ca3p_bringup.die_with_parent PPID COMMAND [ARGS...]`` sets ``PR_SET_PDEATHSIG`` to
SIGTERM, checks that its parent is still ``PPID`` (the parent may have died before the call), then
``exec``s the command, which keeps the setting. The bringup starts every node this way, so even a
SIGKILL of the bringup ends its nodes (each node, and the recorder, closes cleanly on SIGTERM)
instead of leaving them running in their own process groups. Elsewhere than Linux the command is
run as it is.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1


def wrap(argv: list[str], parent_pid: int | None = None) -> list[str]:
    """``argv`` prefixed so that it dies with ``parent_pid`` (default: this process)."""
    if not sys.platform.startswith("linux"):
        return list(argv)
    return [sys.executable, "-m", "ca3p_bringup.die_with_parent",
            str(os.getpid() if parent_pid is None else parent_pid), *argv]


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2 or not args[0].isdigit():
        print("usage: python -m ca3p_bringup.die_with_parent PPID COMMAND [ARGS...]", file=sys.stderr)
        return 2
    ppid, command = int(args[0]), args[1:]
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
            print(f"die_with_parent: prctl failed: {os.strerror(ctypes.get_errno())}", file=sys.stderr)
        if os.getppid() != ppid:  # the parent died before prctl: do not start at all
            return 143
    try:
        os.execvp(command[0], command)
    except OSError as exc:
        print(f"die_with_parent: cannot run {command[0]!r}: {exc}", file=sys.stderr)
        return 127
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
