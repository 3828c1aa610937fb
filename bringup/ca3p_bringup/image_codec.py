"""Lossless PNG coding of ``sensor_msgs/Image`` pixel buffers, as ROS image_transport names it (pure: numpy, cv2).

The recorder stores a raw image topic ``<topic>`` as ``sensor_msgs/CompressedImage`` on
``<topic>/compressed`` (the topic image_transport's ``compressed`` plugin uses) with the plugin's
``format`` string ``"<original encoding>; png compressed <coded encoding>"``, for example
``"rgb8; png compressed bgr8"``: PNG stores BGR order, the original encoding tells the decoder how
to convert back. Decoding gives the original buffer bit for bit (tightly packed rows,
little-endian for 16-bit data). Supported encodings: :data:`SUPPORTED_ENCODINGS`; any other
(float depth images, Bayer, YUV) raises :class:`UnsupportedEncoding` and is recorded raw.
Decoding also accepts ``jpeg`` formats and a bare ``"png"`` (lossy JPEG stays lossy).
:func:`image_damage` checks a recorded (serialized) ``CompressedImage`` without rclpy.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import cv2
import numpy as np

#: encoding -> (channels, numpy dtype, coded encoding, cv2 conversion to the coded order or None)
_CODING = {
    "rgb8": (3, np.uint8, "bgr8", cv2.COLOR_RGB2BGR),
    "bgr8": (3, np.uint8, "bgr8", None),
    "8UC3": (3, np.uint8, "bgr8", None),
    "rgba8": (4, np.uint8, "bgra8", cv2.COLOR_RGBA2BGRA),
    "bgra8": (4, np.uint8, "bgra8", None),
    "8UC4": (4, np.uint8, "bgra8", None),
    "mono8": (1, np.uint8, "mono8", None),
    "8UC1": (1, np.uint8, "mono8", None),
    "mono16": (1, np.uint16, "mono16", None),
    "16UC1": (1, np.uint16, "mono16", None),
    "rgb16": (3, np.uint16, "bgr16", cv2.COLOR_RGB2BGR),
    "bgr16": (3, np.uint16, "bgr16", None),
    "rgba16": (4, np.uint16, "bgra16", cv2.COLOR_RGBA2BGRA),
    "bgra16": (4, np.uint16, "bgra16", None),
}
SUPPORTED_ENCODINGS = tuple(_CODING)
_BACK = {cv2.COLOR_RGB2BGR: cv2.COLOR_BGR2RGB, cv2.COLOR_RGBA2BGRA: cv2.COLOR_BGRA2RGBA}


class UnsupportedEncoding(ValueError):
    """An image encoding this codec cannot store losslessly as PNG."""


@dataclass
class RawImage:
    """The pixel part of a ``sensor_msgs/Image``: ``data`` is ``height`` rows of ``step`` bytes."""

    encoding: str
    height: int
    width: int
    step: int
    data: bytes
    is_bigendian: int = 0


def pixels(image: RawImage) -> np.ndarray:
    """``image`` as an ``(height, width[, channels])`` array in native byte order (rows unpadded)."""
    if image.encoding not in _CODING:
        raise UnsupportedEncoding(f"image encoding {image.encoding!r} is not one of {SUPPORTED_ENCODINGS}")
    channels, dtype, _, _ = _CODING[image.encoding]
    row = image.width * channels * np.dtype(dtype).itemsize
    if image.height <= 0 or image.width <= 0:
        raise ValueError(f"image size {image.width}x{image.height} must be positive")
    if image.step < row:
        raise ValueError(f"image step {image.step} is less than width*channels*bytes = {row}")
    if len(image.data) < image.height * image.step:
        raise ValueError(f"image data has {len(image.data)} bytes, height*step needs {image.height * image.step}")
    buf = np.frombuffer(image.data, np.uint8, image.height * image.step).reshape(image.height, image.step)[:, :row]
    order = ">" if image.is_bigendian and np.dtype(dtype).itemsize > 1 else "<"
    arr = np.ascontiguousarray(buf).view(np.dtype(dtype).newbyteorder(order)).astype(dtype, copy=False)
    return arr.reshape(image.height, image.width, channels) if channels > 1 else arr.reshape(image.height, image.width)


def encode_png(image: RawImage, level: int = 3) -> tuple[str, bytes]:
    """``(format, png bytes)`` of ``image``; ``level`` is zlib's 0-9 (image_transport's default 3).

    The PNG is written with the UP row filter and zlib's RLE strategy (any PNG decoder reads it)."""
    arr = pixels(image)
    _, _, coded, conversion = _CODING[image.encoding]
    if conversion is not None:
        arr = cv2.cvtColor(arr, conversion)
    # the UP row filter and zlib RLE: on rendered frames smaller and faster than the defaults
    ok, png = cv2.imencode(".png", arr, [cv2.IMWRITE_PNG_COMPRESSION, int(level),
                                         cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
                                         cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP])
    if not ok:
        raise ValueError(f"cv2.imencode failed for a {image.width}x{image.height} {image.encoding} image")
    return f"{image.encoding}; png compressed {coded}", png.tobytes()


