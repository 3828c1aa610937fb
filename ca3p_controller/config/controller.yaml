# Parameters of the controller node, with their defaults
# (ros2 run ca3p_controller controller_node --ros-args --params-file controller.yaml).
# Times are the node's clock (sim time under use_sim_time); SI units, world frame.
ca3p_controller:
  ros__parameters:
    use_sim_time: false                 # true with the sim (its /clock)
    scene_file: ur5_tabletop            # scene geometry: shipped scene name or ca3p-scene/1 path
    control_rate: 25.0                  # Hz: MPC ticks, pusher commands and status
    push_speed: 0.05                    # m/s: rod speed of the re-timed nominal while pushing
    free_speed: 0.1                     # m/s: rod speed in free motion (approach, face switch, retreat)
    max_position_error: 0.02            # m: tracking error to the nominal that asks for a new plan
    max_angle_error: 0.2                # rad: same, for the angle
    max_obstacle_deviation: 0.03        # m: obstacle distance from its planned pose that asks for a new plan
    max_lag: 1.5                        # s: tracking error to the nearest nominal point this far behind the clock (0: clock)
    goal_stop_fraction: 0.7             # fresh target within this fraction of the execution tolerance ends the plan
    max_replans: 12                     # replans per run (after execution failures) before the run fails
    max_plan_failures: 5                # failed /plan answers per run before the run fails
    plan_timeout: 120.0                 # s: a /plan request unanswered this long counts as failed
    stale_time: 3.0                     # s: target measurement age that stops the pusher while it touches the target
    clear_view: true                    # before each /plan request: rod out of the camera's view, wait for a fresh pose
    tabletop: ""                        # tabletop.yaml for the camera position ("" = the shipped one)
    view_distance: 0.1                  # m: rod's parking spot from the target while clearing the view
    view_wait: 3.0                      # s: wait for a fresh target pose after clearing before asking /plan anyway
    scene_topic: scene/state            # scene-state MarkerArray (perception; the sim's: sim/scene/ground_truth)
    rod_topic: sim/rod_tip_pose         # rod tip PoseStamped in world
