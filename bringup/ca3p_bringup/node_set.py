"""The bringup's process set: the recorder and the nodes, each its own process (pure: no rclpy).

:class:`NodeSet` starts the recorder first (so it sees every node's first messages) and then the nodes of
``--nodes`` through :func:`ca3p_msgs_py.process.start_node`, each wrapped by
:mod:`~ca3p_bringup.die_with_parent` (SIGTERM should the bringup die, even by SIGKILL: no orphaned node set);
it reports the first process that ended, and stops the nodes in parallel and the recorder last, so the
recording is closed and complete.

Logs: one per process, ``<log dir>/<key>.log``, its stdout and stderr. rcl's own log file (``ROS_LOG_DIR``,
which :func:`~ca3p_msgs_py.process.start_node` points at the same folder) would repeat every line of it as
``python_<pid>_<time>.log``: each process is started with ``--disable-external-lib-logs``.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from .bringup_config import BringupConfig, node_launch
from .die_with_parent import wrap

#: ``--ros-args`` of every process: no rcl log file beside the process's own log (see the module docstring).
ONE_LOG_ARGS = ("--disable-external-lib-logs",)
RECORDER = "recorder"


class NodeSet:
    """The processes of one run, by key (``recorder``, ``sim``, ``perception``, ``planner``, ``controller``),
    in start order. :meth:`stop` always; a process that ended is reported by :meth:`dead`."""

    def __init__(self, cfg: BringupConfig, log_dir: Path):
        self.cfg, self.log_dir = cfg, Path(log_dir)
        self.procs: dict[str, object] = {}  # key -> ca3p_msgs_py.process.NodeProcess

    def keys(self) -> list[str]:
        """What this run starts: the recorder (unless ``--no-record``), then ``--nodes`` in order."""
        return ([RECORDER] if self.cfg.record is not None else []) + list(self.cfg.nodes)

    def start(self) -> None:
        """Start every process (not waiting for it to be ready); prints each command line and its log."""
        from ca3p_msgs_py.process import start_node

        for key in self.keys():
            launch = node_launch(self.cfg, key)
            if key == RECORDER:
                self.cfg.record.parent.mkdir(parents=True, exist_ok=True)
                launch.argv += ["--out", str(self.cfg.record)]
            ros_args = [*launch.ros_args, *ONE_LOG_ARGS]
            proc = start_node(wrap(launch.argv), name=key, log_dir=self.log_dir, ros_args=ros_args)
            self.procs[key] = proc
            shown = " ".join([*launch.argv, "--ros-args", *ros_args])
            print(f"[bringup] started {key} (pid {proc.pid}): {shown}  log {proc.log_path}", flush=True)
            for note in launch.notes:
                print(f"[bringup] {key}: {note}", flush=True)

    def dead(self) -> tuple[str, int] | None:
        """(key, exit code) of the first started process that has ended, else None."""
        for key, proc in self.procs.items():
            code = proc.poll()
            if code is not None:
                return key, code
        return None

    def stop(self) -> dict[str, int]:
        """Stop the nodes (in parallel), then the recorder; returns ``{key: exit code}``."""
        nodes = [k for k in self.procs if k != RECORDER]
        codes = {}
        if nodes:
            with ThreadPoolExecutor(max_workers=len(nodes)) as pool:
                futures = {k: pool.submit(self.procs[k].stop, self.cfg.stop_timeout) for k in nodes}
                codes = {k: f.result() for k, f in futures.items()}
        if RECORDER in self.procs:
            codes[RECORDER] = self.procs[RECORDER].stop(self.cfg.stop_timeout)
        return codes
