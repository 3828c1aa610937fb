"""Pushing reachable sets (paper Sec. II-B) and the vectorised nearest-neighbour query.

For a node (pose ``(x, y, theta)`` in world, current face and contact offset ``s``) the one-step
reachable set of face ``i`` is approximated by the convex cone spanned from the node by the end poses
of one step (``tau = 0.05 s``) at full normal force ``F_MAX`` with the tangential force at a fixed
set of friction-cone ratios ``f_t / f_n`` (sticking, ``slide_rate = 0``), plus two sliding inputs
with the force on the cone edge and the contact sliding towards that edge's side (docs/step_model.md:
``f_t = mu f_n sign(slide_rate)``). Scaling the force down (``0 <= alpha <= 1``) traces each ray from
the node, so the set is the union of rays ``node + alpha * delta_k``. On the node's current face the
contact starts at the node's offset; on every other face at the face midpoint (a face switch).

The metric is weighted Euclidean on ``(x, y, theta)`` with weights :data:`METRIC_WEIGHTS`, the angle
difference wrapped to ``[-pi, pi)``. The nearest query projects the sample onto every ray of every
face of every node at once (one kernel call, :mod:`ca3p_planner.kernels.reachable`); only the chosen face is
refined with a finer ratio set.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from ca3p_msgs_py.arrays import flat_batch, kernel_array
from ca3p_msgs_py.mechanics import F_MAX, ROD_RADIUS, SLIDE_RATE_MAX, STEP_TIME, SUBSTEPS, PushedBody

from .kernels import reachable as kernels
from .problem import METRIC_WEIGHTS

#: Friction-cone ratios ``f_t / (mu f_n)`` of the sticking samples of the coarse query.
COARSE_RATIOS = np.linspace(-1.0, 1.0, 7)
#: Finer ratios used to refine the chosen face.
FINE_RATIOS = np.linspace(-1.0, 1.0, 15)
#: A sample whose nearest ray point needs less than this force scale is already covered: skipped.
MIN_ALPHA = 0.3
#: Smallest force scale of an extension (short steps waste nodes).
MIN_STEP_ALPHA = 0.5


@dataclass(frozen=True)
class Push:
    """One step's input: face, contact offset at its start ``s0`` (m), ``f_n``, ``f_t`` (m/s), ``slide_rate`` (m/s)."""

    face: int
    s0: float
    f_n: float
    f_t: float
    slide_rate: float


class NearestPoint(NamedTuple):
    """The nearest ray point of a :meth:`ReachableSets.project` query: the ray's node, face and sample, the force
    scale ``alpha`` (0..1) that reaches it, and its weighted squared distance ``d2`` to the sample (inf: none)."""

    node: int
    face: int
    sample: int
    alpha: float
    d2: float


#: :meth:`ReachableSets.project`'s answer when every ray is masked.
NO_NEAREST_POINT = NearestPoint(0, 0, 0, 0.0, np.inf)


def wrapped_diff(q, p):
    """``q - p`` over the last axis of ``(..., 3)`` poses with the angle wrapped to [-pi, pi)."""
    d = np.asarray(q, float) - np.asarray(p, float)
    d[..., 2] = (d[..., 2] + np.pi) % (2.0 * np.pi) - np.pi
    return d


