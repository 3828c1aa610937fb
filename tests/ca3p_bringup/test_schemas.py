"""ros2msg schema texts: complete, parseable, in rosbag2's order, and decodable by mcap_ros2."""

import re

import pytest
from ca3p_bringup.schemas import (
    DELIMITER,
    SchemaError,
    dependencies,
    normalize_type,
    schema_text,
    split_schema,
    type_hash,
)
from mcap_ros2._dynamic import generate_dynamic
from rclpy.serialization import serialize_message
from rosidl_adapter.parser import parse_message_string

TYPES = ["sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage", "visualization_msgs/msg/MarkerArray",
         "trajectory_msgs/msg/JointTrajectory", "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock",
         "geometry_msgs/msg/TwistStamped", "nav_msgs/msg/Path", "sensor_msgs/msg/CameraInfo",
         "geometry_msgs/msg/PoseStamped", "sensor_msgs/msg/JointState"]


def _package_of(label: str, root: str) -> tuple[str, str]:
    full = normalize_type(label or root)
    pkg, _, name = full.split("/")
    return pkg, name


@pytest.mark.parametrize("type_name", TYPES)
def test_schema_is_complete_and_parses(type_name):
    text = schema_text(type_name)
    sections = split_schema(text)
    assert text.count("\n" + DELIMITER + "\nMSG: ") == len(sections) - 1  # each dependency once
    for label, body in sections.items():
        pkg, name = _package_of(label, type_name)
        spec = parse_message_string(pkg, name, body)  # the ROS 2 parser accepts every section
        for field in spec.fields:
            if field.type.is_primitive_type():
                continue
            dep = f"{field.type.pkg_name}/{field.type.type}"
            assert dep in sections, f"{type_name}: {label or 'root'} uses {dep}, which has no section"


def test_dependency_order_is_rosbag2s():
    # depth first, each type's dependencies in sorted order: Twist (and its Vector3) before Header
    assert list(split_schema(schema_text("geometry_msgs/TwistStamped"))) == [
        "", "geometry_msgs/Twist", "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time"]
    assert list(split_schema(schema_text("sensor_msgs/msg/Image"))) == ["", "std_msgs/Header",
                                                                       "builtin_interfaces/Time"]
    text = schema_text("sensor_msgs/msg/Image")
    assert text.startswith(open(_msg_path("sensor_msgs", "Image")).read())  # the file, byte for byte
    assert "\n\n" + DELIMITER + "\nMSG: std_msgs/Header\n" in text  # "\n" then the delimiter line


def _msg_path(pkg, name):
    import sys
    return f"{sys.prefix}/share/{pkg}/msg/{name}.msg"


def test_dependencies_parse_like_rosbag2():
    text = "# a comment naming Foo bar\nstring<=8 name\nfloat64[36] covariance\nPose[] poses\n" \
           "std_msgs/Header header\nuint8 CONSTANT=3\n"
    assert dependencies(text, "geometry_msgs") == ["geometry_msgs/Pose", "std_msgs/Header"]


def test_service_parts():
    request = split_schema(schema_text("nav_msgs/srv/GetPlan_Request"))
    assert "geometry_msgs/PoseStamped" in request and re.search(r"^float32 tolerance", request[""], re.M)
    response = split_schema(schema_text("nav_msgs/srv/GetPlan_Response"))
    assert list(response)[:2] == ["", "nav_msgs/Path"]
    event = split_schema(schema_text("nav_msgs/srv/GetPlan_Event"))
    assert {"service_msgs/ServiceEventInfo", "nav_msgs/srv/GetPlan_Request", "nav_msgs/srv/GetPlan_Response"} \
        <= set(event)


def test_bad_names_are_named():
    with pytest.raises(SchemaError, match="not 'pkg/Type'"):
        normalize_type("Image")
    with pytest.raises(SchemaError, match="no_such_pkg/msg/Thing.msg"):
        schema_text("no_such_pkg/msg/Thing")
    assert normalize_type("sensor_msgs/Image") == "sensor_msgs/msg/Image"


def test_type_hash_is_the_installed_one():
    assert type_hash("std_msgs/msg/Header") == \
        "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01"
    assert type_hash("rosgraph_msgs/msg/Clock").startswith("RIHS01_")


def test_mcap_ros2_decodes_with_the_schema():
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from visualization_msgs.msg import Marker, MarkerArray

    traj = JointTrajectory(joint_names=["x", "y", "theta"])
    traj.points = [JointTrajectoryPoint(positions=[0.25, 0.05, 1.5707963]),
                   JointTrajectoryPoint(positions=[1., 2., 3.])]
    traj.points[1].time_from_start.sec = 7
    decoded = generate_dynamic("trajectory_msgs/msg/JointTrajectory",
                               schema_text("trajectory_msgs/msg/JointTrajectory"))["trajectory_msgs/msg/JointTrajectory"]
    out = decoded(serialize_message(traj))
    assert out.joint_names == ["x", "y", "theta"]
    assert list(out.points[0].positions) == [0.25, 0.05, 1.5707963] and out.points[1].time_from_start.sec == 7

    arr = MarkerArray(markers=[Marker(id=4, ns="fixed", type=Marker.TRIANGLE_LIST, text="wall")])
    arr.markers[0].pose.position.y = -0.125
    arr.markers[0].scale.z = 0.05
    dec = generate_dynamic("visualization_msgs/msg/MarkerArray", schema_text("visualization_msgs/msg/MarkerArray"))
    m = dec["visualization_msgs/msg/MarkerArray"](serialize_message(arr)).markers[0]
    assert (m.id, m.ns, m.type, m.text, m.pose.position.y, m.scale.z) == (4, "fixed", 11, "wall", -0.125, 0.05)
