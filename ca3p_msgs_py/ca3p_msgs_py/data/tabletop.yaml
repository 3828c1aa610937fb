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
  dictionary: DICT_4X4_50
  # ids 1-49 belong to bodies; a body's marker is centred on its area centroid on the top
  # face, its x axis along body x.
  body_marker_size: 0.03
  reference:
    id: 0
    size: 0.05
    # marker centre and yaw on the table top (z = 0), outside the paper workspace
    pose: [-0.06, 0.50, 0.0]
