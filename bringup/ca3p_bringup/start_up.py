"""``ca3p-bringup``'s checks before it starts anything (pure: no rclpy).

:func:`check_executables` fails the run (exit code 2) when a node of the set cannot be started, before any
is; :func:`start_up_checks` cleans stale Fast DDS shared memory and claims the run's ROS domain before the
bringup's own participant exists.
"""

from __future__ import annotations

import os

from .bringup_config import BringupConfig, node_launch
from .node_set import NodeSet


def check_executables(cfg: BringupConfig) -> None:
    """Every process of the run has its executable (or module): ``BringupError`` naming the first that lacks it."""
    for key in NodeSet(cfg, cfg.out).keys():
        node_launch(cfg, key)


def start_up_checks(env: dict | None = None):
    """Before the bringup's own participant exists: clean stale shared memory, mark the ROS domain as used.

    Removes the Fast DDS segments and ports whose owner is gone (a bringup or node killed with SIGKILL
    leaves ~17.5 MB a participant; :func:`~ca3p_msgs_py.process.clean_shared_memory` never touches a
    live one) and says how much. Claims ``ROS_DOMAIN_ID`` (default 0) through its lock file, so a test
    session does not reserve this domain while the run goes on; warns when another process holds it.
    Returns the claim (keep it referenced: releasing it frees the domain).
    """
    from ca3p_msgs_py.environment import claim_domain_id
    from ca3p_msgs_py.process import clean_shared_memory

    env = os.environ if env is None else env
    print(f"[bringup] {clean_shared_memory().message()}", flush=True)
    try:
        domain_id = int(env.get("ROS_DOMAIN_ID") or 0)
        claim = claim_domain_id(domain_id, env)
    except (ValueError, OSError):
        return None  # rclpy reports a bad ROS_DOMAIN_ID itself
    if not claim.held and not claim.inherited:
        print(f"[bringup] warning: ROS domain {domain_id} is reserved by another process "
              f"(pid {claim.holder or '?'}, {claim.path}): its nodes and this run's can talk to each other",
              flush=True)
    return claim
