"""The assembled block system of a scene, and its constrained solves.

The unknowns of all bodies are stacked: the deformation ``V`` (free DOFs, each
body in its own frame) and the rigid increments ``U_G``. Each free body adds
mean-axis rows ``M1 = Phi^T M`` (eqs 62-63) with multipliers; the constrained
inverse of eq. (94),

    M* = A^{-1} - A^{-1} M1^T [M1 A^{-1} M1^T]^{-1} M1 A^{-1},

is applied with ``A = K*`` (``M*``) or ``A = M`` (the restricted mass inverse
``Mc^{-1}`` of the velocity jump, the paper's ``M2^{-1}``).
"""
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..model.contact import (Rows, both_passes, elastic_rows, on_nodes, rotation_matrix,
                              rotation_of, second_pass_void)
from ..model.obstacles import (DISKS, RigidCylinder, RigidDisk, RigidPlane, RigidSphere,
                               disk_gaps, disk_runs, disk_shapes)
from .factor import spd_solve
from .impact import body_mass_matrices
from .rotation import hat, rotation_increment, turned


def _cho_solve(factor, b):
    """``sla.cho_solve`` without its checks and dispatch: 1 us instead of 6 us, twice a step."""
    c, lower = factor
    x, info = sla.lapack.dpotrs(c, b, lower=lower)
    if info != 0:
        raise ValueError(f"dpotrs failed with info = {info}")
    return x


_ZERO = np.zeros(1)


class RefinedFactor:
    """Solves with an SPD matrix ``F`` by a Cholesky factor of a nearby one, refined.

    A body resting on a plane keeps its rows ``D`` while its levers (``D_G``)
    follow the deformation: the force LCP's matrix ``-Q11`` changes only in its
    rigid part, by 1e-8 of itself per step, and refactorising its block on the
    active set (1024 rows: 17 ms) would cost as much as the rest of the contact.
    An answer ``z`` is taken once its residual is that of a backward-stable solve
    with ``F``'s own factor, ``|b - F z| <= ROUND_OFF |F| |z|`` (max norms, ``|F|`` the
    largest row sum, of the first ``F`` refined: ``F`` moves by 1e-8 of itself); until
    then each pass ``z += F0^{-1} (b - F z)`` shrinks the error by ``|F0^{-1} (F - F0)|``.
    After :attr:`PASSES` passes ``F`` is factorised instead. Either way the answer is then
    checked as any warm start's is.

    On the bench block the base's own answer already passes (its residual was 2e-16
    of ``|F| |z|``, as a fresh factor's): the two to three passes an earlier rule made,
    stopping only once a correction was below 1e-15 of ``z``, chased round-off.
    """

    #: A residual this small relative to ``|F| |z|`` is a backward-stable solve's: a few
    #: ulps (a fresh Cholesky factor's answer had 2e-16 on the bench block).
    ROUND_OFF = 16 * np.finfo(float).eps
    #: Refinement passes before ``F`` is factorised instead.
    PASSES = 4

    def __init__(self, base, F):
        kept = base if isinstance(base, RefinedFactor) else None
        self.base = kept.base if kept else base
        self.F = F
        # |F|: the first one's (an O(m^2) pass each step would cost more than the check)
        self.norm = kept.norm if kept else float(np.abs(F).sum(axis=1).max(initial=0.0))
        self.factorised = False       # F's own factor replaced the base (refinement failed)
        self.passes = 0               # refinement passes made (each one a triangular solve)

    def solve(self, b):
        """``F^{-1} b`` to round-off; None if ``F`` is not positive definite."""
        if self.factorised:
            return _cho_solve(self.base, b)
        z = _cho_solve(self.base, b)
        for done in range(self.PASSES + 1):
            r = b - self.F @ z
            if np.abs(r).max(initial=0.0) <= self.ROUND_OFF * self.norm * np.abs(z).max(initial=0.0):
                return z
            if done == self.PASSES:
                break
            z = z + _cho_solve(self.base, r)
            self.passes += 1
        c, info = sla.lapack.dpotrf(self.F, lower=False, clean=False)
        if info != 0:
            return None
        self.base, self.factorised = (c, False), True
        return _cho_solve(self.base, b)

#: The columns of :meth:`System.rigid_parts`, by dimension: the frame's translations, then
#: its rotations (the angle theta in the plane; three rotation-vector components in 3D).
FRAME_COLUMNS = {2: ("x", "y", "theta"), 3: ("x", "y", "z", "rx", "ry", "rz")}

#: Entries of a gap row of ``D`` at most this fraction of the row's largest are dropped
#: (:func:`drop_round_off`); 0 keeps every entry.
ROW_DROP = 1e-14

#: Above this many mean-axis constraints (three per free deformable body) ``M1`` and
#: ``Z = A^{-1} M1^T``, block-diagonal over the bodies, are kept sparse (a pile of 100
#: disks: 2.2 of the 2.9 ms of a constrained solve went to the dense correction).
SPARSE_FRAMES = 24


def _dense(a):
    return a.toarray() if sp.issparse(a) else a


class ConstrainedSolver:
    """``x = A^{-1} b`` restricted to ``M1 x = 0`` (eq. 94), for one SPD ``A``.

    ``raw_solve`` is ``A^{-1}`` alone (:func:`~skfem_contact.dynamics.factor.spd_solve`
    for a ``dim``-dimensional system); ``Z = A^{-1} M1^T`` and the Cholesky
    factor ``S`` of ``M1 Z`` are the constraint's correction.
    """

    def __init__(self, A, M1T, dim=2):
        A = A.tocsc()
        if A.shape[0] == 0:
            self.raw_solve = lambda b: b
        elif A.nnz == A.shape[0] and (A - sp.diags(A.diagonal())).nnz == 0:
            d = A.diagonal()
            self.raw_solve = lambda b: b / (d if b.ndim == 1 else d[:, None])
        else:
            self.raw_solve = spd_solve(A, dim)
        self.M1T = M1T
        self.Z = self.raw_solve(M1T) if M1T.shape[1] else M1T
        if M1T.shape[1] > SPARSE_FRAMES:
            # one block per body: sparse, the correction costs O(DOFs), not O(DOFs x bodies)
            self.M1T, self.Z = sp.csr_matrix(M1T), sp.csr_matrix(self.Z)
        self.S = sla.cho_factor(_dense(self.M1T.T @ self.Z)) if M1T.shape[1] else None

    def solve(self, b):
        y = self.raw_solve(b)
        if self.S is None:
            return y
        return y - self.Z @ _cho_solve(self.S, self.M1T.T @ y)


