"""The alpha-beta body filter: lag on a push, noise on a still body, jump rejection, re-acquisition."""

from __future__ import annotations

import math

import numpy as np
from ca3p_perception.tracking import BodyTracker, FilterConfig

DT_NS = 33_333_333  # 30 Hz camera


def push_lag_frames(cfg: FilterConfig, v: float = 0.05, frames: int = 60) -> np.ndarray:
    """Filtered-pose lag (in frames: error / (v dt)) of a body at rest that starts a push at frame 10."""
    tr = BodyTracker(cfg)
    dt = DT_NS * 1e-9
    lags = []
    for k in range(frames):
        x = 0.1 + v * dt * max(0, k - 10)
        tr.update("b", (x, 0.2, 0.3), k * DT_NS, 0.1)
        lags.append((x - tr.tracks["b"].pose[0]) / (v * dt))
    return np.array(lags)


def test_push_lags_at_most_one_frame_and_settles():
    lag = push_lag_frames(FilterConfig())
    assert np.max(np.abs(lag)) <= 1.0  # never more than a frame behind (or ahead)
    assert np.max(np.abs(lag[16:])) < 0.05  # on the ramp after 5 frames: no steady-state lag
    print("max lag", np.max(np.abs(lag)), "frames")


def test_filter_reduces_noise_on_a_still_body():
    rng = np.random.default_rng(1)
    tr = BodyTracker(FilterConfig())
    raw, filt = [], []
    for k in range(600):
        z = np.array([0.2, 0.3, 1.0]) + rng.normal(0, [3e-4, 3e-4, 5e-3])
        tr.update("b", z, k * DT_NS, 0.1)
        if k > 20:
            raw.append(z[0] - 0.2)
            filt.append(tr.tracks["b"].pose[0] - 0.2)
    assert np.std(filt) < 0.9 * np.std(raw)


def test_an_impossible_jump_is_rejected_then_reacquired_when_it_persists():
    tr = BodyTracker(FilterConfig(reacquire_after=3))
    tr.update("b", (0.1, 0.1, 0.0), 0, 0.1)
    assert tr.update("b", (0.1005, 0.1, 0.0), DT_NS, 0.1) == "updated"
    # 10 cm in one frame is 3 m/s: rejected, the pose stays
    assert tr.update("b", (0.2, 0.1, 0.0), 2 * DT_NS, 0.1) == "rejected_jump"
    assert abs(tr.tracks["b"].pose[0] - 0.1005) < 1e-3
    assert tr.tracks["b"].stamp_ns == DT_NS
    assert tr.update("b", (0.2, 0.1, 0.0), 3 * DT_NS, 0.1) == "rejected_jump"
    assert tr.update("b", (0.2, 0.1, 0.0), 4 * DT_NS, 0.1) == "reacquired"
    assert tr.tracks["b"].pose[0] == 0.2


def test_a_long_gap_allows_a_proportional_move_and_yaw_wraps():
    tr = BodyTracker(FilterConfig())
    tr.update("b", (0.1, 0.1, math.pi - 0.01), 0, 0.1)
    # 2 s hidden, 5 cm away (2.5 cm/s): plausible; yaw across +-pi
    assert tr.update("b", (0.15, 0.1, -math.pi + 0.01), 2_000_000_000, 0.1) == "updated"
    assert abs(math.remainder(tr.tracks["b"].pose[2] - math.pi, 2 * math.pi)) < 0.02
