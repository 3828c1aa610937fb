"""One frame of perception: grey image -> planar pose of every body in ``world`` (pure).

:class:`ScenePerception` holds the scene (marker id -> body), the camera intrinsics, the world-frame
estimator and the body tracks. :meth:`ScenePerception.process` detects the markers (with a second,
upscaled look around rejected candidates while a body's marker is missing), measures each body
marker on its top-face plane (``z`` = body height + ``marker_thickness``), rejects outliers
(reprojection error above ``max_reprojection_px``, a side length more than ``side_tolerance`` off the
known size, a jump impossible at push speeds, a duplicated id) and updates the tracks.

Body pose from the marker: the marker centre is the body's area centroid and the marker x axis is
body x (``tabletop.yaml``), so ``pose = (c - R(yaw) centroid_body, yaw)``.

Confidence (the scene-state ``color.a``): ``1 / (1 + reprojection_px)`` of the body's last accepted
measurement, so 1 is a perfect fit and 0.5 a 1 px RMS error.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from ca3p_msgs_py.scene import Scene
from ca3p_msgs_py.tabletop import ReferenceMarker, Tabletop

from .detector import Detections, MarkerDetector
from .pose import Camera, camera_pose_from_spec, measure_markers_on_planes
from .tracking import BodyTracker, FilterConfig
from .world_frame import WorldFrameConfig, WorldFrameEstimator


@dataclass(frozen=True)
class PerceptionConfig:
    """Settings of the perception core (SI units, pixels)."""

    dictionary: str = "DICT_4X4_50"
    body_marker_size: float = 0.03
    #: the markers on the table that define world (tabletop.yaml aruco.references)
    references: tuple[ReferenceMarker, ...] = (ReferenceMarker(0, 0.05, (0.0, 0.0, 0.0)),)
    marker_thickness: float = 0.0005  # m above the top face or table (ca3p_sim lifts its markers 0.5 mm: MARKER_LIFT)
    max_reprojection_px: float = 1.5
    side_tolerance: float = 0.12  # relative
    refine_edges: bool = True
    max_second_chance: int = 6  # upscaled re-detections per frame around rejected candidates (0: off)
    world: WorldFrameConfig = field(default_factory=WorldFrameConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)

    @staticmethod
    def from_tabletop(tabletop: Tabletop, **overrides) -> PerceptionConfig:
        base = dict(dictionary=tabletop.dictionary, body_marker_size=tabletop.body_marker_size,
                    references=tuple(tabletop.references))
        base.update(overrides)
        return PerceptionConfig(**base)


@dataclass(frozen=True)
class BodyEstimate:
    """A body's published state: filtered pose, stamp of its last measurement, quality."""

    name: str
    marker_id: int
    pose: tuple[float, float, float]
    stamp_ns: int
    reprojection_px: float
    seen_now: bool

    @property
    def confidence(self) -> float:
        return 1.0 / (1.0 + self.reprojection_px)


@dataclass
class FrameResult:
    """What one frame produced. ``ok`` is False when no world frame is known (nothing published)."""

    stamp_ns: int
    ok: bool
    status: str  # one line for /diagnostics
    world_source: str
    bodies: dict[str, BodyEstimate] = field(default_factory=dict)
    seen_ids: list[int] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)  # never measured
    hidden: list[str] = field(default_factory=list)  # measured before, not in this frame
    rejected: list[tuple[int, str]] = field(default_factory=list)  # (marker id, reason)
    unknown_ids: list[int] = field(default_factory=list)
    detections: Detections | None = None
    reference_seen: bool = False  # some reference marker is in this image
    references_seen: list[int] = field(default_factory=list)
    time_s: dict[str, float] = field(default_factory=dict)


