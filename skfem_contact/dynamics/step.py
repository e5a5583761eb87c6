"""One step of the method: predictor, the two complementarity problems, update.

Per step (paper eqs 80-104, restated in ``docs``): with ``D``, ``D_G`` and
``G_0`` linearised at ``t_i``,

    G3    = Q11 P + Q12 S + G3p                    (end gap; G3p: no contact)
    Gdot3 = (2/dt) G3 + C S + r,   r = -(2/dt) G(0) - Gdot(0-)

with the Delassus matrix ``C = D_G M0^{-1} D_G^T + D Mc^{-1} D^T`` and
``-Q11 = dt^2/2 D_G M0^{-1} D_G^T + D M* D^T``, both symmetric PSD. ``P`` (the
W-weighted contact force over the step, N) solves the LCP ``-G3 >= 0`` given
``S``; the impulses ``S`` (N s, at ``tau = 0``) solve the LCP ``Gdot3 >= 0`` on
the closed set ``A = {G3 = 0}``; the closed set is iterated to consistency,
taking it from the solver's answer rather than from a gap tolerance.
"""
from dataclasses import dataclass, field, replace
import math
import numbers
from functools import cached_property

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
try:        # scipy's private kernel module: without it (a scipy that moved it) A @ x is used
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:                                         # pragma: no cover
    _csr_matvec = None

from ..errors import LCPError, NonFiniteStep
from ..lcp import DEFAULT_SOLVER, available_solvers, solve_lcp
from ..lcp.core import make_solution
from ..lcp.split import DEPENDENT, least_norm_split
from ..lcp.friction import solve_friction, warm_start
from .mobility import Mobility
from .system import ConstrainedSolver, RefinedFactor, _cho_solve, speed_bounds, vstack_csr


@dataclass(frozen=True)
class State:
    """The state at ``t_i``: deformations, velocities, poses, external work."""

    t: float
    V: np.ndarray        # deformation, body frames, m
    Vdot: np.ndarray     # deformation velocity, m/s
    Udot: np.ndarray     # rigid velocities (m/s, rad/s)
    X: np.ndarray        # (n_bodies, dim) frame origins (COM), m
    theta: np.ndarray    # (n_bodies,) frame rotations, rad; in 3D (n_bodies, 3, 3) rotation matrices
    work: float = 0.0    # work of the loads, moving obstacles and supports since t = 0, J
    step: int = 0
    scene_key: str = ""  # hash of the scene it was made on (dynamics.initial.scene_key)


@dataclass
class StepReport:
    """What one step did: forces, impulses and the checks on them."""

    P: np.ndarray = field(default_factory=lambda: np.zeros(0))
    S: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact_of_row: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    check: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    lcp_solved: bool = False
    jumped: bool = False
    residual: float = 0.0
    solver: str = ""            # every solver that answered, in order, joined by "+" ("warm+daqp")
    fell_back: bool = False
    iterations: int = 0
    crosscheck: float = 0.0     # the answer used against the reference solver (see _crosscheck)
    crosscheck_backend: float = 0.0   # the backend's own answer against the reference
    closed_set_iterations: int = 0
    jumps_dropped: int = 0
    late_rows: int = 0          # rows left out as far open that the answer made penetrate
    relaxed_lcps: int = 0       # LCPs met only to the accepted overlap (round-off jams), frictional
                                # problems only to their round-off floor
    obstacle_work: float = 0.0  # J, the work moving obstacles did on the bodies this step
    U3: np.ndarray = None       # the step's rigid increments U_G (m, rad)
    speed_scale: float = 0.0    # m/s, the bodies' largest speed bound at t_i (round-off scale)
    Pt: np.ndarray = field(default_factory=lambda: np.zeros(0))   # tangential forces, N
    St: np.ndarray = field(default_factory=lambda: np.zeros(0))   # tangential impulses, N s
    friction_work: float = 0.0  # J, what friction dissipated this step, Pt . slip (>= 0)
    impact_work: float = 0.0    # J, what the normal impulses S removed in the jump (>= 0)
    closing_work: float = 0.0   # J, what the normal force P removed, P . (G3 - G(0)) (< 0 only
                                # where a row starts inside the accepted overlap)
    stick: int = 0              # rows that stuck / slipped this step (frictional rows only)
    slip: int = 0


class Operators:
    """Condensed contact operators for the rows ``(D, D_G)``, reused while they hold.

    ``W = M* D^T`` (a :class:`~skfem_contact.dynamics.mobility.Response`, applied to
    vectors) and ``-Q11`` are built at once from the kept unit-load responses
    (a solve only for a DOF touched for the first time). The jump operators
    ``Y = Mc^{-1} D^T`` and the Delassus matrix ``C`` are built on the first
    impact only; ``Q12`` is applied to vectors, never formed:
    ``Q12 S = -dt A0 S - D (dt M* B Y S)`` with ``B = K* - (2 gamma + 1)/4 K``,
    and ``M* B Y S`` costs no solve (:func:`jump_coefficients`).
    """

    def __init__(self, stepper, D, DG):
        te, sysm = stepper.te, stepper.system
        self.stepper, self.D, self.DG = stepper, D, DG
        self.W = stepper.kmob.apply(D)
        self.M0iDGt = sysm.M0inv @ DG.T
        self.A0 = DG @ self.M0iDGt
        # -Q11 = dt^2/2 D_G M0^{-1} D_G^T + D M* D^T, the force LCP's matrix
        Q = 0.5 * te.dt**2 * self.A0
        Q += self.W.gram()         # the same sum as ``c A0 + gram``, one m x m array fewer
        self.force_matrix = _sym(Q)
        # the size of a round-off change of the rows, for matches()
        self._scale = max(np.abs(D.data).max(initial=0.0), np.abs(DG).max(initial=0.0), 1e-300)
        self._Y = None
        self._jump_block = None
        self._jump = None          # (S, Y S, dt M* B Y S) of the last impulses asked for
        self.points = None         # the rows' check points, if the stepper named them
        # the warm start's state, these rows' own: the force LCP's active set a backend
        # found last, and (its key, the Cholesky factor of -Q11 on it)
        self._last_active = None
        self._warm = None
        self._kept = None          # (key, factor) of the operators these replace, on the same D
        #: Cholesky factorisations of ``-Q11`` on an active set made for warm starts.
        self.warm_factorisations = 0

    def remember_active(self, active, kept=None):
        """Keep ``active``, the force LCP's active set a backend just found on these rows:
        the next step's warm start tries it (:meth:`warm_guess`). ``kept``: ``(key, factor)``
        of operators on the same ``D``, refined rather than factorised again."""
        self._last_active = np.array(active, dtype=bool)
        if kept is not None:
            self._kept = kept

    def warm_guess(self, A=None):
        """``(A, factor)``: the active set ``A`` (by default the remembered one) and the
        Cholesky factor of ``-Q11`` on it, or None (none remembered, an empty one, or a
        block that is not SPD).

        The factor is kept while the active set repeats: in persistent contact
        a step then costs two triangular solves instead of a QP.
        """
        A = self._last_active if A is None else A
        if A is None or not A.any():
            return None
        key = A.tobytes()
        if self._warm is None or self._warm[0] != key:
            F = self.force_matrix if A.all() else self.force_matrix[np.ix_(A, A)]   # read only
            kept = self._kept          # only D_G moved: refine the kept factor (RefinedFactor)
            factor = RefinedFactor(kept[1], F) if kept is not None and kept[0] == key \
                else _cho_factor(F)
            if factor is None:
                return None
            self._warm = (key, factor)
            self.warm_factorisations += not isinstance(factor, RefinedFactor)
        return A, self._warm[1]

    def jump_block(self, rows):
        """``C`` on ``rows``, kept while ``rows`` repeat."""
        last = self._jump_block
        if last is not None and _equal(last[0], rows):
            return last[1]
        sub = self.C if rows.size == self.C.shape[0] else self.C[np.ix_(rows, rows)]
        self._jump_block = (rows.copy(), sub)
        return sub

    def _build_jump(self):
        if self._Y is None:
            self._Y = self.stepper.mmob.apply(self.D)
            self._C = _sym(self.A0 + self._Y.gram())

    @property
    def Y(self):
        """``Mc^{-1} D^T``: the velocity change of unit impulses."""
        self._build_jump()
        return self._Y

    @property
    def C(self):
        """The Delassus matrix ``D_G M0^{-1} D_G^T + D Mc^{-1} D^T``."""
        self._build_jump()
        return self._C

    def jump(self, S):
        """``(Y S, dt M* B Y S)``: the velocity jump of the impulses ``S`` (m/s) and the
        deformation change it causes over the step (m), kept for the last ``S``.

        ``M* B Y S = a Y S + b W S`` (:func:`jump_coefficients`): two combinations of
        kept responses, no solve. The closed-set iteration asks for ``Q12 S`` with the
        ``S`` it ends on; the end state and the velocity jump then reuse it.
        """
        last = self._jump
        if last is not None and _equal(last[0], S):
            return last[1], last[2]
        a, b = self.stepper.jump_factors
        YS = self.Y @ S
        disp = self.stepper.te.dt * (a * YS + b * (self.W @ S))
        self._jump = (S.copy(), YS, disp)
        return YS, disp

    def q12(self, S):
        """``Q12 S``: the end-gap change the impulses ``S`` cause (m).

        ``-dt A0 S - dt W^T B Y S``, and ``W^T = D M*``."""
        return -self.stepper.te.dt * (self.A0 @ S) - self.D @ self.jump(S)[1]

    def jump_displacement(self, S):
        """``dt M* B Y S``: the deformation change of the impulses over the step (m)."""
        return self.jump(S)[1]

    def matches(self, D, DG):
        if D is self.D and DG is self.DG:
            return True
        if D.shape != self.D.shape or DG.shape != self.DG.shape:
            return False
        if not (_equal(D.indptr, self.D.indptr) and _equal(D.indices, self.D.indices)):
            return False
        return (np.abs(D.data - self.D.data).max(initial=0.0) <= 1e-13 * self._scale
                and np.abs(DG - self.DG).max(initial=0.0) <= 1e-13 * self._scale)


