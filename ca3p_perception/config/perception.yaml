# Parameters of the perception node (ros2 run ca3p_perception perception_node --ros-args
# --params-file config/perception.yaml). Defaults shown; every one is declared with a description.
ca3p_perception:
  ros__parameters:
    scene: ur5_tabletop            # scene file or shipped scene name: marker id -> body, heights, shapes
    tabletop_file: ""              # "" = the shipped tabletop.yaml (dictionary, marker sizes, camera pose)
    image_topic: camera/image_raw
    camera_info_topic: camera/camera_info
    scene_topic: scene/state
    debug_image_topic: perception/debug_image
    publish_debug_image: true      # drawn only while someone subscribes
    qos_depth: 1                   # KEEP_LAST depth of the image and CameraInfo subscriptions
    qos_reliable: false            # false: best effort (sensor-data QoS)
    body_marker_size: -1.0         # m; <= 0: tabletop.yaml aruco.body_marker_size
    reference_id: -1               # < 0: tabletop.yaml aruco.reference.id
    reference_size: -1.0           # m; <= 0: tabletop.yaml aruco.reference.size
    marker_thickness: 0.0005       # m: markers float this far above the top face (ca3p_sim MARKER_LIFT)
    # 'tabletop': camera pose from tabletop.yaml (accurate: 0.1 mm in the sim);
    # 'reference': camera pose from the reference marker id 0 on the table (no extrinsic calibration),
    #   refined with the body markers and averaged over 30 frames (mm-level; see the README of the package)
    world_frame_source: tabletop
    max_reprojection_px: 1.5       # reject a body marker whose fitted square reprojects worse (px RMS)
    side_tolerance: 0.12           # reject a body marker whose measured side is off by more than 12 %
    filter_enabled: true           # alpha-beta (constant-velocity) filter on the body poses
    filter_alpha: 0.85
    filter_beta: 0.5
    max_speed: 0.3                 # m/s: faster jumps are outliers (pushes run at a few cm/s)
