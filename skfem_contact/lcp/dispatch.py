"""The solver registry and dispatch: which solvers exist, the default, ``solve_lcp``.

The top of the ``lcp`` package: it imports :mod:`.core` (result type,
residual, input checks), :mod:`.lemke` and :mod:`.qp`, and none of them
imports it, so the solvers know nothing of how they are chosen.
"""

from __future__ import annotations

import inspect
import time

import numpy as np

from ..errors import LCPError, SolverNotFound
from . import qp
from .core import check_options_type, make_solution, trivial_solution, validate
from .lemke import lemke

#: The default LCP solver of ``simulate`` and ``solve_lcp``, chosen by measurement: on the
#: real contact operators (block on a plane, 10/50/200 rows) daqp took 0.08/0.11/0.75 ms
#: per call against OSQP's 0.46/0.68/3.85 ms, and its raw answer is already exact.
#: A QP backend needs a symmetric ``M``: pass ``solver="lemke"`` for any other.
DEFAULT_SOLVER = "daqp"

#: From this many rows an LCP that the requested QP backend misses goes to
#: :data:`LARGE_RESCUE` before the fallback. Measured on the force LCPs of a 3D slab
#: settling on a rigid cylinder (1052-1492 rows, 65-88 % active; CPU, OMP_NUM_THREADS=1):
#: daqp missed tol on one in six, and Lemke then took about 4.2 s where osqp takes 0.54 s;
#: osqp answered all twelve such step LCPs measured (644-1492 rows) to 1e-13. Below
#: 1000 rows Lemke's fallback costs well under a second (0.6 s at 644 rows).
LARGE_ROWS = 1000
#: The rescue of a large LCP (a core dependency, so always there).
LARGE_RESCUE = "osqp"


def available_solvers():
    """Return ``"lemke"`` followed by the installed qpsolvers backends.

    Examples
    --------
    >>> "lemke" in available_solvers()
    True
    """
    return ["lemke"] + qp.qp_backends()


#: qpsolvers' backends by name (for "did you mean" on a misspelt one)
_QP_NAMES = ("clarabel", "cvxopt", "daqp", "ecos", "gurobi", "highs", "hpipm", "kvxopt", "mosek",
             "osqp", "piqp", "proxqp", "qpalm", "qpoases", "qpswift", "quadprog", "scs", "sip")


def check_solver(name, what="solver"):
    """Refuse an unknown or uninstalled solver ``name`` (``what`` names the argument).

    Raises
    ------
    SolverNotFound
        An :class:`~skfem_contact.errors.LCPError` and a ``ValueError``: the one
        exception of ``solve_lcp``, ``prepare`` and ``simulate`` for this mistake.
    """
    if name == "lemke" or name in available_solvers():
        return
    import difflib
    close = difflib.get_close_matches(str(name), sorted(set(_QP_NAMES) | set(available_solvers())
                                                        | {"lemke"}), n=1)
    hint = f" Did you mean {close[0]!r}?" if close else (
        f" If it is a qpsolvers backend, install it with `pip install qpsolvers[{name}]`.")
    raise SolverNotFound(f"{what} {name!r} is not available; installed: {available_solvers()}.{hint}")


def check_options(solver, options):
    """Refuse ``solver_options`` that ``solver`` does not know, before the first step.

    Lemke takes the keywords of :func:`skfem_contact.lcp.lemke.lemke`; a QP
    backend is checked by :func:`skfem_contact.lcp.qp.check_options`.

    Raises
    ------
    ValueError
        ``options`` is not a dict of str keys, or names a setting ``solver``
        does not know or accept.
    """
    options = check_options_type(options)
    if solver != "lemke":
        qp.check_options(solver, options)
        return
    known = set(inspect.signature(lemke).parameters) - {"M", "q", "tol"}
    unknown = sorted(set(options) - known)
    if unknown:
        raise ValueError(f"solver_options: lemke has no setting {', '.join(map(repr, unknown))}; "
                         f"it knows {sorted(known)}")


def _run(M, q, solver, tol, options):
    if solver == "lemke":
        sol = lemke(M, q, tol=tol, **(options or {}))
        sol.first_residual = sol.residual
        return sol
    return qp.solve_qp_lcp(M, q, solver, tol=tol, options=options)


