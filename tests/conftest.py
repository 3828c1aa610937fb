"""Shared test harness.

Every test session gets its own ``ROS_DOMAIN_ID``, reserved for the session through its lock file
(:func:`ca3p_msgs_py.environment.reserve_domain_id`: no other test session or ``ca3p-bringup`` on this
machine uses it meanwhile; ``CA3P_TEST_DOMAIN_ID`` picks one), LOCALHOST discovery, a temporary
``ROS_LOG_DIR`` and ``ROS_PYTHON_CHECK_FIELDS=1``; processes started through the
``processes`` fixture are ended (and their shared memory cleaned) when the test ends.
"""

from __future__ import annotations

import os
import tempfile

import pytest
from ca3p_msgs_py.environment import apply_to_current_process, claim_domain_id, reserve_domain_id
from ca3p_msgs_py.testing import ProcessGroup


def _reserve():
    wanted = os.environ.get("CA3P_TEST_DOMAIN_ID")
    if not wanted:
        return reserve_domain_id()
    claim = claim_domain_id(int(wanted), env={})
    if not claim.held:
        raise pytest.UsageError(f"CA3P_TEST_DOMAIN_ID={wanted}: that domain is reserved by pid {claim.holder} "
                                f"({claim.path})")
    return claim


_RESERVATION = _reserve()  # held until this process ends
_DOMAIN = _RESERVATION.domain_id
_RESERVATION.export(os.environ)  # ROS_DOMAIN_ID, and the mark that tells a child bringup it is ours
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_PYTHON_CHECK_FIELDS"] = "1"
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="ca3p_test_roslog_"))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
apply_to_current_process()  # the Fast DDS profile etc., before any rclpy.init in this process


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """The private ROS_DOMAIN_ID of this test session."""
    return _DOMAIN


@pytest.fixture
def processes(tmp_path):
    """Start node processes with ``processes.start(...)``; all are stopped when the test ends."""
    with ProcessGroup(log_dir=tmp_path) as group:
        yield group
