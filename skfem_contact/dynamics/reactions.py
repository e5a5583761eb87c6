"""What the supports do, and each body's momentum: histories for :class:`Result`.

Reactions
    The force the supports exert on a body is what the equation of motion
    needs at its fixed DOFs ``c`` (the free ones ``f`` are solved for):
    ``R = M_cf a + C_cf <vdot> + K_cf <v> - F_c``, summed per component; loads
    in time enter ``F_c`` as the step's W-mean, and a moving support's DOFs
    ``p`` add ``M_cp <u_p''> + K_cp <u_p>``, the force that moves them. It is
    taken in the time element's own balance, the W-weighted one the step
    solves on the free DOFs, ``M a + C <vdot> + K <v> = F* - D^T P`` with the
    step's constant acceleration ``a`` and ``<v> = v1 + theta1 dt vdot1 +
    theta2 dt^2/2 a``, ``<vdot> = vdot1 + theta1 dt a`` (``vdot1`` after the
    jump): not at the step's ends, where that equation does not hold. So,
    like ``contact_force``, ``reactions[i]`` is the weighted force over the
    step ending at ``t[i]`` (at ``force_time[i]``; row 0 is zero), and a
    velocity jump's share at the supports, ``M_cf`` times the jump, enters
    as that impulse over ``dt``. Then ``sum dt reactions`` is the supports'
    impulse exactly, and summing all rows, where ``1^T K = 0``, leaves ``dp/dt
    = R + F + contact`` (:class:`Momenta`) step by step. A user's ``K`` with a
    foundation (springs to the ground, allowed on a supported body) adds the
    foundation's force to that balance; it is not a support reaction.

    Not counted: a contact force acting on a supported node itself (a contact
    surface that reaches into the support passes that force straight to it,
    and the step's rows keep no entries at fixed DOFs). Rather than a wrong
    figure, a step in which a contact may have pushed on a supported node (a
    check point on one, or one within a segment's length of a supported
    segment vertex) gives NaN for that body.

Momentum
    Of the nodal motion, with the dynamics' own mass on all DOFs (the
    supports' rows included, whose mass couples to the moving nodes):
    ``p = sum_ab M_ab xdot_b``, which is ``m`` times ``com_velocity``; and the
    angular momentum about the origin in the method's small-deformation
    kinematics, ``L = sum_ab M_ab xbar_a x xdotbar_b`` with the undeformed
    nodes placed rigidly, ``xbar = x_G + R r0``, and ``xdotbar = xdot_G +
    omega e_z x R r0 + R vdot`` (the deformation is left out of the levers, as
    in the contact rows). For a free body the mean-axis conditions make that
    ``m x_G x xdot_G + J_G omega``, which the method balances exactly; for a
    supported one it is ``sum_ab M_ab x_a x udot_b`` about the reference nodes.
    Plane models only (0 for axisymmetric bodies, which cannot turn). With the
    deformed levers the nodal ``L`` differs at first order in the strain (the
    inertia a deformation changes, ``2 omega sum_M r0 . v``): 2e-4 of ``L`` in
    two colliding blocks, which the floating frame leaves out.
"""
import numpy as np
import scipy.sparse as sp

from .step import matvec, stacked_blocks
from .system import body_diagnostics