def solve_lcp(M, q, solver=DEFAULT_SOLVER, tol=1e-8, fallback="lemke", options=None):
    """Solve ``w = M z + q, z >= 0, w >= 0, z . w = 0``.

    Parameters
    ----------
    M : array_like, shape (n, n)
        Dense matrix. QP backends need it symmetric positive semidefinite.
    q : array_like, shape (n,)
    solver : str
        ``"lemke"`` (own complementary pivoting) or a qpsolvers backend name
        such as ``"osqp"``, ``"daqp"``, ``"quadprog"``, ``"piqp"``; default
        :data:`DEFAULT_SOLVER`, as in ``simulate``.
    tol : float
        Acceptance threshold on the relative residual (:func:`~skfem_contact.lcp.core.lcp_residual`),
        in ``(0, 1)`` (:func:`~skfem_contact.lcp.core.check_tol`).
    fallback : str or None
        Solver tried when ``solver`` fails or is inaccurate; None to raise. From
        :data:`LARGE_ROWS` rows :data:`LARGE_RESCUE` is tried first (a failed QP
        backend's Lemke fallback takes seconds there).
    options : dict, optional
        Passed to the backend (qpsolvers keyword settings, or ``lemke``'s
        ``max_pivots``); they override this module's defaults.

    Returns
    -------
    LCPSolution
        Always with ``found`` True: an inaccurate answer is never returned.

    Raises
    ------
    ValueError
        Bad shapes, non-finite entries, ``tol`` outside ``(0, 1)``, or
        non-symmetric ``M`` for a QP backend.
    SolverNotFound
        Unknown or uninstalled solver name (also a ``ValueError``).
    LCPError
        No solver reached ``tol`` (``RayTermination`` from Lemke when the LCP
        is infeasible or ``M`` is not copositive-plus).

    Examples
    --------
    >>> import numpy as np
    >>> sol = solve_lcp(np.array([[2.0, 1.0], [1.0, 2.0]]), np.array([-1.0, 1.0]))
    >>> sol.z, sol.w.round(12)            # daqp's w carries round-off: 2e-16
    (array([0.5, 0. ]), array([0. , 1.5]))
    >>> sol.found, sol.solver, sol.active
    (True, 'daqp', array([ True, False]))
    """
    t0 = time.perf_counter()
    M, q = validate(M, q, tol)
    check_solver(solver, "solver")
    if fallback is not None:
        check_solver(fallback, "fallback")
    if np.all(q >= 0):
        sol = trivial_solution(M, q, solver)
    else:
        sol = _solve_with_fallback(M, q, solver, tol, fallback, options)
    sol.time = time.perf_counter() - t0
    return sol


def _solve_with_fallback(M, q, solver, tol, fallback, options, rescue=True):
    try:
        sol = _run(M, q, solver, tol, options)
    except LCPError as err:
        if fallback is None or fallback == solver:
            raise
        first_err, first_res = err, getattr(err, "residual", float("nan"))
    else:
        sol.requested = solver
        return sol
    rescued = _rescue_large(M, q, solver, tol, fallback)
    if rescued is not None:
        rescued.requested, rescued.fell_back, rescued.first_residual = solver, True, first_res
        rescued.message = (f"{solver} failed ({first_err}); {rescued.solver} answered. "
                           f"{rescued.message}")
        return rescued
    # the requested solver's options rarely make sense for another solver
    try:
        sol = _run(M, q, fallback, tol, None)
    except LCPError as err:
        sol = None
        if rescue:                   # degenerate problems: merged rows, then regularised
            sol = _solve_merged(M, q, solver, tol, fallback, options)
            if sol is None:
                sol = _solve_regularised(M, q, solver, tol, fallback, options)
        if sol is None:
            both = LCPError(f"{first_err}; the fallback {fallback!r} failed too: {err}")
            both.residual = first_res
            raise both from err
        return sol
    sol.requested, sol.fell_back, sol.first_residual = solver, True, first_res
    sol.message = f"{solver} failed ({first_err}); {fallback} answered. {sol.message}"
    return sol


def _rescue_large(M, q, solver, tol, fallback):
    """:data:`LARGE_RESCUE`'s answer to an LCP of :data:`LARGE_ROWS` rows or more that
    ``solver`` missed, or None (a smaller LCP, the rescue is ``solver`` or ``fallback``
    already, or it misses ``tol`` too: the fallback then answers as before)."""
    if q.size < LARGE_ROWS or LARGE_RESCUE in (solver, fallback) \
            or LARGE_RESCUE not in available_solvers():
        return None
    try:
        return _run(M, q, LARGE_RESCUE, tol, None)
    except LCPError:
        return None


