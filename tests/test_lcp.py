"""Tests of skfem_contact.lcp against independent references.

References used: a planted solution (q built from a known complementary
pair z*, w*), brute-force enumeration of all 2^n complementary bases, and
cross-checks between Lemke and the QP backends.
"""

import importlib
import itertools
import warnings

import numpy as np
import pytest

from skfem_contact.errors import LCPError, RayTermination, SolverNotFound
from skfem_contact.lcp import (LCPSolution, available_solvers, lcp_residual,
                               lemke, solve_lcp)

from conftest import TOL, planted

QP_SOLVERS = ["clarabel", "daqp", "osqp", "piqp", "quadprog"]


def _installed(name):
    if name not in available_solvers():
        pytest.skip(f"{name} is not installed")


def make_psd(kind, n, seed):
    """A symmetric PSD LCP ``(M, q)`` and its unique slack ``w*`` (or None)."""
    rng = np.random.default_rng(seed)
    if kind == "full":
        B = rng.standard_normal((n, n))
        M = B @ B.T + 1e-2 * np.eye(n)
        q, _, w = planted(M, rng)
    elif kind == "rankdef":
        B = rng.standard_normal((n, max(n // 2, 1)))
        M = B @ B.T
        q, _, w = planted(M, rng)
    elif kind == "duplicated":
        m = max(n // 2, 1)
        B = rng.standard_normal((m, m))
        M0 = B @ B.T + 1e-2 * np.eye(m)
        q0, _, w0 = planted(M0, rng)
        idx = np.r_[np.arange(m), rng.integers(0, m, n - m)]
        M, q, w = M0[np.ix_(idx, idx)], q0[idx], w0[idx]
    elif kind == "degenerate":
        B = rng.standard_normal((n, n))
        M = B @ B.T + 1e-2 * np.eye(n)
        q, _, w = planted(M, rng, frac_degenerate=0.3)
    elif kind == "qzeros":
        B = rng.standard_normal((n, n))
        M = B @ B.T + 1e-2 * np.eye(n)
        q = rng.standard_normal(n)
        q[0] = -1.0
        q[rng.random(n) < 0.4] = 0.0
        q[0] = -1.0
        w = None  # unknown, but unique (M is positive definite)
    return M, q, w


def brute_force(M, q):
    """Distinct solutions over all 2^n complementary bases (P-matrix: one)."""
    n = len(q)
    found = []
    for mask in itertools.product([False, True], repeat=n):
        A = np.array(mask, bool)
        z = np.zeros(n)
        if A.any():
            try:
                z[A] = np.linalg.solve(M[np.ix_(A, A)], -q[A])
            except np.linalg.LinAlgError:  # singular basis: not a vertex
                continue
        w = M @ z + q
        new = all(np.max(np.abs(z - f)) > 1e-9 for f in found)
        if np.all(z >= -1e-12) and np.all(w >= -1e-12) and new:
            found.append(z)  # degenerate bases repeat a solution: keep it once
    return found


def p_matrix(n, seed, kind):
    rng = np.random.default_rng(seed)
    if kind == "pd_nonsym":  # positive definite, hence P, but not symmetric
        B = rng.standard_normal((n, n))
        S = rng.standard_normal((n, n))
        return B @ B.T + 0.1 * np.eye(n) + 3 * (S - S.T)
    # triangular with positive diagonal: P-matrix, far from PD
    return np.triu(5 * rng.standard_normal((n, n)), 1) + np.diag(rng.random(n) + 0.1)


def assert_same_w(M, q, sol, ref_w, rtol=1e-6):
    scale = max(np.max(np.abs(q)), 1e-300)
    assert np.max(np.abs(sol.w - ref_w)) <= rtol * scale, np.max(np.abs(sol.w - ref_w))
    assert np.allclose(M @ sol.z, ref_w - q, rtol=0, atol=rtol * scale)


# ---------------------------------------------------------------- API basics


def test_available_solvers_lists_lemke_first():
    names = available_solvers()
    assert names[0] == "lemke"
    assert len(names) == len(set(names))


@pytest.mark.parametrize("solver", ["lemke"] + QP_SOLVERS)
def test_size_zero(solver):
    _installed(solver)
    sol = solve_lcp(np.zeros((0, 0)), np.zeros(0), solver=solver)
    assert sol.z.shape == sol.w.shape == sol.active.shape == (0,)
    assert sol.found and sol.residual == 0.0


def test_nonnegative_q_shortcut_returns_zero():
    M = np.array([[1.0, 5.0], [-3.0, 1.0]])
    q = np.array([0.0, 2.0])
    sol = solve_lcp(M, q, solver="lemke")
    assert np.array_equal(sol.z, [0.0, 0.0]) and np.array_equal(sol.w, q)
    assert sol.found and sol.residual == 0.0 and sol.iterations == 0


def test_solution_fields_lemke():
    M = np.array([[2.0, 1.0], [1.0, 2.0]])
    q = np.array([-1.0, 1.0])
    sol = solve_lcp(M, q, solver="lemke")
    assert isinstance(sol, LCPSolution)
    np.testing.assert_allclose(sol.z, [0.5, 0.0], atol=1e-15)
    np.testing.assert_allclose(sol.w, [0.0, 1.5], atol=1e-15)
    assert sol.solver == sol.requested == "lemke" and not sol.fell_back
    assert sol.iterations >= 1 and sol.time > 0
    assert sol.active.tolist() == [True, False]
    assert sol.first_residual == sol.residual


# -------------------------------------------------------------- residual


def test_residual_zero_on_solution_and_positive_on_fakes():
    M = np.array([[2.0, 1.0], [1.0, 2.0]])
    q = np.array([-1.0, 1.0])
    assert lcp_residual(M, q, [0.5, 0.0]) == 0.0
    assert lcp_residual(M, q, [0.0, 0.0]) == pytest.approx(1.0)  # w_0 = -1
    assert lcp_residual(M, q, [0.5, 0.1]) > TOL  # not complementary
    assert lcp_residual(M, q, [-0.1, 0.0]) > TOL  # z < 0
    assert lcp_residual(M, q, [0.5 + 1e-6, 0.0]) > TOL


def test_residual_is_unit_free():
    M, q, _ = make_psd("full", 6, seed=3)
    z = np.abs(np.random.default_rng(0).standard_normal(6))
    r = lcp_residual(M, q, z)
    assert lcp_residual(1e-8 * M, 1e-8 * q, z) == pytest.approx(r, rel=1e-12)
    assert lcp_residual(1e-8 * M, q, z * 1e8) == pytest.approx(r, rel=1e-12)


# ------------------------------------------------ Lemke vs every QP backend


KINDS = ["full", "rankdef", "duplicated", "degenerate", "qzeros"]
SINGULAR = {"rankdef", "duplicated"}


@pytest.mark.parametrize("n", [1, 2, 5, 20, 100, 200])
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_lemke_and_backend_agree(solver, kind, n):
    """Both residuals <= 1e-8 and w (hence M z) agree to 1e-6 relative.

    z is not unique for rank-deficient M, but for a symmetric PSD LCP the
    slack w = M z + q is (all QP minimisers share M z), so w and M z are
    compared, with the planted w* as the reference where it is known.
    """
    _installed(solver)
    M, q, w_ref = make_psd(kind, n, seed=1000 * n + KINDS.index(kind))
    ref = lemke(M, q, tol=TOL)
    assert ref.residual <= TOL and not ref.polished  # pivoting alone is accurate
    if w_ref is not None:
        assert_same_w(M, q, ref, w_ref)
    try:
        sol = solve_lcp(M, q, solver=solver, tol=TOL, fallback=None)
    except LCPError as err:
        # quadprog needs a positive definite M: refusing is fine, guessing is not
        if solver == "quadprog" and kind in SINGULAR and n > 1:
            assert "not positive definite" in str(err)
            return
        raise
    assert sol.found and sol.residual <= TOL and sol.solver == solver
    assert_same_w(M, q, sol, ref.w)
    assert sol.z @ M @ sol.z == pytest.approx(ref.z @ M @ ref.z, rel=1e-6, abs=1e-12)


def test_quadprog_singular_falls_back_to_lemke():
    _installed("quadprog")
    M, q, w_ref = make_psd("rankdef", 10, seed=7)
    sol = solve_lcp(M, q, solver="quadprog")
    assert sol.fell_back and sol.solver == "lemke" and sol.requested == "quadprog"
    assert sol.found and np.isnan(sol.first_residual)
    assert_same_w(M, q, sol, w_ref)


# ------------------------------------------------------------------ scaling


@pytest.mark.parametrize("solver", ["lemke", "osqp"])
def test_si_units_give_the_rescaled_answer(solver):
    _installed(solver)
    M, q, _ = make_psd("full", 30, seed=11)
    base = solve_lcp(M, q, solver=solver, fallback=None)
    both = solve_lcp(1e-8 * M, 1e-8 * q, solver=solver, fallback=None)
    stiff = solve_lcp(1e-8 * M, q, solver=solver, fallback=None)
    zmax = np.max(np.abs(base.z))
    np.testing.assert_allclose(both.z, base.z, rtol=0, atol=1e-7 * zmax)
    np.testing.assert_allclose(stiff.z * 1e-8, base.z, rtol=0, atol=1e-7 * zmax)
    for s in (base, both, stiff):
        assert not s.fell_back and s.residual <= TOL
    assert np.array_equal(base.active, both.active)
    assert np.array_equal(base.active, stiff.active)


def test_active_set_is_measured_in_scaled_units():
    """A crude (tol=0.5) OSQP answer in SI-like units has z and w both nonzero."""
    _installed("osqp")
    M, q, _ = make_psd("full", 30, seed=12)
    M = 1e-8 * M
    sol = solve_lcp(M, q, solver="osqp", tol=0.5, fallback=None,
                    options={"max_iter": 25, "polishing": False, "eps_abs": 1e-3,
                             "eps_rel": 1e-3})
    ws = np.max(np.abs(q))
    zs = ws / np.mean(np.diag(M))
    np.testing.assert_array_equal(sol.active, sol.z / zs > sol.w / ws)
    # the exact active-set polish always runs, and repairs even this crude answer
    assert sol.polished and sol.residual <= 1e-8


# ---------------------------------------------------- Lemke special cases


@pytest.mark.parametrize("n", [2, 5, 8])
def test_lemke_murty_matrix_all_ties(n):
    """Murty's triangular P-matrix with q = -1: every first ratio ties."""
    M = np.eye(n) + 2 * np.triu(np.ones((n, n)), 1)
    q = -np.ones(n)
    (z_ref,) = brute_force(M, q)
    sol = lemke(M, q)
    np.testing.assert_allclose(sol.z, z_ref, atol=1e-12)


# Found by search: a plain min-ratio rule with lowest-index ties ends on a
# (false) ray for the first, highest-index ties cycle until max_pivots for
# the second; the lexicographic rule solves both.
TIE_TRAPS = [
    ([[-2, 2], [2, 2]], [-1, -1]),
    ([[3, -1, 1, 2, -1], [-1, 7, 2, 1, -1], [1, 2, 5, -1, 0], [2, 1, -1, 3, 1],
      [-1, -1, 0, 1, 5]], [-1, -1, -1, -1, -1]),
]


@pytest.mark.parametrize("M, q", TIE_TRAPS)
def test_lemke_tie_traps_vs_brute_force(M, q):
    M, q = np.array(M, float), np.array(q, float)
    sol = lemke(M, q)
    assert sol.residual <= TOL
    assert any(np.allclose(sol.z, z, atol=1e-12) for z in brute_force(M, q))


def test_lexicographic_rule_breaks_q_ties_by_basis_inverse():
    lemke_mod = importlib.import_module("skfem_contact.lcp.lemke")
    # rows 0 and 2 tie on q / col = 1; the Binv rows (first 3 columns) decide
    T = np.array([[0.0, 1.0, 0.0, 9.0, 2.0],
                  [1.0, 0.0, 0.0, 9.0, 5.0],
                  [0.0, 2.0, 1.0, 9.0, 1.0]])
    col = np.array([2.0, 1.0, 1.0])
    rows = np.arange(3)
    # ratios of column 1: 0.5 (row 0) vs 2.0 (row 2) -> row 0
    assert lemke_mod._lexmin_row(T, rows, col, 3) == 0
    T[0, 1] = 4.0  # now 2.0 vs 2.0 in column 1, column 2 has 0 vs 1 -> row 0
    assert lemke_mod._lexmin_row(T, rows, col, 3) == 0
    T[0, 2] = 3.0  # 1.5 vs 1.0 in column 2 -> row 2
    assert lemke_mod._lexmin_row(T, rows, col, 3) == 2
    assert lemke_mod._lexmin_row(T, rows, col, 3, prefer=0) == 0  # z0 leaves first


def test_lemke_fully_degenerate_rank_one():
    """M = ones (rank 1), q = -1: w = 0 everywhere at every solution."""
    n = 12
    sol = lemke(np.ones((n, n)), -np.ones(n))
    assert sol.residual <= TOL
    np.testing.assert_allclose(sol.w, 0.0, atol=1e-12)
    assert sol.z.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(40))
def test_lemke_integer_ties_vs_brute_force(seed):
    """Small integer PD matrices and q in {-1, 0, 1}: heavy degeneracy."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    B = rng.integers(-2, 3, (n, n)).astype(float)
    M = B @ B.T + np.eye(n)
    q = rng.integers(-1, 2, n).astype(float)
    q[0] = -1.0
    (z_ref,) = brute_force(M, q)
    sol = lemke(M, q)
    np.testing.assert_allclose(sol.z, z_ref, atol=1e-10)


@pytest.mark.parametrize("kind", ["pd_nonsym", "triangular"])
@pytest.mark.parametrize("n", [1, 3, 6, 8])
@pytest.mark.parametrize("seed", range(3))
def test_lemke_nonsymmetric_p_matrix_vs_brute_force(kind, n, seed):
    M = p_matrix(n, seed, kind)
    q = np.random.default_rng(seed + 100).standard_normal(n)
    q[0] = -abs(q[0]) - 0.1
    sols = brute_force(M, q)
    assert len(sols) == 1  # P-matrix: unique solution
    sol = lemke(M, q)
    assert sol.residual <= TOL
    np.testing.assert_allclose(sol.z, sols[0], atol=1e-9 * max(1, np.abs(sols[0]).max()))


def test_lemke_nonsymmetric_via_solve_lcp_but_qp_refuses():
    _installed("osqp")
    M = p_matrix(5, 0, "pd_nonsym")
    q = -np.ones(5)
    assert solve_lcp(M, q, solver="lemke").found
    with pytest.raises(ValueError, match="M.*lemke"):
        solve_lcp(M, q, solver="osqp")


@pytest.mark.parametrize("M, q", [
    ([[-1.0]], [-1.0]),                       # w = -z - 1 < 0 for all z >= 0
    ([[0.0, 1.0], [-1.0, 0.0]], [-1.0, -1.0]),  # PSD (skew); w2 = -z1 - 1 < 0
    (np.zeros((3, 3)), [1.0, -1.0, 2.0]),     # w = q has a negative entry
])
def test_ray_termination_on_infeasible_lcp(M, q):
    with pytest.raises(RayTermination, match="infeasible"):
        lemke(M, q)
    with pytest.raises(RayTermination):
        solve_lcp(M, q, solver="lemke", fallback=None)


def test_lemke_max_pivots():
    M, q, _ = make_psd("full", 20, seed=5)
    with pytest.raises(LCPError, match="max_pivots"):
        lemke(M, q, max_pivots=2)
    with pytest.raises(LCPError, match="max_pivots"):
        solve_lcp(M, q, solver="lemke", options={"max_pivots": 2}, fallback=None)


# ------------------------------------------ failures are never silent


@pytest.mark.parametrize("solver", ["lemke"] + QP_SOLVERS)
def test_unreachable_tol_raises(solver):
    """Round-off alone exceeds tol=1e-30: the answer must be refused."""
    _installed(solver)
    M, q, _ = make_psd("full", 20, seed=2)
    with pytest.raises(LCPError, match="residual"):
        solve_lcp(M, q, solver=solver, tol=1e-30, fallback=None)
    if solver == "lemke":
        with pytest.raises(LCPError, match="residual"):
            lemke(M, q, tol=1e-30)


def _crippled(n=50, seed=21):
    M, q, w = make_psd("full", n, seed)
    return M, q, w, {"max_iter": 1, "polishing": False}


def test_crippled_osqp_raises_without_fallback():
    _installed("osqp")
    M, q, _, opts = _crippled()
    with pytest.raises(LCPError, match="osqp") as info:
        solve_lcp(M, q, solver="osqp", fallback=None, options=opts)
    assert info.value.residual > TOL


def test_crippled_osqp_falls_back_to_lemke():
    _installed("osqp")
    M, q, w_ref, opts = _crippled()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # backend noise must not leak
        sol = solve_lcp(M, q, solver="osqp", fallback="lemke", options=opts)
    assert sol.fell_back and sol.solver == "lemke" and sol.requested == "osqp"
    assert sol.found and sol.residual <= TOL
    assert sol.first_residual > TOL
    assert_same_w(M, q, sol, w_ref)


def test_non_convex_qp_is_not_returned():
    _installed("osqp")
    M = np.array([[1.0, 2.0], [2.0, 1.0]])  # symmetric, indefinite, not P
    q = np.array([-1.0, -1.0])
    sol = solve_lcp(M, q, solver="osqp", fallback="lemke")
    assert sol.found and lcp_residual(M, q, sol.z) <= TOL


# ---------------------------------------------------------- bad inputs


@pytest.mark.parametrize("M, q, tol, name", [
    (np.ones((2, 3)), np.ones(2), 1e-8, "M"),
    (np.eye(2), np.ones(3), 1e-8, "q"),
    (np.eye(2), np.ones((2, 1)), 1e-8, "q"),
    (np.array([[np.nan, 0], [0, 1]]), -np.ones(2), 1e-8, "M"),
    (np.eye(2), np.array([-1.0, np.inf]), 1e-8, "q"),
    (np.eye(2), -np.ones(2), 0.0, "tol"),
    (np.eye(2), -np.ones(2), -1.0, "tol"),
])
def test_bad_input_raises_value_error(M, q, tol, name):
    with pytest.raises(ValueError, match=name):
        solve_lcp(M, q, tol=tol)
    with pytest.raises(ValueError, match=name):
        lemke(M, q, tol=tol)


def test_unknown_solver():
    with pytest.raises(SolverNotFound, match=r"pip install qpsolvers\[nosuch\]"):
        solve_lcp(np.eye(2), -np.ones(2), solver="nosuch")
    with pytest.raises(LCPError):  # SolverNotFound is an LCPError
        solve_lcp(np.eye(2), -np.ones(2), fallback="nosuch")


# ------------------------------------------------------- property test


def test_lemke_property_random_psd():
    hyp = pytest.importorskip("hypothesis")
    st = pytest.importorskip("hypothesis.strategies")

    @hyp.settings(max_examples=150, deadline=None, derandomize=True)
    @hyp.given(st.integers(1, 7), st.integers(1, 7), st.integers(0, 2**32 - 1),
               st.sampled_from([0.0, 0.3, 1.0]))
    def check(n, r, seed, zero_frac):
        rng = np.random.default_rng(seed)
        B = rng.standard_normal((n, min(r, n)))
        M = B @ B.T
        q, _, w_ref = planted(M, rng, frac_degenerate=zero_frac * 0.5)
        sol = lemke(M, q)
        assert sol.residual <= TOL
        assert np.max(np.abs(sol.w - w_ref)) <= 1e-6 * np.max(np.abs(q))

    check()
