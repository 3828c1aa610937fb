"""The validator's own implementation of docs/step_model.md (free motion, contacts, two-way LCP).

Everything is computed in ``world``: because the translational block of every limit surface is
isotropic, a world-frame wrench ``(F, tau)`` about a body's centroid gives the world twist
``(s F, s tau / c^2)``. Forces are normalised (m/s), velocities m/s and rad/s, times s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import geometry as g
from .lcp_exact import solve_lcp

#: A pair of bodies is in contact when its gap at the start of a step is below this (m).
CONTACT_GAP = 0.002
#: Explicit Euler sub-steps of the free motion.
SUBSTEPS = 5
PUSHER = -1


@dataclass(frozen=True)
class ModelBody:
    """A body as the model sees it: footprint and centroid in the body frame (m), limit-surface
    length ``c`` (m), ``s = m_target / m_body``; fixed bodies never move."""

    name: str
    fixed: bool
    vertices: np.ndarray
    centroid: np.ndarray
    c: float
    s: float

    def polygon(self, pose) -> np.ndarray:
        return g.to_world(self.vertices, pose)

    def centroid_world(self, pose) -> np.ndarray:
        return g.to_world(self.centroid[None, :], pose)[0]


def bodies_from_scene(scene) -> list[ModelBody]:
    """The target (index 0) and the obstacles in file order."""
    m0 = scene.target.mass
    return [ModelBody(b.name, not b.movable, np.asarray(b.shape.vertices, float), np.asarray(b.shape.centroid, float),
                      float(b.shape.limit_surface_c), m0 / b.mass) for b in scene.bodies]


@dataclass(frozen=True)
class StepInput:
    """The input of one step: face index, contact offset (m), normalised forces (m/s), slide rate (m/s)."""

    face: int
    offset: float
    f_n: float
    f_t: float
    slide_rate: float


def _twist_from_force(body: ModelBody, pose, point: np.ndarray, force: np.ndarray) -> np.ndarray:
    """World twist ``(vx, vy, omega)`` of ``body`` under a world ``force`` at world ``point``."""
    r = point - body.centroid_world(pose)
    return body.s * np.array([force[0], force[1], (r[0] * force[1] - r[1] * force[0]) / body.c ** 2])


def _advance(body: ModelBody, pose, twist: np.ndarray, dt: float) -> np.ndarray:
    """Pose after moving the centroid by ``dt * twist`` (explicit step)."""
    cw = body.centroid_world(pose) + dt * twist[:2]
    th = float(pose[2]) + dt * float(twist[2])
    o = cw - g.rot(th) @ body.centroid
    return np.array([o[0], o[1], th])


def pusher_contact(body: ModelBody, pose, u: StepInput) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World contact point, inward normal and face tangent of the pusher on ``body`` at ``pose``."""
    f = g.face(body.vertices, u.face)
    R = g.rot(pose[2])
    point = g.to_world((f.mid + u.offset * f.tangent)[None, :], pose)[0]
    return point, R @ f.normal, R @ f.tangent


def free_motion(body: ModelBody, pose, u: StepInput, tau: float, substeps: int = SUBSTEPS) -> list[np.ndarray]:
    """Poses of the free pusher-slider motion (start included), ``substeps`` Euler steps of ``tau / substeps``."""
    poses = [np.asarray(pose, float)]
    s = u.offset
    dt = tau / substeps
    for _ in range(substeps):
        p = poses[-1]
        point, n, t = pusher_contact(body, p, StepInput(u.face, s, 0.0, 0.0, 0.0))
        poses.append(_advance(body, p, _twist_from_force(body, p, point, u.f_n * n + u.f_t * t), dt))
        s += dt * u.slide_rate
    return poses


def pusher_velocity(body: ModelBody, pose, u: StepInput) -> np.ndarray:
    """World velocity (m/s) the rod is commanded with: the contact point's free velocity plus ``s_dot t``."""
    point, n, t = pusher_contact(body, pose, u)
    xi = _twist_from_force(body, pose, point, u.f_n * n + u.f_t * t)
    r = point - body.centroid_world(pose)
    return xi[:2] + xi[2] * np.array([-r[1], r[0]]) + u.slide_rate * t