def _next_closed_set(now, keep, closed, seen, report):
    """``(closed, keep)`` for the next pass of a closed-set iteration: the rows ``now``
    closed, less those ``keep`` has dropped. A set met before is a cycle: the rows that
    flip between it and ``closed`` lose their impulse (``report.jumps_dropped``), and
    the record of sets starts again. ``seen`` (a set of keys) is updated in place."""
    key = (now & keep).tobytes()
    if key in seen:
        flip = (now & keep) ^ closed
        keep = keep & ~flip
        report.jumps_dropped += int(np.count_nonzero(flip))
        seen.clear()
    seen.add(key)
    return now & keep, keep


@dataclass
class _FrictionMemo:
    """The last answer of the frictional force problem on one set of rows (``key``)."""
    key: bytes
    friction_guess: object = None


class Stepper:
    """Advances a :class:`State` by one step of size ``te.dt``."""

    def __init__(self, system, te, solver=DEFAULT_SOLVER, tol=1e-8, crosscheck=False, jumps=True,
                 solver_options=None):
        self.system, self.te = system, te
        self.solver_options = solver_options
        self.solver, self.tol, self.crosscheck, self.jumps = solver, tol, crosscheck, jumps
        self.Kstar = te.kstar(system.K, system.M)
        effective = self.Kstar if system.C is None else self.Kstar + te.damping_coef * system.C
        self.kss = ConstrainedSolver(effective, system.M1T, system.dim)
        self.kmob = Mobility(self.kss, system.n_dofs)
        # Mc^{-1} of the jumps: absent without jumps (massless contact nodes make M singular)
        self.mss = ConstrainedSolver(system.M, system.M1T, system.dim) if jumps else None
        self.mmob = Mobility(self.mss, system.n_dofs) if jumps else None
        self._ops = None
        self.operator_builds = 0
        self.geometry_resolves = 0    # steps solved again on their end-state rows
        self.geometry_refused = 0     # re-solves refused: they pushed out an overlap not there
        self.behind_rows = 0          # check points behind an open surface, left out (linearize)
        self._fmemo = None            # the frictional warm start (_friction_memo)
        #: Round-off gap, m: 1e-9 of the smallest element (the overlap accepted at t = 0).
        self.penetration_tol = 1e-9 * min(b.h_min for b in system.bodies)
        self.redone_steps = 0         # steps done again with a contact the broad phase skipped
        #: An approach speed, relative to the step's speed scale, below which no impulse
        #: is solved: 1e-10, or 1e-2 of ``tol`` where that is smaller. The LCPs leave
        #: approaches of O(tol) behind; a floor above ``tol`` would treat those
        #: differently from a solver that resolves them, by more than ``tol``.
        self.jump_floor = min(1e-10, 1e-2 * tol)
        #: ``(F_V, F_G)`` of a scene without loads (no gravity either), the same every
        #: step: kept once, read-only, instead of assembled each step (None otherwise)
        self._no_loads = None
        if not system.time_varying and all(F is None for F in system._global_loads):
            self._no_loads = (np.zeros(system.n_dofs), np.zeros(system.n_rigid))
            for F in self._no_loads:
                F.flags.writeable = False
        self._no_loads_V = None if self._no_loads is None else self._no_loads[0]
        #: whether a support moves (its load is added every step); asked once, not per step
        self._moving_supports = any(system.supports_moving)
        n = system.n_dofs
        self._rhs_pair = None if system.C is not None else \
            stacked_blocks([(self.Kstar, 0), (system.K, n)], 2 * n)

    @cached_property
    def open_targets(self):
        """Whether some contact of the scene has an open target surface (a partial
        boundary): only then can a check point be behind one (``simulate._in_front``)."""
        _, first, second = self.system._open_targets
        return bool(first.any() or second.any())

    # -- operators ---------------------------------------------------------
    @cached_property
    def jump_coefficients(self):
        """``(a, b)`` with ``M* B Y S = a Y S + b W S`` (see :func:`jump_coefficients`)."""
        return jump_coefficients(self.system, self.te)

    @cached_property
    def jump_factors(self):
        """:attr:`jump_coefficients`, each a scalar where it is the same on every DOF (one
        body, or bodies alike): the same products, bit for bit, without reading the arrays."""
        return tuple(c[0] if c.size and (c == c[0]).all() else c for c in self.jump_coefficients)

    def operators(self, D, DG, points=None):
        """The :class:`Operators` of the rows ``(D, DG)``, kept while they match.

        ``points`` names the rows' check points (bytes, or a function that gives them,
        called only where new operators are built). A turning body's rows are
        new every step while the same points touch: new operators on the same points
        start from the force LCP's last active set (the warm start checks it, as any
        guess), so that such a step need not set up a QP.
        """
        old = self._ops
        if old is None or not old.matches(D, DG):
            points = points() if callable(points) else points
            self._ops = Operators(self, D, DG)
            self.operator_builds += 1
            if old is not None and points is not None and old.points == points \
                    and old._last_active is not None:
                # the same D (Mobility.apply's response): their factor is a near one
                same_d = old.W is self._ops.W
                self._ops.remember_active(old._last_active, old._warm if same_d else None)
            self._ops.points = points
        return self._ops

    # -- LCPs ----------------------------------------------------------------
    def _lcp(self, M, q, report, solver=None, slack=0.0):
        """Solve one LCP; where no solver can, solve it again with every row relaxed by
        ``slack``, the round-off the row accepts (a gap of ``penetration_tol``, or a
        speed of ``jump_floor`` of the speed scale).

        A rigid body that fits its gap between two walls to 1e-17 m is jammed: the
        rows' round-off makes the LCP infeasible, or solvable only to a residual
        judged on a 1e-16 m scale (property suite). Relaxed by what the step accepts
        anyway, such a problem is well posed, and its answer violates no row by more
        than ``slack`` (``report.relaxed_lcps`` counts these). Real infeasibility,
        beyond the round-off, still raises.
        """
        # the user's options are the backend's: a reference solver of a cross-check gets none
        options = self.solver_options if solver in (None, self.solver) else None
        try:
            sol = solve_lcp(M, q, solver=solver or self.solver, tol=self.tol, options=options)
        except LCPError:
            if not slack > 0.0:
                raise
            q = q + slack
            sol = solve_lcp(M, q, solver=solver or self.solver, tol=self.tol, options=options)
            report.relaxed_lcps += 1
        # redundant rows: one answer whatever the solver or the open rows (lcp/split.py)
        sol = least_norm_split(M, q, sol, self.tol)
        if solver is None:
            _answered(report, sol.solver)
            report.fell_back |= sol.fell_back
            report.iterations += max(sol.iterations, 0)
            report.residual = max(report.residual, sol.residual)
        return sol

    @cached_property
    def crosscheck_reference(self):
        """The solver a cross-check compares with: Lemke, or for a Lemke run a QP backend
        (the default one if installed); None if there is no other solver."""
        if self.solver != "lemke":
            return "lemke"
        backends = [s for s in available_solvers() if s != "lemke"]
        return DEFAULT_SOLVER if DEFAULT_SOLVER in backends else (backends[0] if backends else None)

    def _crosscheck(self, ops, G3p, r, P, S, report):
        """Solve the same step with the reference solver; record two relative differences.

        ``report.crosscheck`` compares the answer used (which may be the warm start's)
        with the reference, ``report.crosscheck_backend`` the backend's own answer: the
        step is solved again with ``self.solver`` and no warm start when "warm" answered
        any of its problems (otherwise the answer used is the backend's). The reference
        is Lemke, or a QP backend for a Lemke run (:attr:`crosscheck_reference`).

        The outcome compared is what the multipliers do to the motion, ``W P + dt M* B Y S``
        and the rigid and velocity-jump terms: unique for these PSD LCPs even
        where redundant constraints make ``P`` itself non-unique.
        """
        ref_solver = self.crosscheck_reference
        if ref_solver is None:
            report.crosscheck = report.crosscheck_backend = float("nan")
            return
        ref = self._closed_set(ops, G3p, r, StepReport(speed_scale=report.speed_scale), solver=ref_solver)
        own = (P, S)
        if "warm" in report.solver.split("+"):
            own = self._closed_set(ops, G3p, r, StepReport(speed_scale=report.speed_scale),
                                   solver=self.solver)
        report.crosscheck = max(report.crosscheck, self._difference(ops, (P, S), ref))
        report.crosscheck_backend = max(report.crosscheck_backend, self._difference(ops, own, ref))

    def _difference(self, ops, first, second):
        """Largest difference of two answers' outcomes, relative to the larger outcome."""
        a, b = self._outcome(ops, *first), self._outcome(ops, *second)
        scale = max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0), 1e-300)
        return float(np.abs(a - b).max(initial=0.0) / scale)

    def _outcome(self, ops, P, S):
        dt = self.te.dt
        motion = ops.W @ P + (ops.jump_displacement(S) if S.any() else 0.0)
        return np.concatenate([motion, ops.M0iDGt @ (dt * S + 0.5 * dt**2 * P),
                               dt * (ops.Y @ S) if S.any() else np.zeros(ops.W.shape[0])])

    def _closed_set(self, ops, G3p, r, report, solver=None):
        """``(P, S)`` on the rows of ``ops``, with a consistent closed set.

        The closed set ``A = {G3 = 0}`` is iterated: P given S, then S on A.
        A point that closes late in the step can make this cycle: its impulse,
        applied at ``tau = 0``, reopens the gap it was computed for, and no
        ``(P, S)`` satisfies both conditions. Then such points lose their
        impulse (``report.jumps_dropped``) and the force ``P`` closes them.
        """
        m = G3p.size
        closed, seen = np.zeros(m, dtype=bool), set()
        keep = np.ones(m, dtype=bool)          # points still allowed an impulse
        S = np.zeros(m)
        for it in range(4 * m + 4):
            P, w, q, active = self._solve_P(ops, G3p, S, report, solver)
            # a point is closed where P is basic (not round-off above zero, as some
            # backends return) or where G3 = 0 to round-off with P = 0. Round-off is
            # the row's own, the overlap accepted at t = 0: a scale taken over the
            # rows (max |q|) made the answer depend on which far-open rows were in the
            # LCP (a touching rigid pair bounced instead of stopping; property suite)
            now = active | (np.abs(w) <= self.penetration_tol)
            if not self.jumps or _equal(now & keep, closed):
                report.closed_set_iterations += it + 1
                return P, S
            closed, keep = _next_closed_set(now, keep, closed, seen, report)
            S_before, S = S, self._solve_S(ops, r, closed, P, report, solver)
            if not S.any() and not S_before.any():
                # no impulse before or now: the P problem would repeat itself exactly
                report.closed_set_iterations += it + 1
                return P, S
        raise LCPError(f"the closed set did not settle after {4 * m + 4} iterations")

    def _solve_P(self, ops, G3p, S, report, solver):
        q = -(G3p + ops.q12(S)) if S.any() else -G3p
        sol = self._warm_start(ops, q, report) if solver is None else None
        if sol is None:
            sol = self._lcp(ops.force_matrix, q, report, solver, slack=self.penetration_tol)
            if solver is None:
                ops.remember_active(sol.active)
        return sol.z, sol.w, q, sol.active

    _warm_tries = 3

    @property
    def warm_tries(self):
        """Active sets a warm start tries before the backend runs (:meth:`_warm_start`,
        :meth:`_approaching_impulses`); 3 by default, 0 gives the backend every problem."""
        return self._warm_tries

    @warm_tries.setter
    def warm_tries(self, value):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
            raise ValueError(f"warm_tries must be a whole number >= 0, got {value!r}")
        self._warm_tries = int(value)

    def _warm_start(self, ops, q, report):
        """Try active sets with an exact solve on each before the backend runs.

        The first guess is last step's active set (persistent contact), or, on rows
        without one, the rows the step would make penetrate (``q < 0``). Each answer
        is accepted only if it passes the check every backend's answer passes
        (:func:`~skfem_contact.lcp.core.make_solution`: the residual relative to the
        step's force scale, not to far-open gaps, at most ``tol``) and keeps its
        active set; "warm" then joins the step's ``solver``. Otherwise the next
        guess is the set that check found active (rows pulled, ``z < 0``, leave;
        rows left penetrating join: one step of a primal-dual active-set method),
        up to :attr:`warm_tries` guesses, and then the backend runs. A rolling body's
        active set gains or loses a row every few steps: one more guess then
        costs a 5 x 5 factorisation where the backend's QP cost 0.2 ms. While
        ``-Q11`` and the active set hold, no QP is set up at all.
        """
        if not self.warm_tries:
            return None
        guess, fresh = ops.warm_guess(), False
        if guess is None and ops._last_active is None:
            guess, fresh = ops.warm_guess(q < 0.0), True
        for k in range(self.warm_tries):
            if guess is None:
                return None
            A, factor = guess
            if fresh and not _independent(factor, ops.force_matrix, A):
                return None           # twin rows: their split is the backend's and the split's
            sol = _solved_on(ops.force_matrix, q, A, factor, self.tol)
            if sol is None:
                return None
            if sol.found and _equal(sol.active, A):
                if fresh:
                    ops.remember_active(A)
                return _accepted(report, sol)
            if k + 1 < self.warm_tries:
                guess, fresh = ops.warm_guess(sol.active), True
        return None

    def _solve_S(self, ops, r, closed, P, report, solver):
        """Impulses on the closed rows; round-off impulses are zero.

        In resting contact the approach speeds ``-r`` are round-off (1e-22 N s
        impulses were seen), yet each nonzero impulse costs a solve: an impulse
        counts only if it changes an approach speed by more than ``jump_floor``
        (1e-10, or ``tol / 100`` where smaller) of the step's speed scale, the
        larger of the bodies' speed bound (``report.speed_scale``) and ``dt C P``. The scale is the scene's, never the
        rows': taken as ``max |r|`` over the LCP's rows, it made a 1e-7 approach
        count or not depending on which far-open rows were in the LCP.
        """
        S = np.zeros(r.size)
        if not closed.any():
            return S
        idx = np.flatnonzero(closed)
        r_max = report.speed_scale
        if -r[idx].min() <= self.jump_floor * r_max:     # resting: no jump operators needed
            return S
        C = ops.jump_block(idx)
        scale = max(r_max, self.te.dt * np.abs(C @ P[closed]).max(initial=0.0))
        if -r[idx].min() <= self.jump_floor * scale:      # nothing approaches: S = 0 solves the LCP
            return S
        sol = self._approaching_impulses(C, r[idx], report) if solver is None else None
        if sol is None:
            sol = self._lcp(C, r[idx], report, solver, slack=self.jump_floor * scale)
        S[closed] = sol.z
        if np.abs(C @ S[closed]).max() <= self.jump_floor * scale:
            S[:] = 0.0
        return S

    def _approaching_impulses(self, C, r, report):
        """The impulse LCP's answer from guessed active sets, else None.

        An impact is mostly that: the rows that approach (``r < 0``) are stopped, the
        others left alone. One Cholesky solve on them, accepted only if it passes the
        check every backend's answer passes (:func:`~skfem_contact.lcp.core.make_solution`)
        with that active set; "warm" then joins the step's ``solver``. Where a row's
        impulse comes out pulling (a neighbour's impulse stopped it), the set the check
        found active is tried next, up to :attr:`warm_tries` sets in all. A backend's
        QP cost 0.2 ms on every impulse step of a turning disk.
        """
        A = r < 0.0
        for k in range(self.warm_tries):
            if not A.any():
                return None
            factor = _cho_factor(C if A.all() else C[np.ix_(A, A)])      # read only
            if factor is None:            # dependent rows: the backend and the split decide
                return None
            sol = _solved_on(C, r, A, factor, self.tol)
            if sol.found and _equal(sol.active, A):
                break
            A = sol.active
        else:
            return None
        _accepted(report, sol)
        # a row left at zero may still be a closed twin of one in A: its split is the split's
        # (one row has no twin: the split returns it as it is)
        return least_norm_split(C, r, sol, self.tol) if r.size > 1 else sol

    def _contact(self, geom, V3, U3, G3p, r, G_start, report, slip=None):
        """Solve on the rows that can touch; add any that the answer makes penetrate.

        Far-open rows only dilute the LCP (their large gaps set the residual's
        scale) and would each cost a solve per DOF they touch, so the operators
        are built on the candidate rows alone. The end state is then checked on
        every row (a sparse product), and a row it would make penetrate joins.
        ``slip``, ``(s3p, r_t)`` where the scene has friction: the rows' slips at
        the step's end without contact and their tangential approach speeds; the
        operators are then built on the rows and their slip rows, stacked.
        Returns the rows, their operators, ``P``, ``S`` and the end ``V3``, ``U3``.
        """
        dt = self.te.dt
        cand = (G3p > 0.0) | (G_start >= 0.0)
        T = geom.tangent
        while True:
            rows = np.flatnonzero(cand)
            every = rows.size == cand.size      # the same objects: the operators are found at once
            sub = slice(None) if every else rows
            D, DG = (geom.D, geom.DG) if every else (take_rows(geom.D, rows), geom.DG[rows])
            if slip is None:
                ops = self.operators(D, DG, lambda: np.concatenate([geom.contact_of_row[rows],
                                                                    geom.check[rows]]).tobytes())
                P, S = self._closed_set(ops, G3p[sub], r[sub], report)
            else:
                Dt, DGt = (T.D, T.DG) if every else (take_rows(T.D, rows), T.DG[rows])
                ops = self.operators(vstack_csr([D, Dt]), np.vstack([DG, DGt]))
                P, S = self._closed_set_friction(ops, G3p[sub], slip[0][sub], r[sub],
                                                 slip[1][sub], T.mu[sub], report,
                                                 memo=self._friction_memo(geom, rows))
            V3c = V3 - ops.W @ P
            if S.any():
                V3c -= ops.jump_displacement(S)
            U3c = U3 - ops.M0iDGt.dot(dt * S + 0.5 * dt**2 * P)
            late = None
            if not every:                        # rows left out: do they stay open?
                G3 = geom.DG @ U3c + matvec(geom.D, V3c) + geom.G0 + geom.rate * dt
                late = ~cand & (G3 > 0.0)
                report.late_rows += int(np.count_nonzero(late))
            if late is None or not late.any():
                if self.crosscheck:
                    if slip is None:
                        self._crosscheck(ops, G3p[sub], r[sub], P, S, report)
                    else:
                        self._crosscheck_friction(ops, (G3p[sub], slip[0][sub], r[sub],
                                                        slip[1][sub], T.mu[sub]), P, S, report)
                return rows, ops, P, S, V3c, U3c
            cand |= late

    # -- friction ----------------------------------------------------------------
    #: The frictional methods: the step's, and the cross-check's reference.
    friction_solver, friction_reference = "lemke", "nsgs"

    def _friction_memo(self, geom, rows):
        """The frictional warm start's state for these rows (a check point's row keeps
        its place while the same points touch), new when the rows change. It is kept
        by the stepper, not by the operators: a turning body's operators are built
        again every step, while its contact states repeat."""
        key = np.concatenate([geom.contact_of_row[rows], geom.check[rows]]).tobytes()
        if self._fmemo is None or self._fmemo.key != key:
            self._fmemo = _FrictionMemo(key)
        return self._fmemo

    def _friction(self, W, q, mu, report, solver=None, memo=None):
        """Solve the frictional problem on stacked rows ``[normal; slip]`` (``W``, ``q``
        in that order); return the multipliers stacked the same way.

        ``memo``, the :class:`_FrictionMemo` of the step's force problem: its last answer's
        contact states are tried first (:func:`~skfem_contact.lcp.friction.warm_start`,
        checked as every answer is), and the answer found is kept for the next step.
        """
        m = mu.size
        order = np.column_stack([np.arange(m), m + np.arange(m)]).ravel()
        Wc, qc = W[np.ix_(order, order)], q[order]
        sol = warm_start(Wc, qc, mu, memo.friction_guess, dim=2, tol=self.tol) \
            if memo is not None else None
        if sol is None:
            sol = solve_friction(Wc, qc, mu, dim=2, solver=solver or self.friction_solver,
                                 tol=self.tol)
        if memo is not None:
            memo.friction_guess = sol
        if solver is None:
            _answered(report, sol.solver)
            report.residual = max(report.residual, sol.residual)
            report.iterations += max(sol.iterations, 0)
            report.relaxed_lcps += int(sol.relaxed)
            # another method than the one asked for answered (as the frictionless dispatch
            # counts it): Result.stats["fallbacks"] counts frictional steps too
            report.fell_back |= sol.solver not in ("warm", self.friction_solver)
        out = np.empty(2 * m)
        out[:m], out[m:] = sol.r[:, 0], sol.r[:, 1]
        return out, sol

    def _closed_set_friction(self, ops, G3p, s3p, r, rt, mu, report, solver=None, memo=None):
        """:meth:`_closed_set` with Coulomb friction: ``(P, S)`` stacked ``[normal; slip]``.

        The force problem is Signorini's on the end gaps ``G3`` and Coulomb's on the
        slips over the step ``s3``, or on the end slip velocity where that would
        reverse a slip (:meth:`_force_friction`); the impulses ``S`` on the closed
        rows obey Coulomb's law on the velocities after the jump. The closed set is
        iterated as without friction, and impulses that make it cycle are dropped
        the same way.
        """
        m = G3p.size
        closed, seen = np.zeros(m, dtype=bool), set()
        keep = np.ones(m, dtype=bool)
        S = np.zeros(2 * m)
        g3p = np.concatenate([G3p, s3p])
        rigid = np.diff(ops.D.indptr)[:m] == 0          # rows that move no deformation DOF
        for it in range(4 * m + 4):
            q = -(g3p + ops.q12(S)) if S.any() else -g3p
            # the slip speeds at tau = 0+, after the jump (rt = -ds(0-))
            speed = -rt - (ops.C @ S)[m:] if S.any() else -rt
            # a round-off speed (resting contact) is no slip to reverse: no second solve
            speed[np.abs(speed) <= self.jump_floor * report.speed_scale] = 0.0
            P, sol = self._force_friction(ops.force_matrix, q, speed, rigid, mu, report, solver,
                                          memo=memo if it == 0 else None)
            now = (sol.status != "open") | (np.abs(sol.u[:, 0]) <= self.penetration_tol)
            if not self.jumps or _equal(now & keep, closed):
                break
            closed, keep = _next_closed_set(now, keep, closed, seen, report)
            S_before, S = S, self._solve_S_friction(ops, r, rt, closed, P, mu, report, solver)
            if not S.any() and not S_before.any():
                break
        else:
            raise LCPError(f"the closed set did not settle after {4 * m + 4} iterations")
        report.closed_set_iterations += it + 1
        if solver is None:
            report.stick += int(np.count_nonzero(sol.status == "stick"))
            report.slip += int(np.count_nonzero(sol.status == "slip"))
        return P, S

    def _force_friction(self, W, q, speed, rigid, mu, report, solver, memo=None):
        """The force problem, on the slips over the step or, on rows where that reverses
        the slip, on the slip velocities at the step's end.

        A row's slip over the step is ``s3``, its slip velocity at the end the
        quadratic's slope ``(2/dt) s3 - ds(0+)``. Coulomb's law on ``s3``
        (``u_t = -s3``) reverses a slip that stops within the step: ``s3 = 0``
        ends at ``-ds(0+)``, and a block that stopped within a step slid back and
        forth at that speed for ever; a disk that hit a floor between two steps
        left with its contact point sliding backwards. Closed rows whose slip it
        reverses take Coulomb's law at the end velocity instead, ``u_t = -(s3 -
        dt/2 ds(0+))`` (Moreau-Jean's law). Only those: the end velocity of an
        elastic node carries the trapezoidal rule's undamped vibrations, which
        ``s3`` averages out (an elastic block sliding to rest stopped 2 % late
        with the end velocity on every row). They are chosen on the motion
        (closed, reversed), which is unique, not on the forces, which are not on
        redundant rows (Lemke and NSGS split a rigid face's load differently).
        A row sticking at the end still slips ``dt/2 ds(0+)``: where its force
        would then gain energy (an elastic body's coupling), it goes back to
        ``s3`` for the step; ``rigid`` rows (no deformation DOF) are judged
        together, as the split of a rigid body's load over its points is not
        unique (and Lemke and NSGS split it differently). Rows only change one
        way: at most ``2 m`` solves.
        """
        m = mu.size
        half_dt = 0.5 * self.te.dt
        P, sol = self._friction(W, q, mu, report, solver, memo)
        at_end, banned = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
        while True:
            s3 = -sol.u[:, 1] + np.where(at_end, half_dt * speed, 0.0)
            # friction dissipates Pt . s3 (Pt has the sign of s3 where it slips): judged
            # per row on elastic rows, on the rigid rows together (their split is not unique)
            work = P[m:] * s3
            gains = at_end & ~rigid & (work < 0.0)
            if work[at_end & rigid].sum() < 0.0:
                gains |= at_end & rigid
            end = s3 / half_dt - speed
            grow = (sol.u[:, 0] <= self.penetration_tol) & (end * speed < 0.0) & ~at_end & ~banned
            if not (grow.any() or gains.any()):
                return P, sol
            banned |= gains
            at_end = (at_end | grow) & ~banned
            qk = q.copy()
            qk[m:][at_end] += half_dt * speed[at_end]
            P, sol = self._friction(W, qk, mu, report, solver)

    def _solve_S_friction(self, ops, r, rt, closed, P, mu, report, solver):
        """Impulses on the closed rows, with Coulomb's law on the jump (no impulse where
        nothing approaches: a point that only slides keeps its tangential speed)."""
        m = r.size
        S = np.zeros(2 * m)
        idx = np.flatnonzero(closed)
        if idx.size == 0 or -r[idx].min() <= self.jump_floor * report.speed_scale:
            return S
        both = np.concatenate([idx, m + idx])
        C = ops.jump_block(both)
        scale = max(report.speed_scale, self.te.dt * np.abs(C @ P[both]).max(initial=0.0))
        if -r[idx].min() <= self.jump_floor * scale:
            return S
        z, _ = self._friction(C, np.concatenate([r[idx], rt[idx]]), mu[idx], report, solver)
        S[both] = z
        if np.abs(C @ z).max() <= self.jump_floor * scale:
            S[:] = 0.0
        return S

    def _crosscheck_friction(self, ops, problem, P, S, report):
        """:meth:`_crosscheck` for a frictional step: the reference method on the same rows.

        Where the warm start answered, the step's own method is run too, so that
        ``crosscheck_backend`` compares the method with the reference, and
        ``crosscheck`` the answer used."""
        ref = self._closed_set_friction(ops, *problem, StepReport(speed_scale=report.speed_scale),
                                        solver=self.friction_reference)
        d = self._difference(ops, (P, S), ref)
        report.crosscheck = max(report.crosscheck, d)
        if "warm" in report.solver.split("+"):
            own = self._closed_set_friction(ops, *problem, StepReport(speed_scale=report.speed_scale),
                                            solver=self.friction_solver)
            d = self._difference(ops, own, ref)
        report.crosscheck_backend = max(report.crosscheck_backend, d)

    # -- the step --------------------------------------------------------------
    def predictor(self, state, FV, FG):
        te, sysm = self.te, self.system
        return self.kss.solve(self._rhs(state, FV)), sysm.rigid_predictor(state, FG, te.dt)

    def _rhs(self, state, FV):
        """``te.rhs`` (eq. 102) with its two sparse products in one, ``[K* 0; 0 K]`` on the
        two vectors stacked: each row's sum is its own product's, bit for bit."""
        te, sysm = self.te, self.system
        if self._rhs_pair is None:          # damped: te.rhs with its C term
            return te.rhs(sysm.K, lambda x: self.Kstar @ x, state.V, state.Vdot, FV, sysm.C)
        dt, V1, Vd1, n = te.dt, state.V, state.Vdot, state.V.size
        # [V1 + dt Vd1, V1 + dt c_v Vd1] formed in place (each sum commutes exactly)
        x = np.empty(2 * n)
        for part, coef in ((x[:n], dt), (x[n:], dt * te.velocity_coef)):
            np.multiply(Vd1, coef, out=part)
            part += V1
        y = matvec(self._rhs_pair, x)
        out = FV + y[:n]
        out -= y[n:]
        return out

    #: How often a step may be solved again on rows rebuilt at its end state (see
    #: :func:`skfem_contact.dynamics.simulate.evolve`).
    geometry_iterations = 3

    def shifted(self, end, report):
        """The rows ``end`` of the step's end state, moved back to its start ``t_i``.

        ``G0 - D_G U_G - rate dt``: the same linear gap, so that the step solved
        again on them closes the gaps the end state measures (which segment or
        vertex is closest, and its normal, as the step itself changed them).
        """
        return replace(end, G0=self._shifted_G0(end, report))

    def shifted_gap(self, end, report, V, start=None):
        """``shifted(end, report).gap(V)``, m, without building the moved rows (the same
        sum, bit for bit: ``D V`` plus the moved ``G0``). ``start``, the rows the step was
        solved on: where ``end`` has the same ``D`` (rows that held: the same object) and
        ``start`` was built at this ``V`` (linearize keeps its ``D V``), that product is read."""
        known = None if start is None or start.D is not end.D else start.__dict__.get("_DV_at")
        DV = known[1] if known is not None and known[0] is V else matvec(end.D, V)
        return DV + self._shifted_G0(end, report)

    def _shifted_G0(self, end, report):
        return end.G0 - end.DG @ report.U3 - end.rate * self.te.dt

    def step(self, state, geom):
        """Return ``(new_state, report)`` for the step from ``state`` with rows ``geom``."""
        te, sysm = self.te, self.system
        dt = te.dt
        FV, FG = self.step_loads(state)
        moving = None
        if self._moving_supports:            # prescribed support motion: a known load on V
            moving = sysm.support_samples(state.t, dt)
            FV_support = sysm.support_loads(moving, te)
            FV = FV + FV_support
        V3, U3 = self.predictor(state, FV, FG)
        G0, D, DG = geom.G0, geom.D, geom.DG
        report = StepReport(P=np.zeros(G0.size), S=np.zeros(G0.size),
                            contact_of_row=geom.contact_of_row, check=geom.check)
        Vdot_p, Udot_p = state.Vdot, state.Udot
        if G0.size:
            # dense small products by dot: the same BLAS call as @, without matmul's set-up
            G3p = DG.dot(U3) + matvec(D, V3) + G0 + geom.rate * dt
            # NaN > 0 is False: one NaN row would switch the whole step's contact off
            if not math.isfinite(G3p.sum()):
                raise NonFiniteStep(_non_finite(sysm, geom, G3p, "the gap without contact "
                                                "at the end of the step"))
            if G3p.max() > 0.0:
                Gdot_minus = DG.dot(state.Udot) + matvec(D, state.Vdot) + geom.rate
                G_start = geom.gap(state.V)
                # An overlap within round-off (the one accepted at t = 0) on a row that
                # nothing can move (a clamped face on a plane) is touching: the force
                # LCP was infeasible. Rows that can move have it removed by P.
                # (an overlap is rare: one reduction asks, where the clip cost three calls)
                if G_start.max() > 0.0:
                    touching = np.minimum(np.maximum(G_start, 0.0), self.penetration_tol)  # np.clip's
                    touching[(np.diff(D.indptr) > 0) | DG.any(axis=1)] = 0.0
                    G3p, G_start = G3p - touching, G_start - touching
                # A round-off penetration at the start is P's to remove: letting the
                # impulse remove it too over-corrects and the closed set never settles.
                r = -(2.0 / dt) * np.minimum(G_start, 0.0) - Gdot_minus
                report.speed_scale = float(speed_bounds(sysm, state).max(initial=0.0))
                T, slip = geom.tangent, None
                if T is not None:            # slips over the step without contact; slip speeds
                    slip = (T.DG @ U3 + T.D @ (V3 - state.V) + T.rate * dt,
                            -(T.DG @ state.Udot + T.D @ state.Vdot + T.rate))
                rows, ops, P, S, V3, U3 = self._contact(geom, V3, U3, G3p, r, G_start, report, slip)
                if T is not None:
                    k = rows.size
                    report.Pt, report.St = np.zeros(G0.size), np.zeros(G0.size)
                    report.Pt[rows], report.St[rows] = P[k:], S[k:]
                    s3 = T.DG[rows] @ U3 + T.D[rows] @ (V3 - state.V) + T.rate[rows] * dt
                    report.friction_work = float(P[k:] @ s3)
                    if T.rate.any():
                        report.obstacle_work += float((dt * P[k:] + S[k:]) @ T.rate[rows])
                    P, S = P[:k], S[:k]
                report.P[rows], report.S[rows], report.lcp_solved = P, S, True
                if not math.isfinite(P.sum() + S.sum()):
                    raise NonFiniteStep(_non_finite(sysm, geom, report.P + report.S,
                                                    "the contact force or impulse"))
                # a moving obstacle's work on the bodies: its force's, P dt . rate (exact where
                # the gap stays closed: the point then moves with the obstacle), and an
                # impulse's S . rate (the rest of its energy change is lost in the obstacle's frame)
                if geom.rate.any():
                    report.obstacle_work += float((dt * report.P + report.S) @ geom.rate)
                Sall = S if T is None else np.concatenate([S, report.St[rows]])
                jumped = bool(Sall.any())
                if jumped:
                    report.jumped = True
                    Vdot_p = state.Vdot - ops.jump(Sall)[0]
                    Udot_p = state.Udot - ops.M0iDGt @ Sall
                    if T is not None:
                        report.friction_work += _impulse_friction_work(
                            T, rows, report.St[rows], state, Vdot_p, Udot_p)
                normal = _normal_rows(ops, geom, rows)
                if (jumped if T is None else S.any()):        # Sall is S without friction
                    report.impact_work = _jump_work(normal, S, Gdot_minus[rows], Vdot_p, Udot_p)
                report.closing_work = _closing_work(normal, P, state, V3, U3, dt)
        # one sum per vector: NaN and inf survive it, and it costs a pass, not a check per entry
        if not math.isfinite(V3.sum() + U3.sum() + Vdot_p.sum() + Udot_p.sum()):
            raise NonFiniteStep("the step produced NaN or inf in the deformation or the rigid "
                                "motion; check the loads and the obstacles' g and grad")
        report.U3 = U3
        new = self._advance(state, V3, U3, Vdot_p, Udot_p, FV, FG)
        if report.obstacle_work:
            new = replace(new, work=new.work + report.obstacle_work)
        if moving is not None:
            new = replace(new, work=new.work + sysm.support_work(moving, te, state.V, Vdot_p, V3,
                                                                 FV_support))
        return new, report

    def step_loads(self, state):
        """``(F_V, F_G)``, the loads of the step from ``state``: the W-weighted mean over it.

        Constant loads are themselves; loads in time enter through the time
        element's quadrature (:attr:`TimeElement.load_weights`), whose work
        ``F* . (V3 - V1)`` over the step is the trapezoidal rule's exact
        energy balance for ``beta = gamma = 1/2``. A load fixed in space is turned into
        a turning body's frame at mid-step (:meth:`_load_rotation`).
        """
        sysm, te = self.system, self.te
        if self._no_loads is not None:
            return self._no_loads
        theta = self._load_rotation(state)
        if not sysm.time_varying:
            return sysm.loads(theta)
        return sysm.loads(theta, [(w, state.t + c * te.dt) for w, c in te.load_weights])

    @cached_property
    def _load_time(self):
        """The weights' centroid ``sum w c / sum w`` of :attr:`TimeElement.load_weights`
        (1/2 for the trapezoidal pair and the paper's element)."""
        w = self.te.load_weights
        return sum(wk * c for wk, c in w) / sum(wk for wk, _ in w)

    def _load_rotation(self, state):
        """The frames' rotations at which a step's loads are turned into the body frames:
        turned on from ``t_i`` by the spin over the load weights' centroid, ``c dt Udot``.

        A load fixed in space on a turning body is ``R(t)^T F`` in its frame; turned at
        the rotation of ``t_i``, its torque lagged by half a step, and an off-centre
        traction spun a block to first order (errors 4.0e-4, 2.0e-4, 1.0e-4 rad at dt =
        4, 2, 1 ms; a new user's trial). Where no frame spins this is ``state.theta``
        itself, the same array, so that a body that does not turn keeps its loads."""
        spin = self._spin_dofs
        if not spin.size or not state.Udot[spin].any():     # no frame spins: none turns
            return state.theta
        return self.system.advance_poses(state, (self._load_time * self.te.dt) * state.Udot)[1]

    @cached_property
    def _spin_dofs(self):
        """The entries of ``Udot`` that are frame rotations (none: no frame turns)."""
        sysm = self.system
        return np.array([sysm.uslice(i).start + j for i, (b, lab) in
                         enumerate(zip(sysm.bodies, sysm.labels)) for j, k in enumerate(lab)
                         if k in b.kinematics.rotations], dtype=np.int64)

    def _advance(self, state, V3, U3, Vdot_p, Udot_p, FV, FG):
        te, sysm = self.te, self.system
        X, theta = sysm.advance_poses(state, U3)
        # the loads' work; none without loads (their zero products would add only zeros)
        work = state.work if FV is self._no_loads_V else state.work + FG @ U3 + FV @ (V3 - state.V)
        # State(...) rather than replace(): the same fields, without replace's introspection
        return State(t=state.t + te.dt, V=V3, Vdot=te.end_velocity(V3, state.V, Vdot_p),
                     Udot=2.0 * U3 / te.dt - Udot_p, X=X, theta=theta, work=work,
                     step=state.step + 1, scene_key=state.scene_key)