class ScenePerception:
    """The perception core for one scene and one camera."""

    def __init__(self, scene: Scene, config: PerceptionConfig, tabletop: Tabletop | None = None):
        self.scene, self.config = scene, config
        self.detector = MarkerDetector(config.dictionary, refine_edges=config.refine_edges)
        self.body_by_id = {b.marker_id: b for b in scene.bodies}
        self.reference_ids = frozenset(r.id for r in config.references)
        for rid in sorted(self.reference_ids & set(self.body_by_id)):
            raise ValueError(f"reference marker id {rid} is also body {self.body_by_id[rid].name!r}")
        prior = camera_pose_from_spec(tabletop.camera) if tabletop is not None else None
        self.world = WorldFrameEstimator(config.world, config.references, prior, config.marker_thickness)
        self.tracker = BodyTracker(config.filter)
        self.K: np.ndarray | None = None
        self.D = np.zeros(0)

    def set_intrinsics(self, K: np.ndarray, D: np.ndarray | None = None) -> None:
        """Camera matrix ``K`` (3x3, px) and distortion ``D`` (checked by ``camera_from_info``)."""
        self.K, self.D = np.asarray(K, float), (np.zeros(0) if D is None else np.asarray(D, float))

    def reset_tracks(self) -> None:
        self.tracker.reset()

    def _second_chance(self, gray: np.ndarray, det: Detections) -> Detections:
        """Re-detect, upscaled, around rejected candidates that could be a missing body's marker.

        Only while some body marker of the scene is not found, and only candidates whose size on a
        body's top-face plane is 0.8-1.65 times the marker side (the marker or its white quiet zone,
        4/3 of it) and that are not around a marker already found; at most ``max_second_chance``."""
        cfg = self.config
        if cfg.max_second_chance <= 0 or len(det.rejected) == 0 or set(self.body_by_id) <= set(det.ids.tolist()):
            return det
        T = self.world.current()
        if T is None:
            return det
        cam = Camera(self.K, self.D, T)
        rej = det.rejected
        centres = rej.mean(axis=1)
        size = np.max(rej.max(axis=1) - rej.min(axis=1), axis=1)
        keep = np.ones(len(rej), bool)
        if len(det):
            found = det.corners.mean(axis=1)
            dist = np.linalg.norm(centres[:, None, :] - found[None, :, :], axis=2).min(axis=1)
            keep &= dist > 0.5 * size
        plausible = np.zeros(len(rej), bool)
        for z in {b.height + cfg.marker_thickness for b in self.scene.bodies}:
            for i, m in enumerate(measure_markers_on_planes(cam, rej, cfg.body_marker_size, np.full(len(rej), z))):
                plausible[i] |= m is not None and 0.8 <= m.side / cfg.body_marker_size <= 1.65
        cand = rej[keep & plausible][: cfg.max_second_chance]
        if len(cand) == 0:
            return det
        more = self.detector.detect_in_regions(gray, cand)
        new = [i for i, mid in enumerate(more.ids.tolist()) if mid not in set(det.ids.tolist())]
        if not new:
            return det
        return Detections(np.concatenate([det.ids, more.ids[new]]), np.concatenate([det.corners, more.corners[new]]),
                          det.rejected)

    def process(self, gray: np.ndarray, stamp_ns: int) -> FrameResult:
        """Run one frame. ``gray``: ``(H, W)`` uint8; ``stamp_ns``: the image stamp."""
        t0 = time.perf_counter()
        cfg = self.config
        if self.K is None:
            return FrameResult(stamp_ns, False, "no camera intrinsics yet (CameraInfo)", cfg.world.source)
        det = self.detector.detect(gray)
        det = self._second_chance(gray, det)
        t1 = time.perf_counter()
        res = FrameResult(stamp_ns, False, "", cfg.world.source, detections=det, seen_ids=sorted(set(det.ids.tolist())))
        ids, counts = np.unique(det.ids, return_counts=True)
        dup = set(ids[counts > 1].tolist())
        refs, body_obs = {}, []
        for mid, corners in zip(det.ids.tolist(), det.corners):
            if mid in dup:
                res.rejected.append((mid, "duplicated id in one image"))
            elif mid in self.reference_ids:
                refs[mid] = corners
            elif mid in self.body_by_id:
                body_obs.append((mid, corners))
            else:
                res.unknown_ids.append(mid)
        ref_bodies = [(c, cfg.body_marker_size, self.body_by_id[m].height + cfg.marker_thickness) for m, c in body_obs]
        res.references_seen, res.reference_seen = sorted(refs), bool(refs)
        world_state = self.world.update(self.K, self.D, refs, ref_bodies)
        T = self.world.current()
        t2 = time.perf_counter()
        if T is None:
            res.status = (f"no reference marker ({', '.join(map(str, sorted(self.reference_ids)))}) in view: "
                          "no world frame yet" if not refs else f"reference markers {sorted(refs)}: no valid pose")
            res.missing = [b.name for b in self.scene.bodies]
            res.time_s = {"detect": t1 - t0, "world": t2 - t1, "total": time.perf_counter() - t0}
            return res
        cam = Camera(self.K, self.D, T)
        seen = set()
        planes = np.array([self.body_by_id[m].height + cfg.marker_thickness for m, _ in body_obs])
        meas = measure_markers_on_planes(cam, np.array([c for _, c in body_obs]).reshape(-1, 4, 2),
                                         cfg.body_marker_size, planes)
        for (mid, _corners), m in zip(body_obs, meas):
            body = self.body_by_id[mid]
            if m is None:
                res.rejected.append((mid, "corner rays miss the top-face plane"))
                continue
            if m.reprojection_px > cfg.max_reprojection_px:
                res.rejected.append((mid, f"reprojection error {m.reprojection_px:.2f} px"))
                continue
            if abs(m.side / cfg.body_marker_size - 1.0) > cfg.side_tolerance:
                res.rejected.append((mid, f"side {m.side * 1e3:.1f} mm, expected {cfg.body_marker_size * 1e3:.1f}"))
                continue
            c, s = math.cos(m.yaw), math.sin(m.yaw)
            ox, oy = body.shape.centroid
            pose = (float(m.centre[0] - (c * ox - s * oy)), float(m.centre[1] - (s * ox + c * oy)), float(m.yaw))
            outcome = self.tracker.update(body.name, pose, stamp_ns, m.reprojection_px)
            if outcome == "rejected_jump":
                res.rejected.append((mid, "jump impossible at push speed"))
                continue
            seen.add(body.name)
        for body in self.scene.bodies:
            tr = self.tracker.tracks.get(body.name)
            if tr is None:
                res.missing.append(body.name)
                continue
            res.bodies[body.name] = BodyEstimate(body.name, body.marker_id, tuple(float(v) for v in tr.pose),
                                                 tr.stamp_ns, tr.reprojection_px, body.name in seen)
            if body.name not in seen:
                res.hidden.append(body.name)
        res.ok = True
        ref = f"{sorted(refs)} seen" if refs else "not seen"
        res.status = (f"{len(seen)}/{len(self.scene.bodies)} bodies measured, reference {ref} ({world_state})"
                      + (f", missing {res.missing}" if res.missing else "")
                      + (f", rejected {res.rejected}" if res.rejected else "")
                      + (f", unknown ids {res.unknown_ids}" if res.unknown_ids else ""))
        t3 = time.perf_counter()
        res.time_s = {"detect": t1 - t0, "world": t2 - t1, "pose": t3 - t2, "total": t3 - t0}
        return res
