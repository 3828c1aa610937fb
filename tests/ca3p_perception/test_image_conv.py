"""Image <-> numpy without cv_bridge, and CameraInfo checks."""

from __future__ import annotations

import array

import cv2
import numpy as np
import pytest
from ca3p_perception.image_conv import ImageError, camera_from_info, image_to_gray, image_to_rgb, rgb_to_image_fields


def _rgb(h=6, w=5):
    return np.random.default_rng(0).integers(0, 256, (h, w, 3), dtype=np.uint8)


def test_rgb8_round_trip_is_exact_and_data_is_an_array_of_bytes():
    rgb = _rgb()
    f = rgb_to_image_fields(rgb)
    assert isinstance(f.data, array.array) and f.data.typecode == "B"
    assert (f.encoding, f.height, f.width, f.step) == ("rgb8", 6, 5, 15)
    assert np.array_equal(image_to_rgb(f.encoding, f.height, f.width, f.step, f.data), rgb)
    assert np.array_equal(image_to_gray(f.encoding, f.height, f.width, f.step, f.data),
                          cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))


def test_bgr8_mono8_and_padded_rows_decode():
    rgb = _rgb()
    bgr = np.ascontiguousarray(rgb[:, :, ::-1])
    padded = np.zeros((6, 20), np.uint8)  # step 20 > 15: row padding is skipped
    padded[:, :15] = bgr.reshape(6, 15)
    out = image_to_rgb("bgr8", 6, 5, 20, padded.tobytes())
    assert np.array_equal(out, rgb)
    mono = rgb[:, :, 0].copy()
    assert np.array_equal(image_to_gray("mono8", 6, 5, 5, mono.tobytes()), mono)


@pytest.mark.parametrize("args, field", [
    (("rgb8", 6, 5, 15, b"\x00" * 10), "image.data"),  # truncated buffer
    (("rgb8", 0, 0, 0, b""), "empty"),
    (("rgb8", 6, 5, 10, b"\x00" * 90), "image.step"),
    (("yuv422", 6, 5, 10, b"\x00" * 60), "image.encoding"),
])
def test_corrupt_or_empty_images_raise_a_named_error(args, field):
    with pytest.raises(ImageError, match=field):
        image_to_gray(*args)


def test_camera_info_checks():
    K, D = camera_from_info([615, 0, 320, 0, 615, 240, 0, 0, 1], [0.0] * 5, 640, 480)
    assert K[0, 0] == 615 and K[1, 2] == 240 and D.shape == (5,)
    with pytest.raises(ImageError, match="focal"):
        camera_from_info([0.0] * 9, [], 640, 480)  # an all-zero CameraInfo
    with pytest.raises(ImageError, match="image size"):
        camera_from_info([615, 0, 320, 0, 615, 240, 0, 0, 1], [], 0, 0)
    with pytest.raises(ImageError, match="principal point"):
        camera_from_info([615, 0, 900, 0, 615, 240, 0, 0, 1], [], 640, 480)
    with pytest.raises(ImageError, match="non-finite"):
        camera_from_info([615, 0, 320, 0, float("nan"), 240, 0, 0, 1], [], 640, 480)
