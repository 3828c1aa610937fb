# Overrides of controller_node's parameter defaults, for the bringup (ca3p-bringup) and for
#   ros2 run ca3p_controller controller_node --ros-args --params-file controller.yaml
# Only values that differ from the defaults belong here: `ca3p-controller-node --help` lists every parameter with
# its default, unit and range (ca3p_controller/parameters.py, the one table; tests check that each key below is in it).
# Example:   push_speed: 0.04
ca3p_controller:
  ros__parameters: {}
