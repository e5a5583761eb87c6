"""The LCP result type, the unit-free residual and the input checks every solver shares.

The linear complementarity problem is::

    w = M z + q,   z >= 0,   w >= 0,   z . w = 0

with ``M`` a dense ``(n, n)`` array and ``q`` of shape ``(n,)``. This is the
bottom of the ``lcp`` package: :mod:`.lemke` and :mod:`.qp` build on it, and
:mod:`.dispatch` (``solve_lcp``) on all three; nothing here imports them.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import LCPError, SolverNotFound

_TINY = np.finfo(float).tiny
# the reductions that ``ndarray.sum``, ``.min`` and ``.max`` call, without their Python-level
# wrappers (about 1 us each; a warm step checks 1-3 answers, each with four of them)
_ADD, _MIN, _MAX = np.add.reduce, np.minimum.reduce, np.maximum.reduce


@dataclass
class LCPSolution:
    """What a complementarity solve returned.

    Attributes
    ----------
    z, w : ndarray, shape (n,)
        The solution and its slack ``w = M z + q`` (original units).
    found : bool
        True only if ``residual <= tol``.
    residual : float
        Relative natural-map residual, see :func:`lcp_residual` (scaled by the
        forces and the penetrations, not by the gaps of open rows).
    solver : str
        The solver that produced the returned answer.
    requested : str
        The solver the caller asked for.
    fell_back : bool
        True when the requested solver failed and the fallback answered.
    iterations : int
        Pivots (Lemke) or backend iterations; -1 if unknown.
    time : float
        Wall time of the whole solve call, seconds.
    active : ndarray of bool, shape (n,)
        True where ``z`` dominates ``w`` in scaled units (the "contact" set).
    first_residual : float
        Residual of the requested solver's raw answer, before any polish
        or fallback; nan if it returned nothing.
    polished : bool
        True when the exact active-set polish produced the returned answer.
    message : str
        Human-readable notes on what happened (backend status, fallback).
    """

    z: np.ndarray
    w: np.ndarray
    found: bool
    residual: float
    solver: str
    requested: str = ""
    fell_back: bool = False
    iterations: int = -1
    time: float = 0.0
    active: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    first_residual: float = float("nan")
    polished: bool = False
    message: str = ""


def _diagonal_scale(M, diag=None):
    """``d``: the mean of ``diag(M)`` if positive, else ``max |M|`` (1 if ``M`` is zero).
    ``diag``, ``M.diagonal()`` if the caller has it (its sum is ``M.trace()``, bit for bit)."""
    d = float((M.trace() if diag is None else _ADD(diag))) / M.shape[0] if M.size else 1.0
    if not d > 0:
        d = float(np.abs(M).max()) if M.size else 0.0
        d = d if d > 0 else 1.0
    return d


def lcp_scales(M, q):
    """Return the scales ``(ws, zs)`` that bring a problem to unit size (solvers' scaling).

    ``ws = max(||q||_inf, tiny)`` and ``zs = ws / d`` (see :func:`_diagonal_scale`).
    """
    ws = max(float(np.abs(q).max()) if q.size else 0.0, _TINY)
    return ws, ws / _diagonal_scale(M)


def residual_scales(M, q, z):
    """Return the slack scale ``ws`` and the force scale ``zs`` that judge an answer ``z``.

    ``ws = max(max(-q), d max|z|, tiny)`` and ``zs = ws / d``: the larger of the
    deepest penetration to remove and the gap change the forces make. Rows far
    open (large ``q_i > 0``) do not enter: with ``ws = max|q|`` a gap of 1 m on
    an open row let a 1e-4 relative error in a 1e-6 force pass as a 1e-10 residual.
    """
    return _scales(q, z, _diagonal_scale(M))


def _scales(q, z, d):
    # max(-q, initial=0) is -min(q, initial=0) (negation is exact; a -0 loses to tiny)
    ws = max(-float(_MIN(q, axis=None, initial=0.0)),
             d * float(_MAX(np.abs(z), axis=None, initial=0.0)), _TINY)
    return ws, ws / d


def lcp_residual(M, q, z):
    """Relative natural-map residual ``|| min(z / zs, w / ws) ||_inf``.

    It is zero iff ``z >= 0``, ``w = M z + q >= 0`` and ``z . w = 0``, and it
    does not change when ``M`` and ``q`` are rescaled (unit-free). The scales
    are those of the rows that carry force (:func:`residual_scales`), so a
    residual ``r`` bounds each force's error by about ``r`` (times the
    conditioning of ``M`` on the active rows) relative to the largest force (or
    to the force the deepest penetration calls for), whatever the gaps of the
    rows that stay open.

    Examples
    --------
    >>> import numpy as np
    >>> lcp_residual(np.eye(2), np.array([-1.0, 2.0]), np.array([1.0, 0.0]))
    0.0
    """
    M = np.asarray(M, float)
    q = np.asarray(q, float)
    z = np.asarray(z, float)
    return _residual(z, M @ z + q, *residual_scales(M, q, z))


def _residual(z, w, ws, zs):
    if z.size == 0:
        return 0.0
    # max propagates NaN: a NaN or inf entry makes the largest non-finite
    r = np.divide(z, zs)
    np.minimum(r, w / ws, out=r)
    r = float(_MAX(np.abs(r, out=r), axis=None))
    return r if math.isfinite(r) else float("inf")


def validate(M, q, tol):
    """Return ``M``, ``q`` as float arrays or raise ``ValueError`` naming the argument."""
    M = np.asarray(M, dtype=float)
    q = np.asarray(q, dtype=float)
    if q.ndim != 1:
        raise ValueError(f"q must be 1-D, got shape {q.shape}")
    if q.size == 0 and M.size == 0:
        M = M.reshape(0, 0)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"M must be square, got shape {M.shape}")
    if M.shape[0] != q.shape[0]:
        raise ValueError(f"M has shape {M.shape} but q has shape {q.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError("M contains NaN or inf")
    if not np.all(np.isfinite(q)):
        raise ValueError("q contains NaN or inf")
    check_tol(tol)
    return M, q


def check_tol(tol):
    """Refuse a ``tol`` outside ``(0, 1)`` with a ``ValueError`` naming it.

    The one range of every entry point (``solve_lcp``, ``lemke``, ``simulate``).
    ``tol`` bounds the relative residual (:func:`lcp_residual`), and ``z = 0`` has
    residual exactly 1 on any problem with a penetration (``w = q``, ``ws = max(-q)``):
    ``tol >= 1`` would accept "no contact force" as a solution.
    """
    if isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not 0.0 < tol < 1.0:
        raise ValueError(f"tol must be a number in (0, 1), got {tol!r}")


def check_options_type(options):
    """``options`` as a dict (``{}`` for None), or a ``ValueError`` naming ``solver_options``."""
    if options is None:
        return {}
    if not isinstance(options, dict) or not all(isinstance(k, str) for k in options):
        raise ValueError(f"solver_options must be a dict with str keys, got {options!r}")
    return options


def make_solution(M, q, z, tol, solver, **extra):
    """Build an :class:`LCPSolution` from ``z`` (original units), checking it."""
    z = np.asarray(z, float)
    w = M.dot(z) + q        # as M @ z (the same BLAS call), without matmul's set-up
    # the diagonal read once, for the scales and the active set (a step checks 1-3 answers)
    diag = M.diagonal()
    d = _diagonal_scale(M, diag)
    checked = _few_checks(z, w, q, diag, d) if 0 < q.size <= FEW_ROWS else None
    if checked is None:
        ws, zs = _scales(q, z, d)
        res, active = _residual(z, w, ws, zs), _active(M, z, w, ws / zs, diag)
    else:
        res, active = checked
    return LCPSolution(z=z, w=w, found=bool(res <= tol), residual=res,
                       solver=solver, requested=extra.pop("requested", solver),
                       active=active, **extra)


#: Up to this many rows :func:`make_solution` takes the scales, the residual and the active
#: set on Python floats: each the same IEEE operations as the array expressions (min, max
#: and abs exact, each quotient and product once), so the same values, without their ~12
#: calls of about 0.5 us (a persistent contact's warm start checks one answer a step).
FEW_ROWS = 8


def _few_checks(z, w, q, diag, d):
    """``(residual, active)`` of :func:`make_solution` on floats, or None where the arrays
    hold NaN or inf, or a scale is 0 (the array path's NaN and division rules decide)."""
    zl, wl, ql, dl = z.tolist(), w.tolist(), q.tolist(), diag.tolist()
    if not math.isfinite(sum(zl) + sum(wl) + sum(ql)):
        return None
    ws = max(-min(min(ql), 0.0), d * max(map(abs, zl)), _TINY)
    zs = ws / d
    if not zs > 0.0:
        return None
    r = max(abs(min(a / zs, b / ws)) for a, b in zip(zl, wl))
    dd = ws / zs
    active = np.array([a * (g if g > 0.0 else dd) > b for a, b, g in zip(zl, wl, dl)], dtype=bool)
    return (r if math.isfinite(r) else float("inf")), active


def _active(M, z, w, d, diag=None):
    """The closed set the caller treats as in contact: ``z_j M_jj > w_j``.

    Each row is judged on its own scale, the gap change its own ``z_j`` makes
    (``d``, the problem's mean diagonal, where ``M_jj = 0``): with one scale for
    all rows, a row with ``z`` and ``w`` both near round-off was closed or open
    depending on which other rows were in the problem.
    """
    if diag is None:
        diag = M.diagonal()
    return z * np.where(diag > 0.0, diag, d) > w


def trivial_solution(M, q, solver):
    """The answer ``z = 0`` for ``q >= 0`` (also covers ``n = 0``)."""
    n = q.shape[0]
    return LCPSolution(z=np.zeros(n), w=q.copy(), found=True, residual=0.0,
                       solver=solver, requested=solver, iterations=0,
                       active=np.zeros(n, bool), first_residual=0.0)