def stacked_blocks(blocks, n_cols):
    """The sparse blocks ``[(A, column offset)]`` stacked, each shifted right by its offset,
    as one CSR matrix whose every row holds its block row's entries in their order: a row's
    product sums what its own block's does, in the same order, bit for bit (a CSR block's
    own order; a CSC block's product adds by ascending column, the order of its CSR), and
    several products cost one call."""
    mats = [sp.csr_matrix(A.tocsr()) for A, _ in blocks]
    starts = np.cumsum([0] + [A.indptr[-1] for A in mats[:-1]])
    indptr = np.concatenate([[0]] + [A.indptr[1:] + s for A, s in zip(mats, starts)])
    indices = np.concatenate([A.indices[:A.indptr[-1]] + off for A, (_, off) in zip(mats, blocks)])
    data = np.concatenate([A.data[:A.indptr[-1]] for A in mats])
    return sp.csr_matrix((data, indices, indptr), shape=(int(sum(A.shape[0] for A in mats)), n_cols))


def matvec(A, x):
    """``A @ x`` for a sparse ``A`` and a vector ``x``: for a CSR matrix of doubles, scipy's
    own kernel (``csr_matvec``, the one ``A @ x`` calls: the same sum, bit for bit) without
    its dispatch, 3-4 us of each of the ~10 small products a contact step makes; any
    other operand takes ``A @ x``."""
    if type(A) is sp.csr_matrix and type(x) is np.ndarray and x.dtype == np.float64 \
            and _csr_matvec is not None:
        m, n = A.shape                  # a property: read once
        if x.shape == (n,) and A.data.dtype == np.float64 and A.indptr.dtype == A.indices.dtype:
            out = np.zeros(m)
            _csr_matvec(m, n, A.indptr, A.indices, A.data, x, out)
            return out
    return A @ x


