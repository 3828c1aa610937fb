"""The CA3P suite's shared contract.

Scene model and files, plan types, tabletop rig, names, QoS, process helper and codecs to
standard ROS 2 messages. See ``docs/contract.md``.
"""
