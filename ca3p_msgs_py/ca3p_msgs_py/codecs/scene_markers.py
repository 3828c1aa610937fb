"""Scene state ⇄ ``visualization_msgs/MarkerArray`` (topics ``scene/state`` and ``sim/scene/ground_truth``).

One ``Marker`` per measured body (a body never measured is left out):

- ``id`` = the body's ArUco marker id (1-49), ``ns`` = ``target`` / ``movable`` / ``fixed``,
  ``text`` = the body's name, ``action`` = ADD, ``header.frame_id`` = ``world``;
- ``header.stamp`` = when that body was last measured (sim time when ``use_sim_time``);
- ``pose`` = the body frame in ``world``: position ``(x, y, height/2)``, yaw quaternion;
- a box is a CUBE with ``scale = (a, b, height)``; a polygon is a TRIANGLE_LIST of the prism
  (top, bottom and sides) in the body frame, ``scale = (1, 1, 1)``;
- ``color.a`` = the measurement's confidence in [0, 1] (1 = just seen; ground truth is 1), so
  RViz and Foxglove draw uncertain bodies faint; ``color.rgb`` tells the kind apart.

Decoding takes the scene file as the template: geometry, friction and goal are not on the wire.
Markers with unknown ids, a wrong frame, a non-ADD action, NaN values or a bad quaternion
(:func:`~.pose.yaw_from_quaternion`), a pose more than :data:`MAX_WORKSPACE_DISTANCE_M` from the
workspace or, given the receiver's clock, a stamp more than :data:`MAX_FUTURE_STAMP_S` ahead of it
are reported in :attr:`SceneMeasurement.problems` (and the body's reason in
:attr:`SceneMeasurement.refused`), never raised. Every node that takes scene state decodes it here.

Example::

    from ca3p_msgs_py.codecs.scene_markers import scene_to_markers, markers_to_scene
    msg = scene_to_markers(scene, stamps_ns={"target": now_ns}, confidences={"target": 0.9})
    ...
    measured = markers_to_scene(msg, template, now_ns=node_clock_ns)   # SceneMeasurement
    scene_now = measured.apply(template)             # template with the measured poses
    measured.bodies["target"].stamp_ns
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..names import NS_FIXED, NS_MOVABLE, NS_TARGET, WORLD_FRAME
from ..scene import Body, Scene
from .pose import planar_from_pose, pose_from_planar
from .time import ns_to_time, time_to_ns

#: Display colour (r, g, b) of each body kind; alpha carries the confidence.
KIND_RGB = {NS_TARGET: (0.85, 0.2, 0.15), NS_MOVABLE: (0.2, 0.45, 0.85), NS_FIXED: (0.45, 0.45, 0.45)}
#: s: a measurement stamped further ahead of the receiver's clock is refused. It is a wrong clock or a bogus
#: stamp, and taken it would stay "fresh" until its time comes (staleness counts from the stamp); nodes on
#: one clock (sim time, or one host's) differ by far less.
MAX_FUTURE_STAMP_S = 0.5
#: m: a body measured further from the workspace rectangle is refused: no body on the table is there (a
#: misread marker, a corrupt message); within it a body pushed over an edge is still a measurement.
MAX_WORKSPACE_DISTANCE_M = 1.0


@dataclass(frozen=True)
class BodyMeasurement:
    """A body's measured planar pose (m, m, rad in ``world``), its stamp (ns) and confidence."""

    pose: tuple[float, float, float]
    stamp_ns: int
    confidence: float


@dataclass
class SceneMeasurement:
    """Decoded scene state: measured bodies by name, and what could not be decoded."""

    bodies: dict[str, BodyMeasurement] = field(default_factory=dict)
    unknown_ids: list[int] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)  # one line per marker that was skipped or suspicious
    refused: dict[str, str] = field(default_factory=dict)  # body name -> why its marker was not taken

    def poses(self) -> dict[str, tuple[float, float, float]]:
        return {name: m.pose for name, m in self.bodies.items()}

    def apply(self, template: Scene) -> Scene:
        """The template scene with every measured body moved to its measured pose."""
        return template.with_poses(self.poses())

    def missing(self, template: Scene) -> list[str]:
        """Names of the template's bodies that were not measured."""
        return [b.name for b in template.bodies if b.name not in self.bodies]


def _prism_triangles(body: Body) -> list[Point]:
    """Triangles (3 points each) of the body's prism in its own frame centred at half height."""
    v = body.shape.vertices
    h = body.height / 2.0
    tris: list[tuple] = []
    for i in range(1, len(v) - 1):  # convex fan, counter-clockwise seen from above
        tris.append(((*v[0], h), (*v[i], h), (*v[i + 1], h)))
        tris.append(((*v[0], -h), (*v[i + 1], -h), (*v[i], -h)))
    for i in range(len(v)):
        a, b = v[i], v[(i + 1) % len(v)]
        tris.append(((*a, -h), (*b, -h), (*b, h)))
        tris.append(((*a, -h), (*b, h), (*a, h)))
    return [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for tri in tris for p in tri]


def body_marker(body: Body, stamp_ns: int, confidence: float = 1.0, frame_id: str = WORLD_FRAME) -> Marker:
    """The scene-state marker of one body at its current pose."""
    if not 0.0 <= float(confidence) <= 1.0:
        raise ValueError(f"confidence of {body.name!r} must be in [0, 1], got {confidence}")
    m = Marker()
    m.header.frame_id = frame_id
    m.header.stamp = ns_to_time(stamp_ns)
    m.ns, m.id, m.text, m.action = body.kind, int(body.marker_id), body.name, Marker.ADD
    m.pose = pose_from_planar(body.pose, body.height / 2.0)
    r, g, b = KIND_RGB[body.kind]
    m.color = ColorRGBA(r=r, g=g, b=b, a=float(confidence))
    if body.shape.kind == "box":
        m.type = Marker.CUBE
        m.scale.x, m.scale.y, m.scale.z = float(body.shape.size[0]), float(body.shape.size[1]), float(body.height)
    else:
        m.type = Marker.TRIANGLE_LIST
        m.scale.x = m.scale.y = m.scale.z = 1.0
        m.points = _prism_triangles(body)
    return m


