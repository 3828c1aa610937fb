"""Helper process for test_dds: ``pub N`` publishes N 640x480 rgb8 frames at 30 Hz (sensor QoS) once a
subscriber matched; ``sub N TIMEOUT`` counts frames and prints ``received <n> intact <m>``."""

import array
import sys
import time

import numpy as np
import rclpy
from ca3p_msgs_py.ros.qos import SENSOR_QOS
from sensor_msgs.msg import Image

TOPIC = "ca3p_test/image"
W, H = 640, 480


def frame(i: int) -> np.ndarray:
    img = np.zeros((H, W, 3), np.uint8)
    img[:, :, 0] = i % 256
    img[::7, ::5, 1] = 200
    img[-7, -5, 1] = 200
    return img


def main() -> int:
    mode, n = sys.argv[1], int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node(f"ca3p_test_image_{mode}")
    if mode == "pub":
        pub = node.create_publisher(Image, TOPIC, SENSOR_QOS)
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)  # let the reader's end of discovery settle too
        print("matched", pub.get_subscription_count(), flush=True)
        t0 = time.monotonic()
        for i in range(n):
            msg = Image(height=H, width=W, encoding="rgb8", is_bigendian=0, step=W * 3)
            msg.header.frame_id = "camera_optical_frame"
            msg.header.stamp.sec = i
            msg.data = array.array("B", frame(i).tobytes())
            pub.publish(msg)
            time.sleep(max(0.0, t0 + (i + 1) / 30.0 - time.monotonic()))
        print("published", n, flush=True)
        time.sleep(1.0)
    else:
        timeout = float(sys.argv[3])
        got = {"n": 0, "ok": 0}

        def on_image(msg: Image) -> None:
            got["n"] += 1
            img = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width, 3)
            i = msg.header.stamp.sec  # cheap integrity check: the frame's marks, not a full compare
            got["ok"] += int(msg.encoding == "rgb8" and img[-1, -1, 0] == i % 256 and img[-7, -5, 1] == 200
                             and int(img[::97, ::89, 0].sum()) == (i % 256) * img[::97, ::89, 0].size)

        node.create_subscription(Image, TOPIC, on_image, SENSOR_QOS)
        print("subscribed", flush=True)
        deadline = time.monotonic() + timeout
        while got["n"] < n and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        print(f"received {got['n']} intact {got['ok']}", flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
