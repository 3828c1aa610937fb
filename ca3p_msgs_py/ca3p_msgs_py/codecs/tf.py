"""Frames ⇄ ``tf2_msgs/TFMessage`` (``/tf``, ``/tf_static``): what RViz and Foxglove draw the scene from.

Every transform's parent is ``world`` (the suite looks nothing up in a TF tree; requests stay in ``world``).
A body's frame is its scene name (``sim/<name>`` for the sim's ground truth), placed at its planar pose on the
table top (z = 0), the frame its footprint is given in. Translations in m.

Example::

    from ca3p_msgs_py.codecs.tf import scene_transforms, tf_message
    msg = tf_message(scene_transforms(scene, stamp_ns))            # world -> each body
    T = matrix_from_transform(msg.transforms[0])                    # 4x4 T_world_body
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

from ..names import WORLD_FRAME
from ..transforms import matrix_from_quaternion, quaternion_from_matrix
from .time import ns_to_time


def transform_stamped(child: str, stamp_ns: int, translation, rotation=(0.0, 0.0, 0.0, 1.0),
                      parent: str = WORLD_FRAME) -> TransformStamped:
    """``TransformStamped`` parent -> child: ``translation`` (3,) m, ``rotation`` quaternion ``(x, y, z, w)``."""
    msg = TransformStamped()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = ns_to_time(int(stamp_ns)), parent, child
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = (float(v) for v in translation)
    r.x, r.y, r.z, r.w = (float(v) for v in rotation)
    return msg


def transform_from_matrix(child: str, stamp_ns: int, T: np.ndarray, parent: str = WORLD_FRAME) -> TransformStamped:
    """``TransformStamped`` of a 4x4 ``T_parent_child``."""
    T = np.asarray(T, float)
    return transform_stamped(child, stamp_ns, T[:3, 3], quaternion_from_matrix(T[:3, :3]), parent)


def transform_from_planar(child: str, stamp_ns: int, pose, z: float = 0.0,
                          parent: str = WORLD_FRAME) -> TransformStamped:
    """``TransformStamped`` of a planar pose ``(x, y, theta)`` (m, m, rad) at height ``z`` (m)."""
    x, y, theta = (float(v) for v in pose)
    return transform_stamped(child, stamp_ns, (x, y, z), (0.0, 0.0, math.sin(theta / 2.0), math.cos(theta / 2.0)),
                             parent)


def scene_transforms(scene, stamps_ns: int | dict[str, int], frame=lambda name: name) -> list[TransformStamped]:
    """world -> each body of ``scene`` (child frame ``frame(name)``), stamped ``stamps_ns`` (one stamp for all,
    or ``{name: stamp}``: only the bodies named there)."""
    bodies = scene.bodies if not isinstance(stamps_ns, dict) else [b for b in scene.bodies if b.name in stamps_ns]
    return [transform_from_planar(frame(b.name), stamps_ns[b.name] if isinstance(stamps_ns, dict) else stamps_ns,
                                  b.pose) for b in bodies]


def tf_message(transforms) -> TFMessage:
    """A ``TFMessage`` of the given transforms."""
    return TFMessage(transforms=list(transforms))


def matrix_from_transform(msg: TransformStamped) -> np.ndarray:
    """4x4 ``T_parent_child`` of a ``TransformStamped`` (its quaternion normalised)."""
    t, r = msg.transform.translation, msg.transform.rotation
    T = np.eye(4)
    T[:3, :3] = matrix_from_quaternion((r.x, r.y, r.z, r.w))
    T[:3, 3] = (t.x, t.y, t.z)
    return T