def scene_to_markers(scene: Scene, stamps_ns: dict[str, int] | int, confidences: dict[str, float] | None = None,
                     frame_id: str = WORLD_FRAME) -> MarkerArray:
    """Encode the scene's current body poses.

    ``stamps_ns``: one stamp for every body (ground truth) or ``{name: last measurement ns}``; a
    body missing from the dict was never measured and is left out. ``confidences``: ``{name: c}``
    in [0, 1] (default 1).
    """
    confidences = confidences or {}
    out = MarkerArray()
    for body in scene.bodies:
        stamp = stamps_ns if isinstance(stamps_ns, numbers.Integral) else stamps_ns.get(body.name)
        if stamp is None:
            continue
        out.markers.append(body_marker(body, stamp, confidences.get(body.name, 1.0), frame_id))
    return out


def workspace_distance(template: Scene, x: float, y: float) -> float:
    """Distance (m) of the point ``(x, y)`` in ``world`` from the template's workspace rectangle (0 inside)."""
    (xl, xh), (yl, yh) = template.workspace_x, template.workspace_y
    return math.hypot(max(xl - x, 0.0, x - xh), max(yl - y, 0.0, y - yh))


def markers_to_scene(msg: MarkerArray, template: Scene, frame_id: str = WORLD_FRAME,
                     now_ns: int | None = None) -> SceneMeasurement:
    """Decode a scene-state ``MarkerArray`` against the ``template`` scene (matched by marker id).

    ``now_ns``: the receiver's clock (ns, sim time under ``use_sim_time``); given, a marker stamped more than
    :data:`MAX_FUTURE_STAMP_S` ahead of it is refused. None (a recording read offline): stamps are not judged.
    """
    out = SceneMeasurement()
    for i, m in enumerate(msg.markers):
        where = f"markers[{i}] (id {m.id}, ns {m.ns!r})"
        if m.action != Marker.ADD:
            continue  # DELETE / DELETEALL carry no measurement
        body = template.body_by_marker(int(m.id))
        if body is None:
            out.unknown_ids.append(int(m.id))
            out.problems.append(f"{where}: marker id {m.id} is not in scene {template.name!r}")
            continue
        where = f"markers[{i}] (id {m.id}, body {body.name!r})"
        pose, why = _measured_pose(m, i, template, frame_id, now_ns)
        if why is not None:
            out.problems.append(f"{where}: {why}")
            out.refused[body.name] = why
            continue
        if m.ns != body.kind:
            out.problems.append(f"{where}: ns {m.ns!r} but body {body.name!r} is {body.kind} in the template")
        if m.text and m.text != body.name:
            out.problems.append(f"{where}: text {m.text!r} but marker id {m.id} is {body.name!r} in the template")
        if body.shape.kind == "box" and m.type == Marker.CUBE and not np.allclose(
                [m.scale.x, m.scale.y], body.shape.size, atol=1e-6):
            out.problems.append(f"{where}: scale {[m.scale.x, m.scale.y]} differs from the template size "
                                f"{list(body.shape.size)} (template geometry used)")
        if body.name in out.bodies:
            out.problems.append(f"{where}: a second marker of body {body.name!r} (the later one is used)")
        out.bodies[body.name] = BodyMeasurement(pose, time_to_ns(m.header.stamp), float(m.color.a))
        out.refused.pop(body.name, None)
    return out


def _measured_pose(m: Marker, i: int, template: Scene, frame_id: str, now_ns: int | None) -> tuple[tuple | None,
                                                                                                  str | None]:
    """``(planar pose, None)`` of marker ``i``, or ``(None, why it is no measurement)``."""
    frame = m.header.frame_id.lstrip("/")
    if frame != frame_id:
        return None, f"header.frame_id must be {frame_id!r}, got {m.header.frame_id!r}"
    try:
        pose = planar_from_pose(m.pose, f"markers[{i}].pose")
    except ValueError as exc:  # CodecError: NaN, or a zero / overflowing quaternion
        return None, str(exc)
    off = workspace_distance(template, pose[0], pose[1])
    if off > MAX_WORKSPACE_DISTANCE_M:
        return None, (f"markers[{i}].pose.position ({pose[0]:.4g}, {pose[1]:.4g}) m is {off:.3g} m from the "
                      f"workspace (at most MAX_WORKSPACE_DISTANCE_M = {MAX_WORKSPACE_DISTANCE_M} m)")
    conf = float(m.color.a)
    if not math.isfinite(conf) or not 0.0 <= conf <= 1.0:
        return None, f"color.a (confidence) must be in [0, 1], got {conf}"
    ahead_ns = time_to_ns(m.header.stamp) - int(now_ns) if now_ns is not None else 0
    if ahead_ns > MAX_FUTURE_STAMP_S * 1e9:
        return None, (f"header.stamp is {ahead_ns * 1e-9:.3f} s ahead of the receiver's clock "
                      f"({int(now_ns) * 1e-9:.3f} s; at most MAX_FUTURE_STAMP_S = {MAX_FUTURE_STAMP_S} s)")
    return pose, None
