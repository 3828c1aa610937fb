"""Per-body tracking: an alpha-beta (constant-velocity) filter with jump rejection (pure).

State per body: planar pose ``(x, y, yaw)`` in ``world`` (m, rad), its rate, and the stamp (ns)
of the last accepted measurement. On a measurement at time ``t``:

- predict ``p = x + v (t - t_last)``; residual ``r = z - p`` (yaw wrapped);
- a jump larger than ``max_speed * dt + jump_margin`` (or the yaw analogue) is rejected as an
  outlier, unless ``reacquire_after`` consecutive rejected measurements agree with each other
  (within ``jump_margin``): then the track restarts there (a body moved while hidden, a reset);
- ``x = p + alpha r``, ``v = v + (beta / dt) r``.

A constant-velocity push is tracked without steady-state lag (the alpha-beta filter is exact on
ramps); after a step in velocity (a push starts) the error decays in a few frames. With the
defaults ``alpha = 0.85, beta = 0.5`` the lag at the start of a push, measured by
``tests/ca3p_perception/test_tracking.py`` (30 Hz, 5 cm/s), is at most 0.15 frame (the filtered pose
trails the true pose by at most 0.15 v dt, on the first frame of the push), 0.04 frame after 3
frames and below 0.001 frame after 5 (no steady-state lag, overshoot < 0.002 frame); white noise on
a still body is reduced to 0.87 of the raw measurement's standard deviation. A body not measured
keeps its last filtered pose and the stamp of that measurement (no extrapolation). After a gap
longer than ``max_gap_s`` the velocity is reset to zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class FilterConfig:
    """Filter and outlier-rejection settings (SI units)."""

    alpha: float = 0.85
    beta: float = 0.5
    max_speed: float = 0.3  # m/s, faster than any push
    max_yaw_rate: float = 6.0  # rad/s
    jump_margin: float = 0.01  # m (and jump_margin / 0.05 rad for yaw)
    reacquire_after: int = 3
    max_gap_s: float = 0.5
    enabled: bool = True  # False: publish raw measurements


@dataclass
class Track:
    """One body's filtered state."""

    pose: np.ndarray  # (3,) x, y, yaw
    rate: np.ndarray  # (3,) m/s, m/s, rad/s
    stamp_ns: int
    reprojection_px: float
    updates: int = 1
    pending: list = field(default_factory=list)  # rejected measurements [(stamp_ns, pose)]


def _residual(z: np.ndarray, p: np.ndarray) -> np.ndarray:
    r = z - p
    r[2] = math.remainder(float(r[2]), 2.0 * math.pi)
    return r


class BodyTracker:
    """Alpha-beta tracks of bodies by name."""

    def __init__(self, config: FilterConfig | None = None):
        self.config = config or FilterConfig()
        self.tracks: dict[str, Track] = {}

    def reset(self) -> None:
        self.tracks.clear()

    def update(self, name: str, pose, stamp_ns: int, reprojection_px: float) -> str:
        """Feed one measurement; returns ``"new"``, ``"updated"``, ``"rejected_jump"`` or
        ``"reacquired"``. A measurement older than the track's last one is ``"stale"`` (ignored)."""
        cfg = self.config
        z = np.asarray(pose, float).copy()
        tr = self.tracks.get(name)
        if tr is None:
            self.tracks[name] = Track(z, np.zeros(3), int(stamp_ns), float(reprojection_px))
            return "new"
        dt = (int(stamp_ns) - tr.stamp_ns) * 1e-9
        if dt <= 0.0:  # the same or an older image: ignore
            return "stale"
        if dt > cfg.max_gap_s:
            tr.rate[:] = 0.0
        pred = tr.pose + tr.rate * dt
        r = _residual(z, pred)
        pos_ok = math.hypot(r[0], r[1]) <= cfg.max_speed * dt + cfg.jump_margin
        yaw_ok = abs(r[2]) <= cfg.max_yaw_rate * dt + cfg.jump_margin / 0.05
        if not (pos_ok and yaw_ok):
            tr.pending = [p for p in tr.pending if math.hypot(*(p[1][:2] - z[:2])) <= cfg.jump_margin]
            tr.pending.append((int(stamp_ns), z))
            if len(tr.pending) >= cfg.reacquire_after:
                self.tracks[name] = Track(z, np.zeros(3), int(stamp_ns), float(reprojection_px))
                return "reacquired"
            return "rejected_jump"
        tr.pending = []
        if cfg.enabled:
            tr.pose = pred + cfg.alpha * r
            tr.rate = tr.rate + (cfg.beta / dt) * r
        else:
            tr.pose = z
        tr.pose[2] = math.remainder(float(tr.pose[2]), 2.0 * math.pi)
        tr.stamp_ns, tr.reprojection_px = int(stamp_ns), float(reprojection_px)
        tr.updates += 1
        return "updated"
