"""The simulated tabletop: table, UR5 with the rod, the scene's bodies with ArUco markers, a camera.

Pure (pybullet, numpy, OpenCV; no rclpy). ``world`` is the table frame, z = 0 on the table top.
The arm is driven by a rod-tip velocity command in ``world`` (m/s), held until changed; every
physics step turns it into joint velocities by damped least squares (:mod:`ca3p_sim.motion`).

Example::

    from ca3p_msgs_py.scene_io import load_scene
    from ca3p_sim.world import SimWorld

    w = SimWorld(load_scene("paper_scene0"))
    w.move_rod_to((0.25, -0.02, 0.02))
    w.set_pusher_velocity((0.0, 0.05, 0.0))
    w.advance(2.0)
    print(w.body_poses()["target"], w.rod_tip())
    rgb, seg = w.render()
    w.close()
"""

from __future__ import annotations

import math
import pkgutil
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pybullet
from ca3p_msgs_py.tabletop import Tabletop, load_tabletop
from pybullet_utils import bullet_client

from . import bodies, markers, motion, reach, ur5
from .camera import RENDERERS, CameraModel

_COLOURS = {"target": [0.85, 0.25, 0.2, 1.0], "movable": [0.25, 0.6, 0.3, 1.0], "fixed": [0.45, 0.45, 0.5, 1.0]}
MARKER_LIFT = 0.0005  # m: marker quads float this far above the top face
TIP_ERROR_CAP = 0.01  # m: the tip reference never runs further than this ahead of the tip
#: Rod tip height (m) for pushing the 5 cm bodies: the rod's contact band (tip + 20 mm, see
#: ``ur5._rod_collision``) then straddles their mid height, where the simulated push matches the
#: planar limit-surface model best (tests/ca3p_sim/test_physics.py); lower pushes turn boxes more.
PUSH_TIP_Z = 0.02
TABLE_THICKNESS = 0.1  # m: the table top's slab (its top face at z = 0)
TABLE_HEIGHT = 0.75  # m: the floor lies this far below the table top, where a body pushed off the table lands
FLOOR_HALF = 3.0  # m: half the floor's side, large enough that its edges stay out of the camera view
_SEG_LINK_SHIFT = 24
_EGL_OWNER: int | None = None  # the SimWorld (id) holding this process's EGL plugin


