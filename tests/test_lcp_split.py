"""The least-norm split of redundant rows (``lcp/split.py``), against a second method.

Where the closed rows of a PSD LCP are dependent, the solvers return different
splits of one force. The reference here is independent of all of them: the
least-norm solution computed with ``numpy.linalg.lstsq`` on the rows the planted
solution closes.
"""
import numpy as np
import pytest

from skfem_contact.lcp import available_solvers, solve_lcp
from skfem_contact.lcp.core import make_solution
from skfem_contact.lcp.split import least_norm_split

SOLVERS = [s for s in available_solvers()]


def duplicated(seed, n=6, copies=2, eps=0.0):
    """``M = D A D^T`` with ``copies`` near-copies (differing by ``eps``) of the first
    row of ``D`` and a ``q`` that closes every row: the motion ``A D^T z`` is unique,
    the split of the copies' force is not."""
    rng = np.random.default_rng(seed)
    D = rng.standard_normal((n, 2 * n))
    D = np.vstack([D] + [D[:1] + eps * rng.standard_normal((1, 2 * n)) for _ in range(copies - 1)])
    A = np.diag(rng.uniform(0.5, 2.0, 2 * n))
    M = D @ A @ D.T
    z_true = np.concatenate([rng.uniform(0.5, 1.5, n), np.zeros(copies - 1)])
    q = -M @ z_true
    return 0.5 * (M + M.T), q, D, A


@pytest.mark.parametrize("seed", range(6))
def test_every_solver_gives_the_least_norm_split(seed):
    M, q, D, A = duplicated(seed)
    ref = np.linalg.lstsq(M, -q, rcond=1e-10)[0]      # every row closed: min-norm on all
    answers = []
    for solver in SOLVERS:
        sol = solve_lcp(M, q, solver=solver, tol=1e-10)
        split = least_norm_split(M, q, sol, 1e-10)
        assert split.found and split.residual <= 1e-10
        assert np.allclose(split.z, ref, rtol=0, atol=1e-8 * np.abs(ref).max()), solver
        answers.append(split.z)
    # the copies share their force evenly, whatever split a solver returned
    assert np.allclose(answers[0][0], answers[0][-1], rtol=1e-8)


def test_the_split_keeps_the_motion():
    M, q, D, A = duplicated(3)
    sol = solve_lcp(M, q, solver="lemke", tol=1e-10)
    split = least_norm_split(M, q, sol, 1e-10)
    motion = A @ D.T @ sol.z
    assert not np.allclose(sol.z, split.z)              # Lemke's vertex is another split
    assert np.allclose(A @ D.T @ split.z, motion, rtol=0, atol=1e-9 * np.abs(motion).max())


def test_independent_rows_are_left_as_they_are():
    rng = np.random.default_rng(0)
    B = rng.standard_normal((8, 8))
    M = B @ B.T + np.eye(8)
    q = rng.standard_normal(8)
    sol = solve_lcp(M, q, solver="lemke", tol=1e-10)
    assert least_norm_split(M, q, sol, 1e-10) is sol


def test_nearly_dependent_rows_keep_their_exact_answer():
    """Rows apart by more than ``tol`` are not treated as copies: the answer stays the
    unique one (a split would move the gaps by more than the tolerance)."""
    M, q, _, _ = duplicated(1, eps=1e-3)
    exact = np.linalg.solve(M, -q)
    sol = least_norm_split(M, q, solve_lcp(M, q, solver="lemke", tol=1e-10), 1e-10)
    assert np.allclose(sol.z, exact, rtol=1e-6)


def test_a_closed_row_at_zero_force_keeps_zero_force():
    """Two copies of a row, and a third row closed (w = 0) at zero force: the least-norm
    answer splits the copies' force evenly and leaves the third row unloaded."""
    M = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 2.0]])
    q = np.array([-1.0, -1.0, -1.0])                   # z = (1, 0, 0): w = (0, 0, 0)
    sol = make_solution(M, q, [1.0, 0.0, 0.0], 1e-10, "lemke")
    out = least_norm_split(M, q, sol, 1e-10)
    assert out.found and out.polished
    assert np.allclose(out.z, [0.5, 0.5, 0.0], rtol=0, atol=1e-12)


def test_nonsense_is_refused_naming_the_argument():
    M, q, _, _ = duplicated(0)
    sol = solve_lcp(M, q, solver="lemke", tol=1e-10)
    with pytest.raises(ValueError, match="tol"):
        least_norm_split(M, q, sol, 2.0)
    with pytest.raises(ValueError, match="sol"):
        least_norm_split(M[:-1, :-1], q[:-1], sol, 1e-10)
