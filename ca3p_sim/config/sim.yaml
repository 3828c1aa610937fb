# Overrides of sim_node's parameter defaults, for the bringup (ca3p-bringup) and for
#   ros2 run ca3p_sim sim_node --ros-args --params-file sim.yaml
# Only values that differ from the defaults belong here: `ca3p-sim-node --help` lists every parameter with
# its default, unit and range (ca3p_sim/parameters.py, the one table; tests check that each key below is in it).
# Example:   renderer: tiny
ca3p_sim:
  ros__parameters: {}
