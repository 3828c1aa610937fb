"""The compiled contact LCP (:mod:`ca3p_planner.kernels.contact_lcp` through :mod:`ca3p_planner.contact_lcp`), the
fused step (:mod:`ca3p_planner.kernels.interaction_step`) and the predicates
(:mod:`ca3p_planner.kernels.interaction_checks`) through :class:`~ca3p_planner.interaction.InteractionModel`, against
the numpy code they replace (``tests/ca3p_planner/reference/``): every field of
:class:`~ca3p_planner.interaction.StepOutcome` on paper scenes at random poses and inputs, free steps, one
contact, chains of 2-3 boxes, fixed jams, one-way coupling, workspace exits, offsets off the face, push-out."""

import math
import os
import sys
from collections import Counter

import numpy as np
import pytest
from ca3p_msgs_py.scene import FIXED, MOVABLE, TARGET, Body, Friction, Goal, Scene, Shape, Tolerance
from ca3p_msgs_py.scene_io import load_scene
from ca3p_planner.interaction import InteractionModel

from ca3p_planner import contact_lcp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "reference"))
import contact_lcp as ref_contact_lcp  # noqa: E402  (the numpy references)
import interaction as ref_interaction  # noqa: E402

TOL = 1e-12


def _random_contacts(rng):
    """A random LCP of the step model: pusher, target, movable and fixed bodies, 1-6 contacts."""
    bodies = {contact_lcp.TARGET: contact_lcp.BodyState(rng.normal(size=2) * 0.1, A=np.diag([1.0, 1.0, 1 / 0.04**2]))}
    if rng.random() < 0.7:
        bodies[contact_lcp.PUSHER] = contact_lcp.BodyState(rng.normal(size=2) * 0.1, twist=rng.normal(size=3) * 0.05)
    else:  # one-way: the target is prescribed
        bodies[contact_lcp.TARGET] = contact_lcp.BodyState(bodies[0].centre, twist=rng.normal(size=3) * 0.05)
    for i in range(1, int(rng.integers(1, 4)) + 1):
        if rng.random() < 0.3:
            bodies[i] = contact_lcp.BodyState(rng.normal(size=2) * 0.1, twist=np.zeros(3))
        else:
            bodies[i] = contact_lcp.BodyState(rng.normal(size=2) * 0.1, A=rng.uniform(0.5, 2) * np.diag([1, 1, 900.0]))
    ids = sorted(bodies)
    contacts = []
    for _ in range(int(rng.integers(1, 7))):
        a, b = rng.choice(ids, 2, replace=False)
        ang = rng.uniform(-math.pi, math.pi)
        normal = np.array([math.cos(ang), math.sin(ang)])
        gap = float(rng.choice([0.0, rng.uniform(-0.002, 0.002)]))
        point, mu = rng.normal(size=2) * 0.1, float(rng.uniform(0, 0.6))
        contacts.append(contact_lcp.Contact(int(a), int(b), point, normal, gap, mu))
    return contacts, bodies


def test_contact_lcp_matches_reference():
    rng = np.random.default_rng(21)
    methods = Counter()
    for _ in range(300):
        contacts, bodies = _random_contacts(rng)
        got = contact_lcp.build_lcp(contacts, bodies, 0.05)
        want = ref_contact_lcp.build_lcp(contacts, bodies, 0.05)
        for g, w in zip(got, want):
            np.testing.assert_allclose(np.asarray(g, float), np.asarray(w, float), rtol=0, atol=TOL)
        sol = contact_lcp.solve_contacts(contacts, bodies, 0.05)
        ref = ref_contact_lcp.solve_contacts(contacts, bodies, 0.05)
        methods[ref.result.method] += 1
        assert sol.result.method == ref.result.method
        assert sorted(sol.twists) == sorted(ref.twists)
        if ref.result.residual < 1e-10:  # solved: the motion is unique
            assert sol.result.residual < 1e-10
            for k in ref.twists:
                np.testing.assert_allclose(sol.twists[k], ref.twists[k], rtol=0, atol=1e-9)
            np.testing.assert_allclose(sol.v_rel, ref.v_rel, rtol=0, atol=1e-9)
        else:
            assert sol.result.residual >= 1e-10
    assert {"trivial", "fb_newton", "infeasible"} <= set(methods), methods


