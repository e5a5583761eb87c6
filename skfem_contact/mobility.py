"""Responses of the constrained system to the contact rows' unit loads.

For a gap-row matrix ``D`` (m x n) the condensed operators of the step need
``W = A*^{-1} D^T`` (n x m), the paper's ``M* D^T`` with ``A = K*`` or the
jump's ``Mc^{-1} D^T`` with ``A = M``. With the mean-axis constraint (eq. 94)

    A*^{-1} = A^{-1} - Z S^{-1} M1^T A^{-1},    Z = A^{-1} M1^T,  S = M1 Z,

so ``W = R - Z c`` with the unconstrained response ``R = A^{-1} D^T`` and the
rank-3-per-body correction ``c = S^{-1} M1^T R`` (3 x m per body).

Why the split: the response ``R`` to a unit load decays exponentially away
from the load (near the explicit limit ``K*`` is mass-dominated, and the
inverse of a consistent mass matrix decays by a fixed factor per element),
while ``W``, through the global rigid-mode correction, is dense. On the bench
block (1e4 DOFs, 71 rows) ``R`` keeps 14 % of its entries, and ``W P`` after
the ``K*`` solve took 0.36 ms dense against 0.10 ms as ``R P - Z (c P)``, on a
step of 1.5 ms. Entries of ``R`` below ``DROP`` times their column's largest
are round-off and are dropped; where ``R`` stays dense (small meshes, large
``dt``) it is kept dense.
"""
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

#: Entries of a unit-load response below this fraction of its largest are dropped.
DROP = 1e-16
#: Responses are stored sparse when at most this fraction of entries is kept.
SPARSE_DENSITY = 0.3
#: Unit loads solved together: bounds the dense scratch to n x CHUNK.
CHUNK = 64


class Response:
    """``W = R - Z c`` (n x m), applied to vectors without being formed.

    ``R`` is a CSC matrix or an array; ``Z`` is (n, k) and ``c`` (k, m), k the
    number of mean-axis constraints (0 without a floating frame).
    """

    def __init__(self, R, Z, c):
        self.R, self.Z, self.c = R, Z, c
        self.shape = R.shape

    def __matmul__(self, x):
        """``W x`` for one vector ``x`` of length m."""
        out = self.R @ x
        return out - self.Z @ (self.c @ x) if self.c.shape[0] else out

    def rmatvec(self, y):
        """``W^T y`` for one vector ``y`` of length n."""
        out = self.R.T @ y
        return out - self.c.T @ (self.Z.T @ y) if self.c.shape[0] else out

    def rows(self, D):
        """``D W``, dense (D.shape[0], m)."""
        DR = D @ self.R
        DR = DR.toarray() if sp.issparse(DR) else np.asarray(DR)
        return DR - (D @ self.Z) @ self.c if self.c.shape[0] else DR

    def toarray(self):
        R = self.R.toarray() if sp.issparse(self.R) else self.R
        return R - self.Z @ self.c if self.c.shape[0] else R


class Mobility:
    """Unconstrained responses ``A^{-1} e_j`` to unit loads on single DOFs, each solved once.

    ``solver`` is a :class:`~skfem_contact.system.ConstrainedSolver`. Then
    ``A^{-1} D^T = R[:, dofs] D[:, dofs]^T`` for any gap rows ``D``: when rotation
    or sliding changes ``D`` but not the DOFs it touches, the condensed operators
    are rebuilt by products, without a single new solve.
    """

    def __init__(self, solver, n):
        self.solver, self.n = solver, n
        self.slot = -np.ones(n, dtype=np.int64)
        self._dense = np.zeros((n, 0))   # storage with room to grow; R is its filled part
        self.R = self._dense
        self._decided = False
        self.solves = 0

    def apply(self, D):
        """The :class:`Response` ``A*^{-1} D^T`` of the rows ``D``."""
        D = D.tocsr()
        dofs = np.unique(D.indices)          # the columns D touches
        missing = dofs[self.slot[dofs] < 0]
        for start in range(0, missing.size, CHUNK):
            part = missing[start:start + CHUNK]
            self._append(part, self._responses(part))
        R = self.R[:, self.slot[dofs]] @ D[:, dofs].T
        if sp.issparse(R):
            R = R.tocsc() if R.nnz <= SPARSE_DENSITY * R.shape[0] * R.shape[1] else R.toarray()
        else:
            R = np.asarray(R)
        return Response(R, *self._correction(R))

    def _responses(self, dofs):
        """``A^{-1} e_j`` for ``j`` in ``dofs``, round-off entries zeroed, (n, dofs.size)."""
        E = np.zeros((self.n, dofs.size))
        E[dofs, np.arange(dofs.size)] = 1.0
        X = self.solver.raw_solve(E)
        X[np.abs(X) <= DROP * np.abs(X).max(axis=0, initial=0.0)] = 0.0
        self.solves += dofs.size
        return X

    def _append(self, dofs, X):
        if not self._decided:        # the first responses decide the storage
            if np.count_nonzero(X) <= SPARSE_DENSITY * X.size:
                self.R = sp.csc_matrix((self.n, 0))
            self._decided = True
        k = self.R.shape[1]
        if sp.issparse(self.R):
            self.R = sp.hstack([self.R, sp.csc_matrix(X)], format="csc")
        else:
            # contact that spreads adds a few DOFs per step: grow by doubling, not copying
            if k + dofs.size > self._dense.shape[1]:
                grown = np.zeros((self.n, max(2 * self._dense.shape[1], k + dofs.size)))
                grown[:, :k] = self._dense[:, :k]
                self._dense = grown
            self._dense[:, k:k + dofs.size] = X
            self.R = self._dense[:, :k + dofs.size]
        self.slot[dofs] = k + np.arange(dofs.size)

    def _correction(self, R):
        s = self.solver
        if s.S is None:
            return np.zeros((self.n, 0)), np.zeros((0, R.shape[1]))
        M1R = s.M1T.T @ R
        M1R = M1R.toarray() if sp.issparse(M1R) else np.asarray(M1R)
        return np.asarray(s.Z), sla.cho_solve(s.S, M1R)
