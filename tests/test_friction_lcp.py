"""The frictional contact problem ``u = W r + q`` under Coulomb's law (lcp/friction.py).

References: problems built from a chosen solution (each contact open, sticking
or slipping, ``q = u - W r``), the frictionless LCP for ``mu = 0``, the closed
form of a single contact, and the methods against each other.
"""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skfem_contact.errors import LCPError
from skfem_contact.lcp import solve_lcp
from skfem_contact.lcp.friction import (METHODS, coulomb_residual, project_cone, solve_friction,
                                        stewart_trinkle)

TOL = 1e-10


def spd(rng, m, cond=10.0):
    """A random SPD Delassus-like matrix with condition number about ``cond``."""
    Q, _ = np.linalg.qr(rng.standard_normal((m, m)))
    return (Q * np.geomspace(1.0, 1.0 / cond, m)) @ Q.T


def planted(rng, n, dim, mu, W):
    """``(q, r, u, status)``: a problem whose solution is chosen first."""
    status = rng.choice(["open", "stick", "slip"], size=n)
    r, u = np.zeros((n, dim)), np.zeros((n, dim))
    for i, s in enumerate(status):
        t = rng.standard_normal(dim - 1)
        t /= np.linalg.norm(t)
        if s == "open":
            u[i, 0], u[i, 1:] = rng.uniform(0.1, 1.0), rng.standard_normal(dim - 1)
        elif s == "stick":
            r[i, 0] = rng.uniform(0.5, 1.5)
            r[i, 1:] = rng.uniform(0.0, 0.8) * mu * r[i, 0] * t
        else:
            r[i, 0] = rng.uniform(0.5, 1.5)
            u[i, 1:] = rng.uniform(0.1, 1.0) * t
            r[i, 1:] = -mu * r[i, 0] * t
    return u.ravel() - W @ r.ravel(), r, u, status


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6), mu=st.sampled_from([0.1, 0.3, 0.6]))
def test_every_2d_method_finds_the_planted_solution(seed, n, mu):
    rng = np.random.default_rng(seed)
    W = spd(rng, 2 * n)
    q, r, u, status = planted(rng, n, 2, mu, W)
    assert coulomb_residual(W, q, mu, r) <= 1e-13            # the residual knows the answer
    for method in METHODS[2]:
        sol = solve_friction(W, q, mu, solver=method, tol=TOL, fallback=False)
        assert sol.residual <= TOL
        assert np.abs(sol.r - r).max() <= 1e-6 * np.abs(r).max(initial=1.0), method
        assert list(sol.status) == list(status), method


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 4), mu=st.sampled_from([0.1, 0.3]))
def test_3d_nsgs_finds_the_planted_solution(seed, n, mu):
    rng = np.random.default_rng(seed)
    W = spd(rng, 3 * n, cond=5.0)
    q, r, u, status = planted(rng, n, 3, mu, W)
    assert coulomb_residual(W, q, mu, r, dim=3) <= 1e-13
    sol = solve_friction(W, q, mu, dim=3, tol=1e-9)
    assert sol.residual <= 1e-9
    assert np.abs(sol.r - r).max() <= 1e-6 * np.abs(r).max(initial=1.0)


@pytest.mark.parametrize("method", METHODS[2])
def test_frictionless_is_the_normal_lcp(method):
    rng = np.random.default_rng(7)
    n = 8
    W = spd(rng, 2 * n)
    q = rng.standard_normal(2 * n)
    sol = solve_friction(W, q, 0.0, solver=method, tol=TOL, fallback=False)
    ref = solve_lcp(W[::2, ::2], q[::2], solver="lemke", tol=1e-12).z
    assert np.abs(sol.r[:, 0] - ref).max() <= 1e-8 * np.abs(ref).max()
    assert np.abs(sol.r[:, 1]).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize("push", [0.05, 0.15, 0.5])