def _box_scene(obstacles, mu=0.3):
    target = Body("target", TARGET, Shape.box(0.07, 0.12), (0.25, 0.1, 0.0), 1, 0.05, 1.0)
    obs = tuple(Body(f"box_{i}", kind, Shape.box(*size), pose, i + 2, 0.05, 1.0)
                for i, (size, pose, kind) in enumerate(obstacles))
    tol = Tolerance(0.005, 0.05)
    goal = Goal((0.25, 0.45, 0.0), tol, tol)
    return Scene("t", (0.0, 0.5), (0.0, 0.5), Friction(mu, mu, mu), 0.05, target, goal, obs)


def _hand_scenes():
    """A chain of three boxes ahead of the target, a movable box jammed on a fixed one, a fixed box touching."""
    x = 0.25 + 0.035
    chain = [((0.05, 0.05), (x + 0.0255, 0.1, 0.0), MOVABLE), ((0.05, 0.05), (x + 0.0765, 0.11, 0.0), MOVABLE),
             ((0.04, 0.06), (x + 0.1225, 0.1, 0.3), MOVABLE)]
    jam = [((0.05, 0.05), (x + 0.0255, 0.1, 0.0), MOVABLE), ((0.05, 0.2), (x + 0.076, 0.1, 0.0), FIXED)]
    wall = [((0.05, 0.2), (x + 0.0251, 0.1, 0.0), FIXED), ((0.05, 0.05), (0.25, 0.1 - 0.0855, 0.0), MOVABLE)]
    return [_box_scene(chain), _box_scene(jam), _box_scene(wall)]


def _cases(scene, rng, count):
    """Random step inputs from poses near the obstacles (most steps touch one) and from the scene's start."""
    model = InteractionModel(scene)
    op0 = model.initial_obstacle_poses()
    mu = model.mu_ps
    for i in range(count):
        op = op0.copy()
        if i % 4 == 0 or not len(op):
            tp = np.array(scene.target.pose, float) + np.r_[rng.normal(size=2) * 0.005, rng.normal() * 0.1]
        else:
            j = int(rng.integers(len(op)))
            centre = scene.obstacles[j].shape.centroid + op[j, :2]
            ang = rng.uniform(-math.pi, math.pi)
            reach = (model._tradius + model._radii[j]) * rng.uniform(0.55, 1.05)
            yaw = rng.uniform(-math.pi, math.pi)
            tp = np.array([centre[0] + reach * math.cos(ang), centre[1] + reach * math.sin(ang), yaw])
            if rng.random() < 0.3:
                op[:, :2] += rng.normal(size=(len(op), 2)) * 0.003
        face = int(rng.integers(model.target.n_faces))
        s = rng.uniform(-1, 1) * model.target.offset_limit(face)
        f_n = rng.uniform(0.02, 0.3)
        f_t = rng.uniform(-mu, mu) * f_n
        yield tp, op, face, s, f_n, f_t, float(rng.choice([0.0, rng.uniform(-0.1, 0.1)]))


def _same_outcome(got, want):
    """Every field; poses to 1e-12, or after an LCP to 1e-10 or ten times its residual: its solution is exact to
    the solver's tolerance only (1e-10), and numba's LAPACK (scipy's OpenBLAS) rounds ``gesv`` differently from
    numpy's in the last bit."""
    assert (got.ok, got.reason) == (want.ok, want.reason)
    solved = max(got.lcp_residual, want.lcp_residual) < 1e-10
    failed = min(got.lcp_residual, want.lcp_residual) > 1e-8  # no solution (a jam): any candidate is as bad
    # at the edge of Newton's tolerance the last bit decides whether Newton or its fallback answers
    assert got.lcp_method == want.lcp_method or solved or failed
    assert (got.n_contacts, got.target_contacted) == (want.n_contacts, want.target_contacted)
    # after an LCP the poses are exact to the solver's tolerance: their error grows with the residual
    tol = TOL if want.lcp_method is None else max(1e-10, 10 * max(got.lcp_residual, want.lcp_residual))
    if failed:  # a rejected step: the free motion, no obstacle moves
        tol = TOL
    np.testing.assert_allclose(got.target_pose, want.target_pose, rtol=0, atol=tol)
    assert got.contact_offset == pytest.approx(want.contact_offset, rel=0, abs=tol)
    np.testing.assert_allclose(got.obstacle_poses, want.obstacle_poses, rtol=0, atol=tol)
    np.testing.assert_array_equal(got.moved, want.moved)
    if want.lcp_residual < 1e-10:  # solved: below the solver's tolerance the residual is round-off
        assert got.lcp_residual < 1e-10
    elif not failed:  # (a failed LCP's residual is the best of candidates found along round-off-dependent paths)
        assert got.lcp_residual == pytest.approx(want.lcp_residual, rel=1e-6)
    assert len(got.contacts) == len(want.contacts)
    for c, d in zip(got.contacts, want.contacts):
        assert (c.a, c.b, c.mu) == (d.a, d.b, d.mu)
        np.testing.assert_allclose(np.r_[c.point, c.normal, c.gap], np.r_[d.point, d.normal, d.gap], rtol=0, atol=TOL)
    assert (got.pusher_force is None) == (want.pusher_force is None)
    if want.pusher_force is not None and want.lcp_residual < 1e-8:  # unsolved: the forces are meaningless
        np.testing.assert_allclose(got.pusher_force, want.pusher_force, rtol=0, atol=1e-9)


