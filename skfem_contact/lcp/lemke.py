"""Lemke's complementary pivoting method with a lexicographic ratio test.

The tableau is ``[I | -M | -e | q]`` for the scaled problem
``(M / d, q / ws)``.  Its first ``n`` columns always hold the inverse of the
current basis, which is what the lexicographic rule compares, so degenerate
problems cannot cycle.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import LCPError, RayTermination
from .core import lcp_scales, make_solution, trivial_solution, validate

# relative size below which a pivot element counts as zero
_PIVOT_TOL = 1e-12
# relative gap under which two ratios are treated as a tie
_TIE_TOL = 1e-11


def _lexmin_row(T, rows, col, n, prefer=-1):
    """Row of ``rows`` minimising ``(q_i, Binv_i) / col_i`` lexicographically.

    ``prefer`` wins any tie in the first (q) ratio: it is the row of the
    artificial variable, and letting it leave ends the method at once.
    """
    ratio = T[rows, -1] / col[rows]
    lo = ratio.min()
    rows = rows[ratio <= lo + _TIE_TOL * max(1.0, abs(lo))]
    if rows.size == 1:
        return rows[0]
    if prefer in rows:
        return prefer
    for k in range(n):  # rows of Binv are independent, so this ends
        ratio = T[rows, k] / col[rows]
        lo = ratio.min()
        rows = rows[ratio <= lo + _TIE_TOL * max(1.0, abs(lo))]
        if rows.size == 1:
            break
    return rows[0]


def _pivot(T, r, c):
    """Gauss-Jordan pivot of tableau ``T`` on element ``(r, c)``, in place."""
    T[r] /= T[r, c]
    col = T[:, c].copy()
    col[r] = 0.0
    T -= col[:, None] * T[r]


def _pivot_loop(T, n, max_pivots):
    """Run the complementary pivots; return the basis and the pivot count."""
    basis = np.arange(n)  # variable in each row: w_i = i, z_j = n + j, z0 = 2n
    z0 = 2 * n
    rows = np.arange(n)
    # z0 enters; its column is -e, so the ratio test compares (q_i, Binv_i)
    r = _lexmin_row(T, rows, np.ones(n), n)
    _pivot(T, r, z0)
    leaving, basis[r], z0_row = basis[r], z0, r
    pivots = 1
    while True:
        entering = leaving + n if leaving < n else leaving - n
        col = T[:, entering]
        scale = np.abs(col).max()
        cand = rows[col > _PIVOT_TOL * scale] if scale > 0 else rows[:0]
        if cand.size == 0:
            raise RayTermination(
                "Lemke's method ended on a secondary ray: the LCP is "
                "infeasible or M is not copositive-plus")
        if pivots >= max_pivots:
            raise LCPError(f"Lemke's method exceeded max_pivots={max_pivots}")
        r = _lexmin_row(T, cand, col, n, prefer=z0_row)
        _pivot(T, r, entering)
        leaving, basis[r] = basis[r], entering
        pivots += 1
        if leaving == z0:
            return basis, pivots


def _refine(M, q, z):
    """Re-solve ``M_AA z_A = -q_A`` on ``A = {z > 0}`` to shed pivoting round-off."""
    A = z > 0
    zr = np.zeros_like(z)
    if A.any():
        zr[A] = np.linalg.lstsq(M[np.ix_(A, A)], -q[A], rcond=None)[0]
    return np.maximum(zr, 0.0)


def lemke(M, q, tol=1e-8, max_pivots=None):
    """Solve the LCP ``(M, q)`` by Lemke's method (covering vector ones).

    Parameters
    ----------
    M : array_like, shape (n, n)
    q : array_like, shape (n,)
    tol : float
        Acceptance threshold on :func:`lcp_residual`.
    max_pivots : int, optional
        Pivot budget, default ``50 * (n + 1)``.

    Returns
    -------
    LCPSolution
        With ``found`` True; ``iterations`` is the pivot count.

    Raises
    ------
    RayTermination
        Secondary ray: the LCP is infeasible or M is not copositive-plus.
    LCPError
        Pivot budget exhausted, or the answer misses ``tol`` even after
        refinement.

    Examples
    --------
    >>> import numpy as np
    >>> lemke(np.eye(2), np.array([-1.0, 1.0])).z
    array([1., 0.])
    """
    t0 = time.perf_counter()
    M, q = validate(M, q, tol)
    n = q.shape[0]
    if np.all(q >= 0):
        sol = trivial_solution(M, q, "lemke")
        sol.time = time.perf_counter() - t0
        return sol
    ws, zs = lcp_scales(M, q)
    max_pivots = 50 * (n + 1) if max_pivots is None else int(max_pivots)
    T = np.hstack([np.eye(n), -M * (zs / ws), -np.ones((n, 1)), (q / ws)[:, None]])
    basis, pivots = _pivot_loop(T, n, max_pivots)
    z = np.zeros(n)
    in_z = (basis >= n) & (basis < 2 * n)
    z[basis[in_z] - n] = np.maximum(T[in_z, -1], 0.0) * zs
    sol = make_solution(M, q, z, tol, "lemke", iterations=pivots)
    if not sol.found:
        sol = make_solution(M, q, _refine(M, q, z), tol, "lemke",
                            iterations=pivots, polished=True)
    if not sol.found:
        err = LCPError(f"Lemke's answer has residual {sol.residual:.3g} > tol={tol:g} "
                       "even after refinement (ill-conditioned M?)")
        err.residual = sol.residual
        raise err
    sol.time = time.perf_counter() - t0
    return sol