class SimWorld:
    """One pybullet world of a ``ca3p-scene/1`` scene on the tabletop rig (see the module doc).

    ``renderer``: ``'egl'`` (the eglRenderer plugin, Mesa software rendering: about 3x faster),
    ``'tiny'`` (pybullet's CPU TinyRenderer) or ``'auto'`` (EGL when it loads, else tiny). One
    world per process can hold the EGL plugin; ``'auto'`` gives the others the tiny renderer
    (``.renderer`` says which one a world got). Both render the same pinhole camera.
    """

    def __init__(self, scene, tabletop: Tabletop | None = None, *, renderer: str = "auto", physics_hz: float = 240,
                 seed: int = 0, width: int | None = None, height: int | None = None):
        if renderer not in RENDERERS:
            raise ValueError(f"renderer must be one of {', '.join(RENDERERS)}, got {renderer!r}")
        if not (math.isfinite(physics_hz) and physics_hz >= 60):
            raise ValueError(f"physics_hz must be at least 60 Hz, got {physics_hz}")
        self.scene = scene
        self.tabletop = tabletop or load_tabletop()
        self.base_pose = tuple(float(v) for v in self.tabletop.base_pose_for(scene))
        self.rod_length = self.tabletop.rod_length
        reach.check_reachable(scene, self.base_pose, self.rod_length)
        self.dt = 1.0 / float(physics_hz)
        self.rng = np.random.default_rng(seed)
        self.limits = motion.MotionLimits()
        self.T_world_base = ur5.base_transform(self.base_pose)
        self.camera = CameraModel.from_spec(self.tabletop.camera, width, height)
        self._tmp = Path(tempfile.mkdtemp(prefix="ca3p_sim_"))
        self.pb = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self._egl_plugin = -1
        self.renderer = self._setup_renderer(renderer)
        self.coeffs = bodies.FrictionCoefficients.from_scene(scene.friction)
        self._build()
        self.time = 0.0
        self.reset()

    # ------------------------------------------------------------------ building
    def _setup_renderer(self, renderer: str) -> str:
        global _EGL_OWNER
        if renderer in ("auto", "egl"):
            if _EGL_OWNER is not None:  # the plugin is one per process: two EGL worlds break each other
                if renderer == "egl":
                    raise RuntimeError("another SimWorld in this process already uses the EGL renderer (one at a "
                                       "time: close it first, or use renderer='tiny' or 'auto')")
                return "tiny"
            loader = pkgutil.get_loader("eglRenderer")
            if loader is not None:
                self._egl_plugin = self.pb.loadPlugin(loader.get_filename(), "_eglRendererPlugin")
            if self._egl_plugin >= 0:
                _EGL_OWNER = id(self)
                return "egl"
            if renderer == "egl":
                raise RuntimeError("the pybullet eglRenderer plugin did not load; use renderer='tiny' or 'auto'")
        return "tiny"

    def _build(self) -> None:
        pb = self.pb
        pb.setGravity(0.0, 0.0, -9.81)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSolverIterations=20, numSubSteps=0,
                                     deterministicOverlappingPairs=1, enableConeFriction=1)
        s = self.scene
        tt = self.tabletop
        # the table top as tabletop.yaml's world.table says: a body pushed past its edge falls to the floor
        cx, cy = 0.5 * sum(tt.table_x), 0.5 * sum(tt.table_y)
        half = [0.5 * (tt.table_x[1] - tt.table_x[0]), 0.5 * (tt.table_y[1] - tt.table_y[0]), 0.5 * TABLE_THICKNESS]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.82, 0.74, 0.6, 1.0])
        self.table_id = pb.createMultiBody(0.0, col, vis, basePosition=[cx, cy, -half[2]])
        pb.changeDynamics(self.table_id, -1, lateralFriction=self.coeffs.table, restitution=0.0)
        floor = [FLOOR_HALF, FLOOR_HALF, 0.01]  # a box: pybullet's renderers draw no visual plane
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=floor)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=floor, rgbaColor=[0.35, 0.35, 0.38, 1.0])
        self.floor_id = pb.createMultiBody(0.0, col, vis, basePosition=[cx, cy, -TABLE_HEIGHT - floor[2]])
        urdf = self._tmp / "ur5_rod.urdf"
        urdf.write_text(ur5.urdf_text(ur5.RodSpec(self.tabletop.rod_diameter, self.tabletop.rod_length)))
        base = self.T_world_base
        yaw = self.base_pose[2]
        self.robot_id = pb.loadURDF(str(urdf), basePosition=base[:3, 3].tolist(),
                                    baseOrientation=[0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)],
                                    useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE)
        names = [pb.getJointInfo(self.robot_id, j)[1].decode() for j in range(pb.getNumJoints(self.robot_id))]
        self.joint_ids = [names.index(n) for n in ur5.JOINT_NAMES]
        self.rod_link = names.index("rod_joint")
        self.tip_link = names.index("rod_tip_joint")
        pb.changeDynamics(self.robot_id, self.rod_link, lateralFriction=self.coeffs.rod, restitution=0.0)
        for j in self.joint_ids:
            pb.changeDynamics(self.robot_id, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        self.body_ids: dict[str, int] = {}
        for b in s.bodies:
            self.body_ids[b.name] = bodies.create_body(pb, b, self.coeffs, _COLOURS[b.kind], self._tmp)
        self.marker_ids: dict[int, int] = {}  # ArUco id -> pybullet body of its textured quad
        self.marker_size: dict[int, float] = {}
        for tag, mid, size in [("body", b.marker_id, tt.body_marker_size) for b in s.bodies] + \
                [("ref", r.id, r.size) for r in tt.references]:
            png, obj = markers.write_marker_files(self._tmp, mid, size, tag, tt.dictionary)
            vs = pb.createVisualShape(pb.GEOM_MESH, fileName=str(obj), meshScale=[1, 1, 1])
            uid = pb.createMultiBody(0.0, -1, vs, basePosition=[0, 0, -1])
            pb.changeVisualShape(uid, -1, textureUniqueId=pb.loadTexture(str(png)), rgbaColor=[1, 1, 1, 1])
            self.marker_ids[mid], self.marker_size[mid] = uid, size
        for r in tt.references:
            self._place_marker(r.id, (r.pose[0], r.pose[1], MARKER_LIFT), r.pose[2])
        self.home = self._home_point()

    def _home_point(self) -> np.ndarray:
        """Where reset puts the rod tip: the middle of the workspace's near edge, at lift height."""
        s = self.scene
        z = max(b.height for b in s.bodies) + reach.LIFT_CLEARANCE
        return np.array([0.5 * sum(s.workspace_x), s.workspace_y[0], z])

    def _place_marker(self, marker_id: int, pos, yaw: float) -> None:
        self.pb.resetBasePositionAndOrientation(self.marker_ids[marker_id], [float(v) for v in pos],
                                                [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])

    def _sync_markers(self) -> None:
        for b in self.scene.bodies:
            pos, orn = self.pb.getBasePositionAndOrientation(self.body_ids[b.name])
            rot = np.array(self.pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
            top = np.asarray(pos) + rot @ np.array([0.0, 0.0, 0.5 * b.height + MARKER_LIFT])
            self.pb.resetBasePositionAndOrientation(self.marker_ids[b.marker_id], top.tolist(), orn)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the scene's initial state: bodies at their poses, the rod at home, no command."""
        for b in self.scene.bodies:
            self.set_body_pose(b.name, b.pose)
        self._v_cmd = np.zeros(3)
        q = motion.rest_posture(self.base_pose, self.home)
        self._q_rest = q
        self._set_joints(self._ik(self.home, q))
        self._p_ref = self.rod_tip()

    def set_body_pose(self, name: str, pose) -> None:
        """Put body ``name`` at planar ``pose`` (x, y, theta) in world, at rest on the table."""
        pose = tuple(float(v) for v in pose)
        if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
            raise ValueError(f"pose of {name!r} must be three finite numbers (x, y, theta), got {pose}")
        body = self.scene.body(name)
        pos, orn = bodies.com_pose(body, pose)
        uid = self.body_ids[name]
        self.pb.resetBasePositionAndOrientation(uid, pos, orn)
        self.pb.resetBaseVelocity(uid, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def body_poses(self) -> dict[str, tuple[float, float, float]]:
        """Ground-truth planar poses (x, y, theta) of the scene bodies' frames in world."""
        out = {}
        for b in self.scene.bodies:
            pos, orn = self.pb.getBasePositionAndOrientation(self.body_ids[b.name])
            out[b.name] = bodies.body_pose_from_com(b, pos, orn)
        return out

    def joint_positions(self) -> np.ndarray:
        """(6,) UR5 joint angles (rad)."""
        return np.array([s[0] for s in self.pb.getJointStates(self.robot_id, self.joint_ids)])

    def joint_velocities(self) -> np.ndarray:
        """(6,) UR5 joint speeds (rad/s)."""
        return np.array([s[1] for s in self.pb.getJointStates(self.robot_id, self.joint_ids)])

    def rod_tip(self) -> np.ndarray:
        """(3,) rod tip position in world (m), from the DH model at the measured joint angles."""
        return motion.tip_pose_world(self.joint_positions(), self.rod_length, self.T_world_base)[0]

    def rod_axis(self) -> np.ndarray:
        """(3,) unit rod axis (from the flange to the tip) in world."""
        return motion.tip_pose_world(self.joint_positions(), self.rod_length, self.T_world_base)[1]

    def link_frames_world(self) -> np.ndarray:
        """(7, 4, 4) DH frames 0..6 (base .. flange) in world, for drawing the arm."""
        return self.T_world_base @ ur5.frames(self.joint_positions())

    @property
    def pusher_velocity(self) -> np.ndarray:
        return self._v_cmd.copy()

    # ------------------------------------------------------------------ motion
    def set_pusher_velocity(self, v_world) -> None:
        """Command the rod tip's linear velocity (3,) in world (m/s); held until changed."""
        v = np.asarray(v_world, float).reshape(-1)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"pusher velocity must be three finite numbers (m/s), got {v_world!r}")
        self._v_cmd = v

    def _ik(self, p, seed) -> np.ndarray:
        p = np.asarray(p, float)
        best = None
        for s in (seed, motion.rest_posture(self.base_pose, p)):
            q, res = motion.solve_ik(p, s, self.rod_length, self.T_world_base, q_rest=self._q_rest)
            if best is None or res < best[1]:
                best = (q, res)
        if best[1] > 1e-5:
            raise ValueError(f"rod tip point {tuple(np.round(p, 4))} m is out of the arm's reach (IK residual "
                             f"{best[1]:.1e})")
        return best[0]

    def _set_joints(self, q) -> None:
        for j, v in zip(self.joint_ids, q):
            self.pb.resetJointState(self.robot_id, j, float(v), 0.0)

    def move_rod_to(self, p_world, settle: bool = True) -> None:
        """Place the arm by IK so the rod tip is at ``p_world`` (m), rod vertical; stops the command.

        With ``settle`` the world then runs 0.1 s holding the tip still (bodies come to rest).
        """
        p = np.asarray(p_world, float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"rod tip point must be three finite numbers (m), got {p_world!r}")
        if p[2] < self.limits.tip_z_min:
            raise ValueError(f"rod tip z {p[2]:.4f} m is below the table clearance {self.limits.tip_z_min} m")
        self._set_joints(self._ik(p, self.joint_positions()))
        self._v_cmd = np.zeros(3)
        self._p_ref = p.copy()
        if settle:
            self.advance(0.1)

    def _control(self) -> None:
        q = self.joint_positions()
        v = self._v_cmd.copy()
        if self._p_ref[2] + v[2] * self.dt < self.limits.tip_z_min:  # keep the tip above the table
            v[2] = max(0.0, (self.limits.tip_z_min - self._p_ref[2]) / self.dt)
        fb = ur5.frames(q)
        flange = self.T_world_base @ fb[6]
        axis = flange[:3, 2]
        tip = flange[:3, 3] + self.rod_length * axis
        err = self._p_ref - tip
        n = float(np.linalg.norm(err))
        if n > TIP_ERROR_CAP:  # blocked: do not wind up the reference
            err *= TIP_ERROR_CAP / n
            self._p_ref = tip + err
        jw = motion.world_jacobian(q, self.rod_length, self.T_world_base[:3, :3], fb)
        qd = motion.joint_velocity(q, v, err, axis, jw, self.limits, self.dt, q_rest=self._q_rest,
                                   k_pos=0.25 / self.dt, k_tilt=0.25 / self.dt)
        self._p_ref = self._p_ref + v * self.dt
        self.pb.setJointMotorControlArray(self.robot_id, self.joint_ids, self.pb.VELOCITY_CONTROL,
                                          targetVelocities=[float(x) for x in qd], forces=[500.0] * 6)

    def step(self, n: int = 1) -> None:
        """Run ``n`` physics steps (each ``1 / physics_hz`` s), the arm under velocity control."""
        for _ in range(int(n)):
            self._control()
            self.pb.stepSimulation()
            self.time += self.dt

    def advance(self, dt: float) -> None:
        """Run the physics for ``dt`` seconds of sim time (rounded to whole steps)."""
        self.step(int(round(float(dt) / self.dt)))

    # ------------------------------------------------------------------ camera
    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera image: ``rgb`` uint8 (H, W, 3) and ``seg`` int32 (H, W).

        ``seg`` holds ``body + ((link + 1) << 24)`` for each pixel (-1: background); split it with
        :func:`split_seg`.
        """
        self._sync_markers()
        c = self.camera
        r = pybullet.ER_BULLET_HARDWARE_OPENGL if self.renderer == "egl" else pybullet.ER_TINY_RENDERER
        _, _, rgba, _, seg = self.pb.getCameraImage(
            c.width, c.height, viewMatrix=c.view_matrix(), projectionMatrix=c.projection_matrix(self.renderer),
            renderer=r,
            shadow=0, lightDirection=[0.0, 0.0, 1.0], lightDistance=10.0,
            flags=pybullet.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX)
        rgb = np.asarray(rgba, np.uint8).reshape(c.height, c.width, 4)[:, :, :3]
        return np.ascontiguousarray(rgb), np.asarray(seg, np.int32).reshape(c.height, c.width)

    def marker_corners_world(self, marker_id: int) -> np.ndarray:
        """(4, 3) corners of a marker's black square in world (ArUco order TL, TR, BR, BL)."""
        self._sync_markers()
        pos, orn = self.pb.getBasePositionAndOrientation(self.marker_ids[marker_id])
        rot = np.array(self.pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return markers.marker_corners_local(self.marker_size[marker_id]) @ rot.T + np.asarray(pos)

    def marker_visibility(self, seg: np.ndarray) -> dict[int, float]:
        """Per ArUco id, the fraction of its quad's pixels that the mask shows (0 = hidden or outside)."""
        import cv2

        obj = split_seg(seg)[0]
        out = {}
        for mid, uid in self.marker_ids.items():
            pos, orn = self.pb.getBasePositionAndOrientation(uid)
            rot = np.array(self.pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
            quad = markers.marker_corners_local(markers.quad_side(self.marker_size[mid])) @ rot.T + np.asarray(pos)
            uv = self.camera.project(quad)
            if not np.all(np.isfinite(uv)):
                out[mid] = 0.0
                continue
            mask = np.zeros(seg.shape, np.uint8)
            cv2.fillConvexPoly(mask, np.round(uv * 16).astype(np.int32), 1, lineType=cv2.LINE_8, shift=4)
            area = max(float(abs(_shoelace(uv))), 1.0)
            out[mid] = float(min(1.0, np.count_nonzero((obj == uid) & (mask > 0)) / area))
        return out

    def close(self) -> None:
        """Disconnect pybullet and remove the temporary files."""
        global _EGL_OWNER
        if getattr(self, "pb", None) is not None:
            if self._egl_plugin >= 0:
                self.pb.unloadPlugin(self._egl_plugin)
                _EGL_OWNER = None
            self.pb.disconnect()
            self.pb = None
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def split_seg(seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body ids and link indices (-1: base) from a segmentation mask (background: body -1)."""
    seg = np.asarray(seg, np.int64)
    body = np.where(seg < 0, -1, seg & ((1 << _SEG_LINK_SHIFT) - 1))
    link = np.where(seg < 0, -1, (seg >> _SEG_LINK_SHIFT) - 1)
    return body, link


def _shoelace(uv: np.ndarray) -> float:
    x, y = uv[:, 0], uv[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