class SupportForces:
    """The reaction rows of a scene's supported bodies, built once per run."""

    def __init__(self, system, te):
        self.system, self.te = system, te
        self.rows = {}          # body index -> (M rows, K rows, alpha, beta, load) summed per component
        self.extra = {}         # body index -> (T, fixed DOFs, moving supports' (M, K) rows or None)
        for i, b in enumerate(system.bodies):
            if not b.supported:
                continue
            c, f = b.fixed_dofs, b.free_dofs
            T = b._translations[c].T                          # sums the fixed rows per component
            if b.model == "axisymmetric":
                T = T * np.array([[0.0], [1.0]])              # radial sums cancel around the axis
            F = system._global_loads[i]
            self.rows[i] = (np.asarray(T @ system.body_M_full[i][c][:, f]),
                            np.asarray(T @ b.K_full[c][:, f]), b.damping[0], b.damping[1],
                            np.zeros(system.dim) if F is None else T @ F[c])
            # loads in time and moving supports: their W-means over each step (as the step's)
            sm = system.supports_moving[i]
            self.extra[i] = (T, c, None if sm is None else
                             (np.asarray(T @ sm.M[c][:, sm.p]), np.asarray(T @ b.K_full[c][:, sm.p])))
        self.hazards = list(self._hazards())

    def _hazards(self):
        """``(contact, body, (pass, offset), check mask or None, (points, reach) or None)``
        where a contact can push on a supported node: its check points there, or its
        segments' vertices; each pass of a two-pass contact on its own."""
        scene = self.system.scene
        for k, (first, back) in enumerate(zip(scene.contacts, scene.second_passes)):
            for c, offset in [(first, 0)] + ([(back, first.check_vertices.size)] if back else []):
                yield from self._pass_hazards(scene, k, c, offset)

    @staticmethod
    def _pass_hazards(scene, k, c, offset):
        """:meth:`_hazards` of one pass ``c`` of contact ``k``; its rows' check points are
        numbered from ``offset`` (a second pass's after the first's)."""
        for side, body in (("a", c.a), ("b", c.b if c.elastic_target else None)):
            if body is None or not body.supported:
                continue
            i = scene.index(body)
            held = np.isin(body.node_dofs, body.fixed_dofs).any(axis=0)   # per node
            if side == "a" and held[c.check_vertices].any():
                yield k, i, (c, offset), held[c.check_vertices], None
            if side == "b" and held[c.segment_vertices].any():
                seg = c.segments[:, held[c.segments].any(axis=0)]
                # every side of each piece: a 2D segment's one, a 3D triangle's three
                e = body.mesh.p[:, np.roll(seg, -1, axis=0)] - body.mesh.p[:, seg]
                pts = body.mesh.p[:, np.intersect1d(seg, np.flatnonzero(held))]
                yield k, i, (c, offset), None, (pts, float(np.sqrt((e * e).sum(axis=0)).max()))

    def _pushed_on_supports(self, before, report):
        """Bodies whose supported nodes a contact may have pushed in this step."""
        out = set()
        if report is None or not report.P.size or not self.hazards:
            return out
        sysm = self.system
        loaded = (report.P > 0.0) | (report.S > 0.0)
        for k, i, (c, offset), mask, near in self.hazards:
            rows = loaded & (report.contact_of_row == k)
            chk = report.check[rows] - offset       # this pass's own check points
            chk = chk[(chk >= 0) & (chk < c.check_vertices.size)]
            if not chk.size:
                continue
            if mask is not None and mask[chk].any():
                out.add(i)
            elif near is not None:
                ia = sysm.scene.index(c.a)
                x = c.a.mesh.p[:, c.check_vertices[chk]] - c.a.com[:, None]
                x = before.X[ia][:, None] + sysm.frame_rotation(before.theta[ia]) @ x
                pts, reach = near
                # the deformation moves both sides: a margin of their largest displacement
                grow = np.abs(before.V[sysm.vslice(ia)]).max(initial=0.0) + \
                    np.abs(before.V[sysm.vslice(i)]).max(initial=0.0)
                d = np.sqrt(((x[:, :, None] - pts[:, None, :]) ** 2).sum(axis=0)).min()
                if d <= 1.01 * reach + 2.0 * grow:
                    out.add(i)
        return out

    def _in_time(self, i, t):
        """The part of body ``i``'s reaction from its loads in time and moving supports over
        the step from ``t``: ``-<F_c>`` and ``M_cp <u_p''> + K_cp <u_p>``."""
        sysm, te = self.system, self.te
        b, (T, c, moving) = sysm.bodies[i], self.extra[i]
        out = np.zeros(sysm.dim)
        if b.time_loads:
            F = sum(w * (b.F_at(t + k * te.dt) - b.F_full) for w, k in te.load_weights)
            out -= T @ F[c]
        if moving is not None:
            mean, acc = sysm.supports_moving[i].means(sysm.supports_moving[i].samples(t, te.dt), te)
            out += moving[0] @ acc + moving[1] @ mean
        return out

    def __call__(self, before, after, report=None):
        """(n_bodies, 2) N: the supports' force on each body over the step ``before -> after``
        (``report``: the step's, to see contact forces on supported nodes)."""
        out = np.zeros((len(self.system.bodies), self.system.dim))
        if not self.rows:
            return out
        unknown = self._pushed_on_supports(before, report)
        dt, th1, th2 = self.te.dt, self.te.theta1, self.te.theta2
        for i, (Mr, Kr, alpha, beta, Fr) in self.rows.items():
            s = self.system.vslice(i)
            v1, vd1, v3, vd3 = before.V[s], before.Vdot[s], after.V[s], after.Vdot[s]
            # the step's constant acceleration and the velocity after the jump, from its ends
            a = 2.0 * (dt * vd3 - (v3 - v1)) / dt**2
            vd1p = vd3 - dt * a
            v_mean = v1 + th1 * dt * vd1p + 0.5 * th2 * dt**2 * a
            vd_mean = vd1p + th1 * dt * a
            out[i] = Mr @ ((vd3 - vd1) / dt) + Kr @ v_mean - Fr
            out[i] += self._in_time(i, before.t)
            if alpha or beta:
                out[i] += alpha * (Mr @ vd_mean) + beta * (Kr @ vd_mean)
            if i in unknown:
                out[i] = np.nan
        return out


