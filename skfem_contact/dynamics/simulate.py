"""The driver: ``evolve`` (a generator of steps) and ``simulate`` (to ``t_end``)."""
import math
import os
import sys
import time
import warnings
import weakref
from functools import cached_property
from itertools import islice
from operator import itemgetter

import numpy as np

from . import checkpoint as ckpt
from ..errors import (CourantWarning, LCPError, NonFiniteStep, SimulationError, SurfaceWarning,
                      TimeGridWarning)
from .impact import check_impact
from ..lcp import DEFAULT_SOLVER, check_options, check_solver, check_tol
from ..model.obstacles import ImplicitSurface, RigidDisk, RigidPlane
from .initial import check_initial_state, initial_state as _initial_state
from .reactions import Momenta, SupportForces
from .result import Result
from ..model.scene import Scene
from .step import State, Stepper, check_rows_finite
from .system import System, body_fields, deformation_bounds, linearize, speed_bounds
from .timestep import DEFAULT_BETA, DEFAULT_GAMMA, TimeElement, element_bound, omega_max

# the reductions of ndarray's sum, max and any, without their Python wrappers (~1 us a call)
_ADD, _MAX, _ANY = np.add.reduce, np.maximum.reduce, np.logical_or.reduce

#: The default of ``simulate(energy_guard=...)``: a gain of half the energy scale stops a run.
ENERGY_GUARD = 0.5


#: A recorded row's entries of a step, for the first row (no step yet).
#: :meth:`_Recorder.result` warns where the unseen penetration went deeper than this share
#: of its surface's shortest edge.
UNSEEN_WARN = 1e-3
_NO_STEP = dict(residual=0.0, solver="", crosscheck=0.0, crosscheck_backend=0.0, lcp=False,
                jump=False, fell_back=False, dropped=0, late=0, relaxed=0, friction_work=0.0,
                impact_work=0.0, closing_work=0.0, stick=0, slip=0)


class _Recorder:
    """Collects one row of histories per step."""

    def __init__(self, system, te, fields_every=None):
        self.system = system
        self.rows = []
        self.fields_every = fields_every
        self.fields = []
        self.reactions = SupportForces(system, te)
        self.momenta = Momenta(system)
        self.last = None            # the state of the last row: a step's start for its reactions
        # (relative depth, contact, t, depth) of the deepest unseen penetration so far
        self.unseen_worst = (0.0, None, None, 0.0)

    def snapshot(self, state, report, geom):
        sysm = self.system
        disp, vel = zip(*[body_fields(sysm, i, state) for i in range(len(sysm.bodies))])
        contact = []
        for k, c in enumerate(sysm.scene.contacts):
            rows = np.nonzero(geom.contact_of_row == k)[0] if report is None else \
                np.nonzero(report.contact_of_row == k)[0]
            P = report.P[rows] if report is not None and report.P.size else np.zeros(rows.size)
            chk = geom.check[rows] if report is None else report.check[rows]
            first = chk < c.check_vertices.size      # a's check points; b's (second pass) after
            back = dict(vertices=c.reverse.check_vertices[chk[~first] - c.check_vertices.size],
                        P=P[~first]) if (~first).any() else None
            contact.append(dict(vertices=c.check_vertices[chk[first]], P=P[first], reverse=back))
        self.fields.append(dict(t=state.t, step=state.step, displacement=list(disp),
                                velocity=list(vel), contact=contact))

    def _unseen(self, state, geom):
        """The step's largest unseen depth (m, :attr:`Geometry.unseen` of its end state's
        rows); the worst over the run relative to its contact's shortest edge of ``a`` is
        kept for :meth:`result`."""
        if not geom.unseen:
            return 0.0
        for k, g in geom.unseen.items():
            rel = g / self.system.scene.contacts[k].shortest_edge
            if rel > self.unseen_worst[0]:
                self.unseen_worst = (rel, k, state.t, g)
        return max(geom.unseen.values())

    def add(self, state, report, geom, n_contacts):
        sysm = self.system
        if self.fields_every and state.step % self.fields_every == 0:
            self.snapshot(state, report, geom)
        # the energies in one pass over the stacked system; every body's COM and momenta
        # now, or (2D) from what the pass kept, for all rows at once in result
        kinetic, strain, kept = self.momenta.record(state)
        last, self.last = self.last, state
        row = dict(t=state.t, kinetic=kinetic, strain=strain, potential=-state.work,
                   theta=state.theta.copy(), omega=sysm.spins(state.Udot, state.theta),
                   pen=max(0.0, _largest_gap(geom, state.V)), **kept)
        row["unseen"] = self._unseen(state, geom)
        if report is None:              # the first row: no step, nothing of one
            zeros = np.zeros(n_contacts)
            row.update(force=zeros, impulse=zeros.copy(), tangential=zeros.copy(),
                       reaction=np.zeros((len(sysm.bodies), sysm.dim)), **_NO_STEP)
            self.rows.append(row)
            return
        row["reaction"] = np.zeros((len(sysm.bodies), sysm.dim)) if last is None \
            else self.reactions(last, state, report)
        if report.P.size:
            # per contact, the rows' sum in row order (as np.add.at, a tenth of its cost)
            k = report.contact_of_row
            row["force"] = np.bincount(k, weights=report.P, minlength=n_contacts)
            row["impulse"] = np.bincount(k, weights=report.S, minlength=n_contacts)
            row["tangential"] = np.bincount(k, weights=report.Pt, minlength=n_contacts) \
                if report.Pt.size else np.zeros(n_contacts)
        else:
            row.update(force=np.zeros(n_contacts), impulse=np.zeros(n_contacts),
                       tangential=np.zeros(n_contacts))
        row.update(
            residual=report.residual, solver=report.solver, crosscheck=report.crosscheck,
            crosscheck_backend=report.crosscheck_backend, lcp=bool(report.lcp_solved),
            jump=bool(report.jumped), fell_back=bool(report.fell_back),
            dropped=report.jumps_dropped, late=report.late_rows, relaxed=report.relaxed_lcps,
            friction_work=report.friction_work, impact_work=report.impact_work,
            closing_work=report.closing_work, stick=report.stick, slip=report.slip)
        self.rows.append(row)

    def _bodies(self):
        """``(com, vcom, momentum, angular)`` of every row, stacked: one :meth:`Momenta.many`
        over the rows where :meth:`Momenta.record` kept them for later (the same for every
        row of a run, a resumed one's included: it depends on the scene alone), else the rows'."""
        r = self.rows
        if "com" in r[0]:
            return [np.array([x[k] for x in r]) for k in _BODY_KEYS]
        return self.momenta.many(np.array([x["X"] for x in r]), np.array([x["theta"] for x in r]),
                                 np.array([x["u"] for x in r]),
                                 np.array([x["sums"] for x in r]).reshape(len(r), 2, 3, -1))

    def result(self, info, wall, te):
        r = self.rows
        com, vcom, momentum, angular = self._bodies()
        # every entry of every row, one column per key, in one pass over the rows
        col = dict(zip(_ROW_KEYS, zip(*map(itemgetter(*_ROW_KEYS), r))))
        t = np.array(col["t"])
        force_time = np.maximum(t - (1.0 - te.theta1) * te.dt, 0.0)
        energy = {k: np.array(col[k]) for k in ("kinetic", "strain", "potential")}
        energy["total"] = energy["kinetic"] + energy["strain"] + energy["potential"]
        stats = dict(steps=len(r) - 1, lcp_solves=sum(col["lcp"]), impulses=sum(col["jump"]),
                     fallbacks=sum(col["fell_back"]), jumps_dropped=sum(col["dropped"]),
                     late_rows=sum(col["late"]), relaxed_lcps=sum(col["relaxed"]),
                     max_residual=max(col["residual"]), wall_time=wall)
        energy["impact"] = np.cumsum(col["impact_work"])
        energy["closing"] = np.cumsum(col["closing_work"])
        # always there (zeros without friction): a script's ledger runs at mu = 0 too
        energy["friction"] = np.cumsum(col["friction_work"])
        friction = any(c.friction > 0.0 for c in self.system.scene.contacts)
        if friction:
            stats.update(stick=sum(col["stick"]), slip=sum(col["slip"]))
        result = Result(t=t, force_time=force_time, contact_force=np.array(col["force"]),
                        impulse=np.array(col["impulse"]), energy=energy,
                        com_position=com, com_velocity=vcom, rotation=np.array(col["theta"]),
                        angular_velocity=np.array(col["omega"]), penetration=np.array(col["pen"]),
                        unseen_penetration=np.array(col["unseen"]),
                        residual=np.array(col["residual"]), crosscheck=np.array(col["crosscheck"]),
                        crosscheck_backend=np.array(col["crosscheck_backend"]),
                        solver=list(col["solver"]), stats=stats, info=info,
                        fields=self.fields, scene=self.system.scene,
                        friction_force=np.array(col["tangential"]) if friction else None,
                        reactions=np.array(col["reaction"]), momentum=momentum,
                        angular_momentum=angular)
        result.final_state = self.last
        self._warn_unseen(result)
        return result

    def _warn_unseen(self, result):
        """A :class:`SurfaceWarning` where the nodes the second pass leaves to the first
        went deeper into ``a`` than :data:`UNSEEN_WARN` of its shortest edge."""
        rel, k, t, depth = self.unseen_worst
        if rel <= UNSEEN_WARN:
            return
        warnings.warn(f"contact {result.contact_names[k]!r}: nodes of b that the second pass leaves "
                      f"to the first (the surfaces conform as meshed) went {depth:.3g} m into a's "
                      f"surface ({rel:.2g} of its shortest edge) at t = {t:.6g} s, unseen by the "
                      f"rows and by Result.penetration (Result.unseen_penetration has it per "
                      f"step): the strain bends b between a's check points; Contact(b, a) in the "
                      f"other order, matching meshes or a smaller strain may keep it smaller "
                      f"(compare the two orders)", SurfaceWarning,
                      stacklevel=3)


