"""ArUco marker detection (pure: OpenCV + numpy).

:class:`MarkerDetector` wraps ``cv2.aruco.ArucoDetector`` (OpenCV >= 4.7; OpenCV 5 has no
``estimatePoseSingleMarkers``, pose is solved in :mod:`ca3p_perception.pose`) with sub-pixel
corner refinement. Corners come in ArUco order: top-left, top-right, bottom-right, bottom-left
of the marker image, i.e. marker-frame points ``(-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2)``
with the marker x axis to the right of its image and y up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass(frozen=True)
class Detections:
    """Markers found in one image: ``ids (N,)`` and ``corners (N, 4, 2)`` pixels (x right, y down)."""

    ids: np.ndarray
    corners: np.ndarray
    rejected: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 2)))  # quads that did not decode

    def __len__(self) -> int:
        return int(self.ids.size)


def aruco_dictionary(name: str):
    """The predefined ArUco dictionary ``name`` (e.g. ``DICT_4X4_50``); ValueError if unknown."""
    code = getattr(cv2.aruco, str(name), None)
    if not isinstance(code, int) or not str(name).startswith("DICT_"):
        raise ValueError(f"unknown ArUco dictionary {name!r} (expected a cv2.aruco DICT_* name)")
    return cv2.aruco.getPredefinedDictionary(code)


def detector_parameters(min_perimeter_rate: float = 0.02) -> cv2.aruco.DetectorParameters:
    """Detector parameters tuned for small (15-25 px) markers at 640x480.

    Sub-pixel corner refinement; adaptive-threshold windows 3..23 px; a smaller minimum perimeter
    than the default so a 30 mm marker at 0.9 m is kept.
    """
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    p.cornerRefinementWinSize = 3
    p.cornerRefinementMaxIterations = 50
    p.cornerRefinementMinAccuracy = 0.01
    p.adaptiveThreshWinSizeMin = 3
    p.adaptiveThreshWinSizeMax = 23
    p.adaptiveThreshWinSizeStep = 10
    p.minMarkerPerimeterRate = float(min_perimeter_rate)
    p.polygonalApproxAccuracyRate = 0.05
    # small, foreshortened markers (cells of 2-3 px): sample bits finely, ignore cell margins,
    # accept the full error-correction capacity of the dictionary, lower threshold for dark frames
    p.perspectiveRemovePixelPerCell = 8
    p.perspectiveRemoveIgnoredMarginPerCell = 0.3
    p.errorCorrectionRate = 1.0
    p.adaptiveThreshConstant = 5
    return p


def refine_corners_by_edges(gray: np.ndarray, corners: np.ndarray, iterations: int = 1) -> np.ndarray:
    """Corners ``(N, 4, 2)`` refined by fitting a line to each outer edge of the marker border.

    Along the middle 70 % of each edge the grey profile is sampled across the edge (bilinear,
    from 1.5 px inside to 2.5 px outside the current edge, 0.25 px steps); the edge point is the
    centroid of the dark-to-light derivative around its peak; a line is fitted to the points
    (total least squares, one pass of outlier removal at 3 MAD) and adjacent lines are intersected.
    A projective image keeps the edges straight, so this uses every edge pixel rather than a 3x3
    window per corner: on 20-px markers it is several times more accurate than OpenCV's refinements.
    A marker whose fit fails keeps its input corners.
    """
    c = np.asarray(corners, float).reshape(-1, 4, 2).copy()
    if len(c) == 0:
        return c
    g = np.asarray(gray, np.float32)
    offs = np.arange(-1.5, 2.5001, 0.25)
    for _ in range(iterations):
        a, b = c, np.roll(c, -1, axis=1)  # edge k runs from corner k to corner k+1: (N, 4, 2)
        d = b - a
        length = np.linalg.norm(d, axis=2, keepdims=True)
        d = d / np.maximum(length, 1e-9)
        n = np.stack([d[..., 1], -d[..., 0]], axis=2)
        mid = (a + b) / 2 - c.mean(axis=1, keepdims=True)
        n = n * np.sign(np.sum(n * mid, axis=2, keepdims=True))  # outward
        ns = int(np.clip(np.max(length) * 0.7, 6, 40))
        t = np.linspace(0.15, 0.85, ns)
        base = a[:, :, None, :] + t[None, None, :, None] * (b - a)[:, :, None, :]  # (N, 4, ns, 2)
        pts = base[:, :, :, None, :] + offs[None, None, None, :, None] * n[:, :, None, None, :]  # (N,4,ns,S,2)
        # one row per profile: remap maps must stay under 32767 px a side (a single row overflows past
        # ~12 large markers in a frame)
        flat = pts.reshape(-1, len(offs), 2).astype(np.float32)
        prof = cv2.remap(g, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        prof = prof.reshape(pts.shape[:4])
        der = np.diff(prof, axis=3)  # derivative between offs[j] and offs[j+1]
        k = np.argmax(der, axis=3)
        y1 = np.take_along_axis(der, k[..., None], 3)[..., 0]
        # edge point: centroid of the positive derivative within +-1.25 px of its peak (above 20 % of
        # the peak). Unbiased for a symmetric blur; a peak search is not, since bilinear sampling
        # makes the derivative flat over a whole pixel.
        j = np.arange(der.shape[3])
        near = np.abs(j - k[..., None]) <= 5
        wd = np.where(near, np.clip(der - 0.2 * y1[..., None], 0.0, None), 0.0)
        sj = offs[0] + 0.25 * (j + 0.5)
        s_edge = np.sum(wd * sj, axis=3) / np.maximum(np.sum(wd, axis=3), 1e-9)  # (N, 4, ns)
        w = (y1 > 4.0).astype(float)  # grey levels per 0.25 px: a real edge
        epts = base + s_edge[..., None] * n[:, :, None, :]  # (N, 4, ns, 2)
        for _pass in range(2):  # weighted total least squares, then again without the 3-MAD outliers
            nline, m = _fit_lines(epts, w)
            r = np.sum((epts - m[:, :, None, :]) * nline[:, :, None, :], axis=3)
            srt = np.sort(np.where(w > 0, np.abs(r), np.inf), axis=2)
            mid = np.maximum(np.sum(w > 0, axis=2, keepdims=True) - 1, 0) // 2
            mad = np.take_along_axis(srt, mid, 2)  # median absolute residual (lower median)
            mad = np.where(np.isfinite(mad), mad, 0.0)
            w = w * (np.abs(r) <= 3.0 * 1.4826 * mad + 0.05)
        lines = np.concatenate([nline, -np.sum(nline * m, axis=2, keepdims=True)], axis=2)  # (N, 4, 3)
        x = np.cross(np.roll(lines, 1, axis=1), lines)  # corner k = edge k-1 x edge k
        ok = np.all(np.sum(w, axis=2) >= 4, axis=1) & np.all(np.abs(x[..., 2]) > 1e-9, axis=1)
        out = np.where(ok[:, None, None], x[..., :2] / np.where(np.abs(x[..., 2:]) > 1e-9, x[..., 2:], 1.0), c)
        moved = np.max(np.linalg.norm(out - c, axis=2), axis=1)
        ok &= moved < 2.0
        c[ok] = out[ok]
    return c


def _fit_lines(pts: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted total-least-squares lines of point sets ``pts (..., K, 2)`` with weights ``(..., K)``:
    unit normals ``(..., 2)`` and weighted means ``(..., 2)``."""
    sw = np.maximum(np.sum(w, axis=-1, keepdims=True), 1e-9)
    m = np.sum(pts * w[..., None], axis=-2) / sw
    d = pts - m[..., None, :]
    sxx = np.sum(w * d[..., 0] ** 2, axis=-1)
    syy = np.sum(w * d[..., 1] ** 2, axis=-1)
    sxy = np.sum(w * d[..., 0] * d[..., 1], axis=-1)
    ang = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # direction of the largest spread
    return np.stack([-np.sin(ang), np.cos(ang)], axis=-1), m


