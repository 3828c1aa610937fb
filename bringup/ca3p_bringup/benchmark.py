"""Recording benchmark: file size and recorder time of camera frames, PNG vs raw (pure: no DDS).

``python -m ca3p_bringup.benchmark [--frames 100] [--out-dir DIR]`` records ``--frames`` rendered-like
640x480 rgb8 frames (:func:`synthetic_frame`: a shaded table, boxes with ArUco-like markers, a rod,
moving a little each frame; not noise) through the recorder's own paths, serialized as
``sensor_msgs/Image``: stored raw without and with zstd chunk compression, and PNG-coded as the
record node does (:data:`MODES`); prints JSON: file bytes, bytes per frame, ratio to the raw
pixels, the recorder's time per frame (serialization excluded: the record node receives bytes)
and the player's decode time per frame, with the machine it ran on.
"""

from __future__ import annotations

import array
import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

WIDTH, HEIGHT = 640, 480


def synthetic_frame(index: int, width: int = WIDTH, height: int = HEIGHT) -> np.ndarray:
    """A deterministic rendered-like rgb8 frame ``(height, width, 3)`` for frame ``index``.

    Smooth shading (a lit table top), flat-coloured boxes with black/white 6x6 marker grids, a
    grey rod, shifted by ``index`` pixels so every frame differs; no noise (a renderer has none).
    Another size is the 640x480 frame resized (nearest neighbour)."""
    if (width, height) != (WIDTH, HEIGHT):
        import cv2
        return cv2.resize(synthetic_frame(index), (int(width), int(height)), interpolation=cv2.INTER_NEAREST)
    width, height = WIDTH, HEIGHT
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    shade = 150 + 60 * np.cos((xx - width / 2) / width * 2.2) * np.cos((yy - height / 2) / height * 1.8)
    img = np.stack([shade * 0.95, shade * 0.85, shade * 0.7], axis=-1)
    rng = np.random.default_rng(12345)
    shift = int(index) % 40
    for k in range(6):
        x0 = int(60 + 90 * k + (shift if k % 2 else -shift // 2)) % (width - 90)
        y0 = int(80 + 55 * (k % 3) + 3 * k)
        w, h = 70 + 5 * k, 50 + 4 * (k % 3)
        colour = np.array([200 - 25 * k, 60 + 30 * k, 90 + 20 * (k % 2)], np.float32)
        img[y0:y0 + h, x0:x0 + w] = colour
        cells = rng.integers(0, 2, (6, 6))
        side = min(w, h) - 14
        cx, cy = x0 + (w - side) // 2, y0 + (h - side) // 2
        grid = np.kron(cells, np.ones((side // 6 + 1, side // 6 + 1)))[:side, :side]
        img[cy:cy + side, cx:cx + side] = (grid[..., None] * 255).astype(np.float32)
    rx = 300 + shift * 2
    img[200:420, rx:rx + 14] = np.array([120, 120, 125], np.float32)
    img += 12 * np.sin((xx + 3 * index) / 37.0)[..., None] * np.cos(yy / 53.0)[..., None]  # soft light
    return np.clip(img, 0, 255).astype(np.uint8)


MODES = {  # name -> (PNG-code images?, chunk compression)
    "raw_uncompressed": (False, "none"),
    "raw_zstd": (False, "zstd"),
    "png_zstd": (True, "zstd"),  # what ca3p-record does by default
}


def run(frames: int, out_dir: Path, png_level: int = 3) -> dict:
    """Record ``frames`` frames in every :data:`MODES` into ``out_dir``; returns the figures."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image

    from .image_msgs import compress_serialized, decompress_serialized
    from .qos_yaml import QosRecord
    from .recorder import Recorder

    serialized = []
    for i in range(frames):
        msg = Image(height=HEIGHT, width=WIDTH, encoding="rgb8", step=WIDTH * 3)
        msg.header.stamp.sec = 1000 + i
        msg.data = array.array("B", synthetic_frame(i).tobytes())
        serialized.append(serialize_message(msg))
    raw_image_bytes = WIDTH * HEIGHT * 3
    results = {}
    for mode, (png, compression) in MODES.items():
        path = out_dir / f"bench_{mode}.mcap"
        t0 = time.perf_counter()
        with Recorder(path, compression=compression) as rec:
            topic = "/camera/image_raw" + ("/compressed" if png else "")
            ch = rec.add_channel(topic, "sensor_msgs/msg/CompressedImage" if png else "sensor_msgs/msg/Image",
                                 [QosRecord(reliability="best_effort", depth=1)])
            for data in serialized:
                rec.write(ch, compress_serialized(data, png_level) if png else data, time.time_ns())
        elapsed = time.perf_counter() - t0
        size = path.stat().st_size
        results[mode] = {"file_bytes": size, "bytes_per_frame": round(size / frames),
                         "ratio_to_raw_pixels": round(size / (frames * raw_image_bytes), 4),
                         "record_ms_per_frame": round(1e3 * elapsed / frames, 2)}
        if png:
            from .bag_reader import Recording
            t0 = time.perf_counter()
            for _, _, message in Recording(path).iter_messages():
                decompress_serialized(bytes(message.data))
            results[mode]["replay_decode_ms_per_frame"] = round(1e3 * (time.perf_counter() - t0) / frames, 2)
    return {"frames": frames, "frame": f"{WIDTH}x{HEIGHT} rgb8, {raw_image_bytes} bytes",
            "raw_pixel_bytes": frames * raw_image_bytes, "png_level": png_level,
            "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cpus, "
                       f"python {platform.python_version()}",
            "results": results}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m ca3p_bringup.benchmark", description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--png-level", type=int, default=3)
    p.add_argument("--out-dir", default=None, help="where the two .mcap files go (default: a temp folder)")
    args = p.parse_args(argv)
    out_dir = Path(args.out_dir or tempfile.mkdtemp(prefix="ca3p_bench_"))
    out_dir.mkdir(parents=True, exist_ok=True)
    print(json.dumps(run(args.frames, out_dir, args.png_level), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