class System:
    """Block-diagonal K, M, Phi, M0 and loads of a scene, with DOF offsets."""

    def __init__(self, scene, impact="jumps", dt=None):
        self.scene, self.impact = scene, impact
        for b in scene.bodies:          # what the run assembles from them must not change under it
            b.freeze()
        #: the step, s: the velocity of a moving support follows the time element's interpolant
        self.dt = dt
        self.bodies = scene.bodies
        #: the dimension of the scene's bodies (2, or 3 for solids)
        self.dim = scene.dim
        self.labels = scene.rigid_labels()
        nv = [b.free_dofs.size for b in self.bodies]
        nu = [len(lab) for lab in self.labels]
        self.voff = np.concatenate([[0], np.cumsum(nv)]).astype(int)
        self.uoff = np.concatenate([[0], np.cumsum(nu)]).astype(int)
        self.K = _block_diag([b.K for b in self.bodies])
        # the impact law decides the mass: the body's own, or none at the contact nodes
        masses = body_mass_matrices(scene, impact, self.labels)
        self.body_M = [m[1] for m in masses]
        self.body_M_full = [m[0] for m in masses]     # all DOFs: the supports' rows (reactions)
        # sum over all rows of M v per component: a support's rows carry mass too
        self.com_rows = [np.asarray(b._translations.T @ m[0][:, b.free_dofs]) for b, m in
                         zip(self.bodies, masses)]
        self.mass_variants = [m[2] for m in masses]
        self.M = _block_diag(self.body_M)
        # Rayleigh damping of the deformation, only where a body asks for it
        self.C = _block_diag([b.damping[0] * m + b.damping[1] * b.K
                              for b, m in zip(self.bodies, self.body_M)]) \
            if any(any(b.damping) for b in self.bodies) else None
        self.Phi = np.zeros((self.n_dofs, self.n_rigid))
        for i, (b, lab) in enumerate(zip(self.bodies, self.labels)):
            self.Phi[self.vslice(i), self.uslice(i)] = b.rigid_modes(lab)
        # mean-axis rows only where a deformable body carries a frame
        self.mean_axis = np.concatenate([[b.deformable] * len(lab) for b, lab in
                                         zip(self.bodies, self.labels)]).astype(bool) \
            if self.n_rigid else np.zeros(0, dtype=bool)
        self.M1T = self.M @ self.Phi[:, self.mean_axis]
        self.M0 = sla.block_diag(*[b.rigid_mass(lab, m[0]) for b, lab, m in
                                   zip(self.bodies, self.labels, masses)]) \
            if self.n_rigid else np.zeros((0, 0))
        self.M0inv = np.linalg.inv(self.M0) if self.n_rigid else self.M0
        #: per body: full DOF number -> position among its free DOFs (-1 if fixed)
        self.free_maps = [self._free_map(b) for b in self.bodies]
        self._global_loads = [self._global_load(b) for b in self.bodies]
        self.supports_moving = [_SupportMotion(b, m[0]) if b.support_motions else None
                                for b, m in zip(self.bodies, masses)]
        if any(self.supports_moving):
            _check_moving_supports(scene)
        # the caches of linearize, this System's alone (see the methods that use them)
        self._gap_cache = {}          # contact index -> (row signature, D, D_G)
        self._layouts = {}            # contact index -> where its rows' values go (_layout)
        self._vertex_buffers = {}     # (contact, side) -> deformation at its vertices
        self._stack = None            # (signature of the parts, their stacked D and D_G)
        self._merged = None           # the stacked rows' layout (_merged_layout)
        self._disks_kept = {}         # what disk_rows keeps of the disks per check point
        self._empty = None            # the Geometry without rows
        self._loads_at = None         # (rotations, samples, (F_V, F_G)) of the last loads
        self._load_parts_kept = {}    # body -> (its constant load, _load_parts of it)
        # (n_bodies, 3) positions of x, y, theta in U_G (in 3D (n_bodies, 6): x, y, z and the
        # rotation vector), -1 where a body lacks that DOF
        cols = FRAME_COLUMNS[self.dim]
        self.rigid_index = np.array([[self.uoff[i] + lab.index(k) if k in lab else -1
                                      for k in cols]
                                     for i, lab in enumerate(self.labels)], dtype=np.int64
                                    ).reshape(len(self.bodies), len(cols))
        #: per 3D body whose frame turns: (body, U_G slice of its rotation vector, J, J^{-1}),
        #: J the body-frame inertia tensor (its M0 block: constant, the body frame's)
        self._turning = []
        for i, lab in enumerate(self.labels):
            if self.dim == 3 and "rx" in lab:
                sl = slice(self.uoff[i] + 3, self.uoff[i] + 6)
                self._turning.append((i, sl, self.M0[sl, sl], self.M0inv[sl, sl]))
        self.radius = np.array([b.radius for b in self.bodies])
        #: |g|, m/s^2 (the loads took the gravity at this point too)
        self.gravity_norm = 0.0 if scene.gravity is None else np.linalg.norm(scene.gravity)
        self._broad = BroadPhase(scene)
        self._body_index = {id(b): i for i, b in enumerate(self.bodies)}
        self._spinning = {id(b) for b, lab in zip(self.bodies, self.labels)
                          if set(lab) & {"theta", "rx"}}
        #: the bodies with deformation DOFs, and where each one's start in the stacked V
        self._deformable = np.flatnonzero(np.diff(self.voff) > 0)

    @cached_property
    def _open_targets(self):
        """Per contact: ``(n_a, open_a, open_b)``, its check points of the first pass and
        whether the first and second pass's targets are open (``Contact.open_target``)."""
        cs = self.scene.contacts
        second = self.scene.second_passes
        return (np.array([c.check_vertices.size for c in cs], dtype=np.int64),
                np.array([c.open_target for c in cs], dtype=bool),
                np.array([s is not None and s.open_target for s in second], dtype=bool))

    def open_rows(self, rows):
        """Per row of ``rows``: whether its target surface is open (a partial boundary)."""
        n_a, open_a, open_b = self._open_targets
        k = rows.contact_of_row
        return np.where(rows.check < n_a[k], open_a[k], open_b[k])

    @cached_property
    def friction(self):
        """Whether some contact of the scene has friction (its slip rows are then built)."""
        return any(c.friction > 0.0 for c in self.scene.contacts)

    @property
    def broad(self):
        """The scene's :class:`BroadPhase` tables, built once."""
        return self._broad

    def rigid_parts(self, U):
        """``U`` (rigid DOFs) as (n_bodies, 3) columns x, y, theta; 0 where a body lacks one.

        In 3D (n_bodies, 6): x, y, z and the body-frame rotation vector (:data:`FRAME_COLUMNS`)."""
        # kept for the last U (the same array object): the speed bound, the momenta and the
        # spins all ask at one state; the array returned is shared, do not write it
        last = self.__dict__.get("_rigid_at")
        if last is not None and last[0] is U:
            return last[1]
        out = np.concatenate((U, _ZERO))[self.rigid_index]   # index -1 reads the appended 0
        self.__dict__["_rigid_at"] = (U, out)
        return out

    @property
    def n_dofs(self):
        return int(self.voff[-1])

    @property
    def n_rigid(self):
        return int(self.uoff[-1])

    def vslice(self, i):
        return slice(self.voff[i], self.voff[i + 1])

    def uslice(self, i):
        return slice(self.uoff[i], self.uoff[i + 1])

    @staticmethod
    def _free_map(body):
        """Full DOF number -> position among free DOFs (-1 if fixed)."""
        m = -np.ones(body.basis.N, dtype=np.int64)
        m[body.free_dofs] = np.arange(body.free_dofs.size)
        return m

    # -- initial state ------------------------------------------------------
    def initial_velocities(self):
        """``(Vdot, Udot)`` at t = 0 from each body's uniform velocity and spin.

        The initial fields add to these (:func:`skfem_contact.dynamics.initial.initial_state`).
        """
        Vdot, Udot = np.zeros(self.n_dofs), np.zeros(self.n_rigid)
        for i, (b, lab) in enumerate(zip(self.bodies, self.labels)):
            # the frame starts at R = I: a 3D body's global spin is its body-frame one
            rigid = b.kinematics.rigid_velocities(b.velocity, b.angular_velocity)
            Udot[self.uslice(i)] = [rigid[k] for k in lab]
            # what the frame does not carry is deformation velocity
            rest = {k: v for k, v in rigid.items() if k not in lab and v != 0.0}
            if rest:
                modes = b.rigid_modes(tuple(rest))
                Vdot[self.vslice(i)] = modes @ np.array(list(rest.values()))
        return Vdot, Udot

    def spins(self, Udot, theta=None):
        """(n_bodies,) frame angular velocities, rad/s (0 without a rotational DOF).

        In 3D (n_bodies, 3), the spin vectors in the global frame, ``R Omega``:
        ``theta`` the frames' rotation matrices (n_bodies, 3, 3).
        """
        u = self.rigid_parts(Udot)
        if self.dim == 2:
            return u[:, 2]
        return np.einsum("bij,bj->bi", theta, u[:, 3:])

    # -- the floating frames' motion over a step -------------------------------
    def frame_rotation(self, theta):
        """The rotation matrix of one frame's orientation ``theta`` (an angle in 2D, the
        matrix itself in 3D)."""
        return rotation_matrix(theta) if self.dim == 2 else theta

    def rigid_predictor(self, state, FG, dt):
        """``U_G`` over a step without contact: the trapezoidal rule ``dt Udot + dt^2/2
        M0^{-1} F_G``, with each turning 3D frame's rotation vector from Euler's
        equations (:func:`~skfem_contact.dynamics.rotation.rotation_increment`: the
        gyroscopic term, energy and angular momentum kept exactly)."""
        U3 = dt * state.Udot + 0.5 * dt**2 * (self.M0inv @ FG)
        for i, sl, J, Jinv in self._turning:
            U3[sl] = rotation_increment(J, Jinv, state.Udot[sl], FG[sl], dt)
        return U3

    def advance_poses(self, state, U3):
        """``(X, theta)`` at the step's end from its rigid increments ``U3``.

        The translations add; a plane angle adds; a 3D frame turns by
        ``R_n Q(Theta)``, kept on SO(3) (:func:`~skfem_contact.dynamics.rotation.turned`).
        """
        u = self.rigid_parts(U3)
        d = self.dim
        if d == 2:
            return state.X + u[:, :2], state.theta + u[:, 2]
        theta = state.theta.copy()
        for i, sl, _, _ in self._turning:
            theta[i] = turned(state.theta[i], U3[sl])
        return state.X + u[:, :d], theta

    # -- loads ---------------------------------------------------------------
    def _global_load(self, body):
        """Constant external load on all DOFs of ``body`` (global frame), or None."""
        F = body.F_full
        if self.scene.gravity is not None:
            F = F + body.M_full @ (body._translations @ self.scene.gravity)
        return F if np.any(F) else None

    @cached_property
    def time_varying(self):
        """True if some load is a function of time (the bodies are frozen: asked once)."""
        return any(b.time_loads for b in self.bodies)

    def support_samples(self, t, dt):
        """Per body, the moving supports' ``(u(t), u(t + dt/2), u(t + dt))`` on their DOFs, or None."""
        return [None if sm is None else sm.samples(t, dt) for sm in self.supports_moving]

    def support_loads(self, samples, te):
        """``F_V`` of the moving supports over a step: ``-K_fp <u_p> - M_fp <u_p''>``.

        ``<u_p>`` and ``<u_p''>`` are the W-means of the motion's quadratic
        interpolant through ``samples`` (:meth:`support_samples`): the weights of
        :attr:`TimeElement.load_weights` and ``4 (u1 - 2 u2 + u3) / dt^2``.
        """
        FV = np.zeros(self.n_dofs)
        for i, (sm, u) in enumerate(zip(self.supports_moving, samples)):
            if sm is not None:
                mean, acc = sm.means(u, te)
                FV[self.vslice(i)] = -(sm.K_fp @ mean + sm.M_fp @ acc)
        return FV

    def support_work(self, samples, te, V1, Vdot1, V3, FV_support):
        """J: the moving supports' work over a step, less what ``F_V . (V3 - V1)`` counted.

        The reaction and any load at the prescribed DOFs, ``(K <u> + M <u''>)_p``
        (their W-means over the step, the deformation's from the time element's
        quadratic), times the prescribed displacement ``u_p(t + dt) - u_p(t)``.
        The support's equivalent load is internal: its ``F_V . dV`` is taken off.
        """
        dt, W = te.dt, -FV_support @ (V3 - V1)
        for i, (sm, u) in enumerate(zip(self.supports_moving, samples)):
            if sm is None:
                continue
            sl = self.vslice(i)
            a = 2.0 * (V3[sl] - V1[sl] - dt * Vdot1[sl]) / dt**2
            v_mean = V1[sl] + te.theta1 * dt * Vdot1[sl] + 0.5 * te.theta2 * dt**2 * a
            mean, acc = sm.means(u, te)
            R = sm.K_pf @ v_mean + sm.K_pp @ mean + sm.M_pf @ a + sm.M_pp @ acc
            W += R @ (u[2] - u[0])
        return W

    def _body_load(self, i, samples):
        """Load on body ``i``: constant part plus ``sum w F_t(t)`` over ``samples`` ``[(w, t)]``."""
        F, b = self._global_loads[i], self.bodies[i]
        if samples is None or not b.time_loads:
            return F
        F = np.zeros(b.basis.N) if F is None else F.copy()
        for w, t in samples:
            F += w * (b.F_at(t) - b.F_full)
        return F

    def loads(self, thetas, samples=None):
        """``(F_V, F_G)`` at the given rotations: deformation loads in body frames, rigid loads.

        ``samples``, ``[(w, t)]``: the loads given in time enter as ``sum w F(t)``
        (the time element's quadrature over a step); without, only the constant ones.

        Kept for the last call's rotations (compared by value) and, where a load is
        a function of time, its ``samples``: a constant load on a body that does not
        turn is the same every step (its rotation into the body frame and the rigid
        modes' products cost more than the plain step's mat-vecs at 1e4 DOFs). The
        arrays returned are shared and read-only.
        """
        key = samples if self.time_varying else None     # constant loads ignore samples
        last = self._loads_at
        if last is not None and last[1] == key and np.array_equal(last[0], thetas):
            return last[2]
        out = self._loads(thetas, samples)
        for F in out:
            F.flags.writeable = False
        self._loads_at = (np.array(thetas, dtype=float), key, out)
        return out

    @cached_property
    def _load_modes(self):
        """Per body, its rigid modes on all DOFs (:meth:`ElasticBody.rigid_modes`), which
        the rotations' rigid loads read: constant, built once."""
        return [b.rigid_modes(lab, free=False) for b, lab in zip(self.bodies, self.labels)]

    def _load_parts(self, i, F):
        """``(F_xy, resultant)`` of body ``i``'s load ``F`` (global frame, all DOFs): in 2D its
        components stacked (2, n_nodes) to be turned, and its resultant per axis. Those of
        the constant load (``F`` is the kept one) are built once; a load in time's afresh."""
        kept = self._load_parts_kept.get(i)
        if kept is not None and kept[0] is F:
            return kept[1]
        b = self.bodies[i]
        xy = np.vstack([F[0::2], F[1::2]]) if self.dim == 2 else None
        resultant = {k: F[b.node_dofs[c]].sum() for c, k in enumerate("xyz")} \
            if self.dim == 3 else {"x": F[0::2].sum(), "y": F[1::2].sum()}
        if F is self._global_loads[i]:
            self._load_parts_kept[i] = (F, (xy, resultant))
        return xy, resultant

    def _loads(self, thetas, samples):
        """:meth:`loads` computed."""
        FV, FG = np.zeros(self.n_dofs), np.zeros(self.n_rigid)
        for i, (b, lab) in enumerate(zip(self.bodies, self.labels)):
            F = self._body_load(i, samples)
            if F is None:
                continue
            Fb = F
            if self.dim == 3:           # into the body frame, R^T F at every node
                Fb = F.copy()
                Fb[b.node_dofs] = thetas[i].T @ F[b.node_dofs]
            elif thetas[i] != 0.0:
                Fb = F.copy()
                Fb[0::2], Fb[1::2] = rotation_matrix(-thetas[i]) @ self._load_parts(i, F)[0]
            FV[self.vslice(i)] = Fb[b.free_dofs]
            if lab:
                resultant = self._load_parts(i, F)[1]
                modes = self._load_modes[i]
                FG[self.uslice(i)] = [resultant[k] if k in resultant else modes[:, j] @ Fb
                                      for j, k in enumerate(lab)]
        return FV, FG

    # -- contact rows -> matrices -------------------------------------------
    def gap_matrices(self, rows, key=None, theta=None):
        """``(D, D_G)``: sparse deformation rows and dense rigid rows of ``rows``.

        ``theta``, the frames' orientations (n_bodies, 3, 3), is needed in 3D only:
        a 3D frame's rotation DOFs are a body-frame rotation vector.

        With a ``key`` (the contact's index) the matrices of the last call are
        returned again, the same objects, when the rows' entries are unchanged:
        a non-rotating body on a plane keeps its ``D`` and the operators built
        on it are recognised at once.
        """
        if key is not None:
            sig = self._signature(rows)
            last = self._gap_cache.get(key)
            if last is not None and _same_signature(last[0], sig):
                return last[1], last[2]
            D, DG = self._gap_matrices(rows, key, theta)
            self._gap_cache[key] = (sig, D, DG)
            return D, DG
        return self._gap_matrices(rows, theta=theta)

    def _signature(self, rows):
        """What ``(D, D_G)`` of ``rows`` are made of: the entries' bodies, and their vertices,
        weights and normals (the levers where the body spins: they enter only the rotation
        column of ``D_G``) as their shapes and one array of their values (the vertex numbers
        exact as floats), compared at once."""
        return self._entries_signature(rows.entries)

    def _entries_signature(self, entries):
        """:meth:`_signature` of the rows' ``entries`` (of one or several rows, end to end)."""
        parts = [np.asarray(x) for e in entries
                 for x in ((e[1], e[2], e[3], e[4]) if self._spins(e[0]) else e[1:4])]
        return (tuple(e[0] for e in entries), tuple(x.shape for x in parts),
                np.concatenate(parts, axis=None) if parts else np.zeros(0))   # each flattened

    def _gap_matrices(self, rows, key=None, theta=None):
        """:meth:`gap_matrices` built; with a ``key``, on the index layout kept for it."""
        # one part: its layout's rows are the matrix's, and it keeps the CSR order too
        return self._matrices([(key, rows)], theta, lambda layouts: layouts[0])

    def stacked_rows(self, parts, theta=None):
        """``(D, D_G)`` of ``parts`` (``[(key, rows)]``, a key per contact or pass) stacked in
        their order: the rows of every contact of a step in one matrix.

        One CSR built from the kept layouts of all parts at once: a matrix per contact
        then stacked cost scipy's constructor and checks (~50 us) per contact, most of
        the rows of eight separate patches. The same objects are returned again
        while every part's entries are unchanged (the same keys, bodies, vertices,
        weights and normals), so the step recognises the operators built on them.
        """
        head = tuple((key, rows.size, len(rows.entries)) for key, rows in parts)
        sig = (head,) + self._entries_signature([e for _, rows in parts for e in rows.entries])
        last = self._stack
        if last is not None and last[0][0] == head and _same_signature(last[0][1:], sig[1:]):
            return last[1], last[2]
        D, DG = self._matrices(parts, theta, self._merged_layout)
        self._stack = (sig, D, DG)
        return D, DG

    def _matrices(self, parts, theta, merge):
        """``(D, D_G)`` of ``parts`` (``[(key, rows)]``) stacked, each part on the layout kept
        for its key (None: built afresh); ``merge(layouts)`` gives the stacked matrix's
        ``I``, ``J`` (and keeps its CSR order, :func:`_csr`).

        Which DOFs the rows touch follows from their bodies and vertices alone:
        while those repeat (a body pressed on a curved obstacle, whose normals
        turn every step) only the values are computed again.
        """
        m = sum(rows.size for _, rows in parts)
        DG = np.zeros((m, self.n_rigid))
        layouts, flat, r0 = [], [], 0      # flat: per entry (first row, its rows, body, entry, ok)
        for key, rows in parts:
            ents = [(self._body_index.get(id(e[0])), e) for e in rows.entries]
            ents = [(i, e) for i, e in ents if i is not None]     # a rigid obstacle has no DOFs
            layout = self._part_layout(key, rows.size, ents)
            layouts.append(layout)
            flat.extend((r0, rows, i, e, ok) for (i, e), ok in zip(ents, layout["ok"]))
            r0 += rows.size
        if not flat:
            return sp.csr_matrix((m, self.n_dofs)), DG
        kept = merge(layouts)
        X = self._values_2d(DG, kept, flat) if self.dim == 2 else self._values_3d(DG, flat, theta)
        X = drop_round_off(kept["I"], X, m)
        return _csr(kept["I"], kept["J"], X, (m, self.n_dofs), kept), DG

    def _values_3d(self, DG, flat, theta):
        """The values of ``D`` of the entries ``flat`` (:meth:`_matrices`), their rigid rows
        added to ``DG``: entry by entry."""
        X = []
        for r0, rows, i, (body, verts, w, nb, lever), ok in flat:
            X.extend((w * nb[:, c])[ok[c]] for c in range(3))
            self._rigid_rows_3d(DG[r0:r0 + rows.size], i, w, rows.normal, lever, theta)
        return np.concatenate(X)

    def _values_2d(self, DG, kept, flat):
        """:meth:`_values_3d` in 2D, all entries at once: the same products element by element
        (``w n_c`` per component, ``w n . alpha(lever)`` per rigid DOF), gathered and added
        where the plan kept with the layout ``kept`` says (an entry at a time cost a dozen
        small array operations, eight patches a hundred)."""
        plan = kept.get("plan")
        if plan is None:
            plan = kept["plan"] = self._plan_2d(flat)
        W = np.concatenate([f[3][2] for f in flat])
        X = (W[:, None] * np.concatenate([f[3][3] for f in flat])).ravel()[plan["sel"]]
        if plan["rigid"]:
            normal = np.concatenate([f[1].normal for f in flat])
            into = DG.reshape(-1)            # a view: DG is new and contiguous
            for lab, src, dst in plan["rigid"]:
                if lab == "x":
                    v = W * normal[:, 0]
                elif lab == "y":
                    v = W * normal[:, 1]
                else:
                    lever = np.concatenate([f[3][4] for f in flat])
                    v = W * (-lever[:, 1] * normal[:, 0] + lever[:, 0] * normal[:, 1])
                # in entry order where two entries share a row and DOF, as the loop added them
                np.add.at(into, dst, v[src])
        return X

    def _plan_2d(self, flat):
        """Where :meth:`_values_2d` reads and writes for the entries ``flat`` of one layout:
        ``sel``, each value of ``D`` in the entries' ``w n`` (entry by entry, component by
        component, free DOFs only: the layout's order); per rigid DOF kind, the entries'
        rows read (``src``) and the places in ``D_G`` added to (``dst``, flat)."""
        sel, src, dst = [], {"x": [], "y": [], "theta": []}, {"x": [], "y": [], "theta": []}
        s = 0
        for r0, rows, i, e, ok in flat:
            n = rows.size
            sel.extend((s + np.flatnonzero(ok[c])) * 2 + c for c in range(2))
            for j, lab in enumerate(self.labels[i]):
                lab = lab if lab in ("x", "y") else "theta"
                src[lab].append(np.arange(s, s + n))
                dst[lab].append((r0 + np.arange(n)) * self.n_rigid + self.uoff[i] + j)
            s += n
        def cat(a):
            return np.concatenate(a) if a else np.zeros(0, dtype=np.int64)
        return dict(sel=cat(sel), rigid=[(lab, cat(src[lab]), cat(dst[lab]))
                                         for lab in ("x", "y", "theta") if src[lab]])

    def _part_layout(self, key, m, ents):
        """The layout (:meth:`_layout`) of one part's entries ``ents``: the one kept for
        ``key`` while its bodies and vertices repeat, else built (and kept, with a key)."""
        layout = self._layouts.get(key) if key is not None else None
        if layout is None or not _same_layout(layout, m, ents):
            layout = self._layout(m, ents)
            if key is not None:
                self._layouts[key] = layout
        return layout

    def _merged_layout(self, layouts):
        """The parts' ``layouts`` as one: their ``I`` shifted by the rows before each, their
        ``J``. Kept while the parts' layouts are the same objects (a layout is replaced,
        never changed, when its vertices do), with the CSR order :func:`_csr` keeps on it."""
        if len(layouts) == 1:
            return layouts[0]
        last = self._merged
        if last is not None and len(last["parts"]) == len(layouts) and \
                all(a is b for a, b in zip(last["parts"], layouts)):
            return last
        starts = np.cumsum([0] + [lay["m"] for lay in layouts[:-1]])
        merged = dict(parts=layouts, I=np.concatenate([lay["I"] + r for lay, r in zip(layouts, starts)]),
                      J=np.concatenate([lay["J"] for lay in layouts]))
        self._merged = merged
        return merged

    def _layout(self, m, parts):
        """Where the entries of ``parts`` (``(body index, entry)``) go: per entry the rows'
        free DOFs per component (``ok``), and the row and column of each value (``I``, ``J``)."""
        I, J, oks = [], [], []
        r = np.arange(m)
        for i, (body, verts, *_) in parts:
            fmap, ok2 = self.free_maps[i], []
            for c in range(self.dim):
                dof = fmap[body.node_dofs[c, verts]]
                ok = dof >= 0
                I.append(r[ok]); J.append(dof[ok] + self.voff[i]); ok2.append(ok)
            oks.append(ok2)
        cat = (lambda a: np.concatenate(a)) if I else (lambda a: np.zeros(0, dtype=np.int64))
        return dict(m=m, bodies=[i for i, _ in parts], verts=[e[1] for _, e in parts], ok=oks,
                    I=cat(I), J=cat(J))

    def deformation_at(self, key, i, V, vertices):
        """:func:`vertex_deformation` of body ``i`` at ``vertices``, in the buffer kept for ``key``.

        ``key`` names one use (a contact, or a contact and its side): the buffer
        is written at the same ``vertices`` every call and stays zero elsewhere,
        so only the check points cost anything.
        """
        kept = self._vertex_buffers.get(key)
        if kept is None:
            b = self.bodies[i]
            dof = self.free_maps[i][b.node_dofs[:, vertices]]
            # the buffer, where its entries are read from V (fixed DOFs read 0: None where
            # every one is free), and whether the body has DOFs at all (else it stays zero)
            free = dof >= 0
            kept = (vertex_deformation(self, V, i, vertices), self.voff[i] + np.maximum(dof, 0),
                    None if free.all() else free, bool(self.voff[i + 1] > self.voff[i]))
            self._vertex_buffers[key] = kept
            return kept[0]
        out, where, free, has_dofs = kept
        if has_dofs:
            out[:, vertices] = V[where] if free is None else np.where(free, V[where], 0.0)
        return out

    def empty_geometry(self):
        """The :class:`Geometry` without rows, built once: constructing an empty sparse
        matrix cost more than a free-flight step's solve."""
        if self._empty is None:
            e = np.zeros(0, dtype=int)
            self._empty = Geometry(np.zeros(0), sp.csr_matrix((0, self.n_dofs)),
                                   np.zeros((0, self.n_rigid)), np.zeros(0), e, e)
        return self._empty

    def _spins(self, body):
        return id(body) in self._spinning

    def _rigid_rows(self, DG, i, w, normal, lever):
        """Add ``w n . alpha(lever)`` to the rigid columns of body ``i``."""
        for j, lab in enumerate(self.labels[i]):
            col = self.uoff[i] + j
            if lab == "x":
                DG[:, col] += w * normal[:, 0]
            elif lab == "y":
                DG[:, col] += w * normal[:, 1]
            else:
                DG[:, col] += w * (-lever[:, 1] * normal[:, 0] + lever[:, 0] * normal[:, 1])

    def _rigid_rows_3d(self, DG, i, w, normal, lever, theta):
        """Add body ``i``'s 3D rigid rows: ``w n`` on the translations and, on the
        rotation vector ``Theta`` (body frame at ``t_i``, :data:`FRAME_COLUMNS`),
        ``w R^T (lever x n)``: a point at ``lever`` moves by ``R (Theta x R^T lever)
        = (R Theta) x lever``, whose normal part is ``Theta . R^T (lever x n)``."""
        moment = None
        for j, lab in enumerate(self.labels[i]):
            col = self.uoff[i] + j
            if lab in "xyz":
                DG[:, col] += w * normal[:, "xyz".index(lab)]
                continue
            if moment is None:
                moment = np.cross(lever, normal) @ theta[i]        # rows (R^T (lever x n))^T
            DG[:, col] += w * moment[:, ("rx", "ry", "rz").index(lab)]


