"""Starts the CA3P node set, records runs to MCAP and replays them.

Recording and replay (MCAP, ``ros2`` profile, readable by ``ros2 bag``, Foxglove and the ``mcap`` tools):

- :mod:`.schemas`: complete ``ros2msg`` schema texts from the installed interface files.
- :mod:`.qos_yaml`: rosbag2's ``offered_qos_profiles`` channel metadata.
- :mod:`.recorder`: :class:`~.recorder.Recorder`, the MCAP writer (pure, crash-safe chunks).
- :mod:`.bag_reader`: :class:`~.bag_reader.Recording`, reading (also a killed recorder's file) and ``--info``.
- :mod:`.image_codec`, :mod:`.image_msgs`: lossless PNG of images, image_transport's ``compressed`` form.
- :mod:`.record_node`: :class:`~.record_node.RecordNode`, :func:`~.record_node.start_recording`, ``ca3p-record``.
- :mod:`.replay`: :class:`~.replay.Player`, ``ca3p-replay``.
- :mod:`.benchmark`: size and time of recorded camera frames.
"""