def take_rows(A, rows):
    """``A[rows]`` for a CSR matrix ``A`` and an index array ``rows``: the same matrix as
    scipy's, gathered from its arrays (scipy's row indexing took 36 us, every step of a
    turning body, whose candidate rows are new each step)."""
    starts, counts = A.indptr[rows], np.diff(A.indptr)[rows]
    indptr = np.zeros(rows.size + 1, dtype=A.indptr.dtype)
    np.cumsum(counts, out=indptr[1:])
    take = np.repeat(starts - indptr[:-1], counts) + np.arange(indptr[-1])
    return sp.csr_matrix((A.data[take], A.indices[take], indptr), shape=(rows.size, A.shape[1]))


def jump_coefficients(system, te):
    """``(a, b)``, per deformation DOF (1/s^2 for ``b``): ``M* B y = a y + b M* M y``
    for every ``y`` that meets the mean-axis rows (``M1^T y = 0``), such as a velocity
    jump ``y = Y S``; so the jump's deformation change is ``dt (a Y S + b W S)``.

    Per body the effective matrix ``A = K* + d C`` and ``B = K* - c_v K - e C``
    (``d = 2 theta1 / dt``, ``e = (1 - 2 theta1) / dt``) are both combinations of
    the body's ``M`` and ``K``, the Rayleigh damping ``C = alpha M + beta K``
    included: ``A = alpha_A M + beta_A K``, ``B = p M + q K``. Hence ``B = (q /
    beta_A) A + (p - q alpha_A / beta_A) M``, and ``M*``, the constrained inverse of
    ``A``, gives ``M* A y = y`` (``M1^T y = 0``) and ``M* M Y S = M* D^T S = W S``
    (``M Mc^{-1} x`` differs from ``x`` only along ``M1``, which ``M*`` maps to
    zero). The jump then costs no solve with ``K*``, where ``M* (B Y S)`` took one
    per impulse step. ``M*`` and ``Mc^{-1}`` are block-diagonal by body, so the
    coefficients are per body (a damped body's differ).
    """
    a, b = np.zeros(system.n_dofs), np.zeros(system.n_dofs)
    for i, body in enumerate(system.bodies):
        alpha, beta = body.damping if system.C is not None else (0.0, 0.0)
        alpha_A = te.mass_coef + te.damping_coef * alpha
        beta_A = te.theta2 + te.damping_coef * beta           # > 0: theta2 >= 1/8
        e = (1.0 - 2.0 * te.theta1) / te.dt
        p, q = te.mass_coef - e * alpha, te.theta2 - te.velocity_coef - e * beta
        a[system.vslice(i)] = q / beta_A
        b[system.vslice(i)] = p - q * alpha_A / beta_A
    return a, b


