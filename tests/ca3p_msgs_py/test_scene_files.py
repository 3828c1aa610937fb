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


def _text_edit(old: str, new: str | bytes):
    """A bad file made by replacing ``old`` in the JSON text of paper_scene1 (checked to be there)."""
    def edit(d: dict) -> bytes:
        text = json.dumps(d).encode()
        assert old.encode() in text
        return text.replace(old.encode(), new if isinstance(new, bytes) else new.encode(), 1)
    return edit


def _dict_edit(change):
    """A bad file made by ``change(d)`` on the dict of paper_scene1."""
    def edit(d: dict) -> bytes:
        change(d)
        return json.dumps(d).encode()
    return edit


def _set(path: str, value):
    """``change(d)`` that sets ``d[k1][k2]...`` (keys and list indices split on '/')."""
    *head, last = [int(k) if k.isdigit() else k for k in path.split("/")]

    def change(d):
        for k in head:
            d = d[k]
        d[last] = value
    return change


def _move_box_4_onto_the_hexagon_as_fixed(d):
    d["obstacles"][4].update(movable=False, pose=[0.30, 0.30, 0.0])


#: (id, how the file is made from paper_scene1, the field the error must name, words in the message)
BAD_FILES = [
    ("invalid_utf8", _text_edit('"hexagon"', b'"hex\xffagon"'), "<encoding>", "UTF-8"),
    ("int_1e400", _text_edit('"object_height": 0.05', '"object_height": 1' + "0" * 400), "object_height", "at most"),
    ("int_5000_digits", _text_edit('"mass": 1.0', '"mass": ' + "7" * 5000), "target.mass", "at most"),
    ("nested_1200", _text_edit('"format"', '"x-deep": ' + "[" * 1200 + "]" * 1200 + ', "format"'), "<json>",
     "nested"),
    ("box_size_1e308", _dict_edit(_set("obstacles/0/shape/size", [1e308, 0.05])), "obstacles[0].shape.size[0]",
     "at most"),
    ("vertex_1e308", _dict_edit(_set("obstacles/1/shape/vertices/0", [1e308, 0.0])),
     "obstacles[1].shape.vertices[0][0]", "at most"),
    ("workspace_1e308", _dict_edit(_set("workspace/x", [0.0, 1e308])), "workspace.x[1]", "at most"),
    ("mass_1e308", _dict_edit(_set("target/mass", 1e308)), "target.mass", "1000"),
    ("obstacle_mass_1e308", _dict_edit(_set("obstacles/2/mass", 1e308)), "obstacles[2].mass", "1000"),
    ("mass_0", _dict_edit(_set("obstacles/2/mass", 0.0)), "obstacles[2].mass", "positive"),
    ("mass_1001", _dict_edit(_set("obstacles/2/mass", 1001)), "obstacles[2].mass", "1000"),
    ("height_1e308", _dict_edit(_set("obstacles/0/height", 1e308)), "obstacles[0].height", "at most"),
    ("friction_1e308", _dict_edit(_set("friction/slider_obstacle", 1e308)), "friction.slider_obstacle", "at most"),
    ("size_beyond_diagonal", _dict_edit(_set("obstacles/0/shape/size", [0.75, 0.02])),
     "obstacles[0].shape.size[0]", "diagonal"),
    ("polygon_beyond_diagonal", _dict_edit(_set("obstacles/1/shape/vertices", [[-0.4, -0.4], [0.4, -0.4], [0.0, 0.4]])),
     "obstacles[1].shape.vertices", "diagonal"),
    ("movable_inside_fixed", _dict_edit(_set("obstacles/0/pose", [0.25, 0.30, 0.0])), "obstacles[0].pose",
     "fixed obstacle 'hexagon'"),
    ("fixed_blocks_overlap", _dict_edit(_move_box_4_onto_the_hexagon_as_fixed), "obstacles[4].pose",
     "fixed obstacle 'hexagon'"),
]


@pytest.mark.parametrize("make, field, words", [b[1:] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES])
def test_a_bad_file_is_a_scene_error_that_names_the_field(tmp_path, base, make, field, words):
    """Every broken file is a ``SceneError`` "FILE: field: message", never another exception."""
    path = tmp_path / "bad.json"
    path.write_bytes(make(base))
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert err.value.field == field, str(err.value)
    assert str(err.value).startswith(f"{path}: {field}: ") and words in err.value.reason, str(err.value)


def test_limits_are_inclusive(base):
    """The largest values allowed still load: a mass of 1000 kg, a box side as long as the workspace diagonal."""
    base["obstacles"][2]["mass"] = 1000
    base["obstacles"][0]["shape"]["size"] = [0.06, 0.5 * math.sqrt(2.0)]
    base["obstacles"][0]["pose"] = [0.06, 0.25, 0.0]  # keep the long box off the target and the hexagon
    scene = scene_from_dict(base)
    assert scene.obstacles[2].mass == 1000.0 and scene.obstacles[0].shape.size[1] == pytest.approx(0.7071, abs=1e-4)
