"""Responses of the constrained system to the contact rows' unit loads.

For a gap-row matrix ``D`` (m x n) the condensed operators of the step need
``W = A*^{-1} D^T`` (n x m), the paper's ``M* D^T`` with ``A = K*`` or the
jump's ``Mc^{-1} D^T`` with ``A = M``. With the mean-axis constraint (eq. 94)

    A*^{-1} = A^{-1} - Z S^{-1} M1^T A^{-1},    Z = A^{-1} M1^T,  S = M1 Z,

so ``W = R - Z c`` with the unconstrained response ``R = A^{-1} D^T`` and the
rank-3-per-body correction ``c = S^{-1} M1^T R`` (3 x m per body).

:class:`Mobility` keeps the responses ``A^{-1} e_j`` of the DOFs the rows have
touched, each solved once; a row matrix ``D`` then only adds the sparse map
``T`` from those responses to its rows, ``R = R_store T``. When rotation or
sliding changes ``D``, only ``T`` changes: no solve and no product over the
mesh, and ``W P`` reads only the responses of the rows that carry force.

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
import scipy.sparse as sp

from .system import _cho_solve

#: Entries of a unit-load response below this fraction of its largest are dropped.
DROP = 1e-16
#: Responses are stored sparse when at most this fraction of entries is kept.
SPARSE_DENSITY = 0.3
#: Unit loads solved together: bounds the dense scratch to n x CHUNK.
CHUNK = 64


class Response:
    """``W = R[:, slots] T - Z c`` (n x m), applied to vectors without being formed.

    Built by :meth:`Mobility.apply`. ``slots`` are the stored unit-load
    responses the rows use and ``T`` (slots x m, dense: the contact surface
    is small) maps them to the rows; ``Z`` is (n, k) and ``c`` (k, m), k the
    number of mean-axis constraints (0 without a floating frame).
    """

    def __init__(self, mob, slots, T, c):
        self.mob, self.slots, self.T, self.c, self.Z = mob, slots, T, c, mob.Z
        self.shape = (mob.n, T.shape[1])
        self._gram = None

    def __matmul__(self, x):
        """``W x`` for one vector ``x`` of length m."""
        out = self.mob.combine(self.slots, self.T @ x)
        return out - self.Z @ (self.c @ x) if self.c.shape[0] else out

    def rmatvec(self, y, rows=None):
        """``W^T y`` for one vector ``y`` of length n; only its entries ``rows`` if given.

        Only the responses those rows use are read.
        """
        T = self.T if rows is None else self.T[:, rows]
        used = np.flatnonzero(np.any(T != 0.0, axis=1))
        out = T[used].T @ self.mob.project(y, self.slots[used])
        if self.c.shape[0]:
            out -= (self.c if rows is None else self.c[:, rows]).T @ (self.Z.T @ y)
        return out

    def gram(self):
        """``D W`` for the rows ``D`` this response was built for, dense (m, m).

        ``D R = T^T G`` with ``G`` the kept block of the responses at the touched
        DOFs: small dense products, nothing over the mesh. Formed once per response
        (:meth:`Mobility.apply` returns the same one for the same rows): the caller
        must not write into it.
        """
        if self._gram is None:
            out = self.T.T @ self.mob.block(self.slots) @ self.T
            if self.c.shape[0]:
                Zs = self.Z[self.mob.dof_of(self.slots)]
                out -= (self.T.T @ (Zs.toarray() if sp.issparse(Zs) else Zs)) @ self.c
            self._gram = out
        return self._gram

    def toarray(self):
        R = self.mob.R[:, self.slots] @ self.T
        R = R.toarray() if sp.issparse(R) else np.asarray(R)
        return R - self.Z @ self.c if self.c.shape[0] else R


class Mobility:
    """Unconstrained responses ``A^{-1} e_j`` to unit loads on single DOFs, each solved once.

    ``solver`` is a :class:`~skfem_contact.dynamics.system.ConstrainedSolver`. The
    responses are stored as the columns of ``R`` (n x stored): sparse when the
    first ones are mostly round-off zeros, else dense (as rows of a
    C-ordered array, so that a few of them are read contiguously).
    """

    def __init__(self, solver, n):
        self.solver, self.n = solver, n
        self.slot = -np.ones(n, dtype=np.int64)
        self._sparse = None                 # decided by the first responses
        self._Rs = sp.csc_matrix((n, 0))
        self._Rt = np.zeros((0, n))         # dense storage, one response per row, with room
        nc = 0 if solver.S is None else solver.M1T.shape[1]
        self._M1R = np.zeros((nc, 0))       # M1^T R of the stored responses
        # sparse in a scene of many bodies (ConstrainedSolver), dense otherwise
        self.Z = np.zeros((n, 0)) if solver.S is None else \
            (solver.Z if sp.issparse(solver.Z) else np.asarray(solver.Z))
        self._G = np.zeros((0, 0))          # R at the touched DOFs' rows, (stored, stored), with room
        self._dofs = np.zeros(0, dtype=np.int64)    # the DOF of each stored response
        self.solves = 0
        #: Responses built by :meth:`apply` (rows met again, entry for entry, build none).
        self.builds = 0
        self._last = None                   # (D's CSR arrays, its Response)

    @property
    def k(self):
        """How many responses are stored."""
        return self._dofs.size

    @property
    def R(self):
        """The stored responses, (n, stored): CSC or a dense array."""
        return self._Rs if self._sparse else self._Rt[:self.k].T

    def apply(self, D):
        """The :class:`Response` ``A*^{-1} D^T`` of the rows ``D`` (solving only new DOFs).

        A turning body's rows are new every step: the entries are read from the CSR
        arrays as they are (``tocoo`` and ``unique`` over the missing DOFs cost a third
        of a 70 us call, for nothing once the DOFs are stored).
        """
        D = D.tocsr()
        if self._last is not None and _same_rows(self._last[0], D):
            return self._last[1]
        m = D.shape[0]
        cols, data = D.indices[:D.indptr[-1]], D.data[:D.indptr[-1]]
        row = np.repeat(np.arange(m), np.diff(D.indptr))
        slot = self.slot[cols]
        if (slot < 0).any():
            missing = np.unique(cols[slot < 0])
            for start in range(0, missing.size, CHUNK):
                self._append(missing[start:start + CHUNK])
            slot = self.slot[cols]
        slots, local = np.unique(slot, return_inverse=True)
        T = np.zeros((slots.size, m))
        np.add.at(T, (local, row), data)
        c = np.zeros((0, m))
        if self._M1R.shape[0]:
            c = _cho_solve(self.solver.S, self._M1R[:, slots] @ T)
        self.builds += 1
        W = Response(self, slots, T, c)
        # copies: a caller may reuse its arrays, and D V = D' V for every V only if equal
        self._last = ((D.shape, D.indptr.copy(), D.indices.copy(), D.data.copy()), W)
        return W

    # -- the stored responses ------------------------------------------------
    def combine(self, slots, u):
        """``R[:, slots] u`` (zeros in ``u`` cost nothing)."""
        nz = np.flatnonzero(u)
        if nz.size == 0:
            return np.zeros(self.n)
        cols, u = slots[nz], u[nz]
        if self._few(cols.size):
            return self._sparse_combine(cols, u) if self._sparse else u @ self._Rt[cols]
        full = np.zeros(self.k)          # most of them: one pass, no copy of the storage
        full[cols] = u
        return self._Rs @ full if self._sparse else full @ self._Rt[:self.k]

    def _sparse_combine(self, cols, u):
        """``R[:, cols] u`` for sparse storage, read from the CSC arrays: the sums are
        scipy's, term by term in the same order, without a copy of the columns (the
        copy cost 40 us of a 45 us product, every impulse step of a turning body)."""
        R = self._Rs
        starts, counts = R.indptr[cols], np.diff(R.indptr)[cols]
        ends = np.cumsum(counts)
        take = np.repeat(starts - (ends - counts), counts) + np.arange(ends[-1])
        return np.bincount(R.indices[take], weights=R.data[take] * np.repeat(u, counts),
                           minlength=self.n)

    def project(self, y, slots):
        """``R[:, slots]^T y``, (slots.size,)."""
        if self._few(slots.size):
            return self._Rs[:, slots].T @ y if self._sparse else self._Rt[slots] @ y
        return (self._Rs.T @ y if self._sparse else self._Rt[:self.k] @ y)[slots]

    def _few(self, count):
        """Read ``count`` responses one by one rather than all in one pass?

        A sparse gather copies its columns, so it pays off only for fewer of them.
        """
        return (4 if self._sparse else 2) * count <= self.k

    def block(self, slots):
        """The stored responses ``slots`` at their own DOFs, dense (slots, slots)."""
        return self._G[np.ix_(slots, slots)]

    def dof_of(self, slots):
        """The DOF each stored response ``slots`` answers."""
        return self._dofs[slots]

    def _rows_of(self, dofs, cols):
        """``R[dofs, cols]`` from the storage, dense."""
        if self._sparse:
            return self._Rs[:, cols].tocsr()[dofs].toarray()
        return self._Rt[cols][:, dofs].T

    def _append(self, dofs):
        E = np.zeros((self.n, dofs.size))
        E[dofs, np.arange(dofs.size)] = 1.0
        X = self.solver.raw_solve(E)
        X[np.abs(X) <= DROP * np.abs(X).max(axis=0, initial=0.0)] = 0.0
        self.solves += dofs.size
        k, c = self.k, dofs.size
        if self._sparse is None:
            self._sparse = bool(np.count_nonzero(X) <= SPARSE_DENSITY * X.size)
        if self._sparse:
            self._Rs = sp.hstack([self._Rs, sp.csc_matrix(X)], format="csc")
        else:
            self._Rt = _room(self._Rt, k + c, (0,))
            self._Rt[k:k + c] = X.T
        if self._M1R.shape[0]:
            self._M1R = np.hstack([self._M1R, np.asarray(self.solver.M1T.T @ X)])
        self.slot[dofs] = k + np.arange(c)
        # the block at the touched DOFs: the new columns, then the new rows (from storage)
        self._G = _room(self._G, k + c, (0, 1))
        self._dofs = np.concatenate([self._dofs, dofs])
        self._G[:k + c, k:k + c] = X[self._dofs]
        if k:
            self._G[k:k + c, :k] = self._rows_of(dofs, np.arange(k))


def _same_rows(kept, D):
    """Whether the CSR matrix ``D`` has exactly the entries ``kept`` (shape, indptr, indices,
    data) records: then ``A*^{-1} D^T`` is the same, bit for bit. A body resting on a
    plane keeps its rows ``D`` while its levers (``D_G``) follow the deformation."""
    shape, indptr, indices, data = kept
    return (D.shape == shape and np.array_equal(D.indptr, indptr)
            and np.array_equal(D.indices, indices) and np.array_equal(D.data, data))


def _room(a, size, axes):
    """``a`` with at least ``size`` places along ``axes``, grown by doubling: a contact
    that spreads adds a few DOFs per step, and copying everything each time would not do."""
    if all(a.shape[ax] >= size for ax in axes):
        return a
    shape = list(a.shape)
    for ax in axes:
        shape[ax] = max(2 * a.shape[ax], size)
    grown = np.zeros(shape)
    grown[tuple(slice(0, n) for n in a.shape)] = a
    return grown