SCENES = ["paper_scene0", "paper_scene1", "paper_scene2", "paper_scene3", "paper_scene4"]


@pytest.mark.parametrize("two_way", [True, False])
def test_steps_match_reference_on_paper_and_hand_scenes(two_way):
    rng = np.random.default_rng(5 if two_way else 6)
    reasons, chains, methods_apart, steps = Counter(), 0, 0, 0
    for scene in [*(load_scene(n) for n in SCENES), *_hand_scenes()]:
        model = InteractionModel(scene, two_way)
        ref = ref_interaction.InteractionModel(scene, two_way)
        for args in _cases(scene, rng, 60):
            got, want = model.step(*args), ref.step(*args)
            _same_outcome(got, want)
            steps += 1
            methods_apart += got.lcp_method != want.lcp_method
            reasons[want.reason] += 1
            chains += any(c.a > 0 for c in want.contacts)
    assert methods_apart <= 0.02 * steps
    assert chains and {None, "fixed_contact", "overlap", "rod_collision"} <= set(reasons), reasons


def test_predicates_match_reference():
    rng = np.random.default_rng(8)
    seen = Counter()
    for scene in [*(load_scene(n) for n in SCENES), *_hand_scenes(), *_edge_scenes()]:
        model, ref = InteractionModel(scene), ref_interaction.InteractionModel(scene)
        for tp, op, _, s, *_ in _edge_cases(scene, rng, 30):
            touching, why = ref.target_touches_obstacle(tp, op), ref.target_pose_valid(tp, op)
            assert model.target_touches_obstacle(tp, op) == touching
            assert model.target_pose_valid(tp, op) == why
            for approach in (0.0, 0.01):
                fit = ref.rods_fit(tp, op, range(model.target.n_faces), s, approach)
                np.testing.assert_array_equal(model.rods_fit(tp, op, range(model.target.n_faces), s, approach), fit)
                seen[("fit", approach)] += int(fit.sum())
            seen[touching] += 1
            seen[why] += 1
    assert {True, False, None, "workspace", "fixed_contact", "overlap"} <= set(seen), seen
    assert 0 < seen[("fit", 0.01)] < seen[("fit", 0.0)], seen


def _edge_scenes():
    """A movable box overlapping the target's side by 1 mm (push-out), a chain of two boxes into a fixed wall, a
    box in a corner of the workspace."""
    x = 0.25 + 0.035
    side = [((0.05, 0.05), (0.25 - 0.035 - 0.0249, 0.1, 0.0), MOVABLE), ((0.04, 0.04), (x + 0.0205, 0.1, 0.0), MOVABLE)]
    chain = [((0.05, 0.05), (x + 0.0255, 0.1, 0.0), MOVABLE), ((0.05, 0.05), (x + 0.0765, 0.1, 0.0), MOVABLE),
             ((0.04, 0.3), (x + 0.1215, 0.1, 0.0), FIXED)]
    corner = [((0.05, 0.05), (0.47, 0.03, 0.2), MOVABLE)]
    return [_box_scene(side), _box_scene(chain), _box_scene(corner)]


