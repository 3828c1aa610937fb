"""Print, as one JSON object, the rod radius (m) one component uses, in a fresh process.

``python _rod_probe.py COMPONENT [PLAN.json]``; the tabletop file comes from ``CA3P_TABLETOP`` as in any
process of the suite. ``planner`` plans a short push on an empty scene (and writes it to ``PLAN.json``);
``validator`` and ``markers`` read that plan; ``sim`` builds a pybullet world; ``controller`` imports its
modules and makes a bench plan. Radii measured on outputs are distances from the plan's rod points to the
target's footprint (the validator's geometry, which shares no code with the planner).
"""

from __future__ import annotations

import dataclasses
import json
import sys

from ca3p_msgs_py.plan import Plan
from ca3p_msgs_py.scene_io import load_scene


def empty_scene():
    """paper_scene0 without obstacles, the goal 6 cm ahead of the target: planned in well under a second."""
    scene = load_scene("paper_scene0")
    x, y, th = scene.target.pose
    return dataclasses.replace(scene, obstacles=(), goal=dataclasses.replace(scene.goal, pose=(x, y + 0.06, th)))


def rod_gaps(plan: Plan, scene) -> list[float]:
    """Distance (m) from each step's rod axis to the target's footprint at that step."""
    from ca3p_planner.validation import geometry as vg

    return [float(vg.disc_polygon_distance(st.rod, 0.0, scene.target.polygon(st.pose))) for st in plan.steps]


def planner(plan_path: str) -> dict:
    from ca3p_planner.planner import plan
    from ca3p_planner.problem import PlannerOptions

    from ca3p_planner import interaction, pathcheck, service

    scene = empty_scene()
    result = plan(scene, "ca3p", PlannerOptions(time_limit=60.0, seed=0))
    assert result.ok, result.code
    open(plan_path, "w").write(result.plan.to_json())
    gaps = rod_gaps(result.plan, scene)
    return {"modules": [pathcheck.ROD_RADIUS, interaction.ROD_RADIUS, service.ROD_RADIUS],
            "plan_rod_gap_min": min(gaps), "plan_rod_gap_max": max(gaps)}


def validator(plan_path: str) -> dict:
    from ca3p_planner.validation import geometry as vg
    from ca3p_planner.validator import validate_plan

    report = validate_plan(Plan.from_json(open(plan_path).read()), empty_scene())
    return {"modules": [vg.ROD_RADIUS], "violations": sorted(report.kinds)}


def markers(plan_path: str) -> dict:
    from ca3p_msgs_py.codecs.plan_markers import plan_markers

    out = plan_markers(Plan.from_json(open(plan_path).read()), empty_scene())
    contacts = next(m for m in out.markers if m.ns == "plan/contacts")
    return {"modules": [], "drawn_radius": 0.5 * contacts.scale.x}


def sim(_: str) -> dict:
    """The rod's collision surface as pybullet sees it: 16 horizontal rays at its axis, 5 mm above the tip
    (within the full-diameter band), each hit's distance from the axis (m; includes Bullet's collision margin)."""
    import numpy as np
    from ca3p_sim.world import SimWorld

    with SimWorld(load_scene("paper_scene0"), renderer="tiny") as world:
        axis = np.array(world.pb.getLinkState(world.robot_id, world.tip_link)[4]) + [0.0, 0.0, 0.005]
        radii = []
        for a in np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False):
            hit = world.pb.rayTest((axis + 0.1 * np.array([np.cos(a), np.sin(a), 0.0])).tolist(), axis.tolist())[0]
            assert hit[0] == world.robot_id and hit[1] == world.rod_link, hit
            radii.append(float(np.hypot(*(np.array(hit[3][:2]) - axis[:2]))))
        return {"modules": [], "collision_radius_min": min(radii), "collision_radius_max": max(radii),
                "tabletop_rod_radius": world.tabletop.rod_radius}


def controller(_: str) -> dict:
    from ca3p_controller.bench import box_body, straight_plan

    from ca3p_controller import estimator, executor, plant, rod_motion

    body, _height = box_body("paper_scene0")
    scene = load_scene("paper_scene0")
    bench_plan = straight_plan(body, 0.05, face=3, pose=scene.target.pose)
    gaps = rod_gaps(bench_plan, scene)
    return {"modules": [executor.ROD_RADIUS, plant.ROD_RADIUS, estimator.ROD_RADIUS, rod_motion.ROD_RADIUS],
            "plan_rod_gap_min": min(gaps), "plan_rod_gap_max": max(gaps)}


if __name__ == "__main__":
    component, path = sys.argv[1], (sys.argv[2] if len(sys.argv) > 2 else "")
    print(json.dumps(globals()[component](path)))