@dataclass
class Geometry:
    """The gap rows of all contacts at one pose, stacked: ``G = D_G U_G + D V + G0 + rate tau``."""

    G0: np.ndarray
    D: sp.csr_matrix
    DG: np.ndarray
    rate: np.ndarray
    contact_of_row: np.ndarray
    check: np.ndarray        # per row: index into its contact's check_vertices
    #: the slip rows, one per row, where a contact of the scene has friction (else None):
    #: ``s = D_G,t U_G + D_t (V - V_i) + rate_t tau``, Coulomb's ``mu`` per row
    tangent: "Tangent" = None
    #: check points left out behind an open target surface (``simulate``'s driver)
    behind: int = 0
    #: per contact (its index), how far the nodes of ``b`` that the second pass left to the
    #: first stand inside ``a``'s deformed surface, m (:func:`_unseen_depth`)
    unseen: dict = None

    @property
    def size(self):
        return self.G0.size

    def take(self, keep):
        """These rows where ``keep`` (bool, per row) holds, their slip rows with them."""
        T = self.tangent
        if T is not None:
            T = Tangent(T.D[keep], T.DG[keep], T.rate[keep], T.mu[keep])
        return Geometry(self.G0[keep], self.D[keep], self.DG[keep], self.rate[keep],
                        self.contact_of_row[keep], self.check[keep], T, self.behind, self.unseen)

    def gap(self, V):
        """``D V + G0``, m: the rows' gap at the deformation ``V`` (without the rigid part).

        Kept for the last ``V`` (the same array object): the step's end check, the
        recorder's penetration and the next step's start gap all ask for it at one state.
        The array returned is shared: read it, do not write it.
        """
        if not self.G0.size:            # no rows (the empty geometry, shared): no product
            return self.G0
        last = self.__dict__.get("_gap_at")
        if last is not None and last[0] is V:
            return last[1]
        g = self.D @ V + self.G0
        self.__dict__["_gap_at"] = (V, g)
        return g


