"""``camera.mp4`` and ``camera.gif`` of a run, from its recording after the run (pure: numpy, cv2, PIL).

The bringup calls :func:`write_camera_media` once the recorder has closed ``run.mcap``, so the video
costs the closed loop nothing. Every camera image the recorder stored as PNG
(``<topic>/compressed``, :mod:`ca3p_bringup.record_node`) is decoded in log-time order, the image's
own stamp (sim time when the sim runs) drawn in its corner, and

- written to ``camera.mp4`` (OpenCV ``VideoWriter``, codec ``mp4v``) at the camera's resolution and
  ``fps`` frames per second, each image repeated until the next one's stamp, so the video's clock is
  the camera's even where frames are missing;
- sampled into ``camera.gif`` by a :class:`~ca3p_bringup.results.FrameSampler` (one frame every
  ``period`` s of stamp time, at most ``max_frames``, ``width`` px wide).

Only one image is decoded at a time: a run of any length needs the memory of the GIF's frames.
"""

from __future__ import annotations

import math
import struct
import sys
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from .bag_reader import Recording, is_recorded_image
from .image_codec import compressed_image_fields, decode, pixels
from .results import FrameSampler, write_gif

CAMERA_TOPIC = "/camera/image_raw"
FOURCC = "mp4v"
_TO_RGB = {"bgr8": cv2.COLOR_BGR2RGB, "rgba8": cv2.COLOR_RGBA2RGB, "bgra8": cv2.COLOR_BGRA2RGB,
           "mono8": cv2.COLOR_GRAY2RGB}


def recorded_frames(recording: Recording, topic: str = CAMERA_TOPIC) -> Iterator[tuple[int, np.ndarray]]:
    """``(stamp ns, RGB uint8 (H, W, 3))`` of every camera image the recording holds as PNG, in log-time
    order; an image that does not decode, or whose encoding has no 8-bit RGB form, is left out."""
    for schema, channel, message in recording.iter_messages(topics=[topic.rstrip("/") + "/compressed"]):
        if not is_recorded_image(schema, channel):
            continue
        try:
            sec, nanosec = struct.unpack_from("<iI", message.data, 4)  # CDR: encapsulation, then header.stamp
            raw = decode(*compressed_image_fields(bytes(message.data)))
        except (ValueError, struct.error):
            continue
        if raw.encoding != "rgb8" and raw.encoding not in _TO_RGB:
            continue
        arr = pixels(raw)
        rgb = arr if raw.encoding == "rgb8" else cv2.cvtColor(arr, _TO_RGB[raw.encoding])
        yield sec * 1_000_000_000 + nanosec, np.ascontiguousarray(rgb)


def stamp_frame(rgb: np.ndarray, t_s: float) -> np.ndarray:
    """A copy of ``rgb`` with ``t = <t_s> s`` drawn in its top-left corner (white on a dark outline)."""
    out = np.ascontiguousarray(rgb).copy()
    scale = max(0.4, out.shape[1] / 800.0)
    org = (int(8 * scale), int(28 * scale))
    text = f"t = {t_s:.2f} s"
    cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), max(2, int(4 * scale)), cv2.LINE_AA)
    cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), max(1, int(2 * scale)), cv2.LINE_AA)
    return out


class VideoFile:
    """``camera.mp4``: images at their stamps, ``fps`` frames a second (each image held until the next)."""

    def __init__(self, path: str | Path, fps: float):
        if not fps > 0:
            raise ValueError(f"video fps must be positive, got {fps}")
        self.path, self.fps = Path(path), float(fps)
        self.writer = None
        self.size: tuple[int, int] | None = None
        self.frames = 0  # video frames written
        self._held: np.ndarray | None = None  # the last image (BGR), written when the next one says how long
        self._t0: int | None = None

    def add(self, stamp_ns: int, rgb: np.ndarray) -> None:
        bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        if self.writer is None:
            self.size = (bgr.shape[1], bgr.shape[0])
            self.writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*FOURCC), self.fps, self.size)
            if not self.writer.isOpened():
                raise OSError(f"OpenCV cannot write {FOURCC} video to {self.path}")
            self._t0 = stamp_ns
        elif (bgr.shape[1], bgr.shape[0]) != self.size:
            return  # the camera changed its resolution mid-run: such frames are left out
        if self._held is not None:
            upto = max(self.frames + 1, math.floor((stamp_ns - self._t0) * 1e-9 * self.fps + 0.5))
            while self.frames < upto:
                self.writer.write(self._held)
                self.frames += 1
        self._held = bgr

    def close(self) -> None:
        if self._held is not None:
            self.writer.write(self._held)
            self.frames += 1
            self._held = None
        if self.writer is not None:
            self.writer.release()


def write_camera_media(recording_path: str | Path, out: str | Path, fps: float, gif: dict | None = None,
                       topic: str = CAMERA_TOPIC) -> dict:
    """``camera.mp4`` and ``camera.gif`` in ``out`` from the recording; ``gif``: the bringup's ``gif``
    settings (``period``, ``max_frames``, ``width``, ``frame_duration``). Returns ``{"images": n,
    "video_frames": m, "size": (w, h), "files": [...]}``; nothing is written without a camera image."""
    g = gif or {}
    out = Path(out)
    sampler = FrameSampler(float(g.get("period", 0.5)), int(g.get("max_frames", 80)), int(g.get("width", 320)))
    video = VideoFile(out / "camera.mp4", fps)
    images = 0
    try:
        for stamp_ns, rgb in recorded_frames(Recording(recording_path), topic):
            drawn = stamp_frame(rgb, stamp_ns * 1e-9)
            video.add(stamp_ns, drawn)
            if sampler.due(stamp_ns * 1e-9):
                sampler.add(stamp_ns * 1e-9, drawn)
            images += 1
    finally:
        video.close()
    files = []
    if images:
        files.append("camera.mp4")
        if write_gif(sampler.frames, out / "camera.gif", float(g.get("frame_duration", 0.15))) is not None:
            files.append("camera.gif")
    else:
        (out / "camera.mp4").unlink(missing_ok=True)
    return {"images": images, "video_frames": video.frames, "size": video.size, "files": files}


def write_media_best_effort(recording_path: str | Path, out: str | Path, fps: float, gif: dict | None) -> None:
    """:func:`write_camera_media`, a failure reported on stderr and its partial files removed (results are
    best effort: the summary is what counts)."""
    try:
        write_camera_media(recording_path, out, fps, gif)
    except Exception as exc:  # noqa: BLE001 - results are best effort
        print(f"[bringup] camera.mp4 / camera.gif failed: {exc!r}", file=sys.stderr, flush=True)
        for name in ("camera.mp4", "camera.gif"):
            (Path(out) / name).unlink(missing_ok=True)
