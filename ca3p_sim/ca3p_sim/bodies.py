"""Scene bodies in pybullet: prisms on support feet, masses, inertias and friction.

Each body is one rigid link whose frame sits at its centre of mass: the footprint's area
centroid at half its height. Its collision shape is a compound: the prism (from ``FOOT_GAP``
above the table to the top) plus small spheres ("feet") on a regular grid over the footprint,
touching the table. Equal feet spread evenly carry equal loads, so the friction under the body
follows a uniform-pressure limit surface (a prism on its four corners would not).

Friction: Bullet multiplies the two coefficients of a contact, so the coefficients are chosen
to give the scene's pairs: ``body = sqrt(slider_obstacle)``, ``table = object_table / body``,
``rod = pusher_slider / body``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ca3p_msgs_py import geometry

FOOT_RADIUS = 0.002  # m
FOOT_GAP = 0.001  # m between the prism's bottom and the table; the feet bridge it
FEET_TARGET = 16  # about this many feet under a body


@dataclass(frozen=True)
class FrictionCoefficients:
    """Per-object pybullet lateral friction coefficients whose products give the scene's pairs."""

    body: float
    table: float
    rod: float

    @staticmethod
    def from_scene(friction) -> FrictionCoefficients:
        for name in ("pusher_slider", "slider_obstacle", "object_table"):
            v = getattr(friction, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"friction.{name} must be a finite non-negative number, got {v}")
        body = math.sqrt(friction.slider_obstacle)
        if body == 0.0:  # frictionless between bodies: cannot divide; use a tiny body coefficient
            body = 1e-6
        return FrictionCoefficients(body, friction.object_table / body, friction.pusher_slider / body)


def foot_points(vertices: np.ndarray, n_target: int = FEET_TARGET, inset: float = FOOT_RADIUS) -> np.ndarray:
    """(N, 2) foot centres on a regular grid over a convex footprint (centroid frame), mean at 0.

    A grid cell of side ``sqrt(area / n_target)``; cells whose centre lies inside the footprint
    (shrunk by ``inset``) get a foot. The set is shifted so its mean is the centroid and scaled
    radially so its mean distance from it equals the limit-surface length ``c`` of the footprint.
    """
    v = np.asarray(vertices, float)
    area = geometry.signed_area(v)
    h = math.sqrt(area / n_target)
    lo, hi = v.min(axis=0), v.max(axis=0)
    nx = max(1, int(round((hi[0] - lo[0]) / h)))
    ny = max(1, int(round((hi[1] - lo[1]) / h)))
    xs = lo[0] + (np.arange(nx) + 0.5) * (hi[0] - lo[0]) / nx
    ys = lo[1] + (np.arange(ny) + 0.5) * (hi[1] - lo[1]) / ny
    pts = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    inside = _inside_convex(pts, v, inset)
    pts = pts[inside] if inside.sum() >= 3 else v * 0.5
    pts = pts - pts.mean(axis=0)
    # scale radially so the feet's moment capacity (mean distance) equals the uniform-pressure one
    r = float(np.mean(np.linalg.norm(pts, axis=1)))
    k = geometry.limit_surface_c(v) / r if r > 0 else 1.0
    while k > 1.0 and not np.all(_inside_convex(pts * k, v, inset)):
        k = 1.0 + 0.5 * (k - 1.0) if k - 1.0 > 1e-3 else 1.0
    return pts * k


def _inside_convex(pts: np.ndarray, v: np.ndarray, margin: float) -> np.ndarray:
    """Which points lie inside the counter-clockwise convex polygon ``v`` by at least ``margin``."""
    e = np.roll(v, -1, axis=0) - v
    n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]  # outward normals
    d = np.einsum("pkj,kj->pk", pts[:, None, :] - v[None], n)
    return np.all(d <= -margin, axis=1)


def prism_inertia(vertices: np.ndarray, height: float, mass: float) -> tuple[float, float, float]:
    """Diagonal inertia (kg m^2) about the centroid of a uniform prism (footprint centred at 0).

    The footprint's product of inertia is ignored (the x/y tilt terms hardly matter on a table);
    the z term is exact.
    """
    v = np.asarray(vertices, float)
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    ixx_a = (cross * (y * y + y * yn + yn * yn)).sum() / 12.0  # integral of y^2 over the area
    iyy_a = (cross * (x * x + x * xn + xn * xn)).sum() / 12.0
    rho = mass / area
    hz = mass * height * height / 12.0
    return rho * ixx_a + hz, rho * iyy_a + hz, rho * (ixx_a + iyy_a)