#: Up to this many bodies :meth:`Momenta.bodies` goes body by body on Python floats
#: (the same bits as its array expressions, which pay ~20 calls whatever the count).
FEW_BODIES = 8


class Momenta:
    """Each body's linear and angular momentum at a state: two rows per body, built once.

    With ``xbar = x_G + R r0``, ``xdotbar = xdot_G + omega e_z x R r0 + R vdot``
    and ``sum_M r0 = 0`` (the centre of mass):

        p = m xdot_G + R sum_M vdot,
        L = m x_G x xdot_G + x_G x R sum_M vdot + J_G omega + sum_M r0 x vdot,

    where ``sum_M vdot`` (``System.com_rows``) and ``sum_M r0 x vdot`` are rows
    of the dynamics' mass on all DOFs applied to the free ones; both vanish for
    a free body by the mean-axis conditions (to round-off).
    """

    def __init__(self, system):
        self.system = system
        self.rows, self.polar = [], []
        #: the bodies with moving supports (their energies are taken on all DOFs)
        self.moving = [i for i, sm in enumerate(system.supports_moving) if sm is not None]
        self.mass = np.array([b.mass_total for b in system.bodies], dtype=float)
        if system.dim == 3:
            self._init_3d(system)
            return
        for b, M in zip(system.bodies, system.body_M_full):
            lever = np.zeros(b.basis.N)
            lever[b.node_dofs] = [-b.r0[1], b.r0[0]]          # e_z x r0, every node
            self.rows.append(np.asarray(M[:, b.free_dofs].T @ lever))
            self.polar.append(float(lever @ (M @ lever)))
        nb = len(system.bodies)
        # the three rows of every body (sum_M x, sum_M y, sum_M r0 x) over the stacked
        # DOFs: a state's sums for all bodies are two sparse products, not 3 per body.
        # Row r nb + i is body i's r-th sum: each sum of all bodies is one contiguous run
        I, J, X = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)], [np.zeros(0)]
        for i, (com, lev) in enumerate(zip(system.com_rows, self.rows)):
            blk = np.vstack([com, lev[None, :]])
            r, c = np.nonzero(blk)
            I.append(r * nb + i); J.append(system.voff[i] + c); X.append(blk[r, c])
        self.stacked = sp.csr_matrix((np.concatenate(X), (np.concatenate(I), np.concatenate(J))),
                                     shape=(3 * nb, system.n_dofs))
        self.mass = np.array([b.mass_total for b in system.bodies], dtype=float)
        self.axisymmetric = np.array([b.model == "axisymmetric" for b in system.bodies], dtype=bool)
        self.polar_array = np.array(self.polar, dtype=float)
        self._any_axisymmetric = bool(self.axisymmetric.any())
        self._mass_polar = list(zip(self.mass.tolist(), self.polar_array.tolist()))
        # a recorded row's four products (the sums of V and Vdot, M Vdot, K V) in one, on
        # [V, Vdot]: each of its rows is the row of its block, entries in the same order, so
        # every sum is the one of its own product, bit for bit, at one call's cost, not four
        n = system.n_dofs
        self._fused = stacked_blocks([(self.stacked, 0), (self.stacked, n), (system.M, n),
                                       (system.K, 0)], 2 * n)

    def _init_3d(self, system):
        """Per 3D body: the rows ``sum_M ()`` and ``sum_M r0 x ()`` on its free DOFs (3 each),
        and the inertia tensor ``J`` of the undeformed body about its centre of mass."""
        self.rows3, self.inertia3 = [], []
        for b, M in zip(system.bodies, system.body_M_full):
            Phi = b.rigid_modes(("rx", "ry", "rz"), free=False)        # e_k x r0 at every DOF
            self.rows3.append((np.asarray(b._translations.T @ M[:, b.free_dofs]),
                               np.asarray(Phi.T @ M[:, b.free_dofs])))
            self.inertia3.append(Phi.T @ (M @ Phi))

    def _bodies_3d(self, state):
        """:meth:`bodies` in 3D: (n_bodies, 3) each, ``L`` a vector about the origin:
        ``m x_G x xdot_G + x_G x R sum_M vdot + R J Omega + R sum_M r0 x vdot``."""
        sysm = self.system
        u = sysm.rigid_parts(state.Udot)
        nb = len(sysm.bodies)
        com, vcom, p, L = (np.zeros((nb, 3)) for _ in range(4))
        for i, ((T, Rot), J) in enumerate(zip(self.rows3, self.inertia3)):
            s, R = sysm.vslice(i), state.theta[i]
            w, wd = R @ (T @ state.V[s]), R @ (T @ state.Vdot[s])
            com[i] = state.X[i] + w / self.mass[i]
            vcom[i] = u[i, :3] + wd / self.mass[i]
            p[i] = self.mass[i] * u[i, :3] + wd
            L[i] = np.cross(state.X[i], p[i]) + R @ (J @ u[i, 3:] + Rot @ state.Vdot[s])
        return com, vcom, p, L

    def __call__(self, state):
        """``(p, L)``: (n_bodies, 2) N s and (n_bodies,) kg m^2/s about the origin."""
        _, _, p, L = self.bodies(state)
        return p, L

    def bodies(self, state, sums=None):
        """``(com, vcom, p, L)`` of every body at ``state``, in one pass: (n_bodies, 2) m,
        m/s, N s and (n_bodies,) kg m^2/s. ``com`` and ``vcom`` are those of
        :func:`~skfem_contact.dynamics.system.body_diagnostics` (the field's own centre
        of mass; a body with moving supports is left to it, see :meth:`diagnostics`).
        ``sums``, (2, 3, n_bodies): ``stacked @ V`` and ``stacked @ Vdot`` if known."""
        sysm = self.system
        if sysm.dim == 3:
            return self._bodies_3d(state)
        u = sysm.rigid_parts(state.Udot)
        if sums is None:
            sums = np.concatenate([self.stacked @ state.V, self.stacked @ state.Vdot])
            sums = sums.reshape(2, 3, -1)
        if len(sysm.bodies) <= FEW_BODIES:
            return self._bodies_few(state, sums, u)
        com, vcom, p, L = self.many(state.X[None], state.theta[None], u[None], sums[None])
        return com[0], vcom[0], p[0], L[0]

    def many(self, X, theta, u, sums):
        """:meth:`bodies` of ``n`` states at once, 2D: ``X`` (n, n_bodies, 2) m, ``theta``
        (n, n_bodies) rad, ``u`` (n, n_bodies, 3) their rigid velocities
        (``System.rigid_parts``), ``sums`` (n, 2, 3, n_bodies) (see :meth:`bodies`). Each
        entry is the same operations as one state's (elementwise: the same bits); the
        recorder takes a run's rows so, in one pass at its end."""
        c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
        # sum_M v, then sum_M vdot and sum_M r0 x vdot, turned into the global frame: (n, 2,
        # 2, n_bodies) of x and y per body, each run contiguous (the products' own layout)
        x, y = sums[:, :, 0], sums[:, :, 1]
        turned = np.empty((x.shape[0], 2, 2, x.shape[2]))
        np.subtract(c * x, s * y, out=turned[:, :, 0])
        np.add(s * x, c * y, out=turned[:, :, 1])
        shifts = turned / self.mass
        com = X + shifts[:, 0].swapaxes(1, 2)
        vcom = u[:, :, :2] + shifts[:, 1].swapaxes(1, 2)
        pT = self.mass * u[:, :, :2].swapaxes(1, 2) + turned[:, 1]          # (n, 2, n_bodies)
        p = pT.swapaxes(1, 2)
        L = X[:, :, 0] * pT[:, 1] - X[:, :, 1] * pT[:, 0] + self.polar_array * u[:, :, 2] \
            + sums[:, 1, 2]
        # the r "translation" of a body of revolution is a uniform radial expansion
        axi = self.axisymmetric
        if self._any_axisymmetric:
            com[:, axi, 0] = vcom[:, axi, 0] = p[:, axi, 0] = 0.0
            L[:, axi] = 0.0
        return com, vcom, p, L

    def _bodies_few(self, state, sums, u):
        """:meth:`bodies` in 2D body by body on Python floats: each entry the same IEEE
        operations in the same order as the array expressions (so the same bits), at a
        third of their cost for a few bodies (13 us for two, most of a recorded row)."""
        c, s = np.cos(state.theta).tolist(), np.sin(state.theta).tolist()
        (xv, yv, _), (xd, yd, rd) = sums.tolist()
        X, u = state.X.tolist(), u.tolist()
        out = []            # per body: com x, y, vcom x, y, p x, y, L (one array, four views)
        for i, (m, J) in enumerate(self._mass_polar):
            ci, si, (X0, X1), (u0, u1, u2) = c[i], s[i], X[i], u[i]
            # sum_M v and sum_M vdot turned into the global frame
            tx, ty = ci * xv[i] - si * yv[i], si * xv[i] + ci * yv[i]
            dx, dy = ci * xd[i] - si * yd[i], si * xd[i] + ci * yd[i]
            px, py = m * u0 + dx, m * u1 + dy
            out.append((X0 + tx / m, X1 + ty / m, u0 + dx / m, u1 + dy / m, px, py,
                        X0 * py - X1 * px + J * u2 + rd[i]))
        out = np.array(out)
        com, vcom, p, L = out[:, 0:2], out[:, 2:4], out[:, 4:6], out[:, 6]
        if self._any_axisymmetric:        # see bodies
            axi = self.axisymmetric
            com[axi, 0] = vcom[axi, 0] = p[axi, 0] = 0.0
            L[axi] = 0.0
        return com, vcom, p, L

    def diagnostics(self, state):
        """``(com, vcom, kinetic, strain, p, L)``: :meth:`bodies` and the total kinetic and
        strain energies (J) of all bodies, each a single product over the stacked system."""
        kinetic, strain, kept = self.record(state)
        if "sums" in kept:
            sums = kept["sums"].reshape(2, 3, -1)
            com, vcom, p, L = self.bodies(state, sums)
        else:
            com, vcom, p, L = kept["com"], kept["vcom"], kept["momentum"], kept["angular"]
        return com, vcom, kinetic, strain, p, L

    def record(self, state):
        """``(kinetic, strain, kept)`` for a recorded row: the total kinetic and strain
        energies (J), and ``kept``, either :meth:`bodies` as ``com``, ``vcom``,
        ``momentum``, ``angular``, or (2D without moving supports) what :meth:`many`
        takes of this state to give them at the run's end: ``sums`` (the (2, 3, n_bodies)
        sums of :meth:`bodies`, flat), ``X`` and ``u`` (the rigid velocities), copies."""
        sysm = self.system
        moving = self.moving
        if moving or sysm.dim == 3:
            com, vcom, p, L = self.bodies(state)
            kept = dict(com=com, vcom=vcom, momentum=p, angular=L)
        if moving:          # energies on all DOFs, the prescribed ones included: body by body
            diag = [body_diagnostics(sysm, i, state) for i in range(len(sysm.bodies))]
            for i in moving:
                com[i], vcom[i] = diag[i][0], diag[i][1]
            return sum(d[2] for d in diag), sum(d[3] for d in diag), kept
        Ud, Vd, V = state.Udot, state.Vdot, state.V
        if sysm.dim == 3:
            MVd, KV = sysm.M @ Vd, sysm.K @ V
        else:
            y = matvec(self._fused, np.concatenate([V, Vd]))
            k, n = 6 * len(sysm.bodies), sysm.n_dofs
            kept = dict(sums=y[:k].copy(), X=state.X.copy(), u=sysm.rigid_parts(Ud).copy())
            MVd, KV = y[k:k + n], y[k + n:]
        # vector . vector: ``dot`` is the very function ``@`` reaches (DOUBLE_dot), without
        # matmul's generalised-ufunc set-up (1 us a call)
        kinetic = 0.5 * Vd.dot(MVd) + 0.5 * Ud.dot(sysm.M0 @ Ud)
        return float(kinetic), float(0.5 * V.dot(KV)), kept
