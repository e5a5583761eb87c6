"""The default backend's choice for large (3D) LCPs (issue 15, the solvers).

daqp answers below ``LARGE_ROWS`` rows; from there the default hands the LCP to
``LARGE_SOLVER`` (piqp) where it is installed. Reference: the planted answer of a
strictly convex LCP (it has one answer), which both backends must find.
"""
import numpy as np
import pytest

from skfem_contact import lcp
from skfem_contact.errors import LCPError
from skfem_contact.lcp import dispatch

from conftest import planted

HAS_LARGE = lcp.LARGE_SOLVER in lcp.available_solvers()


def _contact_like(n, seed=0):
    """A PSD matrix with the spectrum of a contact operator (a smooth kernel plus a
    diagonal) and a planted half-active answer."""
    rng = np.random.default_rng(seed)
    x = np.sort(rng.random(n))
    M = np.exp(-np.abs(x[:, None] - x[None, :]) * 20.0) + 0.1 * np.eye(n)
    return (M, *planted(M, rng))


def test_the_default_keeps_daqp_below_the_row_count_and_other_solvers_always():
    n = lcp.LARGE_ROWS
    assert lcp.backend_for(lcp.DEFAULT_SOLVER, n - 1) == lcp.DEFAULT_SOLVER
    assert lcp.backend_for(lcp.DEFAULT_SOLVER, n) == (lcp.LARGE_SOLVER if HAS_LARGE
                                                       else lcp.DEFAULT_SOLVER)
    for other in ("lemke", "osqp", "quadprog", "clarabel"):
        assert lcp.backend_for(other, 10 * n) == other
    # daqp given settings of its own is daqp at any size
    assert lcp.backend_for(lcp.DEFAULT_SOLVER, 10 * n, {"eps_prox": 0.0}) == lcp.DEFAULT_SOLVER


@pytest.mark.skipif(not HAS_LARGE, reason=f"{lcp.LARGE_SOLVER} is not installed")
def test_a_large_lcp_is_answered_by_the_large_backend_as_daqp_answers_it():
    M, q, z, _ = _contact_like(lcp.LARGE_ROWS)
    sol = lcp.solve_lcp(M, q)
    assert sol.solver == lcp.LARGE_SOLVER and sol.requested == lcp.DEFAULT_SOLVER
    assert not sol.fell_back and sol.residual <= 1e-8
    ref = lcp.solve_lcp(M, q, options={"eps_prox": 0.0})      # daqp itself
    assert ref.solver == lcp.DEFAULT_SOLVER
    for answer in (sol, ref):                     # the planted answer, M being definite
        assert np.abs(answer.z - z).max() <= 1e-8 * np.abs(z).max()
    small = lcp.solve_lcp(M[:50, :50], q[:50])
    assert small.solver == lcp.DEFAULT_SOLVER


@pytest.mark.skipif(not HAS_LARGE, reason=f"{lcp.LARGE_SOLVER} is not installed")
def test_a_large_backend_that_misses_tol_leaves_the_lcp_to_daqp_not_lemke(monkeypatch):
    M, q, *_ = _contact_like(lcp.LARGE_ROWS, seed=1)
    run = dispatch._run

    def failing(M, q, solver, tol, options):
        if solver == lcp.LARGE_SOLVER:
            raise LCPError(f"{solver}: residual 1e-3 (made up)")
        return run(M, q, solver, tol, options)
    monkeypatch.setattr(dispatch, "_run", failing)
    sol = lcp.solve_lcp(M, q)
    assert sol.solver == lcp.DEFAULT_SOLVER and not sol.fell_back and sol.residual <= 1e-8
