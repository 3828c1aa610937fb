"""pybullet simulation of the UR5 tabletop with the rod pusher, the bodies with ArUco markers, and a camera."""