@dataclass
class Tangent:
    """The slip rows of a :class:`Geometry`: row ``j`` is the tangent of its row ``j``."""

    D: sp.csr_matrix
    DG: np.ndarray
    rate: np.ndarray
    mu: np.ndarray


def drop_round_off(I, X, m, tol=None):
    """``X`` (the entries of rows ``I`` of an m-row ``D``) with every entry of at most
    ``tol`` (default :data:`ROW_DROP`) times its row's largest set to 0.

    Why: a body frame turned by round-off (a 3D frame's rotation moves by 1e-24
    rad under a symmetric load) gives the normal ``R^T n`` components of 1e-25
    on the axes it does not point along, and each DOF a row touches costs a
    unit-load response (three per node instead of one) and a larger ``-Q11``.
    Safe: ``R^T n`` itself is computed to an absolute ``~dim eps |n|`` per
    component, so such an entry is below the round-off of the row it sits in,
    and dropping it changes the row's gap ``D V`` by at most ``tol`` times
    ``(sum over the dropped entries' |V|) max |D_row|``, a relative change
    below ``tol`` times the number of entries per row: of the order of the
    round-off of the product itself. Rows with a component above ``tol`` of their
    largest (a turned normal) keep it; only the rows' free entries are compared.
    """
    tol = ROW_DROP if tol is None else tol
    if not tol or X.size == 0:
        return X
    a = np.abs(X)
    top = np.zeros(m)
    np.maximum.at(top, I, a)
    return np.where(a <= tol * top[I], 0.0, X)