#: What :meth:`Momenta.bodies` gives a recorded row (``_Recorder._bodies``)
_BODY_KEYS = ("com", "vcom", "momentum", "angular")
#: The entries every recorded row has (the first row's from ``_NO_STEP``), read by ``result``
_ROW_KEYS = ("t", "kinetic", "strain", "potential", "theta", "omega", "pen", "unseen", "reaction",
             "force",
             "impulse", "tangential") + tuple(_NO_STEP)


def prepare(scene, dt, beta=DEFAULT_BETA, gamma=DEFAULT_GAMMA, solver=DEFAULT_SOLVER, tol=1e-8,
            crosscheck=False, jumps=True, solver_options=None, impact="jumps"):
    """Validate inputs, assemble the system, guard stability.

    Returns ``(stepper, state, geom)`` for :func:`evolve`; the keywords are those
    of :func:`simulate`.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a skfem_contact.Scene, got {type(scene)}")
    te = TimeElement(dt=float(dt), beta=float(beta), gamma=float(gamma))
    _warn_courant(scene, te.dt)
    check_solver(solver)          # the lcp package's checks: one error for one mistake
    check_options(solver, solver_options)
    check_tol(tol)
    check_impact(impact, scene, te)
    system = System(scene, impact, dt=te.dt)
    info = dict(dt=te.dt, beta=te.beta, gamma=te.gamma, omega_dt_limit=te.omega_dt_limit,
                labels=system.labels, impact=impact, mass_variants=system.mass_variants,
                body_names=scene.body_names, contact_names=scene.contact_names)
    if not te.unconditionally_stable:
        # a bound never below the true omega_max: a dt at the limit is refused
        wmax = max(omega_max(b.K, b.M, cap=element_bound(b)) for b in scene.bodies)
        info["omega_max_dt"] = te.check_stable(wmax)
    _check_grads(scene)
    state = _initial_state(system)      # the initial fields split by the mean-axis conditions
    geom = linearize(system, state.X, state.theta, state.t, V=state.V, dt=te.dt,
                     reach=_first_reach(system, te.dt, state))
    _check_overlap(system, geom, state.V)
    # massless contact nodes need no jump: the one step with its jumps switched off
    stepper = Stepper(system, te, solver=solver, tol=tol, crosscheck=crosscheck,
                      jumps=jumps and impact == "jumps",
                      solver_options=solver_options)
    stepper.info = info
    return stepper, state, geom


#: Above this Courant number ``c_d dt / h_min`` a run warns (:class:`CourantWarning`).
COURANT_WARN = 10.0


def courant_number(scene, dt):
    """``(cfl, dt_1)``: the largest Courant number of the scene's deformable bodies and the
    step that makes it 1.

    ``cfl = max c_d dt / h_min`` with the dilatational wave speed
    ``c_d = sqrt((lambda + 2 mu) / rho)`` of each body's model (the fastest wave;
    plane stress uses its reduced lambda; an anisotropic ``C`` its fastest plane wave)
    and ``h_min``, its shortest element edge. A body given by its own stiffness form
    or matrices has no wave speed: it counts ``omega_max / 2`` for ``c_d / h_min``,
    exact for a uniform bar with lumped mass; on Q1 and P1 blocks it came out 1.0-1.4
    times the material's count with lumped mass and 2.0-2.5 times with consistent
    mass, never below (it warns early, not late; ``tests/test_user_material.py``).
    ``(0, inf)`` without a deformable body.
    """
    speeds = []
    for b in scene.bodies:
        if b.deformable:
            c = b.dilatational_speed
            speeds.append(c / b.h_min if c is not None
                          else omega_max(b.K, b.M, cap=element_bound(b)) / 2.0)
    if not speeds:
        return 0.0, float("inf")
    return float(max(speeds) * dt), float(1.0 / max(speeds))


def _warn_courant(scene, dt):
    cfl, dt1 = courant_number(scene, dt)
    if cfl > COURANT_WARN:
        warnings.warn(f"dt = {dt:.4g} s gives a Courant number c_d dt / h_min = {cfl:.3g} "
                      f"(dilatational wave speed, shortest element edge): waves cross "
                      f"{cfl:.3g} elements per step and are not resolved (wave fronts and the "
                      "bars' force plateau are best at 1; a slow, quasi-static response such as "
                      f"Hertz impact may not care); dt = {dt1:.4g} s gives 1", CourantWarning, stacklevel=4)


def _check_time_grid(dt, t_end):
    """Number of steps to ``t_end``: refuse ``t_end < dt``, warn if not a whole number.

    A ``t_end`` that is not a whole number of steps (to 1e-9 relative) ends at the
    next step, ``ceil(t_end / dt) dt``, after a :class:`TimeGridWarning`; the
    returned ``Result.t[-1]`` is that time.
    """
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
    if not (np.isfinite(t_end) and t_end > 0.0):
        raise ValueError(f"t_end must be a finite number > 0, got {t_end!r}")
    ratio = t_end / dt
    n = int(round(ratio))
    if ratio < 1.0 - 1e-9:
        raise ValueError(f"t_end = {float(t_end)!r} s is shorter than one step, dt = {float(dt)!r} s")
    if abs(ratio - n) > 1e-9 * n:
        n = int(np.ceil(ratio))
        warnings.warn(f"t_end = {float(t_end)!r} s is not a whole number of steps dt = {float(dt)!r} s "
                      f"(t_end / dt = {ratio:.6g}): the run ends at {n} dt = {n * dt:.6g} s; "
                      "give t_end = k dt to end on it", TimeGridWarning, stacklevel=3)
    return n


def _check_grads(scene):
    """A user's ``grad`` must be the gradient of its ``g`` at the first check points.

    The library's planes and disks are exact by construction and are not checked: at
    a disk's centre ``g`` is a cone, no difference matches any gradient, and a check
    point there was refused (property suite).
    """
    for k, c in enumerate(scene.contacts):
        if (not c.elastic_target and isinstance(c.b, ImplicitSurface)
                and not isinstance(c.b, (RigidPlane, RigidDisk))):
            try:
                c.b.check_grad(c.a.mesh.p[:, c.check_vertices], c.a.size)
            except ValueError as err:
                name = repr(c.name) if c.name else repr(c)
                raise ValueError(f"{err} (contact {k}, {name})") from None


def _check_overlap(system, geom, V):
    """Refuse bodies that overlap at t = 0: the rows' gap at the initial deformation ``V``
    (``G0`` alone is the surfaces' gap less ``D V``: an initial displacement pressed into
    a wall it just touches read as 5e-6 m inside, and one 2e-6 m inside read as apart)."""
    scene = system.scene
    try:
        check_rows_finite(system, geom, "the contact rows at t = 0")
    except NonFiniteStep as err:
        raise ValueError(f"scene: {err}") from None
    h = min(b.h_min for b in scene.bodies)
    gap = geom.gap(V)
    if gap.size and gap.max() > 1e-9 * h:
        raise ValueError(f"scene: bodies overlap at t = 0 by {gap.max():.3g} m "
                         f"(more than round-off, 1e-9 of the smallest element {h:.3g} m)")


def evolve(stepper, state, geom, search="broad"):
    """Generate ``(state, report, geom)`` step after step, without end.

    ``geom`` is the linearisation at the new state, used by the next step.
    Stop it whenever a condition is met (the bodies separate, say). With
    ``search="broad"`` contacts that cannot close within the next step (three
    times their bodies' speed bound times dt) are not linearised at all. The
    skip is made safe after the fact: a check point that the step's end state
    makes penetrate, and that had no row in the step, has its contact join the
    step, which is done again (an impact within the step can throw a body
    against a contact that its speed at the start could not reach).

    Raises
    ------
    SimulationError
        When the method fails on a step (an :class:`LCPError`, a
        :class:`NonFiniteStep`, the cause): the message names the step and its
        times. Any other exception (a programming error, a user's ``g`` that
        raises) propagates unchanged.

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene, cfl_dt
    >>> stepper, state, geom = sc.prepare(bar_scene(32), dt=cfl_dt(32))
    >>> for state, report, geom in sc.evolve(stepper, state, geom):
    ...     if state.step > 3 and report.P.sum() == 0.0:    # the bars have separated
    ...         break
    >>> round(state.t * 1e6)              # us: 2 L1 / c = 31.2 plus the unloading front
    33
    """
    if search not in ("broad", "all"):
        raise ValueError(f"search must be 'broad' or 'all', got {search!r}")
    # the rows given may come from a broad phase (a geom an earlier evolve yielded)
    reach = _reach(stepper, state) if search == "broad" else None
    if search == "all":     # prepare's rows are the broad phase's: every contact, in full
        geom = linearize(stepper.system, state.X, state.theta, state.t, V=state.V, dt=stepper.te.dt)
    while True:
        before = state
        try:
            state, report, geom, reach = _safe_step(stepper, before, geom, reach, search)
            stepper.behind_rows += geom.behind
        except (LCPError, NonFiniteStep) as err:
            # only the method's own failures are a failed step; any other exception (a
            # programming error, a user's function that raises) propagates as it is
            raise SimulationError(f"step {before.step + 1} (t = {before.t:.6g} s -> "
                                  f"{before.t + stepper.te.dt:.6g} s) failed: {err}") from err
        yield state, report, geom


def _safe_step(stepper, before, geom, reach, search):
    """One step from ``before`` on the rows ``geom`` (linearised with ``reach``),
    done again while its end state penetrates.

    The rows at the end state are needed anyway for the next step, so the check
    costs one product with ``D`` while nothing penetrates. Where something does:

    - a check point that had no row in the step (the broad phase skipped its
      contact, and an impact within the step threw a body against it): the
      step is done again with that contact linearised at the start pose
      (``redone_steps``);
    - otherwise the rows of ``t_i`` missed what the step changed in the contact
      geometry (a check point that passed a target vertex, a normal that
      turned): the step is solved again on the end-state rows moved back to
      ``t_i``, at most ``stepper.geometry_iterations`` times
      (``geometry_resolves``); a second or third re-solve whose forces gain more
      energy (pushing out an overlap its rows moved back invent) than the
      overlap it removes would cost is refused (``geometry_refused``, see :func:`_phantom`)
      and the solve before it stands; what remains is recorded as penetration.

    Skips are judged against the rows at ``t_i`` (the broad phase's), never a
    re-solve's: its end-state rows may lack a point that ``t_i``'s had.

    Returns the new state, its report, the rows at the new state and the reach
    they were built with.
    """
    sysm = stepper.system
    geometry_left = stepper.geometry_iterations
    depth = _Depth(stepper, before, geom)
    # the rows at t_i: what the broad phase linearised. A re-solve's rows (the end
    # state's) may lack a point these have (it changed target, or the second pass
    # dropped it); that is no skip, so the skips are judged against these
    start = geom
    # the re-solve that a further one replaces, returned if that is refused. The
    # first re-solve always stands: it replaces the rows of t_i, which miss what the
    # step changed; the further ones only converge it, and it is they that pushed
    # out ever deeper phantom overlap (a disk crushed at CFL 4: -0.2 J, then -0.6 J,
    # -0.7 J of closing work in one step, while the overlap they removed, 2.4e-6 m,
    # would have cost 0.02 J)
    kept, resolving = None, False
    while True:
        state, report = stepper.step(before, geom)
        if kept is not None and _phantom(geom, report, start, before.V, kept[-1],
                                         stepper.penetration_tol):
            stepper.geometry_refused += 1
            return kept[:4]
        nxt_reach = _reach(stepper, state) if search == "broad" else None
        # a user's g or grad that goes bad mid-run is a failed step too
        nxt = linearize(sysm, state.X, state.theta, state.t, reach=nxt_reach, V=state.V,
                        dt=stepper.te.dt)
        nxt = _in_front(stepper, nxt, lambda: stepper.shifted_gap(nxt, report, before.V, geom), depth,
                        at_start=lambda: _start_gaps(sysm, before, stepper.te.dt))
        # NaN in G0 or D is never yielded (nor recorded); one in D_G stops the next step
        if not math.isfinite(_ADD(nxt.G0) + _ADD(nxt.D.data)):
            check_rows_finite(sysm, nxt, "the contact rows at the end of the step")
        gap = nxt.gap(state.V)
        if _largest_gap(nxt, state.V) <= stepper.penetration_tol:
            return state, report, nxt, nxt_reach
        missed = _missed(nxt, gap, start, reach, stepper.penetration_tol)
        if missed:
            reach = reach.copy()
            reach[missed] = np.inf          # never left out again in this step
            redo = linearize(sysm, before.X, before.theta, before.t, reach=reach, V=before.V,
                             dt=stepper.te.dt)
            redo = _in_front(stepper, redo, lambda: redo.gap(before.V), depth)
            # unskipped, the missed points may still have no row at the start pose
            if redo.size != start.size:
                geom = start = redo
                kept, resolving = None, False
                stepper.redone_steps += 1
                continue
        if geometry_left == 0:
            return state, report, nxt, nxt_reach
        geometry_left -= 1
        if resolving:
            kept = state, report, nxt, nxt_reach, np.maximum(gap, 0.0)
        geom, resolving = stepper.shifted(nxt, report), True
        stepper.geometry_resolves += 1


class _Depth:
    """Per contact, the deepest a check point that is in front of its target can be
    behind the target's surface at ``before``, measured along a row of the step's end
    state moved back to ``before``, m: the overlap ``before``'s rows left (their deepest
    gap) plus three times the step's relative travel bound (:func:`travel_of`), what
    the end state's normals, turned within the step, can make a point in front seem
    (see :func:`_in_front`). The gaps are those of the deformed surfaces (``D V +
    G0``), so the deformation's bound, which the broad phase's reach adds because it
    places undeformed ones, does not enter: with it, a supported block that had slid
    5 cm along its support let a point 2.2 h behind its face keep its row, pushed out
    with 1731 J in one step (10^4 profile).

    ``floor`` is a lower bound at little cost (the overlap and the reach's own floor); the
    reach itself is computed on the first call, only where a row is deeper than that.
    Both are computed only when asked: a scene without an open target never asks.
    """

    def __init__(self, stepper, before, rows):
        self.stepper, self.before, self.rows = stepper, before, rows
        self._full = None

    @cached_property
    def left(self):
        """The overlap ``before``'s rows left, m (0 if none)."""
        rows = self.rows
        return max(_largest_gap(rows, self.before.V) if rows.size else 0.0, 0.0)

    @cached_property
    def floor(self):
        return self.left + self.stepper.system.broad.floor_a

    def __call__(self):
        if self._full is None:
            self._full = travel_of(self.stepper.system, self.stepper.te.dt, self.before) + self.left
        return self._full


def _largest_gap(rows, V):
    """``max(rows.gap(V), initial=0)``, m, kept on ``rows`` for the last ``V`` (the same array
    object): the step's end check, the recorder's penetration and the next step's depth ask."""
    last = rows.__dict__.get("_largest_at")
    if last is not None and last[0] is V:
        return last[1]
    out = float(_MAX(rows.gap(V), axis=None, initial=0.0))
    rows.__dict__["_largest_at"] = (V, out)
    return out


def _start_gaps(system, before, dt):
    """``(rows, gaps)``: every contact's rows at the step's start pose ``before`` and their
    gaps there, m (what :func:`_in_front` confirms a point behind a surface on)."""
    rows = linearize(system, before.X, before.theta, before.t, V=before.V, dt=dt)
    return rows, rows.gap(before.V)


def _in_front(stepper, rows, start_gap, depth, at_start=None):
    """``rows`` less the check points that were behind an open target surface at the
    step's start, deeper than ``depth`` (a :class:`_Depth`); ``start_gap()`` gives each
    row's gap at the start (m), called only where an open surface has rows.

    A partial surface (``Contact.open_target``) is open: a point can come behind it
    through facets of the target that are not in it. Pushed out, such a point went
    through the target the wrong way, with work no force did: a block and a triangle
    tumbling in a container at CFL 4, on their facing surfaces, went from 0.81 J to
    65.7 J in one step, the block's corner 0.053 m (1.4 h) behind the triangle's
    surface at the step's start. Judged at the start, before the step's motion, a
    point an impact within the step throws through the surface keeps its row. The
    rows left out are counted (``Geometry.behind``) and warned about
    (:class:`~skfem_contact.errors.SurfaceWarning`).
    """
    if not rows.size or not stepper.open_targets:
        return rows
    everywhere = _table(stepper.system).all_open       # every row's target is open
    open_rows = None if everywhere else stepper.system.open_rows(rows)
    if not everywhere and not open_rows.any():
        return rows
    g, k = start_gap(), rows.contact_of_row
    behind = g > depth.floor[k]
    if not everywhere:
        behind &= open_rows
    if not _ANY(behind):
        return rows
    behind &= g > depth()[k]
    if behind.any() and at_start is not None:
        behind &= ~_in_front_at_start(rows, behind, at_start, depth)
    if not behind.any():
        return rows
    names = sorted({stepper.system.scene.contact_names[k] for k in rows.contact_of_row[behind]})
    warnings.warn(f"contact {', '.join(map(repr, names))}: a check point is behind the target's "
                  "surface, deeper than it can have come through it: it came in through facets "
                  "of the target that are not in the surface, and gets no row. Give the whole "
                  "boundary (surface_a=None, surface_b=None) where bodies can turn.",
                  SurfaceWarning, stacklevel=2)
    kept = rows.take(~behind)
    kept.behind = rows.behind + int(behind.sum())
    return kept


def _in_front_at_start(rows, behind, at_start, depth):
    """Per row of ``rows``: True where a point ``behind`` flags has, among the rows built at
    the step's start pose (``at_start()``, called once), a row no deeper than ``depth``.

    ``behind`` judges the end state's rows moved back to the start: where the step took a
    point across the end of a partial surface, its end row follows another segment, and
    moved back it looked deeper than it was. The rows of the start pose are the start's own:
    a redone step judges on them, and on the end rows alone ``search="all"`` left a point
    without a row that the broad phase's redone step kept (10^4 profile: 2.6 % of the motion
    apart, the point 1.5e-4 m inside)."""
    start, gaps = at_start()
    out = np.zeros(rows.size, dtype=bool)
    if not start.size:
        return out
    span = int(max(rows.check.max(initial=0), start.check.max(initial=0))) + 1
    key = start.contact_of_row * span + start.check
    order = np.argsort(key, kind="stable")
    skey = key[order]
    idx = np.flatnonzero(behind)
    want = rows.contact_of_row[idx] * span + rows.check[idx]
    pos = np.searchsorted(skey, want)
    found = (pos < skey.size) & (skey[np.minimum(pos, skey.size - 1)] == want)
    # a point with several start rows (two segments): its deepest decides
    deep = np.full(idx.size, -np.inf)
    limit = depth()
    for j in np.flatnonzero(found):
        hits = order[pos[j]:np.searchsorted(skey, want[j], side="right")]
        deep[j] = gaps[hits].max()
    ok = found & (deep <= limit[rows.contact_of_row[idx]])
    out[idx[ok]] = True
    return out


def _phantom(rows, report, start, V, overlap, tol):
    """Whether a re-solve on ``rows`` (the end state's, moved back) made the
    contact forces gain energy over the step.

    Moved back along the end state's normals, a row's gap at ``t_i`` is not its
    true one: a point that slid over a curved target, or turned a corner,
    starts it deeper by the second-order change of the normal (at CFL 4 by a
    good part of an element). The force ``P`` (N) pushes that phantom overlap
    out, and its work is energy gained; each re-solve deeper than the last, the
    gain grew step after step. The forces' work on the bodies over the step is
    ``-closing_work`` (J); with the true start gaps it is at most what pushing
    out the accepted overlap gives, ``P . max(G(0), 0)``: ``start``'s row for the
    same contact and check point, at the deformation ``V`` at ``t_i`` (m; a
    point it lacks was out of reach, 0). Refusing a re-solve has its price too:
    the ``overlap`` (m, per row) the solve before it left at its end, which the
    next step pushes out, ``P . overlap``. A re-solve whose forces gain more
    than both, by ``tol`` (m) times the force, is refused, and the solve before
    it stands (its overlap recorded as penetration).
    """
    loaded = report.P > 0.0
    if not loaded.any():
        return False
    truth = np.zeros(rows.size)
    if start.size:
        span = max(int(rows.check.max(initial=0)), int(start.check.max(initial=0))) + 1
        key_rows = rows.contact_of_row.astype(np.int64) * span + rows.check
        key_start = start.contact_of_row.astype(np.int64) * span + start.check
        order = np.argsort(key_start)
        at = np.searchsorted(key_start, key_rows, sorter=order).clip(max=key_start.size - 1)
        found = key_start[order[at]] == key_rows
        truth[found] = np.maximum(start.gap(V)[order[at[found]]], 0.0)
    P = report.P[loaded]
    allowed = float(P @ (truth[loaded] + overlap[loaded])) + tol * float(P.sum())
    return -report.closing_work > allowed


def _missed(nxt, gap, geom, reach, tol):
    """Contacts left out of the step, in whole or in part, that its end state violates.

    A row of the end state ``nxt`` that penetrates (its gap beyond ``tol``)
    and whose check point had no row in the step's ``geom`` was skipped by the
    broad phase (unless its contact was linearised in full: ``reach`` inf).
    """
    if reach is None or not nxt.size:
        return []
    if np.array_equal(nxt.check, geom.check) and np.array_equal(nxt.contact_of_row, geom.contact_of_row):
        return []               # the same rows (persistent contact, free flight): none was skipped
    bad = np.flatnonzero(gap > tol)
    if bad.size == 0:
        return []
    k, chk = nxt.contact_of_row[bad], nxt.check[bad]
    span = max(int(chk.max(initial=0)), int(geom.check.max(initial=0))) + 1
    was = np.isin(k * span + chk, geom.contact_of_row * span + geom.check)
    return sorted({int(kk) for kk in k[~was] if np.isfinite(reach[kk])})


def _first_reach(system, dt, state):
    """The reach of the rows at t = 0, which the overlap check reads: a pair of bodies
    whose bounding circles come within its reach gets its rows in full (the test of the
    surfaces' boxes in linearize assumes they do not overlap, which is what the check is
    for), a pair whose circles are apart cannot overlap and is left out, and every
    obstacle contact is in full (the checkpoint fingerprint's probe)."""
    reach = reach_of(system, dt, state)
    reach[system.broad.elastic_candidates(state.X, reach)] = np.inf
    reach[system.broad.b < 0] = np.inf
    return reach


def _reach(stepper, state):
    """Per contact, how far a check point could travel relative to its target in a step, m."""
    return reach_of(stepper.system, stepper.te.dt, state)


def reach_of(sysm, dt, state):
    """:func:`_reach` for a system and step ``dt``: an (n_contacts,) array, m.

    Computed body by body and gathered per contact: a scene paired
    automatically has n (n - 1) / 2 contacts between bodies.
    """
    # the broad phase places the undeformed surfaces, so the deformation counts too
    return _table(sysm).reach(sysm, dt, state, deformation_bounds(sysm, state.V))


def travel_of(sysm, dt, state):
    """Per contact, three times how far a check point can travel relative to its target
    in a step from ``state`` (its speed bounds, gravity, a moving obstacle's speed), plus
    a floor of 1e-9 of the check body's size, m: the part of :func:`reach_of` that does
    not place undeformed surfaces."""
    return _table(sysm).reach(sysm, dt, state, None)


#: Up to this many contacts the reach goes contact by contact on Python floats: the same
#: IEEE operations in the same order as its array expressions (so the same bits), without
#: their ~15 calls of about 0.5 us each (most of the reach of a scene with a few contacts).
FEW_CONTACTS = 8

_TABLES = weakref.WeakKeyDictionary()


def _table(sysm):
    """The :class:`_ReachTable` of ``sysm``, built on its first use (its scene is immutable)."""
    table = _TABLES.get(sysm)
    if table is None:
        table = _TABLES[sysm] = _ReachTable(sysm)
    return table


_SPEED_BOUND = ImplicitSurface.speed_bound


def _obstacle_speed(obstacle, t, dt):
    """``obstacle.speed_bound(t, dt)``, m/s; 0 at once for a library obstacle at rest (its
    bound is the norm of a zero velocity), read from its velocity at every call."""
    if not hasattr(obstacle, "speed_bound"):
        return np.linalg.norm(obstacle.velocity)
    if type(obstacle).speed_bound is _SPEED_BOUND and obstacle.position is None \
            and not any(obstacle.velocity.tolist()):       # (2 or 3 floats: NaN counts as moving)
        return 0.0
    return obstacle.speed_bound(t, dt)


class _ReachTable:
    """A scene's contacts as :func:`reach_of` and :func:`_in_front` read them: per contact
    its check body, its target body (elastic) or obstacle, and its floor; whether every
    target is open.

    Every obstacle's speed counts, the disks' and balls' too (the broad phase evaluates
    their rows apart, in ``BroadPhase.disks``): without it a disk that moved at 100 m/s
    had the reach of one at rest, 3e-10 m.
    """

    def __init__(self, system):
        broad = system.broad
        n_a, open_a, open_b = system._open_targets
        #: whether every row has an open target (both passes of every contact open, or the
        #: contact has no second pass): ``_in_front`` then needs no per-row test
        self.all_open = bool(all(a and (b or back is None) for a, b, back in
                                 zip(open_a.tolist(), open_b.tolist(), system.scene.second_passes)))
        self.a, self.other, self.mask = broad.a, broad.other, broad.elastic_mask
        self.floor = broad.floor_a
        #: (obstacle, its contacts) of every obstacle, disks and balls included
        self.obstacles = [(o, ks) for o, ks, _ in broad.obstacles] + \
            [(o, ks[j:j + 1]) for obs, ks, _, _ in broad.disks for j, o in enumerate(obs)]
        of = np.full(broad.a.size, -1, dtype=np.int64)
        for m, (_, ks) in enumerate(self.obstacles):
            of[ks] = m
        #: per contact (few of them): check body, target body or -1, floor, obstacle or -1
        self.rows = list(zip(broad.a.tolist(), broad.b.tolist(), broad.floor_a.tolist(),
                             of.tolist())) if broad.a.size <= FEW_CONTACTS else None

    def reach(self, sysm, dt, state, deform):
        """``travel_of`` (``deform`` None) or ``reach_of`` (``deform`` per body), m."""
        speed = speed_bounds(sysm, state)
        moved = [_obstacle_speed(o, state.t, dt) for o, _ in self.obstacles]
        lift = sysm.gravity_norm * dt**2
        if self.rows is not None:
            return self._few(speed.tolist(), None if deform is None else deform.tolist(), moved,
                             dt, lift)
        v = speed[self.a] + np.where(self.mask, speed[self.other], 0.0)
        for w, (_, ks) in zip(moved, self.obstacles):
            if w:                               # (v + 0 is v: speeds are never -0)
                v[ks] += w
        out = 3.0 * (v * dt + lift) + self.floor
        if deform is not None:
            out += deform[self.a] + np.where(self.mask, deform[self.other], 0.0)
        return out

    def _few(self, speed, deform, moved, dt, lift):
        """:meth:`reach` contact by contact on floats, each entry the array expressions' own
        operations in their order (an obstacle contact's ``+ 0`` target term is exact)."""
        out = []
        for a, b, floor, m in self.rows:
            v = speed[a] + speed[b] if b >= 0 else speed[a]
            if m >= 0 and moved[m]:
                v += moved[m]
            r = 3.0 * (v * dt + lift) + floor
            if deform is not None:
                r += deform[a] + deform[b] if b >= 0 else deform[a]
            out.append(r)
        return np.array(out, dtype=float)


def simulate(scene, dt, t_end, beta=DEFAULT_BETA, gamma=DEFAULT_GAMMA, solver=DEFAULT_SOLVER,
             tol=1e-8, crosscheck=False, jumps=True, callback=None, fields_every=None,
             solver_options=None, checkpoint=None, every=100, resume=False, progress=None,
             search="broad", energy_guard=ENERGY_GUARD, impact="jumps", initial_state=None):
    """Simulate ``scene`` from t = 0 (or ``initial_state.t``) to ``t_end`` with steps ``dt``.

    Parameters
    ----------
    scene : Scene
    dt, t_end : float
        Step size and end time, s. ``t_end`` should be a whole number of steps: if
        it is not (to 1e-9 relative), the run ends at the next step,
        ``ceil(t_end / dt) dt`` (``res.t[-1]``), after a :class:`TimeGridWarning`;
        ``t_end < dt`` is refused. A Courant number ``c_d dt / h_min`` above
        :data:`COURANT_WARN` gives a :class:`CourantWarning` (see :func:`courant_number`).
    beta, gamma : float
        The time element's W-moments (paper eqs 96-97). The default 0.5, 0.5 is
        the trapezoidal rule, unconditionally stable; the paper's 0.25, 0.5 is
        stable only for ``omega_max dt <= 4`` and is refused beyond that.
    solver : str
        ``"daqp"`` (default: the fastest exact backend we measured), ``"osqp"``,
        ``"lemke"`` (our pivoting solver), or any installed qpsolvers backend.
    tol : float
        Relative complementarity residual every step must reach, in ``(0, 1)``.
    solver_options : dict, optional
        Passed to the QP backend (e.g. OSQP's ``eps_abs``), overriding our defaults.
        A setting the backend does not know or refuses is a ``ValueError``
        before the first step (:func:`skfem_contact.lcp.check_options`).
    crosscheck : bool
        Also solve every step with a reference solver (Lemke; a QP backend for
        ``solver="lemke"``) and record the relative differences of the answer used
        (``res.crosscheck``) and of the backend's own answer (``res.crosscheck_backend``).
    jumps : bool
        Velocity jumps at impact (switch off only for comparison).
    impact : {"jumps", "redistribution"}
        The impact law. ``"jumps"`` (the paper's): the contact nodes keep
        their mass and their velocity jumps at impact, which loses energy in
        proportion to that mass (O(h)). ``"redistribution"``: the nodes that
        can carry a contact force have no mass (it is moved onto the body's
        other nodes, keeping total mass, centre of mass and inertia; see
        :mod:`skfem_contact.dynamics.impact`), no jump is needed and the trapezoidal
        rule keeps the energy, but for the work ``P g`` of a step in which a
        point closes from a gap ``g``. It needs the unconditionally stable
        ``beta, gamma`` and a deformable side in every contact; ``jumps`` has
        no effect with it.
    callback : callable, optional
        ``callback(state, report)`` after each step; return False to stop.
    fields_every : int, optional
        Record displacement, velocity and contact-force snapshots every this
        many steps (in ``res.fields``), for plots and ParaView export.
    checkpoint : path, optional
        Write the state and histories there every ``every`` steps and at the end,
        atomically; each write appends only the steps since the last one to a
        history file beside it (:mod:`skfem_contact.dynamics.checkpoint`). With
        ``resume=True`` an existing checkpoint is continued.
    progress : bool, optional
        A tqdm progress bar on stderr (steps, time, active check points); by
        default only when stderr is a terminal and not under pytest.
    search : {"broad", "all"}
        Contact search: skip contacts that cannot close within a step, or
        linearise every contact every step (for comparison). A skipped
        contact that the step's end state violates joins the step, which is
        done again (``res.info["redone_steps"]``).
    energy_guard : float or None
        Stop the run with a :class:`SimulationError` (``err.result`` holds the
        histories) once the total energy exceeds its initial value plus the
        work of the loads and of moving obstacles by more than
        ``energy_guard`` times the run's energy scale, the larger of the
        initial kinetic plus strain energy and the largest such work so far
        (so that a drop from rest is guarded too). The default 0.5 (a 50 %
        gain) is far above any gain of a sound run and catches a run that
        blows up while every value stays finite. None switches it off.
    initial_state : State, optional
        Continue from this state instead of the scene's initial one: a run's
        ``res.final_state``, or the state :func:`prepare` returns (possibly
        changed with ``dataclasses.replace``). The time goes on from its ``t``
        (and the step count from its ``step``) to ``t_end``, which must then be
        a whole number of steps later; its ``work`` carries the loads' work so
        far. It must be a state of this very scene: one of another (other
        shapes, or a scene whose bodies, contacts or obstacles differ) is a
        ``ValueError``. The initial fields of the bodies are not applied again,
        and a state is not checked for overlap (it is the run's own).

    Returns
    -------
    Result

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.model.meshes import bar
    >>> steel = sc.Material(E=0.206e12, nu=0.0, rho=0.785e4)
    >>> b1 = sc.ElasticBody(bar(0.08, 0.01, 4), steel, model="plane_stress",
    ...                     thickness=0.02, velocity=(0.01, 0.0))
    >>> b2 = sc.ElasticBody(bar(0.16, 0.01, 8, origin=(0.08, 0.0)), steel,
    ...                     model="plane_stress", thickness=0.02)
    >>> scene = sc.Scene([b1, b2], contacts=[sc.Contact(b1, b2, "right", "left")])
    >>> res = sc.simulate(scene, dt=2e-6, t_end=1e-4)
    >>> bool(38.0 < res.contact_force[5:12, 0].mean() < 42.0)
    True

    The same run in two halves, the second continuing from the first's end:

    >>> first = sc.simulate(scene, dt=2e-6, t_end=5e-5)
    >>> second = sc.simulate(scene, dt=2e-6, t_end=1e-4, initial_state=first.final_state)
    >>> round(second.t[0] * 1e6), bool(abs(second.com_velocity[-1] - res.com_velocity[-1]).max() < 1e-9)
    (50, True)
    """
    t0 = 0.0
    if initial_state is not None:
        if not isinstance(initial_state, State):
            raise ValueError(f"initial_state must be a State (res.final_state, or prepare()'s), "
                             f"got {type(initial_state)}")
        t0 = float(initial_state.t)
    n = _check_time_grid(dt, t_end - t0)
    if search not in ("broad", "all"):
        raise ValueError(f"search must be 'broad' or 'all', got {search!r}")
    _check_count("fields_every", fields_every)
    _check_count("every", every)
    if energy_guard is not None and not (isinstance(energy_guard, (int, float, np.number))
                                         and np.isfinite(energy_guard) and energy_guard > 0.0):
        raise ValueError(f"energy_guard must be a finite number > 0 or None, got {energy_guard!r}")
    stepper, state, geom = prepare(scene, dt, beta, gamma, solver, tol, crosscheck, jumps,
                                   solver_options, impact)
    settings = dict(solver=solver, tol=tol, crosscheck=crosscheck, jumps=jumps,
                    solver_options=solver_options, fields_every=fields_every, search=search,
                    energy_guard=energy_guard, impact=impact)
    if initial_state is not None:
        check_initial_state(initial_state, stepper.system)
        state = initial_state
        geom = linearize(stepper.system, state.X, state.theta, state.t, V=state.V, dt=dt)
        try:
            check_rows_finite(stepper.system, geom, "the contact rows of initial_state")
        except NonFiniteStep as err:
            raise ValueError(f"initial_state: {err}") from None
        settings["initial_state"] = initial_state       # a resumed run must start from it too
    n += state.step                                      # the step the run ends on
    stepper.info["t_end_requested"] = float(t_end)
    stepper.info["crosscheck_reference"] = stepper.crosscheck_reference if crosscheck else None
    rec = _Recorder(stepper.system, stepper.te, fields_every)
    store = None
    if checkpoint is not None:
        fp = ckpt.fingerprint(scene, stepper.info, settings, geom)
        store = ckpt.Checkpoint(checkpoint, fp)
    guard = None
    if resume and checkpoint is not None and os.path.exists(checkpoint):
        payload = store.read()
        state, rec.rows, rec.fields = payload["state"], payload["rows"], payload["fields"]
        rec.last = state
        guard = payload["guard"]
        geom = linearize(stepper.system, state.X, state.theta, state.t, V=state.V,
                         dt=stepper.te.dt)
    else:
        rec.add(state, None, geom, len(scene.contacts))
        guard = _EnergyGuard(energy_guard, rec.rows[0], stepper)
    bar = _Progress(n, progress, state.step)
    start = time.perf_counter()

    def save():
        store.write(state=state, rows=rec.rows, fields=rec.fields, guard=guard)
    try:
        steps = evolve(stepper, state, geom, search)
        for state, report, geom in islice(steps, max(n - state.step, 0)):
            rec.add(state, report, geom, len(scene.contacts))
            bar.update(state, report)
            guard.check(rec.rows[-1], report, state, stepper.behind_rows, stepper.open_targets,
                        rec.unseen_worst)
            if checkpoint is not None and state.step % every == 0:
                save()
            if callback is not None and callback(state, report) is False:
                break
    except SimulationError as err:
        err.result = rec.result(_info(stepper), time.perf_counter() - start, stepper.te)
        raise
    finally:
        bar.close()
    if checkpoint is not None:
        save()
    return rec.result(_info(stepper), time.perf_counter() - start, stepper.te)


def _info(stepper):
    stepper.info["operator_builds"] = stepper.operator_builds
    stepper.info["redone_steps"] = stepper.redone_steps
    stepper.info["geometry_resolves"] = stepper.geometry_resolves
    stepper.info["geometry_refused"] = stepper.geometry_refused
    stepper.info["behind_rows"] = stepper.behind_rows
    return stepper.info


class _EnergyGuard:
    """Stops a run whose energy grows beyond what its loads and obstacles supplied.

    The energy balance ``E(t) = E(0)`` holds for a sound run up to the
    scheme's error and the impacts' losses: ``E`` (the recorded total) already
    subtracts the work of the loads, loads in time included, and of moving
    obstacles (:attr:`State.work <skfem_contact.dynamics.step.State>`). The
    gain is measured against the run's energy scale: the initial kinetic plus
    strain energy, or the largest work so far, so that legitimate external
    work (a force pulse, a plane that pushes) raises the scale with it.
    """

    def __init__(self, factor, first, stepper):
        self.factor = factor
        self.E0 = first["kinetic"] + first["strain"] + first["potential"]
        # A scene at rest without loads has no scale: round-off motion sets one, the
        # kinetic energy of moving by 1e-8 of each body's size per step (10 times
        # the overlap at t = 0 that prepare accepts, 1e-9 of an element, resolved in one step)
        dt = stepper.te.dt
        still = sum(0.5 * b.mass_total * (1e-8 * b.size / dt) ** 2 for b in stepper.system.bodies)
        self.scale = max(first["kinetic"] + first["strain"], still)
        # (kept in checkpoints: plain numbers only, never the stepper)
        self.closing = 0.0      # J, the work of the forces' push-out so far (-closing_work)

    def check(self, row, report, state, behind=0, partial=False, unseen=None):
        """Raise ``SimulationError`` if the energy ``row`` records grew too much; ``behind``:
        the check points found behind a target's surface so far, ``partial``: whether some
        target surface is partial, ``unseen``: the recorder's deepest unseen penetration
        ``(relative depth, contact, t, depth)`` (all for the message)."""
        if self.factor is None:
            return
        # the work so far, loads' and obstacles': the largest |potential| reached
        self.scale = max(self.scale, abs(row["potential"]))
        self.closing -= row.get("closing_work", 0.0)
        E = row["kinetic"] + row["strain"] + row["potential"]
        gain = E - self.E0
        if gain > self.factor * self.scale:
            raise SimulationError(
                f"step {state.step} (t = {state.t:.6g} s): the total energy {E:.6g} J exceeds the "
                f"initial {self.E0:.6g} J (the work of the loads and of moving obstacles "
                f"included) by {gain:.6g} J, more than energy_guard = {self.factor:g} times the "
                f"energy scale {self.scale:.6g} J: the run is blowing up ({self._cause(behind, partial, unseen)}). "
                f"simulate(..., energy_guard=None) switches this guard off")

    def _cause(self, behind, partial=False, unseen=None):
        """What to check, most likely first: nodes of ``b`` the second pass left to the
        first, gone in unseen (their rows, once posed, push them out); check points that
        came in behind a partial surface (a row that starts deep inside is pushed out in
        one step, and its force does work). Judged on the step's start pose, such a point
        may not look deep there and keep its row: the push-out on a partial surface is
        named either way."""
        if unseen is not None and unseen[0] > UNSEEN_WARN:
            return (f"nodes of b that the second pass of contact {unseen[1]} leaves to the first "
                    f"went {unseen[3]:.3g} m into a's surface unseen by t = {unseen[2]:.6g} s "
                    f"(Result.unseen_penetration): the strain bends b between a's check points "
                    f"and pushes them out once posed; Contact(b, a) in the other order, matching "
                    f"meshes or a smaller strain may keep it smaller")
        if self.closing > 0.0 and (behind or partial):
            found = (f", and {behind} check point(s) were found behind a target's surface "
                     f"(SurfaceWarning)") if behind else ""
            return (f"the contact forces did {self.closing:.3g} J of work pushing out points "
                    f"that started inside a target{found}; on a partial surface points come in "
                    f"behind it through facets outside it: give the whole boundaries, "
                    f"surface_a=None and surface_b=None, where bodies turn")
        return "check the obstacles' g and grad, the loads, dt"


def _check_count(name, value):
    if value is not None and (int(value) != value or value < 1):
        raise ValueError(f"{name} must be a whole number >= 1, got {value!r}")


class _Progress:
    """A tqdm bar on stderr: steps, time reached, active check points.

    On by default only when stderr is a terminal and not under pytest. The
    last step is counted without a redraw, so that ``close`` writes the final
    line once (tqdm redraws on close with the run's overall rate).
    """

    def __init__(self, n, enabled, start=0):
        if enabled is None:
            enabled = sys.stderr.isatty() and "PYTEST_CURRENT_TEST" not in os.environ
        self.n, self.bar = n, None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=n, initial=start, unit="steps", file=sys.stderr, mininterval=0.5,
                            dynamic_ncols=True, leave=True)

    def update(self, state, report):
        if self.bar is None:
            return
        active = int(np.count_nonzero(report.P > 0)) if report.P.size else 0
        self.bar.set_postfix_str(f"t = {state.t:.5g} s, {active} active check points", refresh=False)
        if self.bar.n + 1 >= self.n:
            self.bar.n += 1          # the final line is close's
        else:
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()
