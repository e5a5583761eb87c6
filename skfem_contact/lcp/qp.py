"""The LCP with symmetric PSD ``M`` as the QP ``min z'Mz/2 + q'z, z >= 0``.

Backends come from qpsolvers.  The problem is scaled to ``(M / d, q / ws)``
first: in SI units ``M`` can be ~1e-8 and first-order solvers such as OSQP
then stop on absolute tolerances long before the answer is meaningful.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from ..errors import LCPError
from .core import check_options_type, lcp_scales, make_solution

# Settings that make each backend accurate enough for tol ~ 1e-8 after polish.
# OSQP's own polish is off: OSQP 1.1 prints "Polishing not needed" from C on
# every fully active problem, and our exact active-set polish below does the job.
_DEFAULTS = {
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": False,
             "max_iter": 100000},
    "piqp": {"eps_abs": 1e-10, "eps_rel": 1e-10},
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
}


def qp_backends():
    """Installed qpsolvers backends (empty when qpsolvers is missing)."""
    try:
        import qpsolvers
    except ImportError:
        return []
    return list(qpsolvers.available_solvers)


def _check_symmetric(M):
    asym = np.max(np.abs(M - M.T)) if M.size else 0.0
    if asym > 1e-10 * np.max(np.abs(M)):
        raise ValueError(
            f"M must be symmetric for a QP solver (||M - M'||_inf = {asym:.3g}); "
            "use solver='lemke' for a non-symmetric M")


def _iterations(extras):
    """Backend iteration count when its ``extras`` expose one, else -1."""
    if "iterations" in extras:  # quadprog: (iterations, constraint drops)
        return int(np.ravel(extras["iterations"])[0])
    info = extras.get("info")
    for name in ("iter", "iterations"):
        if hasattr(info, name):
            return int(getattr(info, name))
    return -1


def _not_numerical():
    """Exceptions that say a backend call is wrong, not that the numbers defeated it.

    These are raised: absorbed, a bad setting or a broken install would become a
    silent Lemke fallback on every step. Every other exception (qpsolvers'
    ``ProblemError``/``SolverError``, OSQP's ``OSQPException`` on a non-convex
    problem, quadprog's ``ValueError``, ...) is a numerical failure that falls
    back to Lemke. Unknown or ill-typed settings are refused before the first
    step (:func:`check_options`), so none can hide behind a ``ValueError``.
    """
    from qpsolvers.exceptions import NoSolverSelected, ParamError
    from qpsolvers.exceptions import SolverNotFound as QPSolverNotFound
    return (TypeError, AttributeError, ImportError, NameError, LookupError, NotImplementedError,
            ParamError, QPSolverNotFound, NoSolverSelected)


#: (solver, option names) that :func:`check_options` has passed
_CHECKED = set()


def _call_backend(Ms, qs, solver, options):
    """Run the backend on the scaled QP; return ``(x or None, found, iters, note)``."""
    import qpsolvers
    import scipy.sparse as sp

    if (solver, tuple(sorted(options or ()))) not in _CHECKED:
        # a direct solve_lcp call gets the check simulate makes up front, once per key set
        check_options(solver, options or {})
    n = qs.shape[0]
    P = Ms if solver in qpsolvers.dense_solvers else sp.csc_matrix(Ms)
    problem = qpsolvers.Problem(P, qs, lb=np.zeros(n))
    kwargs = {**_DEFAULTS.get(solver, {}), **(options or {})}
    try:
        with warnings.catch_warnings():
            # failures are judged by the residual, not by backend warnings
            warnings.simplefilter("ignore")
            res = qpsolvers.solve_problem(problem, solver=solver, verbose=False,
                                          **kwargs)
    except Exception as err:
        if isinstance(err, _not_numerical()):
            raise
        return None, False, -1, f"{solver} raised {type(err).__name__}: {err}"
    x = None if res.x is None else np.asarray(res.x, float)
    if x is not None and (x.shape != (n,) or not np.all(np.isfinite(x))):
        x = None
    note = "" if res.found else f"{solver} reported no solution"
    return x, bool(res.found), _iterations(res.extras or {}), note


def _declared_settings(solver):
    """The setting names a backend declares, or None where it declares none.

    Only needed where a backend ignores an unknown setting silently (PIQP
    does, through qpsolvers); the others raise, and the probe catches that.
    """
    if solver == "piqp":
        import piqp
        names = set()
        for cls in (piqp.DenseSolver, piqp.SparseSolver):
            names |= {a for a in dir(cls().settings) if not a.startswith("_")}
        return names
    return None


def _probe(solver, options):
    """Run ``solver`` with ``options`` on a tiny LCP; return the exception, or None."""
    M, q = np.array([[2.0, 1.0], [1.0, 2.0]]), np.array([-1.0, 1.0])
    import qpsolvers
    kwargs = {**_DEFAULTS.get(solver, {}), **options}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            qpsolvers.solve_problem(qpsolvers.Problem(M, q, lb=np.zeros(2)), solver=solver,
                                    verbose=False, **kwargs)
    except Exception as err:      # noqa: BLE001 -- any refusal of the settings is reported
        return err
    return None


def check_options(solver, options):
    """Refuse ``solver_options`` that the QP backend ``solver`` does not know.

    The backend is checked against the settings it declares (where it declares
    them) and then run once with each setting on a tiny problem: a setting
    it refuses (an unknown keyword, a wrong type) is a ``ValueError`` that
    names it. Settings that merely make the tiny problem fail numerically
    are accepted: that is what the residual check and the fallback are for.
    Lemke's settings are checked by :func:`skfem_contact.lcp.dispatch.check_options`.

    Raises
    ------
    ValueError
        ``options`` is not a dict of str keys, or names a setting ``solver``
        does not know or accept.
    RuntimeError
        ``solver`` refuses this module's own default settings.
    """
    options = check_options_type(options)
    if (solver, ()) not in _CHECKED:
        # our own defaults too: a setting renamed by a backend release would otherwise
        # turn every step into a silent fallback
        err = _probe(solver, {})
        if err is not None:
            raise RuntimeError(f"{solver} refuses skfem_contact's default settings "
                               f"{_DEFAULTS.get(solver)}: {type(err).__name__}: {err}") from err
        _CHECKED.add((solver, ()))
    if not options:
        return
    known = _declared_settings(solver)
    unknown = sorted(set(options) - known) if known is not None else []
    if unknown:
        raise ValueError(f"solver_options: {solver} has no setting {', '.join(map(repr, unknown))}; "
                         f"it knows {sorted(known)}")
    for key, value in options.items():
        err = _probe(solver, {key: value})
        if err is not None:
            raise ValueError(f"solver_options: {solver} refuses the setting {key}={value!r}: "
                             f"{type(err).__name__}: {err}") from err
    err = _probe(solver, options)
    if err is not None:
        raise ValueError(f"solver_options: {solver} refuses the settings {options!r} together: "
                         f"{type(err).__name__}: {err}") from err
    _CHECKED.add((solver, tuple(sorted(options))))


def _active_set_polish(Ms, qs, x):
    """Solve the reduced system on ``A = {x > w}`` (scaled units); z elsewhere 0."""
    A = x > Ms @ x + qs
    z = np.zeros_like(x)
    if A.any():
        MAA = Ms[np.ix_(A, A)]
        try:
            z[A] = np.linalg.solve(MAA, -qs[A])
        except np.linalg.LinAlgError:  # singular M_AA: take the min-norm answer
            z[A] = np.linalg.lstsq(MAA, -qs[A], rcond=None)[0]
    return z


def solve_qp_lcp(M, q, solver, tol=1e-8, options=None):
    """Solve the LCP ``(M, q)`` with qpsolvers backend ``solver``.

    ``M`` must be symmetric (checked) and positive semidefinite (not
    checked: a non-convex QP shows up as a failed residual check).

    Returns
    -------
    LCPSolution
        With ``found`` True.

    Raises
    ------
    ValueError
        ``M`` is not symmetric.
    LCPError
        Neither the backend's answer nor its active-set polish meets ``tol``;
        the exception's ``residual`` attribute holds the raw answer's residual.
    """
    t0 = time.perf_counter()
    _check_symmetric(M)
    ws, zs = lcp_scales(M, q)
    Ms, qs = M * (zs / ws), q / ws
    x, found, iters, note = _call_backend(Ms, qs, solver, options)
    first = float("nan")
    if x is not None:
        # z >= 0 is the QP's bound: clip round-off below it (OSQP returns -4e-12)
        x = np.maximum(x, 0.0)
        sol = make_solution(M, q, x * zs, tol, solver, iterations=iters)
        first = sol.residual
        if found and not sol.found:
            note = f"{solver} reported success but residual is {first:.3g}"
        # Polish all but round-off answers: the backend stops on tolerances relative to
        # the scaled problem (max|q|, far-open gaps included), the residual judges the
        # forces on their own scale; the exact active-set solve removes the difference.
        if sol.residual > 1e-4 * tol:
            polished = make_solution(M, q, np.maximum(_active_set_polish(Ms, qs, x), 0.0) * zs,
                                     tol, solver, iterations=iters, polished=True)
            if polished.residual <= sol.residual:
                sol = polished
        if sol.found:
            sol.first_residual, sol.message = first, note
            sol.time = time.perf_counter() - t0
            return sol
    err = LCPError(f"QP solver {solver!r} found no acceptable LCP solution "
                   f"(residual {first:.3g}, tol {tol:g}; {note or 'polish failed'})")
    err.residual = first
    raise err
