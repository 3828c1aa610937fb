# Defaults of ca3p-bringup (ros2 run ca3p_bringup bringup ...); every command-line option overrides them.
# Times: sim time unless marked wall; rates in Hz. Node parameter files are each package's config/<file>
# (the source tree's <package>/config/, or share/<package>/config/ of an installed package).
scene: ur5_tabletop          # shipped scene name or ca3p-scene/1 file
seed: 0                      # given to every node's seed parameter (sim, planner)
time_limit: 240.0            # sim s from sending the goal until the run counts as failed
real_time_factor: 1.0        # the sim's real_time_factor (0 = as fast as it can)
camera_rate: 15.0            # the sim's camera_rate (0 = no camera: perception then sees nothing)
record: true                 # record every topic to <out>/run.mcap (ca3p-record, its own process)
record_file: run.mcap
nodes: [sim, perception, planner, controller]   # started by default, in this order
ready_timeout: 90.0          # wall s for all started nodes to come up (planner warm-up included)
goal_wait: 10.0              # wall s to wait for the controller's (and recorder's) goal subscription to match
settle: 0.5                  # sim s the target must stay within goal.execution_tolerance (no controller started; else its success counts)
finish_wait: 5.0             # sim s, after the goal is reached, for the controller to retreat and report
stop_timeout: 10.0           # wall s each process gets after SIGINT before SIGTERM / SIGKILL
progress_period: 5.0         # wall s between progress lines when stdout is not a terminal (a terminal: 0.2 s, \r)
pose_rate: 20.0              # ground-truth poses kept per sim s (executed path, goal check)
gif:                         # camera.gif, from the recording after the run (camera.mp4 has every frame)
  period: 0.5                # sim s between frames kept (doubles when max_frames is reached)
  max_frames: 60
  width: 320                 # px, frames are downscaled by an integer stride to at most this (half the camera's)
  frame_duration: 0.15       # wall s per frame in the GIF

# How each node is started and when it counts as ready (ROS-idiomatic: its node name is in the graph and
# its key interfaces exist). executable: console script; module: run with `python -m` when the script is
# not installed. Every node gets the scene as scene_file; seed_param: the seed parameter's name; sim_time: gets
# use_sim_time:=true when the sim is started; sim_params: parameters it gets only when the sim is started
# (before --param overrides). Besides the graph checks, the sim is ready once a /clock
# message has arrived and perception once a scene/state message holding the target has (data flows).
node_specs:
  sim:
    package: ca3p_sim
    executable: ca3p-sim-node
    module: ca3p_sim.node
    node_name: ca3p_sim
    params_file: sim.yaml
    seed_param: seed
    sim_time: false
    ready: {publishes: [/clock, camera/image_raw, sim/scene/ground_truth]}
  perception:
    package: ca3p_perception
    executable: ca3p-perception-node
    module: ca3p_perception.node
    node_name: ca3p_perception
    params_file: perception.yaml
    seed_param: ""
    sim_time: true
    sim_params: {world_frame_source: tabletop}   # the sim renders with tabletop.yaml's camera: no calibration to wait for
    ready: {publishes: [scene/state]}
  planner:
    package: ca3p_planner
    executable: ca3p-planner-node
    module: ca3p_planner.node
    node_name: ca3p_planner
    params_file: planner.yaml
    seed_param: seed
    sim_time: true
    ready: {services: [plan]}
  controller:
    package: ca3p_controller
    executable: ca3p-controller-node
    module: ca3p_controller.node
    node_name: ca3p_controller
    params_file: controller.yaml
    seed_param: ""
    sim_time: true
    ready: {subscribes: [goal_pose]}
  recorder:
    package: ca3p_bringup
    executable: ca3p-record
    module: ca3p_bringup.record_node
    node_name: ca3p_recorder
    params_file: ""
    seed_param: ""
    sim_time: true             # log time = sim time when the sim runs (replay paces by it)
    ready: {}
