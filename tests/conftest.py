"""Shared test harness.

Every test session gets its own ``ROS_DOMAIN_ID``, LOCALHOST discovery, a temporary
``ROS_LOG_DIR`` and ``ROS_PYTHON_CHECK_FIELDS=1``; processes started through the
``processes`` fixture are ended (and their shared memory cleaned) when the test ends.
"""

from __future__ import annotations

import os
import random
import tempfile

import pytest
from ca3p_msgs_py.environment import apply_to_current_process
from ca3p_msgs_py.testing import ProcessGroup

_DOMAIN = int(os.environ.get("CA3P_TEST_DOMAIN_ID", random.Random(os.getpid()).randint(20, 100)))
os.environ["ROS_DOMAIN_ID"] = str(_DOMAIN)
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