def test_one_contact_sticks_below_the_cone_and_slips_above(push):
    """A unit mass pressed by 1 and pushed sideways by ``push`` (W = I, mu = 0.2):
    stick with r_t = -push below mu, slip with r_t = -mu r_n above."""
    mu = 0.2
    for method in METHODS[2]:
        sol = solve_friction(np.eye(2), np.array([-1.0, push]), mu, solver=method, tol=TOL,
                             fallback=False)
        assert sol.r[0, 0] == pytest.approx(1.0, rel=1e-9)
        if push < mu:
            assert sol.status[0] == "stick" and sol.r[0, 1] == pytest.approx(-push, rel=1e-9)
            assert abs(sol.u[0, 1]) <= 1e-9
        else:
            assert sol.status[0] == "slip" and sol.r[0, 1] == pytest.approx(-mu, rel=1e-9)
            assert sol.u[0, 1] == pytest.approx(push - mu, rel=1e-9)   # slides the way it is pushed


@pytest.mark.parametrize("method", METHODS[2])
def test_scale_free(method):
    rng = np.random.default_rng(3)
    W = spd(rng, 8)
    q, r, _, status = planted(rng, 4, 2, 0.3, W)
    a = solve_friction(W, q, 0.3, solver=method, tol=TOL, fallback=False)
    b = solve_friction(1e6 * W, 1e-3 * q, 0.3, solver=method, tol=TOL, fallback=False)
    assert np.allclose(b.r * 1e9, a.r, rtol=1e-6, atol=1e-9 * np.abs(a.r).max())
    assert list(a.status) == list(b.status)
    assert coulomb_residual(W, q, 0.3, r) == pytest.approx(coulomb_residual(1e6 * W, 1e-3 * q, 0.3,
                                                                            1e-9 * r), abs=1e-15)


@pytest.mark.parametrize("method", METHODS[2])
def test_a_duplicated_contact_shares_one_contacts_force(method):
    """Two coincident contacts (W rank deficient): the split is not unique, the sum is."""
    W1, q1 = np.array([[2.0, 0.3], [0.3, 1.0]]), np.array([-1.0, 0.6])
    one = solve_friction(W1, q1, 0.25, solver="lemke", tol=TOL)
    W = np.kron(np.ones((2, 2)), W1)
    two = solve_friction(W, np.tile(q1, 2), 0.25, solver=method, tol=1e-9, fallback=False)
    assert two.residual <= 1e-9
    assert np.abs(two.r.sum(axis=0) - one.r[0]).max() <= 1e-7 * np.abs(one.r).max()


def test_the_residual_sees_each_violation():
    W, q, mu = np.eye(2), np.array([-1.0, 0.5]), 0.2
    exact = np.array([1.0, -0.2])
    assert coulomb_residual(W, q, mu, exact) == 0.0
    for wrong in ([1.0, -0.3],      # outside the cone
                  [1.0, +0.2],      # friction pushing the slip along
                  [0.9, -0.18],     # penetration left
                  [1.0, 0.0]):      # frictionless answer
        assert coulomb_residual(W, q, mu, np.array(wrong)) > 1e-2


def test_projection_onto_the_cone():
    mu = np.array([0.5, 0.5, 0.5, 0.0])
    y = np.array([[1.0, 0.2], [-1.0, 0.1], [0.0, 1.0], [2.0, 3.0]])
    p = project_cone(y, mu)
    assert np.allclose(p[0], y[0]) and np.allclose(p[1], 0.0) and np.allclose(p[3], [2.0, 0.0])
    # onto the cone's edge, and the residual is normal to it
    assert abs(p[2, 1]) == pytest.approx(mu[2] * p[2, 0]) and (y[2] - p[2]) @ p[2] == pytest.approx(0)


def test_stewart_trinkle_lcp_is_the_coulomb_law():
    """Its solution read back as ``r_t = a - b`` has zero Coulomb residual (Lemke on it)."""
    rng = np.random.default_rng(11)
    W = spd(rng, 6)
    q, r, _, _ = planted(rng, 3, 2, 0.4, W)
    M, b = stewart_trinkle(W, q, np.full(3, 0.4))
    z = solve_lcp(M, b, solver="lemke", tol=1e-12).z
    assert coulomb_residual(W, q, 0.4, np.column_stack([z[:3], z[3:6] - z[6:9]])) <= 1e-12