def _csr(I, J, X, shape, kept=None):
    """The CSR matrix of the entries ``(I, J, X)`` without their zeros, in canonical form.

    What ``csr_matrix((X, (I, J)))`` followed by ``eliminate_zeros`` gives, built
    directly: through COO it cost 0.4 ms per contact, the largest part of a pile's
    rows. A normal along an axis leaves exact zeros, and each DOF D touches costs a
    solve, so they are dropped. Duplicates (none in gap rows) take the COO path.
    ``kept``, a dict (a layout of :meth:`System._layout`), keeps the order and the
    pointers for the next call with the same ``I``, ``J`` and zeros.
    """
    keep = X != 0.0
    if kept is not None and "keep" in kept and np.array_equal(kept["keep"], keep):
        # the same entries as last time, the same zeros: the same order and pointers, so the
        # first matrix built on them (by scipy's checked constructor) with the new values: its
        # shallow copy, whose values are replaced
        D = _shallow_copy(kept["first"])
        D.data = X[keep][kept["order"]]
        return D
    I, J, X = I[keep], J[keep], X[keep]
    order = np.lexsort((J, I))
    I, J, X = I[order], J[order], X[order]
    if np.any((I[1:] == I[:-1]) & (J[1:] == J[:-1])):
        D = sp.csr_matrix((X, (I, J)), shape=shape)
        D.eliminate_zeros()
        return D
    indptr = np.zeros(shape[0] + 1, dtype=np.int32)
    np.cumsum(np.bincount(I, minlength=shape[0]), out=indptr[1:])
    indices = J.astype(np.int32)
    D = sp.csr_matrix((X, indices, indptr), shape=shape)
    if kept is not None:
        # shared by the matrices built on this layout: nothing writes a D's index arrays; the
        # template is a copy of D as built, which no caller holds (or marks) afterwards
        kept.update(keep=keep, order=order, first=_shallow_copy(D))
    return D


def _shallow_copy(D):
    """``copy.copy(D)`` of a scipy matrix: a new object on the same attributes (what the copy
    protocol does for a class without ``__copy__``), without the protocol's 3 us."""
    out = type(D).__new__(type(D))
    out.__dict__.update(D.__dict__)
    return out


def _same_layout(layout, m, parts):
    """True if ``parts`` put their values where ``layout`` (:meth:`System._layout`) says."""
    if layout["m"] != m or len(layout["bodies"]) != len(parts):
        return False
    return all(i == j and v.shape == e[1].shape and np.array_equal(v, e[1])
               for j, v, (i, e) in zip(layout["bodies"], layout["verts"], parts))


def vstack_csr(mats):
    """The CSR matrices ``mats`` (one column count) stacked: what ``sp.vstack(mats).tocsr()``
    gives, by concatenating their arrays (scipy's checks cost 0.1 ms a block)."""
    if len(mats) == 1:
        return mats[0].tocsr()
    mats = [m.tocsr() for m in mats]
    n = mats[0].shape[1]
    if any(m.shape[1] != n for m in mats):
        raise ValueError(f"vstack_csr: column counts differ: {[m.shape[1] for m in mats]}")
    # each block's own pointers, shifted by the entries before it
    starts = np.cumsum([0] + [m.indptr[-1] for m in mats[:-1]])
    indptr = np.concatenate([mats[0].indptr[:1]] + [m.indptr[1:] + s for m, s in zip(mats, starts)])
    data = np.concatenate([m.data[:m.indptr[-1]] for m in mats])
    indices = np.concatenate([m.indices[:m.indptr[-1]] for m in mats])
    big = indptr[-1] > np.iinfo(np.int32).max
    itype = np.int64 if big else np.int32
    return sp.csr_matrix((data, indices.astype(itype, copy=False), indptr.astype(itype, copy=False)),
                         shape=(sum(m.shape[0] for m in mats), n))


def _same_signature(a, b):
    """Whether two :meth:`System._signature` are equal: the same bodies (by identity), shapes
    and values (NaN unequal, as in np.array_equal)."""
    return (len(a[0]) == len(b[0]) and all(x is y for x, y in zip(a[0], b[0]))
            and a[1] == b[1] and bool((a[2] == b[2]).all()))


def _block_diag(mats):
    """Sparse block diagonal; 0 x 0 blocks (rigid bodies) simply add nothing."""
    mats = [m for m in mats if m.shape[0]]
    return sp.block_diag(mats).tocsr() if mats else sp.csr_matrix((0, 0))


def body_max_abs(system, x):
    """(n_bodies,) ``max |x|`` over each body's part of the stacked ``x`` (0 for a body
    without deformation DOFs): one pass over all bodies, NaN kept."""
    out = np.zeros(len(system.bodies))
    ne = system._deformable
    if ne.size:
        # a body without DOFs between two others starts where the next one does: the
        # segments of reduceat are exactly the bodies' own
        out[ne] = np.maximum.reduceat(np.abs(x), system.voff[ne])
    return out


def speed_bounds(system, state):
    """(n_bodies,) bound on the speed of any point of each body, m/s.

    Kept for the last velocities (the same array objects): the reach of a state's
    rows and the step from it both ask. The array returned is shared: do not write it.
    """
    last = system.__dict__.get("_speed_at")
    if last is not None and last[0] is state.Udot and last[1] is state.Vdot:
        return last[2]
    u = system.rigid_parts(state.Udot)
    deform = body_max_abs(system, state.Vdot)
    if system.dim == 2:
        out = np.hypot(u[:, 0], u[:, 1]) + np.abs(u[:, 2]) * system.radius + np.sqrt(2.0) * deform
    else:
        out = (np.linalg.norm(u[:, :3], axis=1) + np.linalg.norm(u[:, 3:], axis=1) * system.radius
               + np.sqrt(3.0) * deform)
    system.__dict__["_speed_at"] = (state.Udot, state.Vdot, out)
    return out


#: Above this many body-body contacts the broad phase queries a KD-tree of the COMs
#: instead of testing every pair's bounding circles (both give the same pairs).
TREE_CONTACTS = 64