@dataclass
class Contact:
    """One LCP contact between body ``i`` (receives ``+F``) and body ``r`` (``-F``; ``PUSHER`` for the rod).
    ``normal`` points from ``r`` into ``i``; ``gap`` (m) is the signed start gap along it."""

    i: int
    r: int
    point: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    gap: float
    mu: float


@dataclass
class Prediction:
    """What the model predicts for one step: end poses by body index, the contacts used, and
    ``pairs`` = active body pairs ``(a, b)``; ``jammed`` when the LCP has no solution."""

    poses: list[np.ndarray]
    pairs: list[tuple[int, int]] = field(default_factory=list)
    contacts: list[Contact] = field(default_factory=list)
    jammed: bool = False
    z: np.ndarray | None = None

    @property
    def in_contact(self) -> bool:
        return bool(self.pairs)


def active_pairs(bodies: list[ModelBody], poses: list[np.ndarray], swept_target: list[np.ndarray],
                 hits: dict | None = None) -> list[tuple]:
    """Active pairs reachable from the target: start gap below 0.002 m, or (target pairs) overlap
    along the swept free motion. Contacts of a fixed body are not followed further. ``hits``, when
    given, receives ``{b: target pose at first contact}`` for the pairs only the sweep activates."""
    polys = [b.polygon(p) for b, p in zip(bodies, poses)]
    n = len(bodies)
    near = {}
    for a in range(n):
        for b in range(a + 1, n):
            if bodies[a].fixed and bodies[b].fixed:
                continue
            hit = g.polygon_distance(polys[a], polys[b]) < CONTACT_GAP
            if a == 0 and not hit:
                first = first_contact(bodies[0], swept_target, polys[b])
                if first is not None:
                    hit = True
                    if hits is not None:
                        hits[b] = first
            if hit:
                near.setdefault(a, []).append(b)
                near.setdefault(b, []).append(a)
    seen, stack, pairs = {0}, [0], set()
    while stack:
        a = stack.pop()
        for b in near.get(a, []):
            pairs.add((min(a, b), max(a, b)))
            if b not in seen and not bodies[b].fixed:
                seen.add(b)
                stack.append(b)
    return sorted(pairs)


def first_contact(body: ModelBody, path: list[np.ndarray], other: np.ndarray, iters: int = 30) -> np.ndarray | None:
    """Pose of ``body`` where its piecewise-linear ``path`` first touches polygon ``other`` (None: never)."""
    for p, q in zip(path, path[1:]):
        if g.polygon_distance(body.polygon(q), other) < 0.0:
            lo, hi = 0.0, 1.0
            for _ in range(iters):
                mid = 0.5 * (lo + hi)
                if g.polygon_distance(body.polygon(g.interpolate_pose(p, q, mid)), other) < 0.0:
                    hi = mid
                else:
                    lo = mid
            return g.interpolate_pose(p, q, lo)
    return None


def _swept_contacts(bodies, poses, b: int, hit_pose: np.ndarray, mu: float) -> list[Contact]:
    """Target-obstacle contacts found at the first-contact pose, carried back to the start: each point as a
    target-fixed point, its start gap = gap at first contact + the point's travel along the normal."""
    pts = g.contact_points(bodies[0].polygon(hit_pose), bodies[b].polygon(poses[b]))
    back = g.rot(poses[0][2]) @ g.rot(hit_pose[2]).T
    out = []
    for cp in pts:
        p0 = back @ (cp.point - hit_pose[:2]) + poses[0][:2]
        gap = cp.gap + float((cp.point - p0) @ cp.normal)
        out.append(Contact(b, 0, p0, cp.normal, np.array([-cp.normal[1], cp.normal[0]]), gap, mu))
    return out


