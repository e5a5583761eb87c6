"""One answer where redundant rows leave the LCP's multipliers free: the least-norm split.

Two rows that constrain the same motion (a node meeting a node, checked from
both bodies by a mirror pair of contacts) make ``M`` singular to round-off on
the closed rows: any split of the force between them solves the LCP, and
each solver returns its own (Lemke a vertex, a QP backend an interior
point). As soon as the bodies deform the two rows differ slightly, and the
split then moves the motion by about ``sqrt(lambda) |dz|`` while the gaps
change only by ``lambda |dz|``, below every residual test (``lambda`` the
small eigenvalue of the closed block). So the motion came to depend on which
solver answered and on which open rows were in the problem: 4.4e-9 of the
velocity in 15 steps between the library and the skip-off run of a 10^4
property scene, growing twofold per step.

:func:`least_norm_split` replaces such an answer by the least-norm solution
of the closed rows, with the block's directions below ``tol`` of its largest
eigenvalue left out (they change no gap beyond ``tol``). It is unique, and
continuous in ``M`` and ``q``: any solver on any superset of rows gives it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .core import check_tol, make_solution, residual_scales

#: Smallest squared Cholesky pivot of the closed block (unit diagonal) at which its
#: rows count as independent: above it every solver's answer is unique to
#: ``eps / DEPENDENT`` and is kept as it is.
DEPENDENT = 1e-6


def least_norm_split(M, q, sol, tol):
    """``sol``, or the least-norm solution on its closed rows where they are dependent.

    Parameters
    ----------
    M : ndarray, shape (n, n)
        Symmetric positive semidefinite LCP matrix.
    q : ndarray, shape (n,)
    sol : LCPSolution
        An accepted answer of ``(M, q)``.
    tol : float
        The residual tolerance the answer met; also the relative eigenvalue
        below which a direction of the closed block is treated as null.

    Raises
    ------
    ValueError
        ``tol`` outside (0, 1), or ``sol`` not an answer of this problem's size.

    Returns
    -------
    LCPSolution
        ``sol`` itself when its closed rows (``z`` basic or ``w`` zero to ``tol``)
        are independent, or when the least-norm solution is not an answer
        (a negative multiplier, a residual above ``tol``); else that solution,
        with ``polished`` True and the solver's name kept.

    Examples
    --------
    Two copies of one row: a vertex answer becomes the even split.

    >>> import numpy as np
    >>> from skfem_contact.lcp.core import make_solution
    >>> M, q = np.ones((2, 2)), np.array([-1.0, -1.0])
    >>> least_norm_split(M, q, make_solution(M, q, [1.0, 0.0], 1e-8, "lemke"), 1e-8).z
    array([0.5, 0.5])
    """
    check_tol(tol)
    if sol.z.shape != q.shape or M.shape != (q.size, q.size):
        raise ValueError(f"sol: an answer of {sol.z.shape} for q of {q.shape} and M of {M.shape}")
    ws, _ = residual_scales(M, q, sol.z)
    closed = np.flatnonzero(sol.active | (sol.w <= tol * ws))
    if closed.size < 2:
        return sol
    # every row closed (an impact's, a patch in full contact): the block is M itself, read only
    block = M if closed.size == q.size else M[np.ix_(closed, closed)]
    d = np.sqrt(block.diagonal())
    if not (d > 0.0).all():
        return sol
    unit = block / (d[:, None] * d)             # np.outer's own products
    try:
        if np.diag(np.linalg.cholesky(unit)).min() ** 2 > DEPENDENT:
            return sol
    except np.linalg.LinAlgError:
        pass
    ev, V = np.linalg.eigh(unit)
    keep = ev > tol * ev[-1]
    y = V[:, keep] @ ((V[:, keep].T @ (-q[closed] / d)) / ev[keep])
    if y.min(initial=0.0) < -tol * np.abs(y).max(initial=0.0):
        return sol
    z = np.zeros_like(sol.z)
    z[closed] = np.maximum(y, 0.0) / d
    split = make_solution(M, q, z, tol, sol.solver)
    if not split.found:
        return sol
    return replace(sol, z=split.z, w=split.w, residual=split.residual, active=split.active,
                   polished=True)
