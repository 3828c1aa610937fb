"""The planner's worker process: one spawned process that runs the calls sent to it over a pipe.

It uses a ``multiprocessing`` pipe and process only, no queues, locks or semaphores: a ``ProcessPoolExecutor``
creates named semaphores whose finalizers race the shut-down of the resource tracker when the node exits
(``Exception ignored ... Bad file descriptor``, ``leaked semaphore objects``).
"""

from __future__ import annotations

import multiprocessing
import signal
import threading

#: How often (s) a waiting caller checks that the worker is still alive.
POLL_S = 0.1


class WorkerDied(RuntimeError):
    """The worker process ended (killed, crashed or closed) before it answered."""


def _serve(conn) -> None:
    """Worker loop: receive ``(fn, args)``, send back ``(True, result)`` or ``(False, exception)``. The worker
    ignores SIGINT: Ctrl-C of the node's process group stops the node, which then closes the worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            fn, args = conn.recv()
        except (EOFError, OSError):
            return  # the node closed its end
        try:
            reply = (True, fn(*args))
        except Exception as exc:  # noqa: BLE001 - handed back and raised in the caller
            reply = (False, exc)
        try:
            conn.send(reply)
        except (OSError, ValueError):
            return


class Worker:
    """A spawned worker process. :meth:`call` runs a picklable function there (one call at a time);
    :meth:`close` ends it, also while a call waits (the call then raises :class:`WorkerDied`)."""

    def __init__(self):
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child,), name="ca3p-planner-worker", daemon=True)
        self._proc.start()
        child.close()
        self._lock = threading.Lock()

    def call(self, fn, *args):
        """``fn(*args)`` in the worker; its exception is raised here. :class:`WorkerDied` when the worker ends first."""
        with self._lock:
            try:
                self._conn.send((fn, args))
                while not self._conn.poll(POLL_S):
                    if not self._proc.is_alive():
                        raise WorkerDied(f"the planning worker ended (exit code {self._proc.exitcode})")
                ok, value = self._conn.recv()
            except (EOFError, OSError) as exc:
                raise WorkerDied(f"the planning worker ended ({exc or type(exc).__name__})") from exc
        if not ok:
            raise value
        return value

    def close(self) -> None:
        """End the worker (SIGTERM, then SIGKILL after 2 s) and wait for it: no process is left behind."""
        proc = self._proc
        if proc.is_alive():
            proc.terminate()
            proc.join(2.0)
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)
        self._conn.close()
