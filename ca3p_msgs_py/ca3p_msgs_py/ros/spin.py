"""One entry-point helper for every node: ``--help``, init, build, spin, clean shut-down.

Example::

    def main(argv=None) -> int:
        return run_node(PlannerNode, argv, threads=3, usage="planner_node [--ros-args -p scene_file:=NAME]",
                        doc=__doc__, params=TABLE)
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor

from ..environment import apply_to_current_process
from ..errors import SceneError
from ..parameters import ParamTable, help_text


def run_node(make_node: Callable, argv=None, *, threads: int = 1, usage: str = "", doc: str = "",
             on_exit: Callable | None = None, params: ParamTable | None = None) -> int:
    """Run one node until Ctrl-C, SIGTERM (rclpy's handler) or shutdown; returns the exit code.

    ``make_node()`` builds the node after ``rclpy.init``; a ``SceneError``/``ValueError``/bad parameter there is
    printed and gives exit code 2. ``threads > 1`` spins a MultiThreadedExecutor. ``on_exit(node)``
    runs before the node is destroyed (e.g. to stop a robot). ``-h``/``--help`` prints ``doc`` in plain text,
    ``usage`` and the parameter table ``params``, and returns 0 without starting ROS.
    """
    args = list(sys.argv if argv is None else argv)
    if "-h" in args[1:] or "--help" in args[1:]:
        print(help_text(doc, usage, params))
        return 0
    apply_to_current_process()
    rclpy.init(args=args)
    try:
        node = make_node()
    except (SceneError, ValueError, ParameterException) as exc:
        print(f"{args[0] if args else 'node'}: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else SingleThreadedExecutor()
    executor.add_node(node)
    try:
        spin_until_shutdown(executor)
    finally:
        if on_exit is not None:
            try:
                on_exit(node)
            except Exception as exc:  # noqa: BLE001 - shut-down must go on; say what failed
                print(f"on exit: {exc!r}", file=sys.stderr)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return 0


@contextmanager
def _shutdown_ends_cleanly(executor) -> Iterator[None]:
    """Ctrl-C, SIGTERM or shutdown inside the block end it cleanly; any other error is raised.

    rclpy's signal handler shuts the context down from another thread: where that lands while the executor builds
    its wait set, spinning raises ``RCLError`` ("the given context is not valid") rather than
    ``ExternalShutdownException``. With the context shut down that is the same clean end.
    """
    try:
        yield
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if executor.context.ok():
            raise


def spin_until_shutdown(executor) -> None:
    """``executor.spin()`` until Ctrl-C, SIGTERM or shutdown, each a clean end."""
    with _shutdown_ends_cleanly(executor):
        executor.spin()


class SpinThread:
    """An executor spun in a daemon thread until :meth:`stop` (test probes, tools, the recorder).

    ``executor.shutdown()`` from another thread destroys the executor's guard condition under a ``spin()`` still
    waiting on it, so the thread is stopped by a flag between ``spin_once`` calls of at most ``period_s`` (s, wall)
    and joined before the executor is shut down; the caller destroys its nodes after :meth:`stop`.
    """

    def __init__(self, executor, name: str = "spin", period_s: float = 0.1):
        self.executor, self.period_s = executor, float(period_s)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, name=name, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        with _shutdown_ends_cleanly(self.executor):
            while not self._stop.is_set() and self.executor.context.ok():
                self.executor.spin_once(timeout_sec=self.period_s)

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop spinning, wait up to ``timeout_s`` (s) for the thread, then shut the executor down."""
        self._stop.set()
        self.thread.join(timeout_s)
        self.executor.shutdown(timeout_sec=timeout_s)