def build_lcp(bodies, poses, contacts: list[Contact], v_pusher: np.ndarray, tau: float):
    """``(M, q, P, J)`` of the two-way contact LCP: ``z`` = ``(f_n, f_t+, f_t-, lambda)`` per contact,
    world forces ``F = P z`` (2 per contact), body twists ``A_b J_b F``."""
    nc = len(contacts)
    P = np.zeros((2 * nc, 4 * nc))
    H = np.zeros((4 * nc, 2 * nc))
    Lam = np.zeros((4 * nc, 4 * nc))
    c = np.zeros(2 * nc)
    q = np.zeros(4 * nc)
    J = {b: np.zeros((3, 2 * nc)) for b in range(len(bodies)) if not bodies[b].fixed}
    for k, ct in enumerate(contacts):
        N, T = ct.normal, ct.tangent
        P[2 * k:2 * k + 2, 4 * k:4 * k + 3] = np.stack([N, T, -T], axis=1)
        H[4 * k:4 * k + 3, 2 * k:2 * k + 2] = np.stack([N, T, -T])
        Lam[4 * k + 1, 4 * k + 3] = Lam[4 * k + 2, 4 * k + 3] = 1.0
        Lam[4 * k + 3, 4 * k:4 * k + 3] = [ct.mu, -1.0, -1.0]
        q[4 * k] = ct.gap / tau
        if ct.r == PUSHER:
            c[2 * k:2 * k + 2] = -v_pusher
        for b, sign in ((ct.i, 1.0), (ct.r, -1.0)):
            if b in J:
                r = ct.point - bodies[b].centroid_world(poses[b])
                J[b][:, 2 * k:2 * k + 2] += sign * np.array([[1.0, 0.0], [0.0, 1.0], [-r[1], r[0]]])
    W = np.zeros((2 * nc, 2 * nc))
    A = {b: bodies[b].s * np.diag([1.0, 1.0, 1.0 / bodies[b].c ** 2]) for b in J}
    for b, Jb in J.items():
        W += Jb.T @ A[b] @ Jb
    M = H @ W @ P + Lam
    q = q + H @ c
    return M, q, P, {b: A[b] @ J[b] for b in J}


def predict_step(bodies: list[ModelBody], poses: list, u: StepInput, mu_ps: float, mu_so: float,
                 tau: float) -> Prediction:
    """One step of the full two-way model from the recorded ``poses`` (index 0 = target)."""
    poses = [np.asarray(p, float) for p in poses]
    swept = free_motion(bodies[0], poses[0], u, tau)
    hits: dict = {}
    pairs = active_pairs(bodies, poses, swept, hits)
    if not any(0 in pr for pr in pairs):
        return Prediction([swept[-1], *poses[1:]], pairs)
    point, n, t = pusher_contact(bodies[0], poses[0], u)
    contacts = [Contact(0, PUSHER, point, n, t, 0.0, mu_ps)]
    for a, b in pairs:
        if a == 0 and b in hits:
            contacts += _swept_contacts(bodies, poses, b, hits[b], mu_so)
            continue
        for cp in g.contact_points(bodies[a].polygon(poses[a]), bodies[b].polygon(poses[b])):
            contacts.append(Contact(b, a, cp.point, cp.normal, np.array([-cp.normal[1], cp.normal[0]]), cp.gap, mu_so))
    M, q, P, AJ = build_lcp(bodies, poses, contacts, pusher_velocity(bodies[0], poses[0], u), tau)
    z = solve_lcp(M, q)
    if z is None:
        return Prediction(list(poses), pairs, contacts, jammed=True)
    F = P @ z
    out = list(poses)
    for b, AJb in AJ.items():
        out[b] = _advance(bodies[b], poses[b], AJb @ F, tau)
    target_poly = bodies[0].polygon(out[0])
    for b in range(1, len(bodies)):
        if bodies[b].fixed:
            continue
        depth, direction = g.min_penetration(target_poly, bodies[b].polygon(out[b]))
        if depth > 0.0:
            out[b] = out[b] + np.array([direction[0] * depth, direction[1] * depth, 0.0])
    return Prediction(out, pairs, contacts, z=z)


def pose_error(a, b) -> tuple[float, float]:
    """Position (m) and wrapped angle (rad) difference of two poses."""
    return float(math.hypot(a[0] - b[0], a[1] - b[1])), abs(g.wrap(a[2] - b[2]))