def _impulse_friction_work(T, rows, St, state, Vdot_p, Udot_p):
    """J, what the tangential impulses ``St`` (N s) dissipate in the velocity jump.

    The jump changes the kinetic energy by exactly ``-S . (v- + v+) / 2`` over the
    stacked rows (``v`` the rows' velocities before and after it: ``Mc dv = -D^T S``),
    so the slip rows' share, ``St . (s- + s+) / 2`` with ``s`` the slip velocities
    relative to the obstacle, is friction's (a moving obstacle's ``St . rate`` is
    already its work). The force ``Pt`` alone missed it: a disk hitting a floor
    obliquely lost its tangential energy with no friction recorded.
    """
    def slip(Vdot, Udot):
        return T.DG[rows] @ Udot + T.D[rows] @ Vdot + T.rate[rows]
    return float(St @ (slip(state.Vdot, state.Udot) + slip(Vdot_p, Udot_p))) / 2.0


def _normal_rows(ops, geom, rows):
    """``(D, D_G, rate)`` of the step's normal rows ``rows`` (the first of ``ops``'s)."""
    k = rows.size
    D, DG = (ops.D, ops.DG) if ops.D.shape[0] == k else (ops.D[:k], ops.DG[:k])
    return D, DG, geom.rate[rows]


def _jump_work(normal, S, rate_minus, Vdot_p, Udot_p):
    """J, what the normal impulses ``S`` (N s) remove in the velocity jump.

    ``Mc dv = -D^T S`` changes the kinetic energy by exactly ``-S . (v- + v+)/2``
    over the rows (``D v`` their velocities, before and after the jump); with the
    gap rates ``g = D v + rate`` this is ``-S . (g- + g+)/2`` plus a moving
    obstacle's ``S . rate``, which is already its work. ``normal`` is ``(D, D_G,
    rate)`` of the rows; ``rate_minus`` their gap rates before the jump, m/s.
    """
    D, DG, rate = normal
    rate_plus = DG @ Udot_p + D @ Vdot_p + rate
    return float(S @ (rate_minus + rate_plus)) / 2.0


