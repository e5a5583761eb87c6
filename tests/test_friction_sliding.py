"""Frictional problems no method solves, solved on the slip directions (the sliding LCP).

A rigid block sliding on a free steel slab under gravity, with the loads turned at
mid-step (tests/test_turning_loads.py), met at its tenth step a frictional problem
that Lemke (secondary ray on the Stewart-Trinkle tableau), NSGS (1.7e-5) and the
Tresca fixed point (4.0e-8, 100 passes) all missed at tol = 1e-8, above the
round-off floor the step accepts (1.1e-8): the block's five bottom points press the
slab's nodes and mid-facets, so ``W`` is singular (a mid-facet point's force can move
to the facet's nodes) and nearly so (the facets' normals differ by the slab's strain,
eigenvalues 1e-6 of the largest). Every point slides, in a direction no answer's error
can turn; with it held, the normals' LCP is solved by Lemke to round-off.

The reference here is independent of the library's solvers: every assignment of the
states (open, stick, slip either way) is solved by least squares and the ones that
obey Coulomb's law, checked term by term in this file, give the motion.
"""
import itertools

import numpy as np
import pytest

import skfem_contact.dynamics.step as step_module
from skfem_contact.errors import LCPError
from skfem_contact.lcp import friction as fr

from test_friction_scenes import slide_on_slab


def enumerate_answers(W, q, mu, rel=1e-9):
    """Every state assignment's least-squares forces that obey Coulomb's law (2D).

    Checked here, at ``rel`` of the problem's force and gap scales: ``r_n >= 0`` and
    ``u_n >= 0`` with one of them zero, ``u_t = 0`` and ``|r_t| <= mu r_n`` where it
    sticks, ``r_t = -mu r_n sign(u_t)`` with ``u_t`` along that sign where it slips."""
    n = mu.size
    fs = np.max(-q[0::2]) / np.mean(np.diag(W))       # force scale: the deepest gap's
    gs = np.abs(q).max()
    found = []
    for states in itertools.product(("open", "stick", "+", "-"), repeat=n):
        cols, rows = [], []
        for i, s in enumerate(states):
            if s == "stick":
                for k in (0, 1):
                    e = np.zeros(2 * n)
                    e[2 * i + k] = 1.0
                    cols.append(e)
                rows += [2 * i, 2 * i + 1]
            elif s in "+-":
                e = np.zeros(2 * n)
                e[2 * i], e[2 * i + 1] = 1.0, -mu[i] * (1.0 if s == "+" else -1.0)
                cols.append(e)
                rows.append(2 * i)
        if not cols:
            continue
        B = np.array(cols).T
        r = B @ np.linalg.lstsq(W[rows] @ B, -q[rows], rcond=None)[0]
        u = W @ r + q
        rn, rt, un, ut = r[0::2], r[1::2], u[0::2], u[1::2]
        ok = np.all(rn >= -rel * fs) and np.all(un >= -rel * gs)
        ok &= np.all(np.minimum(np.abs(rn) / fs, np.abs(un) / gs) <= rel)
        for i, s in enumerate(states):
            if s == "stick":
                ok &= abs(ut[i]) <= rel * gs and abs(rt[i]) <= mu[i] * rn[i] + rel * fs
            elif s in "+-":
                sign = 1.0 if s == "+" else -1.0
                ok &= sign * ut[i] >= -rel * gs
        if ok:
            found.append(r)
    return found


@pytest.fixture(scope="module")
def slab_problems():
    """The slab scene's frictional problems that only the sliding LCP answered, as the
    step passed them to ``solve_friction`` (``W``, ``q``, ``mu``, its answer)."""
    seen = []
    real = step_module.solve_friction

    def spy(W, q, mu, *args, **kw):
        sol = real(W, q, mu, *args, **kw)
        seen.append((np.array(W), np.array(q), np.array(mu), sol))
        return sol

    mp = pytest.MonkeyPatch()
    mp.setattr(step_module, "solve_friction", spy)
    try:
        res = slide_on_slab(True)[-1]
    finally:
        mp.undo()
    return res, [p for p in seen if p[3].solver == "sliding"]


