"""The results of a run in its output folder (pure: no rclpy).

- :func:`write_summary`: ``summary.json`` (NaN and infinities written as ``null``), whole or not at
  all; :func:`save_summary` prints it on stderr where it cannot be written (a full disk);
- :func:`plot_paths`: ``paths.png``, the table from above (``ca3p_msgs_py.plotting.draw_scene``: the
  scene at its start poses, the goal footprint dashed, in the legend) with the executed target path (ground truth,
  solid red), the planned paths (latest dashed blue, earlier ones faint) and the final footprints
  of the target and of every body that moved (dotted outlines);
- :class:`FrameSampler` and :func:`write_gif`: ``camera.gif``, a short GIF of camera frames kept at a
  low rate (from the recording after the run, :mod:`ca3p_bringup.video`, beside ``camera.mp4``; live
  only where nothing is recorded), downscaled, at most ``max_frames`` (when full, every other frame is dropped and the
  sampling period doubles, so the GIF always spans the whole run);
- :func:`write_figures`: both figures, best effort.
"""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from ca3p_msgs_py.plotting import COLOURS, draw_scene, plt
from ca3p_msgs_py.scene import Scene

from .cpu_usage import cpu_line


def _clean(v):
    """JSON-safe copy: NaN/inf floats become None, numpy values become Python values, tuples lists."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, Path):
        return str(v)
    return v


def summary_json(summary: dict) -> str:
    """``summary`` as indented JSON (strict: NaN and infinities as ``null``)."""
    return json.dumps(_clean(summary), indent=2, allow_nan=False) + "\n"


def write_summary(path: str | Path, summary: dict) -> Path:
    """Write ``summary`` as indented JSON and return the path; the file is written whole or not at
    all (a temporary file renamed into place: a full disk leaves no empty or cut ``summary.json``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(summary_json(summary))
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
    return path


def save_summary(out: str | Path, summary: dict, stream=None) -> Path | None:
    """Write ``out/summary.json``; where that fails (a full disk), print the summary JSON on
    ``stream`` (stderr) with the reason instead and return None."""
    try:
        return write_summary(Path(out) / "summary.json", summary)
    except OSError as exc:
        print(f"[bringup] summary.json could not be written in {out} ({exc.strerror or exc}); the summary:\n"
              f"{summary_json(summary)}", file=stream or sys.stderr, end="", flush=True)
        return None


def plot_paths(scene: Scene, path: str | Path, executed=(), planned=(), final_poses: dict | None = None,
               title: str | None = None) -> Path:
    """Draw the run over the scene and save a PNG.

    ``executed``: rows ``(t, x, y, theta)`` (or ``(x, y, theta)``) of the target's true poses;
    ``planned``: a list of plans, each a list of ``(x, y, theta)``, oldest first; ``final_poses``:
    ``{body name: (x, y, theta)}`` drawn as dotted outlines.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 6), dpi=120)
    try:
        draw_scene(ax, scene)
        ax.plot([], [], "--", color=COLOURS[scene.target.kind], lw=1.2, label="goal footprint")  # draw_scene's
        planned = [np.asarray(p, dtype=float).reshape(-1, 3) for p in planned if len(p)]
        for i, p in enumerate(planned):
            latest = i == len(planned) - 1
            ax.plot(p[:, 0], p[:, 1], "--", color="#1f77b4", lw=1.6 if latest else 0.8, alpha=1.0 if latest else 0.35,
                    label="planned (latest)" if latest else ("earlier plans" if i == 0 else None))
        ex = np.asarray(executed, dtype=float)
        if ex.size:
            ex = ex.reshape(len(ex), -1)[:, -3:]
            ax.plot(ex[:, 0], ex[:, 1], "-", color="#d62728", lw=1.8, label="executed (ground truth)")
            ax.plot(ex[-1, 0], ex[-1, 1], "o", color="#d62728", ms=4)
        labelled = False
        for name, pose in (final_poses or {}).items():
            try:
                body = scene.body(name)
            except KeyError:
                continue
            if body is not scene.target and np.allclose(pose, body.pose, atol=1e-3):
                continue  # did not move: its start footprint shows it
            poly = np.vstack([body.polygon(pose), body.polygon(pose)[:1]])
            ax.plot(poly[:, 0], poly[:, 1], ":", color=COLOURS[body.kind], lw=1.4,
                    label=None if labelled else "final footprints")
            labelled = True
        ax.set_title(title or f"{scene.name}: executed vs planned target path", fontsize=9)
        ax.legend(loc="upper right", fontsize=7)
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)
    return path


def downscale(rgb: np.ndarray, width: int) -> np.ndarray:
    """An ``(H, W, 3)`` uint8 image shrunk by an integer stride so that its width is at most ``width`` px."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {rgb.shape}")
    stride = max(1, math.ceil(rgb.shape[1] / max(1, int(width))))
    return np.ascontiguousarray(rgb[::stride, ::stride].astype(np.uint8, copy=False))