class BroadPhase:
    """Which contacts of a scene can close within a step: the tables, built once.

    Per contact its bodies (``a``, and ``b`` or -1 for an obstacle) and the
    size of ``a``; the body-body contacts by pair of bodies; the obstacle
    contacts by obstacle. :meth:`candidates` then costs a KD-tree query plus
    work in the number of close pairs, not in the number of contacts: a pile
    of n bodies paired automatically has n (n - 1) / 2 of them.
    """

    def __init__(self, scene):
        contacts = scene.contacts
        self.a = np.array([scene.index(c.a) for c in contacts], dtype=np.int64)
        self.b = np.array([scene.index(c.b) if c.elastic_target else -1 for c in contacts],
                          dtype=np.int64)
        self.size_a = np.array([c.a.size for c in contacts], dtype=float)
        #: the reach's floor, 1e-9 of each check body's size, m (computed once)
        self.floor_a = 1e-9 * self.size_a
        self.radius = np.array([b.radius for b in scene.bodies])
        self.elastic = np.flatnonzero(self.b >= 0)
        #: per contact: is the target elastic, and its body (0 for an obstacle: read masked)
        self.elastic_mask = self.b >= 0
        self.other = np.where(self.elastic_mask, self.b, 0)
        pairs = {}
        for k in self.elastic:
            pairs.setdefault((min(self.a[k], self.b[k]), max(self.a[k], self.b[k])), []).append(int(k))
        self.pairs = {key: np.array(v, dtype=np.int64) for key, v in pairs.items()}
        groups, disks = {}, {}
        for k in np.flatnonzero(self.b < 0):
            o = contacts[k].b
            if type(o) in DISKS:        # of one dimension each: evaluated together
                disks.setdefault(o.dims, []).append(int(k))
            else:
                groups.setdefault(id(o), (o, []))[1].append(int(k))
        #: (obstacle, its contacts, their bodies) per obstacle, disks and balls aside
        self.obstacles = [(o, np.array(ks, dtype=np.int64), self.a[ks]) for o, ks in groups.values()]
        #: per contact: is its target a disk or ball (their rows are built together)
        self.disk_contact = [not c.elastic_target and type(c.b) in DISKS for c in contacts]
        #: (the obstacle of each contact, the contacts, their bodies) of the disks (balls),
        #: whose COM gaps :func:`disk_gaps` takes in one pass
        self.disks = [([contacts[k].b for k in ks], np.array(ks, dtype=np.int64), self.a[ks],
                       disk_shapes([contacts[k].b for k in ks])) for ks in disks.values()]

    def elastic_candidates(self, X, reach, tree=None):
        """Body-body contacts whose bounding circles about the COMs come within ``reach``.

        ``tree`` None chooses: a KD-tree of the COMs queried at the largest
        reach that any pair needs (``query_pairs`` returns every pair within
        it, so nothing is lost), then the exact test per contact; or that test
        on every contact. Both give the same sorted indices.
        """
        k = self.elastic
        if not k.size:                  # obstacles only: nothing to test
            return k
        if tree is None:
            tree = k.size > TREE_CONTACTS
        if tree and k.size:
            finite = reach[k][np.isfinite(reach[k])]
            cutoff = 2.0 * self.radius.max() + finite.max(initial=0.0)
            close = cKDTree(X).query_pairs(cutoff, output_type="ndarray")
            lists = [self.pairs[key] for key in map(tuple, close.tolist()) if key in self.pairs]
            k = np.concatenate(lists + [k[~np.isfinite(reach[k])]]) if lists else k[~np.isfinite(reach[k])]
            k = np.unique(k)
        ia, ib = self.a[k], self.b[k]
        d = X[ia] - X[ib]
        # the test of _far_apart's first stage, element by element: the same contacts
        dist = np.hypot(d[:, 0], d[:, 1]) if d.shape[1] == 2 else np.sqrt((d * d).sum(axis=1))
        far = dist - self.radius[ia] - self.radius[ib] > reach[k]
        return k[~far]

    def obstacle_candidates(self, X, t, reach, deform):
        """Obstacle contacts that can close: all, but those a plane, disk or cylinder keeps far.

        The gap of a plane, a disk or a cylinder is a signed distance, so it changes by at
        most the distance moved: every point of body ``i`` lies within its
        radius plus ``deform[i]`` of the COM, and a contact whose COM gap is
        below ``-(radius + deform + reach)`` cannot have a row within reach.
        Any other obstacle's gap (``g / |grad g|`` of a user's ``g``) bounds
        nothing, and its contacts are all kept (their rows decide, in linearize).
        """
        out = []
        for obs, ks, ia, shape in self.disks:
            G, _ = disk_gaps(obs, X[ia].T, t, shape)
            out.append(ks[~(G + self.radius[ia] + deform[ia] < -reach[ks])])
        for o, ks, ia in self.obstacles:
            if type(o) not in (RigidPlane, RigidDisk, RigidSphere, RigidCylinder):
                out.append(ks)
                continue
            G, _ = o._at(X[ia].T, t)
            out.append(ks[~(G + self.radius[ia] + deform[ia] < -reach[ks])])
        return np.concatenate(out) if out else np.zeros(0, dtype=np.int64)

    def candidates(self, X, t, reach, deform, tree=None):
        """Sorted indices of the contacts that the broad phase cannot leave out."""
        elastic = self.elastic_candidates(X, reach, tree)
        if not (self.obstacles or self.disks):          # sorted already: nothing to merge
            return elastic
        obstacle = self.obstacle_candidates(X, t, reach, deform)
        if not elastic.size and len(self.obstacles) + len(self.disks) == 1:
            return obstacle         # one group's contacts, listed in order: sorted already
        return np.sort(np.concatenate([elastic, obstacle]))


def _far_apart(c, ia, ib, X, theta, reach):
    """Broad phase between two elastic bodies: True if the check points' bounding box,
    grown by ``reach``, misses the target surface's (the bounding circles passed)."""
    (P0, P1), (Q0, Q1) = (_placed_box(X[i], theta[i], r0, box) for i, r0, box in
                          zip((ia, ib), (c._check_r0, c._target_r0), c._boxes))
    return bool((P0 - reach > Q1).any() or (Q0 - reach > P1).any())


def _placed_box(x, theta, r0, box):
    """``(lo, hi)``, m: the box of the points ``x + R(theta) r0`` (_placed, from the positions
    the contact keeps). Unturned, ``R r0`` is ``r0`` and rounding is monotonic: the box is
    ``x`` plus ``r0``'s ``box``, to the bit."""
    if isinstance(theta, float) and theta == 0.0:   # (a 3D frame's theta is its matrix)
        return x + box[0], x + box[1]
    P = x[:, None] + rotation_of(theta) @ r0
    return P.min(axis=1), P.max(axis=1)


def reach_array(reach, n):
    """``reach`` (None, or per contact a float or None) as an (n,) array; inf: never left out."""
    if reach is None:
        return None
    out = np.array([np.inf if r is None else r for r in reach], dtype=float) \
        if not isinstance(reach, np.ndarray) else reach.astype(float)
    if out.shape != (n,):
        raise ValueError(f"reach: expected one value per contact ({n}), got shape {out.shape}")
    return out


def deformation_bounds(system, V):
    """(n_bodies,) bound on how far any node of each body is moved by ``V``, m (0 without ``V``)."""
    if V is None:
        return np.zeros(len(system.bodies))
    # kept for the last V (the same array object): a state's reach and its rows both ask;
    # the array returned is shared, do not write it
    last = system.__dict__.get("_deform_at")
    if last is not None and last[0] is V:
        return last[1]
    out = np.sqrt(system.dim) * body_max_abs(system, V)
    system.__dict__["_deform_at"] = (V, out)
    return out


def vertex_deformation(system, V, i, vertices, out=None):
    """(2, n_nodes) deformation of body ``i`` in its own frame, filled at ``vertices`` (nodes).

    Zeros elsewhere and at fixed DOFs: only the check points are read, so the
    cost follows the contact surface and not the mesh. ``out``, an array that
    earlier calls filled at the same ``vertices`` only, is filled again in place.
    """
    b = system.bodies[i]
    out = np.zeros(b.node_dofs.shape) if out is None else out
    if system.voff[i + 1] == system.voff[i]:
        return out
    dof = system.free_maps[i][b.node_dofs[:, vertices]]
    out[:, vertices] = np.where(dof >= 0, V[system.voff[i] + np.maximum(dof, 0)], 0.0)
    return out