def test_the_slab_scene_runs_and_its_hard_problems_are_solved(slab_problems):
    res, hard = slab_problems
    assert res.stats["steps"] == 26 and res.stats["relaxed_lcps"] == 0
    assert any("sliding" in s.split("+") for s in res.solver)      # the path was taken
    assert hard
    for W, q, mu, sol in hard:
        assert fr.coulomb_residual(W, q, mu, sol.r) <= 1e-14              # measured 1.4e-16
    # the tenth step's: no method alone meets tol on it, nor at the round-off floor
    # (main raised "no method solved" there; the earlier ones it accepted relaxed at
    # 2.4e-8 or answered without a dependent point at 1.4e-9)
    W, q, mu, sol = hard[-1]
    for name in fr.METHODS[2]:
        with pytest.raises(LCPError, match="no method solved"):
            fr.solve_friction(W, q, mu, tol=1e-8, solver=name, fallback=False)


def test_the_sliding_answer_moves_as_the_enumerated_reference(slab_problems):
    """The motion ``u`` is unique (the forces are not: a null space of ``W``); every
    enumerated answer and the library's give it to 1e-9 of the data."""
    W, q, mu, sol = slab_problems[1][-1]
    refs = enumerate_answers(W, q, mu)
    assert refs
    u = W @ sol.r.ravel() + q
    for r in refs:
        assert np.abs(W @ r + q - u).max() <= 1e-9 * np.abs(q).max()


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_the_sliding_lcp_is_scale_free(slab_problems, scale):
    """``W`` and ``q`` rescaled (units of force and length): the sliding LCP gives the
    same answer, scaled, and the library the same motion. (Which method answers first
    may change: on this degenerate problem Lemke meets tol or not by round-off, and at
    1e-6 it did, with a different split of the forces.)"""
    W, q, mu, sol = slab_problems[1][-1]
    Ws, qs = W * scale, q / scale
    r = fr.fixed_slip(Ws, qs, mu, sol.r / scale**2)
    assert np.abs(r * scale**2 - sol.r).max() <= 1e-9 * np.abs(sol.r).max()
    got = fr.solve_friction(Ws, qs, mu, tol=1e-8)
    assert fr.coulomb_residual(Ws, qs, mu, got.r) <= 1e-8
    u, us = W @ sol.r.ravel() + q, Ws @ got.r.ravel() + qs
    assert np.abs(us * scale - u).max() <= 1e-9 * np.abs(q).max()


def test_fixed_slip_refuses_what_it_cannot_read():
    W, q = np.eye(2), np.array([-1.0, 0.5])
    with pytest.raises(ValueError, match="r must hold"):
        fr.fixed_slip(W, q, 0.2, np.zeros(3))
    with pytest.raises(ValueError, match="mu must be"):
        fr.fixed_slip(W, q, -0.2, np.zeros(2))
    # a contact that does not slide gives it nothing to fix: None, the methods decide
    assert fr.fixed_slip(W, np.array([-1.0, 0.0]), 0.2, np.array([1.0, 0.0])) is None
    # one that slides: its answer, the exact one
    assert np.allclose(fr.fixed_slip(W, q, 0.2, np.array([1.0 + 1e-6, -0.2])), [[1.0, -0.2]],
                       rtol=1e-15, atol=1e-15)


def test_fixed_slip_in_3d_turns_the_directions_until_they_hold():
    """3D: the slip direction is a unit vector, updated pass by pass from an answer
    1e-4 off; the fixed point meets tol against NSGS's own answer."""
    rng = np.random.default_rng(0)
    A = rng.standard_normal((6, 6))
    W, q = A @ A.T + 0.1 * np.eye(6), np.array([-1.0, 5.0, 2.0, -0.5, -3.0, 4.0])
    ref = fr.solve_friction(W, q, 0.3, dim=3, tol=1e-10)
    assert list(ref.status) == ["slip", "slip"]
    r = fr.fixed_slip(W, q, 0.3, ref.r * (1 + 1e-4), dim=3)
    assert fr.coulomb_residual(W, q, 0.3, r, dim=3) <= 1e-8
    assert np.abs(r - ref.r).max() <= 1e-6 * np.abs(ref.r).max()
    assert fr.fixed_slip(W, q, 0.3, ref.r * (1 + 1e-4), dim=3, passes=2) is None