def _edge_cases(scene, rng, count):
    """:func:`_cases` moved towards the workspace's edges and to the ends of the faces, with fast sliding."""
    model = InteractionModel(scene)
    (xlo, xhi), (ylo, yhi) = scene.workspace_x, scene.workspace_y
    for i, (tp, op, face, s, f_n, f_t, rate) in enumerate(_cases(scene, rng, count)):
        if i % 3 == 0:  # beside an edge of the workspace
            tp = tp.copy()
            tp[0] = rng.choice([xlo, xhi]) + rng.choice([1.0, -1.0]) * rng.uniform(0.03, 0.07)
            tp[1] = min(max(tp[1], ylo + 0.03), yhi - 0.03)
        if i % 3 == 1:  # at the end of the face, sliding on
            limit = model.target.offset_limit(face)
            sign = float(rng.choice([1.0, -1.0]))
            s, rate = sign * limit * rng.uniform(0.98, 1.0), sign * rng.uniform(0.05, 0.15)
        yield tp, op, face, s, f_n, f_t, rate


@pytest.mark.parametrize("two_way", [True, False])
def test_fused_step_edge_cases_match_reference(two_way, monkeypatch):
    """Workspace exits, offsets off the face, push-out along the MTV, chains into fixed walls, in one kernel."""
    pushes = []
    penetration = ref_interaction.col.sat_penetration

    def counted(p, q):
        pushes.append(len(q))
        return penetration(p, q)

    monkeypatch.setattr(ref_interaction.col, "sat_penetration", counted)
    rng = np.random.default_rng(11 if two_way else 12)
    reasons, longest_chain = Counter(), 0
    for scene in [*_edge_scenes(), *_hand_scenes(), load_scene("paper_scene1")]:
        model = InteractionModel(scene, two_way)
        ref = ref_interaction.InteractionModel(scene, two_way)
        for args in _edge_cases(scene, rng, 90):
            got, want = model.step(*args), ref.step(*args)
            _same_outcome(got, want)
            reasons[want.reason] += 1
            longest_chain = max(longest_chain, sum(c.a > 0 for c in want.contacts))
    assert {None, "fixed_contact", "overlap", "rod_collision", "workspace", "contact_offset"} <= set(reasons), reasons
    assert pushes and longest_chain >= 3, (len(pushes), longest_chain)


def test_step_outcome_contacts_are_built_from_the_arrays():
    scene = _hand_scenes()[0]
    model = InteractionModel(scene)
    tp, op = np.array(scene.target.pose, float), model.initial_obstacle_poses()
    out = model.step(tp, op, 2, 0.0, 0.2, 0.0, 0.0)  # face 2: the -x face, pushing +x into the chain
    assert out.lcp_method is not None and out.contacts[0].a == contact_lcp.PUSHER
    a, b, points, normals, gaps, mu = out.contact_arrays
    assert [(c.a, c.b) for c in out.contacts] == list(zip(a.tolist(), b.tolist()))
    assert out.n_contacts == len(out.contacts) - 1 and out.target_contacted
    lone = InteractionModel(_edge_scenes()[2])  # its one box is far from the target
    free = lone.step(tp, lone.initial_obstacle_poses(), 0, 0.0, 0.2, 0.0, 0.0)
    assert free.contacts == [] and free.contact_arrays == () and free.pusher_force is None


@pytest.mark.parametrize("two_way", [True, False])
def test_steps_match_reference_with_tight_obstacle_bounds(two_way):
    """Bounds 0.1 m inside the paper workspace, so that pushed obstacles leave them: ``obstacle_bounds`` rejections
    agree with the reference's, as do the other outcomes."""
    rng = np.random.default_rng(15 if two_way else 16)
    bounds = (0.1, 0.4, 0.1, 0.4)
    reasons = Counter()
    for scene in [*(load_scene(n) for n in SCENES), *_hand_scenes()]:
        model = InteractionModel(scene, two_way, obstacle_bounds=bounds)
        ref = ref_interaction.InteractionModel(scene, two_way, obstacle_bounds=bounds)
        for args in _cases(scene, rng, 40):
            got, want = model.step(*args), ref.step(*args)
            _same_outcome(got, want)
            reasons[want.reason] += 1
    assert reasons["obstacle_bounds"] >= 5 and reasons[None] >= 5, reasons
