<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nav2_msgs</name>
  <version>1.3.13</version>
  <description>nav2_msgs of ros-navigation/navigation2 (branch jazzy, 1.3.13) reduced to action/ComputePathToPose,
    its file unchanged; built into the CA3P suite's virtual environment where no system ROS provides it.</description>
  <maintainer email="ca3p@example.com">CA3P suite developers</maintainer>
  <license>Apache-2.0</license>
  <url type="repository">https://github.com/ros-navigation/navigation2</url>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>action_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
