"""The TF publishers of a node (rclpy): ``/tf`` and ``/tf_static`` with tf2_ros's QoS, no TF buffer.

tf2_ros (its broadcasters and buffer) is not on PyPI; these two do what its broadcasters do. Each frame has
one publishing node in the suite (see docs/contract.md); a node's static frames all go out in one latched
message, as tf2_ros's ``StaticTransformBroadcaster`` sends them.

Example::

    from ca3p_msgs_py.ros.tf import StaticTfPublisher, TfPublisher
    static = StaticTfPublisher(node)
    static.send([transform_from_matrix(names.CAMERA_OPTICAL_FRAME, stamp_ns, T_world_optical)])
    TfPublisher(node).send(scene_transforms(scene, stamp_ns))
"""

from __future__ import annotations

from tf2_msgs.msg import TFMessage

from .. import names
from .qos import TF_QOS, TF_STATIC_QOS


class TfPublisher:
    """``/tf``: :meth:`send` publishes the given transforms in one message."""

    def __init__(self, node):
        self.publisher = node.create_publisher(TFMessage, names.TF, TF_QOS)

    def send(self, transforms) -> None:
        transforms = list(transforms)
        if transforms:
            self.publisher.publish(TFMessage(transforms=transforms))


class StaticTfPublisher:
    """``/tf_static``: :meth:`send` adds or replaces frames (by child frame) and republishes all of them."""

    def __init__(self, node):
        self.publisher = node.create_publisher(TFMessage, names.TF_STATIC, TF_STATIC_QOS)
        self.frames: dict[str, object] = {}

    def send(self, transforms) -> None:
        for t in transforms:
            self.frames[t.child_frame_id] = t
        self.publisher.publish(TFMessage(transforms=list(self.frames.values())))
