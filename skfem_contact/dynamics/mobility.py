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

    def __init__(self, mob, slots, T, c, pattern=None):
        self.mob, self.slots, self.T, self.c, self.Z = mob, slots, T, c, mob.Z
        self._pattern = pattern        # where the blocks at the touched DOFs are kept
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
            p = self._pattern if self._pattern is not None else _Pattern.of_slots(self.mob, self.slots)
            out = self.T.T @ p.block @ self.T
            if self.c.shape[0]:
                out -= (self.T.T @ p.Zs) @ self.c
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
        self._pattern = None                # the last rows' _Pattern (their sparsity's part)
        #: Sparsity patterns set up by :meth:`apply` (rows whose values alone move build none).
        self.pattern_builds = 0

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
        of a 70 us call, for nothing once the DOFs are stored). Rows on a curved
        obstacle keep their sparsity while their values move: what depends on the
        sparsity alone (:class:`_Pattern`) is kept while it repeats, entry for entry.
        """
        D = D.tocsr()
        if self._last is not None and _same_rows(self._last[0], D):
            return self._last[1]
        pattern = self._pattern
        if pattern is None or not pattern.matches(D):
            pattern = self._pattern = _Pattern(self, D)
            self.pattern_builds += 1
        n = D.indptr[-1]
        data = D.data[:n]
        T = pattern.T(data)
        c = np.zeros((0, T.shape[1]))
        if self._M1R.shape[0]:
            c = _cho_solve(self.solver.S, pattern.M1R @ T)
        self.builds += 1
        W = Response(self, pattern.slots, T, c, pattern)
        # copies: a caller may reuse its arrays, and D V = D' V for every V only if equal
        self._last = ((D.shape, D.indptr.copy(), D.indices[:n].copy(), data.copy()), W)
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
        return self._G[slots][:, slots]         # np.ix_'s entries, without its set-up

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


class _Pattern:
    """What a :class:`Response` of rows ``D`` needs from their sparsity alone: the stored
    responses they use (``slots``), where each entry of ``D`` goes in ``T`` (slots x m),
    and the kept blocks at the touched DOFs (the responses, ``Z``, ``M1^T R``).

    A stored response never changes once solved, so these hold while the sparsity
    (shape, ``indptr``, ``indices``) is the same, entry for entry (:meth:`matches`):
    a body rolling on a disk then builds only ``T`` and the small products.
    """

    def __init__(self, mob, D):
        m = D.shape[0]
        cols = D.indices[:D.indptr[-1]]
        slot = mob.slot[cols]
        if (slot < 0).any():
            missing = np.unique(cols[slot < 0])
            for start in range(0, missing.size, CHUNK):
                mob._append(missing[start:start + CHUNK])
            slot = mob.slot[cols]
        # np.unique(slot, return_inverse=True) by a mark over the stored slots: the same
        # sorted slots and places, without a sort (a third of a turning body's rebuild)
        used = np.zeros(mob.k, dtype=bool)
        used[slot] = True
        self.slots = np.flatnonzero(used)
        place = np.empty(mob.k, dtype=np.int64)
        place[self.slots] = np.arange(self.slots.size)
        local = place[slot]
        row = np.repeat(np.arange(m), D.indptr[1:] - D.indptr[:-1])
        self.shape = (self.slots.size, m)
        self._flat = local * m + row                 # the entry's place in T, raveled
        self._keep(mob)
        self._key = (D.shape, D.indptr[:m + 1].copy(), cols.copy())

    @classmethod
    def of_slots(cls, mob, slots):
        """The blocks of ``slots`` alone (a :class:`Response` made without a pattern)."""
        p = cls.__new__(cls)
        p.slots = slots
        p._keep(mob)
        return p

    def _keep(self, mob):
        self.block = mob.block(self.slots)
        nc = mob._M1R.shape[0]               # no mean-axis rows: nothing stored for them
        self.M1R = mob._M1R[:, self.slots] if nc else np.zeros((0, self.slots.size))
        Zs = mob.Z[mob.dof_of(self.slots)] if mob.Z.shape[1] else np.zeros((self.slots.size, 0))
        self.Zs = Zs.toarray() if sp.issparse(Zs) else np.asarray(Zs)

    def matches(self, D):
        """Whether the CSR matrix ``D`` has exactly this sparsity."""
        shape, indptr, indices = self._key
        n = D.indptr[-1]
        return (D.shape == shape and _equal(D.indptr, indptr) and n == indices.size
                and _equal(D.indices[:n], indices))

    def T(self, data):
        """``T`` (slots x m) of the rows' entries ``data``, in ``D``'s order."""
        T = np.zeros(self.shape)
        np.add.at(T.reshape(-1), self._flat, data)    # sums a DOF a row names twice
        return T


def _equal(a, b):
    """``np.array_equal`` without its conversions (a few us a call)."""
    return a.shape == b.shape and bool((a == b).all())


def _same_rows(kept, D):
    """Whether the CSR matrix ``D`` has exactly the entries ``kept`` (shape, indptr, indices,
    data) records: then ``A*^{-1} D^T`` is the same, bit for bit. A body resting on a
    plane keeps its rows ``D`` while its levers (``D_G``) follow the deformation."""
    shape, indptr, indices, data = kept
    n = D.indptr[-1]
    return (D.shape == shape and n == data.size and _equal(D.indptr, indptr)
            and _equal(D.indices[:n], indices) and _equal(D.data[:n], data))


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
