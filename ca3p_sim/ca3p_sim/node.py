"""ROS 2 node of the simulation (the only rclpy module of ca3p_sim): ``ros2 run ca3p_sim sim_node``.

A loop thread owns the :class:`~ca3p_sim.world.SimWorld`: it steps the physics, paced by
``real_time_factor`` (0: as fast as possible) and, with ``lockstep``, by the pusher commands
(each command allows ``lockstep_period`` s more sim time; before the first command the sim runs
freely; with no command for ``lockstep_wait`` wall seconds it goes on anyway). It publishes
``/clock`` (50 Hz by default, at most 100), the camera image (rgb8) and CameraInfo (sensor-data QoS), the
latched camera pose, the ground-truth scene, the rod tip pose, joint states and the arm's
markers, every message stamped with sim time; on ``/tf_static`` world -> ``base_link`` (the UR5 base),
on ``/tf`` (with the scene state) world -> ``sim/<body>`` and ``sim/rod_tip``, the ground truth. The
command watchdog (``command_timeout`` s of sim time) stops the arm when commands stop. ``sim/reset``
(std_srvs/Trigger) restores the scene's initial state.
"""

from __future__ import annotations

import array
import sys
import threading
import time
from dataclasses import replace

import numpy as np
import rclpy
from ca3p_msgs_py.codecs.plan_request import velocity_from_twist
from ca3p_msgs_py.codecs.scene_markers import scene_to_markers
from ca3p_msgs_py.codecs.tf import scene_transforms, transform_from_matrix
from ca3p_msgs_py.codecs.time import ns_to_time
from ca3p_msgs_py.ros.parameters import declare_table
from ca3p_msgs_py.ros.qos import qos_for
from ca3p_msgs_py.ros.spin import run_node
from ca3p_msgs_py.ros.tf import StaticTfPublisher, TfPublisher
from ca3p_msgs_py.scene_io import load_scene
from ca3p_msgs_py.tabletop import load_tabletop
from geometry_msgs.msg import Point, PoseStamped, TwistStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from ca3p_msgs_py import names

from . import frames, ur5
from .parameters import MAX_CLOCK_RATE, NODE_NAME, TABLE, SimLoopConfig, loop_config


def _ns(t: float) -> int:
    return int(round(t * 1e9))


#: publisher key -> the SimLoopConfig rate that paces it
_PERIODS = {"clock": "clock_rate", "camera": "camera_rate", "state": "state_rate", "markers": "markers_rate"}


def _periods(cfg: SimLoopConfig) -> dict[str, float | None]:
    """Sim s between messages of each kind (None: not published); /clock at most MAX_CLOCK_RATE."""
    out = {k: (1.0 / getattr(cfg, r) if getattr(cfg, r) > 0 else None) for k, r in _PERIODS.items()}
    if out["clock"] is not None:
        out["clock"] = max(out["clock"], 1.0 / MAX_CLOCK_RATE)
    return out


