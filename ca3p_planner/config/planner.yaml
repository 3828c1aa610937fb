# Overrides of planner_node's parameter defaults, for the bringup (ca3p-bringup) and for
#   ros2 run ca3p_planner planner_node --ros-args --params-file planner.yaml
# Only values that differ from the defaults belong here: `ca3p-planner-node --help` lists every parameter with
# its default, unit and range (ca3p_planner/parameters.py, the one table; tests check that each key below is in it).
# Example:   time_limit: 20.0
ca3p_planner:
  ros__parameters: {}