def parse_format(fmt: str) -> tuple[str | None, str, str | None]:
    """``"rgb8; png compressed bgr8"`` -> ``("rgb8", "png", "bgr8")``; ``"png"`` -> ``(None, "png", None)``."""
    text = fmt.strip()
    if ";" not in text:
        kind = text.lower()
        if kind not in ("png", "jpeg", "jpg"):
            raise ValueError(f"compressed image format {fmt!r} is not png or jpeg")
        return None, "jpeg" if kind == "jpg" else kind, None
    original, rest = (s.strip() for s in text.split(";", 1))
    words = rest.split()
    if len(words) < 2 or words[1] != "compressed" or words[0] not in ("png", "jpeg"):
        raise ValueError(f"compressed image format {fmt!r} is not '<enc>; png|jpeg compressed [<enc>]'")
    return original, words[0], words[2] if len(words) > 2 else None


def decode(fmt: str, payload: bytes) -> RawImage:
    """The image a ``sensor_msgs/CompressedImage`` (``format``, ``data``) holds, in its original encoding."""
    original, _kind, _coded = parse_format(fmt)
    arr = cv2.imdecode(np.frombuffer(payload, np.uint8), cv2.IMREAD_UNCHANGED)
    if arr is None:
        raise ValueError(f"compressed image data ({len(payload)} bytes, format {fmt!r}) does not decode")
    channels = 1 if arr.ndim == 2 else arr.shape[2]
    if original is None or original not in _CODING:
        depth16 = arr.dtype == np.uint16
        original = {1: "mono16" if depth16 else "mono8", 3: "bgr16" if depth16 else "bgr8",
                    4: "bgra16" if depth16 else "bgra8"}[channels]
    want_channels, dtype, _, conversion = _CODING[original]
    if channels != want_channels or arr.dtype != dtype:
        raise ValueError(f"compressed image {fmt!r} decodes to {channels} channel(s) of {arr.dtype}, "
                         f"{original} needs {want_channels} of {np.dtype(dtype)}")
    if conversion is not None:
        arr = cv2.cvtColor(arr, _BACK[conversion])
    arr = np.ascontiguousarray(arr.astype(np.dtype(dtype).newbyteorder("<"), copy=False))
    height, width = arr.shape[:2]
    return RawImage(original, height, width, width * want_channels * arr.dtype.itemsize, arr.tobytes(), 0)


def _cdr_string(data: bytes, pos: int) -> tuple[bytes, int]:
    pos += -(pos - 4) % 4  # CDR aligns to 4 from the end of the 4-byte encapsulation header
    (n,) = struct.unpack_from("<I", data, pos)
    return data[pos + 4:pos + 4 + n], pos + 4 + n


def compressed_image_fields(data: bytes) -> tuple[str, bytes]:
    """``(format, data)`` of a serialized little-endian ``sensor_msgs/CompressedImage`` (no rclpy)."""
    if len(data) < 12 or data[1] not in (0x01, 0x03):  # CDR_LE / PL_CDR_LE
        raise ValueError("not little-endian CDR")
    _, pos = _cdr_string(data, 12)  # header: stamp (8 bytes), frame_id
    fmt, pos = _cdr_string(data, pos)
    payload, end = _cdr_string(data, pos)
    if end > len(data):
        raise ValueError(f"data field runs past the message end ({end} > {len(data)} bytes)")
    return fmt.rstrip(b"\0").decode("utf-8"), payload


def image_damage(data: bytes) -> str | None:
    """Why a recorded PNG image message does not decode (None: it decodes)."""
    try:
        fmt, payload = compressed_image_fields(bytes(data))
        decode(fmt, payload)
    except (ValueError, UnicodeDecodeError, struct.error) as exc:
        return str(exc) or type(exc).__name__
    return None
