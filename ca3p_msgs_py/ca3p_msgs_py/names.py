"""Names of topics, services, frames and column labels: the suite's ROS contract.

Every name is relative (no leading ``/``) so a namespace or remapping moves the whole suite;
in the default namespace they resolve to ``/plan``, ``/goal_pose`` and so on.
See ``docs/contract.md`` for types, QoS and units.
"""

# frames (REP 103/105); every TF frame's parent is WORLD_FRAME, and a body's frame is its scene name
WORLD_FRAME = "world"
CAMERA_OPTICAL_FRAME = "camera_optical_frame"  # REP 103 optical: z forward, x right, y down
ROBOT_BASE_FRAME = "base_link"  # the UR5 base (DH frame 0: on the table top, z up)
ROD_TIP_FRAME = "rod_tip"  # the rod tip the controller uses, axes parallel to world


def ground_truth_frame(frame: str) -> str:
    """The sim's ground-truth twin of a frame: ``sim/<frame>`` (``sim/target``, ``sim/rod_tip``)."""
    return "sim/" + frame


SIM_ROD_TIP_FRAME = ground_truth_frame(ROD_TIP_FRAME)

# topics
CLOCK = "/clock"  # absolute, as rclpy's use_sim_time expects
GOAL_POSE = "goal_pose"  # geometry_msgs/PoseStamped
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray (absolute by convention)
CAMERA_IMAGE = "camera/image_raw"  # sensor_msgs/Image, rgb8
CAMERA_INFO = "camera/camera_info"  # sensor_msgs/CameraInfo
CAMERA_POSE = "camera/pose"  # geometry_msgs/PoseStamped, latched
SCENE_STATE = "scene/state"  # visualization_msgs/MarkerArray from perception
SCENE_GROUND_TRUTH = "sim/scene/ground_truth"  # visualization_msgs/MarkerArray from the sim
PERCEPTION_DEBUG_IMAGE = "perception/debug_image"  # sensor_msgs/Image
PLAN_PATH = "plan/path"  # nav_msgs/Path, latched
PLAN_CONTROL = "plan/control"  # trajectory_msgs/JointTrajectory, latched
PLAN_MARKERS = "plan/markers"  # visualization_msgs/MarkerArray, latched
PUSHER_COMMAND = "pusher/cmd_vel"  # geometry_msgs/TwistStamped, world frame
ROD_TIP_POSE = "sim/rod_tip_pose"  # geometry_msgs/PoseStamped
JOINT_STATES = "joint_states"  # sensor_msgs/JointState
ROBOT_MARKERS = "sim/robot_markers"  # visualization_msgs/MarkerArray
TF = "/tf"  # tf2_msgs/TFMessage (absolute, as tf2 listens)
TF_STATIC = "/tf_static"  # tf2_msgs/TFMessage, latched

# services and actions
PLAN_SERVICE = "plan"  # nav_msgs/srv/GetPlan
COMPUTE_PATH_TO_POSE_ACTION = "compute_path_to_pose"  # nav2_msgs/action/ComputePathToPose (Nav2's planner name)
SIM_RESET = "sim/reset"  # std_srvs/srv/Trigger
CONTROLLER_STOP = "controller/stop"  # std_srvs/srv/Trigger
CONTROLLER_PAUSE = "controller/pause"  # std_srvs/srv/SetBool

# column labels of the control sequence (trajectory_msgs/JointTrajectory.joint_names);
# every movable obstacle adds "<name>/x", "<name>/y", "<name>/theta" after these.
CONTROL_COLUMNS = ("x", "y", "theta", "face", "contact_offset", "rod_x", "rod_y", "f_n", "f_t", "slide_rate")
OBSTACLE_COLUMNS = ("x", "y", "theta")

# body namespaces of scene-state markers
NS_TARGET, NS_MOVABLE, NS_FIXED = "target", "movable", "fixed"