class SimNode(Node):
    """The simulation node (see the module doc)."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        values = declare_table(self, TABLE, apply=self.on_parameters)
        self.cfg = p = loop_config(values)  # replaced whole on a change: the loop thread reads one at a time
        self._scene = load_scene(values["scene_file"])
        self._tabletop = load_tabletop(values["tabletop_file"] or None)
        # the loop thread builds, steps, renders and closes the world: the EGL context lives in it
        self._ready = threading.Event()
        self._build_error: BaseException | None = None
        self._stop = threading.Event()
        self._go = threading.Event()  # set once publishers and callbacks exist
        self._thread = threading.Thread(target=self._loop, name="ca3p_sim_loop", daemon=True)
        self._thread.start()
        self._ready.wait()
        if self._build_error is not None:
            raise self._build_error
        scene = self._scene
        self.get_logger().info(f"scene {scene.name!r}, renderer {self.world.renderer}, physics {p.physics_rate} Hz, "
                               f"camera {p.camera_rate} Hz {p.camera_width}x{p.camera_height}, real-time "
                               f"factor {p.real_time_factor}, lockstep {p.lockstep}")
        pub = self.create_publisher
        self.pub_clock = pub(Clock, names.CLOCK, qos_for(names.CLOCK))
        self.pub_image = pub(Image, names.CAMERA_IMAGE, qos_for(names.CAMERA_IMAGE))
        self.pub_info = pub(CameraInfo, names.CAMERA_INFO, qos_for(names.CAMERA_INFO))
        self.pub_cam_pose = pub(PoseStamped, names.CAMERA_POSE, qos_for(names.CAMERA_POSE))
        self.pub_truth = pub(MarkerArray, names.SCENE_GROUND_TRUTH, qos_for(names.SCENE_GROUND_TRUTH))
        self.pub_tip = pub(PoseStamped, names.ROD_TIP_POSE, qos_for(names.ROD_TIP_POSE))
        self.pub_joints = pub(JointState, names.JOINT_STATES, qos_for(names.JOINT_STATES))
        self.pub_robot = pub(MarkerArray, names.ROBOT_MARKERS, qos_for(names.ROBOT_MARKERS))
        self.tf, self.tf_static = TfPublisher(self), StaticTfPublisher(self)
        self.create_subscription(TwistStamped, names.PUSHER_COMMAND, self._on_command, qos_for(names.PUSHER_COMMAND))
        self.create_service(Trigger, names.SIM_RESET, self._on_reset)
        self._lock = threading.Lock()
        self._pending_v = None  # newest command not yet applied
        self._n_commands = 0
        self._allowed = 0.0  # lockstep: sim time the commands allow
        self._last_clock = -1.0  # sim time of the last /clock message
        self._last_cmd_wall = time.monotonic()
        self._reset_events: list[threading.Event] = []
        self._publish_camera_pose()
        self.tf_static.send([transform_from_matrix(names.ROBOT_BASE_FRAME, _ns(self.world.time),
                                                   self.world.T_world_base)])
        self._go.set()

    # ------------------------------------------------------------------ callbacks
    def on_parameters(self, changed: dict) -> None:
        """Accepted changes (checked against ``TABLE``): the loop uses them from its next step."""
        self.cfg = replace(self.cfg, **changed)
        self.get_logger().info(f"parameters changed: {changed}")

    def _on_command(self, msg) -> None:
        try:
            v, _ = velocity_from_twist(msg)
        except ValueError as exc:
            self.get_logger().warning(f"pusher command ignored: {exc}", throttle_duration_sec=2.0)
            return
        with self._lock:
            self._pending_v = v
            self._n_commands += 1
            self._last_cmd_wall = time.monotonic()
            self._allowed = max(self._allowed, self.world.time) + self.cfg.lockstep_period

    def _on_reset(self, request, response):
        done = threading.Event()
        with self._lock:
            self._reset_events.append(done)
        response.success = bool(done.wait(10.0))
        response.message = "scene reset to its initial state" if response.success else "reset timed out"
        return response

    # ------------------------------------------------------------------ loop
    def _loop(self) -> None:
        p = self.cfg
        try:
            from .world import SimWorld  # here, not at the top: pybullet prints a banner on import (not for --help)

            self.world = SimWorld(self._scene, self._tabletop, renderer=p.renderer, physics_hz=p.physics_rate,
                                  seed=p.seed, width=p.camera_width, height=p.camera_height)
        except Exception as exc:  # noqa: BLE001 - handed to the constructor, which raises it
            self._build_error = exc
            self._ready.set()
            return
        self._ready.set()
        try:
            while not self._go.wait(0.1):
                if self._stop.is_set():
                    return
            self._run()
        except Exception as exc:  # noqa: BLE001 - report, then end the process cleanly
            if not self.context.ok():  # Ctrl-C / SIGTERM shut the context down under a publish: a normal end
                return
            self.get_logger().error(f"simulation loop failed: {exc!r}")
            self._stop.set()
            rclpy.try_shutdown()
        finally:
            self.world.close()

    def _run(self) -> None:
        w = self.world
        p = None
        due = {k: 0.0 for k in _PERIODS}
        last_cmd_sim = -1e9
        while not self._stop.is_set() and rclpy.ok():
            if p is not self.cfg:  # start, or the parameters changed: new rates and pacing from here on
                p = self.cfg
                periods = _periods(p)
                rtf = p.real_time_factor
                wall0, sim0 = time.monotonic(), w.time
            with self._lock:
                v, self._pending_v = self._pending_v, None
                resets, self._reset_events = self._reset_events, []
                n_cmd, allowed, idle = self._n_commands, self._allowed, time.monotonic() - self._last_cmd_wall
            if resets:
                w.reset()
                last_cmd_sim = -1e9
                for ev in resets:
                    ev.set()
            if v is not None:
                w.set_pusher_velocity(v)
                last_cmd_sim = w.time
            if p.lockstep and n_cmd > 0 and w.time + 0.5 * w.dt >= allowed:
                wait = p.lockstep_wait
                if wait <= 0 or idle < wait:
                    if self._last_clock < w.time and periods["clock"] is not None:
                        # let sim-time timers (the controller's) see the time lockstep waits at
                        self._publish_clock(w.time)
                        due["clock"] = w.time + periods["clock"] - 1e-9
                    time.sleep(0.0005)
                    wall0, sim0 = time.monotonic(), w.time
                    continue
            if rtf > 0:
                ahead = (w.time - sim0) / rtf - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(min(ahead, 0.05))
                    continue
            if w.time - last_cmd_sim > p.command_timeout and np.any(w.pusher_velocity != 0.0):
                w.set_pusher_velocity((0.0, 0.0, 0.0))  # watchdog: commands stopped
            w.step()
            t = w.time
            for key, period in periods.items():
                if period is not None and t + 1e-9 >= due[key]:
                    # the clock never faster than its rate; the others keep their mean rate
                    due[key] = t + period - 1e-9 if key == "clock" else max(due[key] + period, t)
                    getattr(self, f"_publish_{key}")(t)

    # ------------------------------------------------------------------ publishing
    def _publish_clock(self, t: float) -> None:
        self._last_clock = t
        self.pub_clock.publish(Clock(clock=ns_to_time(_ns(t))))

    def _publish_camera(self, t: float) -> None:
        rgb, _ = self.world.render()
        stamp = ns_to_time(_ns(t))
        c = self.world.camera
        img = Image()
        img.header.stamp, img.header.frame_id = stamp, names.CAMERA_OPTICAL_FRAME
        img.height, img.width, img.encoding, img.is_bigendian, img.step = int(c.height), int(c.width), "rgb8", 0, \
            int(3 * c.width)
        img.data = array.array("B", rgb.tobytes())
        info = CameraInfo(**self.world.camera.camera_info_fields())
        info.header = img.header
        self.pub_image.publish(img)
        self.pub_info.publish(info)

    def _publish_camera_pose(self) -> None:
        t = self.world.camera.T_world_optical
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = ns_to_time(_ns(self.world.time)), names.WORLD_FRAME
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in t[:3, 3])
        q = frames.quaternion_from_matrix(t[:3, :3])
        msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w = q
        self.pub_cam_pose.publish(msg)

    def _publish_state(self, t: float) -> None:
        w = self.world
        stamp = ns_to_time(_ns(t))
        q, qd = w.joint_positions(), w.joint_velocities()
        js = JointState(name=list(ur5.JOINT_NAMES), position=[float(v) for v in q], velocity=[float(v) for v in qd])
        js.header.stamp = stamp
        self.pub_joints.publish(js)
        f = w.link_frames_world()[6]
        tip = f[:3, 3] + w.rod_length * f[:3, 2]
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = stamp, names.WORLD_FRAME
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in tip)
        o = frames.quaternion_from_matrix(f[:3, :3])
        msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w = o
        self.pub_tip.publish(msg)
        truth = w.scene.with_poses(w.body_poses())
        self.pub_truth.publish(scene_to_markers(truth, stamps_ns=_ns(t)))
        tip_frame = np.array(f)
        tip_frame[:3, 3] = tip
        self.tf.send(scene_transforms(truth, _ns(t), names.ground_truth_frame)
                     + [transform_from_matrix(names.SIM_ROD_TIP_FRAME, _ns(t), tip_frame)])

    def _publish_markers(self, t: float) -> None:
        w = self.world
        out = MarkerArray()
        stamp = ns_to_time(_ns(t))
        for i, (a, b, part) in enumerate(frames.arm_segments(w.link_frames_world(), w.rod_length)):
            m = Marker()
            m.header.stamp, m.header.frame_id = stamp, names.WORLD_FRAME
            m.ns, m.id, m.type, m.action = part, i, Marker.LINE_LIST, Marker.ADD
            m.points = [Point(x=float(a[0]), y=float(a[1]), z=float(a[2])),
                        Point(x=float(b[0]), y=float(b[1]), z=float(b[2]))]
            width = w.tabletop.rod_diameter if part == "rod" else 0.08
            m.scale.x = float(width)
            m.pose.orientation.w = 1.0
            m.color.r, m.color.g, m.color.b, m.color.a = (0.95, 0.9, 0.6, 1.0) if part == "rod" else (0.4, 0.55, 0.8,
                                                                                                      0.8)
            out.markers.append(m)
        self.pub_robot.publish(out)

    def close(self) -> None:
        """Stop the loop thread (it closes the world)."""
        self._stop.set()
        self._thread.join(timeout=10.0)


def main(argv=None) -> int:
    """Entry point of ``sim_node``."""
    return run_node(SimNode, argv, doc=__doc__, params=TABLE, on_exit=lambda node: node.close(),
                    usage="sim_node [--ros-args -p scene_file:=NAME -p camera_rate:=10.0 ...]")


if __name__ == "__main__":
    sys.exit(main())
