"""The environment every CA3P node process runs in (pure: no rclpy).

:func:`ros_environment` builds a child environment: the Fast DDS profile shipped with this
package (16 MB shared-memory segment, so 640x480 rgb8 images at 30 Hz arrive without loss),
``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``, an optional private ``ROS_DOMAIN_ID``, and without the
``_ROS_WHEELS_BOOTSTRAP_COMPLETE`` guard of the PyPI ROS wheels (a child that inherits it cannot
load librcl). Everything else (``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE``, ``ROS_LOG_DIR``,
``ROS_PYTHON_CHECK_FIELDS``, ...) is kept from the base environment.

Example::

    import subprocess
    from ca3p_msgs_py.environment import ros_environment
    subprocess.run(["ca3p-sim", "--help"], env=ros_environment(domain_id=42))
"""

from __future__ import annotations

import os
from pathlib import Path

from .paths import DATA_DIR

#: Environment variable of the ROS PyPI wheels' bootstrapper; must not reach a child process.
BOOTSTRAP_GUARD = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"
RMW_IMPLEMENTATION = "rmw_fastrtps_cpp"
#: Shared-memory segment size the shipped profile configures (bytes).
SHM_SEGMENT_SIZE = 16 * 1024 * 1024


def fastdds_profile_path() -> Path:
    """Path of the shipped Fast DDS XML profile (``data/fastdds_profile.xml``)."""
    return Path(str(DATA_DIR / "fastdds_profile.xml"))


def ros_environment(base_env: dict | None = None, domain_id: int | None = None) -> dict:
    """A copy of ``base_env`` (default ``os.environ``) ready for a ROS node process.

    Sets ``FASTRTPS_DEFAULT_PROFILES_FILE`` (unless ``base_env`` already names a profile file that
    exists) and ``RMW_IMPLEMENTATION``; sets ``ROS_DOMAIN_ID`` when ``domain_id`` is given
    (0-101 on Linux; a ``ValueError`` otherwise); removes the bootstrap guard variable.
    """
    env = dict(os.environ if base_env is None else base_env)
    env.pop(BOOTSTRAP_GUARD, None)
    current = env.get("FASTRTPS_DEFAULT_PROFILES_FILE")
    if not current or not Path(current).is_file():
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(fastdds_profile_path())
    env["RMW_IMPLEMENTATION"] = RMW_IMPLEMENTATION
    if domain_id is not None:
        if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 101:
            raise ValueError(f"domain_id must be an integer in 0-101, got {domain_id!r}")
        env["ROS_DOMAIN_ID"] = str(domain_id)
    return env


def apply_to_current_process() -> None:
    """Point this process's own Fast DDS at the shipped profile (call before ``rclpy.init``).

    Leaves an existing valid ``FASTRTPS_DEFAULT_PROFILES_FILE`` alone.
    """
    current = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE")
    if not current or not Path(current).is_file():
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(fastdds_profile_path())
    os.environ.setdefault("RMW_IMPLEMENTATION", RMW_IMPLEMENTATION)