def duplicate_groups(M, q, rtol=1e-10):
    """Label each row by the first row that is the same constraint to round-off.

    Rows ``i`` and ``j`` are the same constraint when their rows and columns of ``M``
    and their ``q`` agree to ``rtol`` of the largest entries: two check points on one
    node, or the two contacts of a two-way pair meeting node on node. Such an ``M`` is
    singular, and degenerate pivoting (Lemke) or a dual active set (daqp) may then
    miss the tolerance (property suite: axisymmetric cylinders, residual 8e-6).
    Candidates are paired by their diagonal and ``q`` first, so the cost is
    ``O(n log n)`` plus a row comparison per candidate pair.
    """
    if not (isinstance(rtol, (int, float)) and 0.0 < rtol < 1.0):
        raise ValueError(f"rtol must be a number in (0, 1), got {rtol!r}")
    n = q.size
    label = np.arange(n)
    if n < 2:
        return label
    tm, tq = rtol * max(np.abs(M).max(), 1e-300), rtol * max(np.abs(q).max(), 1e-300)
    d = np.diag(M)
    order = np.lexsort((q, d))
    for a, b in zip(order[:-1], order[1:]):
        i, j = label[a], b
        if (abs(d[i] - d[j]) <= tm and abs(q[i] - q[j]) <= tq
                and np.abs(M[i] - M[j]).max() <= tm and np.abs(M[:, i] - M[:, j]).max() <= tm):
            label[j] = i
    return label


def _solve_merged(M, q, solver, tol, fallback, options):
    """The LCP with each group of duplicate rows merged into one, or None.

    The merged problem is solved and its multiplier shared evenly by the group (a
    mirror-symmetric pair stays symmetric); the answer is returned only if it passes
    the whole problem's check (:func:`~skfem_contact.lcp.core.make_solution`).
    """
    label = duplicate_groups(M, q)
    keep = np.flatnonzero(label == np.arange(q.size))
    if keep.size == q.size:
        return None
    try:
        sub = _solve_with_fallback(M[np.ix_(keep, keep)], q[keep], solver, tol, fallback, options,
                                   rescue=False)
    except LCPError:
        return None
    count = np.bincount(label, minlength=q.size)
    z = sub.z[np.searchsorted(keep, label)] / count[label]
    sol = make_solution(M, q, z, tol, sub.solver, requested=solver)
    if not sol.found:
        return None
    sol.fell_back = True
    sol.message = f"{q.size - keep.size} duplicate rows merged; {sub.solver} answered"
    return sol


def _solve_regularised(M, q, solver, tol, fallback, options):
    """The LCP of ``M + eps I`` (``eps`` 1e-10, 1e-8, 1e-6 of the mean diagonal), or None.

    Rows that are nearly one constraint (two-way contact on matching meshes: rows equal
    to 2e-5) leave ``M`` singular to round-off (condition 1e16), and no solver meets a
    relative residual of 1e-8 on it. The regularised problem is strictly convex, so it
    has one answer and the solvers reach it; that answer is accepted only if it passes
    the check on the original ``M`` (:func:`~skfem_contact.lcp.core.make_solution`),
    which it does when ``eps z`` is below ``tol`` of the slack scale, and only if
    ``eps z`` is below ``tol`` of the deepest ``-q``: an infeasible problem (a rigid
    body crushed between closing walls) has ``z ~ 1/eps``, and must still fail.
    """
    d = float(np.mean(np.abs(np.diag(M)))) if q.size else 0.0
    if not d > 0.0:
        return None
    for rel in (1e-10, 1e-8, 1e-6):
        try:
            sub = _solve_with_fallback(M + rel * d * np.eye(q.size), q, solver, tol, fallback,
                                       options, rescue=False)
        except LCPError:
            continue
        sol = make_solution(M, q, sub.z, tol, sub.solver, requested=solver)
        # the residual is judged on the answer's own force scale, which an infeasible
        # problem inflates to 1/eps: the shift eps z must be round-off of the gaps
        shift = rel * d * float(np.abs(sub.z).max(initial=0.0))
        if sol.found and shift <= tol * float(np.max(-q, initial=0.0)):
            sol.fell_back = True
            sol.message = f"regularised by {rel:.0e} of the mean diagonal; {sub.solver} answered"
            return sol
    return None
