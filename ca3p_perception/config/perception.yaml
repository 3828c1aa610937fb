# Overrides of perception_node's parameter defaults, for the bringup (ca3p-bringup) and for
#   ros2 run ca3p_perception perception_node --ros-args --params-file perception.yaml
# Only values that differ from the defaults belong here: `ca3p-perception-node --help` lists every parameter with
# its default, unit and range (ca3p_perception/parameters.py, the one table; tests check that each key below is in it).
# Example:   filter_enabled: false
ca3p_perception:
  ros__parameters: {}
