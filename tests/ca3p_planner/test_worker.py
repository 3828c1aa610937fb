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


def test_a_planning_worker_that_dies_again_after_its_restart_is_reported_as_worker_died_not_busy():
    """The service restarts a dead worker once for the same request; when that one dies too the answer is
    ``worker_died`` (its own code, not ``busy``), and the next request gets a fresh worker."""
    from ca3p_msgs_py.errors import PlanCode
    from ca3p_msgs_py.scene_io import load_scene
    from ca3p_planner.service import PlanningService, ServiceSettings

    scene = load_scene("paper_scene2")
    service = PlanningService(scene, ServiceSettings(seed=3, time_limit_s=30.0))
    killed: set[int] = set()
    done = threading.Event()

    def kill_every_worker():  # each worker as soon as it exists: neither can answer
        while not done.is_set():
            worker = service._worker
            if worker is not None and worker._proc.pid not in killed:
                os.kill(worker._proc.pid, signal.SIGKILL)
                killed.add(worker._proc.pid)
            time.sleep(0.005)

    killer = threading.Thread(target=kill_every_worker, daemon=True)
    killer.start()
    try:
        out = service.handle(service.next_request_id(), None, tuple(scene.goal.pose), 0.0, 0.0)
        done.set()
        killer.join(5.0)
        assert out.code is PlanCode.WORKER_DIED, (out.code, out.message)
        assert "died" in out.message and len(killed) == 2
        again = service.handle(service.next_request_id(), None, tuple(scene.goal.pose), 0.0, 0.0)
        assert again.code is PlanCode.OK, again.message
    finally:
        done.set()
        service.close()
