"""Domain ids through lock files: a reservation is exclusive among live processes and ends with its holder."""

from __future__ import annotations

import os
import signal
import sys

import pytest
from ca3p_msgs_py.environment import RESERVED_DOMAIN_VAR, claim_domain_id, domain_lock_path, reserve_domain_id
from ca3p_msgs_py.testing import ProcessGroup

PY = sys.executable
_HOLD = ("import sys, time; from pathlib import Path; from ca3p_msgs_py.environment import reserve_domain_id;"
         "r = reserve_domain_id([int(sys.argv[1])], lock_dir=Path(sys.argv[2]));"
         "print('holding', r.domain_id, flush=True); time.sleep(120)")


def test_two_reservations_never_get_the_same_id_while_both_are_held(tmp_path):
    first = reserve_domain_id([7, 8, 9], lock_dir=tmp_path, seed=1)
    taken = {first.domain_id}
    second = reserve_domain_id([7, 8, 9], lock_dir=tmp_path, seed=1)  # same start: must move on
    third = reserve_domain_id([7, 8, 9], lock_dir=tmp_path, seed=1)
    taken |= {second.domain_id, third.domain_id}
    assert taken == {7, 8, 9} and first.held and second.held and third.held
    with pytest.raises(RuntimeError, match="every ROS domain id of 7-9 is reserved"):
        reserve_domain_id([7, 8, 9], lock_dir=tmp_path)
    assert domain_lock_path(second.domain_id, tmp_path).read_text().split() == [str(os.getpid())]
    second.release()
    with reserve_domain_id([7, 8, 9], lock_dir=tmp_path) as again:  # a released id is free again
        assert again.domain_id == second.domain_id
    for r in (first, third):
        r.release()


def test_the_session_domain_is_held_and_skipped_by_another_reservation(ros_domain_id):
    assert os.environ["ROS_DOMAIN_ID"] == os.environ[RESERVED_DOMAIN_VAR] == str(ros_domain_id)
    with reserve_domain_id(seed=0) as other:
        assert other.held and other.domain_id != ros_domain_id and 1 <= other.domain_id <= 101
    claim = claim_domain_id(ros_domain_id, env={})  # a process not started by this session: refused
    assert not claim.held and not claim.inherited and claim.holder == os.getpid()
    child = claim_domain_id(ros_domain_id)  # a child of this session (the mark in its environment)
    assert child.inherited and not child.held


def test_a_reservation_held_by_another_process_is_skipped_until_that_process_dies(tmp_path):
    with ProcessGroup(log_dir=tmp_path / "logs") as group:
        holder = group.start([PY, "-c", _HOLD, "7", str(tmp_path)], name="holder")
        assert group.wait_for_log(holder, "holding 7"), group.logs()
        for seed in range(4):  # whichever id a reservation tries first
            with reserve_domain_id([7, 8], lock_dir=tmp_path, seed=seed) as r:
                assert r.domain_id == 8
        claim = claim_domain_id(7, env={}, lock_dir=tmp_path)
        assert not claim.held and claim.holder == holder.pid
        os.kill(holder.pid, signal.SIGKILL)  # no clean-up code runs: the kernel drops the lock
        holder.wait(10)
        with claim_domain_id(7, env={}, lock_dir=tmp_path) as claim:
            assert claim.held
