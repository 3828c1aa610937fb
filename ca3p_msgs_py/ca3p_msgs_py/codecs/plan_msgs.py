"""Plan ⇄ ``nav_msgs/Path`` (slider poses) and ⇄ ``trajectory_msgs/JointTrajectory`` (control sequence).

Both carry the plan id (ns) as ``header.stamp`` and ``world`` as the frame.

- Path: one ``PoseStamped`` per step: the target's planned pose (z = 0, yaw quaternion), stamped
  plan id + the step's nominal time ``t``.
- JointTrajectory: ``joint_names`` = :data:`ca3p_msgs_py.names.CONTROL_COLUMNS`
  (``x y theta face contact_offset rod_x rod_y f_n f_t slide_rate``) then ``<obstacle>/x``,
  ``<obstacle>/y``, ``<obstacle>/theta`` for every movable obstacle (scene order); one point per
  step with those columns in ``positions`` (``face`` as a float) and ``time_from_start`` = ``t``.
  Nothing else is on the wire: ``scene``, ``planner``, ``seed`` and ``stats`` are given to the
  decoder; ``face_switch`` is derived from face changes; ``t`` is rounded to the nanosecond.

Example::

    from ca3p_msgs_py.codecs.plan_msgs import plan_to_path, plan_to_trajectory, trajectory_to_plan
    path, traj = plan_to_path(plan), plan_to_trajectory(plan, scene)
    plan2 = trajectory_to_plan(traj, scene="paper_scene0", planner="ca3p")
    plan2.plan_id == plan.plan_id and plan2.steps[3].face == plan.steps[3].face
"""

from __future__ import annotations

import math

from nav_msgs.msg import Path
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..errors import CodecError
from ..names import CONTROL_COLUMNS, OBSTACLE_COLUMNS, WORLD_FRAME
from ..plan import Plan, PlanStep
from ..scene import Scene
from .pose import planar_from_pose_stamped, pose_stamped
from .time import duration_to_s, ns_to_time, s_to_duration, s_to_ns, time_to_ns


def control_columns(obstacle_names) -> list[str]:
    """The ``joint_names`` of a control sequence pushing the named movable obstacles."""
    return [*CONTROL_COLUMNS, *(f"{n}/{c}" for n in obstacle_names for c in OBSTACLE_COLUMNS)]


def plan_to_path(plan: Plan, frame_id: str = WORLD_FRAME) -> Path:
    """The plan's slider poses as a ``nav_msgs/Path`` (empty path for an empty plan = failure)."""
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = ns_to_time(plan.plan_id)
    msg.poses = [pose_stamped(s.pose, plan.plan_id + s_to_ns(s.t), frame_id) for s in plan.steps]
    return msg


def path_to_poses(msg: Path, expected_frame: str = WORLD_FRAME) -> tuple[int, list[tuple[float, tuple]]]:
    """``(plan_id, [(t, (x, y, theta)), ...])`` of a plan path; ``CodecError`` on a bad pose."""
    plan_id = time_to_ns(msg.header.stamp)
    out = []
    for i, ps in enumerate(msg.poses):
        pose = planar_from_pose_stamped(ps, expected_frame, field=f"poses[{i}]")  # a zero quaternion raises
        out.append(((time_to_ns(ps.header.stamp) - plan_id) / 1e9, pose))
    return plan_id, out


def plan_to_trajectory(plan: Plan, scene: Scene | None = None, frame_id: str = WORLD_FRAME) -> JointTrajectory:
    """The plan's control sequence. Obstacle columns: the scene's movable obstacles (default:
    the obstacles in the plan's first step); a step that lacks one raises ``CodecError``."""
    names = [b.name for b in scene.movable_obstacles] if scene is not None else plan.obstacle_names
    msg = JointTrajectory()
    msg.header.frame_id = frame_id
    msg.header.stamp = ns_to_time(plan.plan_id)
    msg.joint_names = control_columns(names)
    for i, s in enumerate(plan.steps):
        row = [*s.pose, float(s.face), s.contact_offset, *s.rod, s.f_n, s.f_t, s.slide_rate]
        for n in names:
            if n not in s.obstacles:
                raise CodecError(f"steps[{i}].obstacles", f"no predicted pose of movable obstacle {n!r}")
            row.extend(s.obstacles[n])
        msg.points.append(JointTrajectoryPoint(positions=[float(v) for v in row], time_from_start=s_to_duration(s.t)))
    return msg


def trajectory_obstacle_names(msg: JointTrajectory) -> list[str]:
    """Obstacle names of a control sequence; ``CodecError`` when the labels break the contract."""
    labels = list(msg.joint_names)
    k = len(CONTROL_COLUMNS)
    if labels[:k] != list(CONTROL_COLUMNS):
        raise CodecError("joint_names", f"must start with {list(CONTROL_COLUMNS)}, got {labels[:k]}")
    rest = labels[k:]
    if len(rest) % 3:
        raise CodecError("joint_names", f"obstacle columns come in threes, got {len(rest)} extra labels")
    names = []
    for j in range(0, len(rest), 3):
        name = rest[j].rsplit("/", 1)[0]
        expected = [f"{name}/{c}" for c in OBSTACLE_COLUMNS]
        if rest[j:j + 3] != expected:
            raise CodecError(f"joint_names[{k + j}]", f"expected {expected}, got {rest[j:j + 3]}")
        names.append(name)
    return names


def trajectory_to_plan(msg: JointTrajectory, scene: str = "", planner: str = "ca3p", step_time: float | None = None,
                       expected_frame: str = WORLD_FRAME) -> Plan:
    """Decode a control sequence into a :class:`Plan` (``scene``, ``planner`` are not on the wire;
    ``step_time`` defaults to the first step interval)."""
    frame = msg.header.frame_id.lstrip("/") or WORLD_FRAME
    if frame != expected_frame:
        raise CodecError("header.frame_id", f"must be {expected_frame!r}, got {msg.header.frame_id!r}")
    names = trajectory_obstacle_names(msg)
    width = len(CONTROL_COLUMNS) + 3 * len(names)
    steps: list[PlanStep] = []
    for i, p in enumerate(msg.points):
        row = [float(v) for v in p.positions]
        if len(row) != width:
            raise CodecError(f"points[{i}].positions", f"must hold {width} values (one per joint name), got {len(row)}")
        if not all(math.isfinite(v) for v in row):
            bad = next(j for j, v in enumerate(row) if not math.isfinite(v))
            raise CodecError(f"points[{i}].positions[{bad}]", f"{msg.joint_names[bad]} must be finite, got {row[bad]}")
        face = int(round(row[3]))
        if face < 0 or abs(row[3] - face) > 1e-9:
            raise CodecError(f"points[{i}].positions[3]", f"face must be a non-negative integer, got {row[3]}")
        k = len(CONTROL_COLUMNS)
        obstacles = {n: tuple(row[k + 3 * j:k + 3 * j + 3]) for j, n in enumerate(names)}
        steps.append(PlanStep(t=duration_to_s(p.time_from_start), pose=tuple(row[0:3]), face=face,
                              contact_offset=row[4], rod=tuple(row[5:7]), f_n=row[7], f_t=row[8], slide_rate=row[9],
                              obstacles=obstacles, face_switch=bool(steps) and face != steps[-1].face))
    if step_time is None:
        step_time = steps[1].t - steps[0].t if len(steps) > 1 else 0.05
    return Plan(scene=scene, planner=planner, steps=steps, step_time=float(step_time),
                plan_id=time_to_ns(msg.header.stamp))
