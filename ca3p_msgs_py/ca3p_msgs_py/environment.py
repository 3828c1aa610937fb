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
    subprocess.run(["ca3p-sim-node", "--help"], env=ros_environment(domain_id=42))

A private domain is taken with :func:`reserve_domain_id`: an exclusive ``flock`` on
``/tmp/ca3p-ros-domain-<id>.lock`` for as long as the reservation is held (the kernel drops it when
the holder dies, even by SIGKILL), so two test sessions, or a test session and a ``ca3p-bringup``
(which marks the domain it runs on with :func:`claim_domain_id`), never share a domain by chance::

    with reserve_domain_id() as domain:
        subprocess.run(["ca3p-sim-node"], env=domain.export(ros_environment(domain_id=domain.domain_id)))
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path

from .paths import DATA_DIR

#: Environment variable of the ROS PyPI wheels' bootstrapper; must not reach a child process.
BOOTSTRAP_GUARD = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"
RMW_IMPLEMENTATION = "rmw_fastrtps_cpp"
#: Shared-memory segment size the shipped profile configures (bytes).
SHM_SEGMENT_SIZE = 16 * 1024 * 1024
#: Domain ids a reservation tries: 0 is every ROS user's default; 101 is the highest id whose ports
#: stay below Linux's ephemeral range with the default port mapping (ROS 2's documented limit).
RESERVABLE_DOMAIN_IDS = range(1, 102)
#: Where the lock files live (``/tmp``: shared by every user and session of the machine).
DOMAIN_LOCK_DIR = Path(tempfile.gettempdir())
#: Set by a reservation in its children's environment (:meth:`DomainReservation.export`): the domain
#: its holder reserved for them, so a child does not take its parent's lock for a stranger's.
RESERVED_DOMAIN_VAR = "CA3P_RESERVED_ROS_DOMAIN_ID"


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


def domain_lock_path(domain_id: int, lock_dir: Path | None = None) -> Path:
    """``<lock_dir>/ca3p-ros-domain-<id>.lock`` (default dir :data:`DOMAIN_LOCK_DIR`)."""
    return Path(DOMAIN_LOCK_DIR if lock_dir is None else lock_dir) / f"ca3p-ros-domain-{int(domain_id)}.lock"


class DomainReservation:
    """A held lock on one domain id (from :func:`reserve_domain_id` or :func:`claim_domain_id`).

    ``domain_id``; ``path`` (the lock file); ``held`` (this process holds the lock); ``inherited`` (a parent
    holds it for this process); ``holder`` (the pid written in the lock file by the other process that
    holds it; None if unknown).
    :meth:`release` (or leaving the ``with`` block, or the process ending) frees the id.
    """

    def __init__(self, domain_id: int, path: Path, fd: int | None, holder: int | None = None,
                 inherited: bool = False):
        self.domain_id, self.path, self._fd, self.holder = int(domain_id), Path(path), fd, holder
        self.inherited = bool(inherited)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def export(self, env: dict | None = None) -> dict:
        """``env`` (default ``os.environ``, changed in place) with ``ROS_DOMAIN_ID`` and
        :data:`RESERVED_DOMAIN_VAR` set to this id; returns it."""
        env = os.environ if env is None else env
        env["ROS_DOMAIN_ID"] = env[RESERVED_DOMAIN_VAR] = str(self.domain_id)
        return env

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the only descriptor drops the flock
            self._fd = None

    def __enter__(self) -> DomainReservation:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __repr__(self) -> str:
        state = ("held" if self.held else "held by a parent" if self.inherited
                 else f"held by pid {self.holder}" if self.holder else "held by another process")
        return f"DomainReservation({self.domain_id}, {state}, {self.path})"


def _try_lock(domain_id: int, lock_dir: Path | None) -> DomainReservation:
    """The lock of ``domain_id`` if no other process holds it (then the file gets this pid), else unheld."""
    path = domain_lock_path(domain_id, lock_dir)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except OSError:  # another user's file we may not open: treat as taken
        return DomainReservation(domain_id, path, None)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        try:
            holder = int(os.pread(fd, 32, 0).split()[0])
        except (OSError, ValueError, IndexError):
            holder = None
        os.close(fd)
        return DomainReservation(domain_id, path, None, holder)
    try:
        os.fchmod(fd, 0o666)  # another user may take the id later (the umask narrowed the mode)
    except OSError:
        pass
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)  # for people: who holds it
    return DomainReservation(domain_id, path, fd)


def reserve_domain_id(candidates=RESERVABLE_DOMAIN_IDS, lock_dir: Path | None = None,
                      seed: int | None = None) -> DomainReservation:
    """Reserve a domain id no other process holds: the first free one of ``candidates``.

    The ids are tried from a start drawn with ``seed`` (default: this pid), wrapping round, so parallel
    sessions rarely try the same id first. Raises ``RuntimeError`` when every candidate is taken.
    """
    ids = [int(i) for i in candidates]
    for i in ids:
        if not 0 <= i <= 101:
            raise ValueError(f"domain id must be in 0-101, got {i}")
    if not ids:
        raise ValueError("no candidate domain ids")
    k = random.Random(os.getpid() if seed is None else seed).randrange(len(ids))
    for domain_id in ids[k:] + ids[:k]:
        reservation = _try_lock(domain_id, lock_dir)
        if reservation.held:
            return reservation
    raise RuntimeError(f"every ROS domain id of {ids[0]}-{ids[-1]} is reserved "
                       f"(lock files {domain_lock_path(ids[0], lock_dir).parent}/ca3p-ros-domain-*.lock)")


def claim_domain_id(domain_id: int, env: dict | None = None, lock_dir: Path | None = None) -> DomainReservation:
    """Mark ``domain_id``, which this process is about to use, as reserved (for a process that was given its id).

    Returns a held reservation when the id was free; an unheld one when the parent reserved it for this
    process (``env``, default ``os.environ``, has :data:`RESERVED_DOMAIN_VAR` equal to the id: nothing to
    do) or when another process holds it (``holder``: then nodes of both may talk to each other).
    """
    env = os.environ if env is None else env
    if env.get(RESERVED_DOMAIN_VAR) == str(int(domain_id)):
        return DomainReservation(domain_id, domain_lock_path(domain_id, lock_dir), None, inherited=True)
    return _try_lock(domain_id, lock_dir)
