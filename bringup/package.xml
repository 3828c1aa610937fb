<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ca3p_bringup</name>
  <version>0.1.0</version>
  <description>Starts the CA3P node set, records runs to MCAP and replays them.</description>
  <maintainer email="ca3p@example.com">CA3P suite developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ca3p_msgs_py</exec_depend>
  <exec_depend>ca3p_planner</exec_depend>
  <exec_depend>ca3p_controller</exec_depend>
  <exec_depend>ca3p_perception</exec_depend>
  <exec_depend>ca3p_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- mcap (PyPI "mcap"): no rosdep key; installed with pip -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <exec_depend>ament_index_python</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>mcap-ros2-support</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
