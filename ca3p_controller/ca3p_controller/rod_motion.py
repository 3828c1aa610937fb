"""Free motion of the rod: waypoints onto and off a face, waypoint following, clearance of a straight move past a
footprint, and the camera's line of sight to the target's marker (moving the rod out of it). World frame, m; pure
numpy, no ROS."""

from __future__ import annotations

import numpy as np
from ca3p_msgs_py.mechanics import ROD_RADIUS


def segment_polygon_distance(a, b, poly) -> float:
    """Least distance (m) between segment ``a``-``b`` (2,) and convex CCW polygon ``poly`` (N, 2); 0 if they meet."""
    a, b, v = np.asarray(a, float), np.asarray(b, float), np.asarray(poly, float)
    w = np.roll(v, -1, axis=0)
    e = w - v

    def inside(p):
        return bool(np.all(e[:, 0] * (p[1] - v[:, 1]) - e[:, 1] * (p[0] - v[:, 0]) >= 0.0))

    def point_seg(p, q0, q1):  # distance of points p (K, 2) to segments q0-q1 (K, 2)
        d = q1 - q0
        t = np.clip(np.einsum("ij,ij->i", p - q0, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-18), 0.0, 1.0)
        return np.linalg.norm(p - (q0 + t[:, None] * d), axis=1)

    if inside(a) or inside(b):
        return 0.0
    ab = b - a
    den = ab[0] * e[:, 1] - ab[1] * e[:, 0]
    r = v - a
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (r[:, 0] * e[:, 1] - r[:, 1] * e[:, 0]) / den
        te = (r[:, 0] * ab[1] - r[:, 1] * ab[0]) / den
    if np.any((np.abs(den) > 1e-18) & (ta >= 0) & (ta <= 1) & (te >= 0) & (te <= 1)):
        return 0.0
    n = len(v)
    d1 = point_seg(np.repeat(a[None], n, 0), v, w).min()
    d2 = point_seg(np.repeat(b[None], n, 0), v, w).min()
    d3 = point_seg(v, np.repeat(a[None], n, 0), np.repeat(b[None], n, 0)).min()
    return float(min(d1, d2, d3))


def clamp_speed(velocity, limit: float) -> np.ndarray:
    """``velocity`` (3,) m/s scaled down, direction kept, so that its 3-D norm is at most ``limit`` m/s; zeros
    when it is not finite (a command that cannot be trusted stops the rod)."""
    v = np.asarray(velocity, float).reshape(3)
    limit = max(float(limit), 0.0)
    if not np.all(np.isfinite(v)):
        return np.zeros(3)
    with np.errstate(over="ignore"):
        speed = float(np.linalg.norm(v))
    if speed <= limit:
        return v
    unit = v / np.max(np.abs(v))  # scaled first: the norm of huge finite components overflows
    out = unit * (limit / float(np.linalg.norm(unit)))
    while float(np.linalg.norm(out)) > limit:  # rounding: never a hair above the limit
        out = out * (1.0 - 1e-15)
    return out


def follow_waypoints(wps: list, rod, tol: float, period: float) -> np.ndarray | None:
    """Rod velocity (m/s) towards the first of ``wps`` ((point (3,), speed m/s) pairs, popped when within
    ``tol`` m), slowed to arrive in one control ``period`` s; None once the list is empty."""
    rod = np.asarray(rod, float)
    while wps:
        target, speed = wps[0]
        d = target - rod
        dist = float(np.linalg.norm(d))
        if dist <= tol:
            wps.pop(0)
            continue
        return d / dist * min(speed, dist / period)
    return None


def over_waypoints(start, goal, safe_height: float, speed: float, lift: bool = True) -> list:
    """Free motion from ``start`` to ``goal`` (x, y, z; m): with ``lift`` up to ``safe_height`` m, level to above
    ``goal`` and down to it (over the bodies), else straight there; (point, ``speed`` m/s) pairs."""
    if not lift:
        return [(goal, speed)]
    return [(np.array([start[0], start[1], safe_height]), speed), (np.array([goal[0], goal[1], safe_height]), speed),
            (goal, speed)]


