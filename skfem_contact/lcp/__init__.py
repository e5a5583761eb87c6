"""Linear complementarity problems ``w = M z + q, z, w >= 0, z . w = 0``.

``solve_lcp`` dispatches to our own lexicographic Lemke pivoting or to a
qpsolvers backend (symmetric PSD ``M``), checks every answer with the
unit-free :func:`lcp_residual`, and falls back when an answer misses ``tol``.
"""

from .core import DEFAULT_SOLVER, LCPSolution, available_solvers, lcp_residual, solve_lcp
from .lemke import lemke

__all__ = ["DEFAULT_SOLVER", "LCPSolution", "available_solvers", "lcp_residual", "lemke", "solve_lcp"]
