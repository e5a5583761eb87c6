"""Large (3D) LCPs that the default backend misses (issue 15, the solvers).

On the force LCPs of a 3D slab settling on a cylinder (1000-1500 rows) daqp missed
``tol`` on one in six, and its Lemke fallback then took seconds; from ``LARGE_ROWS``
rows such an LCP goes to ``LARGE_RESCUE`` (osqp) first. Reference: the planted
answer of a strictly convex LCP (it has one answer), which the rescue must find.
"""
import numpy as np

from skfem_contact import lcp
from skfem_contact.errors import LCPError
from skfem_contact.lcp import dispatch

from conftest import planted


def _contact_like(n, seed=0):
    """A definite matrix like a contact operator (a smooth kernel plus a diagonal)
    and a planted half-active answer: ``M, q, z, w``."""
    rng = np.random.default_rng(seed)
    x = np.sort(rng.random(n))
    M = np.exp(-np.abs(x[:, None] - x[None, :]) * 20.0) + 0.1 * np.eye(n)
    return (M, *planted(M, rng))


def _daqp_misses(monkeypatch):
    """daqp made to miss tol; the solvers that ran, in order."""
    run, calls = dispatch._run, []

    def spy(M, q, solver, tol, options):
        calls.append(solver)
        if solver == lcp.DEFAULT_SOLVER:
            raise LCPError(f"{solver}: residual 1e-3 (made up)")
        return run(M, q, solver, tol, options)
    monkeypatch.setattr(dispatch, "_run", spy)
    return calls


def test_a_large_lcp_that_daqp_misses_goes_to_the_rescue_not_lemke(monkeypatch):
    M, q, z, _ = _contact_like(lcp.LARGE_ROWS)
    calls = _daqp_misses(monkeypatch)
    sol = lcp.solve_lcp(M, q)
    assert calls == [lcp.DEFAULT_SOLVER, lcp.LARGE_RESCUE]
    assert sol.solver == lcp.LARGE_RESCUE and sol.requested == lcp.DEFAULT_SOLVER
    assert sol.fell_back and sol.residual <= 1e-8 and "made up" in sol.message
    assert np.abs(sol.z - z).max() <= 1e-8 * np.abs(z).max()


def test_a_smaller_lcp_still_falls_back_to_lemke(monkeypatch):
    M, q, z, _ = _contact_like(200, seed=1)
    calls = _daqp_misses(monkeypatch)
    sol = lcp.solve_lcp(M, q)
    assert calls == [lcp.DEFAULT_SOLVER, "lemke"] and sol.solver == "lemke"
    calls.clear()
    # and fallback=None still raises, rescue or not
    M, q, z, _ = _contact_like(lcp.LARGE_ROWS, seed=2)
    try:
        lcp.solve_lcp(M, q, fallback=None)
    except LCPError:
        pass
    else:
        raise AssertionError("fallback=None must raise")
    assert calls == [lcp.DEFAULT_SOLVER]


def test_a_rescue_that_misses_too_leaves_the_lcp_to_the_fallback(monkeypatch):
    M, q, z, _ = _contact_like(lcp.LARGE_ROWS, seed=3)
    run, calls = dispatch._run, []

    def spy(M, q, solver, tol, options):
        calls.append(solver)
        if solver in (lcp.DEFAULT_SOLVER, lcp.LARGE_RESCUE):
            raise LCPError(f"{solver}: made up")
        return run(M, q, solver, tol, options)
    monkeypatch.setattr(dispatch, "_run", spy)
    sol = lcp.solve_lcp(M, q, fallback="quadprog")
    assert calls == [lcp.DEFAULT_SOLVER, lcp.LARGE_RESCUE, "quadprog"]
    assert sol.solver == "quadprog" and np.abs(sol.z - z).max() <= 1e-8 * np.abs(z).max()