def prism_mesh(vertices: np.ndarray, z0: float, z1: float) -> tuple[list, list]:
    """Vertices and triangle indices of a convex prism between heights ``z0`` and ``z1``."""
    v = np.asarray(vertices, float)
    n = len(v)
    pts = [[float(a), float(b), z0] for a, b in v] + [[float(a), float(b), z1] for a, b in v]
    idx = []
    for i in range(1, n - 1):
        idx += [0, i + 1, i]  # bottom, facing down
        idx += [n, n + i, n + i + 1]  # top, facing up
    for i in range(n):
        j = (i + 1) % n
        idx += [i, j, n + j, i, n + j, n + i]
    return pts, idx


def write_obj(path: Path, pts, idx) -> Path:
    """Write a triangle mesh as an OBJ file (pybullet's compound shapes take meshes from files)."""
    lines = [f"v {p[0]:.7f} {p[1]:.7f} {p[2]:.7f}" for p in pts]
    lines += [f"f {idx[i] + 1} {idx[i + 1] + 1} {idx[i + 2] + 1}" for i in range(0, len(idx), 3)]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def create_body(client, body, coeffs: FrictionCoefficients, rgba, folder: Path) -> int:
    """Create the pybullet body of a scene ``Body`` at its pose; returns its unique id.

    ``folder`` receives the OBJ file of a polygon's collision prism.

    Fixed bodies get mass 0 (static: nothing moves them). The body's link frame is its centre of
    mass (area centroid, half height); see :func:`com_pose` and :func:`body_pose_from_com`.
    """
    pb = client
    c = body.shape.centroid
    local = body.shape.vertices - c
    h = body.height
    z0, z1 = FOOT_GAP - 0.5 * h, 0.5 * h
    if body.shape.kind == "box":
        a, b = body.shape.size
        half = [0.5 * a, 0.5 * b, 0.5 * (z1 - z0)]
        centre = [0.0, 0.0, 0.5 * (z0 + z1)]
        col_types, col_kw = [pb.GEOM_BOX], [{"halfExtents": half, "collisionFramePosition": centre}]
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.5 * a, 0.5 * b, 0.5 * h], rgbaColor=rgba)
    else:
        obj = write_obj(Path(folder) / f"prism_{body.name}.obj", *prism_mesh(local, z0, z1))
        col_types, col_kw = [pb.GEOM_MESH], [{"fileName": str(obj)}]
        vobj = write_obj(Path(folder) / f"visual_{body.name}.obj", *prism_mesh(local, -0.5 * h, 0.5 * h))
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(vobj), rgbaColor=rgba)
    feet = foot_points(local)
    for fx, fy in feet:
        col_types.append(pb.GEOM_SPHERE)
        col_kw.append({"radius": FOOT_RADIUS, "collisionFramePosition": [float(fx), float(fy), FOOT_RADIUS - 0.5 * h]})
    col = _compound(pb, col_types, col_kw)
    mass = 0.0 if not body.movable else float(body.mass)
    pos, orn = com_pose(body, body.pose)
    uid = pb.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                             basePosition=pos, baseOrientation=orn)
    kw = {"lateralFriction": coeffs.body, "spinningFriction": 0.0, "rollingFriction": 0.0, "restitution": 0.0}
    if body.movable:
        kw["localInertiaDiagonal"] = list(prism_inertia(local, h, mass))
    pb.changeDynamics(uid, -1, **kw)
    return uid


def _compound(pb, types, kws) -> int:
    """A compound collision shape from per-child keyword dicts."""
    args = {"shapeTypes": types, "radii": [], "halfExtents": [], "collisionFramePositions": [], "fileNames": [],
            "meshScales": []}
    for kw in kws:
        args["radii"].append(kw.get("radius", 0.0))
        args["halfExtents"].append(kw.get("halfExtents", [0.0, 0.0, 0.0]))
        args["collisionFramePositions"].append(kw.get("collisionFramePosition", [0.0, 0.0, 0.0]))
        args["fileNames"].append(kw.get("fileName", ""))
        args["meshScales"].append([1.0, 1.0, 1.0])
    return pb.createCollisionShapeArray(**args)


def com_pose(body, pose) -> tuple[list[float], list[float]]:
    """pybullet position and quaternion of the body's centre of mass for a planar pose."""
    x, y, th = (float(v) for v in pose)
    c = body.shape.centroid
    ct, st = math.cos(th), math.sin(th)
    px, py = x + ct * c[0] - st * c[1], y + st * c[0] + ct * c[1]
    return [px, py, 0.5 * body.height], [0.0, 0.0, math.sin(0.5 * th), math.cos(0.5 * th)]


def body_pose_from_com(body, pos, orn) -> tuple[float, float, float]:
    """Planar body-frame pose ``(x, y, theta)`` in world from the pybullet CoM pose."""
    qx, qy, qz, qw = orn
    th = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    c = body.shape.centroid
    ct, st = math.cos(th), math.sin(th)
    return (float(pos[0] - (ct * c[0] - st * c[1])), float(pos[1] - (st * c[0] + ct * c[1])), float(th))
