"""Run a benchmark's tasks on a Dask cluster (``--scheduler tcp://HOST:PORT``) or say where a task ran.

``ca3p-bench`` and ``ca3p-sweep`` hand their per-trial / per-run function to :func:`map_unordered` when
given a scheduler address, and run it locally otherwise; either way each result is paired with
:func:`where` it ran: ``{"host": <host name>, "worker": <Dask worker address, or "local">}``.
``distributed`` is imported only here and only when a scheduler is named, so a local run pays nothing
for it. Pure: no rclpy.

Example::

    from ca3p_msgs_py.cluster import connect, map_unordered
    with connect("tcp://10.0.0.5:8786") as client:
        for place, result in map_unordered(client, math.sqrt, [1.0, 4.0]):
            print(place["worker"], result)
"""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterable, Iterator

#: Wall s to reach the scheduler: one on a LAN answers within a second, so a wrong address fails fast.
CONNECT_TIMEOUT_S = 10.0
#: The ``worker`` of a task run in this machine's own processes (no scheduler).
LOCAL = "local"


class ClusterError(RuntimeError):
    """The scheduler could not be reached (the message names its address)."""


def where(worker: str = LOCAL) -> dict:
    """``{"host": this machine's host name, "worker": worker}``: where a task ran."""
    return {"host": socket.gethostname(), "worker": str(worker)}


def connect(address: str, timeout: float = CONNECT_TIMEOUT_S):
    """A ``distributed.Client`` of the scheduler at ``address`` (``tcp://HOST:PORT``).

    Raises :class:`ClusterError` naming ``address`` when no scheduler answers within ``timeout`` s
    (or the address is malformed)."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise ClusterError(f"--scheduler {address} needs the Dask 'distributed' package: {exc}") from exc
    try:
        return Client(address, timeout=f"{float(timeout)}s")
    except (OSError, ValueError, TypeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ClusterError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s: {first}") from exc


def total_threads(client) -> int:
    """Worker threads the cluster has now (the tasks it runs at once)."""
    return sum(int(w.get("nthreads", 0)) for w in client.scheduler_info().get("workers", {}).values())


def _on_worker(fn: Callable, item) -> tuple[dict, object]:
    """Run ``fn(item)`` on a Dask worker; ``(where(the worker's address), result)``."""
    from distributed import get_worker

    return where(get_worker().address), fn(item)


def map_unordered(client, fn: Callable, items: Iterable) -> Iterator[tuple[dict, object]]:
    """``(where, fn(item))`` for every item, as the cluster's workers finish them (any order).

    ``fn`` must be importable on the workers (a module-level function of an installed package); every
    item is its own task (``pure=False``: two equal items still run twice)."""
    from distributed import as_completed

    futures = [client.submit(_on_worker, fn, item, pure=False) for item in items]
    for future in as_completed(futures):
        yield future.result()
        future.release()