@dataclass
class FrameSampler:
    """Keeps camera frames for a GIF: one every ``period_s`` (s, sim time), at most ``max_frames``.

    Call :meth:`due` with the time before decoding an image (decoding is the costly part) and
    :meth:`add` with the decoded ``(H, W, 3)`` uint8 image.
    """

    period_s: float = 0.5
    max_frames: int = 60
    width: int = 160
    frames: list[np.ndarray] = field(default_factory=list)
    times: list[float] = field(default_factory=list)

    def __post_init__(self):
        if self.period_s <= 0 or self.max_frames < 2 or self.width < 8:
            raise ValueError(f"FrameSampler needs period_s > 0, max_frames >= 2, width >= 8; got "
                             f"{self.period_s}, {self.max_frames}, {self.width}")

    def due(self, t: float) -> bool:
        return not self.times or t - self.times[-1] >= self.period_s - 1e-9

    def add(self, t: float, rgb: np.ndarray) -> None:
        self.frames.append(downscale(rgb, self.width))
        self.times.append(float(t))
        if len(self.frames) > self.max_frames:  # keep the whole run: thin out, sample slower
            self.frames, self.times = self.frames[::2], self.times[::2]
            self.period_s *= 2.0


def write_gif(frames, path: str | Path, frame_s: float = 0.2) -> Path | None:
    """Write the frames as a looping GIF (``frame_s`` s per frame); None (nothing written) without frames."""
    from PIL import Image

    frames = list(frames)
    if not frames:
        return None
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8), "RGB") for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=max(20, int(round(1000 * frame_s))),
                   loop=0, optimize=False)
    return path


def write_figures(out: str | Path, scene: Scene, title: str, executed, planned, final_poses: dict, frames,
                  frame_s: float) -> None:
    """``paths.png`` (:func:`plot_paths`) and ``camera.gif`` (:func:`write_gif`) in ``out``, best effort: a figure
    that fails is reported on stderr and not left behind cut off (the summary is what counts)."""
    out = Path(out)
    figures = {"paths.png": lambda p: plot_paths(scene, p, executed, planned, final_poses, title=title),
               "camera.gif": lambda p: write_gif(frames, p, frame_s)}
    for name, draw in figures.items():
        try:
            draw(out / name)
        except Exception as exc:  # noqa: BLE001 - results are best effort
            print(f"[bringup] {name} failed: {exc!r}", file=sys.stderr, flush=True)
            (out / name).unlink(missing_ok=True)


def format_summary(s: dict, out: str | Path) -> str:
    """The end-of-run text of a summary dict (:meth:`RunMonitor.summary` plus the bringup's keys)."""
    out = Path(out)
    names = ("summary.json", "paths.png", "camera.mp4", "camera.gif", "metadata.yaml")
    files = [n for n in names if (out / n).is_file()]
    rec = Path(s["recording"]) if s.get("recording") else None
    if rec is not None and rec.is_file():
        files.append(str(rec.relative_to(out)) if rec.is_relative_to(out) else str(rec))
    files.append("logs/")

    def f(v, unit=""):
        return "-" if v is None else (f"{v:.4g}{unit}" if isinstance(v, float) else f"{v}{unit}")

    return (f"[bringup] summary: scene {s['scene']}, {'success' if s['success'] else 'failure'} ({s['reason']}), "
            f"exit {s['exit_code']}\n"
            f"          time to goal {f(s['time_to_goal_s'], ' s')} ({s.get('time_source', 'sim')} time), "
            f"final error {f(s['final_position_error_m'], ' m')} / {f(s['final_angle_error_rad'], ' rad')}, "
            f"replans {s['replans']}, face switches {s['face_switches']}, obstacles moved {s['obstacles_moved']}, "
            f"wall {f(s.get('wall_time_s'), ' s')}\n"
            + (f"          {line}\n" if (line := cpu_line(s.get("cpu"))) else "")
            + f"          results in {out}/: {', '.join(files)}")


def log_tail(path: str | Path, lines: int = 15) -> str:
    """The last ``lines`` lines of a log file, indented (empty when it cannot be read)."""
    try:
        text = Path(path).read_text(errors="replace").rstrip().splitlines()
    except OSError:
        return ""
    return "\n".join("    " + line for line in text[-lines:])
