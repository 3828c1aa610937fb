"""ca3p-bringup's start-up: the stale shared-memory report and the claim of its ROS domain (no ROS graph)."""

from __future__ import annotations

import re

from ca3p_bringup.start_up import start_up_checks
from ca3p_msgs_py.environment import RESERVED_DOMAIN_VAR, reserve_domain_id


def test_the_bringup_claims_its_domain_and_warns_when_another_process_holds_it(capsys):
    with reserve_domain_id(seed=3) as free:
        free.release()  # a free id: the bringup takes it
        claim = start_up_checks({"ROS_DOMAIN_ID": str(free.domain_id)})
        out = capsys.readouterr().out
        assert claim.held and claim.domain_id == free.domain_id and "warning" not in out
        assert re.search(r"\[bringup\] removed \d+ stale Fast DDS shared-memory files \(\d+\.\d MB\)", out), out
        claim.release()
    with reserve_domain_id(seed=5) as taken:  # held by this process: to the bringup, another process
        claim = start_up_checks({"ROS_DOMAIN_ID": str(taken.domain_id)})
        out = capsys.readouterr().out
        assert not claim.held
        assert f"warning: ROS domain {taken.domain_id} is reserved by another process" in out, out
        # started by the holder itself (the mark in its environment): no warning
        env = taken.export({})
        claim = start_up_checks(env)
        assert claim.inherited and "warning" not in capsys.readouterr().out
        assert env[RESERVED_DOMAIN_VAR] == str(taken.domain_id)