def linearize(system, X, theta, t=0.0, reach=None, V=None, dt=None):
    """Gap rows of every contact at the poses ``(X, theta)`` and time ``t``.

    ``dt`` (s), the step the rows are for, gives the gap rate of an obstacle
    with a prescribed ``position(t)`` (its motion over ``[t, t + dt]``).

    With ``reach`` (per contact, m) a broad phase leaves out the contacts
    whose check points are all farther than that from their target; a contact
    whose ``reach`` is None (or inf) is never left out. The close pairs of
    bodies come from a KD-tree of the COMs (:class:`BroadPhase`), so that the
    cost follows the contacts that can close, not the n (n - 1) / 2 pairs.

    Between two elastic bodies the undeformed surfaces are placed rigidly, as
    in the paper, which keeps each force pair on one line (angular momentum);
    a contact with ``geometry="deformed"`` places the deformed surfaces and,
    as against an obstacle, sets ``G0 = G(V) - D V``.
    Against a rigid obstacle, given the deformation ``V``, the deformed check
    points are placed instead and ``G0 = G(V) - D V``, so that ``D V + G0`` is
    the true gap at ``t_i``: the two differ at second order in the deformation,
    but with undeformed levers the rotation column of ``D_G`` misses
    ``omega x R v`` and an obstacle does work on a spinning body (+4.8 % energy
    in a soft spinning bar hitting a wall).
    """
    scene = system.scene
    rate, chk = [], []
    # [(key, rows, whether G0 is set from the rows' gap at V: G0 = G(V) - D V)], in the
    # stacked order; their D is built once for all (System.stacked_rows)
    parts = []
    friction = system.friction
    Ts, TGs, trate, mus = [], [], [], []
    unseen = {}
    reach = reach_array(reach, len(scene.contacts))
    if reach is None:
        candidates = range(len(scene.contacts))
    else:
        broad = system.broad
        candidates = broad.candidates(X, t, reach, deformation_bounds(system, V)).tolist()
        reach_of = reach.tolist()      # floats, read one per candidate
    batched = _disk_rows(system, candidates, X, theta, t, V, dt)
    # per part its contacts and their numbers of rows (each row's contact_of_row)
    ids, sizes = [], []
    for k in candidates:
        c = scene.contacts[k]
        if not c.elastic_target and system.broad.disk_contact[k] and batched:
            run = batched.get(k)
            if run is None:
                if c.check_vertices.size:
                    continue        # in the run of an earlier candidate
            else:
                # a run of disks of one body: one part, as if its contacts' parts were stacked
                part = _run_part(run[1], run[0], run[2], reach)
                if part is None:
                    continue
                rows, ks, ms = part
                parts.append((("run",) + tuple(ks), rows, V is not None))
                ids.extend(ks), sizes.extend(ms)
                rate.append(rows.rate)
                chk.append(rows.check)
                if friction:
                    Dt, DGt = system.gap_matrices(rows.tangent(), key=(parts[-1][0], "t"))
                    Ts.append(Dt); TGs.append(DGt); trate.append(rows.tangent_rate)
                    mus.append(np.repeat([scene.contacts[j].friction for j in ks], ms))
                continue
        ia = system.broad.a[k]
        rk = None if reach is None or not math.isfinite(reach_of[k]) else reach_of[k]
        va = None
        if c.elastic_target:
            ib = system.broad.b[k]
            if rk is not None and _far_apart(c, ia, ib, X, theta, rk):
                continue
            va = vb = None
            if V is not None and c.geometry == "deformed":   # G0 + D V: the gap at t_i
                va = system.deformation_at((k, "a"), ia, V, c.check_vertices)
                vb = system.deformation_at((k, "b"), ib, V, c.segment_vertices)
            back = scene.second_passes[k]
            pa, pb = (X[ia], theta[ia]), (X[ib], theta[ib])
            rows = elastic_rows(c, pa, pb, va, vb, reach=rk, measures=back is not None and "feet")
            # b's nodes on a's surface, less those pass one holds: none on flat faces pressed
            # together, which are then never built
            void = back is not None and second_pass_void(c, rows, pb)
            if void and V is not None and not on_nodes(c, pa, pb):
                # void by the rule, but b's nodes between a's: measured, not posed
                unseen[k] = _unseen_depth(system, k, None, None, pa, pb, V, rk)
            if back is not None and not void:
                vb2 = va2 = None
                if V is not None and c.geometry == "deformed":
                    vb2 = system.deformation_at((k, "rb"), ib, V, back.check_vertices)
                    va2 = system.deformation_at((k, "ra"), ia, V, back.segment_vertices)
                posed = elastic_rows(back, pb, pa, vb2, va2, reach=rk)
                rows, second = both_passes(rows, posed)
                if V is not None and second.size < posed.size:
                    unseen[k] = _unseen_depth(system, k, posed, second, pa, pb, V, rk)
                parts.append(((k, "r"), second, V is not None and vb2 is not None))
                ids.append(k), sizes.append(second.size)
                rate.append(second.rate)
                chk.append(second.check + c.check_vertices.size)
                if friction:
                    Dt2, DGt2 = system.gap_matrices(second.tangent(), key=(k, "rt"))
                    Ts.append(Dt2); TGs.append(DGt2); trate.append(second.tangent_rate)
                    mus.append(np.full(second.size, c.friction))
        else:
            # an obstacle's rows cost no more than a broad-phase test: their gaps decide
            v = None
            if V is not None:      # one buffer per contact: zero away from its check points
                v = system.deformation_at(k, ia, V, c.check_vertices)
            # a user's own obstacle class may not take dt: only a prescribed motion needs it
            rows = c.b.rows(c, (X[ia], theta[ia]), t, v, dt=dt) if \
                getattr(c.b, "position", None) is not None else c.b.rows(c, (X[ia], theta[ia]), t, v)
            if rk is not None and rows.G0.max(initial=-np.inf) < -rk:
                continue
        parts.append((k, rows, V is not None and (va is not None or not c.elastic_target)))
        ids.append(k), sizes.append(rows.size)
        rate.append(rows.rate)
        chk.append(rows.check)
        if friction:
            Dt, DGt = system.gap_matrices(rows.tangent(), key=(k, "t"))
            Ts.append(Dt); TGs.append(DGt); trate.append(rows.tangent_rate)
            mus.append(np.full(rows.size, c.friction))
    if not parts:
        return system.empty_geometry()
    D, DG = system.stacked_rows([p[:2] for p in parts], theta)
    # D V of the parts whose G0 it sets, in one product (each row's sum is its own part's)
    at_V = [p[2] for p in parts]
    DV = D @ V if any(at_V) else None
    G0, r0 = [], 0
    for key, rows, at in parts:
        G0.append(rows.G0 - DV[r0:r0 + rows.size] if at else rows.G0)
        r0 += rows.size
    tangent = None
    if friction:
        tangent = Tangent(vstack_csr(Ts), np.vstack(TGs), np.concatenate(trate),
                          np.concatenate(mus))
    cid = np.repeat(ids, sizes)       # each row's contact
    geom = Geometry(_joined(G0), D, DG, _joined(rate), cid, _joined(chk), tangent,
                    unseen=unseen or None)
    if all(at_V):      # gap(V) = D V + G0: the same rows' sums, kept
        geom.__dict__["_gap_at"] = (V, DV + geom.G0)
        geom.__dict__["_DV_at"] = (V, DV)
    return geom


def _disk_rows(system, candidates, X, theta, t, V, dt):
    """``{k: (contacts, Rows, sizes)}`` of the ``candidates`` against disks (balls), built
    together (:func:`~skfem_contact.model.obstacles.disk_runs`, the same bits as one by one):
    per run of consecutive candidates of one body, keyed by its first contact, one
    :class:`Rows` of all its contacts' rows end to end and each one's number of rows; empty
    where fewer than two are."""
    if len(candidates) < 2:         # (a plane's, an elastic pair's: nothing to batch)
        return {}
    disk, a, contacts = system.broad.disk_contact, system.broad.a, system.scene.contacts
    runs, last = [], None
    for k in candidates:
        if disk[k] and contacts[k].check_vertices.size:
            if last is not None and a[last] == a[k]:
                runs[-1].append(k)
            else:
                runs.append([k])
            last = k
        else:
            last = None     # a run is consecutive in the stacked order
    if sum(len(run) for run in runs) < 2:
        return {}
    items = []
    for run in runs:
        ia = a[run[0]]
        v = None
        if V is not None:       # one buffer per run: zero away from its check points
            key = run[0] if len(run) == 1 else ("run",) + tuple(run)
            verts = contacts[run[0]].check_vertices if len(run) == 1 else \
                np.concatenate([contacts[k].check_vertices for k in run])
            v = system.deformation_at(key, ia, V, verts)
        pose = (X[ia], theta[ia])
        items.append([(contacts[k], pose, v) for k in run])
    # the runs by the contacts' numbers: a scene's contacts and their disks do not change
    out = disk_runs(items, t, dt, tangents=system.friction, kept=system._disks_kept,
                    key=tuple(map(tuple, runs)))
    return {run[0]: (run, rows, sizes) for run, (rows, sizes) in zip(runs, out)}


def _run_part(rows, ks, sizes, reach):
    """``(rows, ks, sizes)`` of a run of disk contacts (:func:`_disk_rows`) without those
    whose rows are all farther than their ``reach`` (None: every one kept); None if none is
    left. A contact's own test in :func:`linearize`, all at once."""
    if reach is None:
        return rows, ks, sizes
    starts = np.cumsum([0] + sizes[:-1])
    # inf (never left out) and NaN (a NaN gap or reach) compare False: kept, as one by one
    far = np.maximum.reduceat(rows.G0, starts) < -reach[ks]
    if not far.any():
        return rows, ks, sizes
    if far.all():
        return None
    keep = np.repeat(~far, sizes)
    return (_take_rows(rows, keep), [k for k, f in zip(ks, far) if not f],
            [m for m, f in zip(sizes, far) if not f])


def _take_rows(rows, keep):
    """The :class:`Rows` of one entry ``rows`` at the rows where ``keep`` holds."""
    (body, verts, w, nb, lever), = rows.entries
    out = Rows(G0=rows.G0[keep], normal=rows.normal[keep],
               entries=[(body, verts[keep], w[keep], nb[keep], lever[keep])],
               check=rows.check[keep], rate=rows.rate[keep])
    out.tangent_rate = None if rows.tangent_rate is None else rows.tangent_rate[keep]
    return out


