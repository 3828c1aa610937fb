"""The CA3P suite's shared contract: scene model and files, plan types, tabletop rig, names, QoS, process helper and codecs to standard ROS 2 messages."""
