"""Serialized ``sensor_msgs/Image`` <-> ``sensor_msgs/CompressedImage`` (PNG), the codec with message types.

Imports only message packages and ``rclpy.serialization``. The recorder calls
:func:`compress_serialized` on every image it receives, the player :func:`decompress_serialized`;
the pixel coding is :mod:`ca3p_bringup.image_codec`.
"""

from __future__ import annotations

import array

from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CompressedImage, Image

from .image_codec import RawImage, decode, encode_png


def compress_serialized(data: bytes, level: int = 3) -> bytes:
    """A serialized ``Image`` -> a serialized ``CompressedImage`` (same header, PNG, image_transport format).

    Raises :class:`ca3p_bringup.image_codec.UnsupportedEncoding` for an encoding PNG cannot hold."""
    img = deserialize_message(data, Image)
    fmt, png = encode_png(RawImage(img.encoding, img.height, img.width, img.step, bytes(img.data), img.is_bigendian),
                          level)
    out = CompressedImage(header=img.header, format=fmt)
    out.data = array.array("B", png)  # bytes would be range-checked element by element
    return serialize_message(out)


def decompress_image(compressed: CompressedImage) -> Image:
    """The ``Image`` a ``CompressedImage`` holds, in its original encoding."""
    raw = decode(compressed.format, bytes(compressed.data))
    img = Image(header=compressed.header, height=raw.height, width=raw.width, encoding=raw.encoding,
                is_bigendian=raw.is_bigendian, step=raw.step)
    img.data = array.array("B", raw.data)
    return img


def decompress_serialized(payload: bytes) -> Image:
    """A serialized ``CompressedImage`` (as recorded) -> the ``Image`` message."""
    return decompress_image(deserialize_message(payload, CompressedImage))