class ReachableSets:
    """Reachable-set vertices of nodes and projections onto them for one pushed target body."""

    def __init__(self, body: PushedBody, tau: float = STEP_TIME):
        self.body = body
        self.tau = float(tau)
        self.mu = body.mu
        self.n_faces = body.n_faces
        # samples: (ratio of mu, slide sign); sticking ones first, then the two sliding ones
        ratios = list(COARSE_RATIOS) + [1.0, -1.0]
        slides = [0.0] * len(COARSE_RATIOS) + [1.0, -1.0]
        self.sample_ratio = np.array(ratios)
        self.sample_slide = np.array(slides)
        self.n_samples = len(ratios)
        self.w2 = kernel_array(METRIC_WEIGHTS**2)
        self._sliding = self.sample_slide != 0
        self._faces = np.arange(self.n_faces)
        self._limit = np.array([body.offset_limit(f) for f in range(self.n_faces)])
        self._body = body.kernel_body
        self._fine = (FINE_RATIOS.copy(), np.zeros_like(FINE_RATIOS), np.zeros(len(FINE_RATIOS), np.int64))
        self._one_face = np.zeros(1, np.int64)

    # -- per node --------------------------------------------------------------------------------
    def start_offsets(self, face: int, s: float) -> np.ndarray:
        """Contact offset at the start of a step on every face (m): ``s`` on ``face``, 0 elsewhere."""
        s0 = np.zeros(self.n_faces)
        s0[face] = s
        return s0

    def slide_rates(self, faces, s0, sign):
        """Largest slide rate (m/s) of sign ``sign`` that keeps the contact within its face over one step."""
        lim = self._limit[faces] - 1e-6
        up = np.clip((lim - s0) / self.tau, 0.0, SLIDE_RATE_MAX)
        down = np.clip((lim + s0) / self.tau, 0.0, SLIDE_RATE_MAX)
        return np.where(sign > 0, up, np.where(sign < 0, -down, 0.0))

    def end_poses(self, pose, faces, s0, ratios, slides, scale=1.0):
        """End poses of one step from ``pose``: ``faces``, ``s0``, ``ratios``, ``slides`` broadcast to one shape
        ``S``; returns the end poses ``S + (3,)`` and ``f_n`` (scalar), ``f_t``, ``rate`` (``S``). One kernel call
        (:func:`ca3p_planner.kernels.reachable.end_poses`)."""
        shape = np.broadcast_shapes(np.shape(faces), np.shape(s0), np.shape(ratios), np.shape(slides))
        end, inputs = self._end_poses(kernel_array(pose), flat_batch(faces, shape, dtype=np.int64),
                                      flat_batch(s0, shape), flat_batch(ratios, shape), flat_batch(slides, shape),
                                      scale)
        return (end.reshape(shape + (3,)), F_MAX * float(scale), inputs[:, 2].reshape(shape),
                inputs[:, 3].reshape(shape))

    def _end_poses(self, pose, faces, s0, ratios, slides, scale: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`end_poses` of flat kernel arrays ``(N,)``: the end poses ``(N, 3)`` and inputs ``(N, 4)``."""
        return kernels.end_poses(pose, faces, s0, ratios, slides, float(scale), self.mu, self._limit, self.tau, F_MAX,
                                 SLIDE_RATE_MAX, *self._body, SUBSTEPS)

    def vertices(self, pose, face: int, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The node's reachable-set vertices: pose changes ``(F, K, 3)`` (angle wrapped), end poses
        ``(F, K, 3)`` and the rod axis at the end of each step ``(F, K, 2)`` (world, m). One kernel call."""
        return kernels.vertices(kernel_array(pose), int(face), float(s), self.sample_ratio, self.sample_slide, self.mu,
                                self._limit, self.tau, F_MAX, SLIDE_RATE_MAX, *self._body, SUBSTEPS, ROD_RADIUS)

    # -- queries ---------------------------------------------------------------------------------
    def ray_norms(self, reach) -> np.ndarray:
        """Weighted squared length of every ray, ``(..., F, K)`` for ``reach (..., F, K, 3)``: the denominator
        of :meth:`project`, which a tree stores per node (a node's rays never change)."""
        return np.einsum("...c,...c,c->...", reach, reach, self.w2) + 1e-18

    def project(self, q, poses, reach, ray_ok, current_face=None, switch_penalty: float = 0.0,
                slide_penalty: float = 1e-6, norms=None) -> NearestPoint:
        """Project sample ``q`` onto the rays of ``n`` nodes: ``poses (n, 3)``, ``reach (n, F, K, 3)``.

        ``ray_ok (n, F, K)`` masks the rays out of bounds; ``norms (n, F, K)`` is :meth:`ray_norms` of
        ``reach`` when the caller has it. Returns the :class:`NearestPoint` (weighted metric);
        :data:`NO_NEAREST_POINT` (``alpha`` 0, ``d2`` inf) when every ray is masked.
        Ranking adds ``switch_penalty`` (m) to the distance on faces other than ``current_face (n,)`` and
        ``slide_penalty`` (m) on sliding samples, so that sticking pushes on the same face win ties.
        """
        n = len(poses)
        use_switch = current_face is not None and bool(switch_penalty)
        found, node, face, sample, alpha, d2 = kernels.project(
            kernel_array(q), kernel_array(poses), kernel_array(reach),
            kernel_array(self.ray_norms(reach) if norms is None else norms),
            kernel_array(ray_ok, reach.shape[:-1], np.bool_),
            flat_batch(0 if current_face is None else current_face, (n,), dtype=np.int64), use_switch,
            float(switch_penalty), float(slide_penalty), self._sliding, self.w2)
        return NearestPoint(int(node), int(face), int(sample), float(alpha), float(d2)) if found else NO_NEAREST_POINT

    def refine(self, q, pose, face: int, s0: float, sample: int) -> tuple[Push, np.ndarray, float]:
        """Best input on one face towards ``q``: fine sticking ratios, or the chosen sliding sample.

        Returns the :class:`Push`, its predicted end pose and the predicted weighted squared distance.
        """
        pose = kernel_array(pose)
        if self.sample_slide[sample] != 0:
            ratios, slides, faces = self.sample_ratio[sample: sample + 1], self.sample_slide[sample: sample + 1], \
                self._one_face
        else:
            ratios, slides, faces = self._fine
        faces = faces + face
        s0 = np.full(len(faces), float(s0))
        end, _ = self._end_poses(pose, faces, s0, ratios, slides, 1.0)
        q = kernel_array(q)
        j, a = kernels.best_scale(q, pose, end, self.w2, MIN_STEP_ALPHA)
        end, inputs = self._end_poses(pose, faces[j: j + 1], s0[j: j + 1], ratios[j: j + 1], slides[j: j + 1], a)
        end = end[0]
        push = Push(face, float(s0[0]), F_MAX * float(a), float(inputs[0, 2]), float(inputs[0, 3]))
        return push, end, float(kernels.residual(q, kernel_array(end), self.w2))
