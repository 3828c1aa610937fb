"""Synthetic projective images of the tabletop for tests and the bench (pure: OpenCV + numpy).

Not a mock: each planar surface (table, body top faces, ArUco markers) is mapped into a pinhole
view by its exact plane-to-image homography, rendered ``supersample`` times larger and reduced with
area averaging (anti-aliasing like a real sensor's pixel integration). Body side faces are drawn as
dark projected polygons so bodies look like boxes. A vertical rod can be drawn as an occluder.
:func:`degrade` adds sensor noise, blur and exposure changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .detector import aruco_dictionary
from .pose import Camera, planar_transform


@dataclass(frozen=True)
class PlanarMarker:
    """A square ArUco marker lying flat at height ``z`` with its centre at ``(x, y)`` and yaw."""

    marker_id: int
    size: float
    x: float
    y: float
    yaw: float
    z: float


def _homography_plane(camera: Camera, T_world_plane: np.ndarray, K_scale: float) -> np.ndarray:
    """3x3 map from plane coordinates (x, y) (m) to (scaled) image pixels."""
    T = camera.T_optical_world @ T_world_plane
    K = camera.K.copy()
    K[:2] *= K_scale
    return K @ np.column_stack([T[:3, 0], T[:3, 1], T[:3, 3]])


def _project_points(camera: Camera, pts_world: np.ndarray, scale: float) -> np.ndarray:
    p = (camera.T_optical_world[:3, :3] @ pts_world.T).T + camera.T_optical_world[:3, 3]
    uv = p[:, :2] / p[:, 2:3]
    return (uv * np.array([camera.K[0, 0], camera.K[1, 1]]) + camera.K[:2, 2]) * scale + 0.5 * (scale - 1)


class SyntheticRenderer:
    """Render grey-level views of markers and box bodies for one camera."""

    def __init__(self, camera: Camera, width: int, height: int, dictionary: str = "DICT_4X4_50",
                 supersample: int = 3):
        self.camera, self.width, self.height, self.ss = camera, int(width), int(height), int(supersample)
        self._dict = aruco_dictionary(dictionary)
        self._tex: dict[int, np.ndarray] = {}

    def _texture(self, marker_id: int) -> np.ndarray:
        if marker_id not in self._tex:
            self._tex[marker_id] = cv2.aruco.generateImageMarker(self._dict, int(marker_id), 120, borderBits=1)
        return self._tex[marker_id]

    def render(self, markers: list[PlanarMarker], boxes: list[tuple[np.ndarray, float]] | None = None,
               rod: tuple[float, float, float, float] | None = None, table_level: int = 150
               ) -> tuple[np.ndarray, dict[int, float]]:
        """Grey ``uint8 (H, W)`` image and the unoccluded fraction of every marker (by id).

        ``boxes``: ``(polygon (N, 2) world, height)`` drawn as light top faces with dark sides
        (painter's order: far first). ``rod``: ``(x, y, radius, top_z)`` vertical cylinder from the
        table up, drawn last (an occluder). The fraction is the share of the marker's supersampled
        pixels that stay visible and inside the image (from the label image, not a detector).
        """
        ss = self.ss
        W, H = self.width * ss, self.height * ss
        img = np.full((H, W), table_level, np.uint8)
        seg = np.zeros((H, W), np.int16)  # 0 table/bodies, id + 1 marker, -1 rod
        cam_pos = self.camera.T_world_optical[:3, 3]
        for poly, h in sorted(boxes or [], key=lambda b: -np.linalg.norm(b[0].mean(0) - cam_pos[:2])):
            n = len(poly)
            for i in range(n):
                a, b = poly[i], poly[(i + 1) % n]
                quad = np.array([[*a, 0.0], [*b, 0.0], [*b, h], [*a, h]])
                q = np.round(_project_points(self.camera, quad, ss)).astype(np.int32)
                cv2.fillConvexPoly(img, q, 60)
                cv2.fillConvexPoly(seg, q, 0)
            top = np.round(_project_points(self.camera, np.column_stack([poly, np.full(n, h)]), ss)).astype(np.int32)
            cv2.fillConvexPoly(img, top, 225)
            cv2.fillConvexPoly(seg, top, 0)
        full_area: dict[int, float] = {}
        for m in markers:
            tex = self._texture(m.marker_id)
            n = tex.shape[0]
            # texture pixel (u, v) -> marker plane (x, y): x = -s/2 + u s/n, y = s/2 - v s/n
            A = np.array([[m.size / n, 0.0, -m.size / 2], [0.0, -m.size / n, m.size / 2], [0.0, 0.0, 1.0]])
            Hm = _homography_plane(self.camera, planar_transform(m.x, m.y, m.yaw, m.z), ss) @ A
            # index conventions: texel u covers [u, u+1) (centre u + 0.5); output pixel f (centre at f,
            # OpenCV's convention) covers supersampled pixels ss*f .. ss*f + ss - 1 (centre ss*f + (ss-1)/2)
            tex_centre = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])
            off = 0.5 * (ss - 1)
            img_centre = np.array([[1.0, 0.0, off], [0.0, 1.0, off], [0.0, 0.0, 1.0]])
            Hm = img_centre @ Hm @ tex_centre
            quad = cv2.perspectiveTransform(np.array([[[0, 0], [n, 0], [n, n], [0, n]]], np.float64), Hm)[0]
            full_area[m.marker_id] = abs(cv2.contourArea(quad.astype(np.float32)))
            x0, y0 = np.floor(quad.min(axis=0)).astype(int) - 2
            x1, y1 = np.ceil(quad.max(axis=0)).astype(int) + 2
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
            if x1 <= x0 or y1 <= y0:
                continue
            Hr = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]]) @ Hm
            size = (int(x1 - x0), int(y1 - y0))
            warped = cv2.warpPerspective(tex, Hr, size, flags=cv2.INTER_LINEAR, borderValue=0)
            mask = cv2.warpPerspective(np.full_like(tex, 255), Hr, size, flags=cv2.INTER_LINEAR, borderValue=0)
            a = mask.astype(np.float32) / 255.0  # coverage: blend, so edges stay sub-pixel exact
            roi = img[y0:y1, x0:x1]
            roi[:] = np.clip(roi * (1.0 - a) + warped * a + 0.5, 0, 255).astype(np.uint8)
            seg[y0:y1, x0:x1][mask > 127] = m.marker_id + 1
        if rod is not None:
            x, y, r, top = rod
            ang = np.linspace(0.0, 2 * math.pi, 24, endpoint=False)
            ring = np.column_stack([x + r * np.cos(ang), y + r * np.sin(ang)])
            pts = np.vstack([np.column_stack([ring, np.zeros(24)]), np.column_stack([ring, np.full(24, top)])])
            hull = cv2.convexHull(np.round(_project_points(self.camera, pts, ss)).astype(np.int32))
            cv2.fillConvexPoly(img, hull, 90)
            cv2.fillConvexPoly(seg, hull, -1)
        ids, counts = np.unique(seg[seg > 0], return_counts=True)
        seen = dict(zip((ids - 1).tolist(), counts.tolist()))
        visible = {mid: min(1.0, seen.get(mid, 0) / a) if a > 0 else 0.0 for mid, a in full_area.items()}
        return cv2.resize(img, (self.width, self.height), interpolation=cv2.INTER_AREA), visible


def degrade(image: np.ndarray, rng: np.random.Generator, noise_sigma: float = 4.0, blur_sigma: float = 0.8,
            gain: float = 1.0) -> np.ndarray:
    """Gaussian blur (``blur_sigma`` px), exposure ``gain`` (darker < 1 < brighter, clipped at 255) and
    white sensor noise (``noise_sigma`` grey levels) of a ``uint8`` grey ``(H, W)`` or colour ``(H, W, 3)`` image."""
    g = image.astype(np.float32)
    if blur_sigma > 0:
        g = cv2.GaussianBlur(g, (0, 0), blur_sigma)
    g = g * gain + rng.normal(0.0, noise_sigma, g.shape).astype(np.float32)
    return np.clip(g + 0.5, 0, 255).astype(np.uint8)

