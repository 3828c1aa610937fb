# tf2_msgs of ros2/geometry2, branch jazzy: the same interface files, built from PyPI's ROS wheels
# (see ../README.md). Upstream's linter tests and ROS 1 bridge rule are left out.
cmake_minimum_required(VERSION 3.5)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  "srv/FrameGraph.srv"
  "action/LookupTransform.action"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

include(${CMAKE_CURRENT_SOURCE_DIR}/../venv_python.cmake)
ament_package()
