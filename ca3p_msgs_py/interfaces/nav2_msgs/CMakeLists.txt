# nav2_msgs of ros-navigation/navigation2, branch jazzy, reduced to the one interface the suite
# serves (ComputePathToPose); the file is upstream's, byte for byte (see ../README.md).
cmake_minimum_required(VERSION 3.5)
project(nav2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "action/ComputePathToPose.action"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs nav_msgs action_msgs
)

include(${CMAKE_CURRENT_SOURCE_DIR}/../venv_python.cmake)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
