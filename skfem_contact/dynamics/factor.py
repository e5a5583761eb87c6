"""Which sparse factorisation solves with an SPD matrix (``K*``, ``M``): by dimension.

2D and axisymmetric systems are factorised by SuperLU with the MMD ordering on
``A^T + A``, eliminated on the diagonal from :data:`SYMMETRIC_MIN_DOFS` up and
with partial pivoting below (:func:`splu_solve`). A 3D body's fill-in makes that
dear (``bench --solid
--factorisations``: at 1e4 DOFs 3.9 s and 22 ms a solve, against 0.4 s and 8 ms
for MKL's PARDISO, and at 1e5 DOFs 9 s against 55 s for CHOLMOD), so a 3D system takes, in this order:

1. PARDISO's Cholesky (``pypardiso``, the optional extra ``pardiso``), when installed,
   from :data:`PARDISO_MIN_DOFS` up;
2. CHOLMOD (``scikit-sparse``, the optional extra ``cholmod``), when installed;
3. SuperLU as in 2D.

Each is a direct factorisation of the same SPD matrix, so the answers agree to
round-off (tests/test_perf.py). A backend that refuses the matrix (not SPD, say)
falls through to the next; SuperLU takes anything non-singular.
"""
import os
import weakref

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: The 3D backends, in order of preference (:func:`spd_solve`).
BACKENDS_3D = ("pardiso", "cholmod", "splu")
#: Below this many DOFs PARDISO is passed over: its fixed cost per solve (0.3 ms) is more
#: than a solve costs SuperLU or CHOLMOD there (0.2 ms at 1e3 DOFs, 3D).
PARDISO_MIN_DOFS = 5000


#: From this many DOFs up a 2D system is eliminated on the diagonal (:func:`splu_solve`).
#: Below, a solve costs less than the step's Python around it (0.15 against 0.12 ms at
#: 1e3 DOFs), and partial pivoting keeps the small scenes' answers bit for bit the
#: ones the test suite was built on: a node-on-node pair of twin rows (tests/
#: test_random_scenes.py, ``test_redundant_rows_take_one_split``) is sensitive to the
#: factor's round-off beyond its one-ulp twin (see the release notes).
SYMMETRIC_MIN_DOFS = 5000


def splu_solve(A):
    """SuperLU's solve with ``A`` (CSC), MMD ordering on ``A^T + A``: the 2D factorisation.

    From :data:`SYMMETRIC_MIN_DOFS` up, eliminated symmetrically on the diagonal
    (``SymmetricMode``, no threshold pivoting): for an SPD ``A`` this is
    Cholesky's elimination, backward stable without pivoting, and its solve is
    1.3x (a 1e4-DOF block) to 3.4x (a 1.7e4-DOF disk) faster than with partial
    pivoting, whose row exchanges spoil the ordering's fill. Answers move by
    round-off (1e-16 of ``x`` a solve). A matrix that is not SPD (a pivot off the
    diagonal or not positive: by Sylvester's law its inertia is in the pivots) is
    factorised again with partial pivoting, which takes anything non-singular.
    """
    if A.shape[0] >= SYMMETRIC_MIN_DOFS:
        try:
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options=dict(SymmetricMode=True))
            if _positive_diagonal_pivots(lu):
                return lu.solve
        except RuntimeError:            # a zero pivot: not SPD
            pass
    return spla.splu(A, permc_spec="MMD_AT_PLUS_A").solve


def _positive_diagonal_pivots(lu):
    """Whether SuperLU's ``lu`` took every pivot on the diagonal and each is > 0 (``A`` SPD)."""
    return bool(np.array_equal(lu.perm_r, lu.perm_c) and (lu.U.diagonal() > 0.0).all())


def _pardiso_solve(A):
    """PARDISO's Cholesky of the SPD ``A``; ``None`` if pypardiso is absent or refuses ``A``."""
    try:
        import pypardiso
    except ImportError:
        return None
    solver = _pardiso_solver(pypardiso)                # real SPD: Cholesky
    U = sp.triu(A, format="csr")                       # PARDISO reads the upper triangle
    U.sort_indices()
    try:
        solver.factorize(U)
    except pypardiso.pardiso_wrapper.PyPardisoError:
        solver.free_memory(everything=True)
        return None
    def solve(b):
        b = np.asarray(b, dtype=float)
        solver.set_phase(33)                           # back-substitution only
        # (solver.solve would first compare U with the factorised matrix, every call)
        return solver._call_pardiso(U, np.asfortranarray(b))
    # the solver object keeps MKL's factor outside Python's heap: free it when the solve
    # goes. (Tied to the solver itself, the finaliser's bound method kept the solver alive,
    # and every factor stayed until exit: 7 GB of a freed 3e5-DOF model's K* and M.)
    weakref.finalize(solve, solver.free_memory, True)
    return solve


def _cholmod_solve(A):
    """CHOLMOD's Cholesky of the SPD ``A``; ``None`` if scikit-sparse is absent or refuses ``A``."""
    try:
        from sksparse.cholmod import CholmodNotPositiveDefiniteError, cholesky
    except ImportError:
        return None
    try:
        factor = cholesky(A)
    except CholmodNotPositiveDefiniteError:
        return None

    def solve(b):
        return factor(np.asarray(b, dtype=float))
    return solve


#: The path of MKL's runtime once pypardiso has found it (:func:`_pardiso_solver`).
_MKL_RT = []


def _pardiso_solver(pypardiso):
    """A new SPD ``PyPardisoSolver``. Each one searches the whole environment for MKL's
    runtime (0.4 s on a virtualenv with scipy and MKL) unless ``PYPARDISO_MKL_RT`` names it:
    the first one's path is kept and lent to the others for the call."""
    if not _MKL_RT or "PYPARDISO_MKL_RT" in os.environ:
        solver = pypardiso.PyPardisoSolver(mtype=2)
        _MKL_RT[:] = [solver.libmkl._name]
        return solver
    os.environ["PYPARDISO_MKL_RT"] = _MKL_RT[0]
    try:
        return pypardiso.PyPardisoSolver(mtype=2)
    finally:
        del os.environ["PYPARDISO_MKL_RT"]


_FACTORISERS = {"pardiso": _pardiso_solve, "cholmod": _cholmod_solve, "splu": splu_solve}


def spd_solve(A, dim=2, backends=None):
    """``solve(b) = A^{-1} b`` for a sparse SPD ``A`` of a ``dim``-dimensional system.

    Parameters
    ----------
    A : scipy.sparse matrix, (n, n)
        Symmetric positive definite (``K*``, ``K* + c C`` or a mass matrix), in any units.
    dim : int
        2 (plane and axisymmetric models: SuperLU, bitwise as before) or 3.
    backends : sequence of str, optional
        For ``dim == 3``: the order to try (default :data:`BACKENDS_3D`); ``"splu"``
        is always the last resort.

    Returns
    -------
    solve : callable
        ``solve(b)`` for ``b`` of shape (n,) or (n, k), in ``b``'s units over ``A``'s.
    """
    A = sp.csc_matrix(A)
    if dim != 3:
        return splu_solve(A)
    order = BACKENDS_3D if backends is None else tuple(backends)
    for name in order:
        if name not in _FACTORISERS:
            raise ValueError(f"backends must name some of {sorted(_FACTORISERS)}, got {name!r}")
    for name in order:
        if name == "pardiso" and A.shape[0] < PARDISO_MIN_DOFS:
            continue
        solve = _FACTORISERS[name](A)
        if solve is not None:
            return solve
    return splu_solve(A)
