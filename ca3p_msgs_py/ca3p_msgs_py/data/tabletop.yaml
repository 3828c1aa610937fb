# The UR5 tabletop rig shared by sim, perception and bringup (load it with
# ca3p_msgs_py.tabletop.load_tabletop()). SI units; poses in `world` (the table frame:
# z = 0 on the table top, z up). A scene file's robot.base_pose overrides robot.base_pose.
world:
  # the table top's extent [min, max] (m): no plan pushes a movable obstacle's footprint past it, and
  # the sim's table ends there. It holds the largest shipped workspace (ur5_tabletop, [0, 0.55]^2)
  # with 0.25 m to spare on three sides for reference markers, and the UR5 base's Φ150 mm foot
  # (down to y = -0.255) with 0.095 m behind it.
  table: {x: [-0.25, 0.80], y: [-0.35, 0.80]}
robot:
  # planar pose [x, y, yaw] of the UR5 base frame in world; the base stands on the table
  base_pose: [0.275, -0.18, 1.5707963267948966]
  rod: {diameter: 0.015, length: 0.25}  # Φ15 × 250 mm rod held vertically at the tool flange
camera:
  # camera optical frame (REP 103: z forward, x right, y down) in world: position and the
  # point it looks at; the image's "up" is towards world -y' (the side of the robot).
  position: [0.25, 0.80, 0.72]
  look_at: [0.25, 0.22, 0.0]
  width: 640
  height: 480
  fx: 615.0
  fy: 615.0
  cx: 320.0
  cy: 240.0
  frame_id: camera_optical_frame
aruco:
  # DICT_4X4_100: its first 50 markers are DICT_4X4_50's (the body markers), 50-99 are free for references
  dictionary: DICT_4X4_100
  # ids 1-49 belong to bodies; a body's marker is centred on its area centroid on the top
  # face, its x axis along body x.
  body_marker_size: 0.03
  # Markers fixed flat on the table top (z = 0) that define `world` for a camera with no extrinsic
  # calibration (perception's world_frame_source 'reference', ca3p-calibrate): centre [x, y] and yaw of
  # each, side of its black square (m); ids outside 1-49. Spread around the workspace (outside x, y in
  # 0..0.55 m, the largest shipped scene's) and all inside the camera's image, with a white quiet zone
  # of one cell around each.
  references:
    - {id: 0, size: 0.07, pose: [-0.08, 0.42, 0.0]}
    - {id: 50, size: 0.08, pose: [-0.08, -0.06, 0.0]}
    - {id: 51, size: 0.08, pose: [0.63, -0.06, 0.0]}
    - {id: 52, size: 0.06, pose: [0.60, 0.28, 0.0]}
