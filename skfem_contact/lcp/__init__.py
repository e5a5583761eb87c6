"""Linear complementarity problems ``w = M z + q, z, w >= 0, z . w = 0``.

``solve_lcp`` dispatches to our own lexicographic Lemke pivoting or to a
qpsolvers backend (symmetric PSD ``M``), checks every answer with the
unit-free :func:`lcp_residual`, and falls back when an answer misses ``tol``.

Layers, each importing only those below it: :mod:`.core` (result type,
residual, input checks), then :mod:`.lemke` and :mod:`.qp` (the solvers),
then :mod:`.dispatch` (the registry, the default solver, ``solve_lcp``).
"""

from .core import LCPSolution, check_tol, lcp_residual
from .dispatch import (DEFAULT_SOLVER, LARGE_RESCUE, LARGE_ROWS, available_solvers,
                       check_options, check_solver, solve_lcp)
from .lemke import lemke

__all__ = ["DEFAULT_SOLVER", "LARGE_RESCUE", "LARGE_ROWS", "LCPSolution", "available_solvers",
           "check_options", "check_solver", "check_tol", "lcp_residual", "lemke", "solve_lcp"]
