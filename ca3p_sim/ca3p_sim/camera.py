"""The pinhole camera model and the OpenGL matrices that make pybullet render exactly it (pure numpy).

Pixel convention (OpenCV, CameraInfo): pixel ``(u, v)`` with integer values at pixel centres,
``u`` to the right, ``v`` down, ``u = fx X / Z + cx`` for a point ``(X, Y, Z)`` in the optical
frame (REP 103: z forward, x right, y down). OpenGL's window coordinates put pixel centres at
``i + 0.5``; the projection matrix below absorbs that half pixel, and pybullet returns image
row 0 at the top.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the renderers a world may use: 'egl' (pybullet's eglRenderer plugin, Mesa software rendering), 'tiny'
#: (pybullet's CPU TinyRenderer), 'auto' (egl where it loads, else tiny)
RENDERERS = ("auto", "egl", "tiny")

#: optical frame (x right, y down, z forward) -> OpenGL eye frame (x right, y up, z backward)
_GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics ``K`` (px), image size and the optical frame's pose ``T_world_optical`` (4x4)."""

    K: np.ndarray
    width: int
    height: int
    T_world_optical: np.ndarray
    near: float = 0.02  # m, clipping planes of the renderer
    far: float = 5.0

    @staticmethod
    def from_spec(spec, width: int | None = None, height: int | None = None) -> CameraModel:
        """From a :class:`ca3p_msgs_py.tabletop.CameraSpec`; another resolution scales K."""
        w = int(width or spec.width)
        h = int(height or spec.height)
        sx, sy = w / spec.width, h / spec.height
        k = np.array([[spec.fx * sx, 0.0, (spec.cx + 0.5) * sx - 0.5],
                      [0.0, spec.fy * sy, (spec.cy + 0.5) * sy - 0.5],
                      [0.0, 0.0, 1.0]])
        t = np.eye(4)
        t[:3, :3] = spec.rotation_world_from_optical()
        t[:3, 3] = spec.position
        return CameraModel(k, w, h, t)

    @property
    def T_optical_world(self) -> np.ndarray:
        r = self.T_world_optical[:3, :3]
        out = np.eye(4)
        out[:3, :3] = r.T
        out[:3, 3] = -r.T @ self.T_world_optical[:3, 3]
        return out

    def to_optical(self, points_world) -> np.ndarray:
        """(N, 3) world points in the optical frame (m)."""
        p = np.atleast_2d(np.asarray(points_world, float))
        t = self.T_optical_world
        return p @ t[:3, :3].T + t[:3, 3]

    def project(self, points_world) -> np.ndarray:
        """(N, 2) pixel coordinates ``(u, v)`` of world points (NaN behind the camera)."""
        pc = self.to_optical(points_world)
        z = np.where(pc[:, 2] > 1e-9, pc[:, 2], np.nan)
        u = self.K[0, 0] * pc[:, 0] / z + self.K[0, 2]
        v = self.K[1, 1] * pc[:, 1] / z + self.K[1, 2]
        return np.stack([u, v], axis=1)

    def view_matrix(self) -> list[float]:
        """pybullet view matrix (16 floats, column-major): world -> OpenGL eye frame."""
        return (_GL_FROM_OPTICAL @ self.T_optical_world).T.reshape(-1).tolist()

    def projection_matrix(self, renderer: str = "egl") -> list[float]:
        """pybullet projection matrix (16 floats, column-major) reproducing ``K`` exactly.

        ``renderer`` ``"tiny"``: pybullet's CPU renderer samples pixels at integer window
        coordinates (not at ``i + 0.5``), which shifts its image by half a pixel right and up; the
        matrix compensates (measured: the seg-mask centroids then match to < 0.1 px).
        """
        w, h, n, f = float(self.width), float(self.height), self.near, self.far
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        if renderer == "tiny":
            cx, cy = cx - 0.5, cy + 0.5
        p = np.zeros((4, 4))
        p[0, 0] = 2.0 * fx / w
        p[0, 2] = 1.0 - (2.0 * cx + 1.0) / w
        p[1, 1] = 2.0 * fy / h
        p[1, 2] = (2.0 * cy + 1.0) / h - 1.0
        p[2, 2] = -(f + n) / (f - n)
        p[2, 3] = -2.0 * f * n / (f - n)
        p[3, 2] = -1.0
        return p.T.reshape(-1).tolist()

    def camera_info_fields(self) -> dict:
        """The values of a ``sensor_msgs/CameraInfo`` (plain Python floats and ints)."""
        k = [float(v) for v in self.K.reshape(-1)]
        p = [k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, k[6], k[7], k[8], 0.0]
        return {"width": int(self.width), "height": int(self.height), "distortion_model": "plumb_bob",
                "d": [0.0] * 5, "k": k, "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "p": p}