def _closing_work(normal, P, state, V3, U3, dt):
    """J, what the normal force ``P`` (N) removes over the step: ``P . (G3 - G(0))``.

    The time element's energy changes by the work of its load (exactly, for
    ``beta = gamma = 1/2``), here ``-D^T P`` on the deformation and ``-D_G^T P``
    on the rigid motion: ``-P . (G3 - G(0) - rate dt)``, and the total energy,
    which subtracts a moving obstacle's work ``P . rate dt``, by ``-P . (G3 -
    G(0))``. With ``P . G3 = 0`` that is ``P . G(0)``: a loss on a row that closes
    within the step (``G(0) < 0``; the jumps record only what happens at its
    start), a gain on a row that starts it inside the accepted overlap (``0 <
    G(0) <= penetration_tol``), which ``P`` pushes out.
    """
    D, DG, rate = normal
    return float(P.dot(DG.dot(U3) + matvec(D, V3 - state.V) + rate * dt))    # dot: as @, less set-up


def _equal(a, b):
    """``np.array_equal`` of two arrays, without its conversions (a few us, several times a step)."""
    return a.shape == b.shape and bool((a == b).all())


def _answered(report, solver):
    """Add ``solver`` to the step's record of the solvers that answered (once each)."""
    names = report.solver.split("+") if report.solver else []
    if solver not in names:
        report.solver = "+".join(names + [solver])


