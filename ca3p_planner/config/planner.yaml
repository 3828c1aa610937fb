# Parameters of planner_node (ros2 run ca3p_planner planner_node --ros-args --params-file planner.yaml).
ca3p_planner:
  ros__parameters:
    scene_file: ur5_tabletop        # shipped scene name or a ca3p-scene/1 path
    planner: ca3p                   # ca3p | ca3p-s | rrtc
    time_limit: 50.0                # s, wall clock
    max_nodes: 1500
    switch_penalty: 0.01            # m: CA3P's face-switch penalty in the nearest query (the paper: 0; see README)
    seed: -1                        # -1: a fresh seed per request; else request k uses seed + k - 1
    position_tolerance: 0.0         # m; 0 = the scene's goal.tolerance.position
    angle_tolerance: 0.0            # rad; 0 = the scene's goal.tolerance.angle
    use_file_poses: true            # plan with the file's poses until the first scene message
    target_stale_s: 1.0             # s
    obstacle_stale_s: 60.0          # s
    start_workspace_tolerance: 0.05 # m: a start footprint this far out is planned in a workspace grown to hold it and the rod
    scene_topic: scene/state
