"""The table's extent (``tabletop.yaml`` ``world.table``) and the scene option ``workspace.keep_obstacles_inside``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml
from ca3p_msgs_py.errors import SceneError
from ca3p_msgs_py.scene_io import load_scene, save_scene, scene_from_dict, scene_to_dict, shipped_scene_names
from ca3p_msgs_py.tabletop import default_tabletop_path, load_tabletop

UR5_FOOT_RADIUS = 0.075  #: m, the UR5 base's foot (the sim's base cylinder)


def _inside(points, tabletop) -> bool:
    pts = np.atleast_2d(points)
    return bool(np.all((pts[:, 0] >= tabletop.table_x[0]) & (pts[:, 0] <= tabletop.table_x[1])
                       & (pts[:, 1] >= tabletop.table_y[0]) & (pts[:, 1] <= tabletop.table_y[1])))


def test_the_shipped_table_holds_every_workspace_the_robot_base_and_the_reference_marker():
    tt = load_tabletop(default_tabletop_path())
    assert tt.table_x == (-0.25, 0.80) and tt.table_y == (-0.35, 0.80)
    for name in shipped_scene_names():
        scene = load_scene(name)
        corners = [(x, y) for x in scene.workspace_x for y in scene.workspace_y]
        assert _inside(corners, tt), name
        bx, by, _ = tt.base_pose_for(scene)
        foot = [(bx + UR5_FOOT_RADIUS * np.cos(a), by + UR5_FOOT_RADIUS * np.sin(a)) for a in np.linspace(0, 6.3, 64)]
        assert _inside(foot, tt), name
    for r in tt.references:
        (rx, ry, _), half = r.pose, r.size  # the marker with its white border, generously
        assert _inside([(rx - half, ry - half), (rx + half, ry + half)], tt), r


def _write(tmp_path, table):
    d = yaml.safe_load(default_tabletop_path().read_text())
    if table is None:
        del d["world"]
    else:
        d["world"]["table"] = table
    path = tmp_path / "tabletop.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


@pytest.mark.parametrize(("table", "field"), [
    (None, "world.table"),
    ({"x": [0.0, 1.0]}, "world.table"),
    ({"x": [1.0, 0.0], "y": [0.0, 1.0]}, "world.table.x"),
    ({"x": [0.0, 1.0], "y": [0.0, float("nan")]}, "world.table.y"),
    ({"x": [0.0, 1.0], "y": [0.0]}, "world.table.y"),
    ({"x": [0.0, 1.0], "y": [True, 2.0]}, "world.table.y"),
])
def test_a_bad_table_is_refused_naming_the_field(tmp_path, table, field):
    with pytest.raises(ValueError, match=rf"tabletop.yaml: {field}: must be"):
        load_tabletop(_write(tmp_path, table))


def test_obstacle_bounds_are_the_table_unless_the_scene_keeps_obstacles_inside():
    tt = load_tabletop(default_tabletop_path())
    scene = load_scene("paper_scene3")
    assert scene.keep_obstacles_inside is False
    assert tt.obstacle_bounds(scene) == (-0.25, 0.80, -0.35, 0.80)
    keep = dataclasses.replace(scene, keep_obstacles_inside=True)
    assert tt.obstacle_bounds(keep) == (0.0, 0.5, 0.0, 0.5)


def test_keep_obstacles_inside_reads_writes_and_is_checked(tmp_path):
    d = scene_to_dict(load_scene("paper_scene3"))
    assert "keep_obstacles_inside" not in d["workspace"]  # the default is not written: shipped files stay as they are
    d["workspace"]["keep_obstacles_inside"] = True
    scene = scene_from_dict(d, name="keep")
    assert scene.keep_obstacles_inside is True
    assert load_scene(save_scene(scene, tmp_path / "keep.json")).keep_obstacles_inside is True
    for bad in ("yes", 1, None):
        d["workspace"]["keep_obstacles_inside"] = bad
        with pytest.raises(SceneError) as err:
            scene_from_dict(d, source="test.json")
        assert err.value.field == "workspace.keep_obstacles_inside" and "must be true or false" in str(err.value)
