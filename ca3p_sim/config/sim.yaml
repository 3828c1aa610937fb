# Parameters of the simulation node (ros2 run ca3p_sim sim_node --ros-args --params-file sim.yaml).
# Times are sim time unless marked wall; rates in Hz.
ca3p_sim:
  ros__parameters:
    scene: ur5_tabletop          # ca3p-scene/1 path or shipped scene name
    tabletop: ""                 # tabletop.yaml path; "" = the shipped rig
    physics_rate: 240.0
    camera_rate: 15.0            # 0 = no camera
    camera_width: 640
    camera_height: 480
    renderer: auto               # egl (Mesa software EGL plugin) | tiny (CPU) | auto
    real_time_factor: 1.0        # 0 = as fast as possible
    lockstep: false              # advance only as far as pusher commands allow
    lockstep_period: 0.04        # sim s allowed per received command
    lockstep_wait: 2.0           # wall s without commands before lockstep advances anyway; 0 = never
    command_timeout: 0.2         # watchdog: stop the arm this long after the last command
    clock_rate: 100.0            # /clock, at most 100 Hz
    state_rate: 50.0             # rod tip pose, joint states, ground truth
    markers_rate: 10.0           # arm and rod markers
    seed: 0
