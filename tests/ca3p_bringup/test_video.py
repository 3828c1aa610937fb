"""camera.mp4 and camera.gif from a recording (after the run), paths.png's legend; pure: no ROS graph."""

import array

import cv2
import numpy as np
from ca3p_bringup.bag_reader import Recording
from ca3p_bringup.benchmark import synthetic_frame
from ca3p_bringup.image_msgs import compress_serialized
from ca3p_bringup.qos_yaml import QosRecord
from ca3p_bringup.recorder import Recorder
from ca3p_bringup.video import recorded_frames, stamp_frame, write_camera_media
from PIL import Image as PILImage
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image

FPS = 15.0
PERIOD_NS = 66_666_667  # 1 / 15 s


def _record(path, stamps_ns):
    """A recording of synthetic camera frames stored as the recorder stores them (PNG on <topic>/compressed)."""
    with Recorder(path) as rec:
        ch = rec.add_channel("/camera/image_raw/compressed", "sensor_msgs/msg/CompressedImage",
                             [QosRecord(depth=1, reliability="best_effort")],
                             {"ca3p_original_topic": "/camera/image_raw",
                              "ca3p_original_type": "sensor_msgs/msg/Image"})
        for i, stamp in enumerate(stamps_ns):
            img = Image(width=640, height=480, encoding="rgb8", step=640 * 3)
            img.header.stamp.sec, img.header.stamp.nanosec = divmod(int(stamp), 1_000_000_000)
            img.data = array.array("B", synthetic_frame(i).tobytes())
            rec.write(ch, compress_serialized(serialize_message(img)), 10_000_000_000 + int(stamp))


def test_video_has_the_cameras_size_rate_and_clock(tmp_path):
    # 30 frames at 15 Hz from t = 2 s, frames 10-14 missing (the recorder lost them): the video holds frame 9
    stamps = [2_000_000_000 + k * PERIOD_NS for k in range(30) if not 10 <= k < 15]
    _record(tmp_path / "run.mcap", stamps)
    got = list(recorded_frames(Recording(tmp_path / "run.mcap")))
    assert [s for s, _ in got] == stamps and np.array_equal(got[0][1], synthetic_frame(0))

    result = write_camera_media(tmp_path / "run.mcap", tmp_path, FPS, {"width": 320, "period": 0.2})
    assert result["images"] == 25 and result["size"] == (640, 480)
    assert result["video_frames"] == 30  # the stamps' span at 15 fps: the gap filled, not squeezed out
    assert result["files"] == ["camera.mp4", "camera.gif"]
    cap = cv2.VideoCapture(str(tmp_path / "camera.mp4"))
    assert cap.isOpened()
    assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (640, 480)
    assert cap.get(cv2.CAP_PROP_FPS) == FPS and cap.get(cv2.CAP_PROP_FRAME_COUNT) == 30
    frames = []
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB).astype(int))
    assert len(frames) == 30

    def err(a, b, rows=slice(60, None), cols=slice(None)):  # below the time stamp drawn at the top
        return float(np.abs(a[rows, cols] - b[rows, cols].astype(int)).mean())

    # each video frame shows the image of its time (lossy codec: closest by far, not equal)
    for n, k in ((0, 0), (9, 9), (12, 9), (14, 9), (15, 10), (29, 24)):
        errors = [err(frames[n], synthetic_frame(j)) for j in range(25)]
        assert int(np.argmin(errors)) == k, (n, k, errors)
    # the time is drawn in the corner: there the frame differs from the camera image, and it says 2.00 s
    assert err(frames[0], synthetic_frame(0), slice(0, 36), slice(0, 160)) > 3 * err(frames[0], synthetic_frame(0))
    drawn = stamp_frame(synthetic_frame(0), 2.0)
    assert not np.array_equal(drawn[:40, :200], synthetic_frame(0)[:40, :200])
    assert np.array_equal(drawn[60:], synthetic_frame(0)[60:])

    with PILImage.open(tmp_path / "camera.gif") as gif:
        assert gif.size == (320, 240) and gif.n_frames >= 5  # larger than the live GIF's 160 px


def test_no_camera_image_writes_no_video(tmp_path):
    with Recorder(tmp_path / "run.mcap") as rec:
        rec.add_channel("/clock", "rosgraph_msgs/msg/Clock")
    result = write_camera_media(tmp_path / "run.mcap", tmp_path, FPS)
    assert result["images"] == 0 and result["files"] == []
    assert not (tmp_path / "camera.mp4").exists() and not (tmp_path / "camera.gif").exists()


def test_paths_png_legend_names_the_goal_footprint(tmp_path, monkeypatch):
    from ca3p_bringup.results import plot_paths
    from ca3p_msgs_py.scene_io import load_scene
    from matplotlib.figure import Figure

    labels = []
    save = Figure.savefig

    def capture(fig, *args, **kwargs):
        labels.extend(t.get_text() for t in fig.axes[0].get_legend().get_texts())
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", capture)
    plot_paths(load_scene("paper_scene0"), tmp_path / "paths.png")  # nothing executed or planned: still a legend
    assert "goal footprint" in labels and (tmp_path / "paths.png").is_file()
