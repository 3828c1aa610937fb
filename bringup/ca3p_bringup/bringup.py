"""``ca3p-bringup`` (``ros2 run ca3p_bringup bringup``): run the CA3P node set on a scene, end to end.

First removes the Fast DDS shared memory that killed processes left in /dev/shm (and says how much)
and marks its ``ROS_DOMAIN_ID`` as in use (:mod:`~ca3p_bringup.start_up`).
Starts the recorder (``ca3p-record``, its own process) and the nodes of ``--nodes`` (sim,
perception, planner, controller), each a separate process with its package's ``config/*.yaml`` and the
overrides (:class:`~ca3p_bringup.node_set.NodeSet`); waits until each is ready (its node name in the graph
and its key topic or service there; for the sim also a /clock message, for perception a scene-state message
with the target); sends the scene's goal on ``goal_pose``; follows the run
(:class:`~ca3p_bringup.run_monitor.RunMonitor` on the sim's ground truth, or on perception's scene state
without a sim; time in sim time, wall time without a sim) with a live progress line; then stops every
process (SIGINT, SIGTERM, SIGKILL; the recorder last, so the file is closed and complete), removes only
unlocked Fast DDS shared memory, and writes ``summary.json`` (whole or not at all: where it cannot be written,
a full disk, it goes to stderr), ``paths.png`` and, from the recording (:mod:`~ca3p_bringup.video`: not live),
``camera.mp4`` and ``camera.gif`` in ``--out``, which the recorder's ``metadata.yaml`` makes a rosbag2 bag
(the bringup writes that from the file where the recorder was killed).

Exit codes: 0 goal reached, 1 goal not reached (controller failure, time limit), 2 bad arguments
or scene, 3 a node died (the recorder too: reason ``disk full`` when it stopped because the disk
of the recording filled), 4 a node never came up, 130 interrupted (SIGINT/SIGTERM).

Why the recorder is a process of its own: a crash or exception of the bringup process cannot take
the recording with it (the clean-up stops it with SIGINT and it writes its summary; after a SIGKILL
of the bringup it gets SIGTERM through :mod:`~ca3p_bringup.die_with_parent` and still closes the
file cleanly, where an in-process recorder would leave a file without summary), and PNG coding of
the camera images runs on another core than the bringup's monitoring. Every node is started the same
way, so a killed bringup leaves no node running.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from . import run_monitor as rm
from .bag_metadata import ensure_bag_metadata
from .bringup_config import BringupConfig, BringupError, parse_command_line, ready_requirements
from .cpu_usage import CpuMeter, cpu_report, trees
from .node_set import NodeSet
from .recorder import EXIT_DISK_FULL, EXIT_WRITE_FAILED
from .results import FrameSampler, format_summary, log_tail, save_summary, write_figures
from .start_up import check_executables, start_up_checks
from .video import write_media_best_effort

CONTROLLER_STATUS = "ca3p_controller: execution"
CPU_SAMPLE_PERIOD_S = 0.5  # wall s between /proc readings: a tree that ends loses at most this much


class Bringup:
    """One run (see the module docstring). :meth:`run` returns the exit code; always call :meth:`close`."""

    def __init__(self, cfg: BringupConfig, scene, stop: threading.Event):
        self.cfg, self.scene, self.stop_event = cfg, scene, stop
        self.out = Path(cfg.out)
        self.logs = self.out / "logs"
        self.nodes = NodeSet(cfg, self.logs)
        self.procs = self.nodes.procs  # key -> NodeProcess, start order
        self.monitor = rm.RunMonitor(scene, cfg.time_limit, settle_s=cfg.settle,
                                     time_source="sim" if "sim" in cfg.nodes else "wall")
        g = cfg.gif
        self.frames = FrameSampler(float(g.get("period", 0.5)), int(g.get("max_frames", 60)), int(g.get("width", 160)))
        self.lock = threading.Lock()
        self.planner_results: list[dict] = []
        self.use_sim_clock = "sim" in cfg.nodes
        self.clock_s: float | None = None
        self.wall0 = time.monotonic()
        self._last_pose_t = -math.inf
        self.scene_state_seen = False  # a scene/state message with the target arrived
        self.node = None
        self.executor = None
        self.spin_thread = None
        self.exit_code: int | None = None
        self.cpu = CpuMeter(trees({}))
        self._goal_wall: float | None = None  # time.monotonic() when the goal was sent
        self._next_cpu_sample = 0.0

    # ------------------------------------------------------------------ time
    def now(self) -> float:
        """Seconds: sim time (latest /clock) when the sim runs, else wall time since the start."""
        if self.use_sim_clock:
            return self.clock_s if self.clock_s is not None else 0.0
        return time.monotonic() - self.wall0

    # ------------------------------------------------------------------ ROS side
    def start_ros(self) -> None:
        import rclpy
        from ca3p_msgs_py.ros.qos import qos_for
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Image
        from visualization_msgs.msg import MarkerArray

        from ca3p_msgs_py import names

        self.node = rclpy.create_node("ca3p_bringup")
        n = self.node
        n.create_subscription(Clock, names.CLOCK, self._on_clock, qos_for(names.CLOCK))
        if "sim" in self.cfg.nodes:  # the run is judged on ground truth; perception's output only shows it is up
            n.create_subscription(MarkerArray, names.SCENE_GROUND_TRUTH, self._on_scene,
                                  qos_for(names.SCENE_GROUND_TRUTH))
        n.create_subscription(MarkerArray, names.SCENE_STATE, self._on_scene_state, qos_for(names.SCENE_STATE))
        n.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diagnostics, qos_for(names.DIAGNOSTICS))
        n.create_subscription(PathMsg, names.PLAN_PATH, self._on_path, qos_for(names.PLAN_PATH))
        if self.cfg.camera_rate > 0 and self.cfg.record is None:  # else the GIF comes from the recording
            n.create_subscription(Image, names.CAMERA_IMAGE, self._on_image, qos_for(names.CAMERA_IMAGE), raw=True)
        self.goal_pub = n.create_publisher(PoseStamped, names.GOAL_POSE, qos_for(names.GOAL_POSE))
        if "sim" not in self.cfg.nodes:  # a real robot: where its base stands goes on TF from here (else the sim's)
            self.publish_robot_base()
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(n)
        self.spin_thread = threading.Thread(target=self._spin, name="ca3p_bringup_spin", daemon=True)
        self.spin_thread.start()

    def publish_robot_base(self) -> None:
        """/tf_static world -> ``base_link``: the UR5 base pose of the scene, else of ``tabletop.yaml``."""
        from ca3p_msgs_py.codecs.tf import transform_from_planar
        from ca3p_msgs_py.ros.tf import StaticTfPublisher
        from ca3p_msgs_py.tabletop import load_tabletop

        from ca3p_msgs_py import names

        self.tf_static = StaticTfPublisher(self.node)
        base = load_tabletop().base_pose_for(self.scene)
        self.tf_static.send([transform_from_planar(names.ROBOT_BASE_FRAME, self.node.get_clock().now().nanoseconds,
                                                   base)])

    def _spin(self) -> None:
        while not self.stop_event.is_set() and self.exit_code is None and self.executor.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except Exception as exc:  # noqa: BLE001 - a callback error must not kill the run silently
                print(f"\n[bringup] callback error: {exc!r}", file=sys.stderr, flush=True)

    def _on_clock(self, msg) -> None:
        self.clock_s = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _on_scene(self, msg) -> None:
        from ca3p_msgs_py.codecs.scene_markers import markers_to_scene

        t = self.now()
        if t - self._last_pose_t < 1.0 / max(self.cfg.pose_rate, 1e-3) - 1e-9:
            return
        self._last_pose_t = t
        poses = markers_to_scene(msg, self.scene).poses()
        with self.lock:
            self.monitor.on_poses(t, poses)

    def _on_scene_state(self, msg) -> None:
        target = self.scene.target.marker_id
        if not self.scene_state_seen and any(int(m.id) == target for m in msg.markers):
            self.scene_state_seen = True
        if "sim" not in self.cfg.nodes:
            self._on_scene(msg)

    def _on_diagnostics(self, msg) -> None:
        from ca3p_msgs_py.codecs.diagnostics import PLANNER_STATUS_NAME, values_from_status

        for st in msg.status:
            if st.name == CONTROLLER_STATUS:
                with self.lock:
                    self.monitor.on_controller(self.now(), values_from_status(st))
            elif st.name == PLANNER_STATUS_NAME:
                v = values_from_status(st)
                self.planner_results.append({k: v.get(k) for k in ("code", "request_id", "planning_time_s", "nodes",
                                                                    "face_switches", "obstacles_moved")})

    def _on_path(self, msg) -> None:
        from ca3p_msgs_py.codecs.plan_msgs import path_to_poses

        try:
            plan_id, poses = path_to_poses(msg)
        except ValueError as exc:
            print(f"\n[bringup] plan path not decoded: {exc}", file=sys.stderr, flush=True)
            return
        with self.lock:
            self.monitor.on_plan(self.now(), plan_id, [p for _, p in poses])

    def _on_image(self, data: bytes) -> None:
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image

        t = self.now()
        if not self.frames.due(t):
            return
        msg = deserialize_message(data, Image)
        if msg.encoding != "rgb8" or msg.step != 3 * msg.width:
            return
        rgb = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.width, 3)
        self.frames.add(t, rgb)

    # ------------------------------------------------------------------ graph checks
    def missing(self, key: str) -> list[str]:
        """What node ``key`` does not offer yet (empty: ready)."""
        spec = self.cfg.specs[key]
        n = self.node
        try:
            present = {name for name, ns in n.get_node_names_and_namespaces()}
        except Exception:  # noqa: BLE001
            present = set()
        if spec.node_name not in present:
            return [f"node {spec.node_name} in the graph"]
        req = ready_requirements(self.cfg, key)
        out = []
        for topic in req["publishes"]:
            if not any(i.node_name == spec.node_name for i in n.get_publishers_info_by_topic(topic)):
                out.append(f"its publisher of {topic}")
        for topic in req["subscribes"]:
            if not any(i.node_name == spec.node_name for i in n.get_subscriptions_info_by_topic(topic)):
                out.append(f"its subscription to {topic}")
        if req["services"]:
            try:
                services = {s for s, _ in n.get_service_names_and_types_by_node(spec.node_name, "/")}
            except Exception:  # noqa: BLE001 - the node left the graph meanwhile
                services = set()
            out += [f"its service {s}" for s in req["services"] if s not in services]
        if not out and key == "sim" and self.clock_s is None:
            out.append("a /clock message")
        if not out and key == "perception" and not self.scene_state_seen:
            out.append("a scene/state message with the target (is the camera running?)")
        return out

    def wait_ready(self) -> int | None:
        """Wait until every started process is ready; an exit code when the run cannot go on."""
        deadline = time.monotonic() + self.cfg.ready_timeout
        waiting = list(self.procs)
        while waiting:
            if self.stop_event.is_set():
                return self.fail(rm.EXIT_INTERRUPTED, "interrupted", "interrupted while the nodes were starting")
            dead = self.nodes.dead()
            if dead is not None:
                return self.node_died(*dead, starting=True)
            waiting = [k for k in waiting if self.missing(k)]
            if waiting and time.monotonic() > deadline:
                key = waiting[0]
                spec = self.cfg.specs[key]
                log = self.procs[key].log_path
                msg = (f"node {key!r} ({spec.node_name}) did not come up within {self.cfg.ready_timeout:g} s: missing "
                       f"{', '.join(self.missing(key))}; log {log}\n{log_tail(log)}")
                return self.fail(rm.EXIT_NOT_READY, f"not_ready: {key}", msg)
            time.sleep(0.1)
        print(f"[bringup] ready: {', '.join(self.procs)} "
              f"({time.monotonic() - self.wall0:.1f} s wall)", flush=True)
        return None

    def send_goal(self) -> None:
        from ca3p_msgs_py.codecs.pose import pose_stamped

        want = ("controller" in self.procs) + ("recorder" in self.procs)
        deadline = time.monotonic() + self.cfg.goal_wait
        recorder = self.cfg.specs["recorder"].node_name
        while time.monotonic() < deadline and not self.stop_event.is_set():
            subs = self.node.get_subscriptions_info_by_topic("/goal_pose")
            if self.goal_pub.get_subscription_count() >= want and (
                    "recorder" not in self.procs or any(i.node_name == recorder for i in subs)):
                break
            time.sleep(0.05)
        else:
            if not self.stop_event.is_set():
                print(f"[bringup] warning: goal_pose has {self.goal_pub.get_subscription_count()} subscriber(s) "
                      f"after {self.cfg.goal_wait:g} s (expected {want}); sending anyway", flush=True)
        t = self.now()
        self.cpu = CpuMeter(trees(self.pids()))
        self.cpu.begin()
        self._goal_wall = time.monotonic()
        self.goal_pub.publish(pose_stamped(self.scene.goal.pose, stamp_ns=int(round(t * 1e9))))
        with self.lock:
            self.monitor.start(t)
        g = self.scene.goal.pose
        print(f"[bringup] goal sent: ({g[0]:.3f}, {g[1]:.3f}, {g[2]:.3f}) at t={t:.2f} s; "
              f"time limit {self.cfg.time_limit:g} s", flush=True)

    # ------------------------------------------------------------------ outcome
    def fail(self, code: int, reason: str, message: str) -> int:
        with self.lock:
            self.monitor.end(code == rm.EXIT_SUCCESS, reason, code, message, self.now())
        print(f"\n[bringup] {message}", file=sys.stderr, flush=True)
        return code

    def node_died(self, key: str, code: int, starting: bool = False) -> int:
        spec = self.cfg.specs[key]
        how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
        reason = f"node_died: {key}"
        if key == "recorder" and code in (EXIT_DISK_FULL, EXIT_WRITE_FAILED):
            reason = "disk full" if code == EXIT_DISK_FULL else reason
            how += f": {'the disk is full' if code == EXIT_DISK_FULL else 'a write error'} at {self.cfg.record}; " \
                   "the file keeps every complete chunk before it (no summary; ca3p-replay reads it)"
        msg = (f"node {key!r} ({spec.node_name}) died {'while starting' if starting else 'during the run'} "
               f"({how}); log {self.procs[key].log_path}\n{log_tail(self.procs[key].log_path)}")
        return self.fail(rm.EXIT_NODE_DIED, reason, msg)

    def follow(self) -> int:
        tty = sys.stdout.isatty()
        period = 0.2 if tty else max(0.5, self.cfg.progress_period)
        next_print = 0.0
        while True:
            if self.stop_event.is_set():
                return self.fail(rm.EXIT_INTERRUPTED, "interrupted", "interrupted (SIGINT/SIGTERM): stopping")
            dead = self.nodes.dead()
            if dead is not None:
                return self.node_died(*dead)
            if time.monotonic() >= self._next_cpu_sample:
                self._next_cpu_sample = time.monotonic() + CPU_SAMPLE_PERIOD_S
                self.cpu.sample()
            with self.lock:
                outcome = self.monitor.update(self.now())
                line = self.monitor.progress_line()
            if time.monotonic() >= next_print or outcome is not None:
                next_print = time.monotonic() + period
                if tty:
                    sys.stdout.write("\r" + line.ljust(100))
                else:
                    sys.stdout.write(line + "\n")
                sys.stdout.flush()
            if outcome is not None:
                print(("\n" if tty else "") + f"[bringup] {'SUCCESS' if outcome.success else 'FAILED'}: "
                      f"{outcome.message}", flush=True)
                if outcome.success:
                    self.let_controller_finish(outcome.t)
                return outcome.exit_code
            time.sleep(0.05)

    def let_controller_finish(self, t_goal: float) -> None:
        """After success, give the controller up to ``finish_wait`` s (sim) to report its result (retreat)."""
        if "controller" not in self.procs or self.monitor.controller.result or self.cfg.finish_wait <= 0:
            return
        print(f"[bringup] waiting up to {self.cfg.finish_wait:g} s for the controller to finish "
              f"(phase {self.monitor.controller.phase})", flush=True)
        wall_deadline = time.monotonic() + 10.0 * self.cfg.finish_wait + 5.0  # a stalled clock cannot hold us
        while (not self.stop_event.is_set() and self.nodes.dead() is None and time.monotonic() < wall_deadline
               and self.now() - t_goal < self.cfg.finish_wait):
            with self.lock:
                if self.monitor.controller.result:
                    break
            time.sleep(0.05)

    def run(self) -> int:
        self.nodes.start()
        self.start_ros()
        code = self.wait_ready()
        if code is not None:
            return code
        self.send_goal()
        return self.follow()

    def pids(self) -> dict[str, int]:
        """The pid of every process of the run, by key."""
        return {k: p.pid for k, p in self.procs.items()}

    # ------------------------------------------------------------------ end
    def close(self, code: int) -> dict:
        """Stop everything, clean shared memory, write the results; returns the summary."""
        from ca3p_msgs_py.process import clean_shared_memory

        self.exit_code = code
        if self.spin_thread is not None:
            self.spin_thread.join(timeout=5.0)
        if self.node is not None:
            self.node.destroy_node()
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=1.0)
        self.cpu.sample()  # the last reading while every tree is still there
        wall_span = time.monotonic() - self._goal_wall if self._goal_wall is not None else None
        t0 = self.monitor.t_start
        sim_span = self.now() - t0 if t0 is not None else None
        codes = self.nodes.stop()
        removed = clean_shared_memory()
        if note := ensure_bag_metadata(self.cfg.record):  # the recorder writes it; killed, it could not
            print(f"[bringup] {note}", flush=True)
        with self.lock:
            if self.monitor.outcome is None:
                self.monitor.end(False, "ended", code, "the bringup ended before the run did")
            summary = self.monitor.summary(
                scene_file=self.cfg.scene, seed=self.cfg.seed, exit_code=code, nodes_started=list(self.procs),
                wall_time_s=time.monotonic() - self.wall0, time_source="sim" if self.use_sim_clock else "wall",
                recording=str(self.cfg.record) if self.cfg.record else None,
                processes={k: {"pid": p.pid, "node_name": self.cfg.specs[k].node_name, "log": str(p.log_path),
                               "exit_code": codes.get(k), "killed": bool(p.killed)} for k, p in self.procs.items()},
                node_logs={k: str(p.log_path) for k, p in self.procs.items()},
                shared_memory_removed=len(removed), planner_results=self.planner_results,
                cpu=cpu_report(self.cpu.table(), sim_span, wall_span),
                command_line=["ca3p-bringup", *self.cfg.argv])
            executed, plans = list(self.monitor.executed), [p.poses for p in self.monitor.plans]
            final = dict(self.monitor.last_poses)
        if save_summary(self.out, summary) is None:  # no room (a full disk): it went to stderr
            return summary
        write_figures(self.out, self.scene, f"{self.scene.name}: {summary['reason']} (exit {code})", executed, plans,
                      final, self.frames.frames, float(self.cfg.gif.get("frame_duration", 0.15)))
        if self.cfg.record is not None and self.cfg.record.is_file() and self.cfg.camera_rate > 0:
            write_media_best_effort(self.cfg.record, self.out, self.cfg.camera_rate, self.cfg.gif)
        return summary


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ca3p-bringup`` / ``bringup``; returns the exit code."""
    import rclpy
    from ca3p_msgs_py.environment import apply_to_current_process
    from ca3p_msgs_py.errors import SceneError
    from ca3p_msgs_py.process import StopEvent
    from ca3p_msgs_py.scene_io import load_scene
    from rclpy.signals import SignalHandlerOptions

    try:
        cfg = parse_command_line(argv)
        scene = load_scene(cfg.scene)
        check_executables(cfg)
    except (BringupError, SceneError, FileNotFoundError) as exc:
        print(f"ca3p-bringup: error: {exc}", file=sys.stderr)
        return rm.EXIT_BAD_ARGS
    cfg.out.mkdir(parents=True, exist_ok=True)
    stop = StopEvent()  # set by the signal handlers
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    domain_claim = start_up_checks()  # noqa: F841 - held (the domain marked as used) until this process ends
    apply_to_current_process()
    rclpy.init(args=["ca3p_bringup"], signal_handler_options=SignalHandlerOptions.NO)
    run = Bringup(cfg, scene, stop)
    code = rm.EXIT_FAILED
    try:
        code = run.run()
    except BringupError as exc:
        code = run.fail(rm.EXIT_BAD_ARGS, "bad_arguments", str(exc))
    finally:
        summary = run.close(code)
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print(format_summary(summary, cfg.out), flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