class MarkerDetector:
    """Detect markers of one dictionary in grey ``uint8`` images.

    ``refine_edges``: refine the corners with :func:`refine_corners_by_edges` after OpenCV's
    sub-pixel refinement (default on).
    """

    def __init__(self, dictionary: str = "DICT_4X4_50", params=None, refine_edges: bool = True,
                 refine_iterations: int = 1):
        self.dictionary_name = dictionary
        self.refine_edges = bool(refine_edges)
        self.refine_iterations = int(refine_iterations)
        self._detector = cv2.aruco.ArucoDetector(aruco_dictionary(dictionary), params or detector_parameters())

    def detect(self, gray: np.ndarray) -> Detections:
        """Markers in ``gray`` (``(H, W)`` uint8). Duplicated ids are all returned."""
        g = np.asarray(gray)
        if g.ndim != 2 or g.dtype != np.uint8 or g.size == 0:
            raise ValueError(f"detect() needs a non-empty (H, W) uint8 image, got {g.dtype} {g.shape}")
        corners, ids, rejected = self._detector.detectMarkers(g)
        rej = np.asarray(rejected, float).reshape(-1, 4, 2)
        if ids is None or len(ids) == 0:
            return Detections(np.zeros(0, int), np.zeros((0, 4, 2)), rej)
        c = np.asarray(corners, float).reshape(-1, 4, 2)
        if self.refine_edges:
            c = refine_corners_by_edges(g, c, self.refine_iterations)
        return Detections(ids.reshape(-1).astype(int), c, rej)

    def detect_in_regions(self, gray: np.ndarray, quads: np.ndarray, scale: float = 2.0) -> Detections:
        """Second chance for small or blurred markers: detect again in ``scale``-times upscaled crops
        around candidate ``quads (M, 4, 2)`` (e.g. rejected candidates: a marker's white quiet zone
        is often found when its bits could not be read). Corners are mapped back to ``gray`` pixels
        and refined there. An id found in several crops is returned once."""
        g = np.asarray(gray)
        h, w = g.shape
        ids, corners = [], []
        for q in np.asarray(quads, float).reshape(-1, 4, 2):
            lo, hi = q.min(axis=0), q.max(axis=0)
            m = 0.5 * float(np.max(hi - lo))
            x0, y0 = int(max(np.floor(lo[0] - m), 0)), int(max(np.floor(lo[1] - m), 0))
            x1, y1 = int(min(np.ceil(hi[0] + m), w)), int(min(np.ceil(hi[1] + m), h))
            if x1 - x0 < 8 or y1 - y0 < 8:
                continue
            crop = cv2.resize(g[y0:y1, x0:x1], None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
            c2, i2, _ = self._detector.detectMarkers(crop)
            if i2 is None:
                continue
            for mid, c in zip(i2.reshape(-1).tolist(), np.asarray(c2, float).reshape(-1, 4, 2)):
                if mid not in ids:
                    ids.append(int(mid))
                    corners.append((c + 0.5) / scale - 0.5 + [x0, y0])  # pixel-centre convention
        if not ids:
            return Detections(np.zeros(0, int), np.zeros((0, 4, 2)))
        c = np.array(corners).reshape(-1, 4, 2)
        if self.refine_edges:
            c = refine_corners_by_edges(g, c, self.refine_iterations)
        return Detections(np.array(ids, int), c)


def marker_object_points(size: float) -> np.ndarray:
    """The 4 marker corners ``(4, 2)`` in the marker frame (m), in ArUco corner order."""
    h = 0.5 * float(size)
    return np.array([[-h, h], [h, h], [h, -h], [-h, -h]], float)