def _joined(parts):
    """The arrays ``parts`` end to end; one part is returned as it is (a Geometry's arrays
    are new to it and nothing writes them)."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


class _SupportMotion:
    """The prescribed DOFs ``p`` of one body's moving supports and their coupling blocks.

    ``M`` is the body's mass on all DOFs as the impact law has it.
    """

    def __init__(self, body, M):
        if any(body.damping):
            raise ValueError("damping: a body with a moving support must be undamped (the "
                             "damping of the prescribed motion is not modelled)")
        self.body = body
        self.p = np.concatenate([dofs for *_, dofs in body.moving_supports])
        f = body.free_dofs
        K = body.K_full
        self.K_fp, self.K_pf, self.K_pp = K[f][:, self.p], K[self.p][:, f], K[self.p][:, self.p]
        self.M_fp, self.M_pf, self.M_pp = M[f][:, self.p], M[self.p][:, f], M[self.p][:, self.p]
        self.M = M

    def at(self, t):
        return self.body.support_motion(t)[self.p]

    def samples(self, t, dt):
        return self.at(t), self.at(t + 0.5 * dt), self.at(t + dt)

    @staticmethod
    def means(u, te):
        """``(<u>, <u''>)`` of the quadratic through ``u = (u1, u2, u3)`` at ``tau = 0, dt/2, dt``."""
        mean = sum(w * u[int(round(2 * c))] for w, c in te.load_weights)
        return mean, 4.0 * (u[0] - 2.0 * u[1] + u[2]) / te.dt**2

    def velocity(self, t, dt):
        """The prescribed velocity at ``t``: the end slope of the step's quadratic that ends
        there (the start slope of the first step at t = 0), m/s."""
        if dt is None:
            raise ValueError("dt: a moving support's velocity needs the step (System(..., dt=))")
        if t <= 0.0:
            u1, u2, u3 = self.samples(t, dt)
            return (-3.0 * u1 + 4.0 * u2 - u3) / dt
        u1, u2, u3 = self.samples(t - dt, dt)
        return (u1 - 4.0 * u2 + 3.0 * u3) / dt


def _check_moving_supports(scene):
    """A contact surface on a moving support's nodes is refused: the rows do not see it move."""
    for k, c in enumerate(scene.contacts):
        sides = [(c.a, c.check_vertices)] + ([(c.b, c.segment_vertices)] if c.elastic_target else [])
        for body, verts in sides:
            for name, _, comps, dofs in body.moving_supports:
                if np.intersect1d(body.node_dofs[:, verts], dofs).size:
                    raise ValueError(f"{name}: contact {k} has check points or segments on the "
                                     f"moving support's nodes, which its rows cannot follow")


def body_diagnostics(system, i, state):
    """COM position and velocity, kinetic and strain energy of body ``i`` at ``state``.

    A body with moving supports has its energies on all DOFs, the prescribed ones
    at their displacement and velocity at ``state.t``.
    """
    sm = system.supports_moving[i]
    if sm is not None:
        return _moving_diagnostics(system, i, state, sm)
    b, lab = system.bodies[i], system.labels[i]
    v, vd = state.V[system.vslice(i)], state.Vdot[system.vslice(i)]
    ud = dict(zip(lab, state.Udot[system.uslice(i)]))
    M, K = system.body_M[i], b.K       # the mass the dynamics uses (see impact.py)
    # the field's own centre of mass, sum_ab M_ab x_b / m: all rows, a support's included
    TM = system.com_rows[i]
    R = system.frame_rotation(state.theta[i])
    com = state.X[i] + R @ (TM @ v) / b.mass_total
    vcom = np.array([ud.get(k, 0.0) for k in "xyz"[:system.dim]]) + R @ (TM @ vd) / b.mass_total
    if b.model == "axisymmetric":
        # the r "translation" is a uniform radial expansion, not a motion of the COM:
        # a body of revolution keeps its centre of mass on the axis
        com[0], vcom[0] = 0.0, 0.0
    Udot = state.Udot[system.uslice(i)]
    M0 = system.M0[system.uslice(i), system.uslice(i)]
    kinetic = 0.5 * vd @ (M @ vd) + 0.5 * Udot @ (M0 @ Udot)
    return com, vcom, kinetic, 0.5 * v @ (K @ v)


def _moving_diagnostics(system, i, state, sm):
    """:func:`body_diagnostics` of a supported body whose supports move (no rigid part)."""
    b = system.bodies[i]
    u, ud = np.zeros(b.basis.N), np.zeros(b.basis.N)
    u[b.free_dofs], ud[b.free_dofs] = state.V[system.vslice(i)], state.Vdot[system.vslice(i)]
    u[sm.p], ud[sm.p] = sm.at(state.t), sm.velocity(state.t, system.dt)
    T = b._translations
    com = state.X[i] + T.T @ (sm.M @ u) / b.mass_total
    vcom = T.T @ (sm.M @ ud) / b.mass_total
    if b.model == "axisymmetric":       # as body_diagnostics: the COM stays on the axis
        com[0], vcom[0] = 0.0, 0.0
    return com, vcom, 0.5 * ud @ (sm.M @ ud), 0.5 * u @ (b.K_full @ u)


def body_fields(system, i, state):
    """Global nodal displacement and velocity of body ``i``, each (dim, n_nodes): every node
    of ``mesh.p``.

    The displacement is measured from the reference mesh, rigid motion included:
    ``x = X_G + R(theta) (r0 + v)``.
    """
    b, lab = system.bodies[i], system.labels[i]
    full_v, full_vd = np.zeros(b.basis.N), np.zeros(b.basis.N)
    full_v[b.free_dofs], full_vd[b.free_dofs] = state.V[system.vslice(i)], state.Vdot[system.vslice(i)]
    sm = system.supports_moving[i]
    if sm is not None:
        full_v[sm.p], full_vd[sm.p] = sm.at(state.t), sm.velocity(state.t, system.dt)
    v, vd = full_v[b.node_dofs], full_vd[b.node_dofs]
    R = system.frame_rotation(state.theta[i])
    rel = R @ (b.r0 + v)
    ud = dict(zip(lab, state.Udot[system.uslice(i)]))
    if system.dim == 3:
        omega = R @ np.array([ud.get(k, 0.0) for k in ("rx", "ry", "rz")])   # global spin
        vel = (np.array([ud.get(k, 0.0) for k in "xyz"])[:, None] + hat(omega) @ rel + R @ vd)
        return state.X[i][:, None] + rel - b.mesh.p, vel
    omega = ud.get("theta", 0.0)
    vel = (np.array([ud.get("x", 0.0), ud.get("y", 0.0)])[:, None]
           + omega * np.array([-rel[1], rel[0]]) + R @ vd)
    return state.X[i][:, None] + rel - b.mesh.p, vel


def _unseen_depth(system, k, posed, kept, pose_a, pose_b, V, reach):
    """How far (m) the nodes of ``b`` whose second-pass rows (``posed``) the rule dropped
    (``kept`` are the rest) stand inside ``a``'s deformed surface; 0 where none is inside.

    :func:`~skfem_contact.model.contact.second_pass` drops ``b``'s nodes where the
    surfaces conform as meshed: the first pass holds ``a``'s nodes, but the strain can
    bend a node of ``b`` between them into ``a``, which no row sees (flat Q2 blocks of
    unequal meshes: 2 % of an edge at 3 % strain). With
    ``geometry="deformed"`` the posed rows' ``G0`` are the deformed surfaces' gaps;
    otherwise they are placed undeformed, and the dropped nodes are posed again on the
    deformed surfaces for the measure. A void second pass (never built for its rows:
    :func:`~skfem_contact.model.contact.second_pass_void`; ``posed`` None) is posed for
    the measure alone, unless every node of ``b`` faces a node of ``a`` as placed
    (:func:`~skfem_contact.model.contact.on_nodes`), where it stands in by the faces'
    bend over their offset at most (the paper's bars: 3e-17 m).
    """
    if posed is None:                   # a void pass: every node of b, posed for the measure
        return _deepest(_posed_deformed(system, k, pose_a, pose_b, V, reach).G0)
    dropped = posed.check[~np.isin(posed.check, kept.check)]
    if system.scene.contacts[k].geometry != "deformed":   # posed undeformed: again, deformed
        again = _posed_deformed(system, k, pose_a, pose_b, V, reach)
        return _deepest(again.G0[np.isin(again.check, dropped)])
    return _deepest(posed.G0[np.isin(posed.check, dropped)])


def _posed_deformed(system, k, pose_a, pose_b, V, reach):
    """The second pass of contact ``k`` (``b``'s nodes against ``a``), posed on the deformed
    surfaces at ``V``, for a measure (no row of it is kept)."""
    back, ia, ib = system.scene.second_passes[k], system.broad.a[k], system.broad.b[k]
    vb = system.deformation_at((k, "rb"), ib, V, back.check_vertices)
    va = system.deformation_at((k, "ra"), ia, V, back.segment_vertices)
    return elastic_rows(back, pose_b, pose_a, vb, va, reach=reach, measures=False)


def _deepest(gap):
    """The largest gap ``G > 0`` (m), 0 where none is positive."""
    return max(0.0, float(gap.max(initial=0.0)))
