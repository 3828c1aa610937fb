"""The annotated debug image (pure: OpenCV + numpy)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from .pipeline import FrameResult, ScenePerception
from .pose import Camera, project


def annotate(rgb: np.ndarray, res: FrameResult, core: ScenePerception) -> np.ndarray:
    """A copy of ``rgb`` with detected markers (green: body, blue: reference, red: rejected or unknown),
    each body's x (red) and y (green) axes at its filtered pose, and the status line."""
    out = np.ascontiguousarray(rgb).copy()
    rejected = {i for i, _ in res.rejected} | set(res.unknown_ids)
    if res.detections is not None:
        for mid, c in zip(res.detections.ids.tolist(), res.detections.corners):
            colour = (255, 0, 0) if mid in rejected else ((0, 120, 255) if mid in core.reference_ids
                                                          else (0, 255, 0))
            cv2.polylines(out, [np.round(c).astype(np.int32)], True, colour, 1, cv2.LINE_AA)
            cv2.putText(out, str(mid), tuple(int(v) for v in c[0]), cv2.FONT_HERSHEY_SIMPLEX, 0.35, colour, 1)
    T = core.world.current()
    if T is not None and core.K is not None:
        cam = Camera(core.K, core.D, T)
        for name, e in res.bodies.items():
            body = core.scene.body(name)
            x, y, th = e.pose
            c = body.centroid_world(e.pose)
            z = body.height
            pts = np.array([[c[0], c[1], z], [c[0] + 0.03 * math.cos(th), c[1] + 0.03 * math.sin(th), z],
                            [c[0] - 0.03 * math.sin(th), c[1] + 0.03 * math.cos(th), z]])
            px = np.round(project(cam, pts)).astype(int)
            cv2.line(out, tuple(px[0]), tuple(px[1]), (255, 0, 0), 1, cv2.LINE_AA)
            cv2.line(out, tuple(px[0]), tuple(px[2]), (0, 255, 0), 1, cv2.LINE_AA)
            if not e.seen_now:
                cv2.circle(out, tuple(px[0]), 6, (255, 255, 0), 1)
    cv2.putText(out, res.status[:90], (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return out
