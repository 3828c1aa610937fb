"""Plan visualisation: a ``visualization_msgs/MarkerArray`` for RViz/Foxglove (topic ``plan/markers``, latched).

All markers are in ``world``, stamped with the plan id, drawn at half the object height:

=====================  ====  ============  ==========================================================
ns                     id    type          what
=====================  ====  ============  ==========================================================
(any)                  0     DELETEALL     first marker: clears the previous plan's markers
``plan/path``          0     LINE_STRIP    the target's centre (body frame origin) along the plan
``plan/footprints``    0     LINE_LIST     target footprint outlines every ``footprint_every`` steps
``plan/contacts``      0     SPHERE_LIST   rod axis positions of every step (diameter ``rod_diameter``)
``plan/face_switches`` 0     SPHERE_LIST   rod positions where the pusher switches face
``plan/obstacles``     j     LINE_STRIP    predicted path of movable obstacle j (scene order)
``plan/obstacle_end``  j     LINE_STRIP    its predicted final footprint (closed outline)
``plan/goal``          0     LINE_STRIP    the goal footprint (closed outline)
=====================  ====  ============  ==========================================================

Example::

    from ca3p_msgs_py.codecs.plan_markers import plan_markers
    markers_pub.publish(plan_markers(plan, scene))
"""

from __future__ import annotations

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..names import WORLD_FRAME
from ..plan import Plan
from ..scene import Scene
from ..tabletop import active_rod_radius
from .time import ns_to_time

#: Rod diameter (m) the contacts are drawn with: the active ``tabletop.yaml``'s, the model's rod.
ROD_DIAMETER = 2.0 * active_rod_radius()


def _marker(ns: str, mid: int, mtype: int, rgba, plan: Plan, frame_id: str, width: float) -> Marker:
    m = Marker(ns=ns, id=int(mid), type=mtype, action=Marker.ADD)
    m.header.frame_id = frame_id
    m.header.stamp = ns_to_time(plan.plan_id)
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = float(width)
    m.color = ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))
    return m


def _points(xy, z: float) -> list[Point]:
    return [Point(x=float(p[0]), y=float(p[1]), z=float(z)) for p in xy]


def _outline(poly, z: float) -> list[Point]:
    pts = _points(poly, z)
    return pts + pts[:1]


def plan_markers(plan: Plan, scene: Scene, footprint_every: int = 5, rod_diameter: float = ROD_DIAMETER,
                 frame_id: str = WORLD_FRAME) -> MarkerArray:
    """The visualisation of ``plan`` in ``scene`` (see the module docstring for the markers)."""
    z = scene.object_height / 2.0
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = frame_id
    clear.header.stamp = ns_to_time(plan.plan_id)
    out = [clear]
    steps = plan.steps
    goal = _marker("plan/goal", 0, Marker.LINE_STRIP, (0.1, 0.7, 0.2, 1.0), plan, frame_id, 0.002)
    goal.points = _outline(scene.target.polygon(scene.goal.pose), z)
    out.append(goal)
    if steps:
        path = _marker("plan/path", 0, Marker.LINE_STRIP, (0.85, 0.2, 0.15, 1.0), plan, frame_id, 0.003)
        path.points = _points([s.pose[:2] for s in steps], z)
        feet = _marker("plan/footprints", 0, Marker.LINE_LIST, (0.85, 0.2, 0.15, 0.5), plan, frame_id, 0.001)
        chosen = sorted(set(range(0, len(steps), max(1, int(footprint_every)))) | {len(steps) - 1})
        for k in chosen:
            ring = _points(scene.target.polygon(steps[k].pose), z)
            for a, b in zip(ring, ring[1:] + ring[:1]):
                feet.points += [a, b]
        rods = _marker("plan/contacts", 0, Marker.SPHERE_LIST, (0.9, 0.75, 0.1, 1.0), plan, frame_id, rod_diameter)
        rods.points = _points([s.rod for s in steps], z)
        switches = _marker("plan/face_switches", 0, Marker.SPHERE_LIST, (0.6, 0.1, 0.8, 1.0), plan, frame_id,
                           1.6 * rod_diameter)
        switches.points = _points([s.rod for s in steps if s.face_switch], z)
        out += [path, feet, rods]
        if switches.points:
            out.append(switches)
        for j, body in enumerate(scene.movable_obstacles):
            track = [s.obstacles[body.name] for s in steps if body.name in s.obstacles]
            if not track:
                continue
            line = _marker("plan/obstacles", j, Marker.LINE_STRIP, (0.2, 0.45, 0.85, 1.0), plan, frame_id, 0.002)
            line.points = _points([p[:2] for p in track], z)
            end = _marker("plan/obstacle_end", j, Marker.LINE_STRIP, (0.2, 0.45, 0.85, 0.6), plan, frame_id, 0.0015)
            end.points = _outline(body.polygon(track[-1]), z)
            out += [line, end]
    return MarkerArray(markers=out)