def test_inputs_are_refused_by_name():
    W, q = np.eye(2), np.array([-1.0, 0.0])
    for kwargs, name in [(dict(mu=-0.1), "mu"), (dict(mu=[0.1, 0.2]), "mu"),
                         (dict(mu=0.1, dim=4), "dim"), (dict(mu=0.1, solver="pgs"), "solver"),
                         (dict(mu=0.1, options={"eps_abz": 1}), "options"),
                         (dict(mu=0.1, dim=3), "q")]:
        with pytest.raises(ValueError, match=name):
            solve_friction(W, q, **kwargs)
    with pytest.raises(ValueError, match="symmetric"):
        solve_friction(np.array([[1.0, 0.5], [0.0, 1.0]]), q, 0.1)
    with pytest.raises(ValueError, match="W"):
        solve_friction(np.eye(3), q, 0.1)


def test_a_failure_says_so():
    """An infeasible problem (no force can open a gap that W cannot change)."""
    with pytest.raises(LCPError, match="no method"):
        solve_friction(np.zeros((2, 2)), np.array([-1.0, 0.0]), 0.3)


# ------------------------------------------------------------------ warm start
def test_a_warm_start_is_an_answer_only_where_its_states_solve_the_new_problem():
    """The states of one problem's answer solve a nearby problem exactly (the same
    answer as Lemke's to round-off); where the new problem changes a state (a slip
    that now sticks), the warm start gives way (None) and the methods run."""
    from skfem_contact.lcp.friction import solve_friction, warm_start
    rng = np.random.default_rng(7)
    A = rng.standard_normal((6, 6))
    W = A @ A.T + 6 * np.eye(6)
    q = np.array([-1.0, 2.0, -1.0, -3.0, -0.5, 0.1])
    mu = np.full(3, 0.3)
    first = solve_friction(W, q, mu, solver="lemke")
    near = q * (1 + 1e-3)
    warm = warm_start(W, near, mu, first)
    assert warm is not None and warm.solver == "warm"
    ref = solve_friction(W, near, mu, solver="lemke")
    np.testing.assert_allclose(warm.r, ref.r, atol=1e-9 * np.abs(ref.r).max())
    assert (warm.status == ref.status).all()
    far = q.copy()
    far[1::2] = 1e-6                                   # tangential drive gone: all stick
    other = solve_friction(W, far, mu, solver="lemke")
    assert (other.status != first.status).any()
    assert warm_start(W, far, mu, first) is None


def test_the_frictional_warm_start_does_not_change_the_run(monkeypatch):
    """A sliding, turning elastic block: with the warm start off (every step solved by
    Lemke), the motion is the same to the LCP tolerance; with it on, most steps are
    answered warm, and every warm answer passed the Coulomb residual check."""
    import skfem_contact as sc
    from skfem_contact.apps import bench
    from skfem_contact.dynamics import step as step_module

    dt = bench.block_dt()
    on = sc.simulate(bench.friction_scene(8, 0.3), dt=dt, t_end=40 * dt, crosscheck=True)
    monkeypatch.setattr(step_module, "warm_start", lambda *a, **k: None)
    off = sc.simulate(bench.friction_scene(8, 0.3), dt=dt, t_end=40 * dt, crosscheck=True)
    assert sum(s == "warm" for s in on.solver) >= 30 and "warm" not in off.solver
    scale = np.abs(off.com_velocity).max()
    assert np.abs(on.com_velocity - off.com_velocity).max() <= 1e-8 * scale
    assert on.stats["max_residual"] <= 1e-8 and on.crosscheck.max() <= 1e-6


def test_the_degenerate_and_warm_helpers_refuse_nonsense():
    from skfem_contact.lcp.friction import independent_contacts, round_off_floor, warm_start
    with pytest.raises(ValueError, match="W must be a finite square matrix"):
        round_off_floor(np.ones((2, 3)))
    with pytest.raises(ValueError, match="dim must be 2 or 3"):
        independent_contacts(np.eye(3))
    with pytest.raises(ValueError, match="guess must be a FrictionSolution"):
        warm_start(np.eye(2), np.array([-1.0, 0.0]), 0.2, "last step")
