"""The planner's worker process (a spawned process fed over a pipe)."""

import math
import os
import signal
import threading
import time

import pytest
from ca3p_planner.worker import Worker, WorkerDied


def test_a_call_returns_its_value_or_raises_its_exception_and_close_leaves_no_process():
    worker = Worker()
    try:
        assert worker.call(math.sqrt, 2.25) == 1.5
        with pytest.raises(ValueError, match="math domain error"):
            worker.call(math.sqrt, -1.0)
        assert worker.call(math.hypot, 3.0, 4.0) == 5.0  # still serving after an exception
    finally:
        worker.close()
    assert not worker._proc.is_alive() and worker._proc.exitcode is not None


def test_a_worker_killed_during_a_call_raises_worker_died_and_close_still_works():
    worker = Worker()
    worker.call(math.sqrt, 1.0)  # started and serving
    pid = worker._proc.pid
    threading.Timer(0.5, os.kill, (pid, signal.SIGKILL)).start()
    t0 = time.monotonic()
    with pytest.raises(WorkerDied, match="ended"):
        worker.call(time.sleep, 30.0)
    assert time.monotonic() - t0 < 5.0
    worker.close()
    assert not worker._proc.is_alive()
