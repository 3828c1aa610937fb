"""The object interaction model: how one plan step moves the target and the obstacles.

Implements docs/step_model.md steps 1-4 on a :class:`~ca3p_msgs_py.scene.Scene`:

1. free motion of the target (:meth:`PushedBody.rollout_path`, 5 explicit Euler sub-steps);
2. active contacts: target-obstacle pairs closer than 2 mm at the start or overlapping along the swept
   free motion, then obstacle-obstacle pairs along the chain of pushed boxes (vertex-edge: one point,
   edge-edge: the two ends of the clipped segment);
3. the quasi-static LCP over all contacts (:mod:`ca3p_planner.contact_lcp`), two-way (CA3P: the target
   is unknown, the pusher's velocity prescribed) or one-way (CA3P-s: the target keeps its free motion);
4. obstacles left overlapping the target are pushed out along the minimum translation, then the step is
   rejected on a fixed contact, a rod collision, an overlap between bodies, the target or rod leaving the
   workspace, or a moved obstacle leaving its bounds (the table; the workspace too where the scene says so).

Poses are scene body-frame poses ``(x, y, theta)`` in ``world`` (m, rad); obstacle arrays follow the
scene's obstacle order (fixed obstacles included; they never move).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ca3p_msgs_py.mechanics import ROD_RADIUS, STEP_TIME, SUBSTEPS, PushedBody
from ca3p_msgs_py.scene import FIXED, Scene
from ca3p_msgs_py.tabletop import active_tabletop
from ca3p_msgs_py.tolerances import BODY_OVERLAP, FIXED_OVERLAP, ROD_OVERLAP

from . import collision as col
from .contact_lcp import Contact
from .kernels import interaction_checks as kic
from .kernels import interaction_step as kis
from .kernels.lcp import METHODS

#: A pair is in contact at the start of a step below this gap (m).
TOUCH_GAP = 0.002
#: Penetration tolerated into fixed bodies (any body) and by the rod (any obstacle), m: touching is allowed.
FIXED_TOLERANCE, ROD_TOLERANCE = FIXED_OVERLAP, ROD_OVERLAP
#: Largest overlap tolerated between two bodies that may both move, after a step (m).
OVERLAP_TOLERANCE = BODY_OVERLAP
#: An LCP whose residual stays above this is a failed step.
LCP_TOLERANCE = 1e-8


@dataclass
class StepOutcome:
    """The result of one step. ``reason`` is ``None`` when ``ok``, else one of ``'fixed_contact'``,
    ``'rod_collision'``, ``'overlap'``, ``'workspace'``, ``'contact_offset'`` (the contact left the
    face's allowed range), ``'obstacle_bounds'`` (a moved obstacle's footprint left the table, or the workspace
    where the scene keeps obstacles inside), ``'lcp_failed'`` (no LCP solution; ``'fixed_contact'`` when a fixed
    body takes part: a jam). Poses are the predicted ones even for a rejected step (the free motion after a jam).
    ``n_contacts`` counts body-body contact points (not the pusher) in the LCP; ``target_contacted``
    is True when a target-obstacle pair was active. ``contact_arrays`` holds the LCP's contacts as the step
    kernel returns them (body ids ``a``, ``b`` (nc,), world ``points`` and ``normals`` (nc, 2), ``gaps`` (nc,)
    m, ``mu`` (nc,)); :attr:`contacts` builds their :class:`~ca3p_planner.contact_lcp.Contact` objects."""

    ok: bool
    reason: str | None
    target_pose: np.ndarray
    contact_offset: float
    obstacle_poses: np.ndarray
    moved: np.ndarray
    n_contacts: int
    target_contacted: bool
    lcp_residual: float = 0.0
    lcp_method: str | None = None
    contact_arrays: tuple = ()
    pusher_force: np.ndarray | None = None  # two-way LCP: the rod's force (f_n, f_t) on the target, m/s

    @property
    def contacts(self) -> list[Contact]:
        """The LCP's contacts (empty without one), the pusher's first in a two-way step."""
        if not self.contact_arrays:
            return []
        a, b, points, normals, gaps, mu = self.contact_arrays
        return [Contact(int(a[k]), int(b[k]), points[k], normals[k], float(gaps[k]), float(mu[k]))
                for k in range(len(a))]


class InteractionModel:
    """Step model of a scene (docs/step_model.md). ``two_way=False`` gives the CA3P-s coupling."""

    def __init__(self, scene: Scene, two_way: bool = True, obstacle_bounds=None):
        """Obstacle-obstacle pairs are active by their gap at the start of a step only, as in the spec and the
        validator. The kernels' arrays (:mod:`ca3p_planner.kernels.interaction_checks`) are built here, once.
        ``obstacle_bounds`` ``(x_min, x_max, y_min, y_max)`` (m): a step that takes a movable obstacle's footprint
        out of it is rejected (``'obstacle_bounds'``); default the active tabletop's
        (:meth:`ca3p_msgs_py.tabletop.Tabletop.obstacle_bounds`; a planning problem carries it)."""
        self.scene = scene
        self.two_way = bool(two_way)
        mt = scene.target.mass
        self.mu_ps = float(scene.friction.pusher_slider)
        self.mu_so = float(scene.friction.slider_obstacle)
        self.target = PushedBody.from_body(scene.target, mt, self.mu_ps)
        self.obstacles = [PushedBody.from_body(o, mt, self.mu_ps) for o in scene.obstacles]
        self.obstacle_names: list[str] = [o.name for o in scene.obstacles]
        self.fixed = np.array([o.kind == FIXED for o in scene.obstacles], bool)
        m = len(scene.obstacles)
        t = self.target
        self._tverts = _c(scene.target.shape.vertices)
        self._tcentroid = _c(t.centroid)
        self._tradius = float(scene.target.shape.radius)
        self._faces = _c(np.column_stack([[f.midpoint for f in t.faces], [f.tangent for f in t.faces],
                                          [t.offset_limit(f.index) for f in t.faces]]))
        self._tA = _c(t.A)
        self._scale, self._c2 = float(t.scale), float(t.c**2)
        self._verts = _c(col.pad_polygons([o.shape.vertices for o in scene.obstacles]) if m else np.zeros((0, 3, 2)))
        self._centroids = _c(np.array([o.shape.centroid for o in scene.obstacles]).reshape(m, 2))
        self._radii = _c(np.array([o.shape.radius for o in scene.obstacles]).reshape(m))
        self._fixed = self.fixed.astype(np.int64)
        self._obs_A = _c(np.array([o.A for o in self.obstacles]).reshape(m, 3, 3))
        self._limits = tuple(float(v) for v in (*scene.workspace_x, *scene.workspace_y))
        bounds = active_tabletop().obstacle_bounds(scene) if obstacle_bounds is None else obstacle_bounds
        self.obstacle_bounds = _c(np.array(bounds, float).reshape(4))
        tolerances = {"touch_gap": TOUCH_GAP, "fixed": FIXED_TOLERANCE, "rod": ROD_TOLERANCE,
                      "overlap": OVERLAP_TOLERANCE, "lcp": LCP_TOLERANCE}
        self._tolerances = tuple(float(tolerances[name]) for name in kis.TOLERANCE_NAMES)
        self._m, self._n_faces = m, t.n_faces
        mid, tan, _, _, _, inv_c2 = t.kernel_body
        self._rollout_body = (mid, tan, inv_c2)  # the target as the step kernel's free-motion rollout takes it

    def initial_obstacle_poses(self) -> np.ndarray:
        """Scene obstacle poses (M, 3)."""
        return np.array([o.pose for o in self.scene.obstacles], float).reshape(-1, 3)

    def _check_inputs(self, target_pose, obstacle_poses, face=None):
        """``(target_pose (3,), obstacle_poses (M, 3))`` as the kernels take them, after checking them (one
        finiteness test over both: the search calls this for every step)."""
        tp = _c(target_pose)
        op = _c(obstacle_poses) if self._m else _NO_POSES
        if tp.shape != (3,):
            raise ValueError(f"target_pose must be 3 finite numbers (x, y, theta), got {target_pose!r}")
        if op.size != 3 * self._m:
            raise ValueError(f"obstacle_poses must be ({self._m}, 3) finite numbers")
        op = op.reshape(self._m, 3)
        if not math.isfinite(tp.sum() + op.sum()):
            if not np.isfinite(tp).all():
                raise ValueError(f"target_pose must be 3 finite numbers (x, y, theta), got {target_pose!r}")
            if not np.isfinite(op).all():
                raise ValueError(f"obstacle_poses must be ({self._m}, 3) finite numbers")
        if face is not None and not (0 <= face < self._n_faces):
            raise ValueError(f"face must be in 0..{self._n_faces - 1}, got {face!r}")
        return tp, op

    # -- public predicates -----------------------------------------------------------------------
    def target_touches_obstacle(self, target_pose, obstacle_poses, gap: float = TOUCH_GAP) -> bool:
        """True when the target is closer than ``gap`` (m) to any obstacle (face switches need False)."""
        tp, op = self._check_inputs(target_pose, obstacle_poses)
        return bool(kic.target_touches(tp, op, self._tverts, self._tcentroid, self._tradius, self._verts,
                                       self._centroids, self._radii, float(gap)))

    def rod_fits(self, target_pose, obstacle_poses, face, s, approach: float = 0.0) -> bool:
        """True when the rod disc at ``(face, s)`` overlaps no obstacle and lies inside the workspace, and so does
        the disc ``approach`` m further out along the face's outward normal (where the rod comes down before it
        closes in on a new face)."""
        return bool(self.rods_fit(target_pose, obstacle_poses, [face], s, approach)[0])

    def rods_fit(self, target_pose, obstacle_poses, faces, s: float = 0.0, approach: float = 0.0) -> np.ndarray:
        """:meth:`rod_fits` on each of ``faces`` (the same offset ``s`` on each), in one batch: boolean ``(F,)``."""
        tp, op = self._check_inputs(target_pose, obstacle_poses)
        faces = np.array([int(f) for f in faces], np.int64)
        if np.any((faces < 0) | (faces >= self.target.n_faces)):
            raise ValueError(f"faces must be in 0..{self.target.n_faces - 1}, got {faces.tolist()!r}")
        return kic.rods_fit(tp, op, self._tcentroid, self._faces, self._verts, self._centroids, self._radii,
                            self._limits, float(ROD_RADIUS), float(ROD_TOLERANCE), faces, float(s), float(approach))

    def target_pose_valid(self, target_pose, obstacle_poses) -> str | None:
        """Why the target cannot be at ``target_pose`` (``'workspace'``, ``'fixed_contact'``, ``'overlap'``)."""
        tp, op = self._check_inputs(target_pose, obstacle_poses)
        return kic.REASONS[kic.target_pose_check(tp, op, self._tverts, self._tcentroid, self._tradius, self._verts,
                                                 self._centroids, self._radii, self._fixed, self._limits,
                                                 float(FIXED_TOLERANCE), float(OVERLAP_TOLERANCE))]

    # -- the step --------------------------------------------------------------------------------
    def step(self, target_pose, obstacle_poses, face, s, f_n, f_t, slide_rate, dt: float = STEP_TIME) -> StepOutcome:
        """Apply the input ``(face, s, f_n, f_t, slide_rate)`` for ``dt`` (s) from the given poses.

        ``s`` contact offset (m), ``f_n``, ``f_t`` normalised forces (m/s), ``slide_rate`` (m/s), as in
        :mod:`ca3p_msgs_py.mechanics`. Without an active contact the outcome is exactly the free motion
        :meth:`PushedBody.rollout`. One :func:`~ca3p_planner.kernels.interaction_step.step` call, the free
        motion's rollout included.
        """
        face, s, f_n, f_t, slide_rate, dt = int(face), float(s), float(f_n), float(f_t), float(slide_rate), float(dt)
        tp, op = self._check_inputs(target_pose, obstacle_poses, face)
        (reason, target, new_s, new_op, moved, n_contacts, touched, residual, method, force, has_force,
         *contacts) = kis.step(tp, op, face, s, f_n, f_t, slide_rate, dt, SUBSTEPS, self.two_way, self._tverts,
                               self._tcentroid, self._tradius, self._faces, self._tA, self._scale, self._c2,
                               self._verts, self._centroids, self._radii, self._fixed, self._obs_A, self._limits,
                               self.obstacle_bounds, self.mu_ps, self.mu_so, float(ROD_RADIUS), self._tolerances,
                               *self._rollout_body)
        return StepOutcome(reason == kic.REASON_OK, kic.REASONS[reason], target, new_s, new_op, moved, n_contacts,
                           touched, residual, METHODS[method] if method >= 0 else None,
                           tuple(contacts) if len(contacts[0]) else (), force if has_force else None)


#: The obstacle poses of a scene without obstacles.
_NO_POSES = np.zeros((0, 3))


def _c(x) -> np.ndarray:
    """``x`` as the kernels take it: a C-contiguous, writeable float64 array."""
    return np.require(x, np.float64, "CW")