def check_rows_finite(system, geom, where):
    """Raise :class:`NonFiniteStep` naming the first row of ``geom`` with NaN or inf."""
    if np.isfinite(geom.G0.sum() + geom.rate.sum() + geom.D.data.sum() + geom.DG.sum()):
        return
    bad = ~np.isfinite(geom.G0) | ~np.isfinite(geom.rate) | ~np.isfinite(geom.DG).all(axis=1)
    bad |= ~np.isfinite(np.abs(geom.D).sum(axis=1).A1)
    raise NonFiniteStep(_non_finite(system, geom, np.where(bad, np.nan, 0.0), where))


def _non_finite(system, geom, values, what):
    """The message for the first row where ``values`` is NaN or inf: contact, check point."""
    row = int(np.flatnonzero(~np.isfinite(values))[0])
    return f"NaN or inf in {what}: {describe_row(system, geom, row)}"


def describe_row(system, geom, row):
    """``row`` of ``geom`` in words: its contact (index and name), check point and entries."""
    k = int(geom.contact_of_row[row])
    c = system.scene.contacts[k]
    j = int(geom.check[row])
    body, v = c.check_point(j)
    x = body.mesh.p[:, v]
    parts = [f"G0 = {geom.G0[row]:.6g} m", f"rate = {geom.rate[row]:.6g} m/s"]
    if not np.all(np.isfinite(geom.DG[row])) or not np.all(np.isfinite(geom.D[row].data)):
        parts.append("non-finite normal (D, D_G)")
    hint = "the obstacle's g gives G0 and its grad the normal" if not c.elastic_target else \
        "the rows come from both bodies' meshes and the state"
    name = repr(c.name) if c.name else repr(c)
    return (f"contact {k} ({name}), check point {j} (vertex {v} of body "
            f"{system.scene.index(body)}, reference position ({x[0]:.6g}, {x[1]:.6g}) m): "
            f"{', '.join(parts)}; {hint}")


