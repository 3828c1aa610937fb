"""Image and camera-info conversion without cv_bridge (pure: numpy + OpenCV, no message imports).

The functions take the fields of ``sensor_msgs/Image`` and ``sensor_msgs/CameraInfo`` (or any
object with those attributes), so they are used the same way by the node, the bench and the tests.

- :func:`image_to_gray` decodes ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8`` and ``mono8`` into a
  contiguous ``uint8`` grey image (what the detector needs); :func:`image_to_rgb` into ``HxWx3``.
- :func:`rgb_to_image_fields` encodes an ``HxWx3`` ``uint8`` array as ``rgb8`` fields
  (``data`` as ``array.array('B')``, the fast path rclpy accepts without copying element-wise).
- :func:`compressed_to_rgb` decodes a ``sensor_msgs/CompressedImage`` (PNG or JPEG) into ``HxWx3``.
- :func:`camera_from_info` checks a CameraInfo's intrinsics and returns ``(K, D)``.

Every malformed input raises :class:`ImageError` (a ``ValueError``) naming the field.
"""

from __future__ import annotations

import array
from dataclasses import dataclass

import cv2
import numpy as np

#: channels of each supported encoding
ENCODINGS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1, "8uc1": 1, "8uc3": 3}
_TO_GRAY = {"rgb8": cv2.COLOR_RGB2GRAY, "bgr8": cv2.COLOR_BGR2GRAY, "rgba8": cv2.COLOR_RGBA2GRAY,
            "bgra8": cv2.COLOR_BGRA2GRAY, "8uc3": cv2.COLOR_BGR2GRAY}
_TO_RGB = {"bgr8": cv2.COLOR_BGR2RGB, "rgba8": cv2.COLOR_RGBA2RGB, "bgra8": cv2.COLOR_BGRA2RGB,
           "mono8": cv2.COLOR_GRAY2RGB, "8uc1": cv2.COLOR_GRAY2RGB, "8uc3": cv2.COLOR_BGR2RGB}


class ImageError(ValueError):
    """An image or CameraInfo message that cannot be used; the message names the field."""


@dataclass(frozen=True)
class ImageFields:
    """The fields of a ``sensor_msgs/Image`` (without the header)."""

    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: array.array


def _view(encoding: str, height: int, width: int, step: int, data) -> tuple[np.ndarray, str]:
    enc = str(encoding).lower()
    if enc not in ENCODINGS:
        raise ImageError(f"image.encoding {encoding!r} is not supported (use one of {sorted(ENCODINGS)})")
    h, w, step = int(height), int(width), int(step)
    if h <= 0 or w <= 0:
        raise ImageError(f"image is empty: height {h}, width {w}")
    ch = ENCODINGS[enc]
    if step < w * ch:
        raise ImageError(f"image.step {step} is smaller than width*channels = {w * ch}")
    buf = np.frombuffer(data, dtype=np.uint8)
    if buf.size < h * step:
        raise ImageError(f"image.data has {buf.size} bytes, expected height*step = {h * step}")
    rows = buf[: h * step].reshape(h, step)[:, : w * ch]
    img = rows.reshape(h, w, ch) if ch > 1 else rows.reshape(h, w)
    return img, enc


def image_to_gray(encoding: str, height: int, width: int, step: int, data) -> np.ndarray:
    """Grey ``uint8 (H, W)`` image from Image fields (no copy for ``mono8`` with a tight step)."""
    img, enc = _view(encoding, height, width, step, data)
    if ENCODINGS[enc] == 1:
        return np.ascontiguousarray(img)
    return cv2.cvtColor(img, _TO_GRAY.get(enc, cv2.COLOR_RGB2GRAY))


def image_to_rgb(encoding: str, height: int, width: int, step: int, data) -> np.ndarray:
    """RGB ``uint8 (H, W, 3)`` image from Image fields."""
    img, enc = _view(encoding, height, width, step, data)
    if enc == "rgb8":
        return np.ascontiguousarray(img)
    return cv2.cvtColor(np.ascontiguousarray(img), _TO_RGB[enc])


def compressed_to_rgb(fmt: str, data) -> np.ndarray:
    """RGB ``uint8 (H, W, 3)`` image from ``sensor_msgs/CompressedImage`` fields (image_transport's
    ``compressed`` plugin: PNG or JPEG; ``format`` such as ``"rgb8; png compressed bgr8"``, ``"jpeg"``)."""
    kind = str(fmt).split(";")[-1].split()[0].lower() if str(fmt).strip() else ""
    if kind not in ("png", "jpeg", "jpg"):
        raise ImageError(f"compressed image format {fmt!r} is not png or jpeg")
    bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)  # 8-bit BGR whatever was coded
    if bgr is None:
        raise ImageError(f"compressed image data ({len(data)} bytes, format {fmt!r}) does not decode")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def msg_to_gray(msg) -> np.ndarray:
    """Grey image of a ``sensor_msgs/Image``-like object (attributes encoding, height, width, step, data)."""
    return image_to_gray(msg.encoding, msg.height, msg.width, msg.step, msg.data)


def rgb_to_image_fields(rgb: np.ndarray) -> ImageFields:
    """``rgb8`` Image fields of an ``(H, W, 3)`` ``uint8`` array (``data`` is ``array.array('B')``)."""
    a = np.asarray(rgb)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise ImageError(f"expected an (H, W, 3) uint8 array, got {a.dtype} {a.shape}")
    h, w = a.shape[:2]
    return ImageFields(int(h), int(w), "rgb8", 0, int(w * 3), array.array("B", np.ascontiguousarray(a).tobytes()))


def camera_from_info(k, d, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """``(K 3x3, D)`` from CameraInfo ``k`` (9 values, row-major), ``d`` and the image size.

    Raises :class:`ImageError` for zero or non-finite focal lengths, a principal point outside the
    image, a non-finite distortion or a zero image size.
    """
    kk = np.asarray(k, float).reshape(-1)
    if kk.size != 9:
        raise ImageError(f"camera_info.k has {kk.size} values, expected 9")
    K = kk.reshape(3, 3)
    if not np.all(np.isfinite(K)):
        raise ImageError("camera_info.k has non-finite values")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if fx <= 0.0 or fy <= 0.0:
        raise ImageError(f"camera_info.k has zero or negative focal lengths (fx {fx}, fy {fy})")
    w, h = int(width), int(height)
    if w <= 0 or h <= 0:
        raise ImageError(f"camera_info has zero image size ({w}x{h})")
    if not (0.0 <= cx <= w and 0.0 <= cy <= h):
        raise ImageError(f"camera_info.k principal point ({cx}, {cy}) is outside the {w}x{h} image")
    D = np.asarray(d, float).reshape(-1) if d is not None and len(d) else np.zeros(0)
    if not np.all(np.isfinite(D)):
        raise ImageError("camera_info.d has non-finite values")
    return K, D
