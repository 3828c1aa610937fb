"""Scene files: every shipped scene loads and survives save → load; each check names the field."""

from __future__ import annotations

import copy
import json
import math

import pytest
from ca3p_msgs_py.errors import SceneError
from ca3p_msgs_py.scene_io import load_scene, save_scene, scene_from_dict, scene_to_dict, shipped_scene_names

SHIPPED = ["paper_scene0", "paper_scene1", "paper_scene2", "paper_scene3", "paper_scene4", "ur5_tabletop"]


def test_all_shipped_scenes_are_listed():
    assert shipped_scene_names() == SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scene_loads_and_writer_round_trips(name, tmp_path):
    scene = load_scene(name)
    assert scene.name == name and scene.target.kind == "target" and len(scene.obstacles) >= 3
    path = save_scene(scene, tmp_path / f"{name}.json")
    again = load_scene(path)
    assert again == scene
    assert json.loads(path.read_text())["format"] == "ca3p-scene/1"


@pytest.fixture
def base():
    """paper_scene1 as a dict: a fixed hexagon (polygon) and four movable boxes."""
    return scene_to_dict(load_scene("paper_scene1"))


def error_of(d) -> SceneError:
    with pytest.raises(SceneError) as err:
        scene_from_dict(d, source="test.json")
    assert str(err.value).startswith(f"test.json: {err.value.field}: ")
    return err.value


def test_missing_field(base):
    del base["obstacles"][2]["pose"]
    e = error_of(base)
    assert e.field == "obstacles[2].pose" and "missing" in e.reason


def test_unknown_field(base):
    base["target"]["colour"] = "red"
    e = error_of(base)
    assert e.field == "target.colour" and "unknown field" in e.reason


def test_unknown_field_with_a_hint(base):
    base["friction"]["pusher_slder"] = 0.3
    e = error_of(base)
    assert e.field == "friction.pusher_slder" and "pusher_slider" in e.reason


def test_nan(base):
    base["obstacles"][0]["pose"][1] = math.nan
    e = error_of(base)
    assert e.field == "obstacles[0].pose[1]" and "finite" in e.reason


def test_nan_in_file_text(tmp_path, base):
    text = json.dumps(base).replace('"object_height": 0.05', '"object_height": NaN')
    assert "NaN" in text
    (tmp_path / "bad.json").write_text(text)
    with pytest.raises(SceneError) as err:
        load_scene(tmp_path / "bad.json")
    assert err.value.field == "object_height"


def test_unknown_shape_type(base):
    base["obstacles"][1]["shape"] = {"type": "circle", "radius": 0.03}
    e = error_of(base)
    assert e.field == "obstacles[1].shape.type" and "circle" in e.reason


def test_polygon_with_fewer_than_three_vertices(base):
    base["obstacles"][1]["shape"]["vertices"] = [[0.0, 0.0], [0.05, 0.0]]
    e = error_of(base)
    assert e.field == "obstacles[1].shape.vertices" and "3 vertices" in e.reason


def test_non_convex_polygon(base):
    # a counter-clockwise arrow head: the vertex at (0.0, 0.0) is a reflex corner
    base["obstacles"][1]["shape"]["vertices"] = [[-0.03, -0.03], [0.04, 0.0], [-0.03, 0.03], [0.0, 0.0]]
    e = error_of(base)
    assert e.field == "obstacles[1].shape.vertices" and "convex" in e.reason


def test_clockwise_polygon(base):
    hexagon = base["obstacles"][1]["shape"]["vertices"]
    assert base["obstacles"][1]["shape"]["type"] == "polygon"
    base["obstacles"][1]["shape"]["vertices"] = hexagon[::-1]
    e = error_of(base)
    assert e.field == "obstacles[1].shape.vertices" and "counter-clockwise" in e.reason


def test_duplicate_marker_ids(base):
    base["obstacles"][3]["marker_id"] = base["obstacles"][0]["marker_id"]
    e = error_of(base)
    assert e.field == "obstacles[3].marker_id" and "duplicate" in e.reason and base["obstacles"][0]["name"] in e.reason


@pytest.mark.parametrize("bad", [0, 50, -3, 2.5, "7", True])
def test_marker_id_outside_1_to_49(base, bad):
    base["target"]["marker_id"] = bad
    e = error_of(base)
    assert e.field == "target.marker_id" and "1-49" in e.reason


def test_target_start_outside_the_workspace(base):
    base["target"]["pose"] = [0.25, 0.02, math.pi / 2]  # the 0.12 m long side pokes out below y = 0
    e = error_of(base)
    assert e.field == "target.pose" and "outside the workspace" in e.reason


def test_target_start_overlapping_an_obstacle(base):
    movable = copy.deepcopy(base["obstacles"][0])
    base["target"]["pose"] = [movable["pose"][0], movable["pose"][1], 0.0]
    e = error_of(base)
    assert e.field == "target.pose" and movable["name"] in e.reason


def test_goal_outside_the_workspace(base):
    base["goal"]["pose"] = [0.49, 0.45, 0.0]
    e = error_of(base)
    assert e.field == "goal.pose" and "outside the workspace" in e.reason


def test_goal_overlapping_a_fixed_obstacle(base):
    hexagon = base["obstacles"][1]
    assert hexagon["movable"] is False
    base["goal"]["pose"] = list(hexagon["pose"])
    e = error_of(base)
    assert e.field == "goal.pose" and "fixed obstacle 'hexagon'" in e.reason


def test_goal_may_overlap_a_movable_obstacle(base):
    box = base["obstacles"][0]
    assert box["movable"] is True
    base["goal"]["pose"] = list(box["pose"])
    assert scene_from_dict(base).goal.pose == tuple(box["pose"])


def test_extension_fields_are_kept(base, tmp_path):
    base["x-note"] = {"by": "test"}
    scene = scene_from_dict(base, name="ext")
    assert load_scene(save_scene(scene, tmp_path / "ext.json")).extras == {"x-note": {"by": "test"}}