def _solved_on(M, q, A, factor, tol):
    """The answer of ``(M, q)`` with the rows ``A`` closed, solved exactly with ``factor`` (a
    :class:`RefinedFactor`, or a Cholesky factor of ``M[A, A]``), and checked as every
    backend answer is (:func:`make_solution`); None where a refined factor fails."""
    x = factor.solve(-q[A]) if isinstance(factor, RefinedFactor) else _cho_solve(factor, -q[A])
    if x is None:
        return None
    z = np.zeros(q.size)
    z[A] = x
    return make_solution(M, q, np.maximum(z, 0.0), tol, "warm")


def _accepted(report, sol):
    """``sol``, a guessed active set's answer, recorded in the step's ``report``."""
    _answered(report, sol.solver)
    report.residual = max(report.residual, sol.residual)
    return sol


def _independent(factor, M, A):
    """Whether the rows ``A`` of ``M`` are independent by their Cholesky ``factor``: every
    squared pivot of the unit-diagonal block at least :data:`~skfem_contact.lcp.split.DEPENDENT`.
    Dependent rows (a node meeting a node, checked both ways) leave the split of their
    force free: a guessed active set must not pick one (:func:`least_norm_split` does)."""
    if isinstance(factor, RefinedFactor):       # a kept factor, accepted when it was made
        return True
    d = np.diag(M)[A] if not A.all() else np.diag(M)
    return bool((np.diag(factor[0]) ** 2 >= DEPENDENT * d).all())


def _cho_factor(a):
    """``sla.cho_factor(a)`` (the same LAPACK call, so the same factor) without its checks
    and dispatch, 45 us on a 4 x 4 block; None where ``a`` is not positive definite."""
    c, info = sla.lapack.dpotrf(a, lower=False, clean=False)
    return (c, False) if info == 0 else None


#: Rows of the blocks :func:`_sym` mirrors: two 128 x 128 blocks of doubles stay in cache.
SYM_BLOCK = 128


def _sym(A):
    """``0.5 (A + A^T)`` bit for bit; ``A`` is the caller's temporary, overwritten when large.

    ``A + A.T`` reads the transpose with a stride of a whole row: at 1024 rows (the 3D
    bench block at 1e5 DOFs) 7 of the 10 ms a step spent on ``-Q11``. Mirrored block
    by block in place, each pair of blocks is read in cache (3 ms), and no second
    m x m array is allocated. Each entry is the same sum, so the bits are the same.
    """
    n = A.shape[0]
    if n <= SYM_BLOCK:
        out = A + A.T          # without a second m x m temporary
        out *= 0.5
        return out
    b = SYM_BLOCK
    for i in range(0, n, b):
        for j in range(i, n, b):
            upper, lower = A[i:i + b, j:j + b], A[j:j + b, i:i + b]
            mean = upper + lower.T
            mean *= 0.5
            upper[...] = mean
            lower[...] = mean.T
    return A