def retreat_waypoints(rod, normal, distance: float, lift_height: float, safe_height: float, speed: float) -> list:
    """Off a face: one diagonal waypoint ``distance`` m back against the face's inward ``normal`` (2,, world) and up
    to ``lift_height`` m (not below the rod, not above ``safe_height``), then straight up to ``safe_height`` (no long
    low retreat that could drive the rod into a body behind it); (point, ``speed`` m/s) pairs."""
    back_xy = rod[:2] - distance * normal
    z1 = max(float(rod[2]), min(safe_height, lift_height))
    return [(np.array([*back_xy, z1]), speed), (np.array([*back_xy, max(z1, safe_height)]), speed)]


def rod_hides_point(rod, point, camera, margin: float = 0.025, samples: int = 200) -> bool:
    """True when the vertical rod (tip at ``rod`` (x, y, z), the rod and the arm above it taken as an
    infinitely tall cylinder of radius ``ROD_RADIUS + margin`` m) cuts the line of sight from ``camera``
    (x, y, z) to ``point`` (x, y, z), all in ``world``. ``margin`` covers the marker's half diagonal."""
    rod, p, c = (np.asarray(v, float).reshape(3) for v in (rod, point, camera))
    s = np.linspace(0.0, 1.0, samples)[1:]
    ray = p[None, :] + s[:, None] * (c - p)[None, :]
    near = np.hypot(ray[:, 0] - rod[0], ray[:, 1] - rod[1]) < ROD_RADIUS + margin
    return bool(np.any(near & (ray[:, 2] >= rod[2])))


def away_from_camera(point, camera) -> np.ndarray:
    """Unit vector (2,) in the world xy plane from ``camera`` to ``point`` (x, y[, z]): a rod beyond the point
    along it is behind the point as the camera sees it, never between them."""
    d = np.asarray(point, float)[:2] - np.asarray(camera, float)[:2]
    return d / max(float(np.linalg.norm(d)), 1e-9)


def view_clearing_waypoints(rod, point, camera, safe_height: float, speed: float, workspace=None,
                            distance: float = 0.1, margin: float = 0.025) -> list:
    """Free-motion waypoints that take the rod out of the camera's line of sight to ``point``.

    First straight up to ``safe_height`` m when the rod is below it (off any face it may still touch: a body
    left under a pressing rod creeps, and the plan must start from where the bodies rest). Then, when the rod
    at ``rod`` (x, y, z) hides ``point`` (x, y, z; the target's marker) from ``camera`` (x, y, z), level to
    the nearest of 16 spots
    ``distance`` m around the point (inside ``workspace`` ((x_lo, x_hi), (y_lo, y_hi)) when given) from
    which the rod hides nothing; if none qualifies, the spot farthest behind the point as seen from the
    camera. Waypoints are (point (3,), ``speed`` m/s) pairs for :func:`follow_waypoints`. World frame, m.
    """
    rod = np.asarray(rod, float).reshape(3)
    z = max(float(rod[2]), float(safe_height))
    up = [(np.array([rod[0], rod[1], z]), float(speed))] if rod[2] < z - 1e-3 else []
    if point is None or camera is None:
        return up
    p, c = (np.asarray(v, float).reshape(3) for v in (point, camera))
    if not rod_hides_point(rod, p, c, margin):
        return up
    phi = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
    spots = p[None, :2] + distance * np.stack([np.cos(phi), np.sin(phi)], 1)
    if workspace is not None:
        (xl, xh), (yl, yh) = workspace
        spots = spots[(spots[:, 0] >= xl) & (spots[:, 0] <= xh) & (spots[:, 1] >= yl) & (spots[:, 1] <= yh)]
    clear = [q for q in spots if not rod_hides_point([q[0], q[1], z], p, c, margin)]
    if clear:
        spot = min(clear, key=lambda q: float(np.hypot(*(q - rod[:2]))))
    else:
        away = away_from_camera(p, c)
        spot = (max(spots, key=lambda q: float((q - p[:2]) @ away)) if len(spots)
                else p[:2] + distance * away)
    return up + [(np.array([spot[0], spot[1], z]), float(speed))]
