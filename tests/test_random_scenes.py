"""Property-based suite (issue 17): random small scenes must keep every invariant.

Scenes (``tests/scene_strategies.py``): 1-4 bodies, disks (``MeshTri.init_circle``),
blocks (``meshes.bar``), convex polygons, elastic or :class:`RigidBody`, plane
stress, plane strain or axisymmetric (balls and cylinders on the axis, moving
along z, against planes normal to z and each other); random speeds (1e-3.5 to
1e-2 of the wave speed), spins, body forces, off-centre tractions on a named
boundary, gravity, supports, and obstacles (``RigidPlane``, ``RigidDisk`` outside
or as a container, a curved ``ImplicitSurface``), some moving; whole-boundary
contacts (or the facets facing the target), one-way or two-way; 15-40 steps at
CFL 0.25-1; no overlap at t = 0. One kind in five is a "chain": a moving body knocks
a lighter one, at rest, into an obstacle close behind it.

Properties, each its own test with its own examples:

* **every skip is safe**: the same run with the skip turned off gives the same
  answer to ``SAME = 1e-9`` relative, both runs solving their LCPs to ``TIGHT = 1e-12``
  (at the default 1e-8, rank-deficient problems differed by up to 2.3e-7; where a
  scene's LCPs cannot be met at 1e-12, both run at the default and must agree to
  ``AT_TOL = 100`` times it, see :func:`skip_differences`), both with the end-state geometry re-solve off
  (``geometry_iterations=0``: the re-solve is triggered by a penetration above 1e-9 h,
  and where the two runs' round-off puts them on either side of that threshold, one
  re-solves and the other does not: 1e-7 to 1e-6 of the motion was seen, unrelated
  to the skip) (node displacements and velocities, global
  frame, against their largest magnitude in the run, or the scene's own scale if
  larger, see :func:`differences`; the contact impulse per contact is reported
  but not compared: between redundant two-way rows it is not unique): the rotation switch
  (``rotation="auto"`` against ``rotation=True`` on every body), the broad phase
  (``search="broad"`` against ``"all"``), the LCP skip (against a stepper that
  solves the force LCP on every linearised row every step) and the impulse skip
  (against a stepper that solves the impulse LCP on every closed set, with no
  resting shortcut and no round-off threshold). The library has no switch for
  the last two; :class:`NoLcpSkip` and :class:`NoImpulseSkip` are test hooks.
* **linear momentum** without obstacles, loads or supports: ``|p(t) - p(0)| <=
  1e-10 sum_b m_b max_t |v_b(t)|`` (``Result.com_velocity``; axisymmetric: along
  the axis, and the reported radial COM velocity must be zero).
* **angular momentum** about the origin without obstacles, loads or supports
  (plane scenes): ``L = sum_b m_b X_b x V_b + J_b omega_b + Phi_theta^T M Vdot_b``
  (the last term is the deformation's linear part: zero with a rotating frame,
  the whole spin without one). The gap rows are linearised once per step, so
  each step's force pair acts with the levers of ``t_i`` while the bodies move
  by ``v dt``; the bound is ``|L(t) - L(0)| <= dt v_max I + 1e-10 L_scale``, with
  ``I`` the total contact impulse of the run (sum over contacts and steps of
  ``dt sum P + sum S``) and ``v_max`` twice the largest node speed.
* **energy**: ``E(t) <= E(0) + 1e-3 E_scale`` where ``E`` is the library's
  total (kinetic + strain - work of the loads and of moving obstacles; the latter
  bounded independently by :func:`obstacle_work`, which enters the scale) and
  ``E_scale`` the largest of the largest
  kinetic + strain energy reached, the largest ``|work|`` and ``m v_ref^2 / 2``.
* **penetration**, measured independently of the library's rows, from the
  deformed node positions: a check point of ``Contact(a, b)`` inside the
  deformed (convex) target or the obstacle, and the library's own
  ``Result.penetration``, each ``<= PEN_EXACT h + ROT v_max dt`` with
  ``h`` the shortest facet of the scene, ``v_max`` the largest node speed:
  ``1e-9 h`` where the linearised gap is exact, plus ``2e-2 v_max dt``
  (the hard-case suite's bound) for rotation, sliding over nodes and corners.
  With CFL <= 1 and speeds <= 1e-2 c this is at most ``2e-4 h``.
* **no NaN** (and no failed run), on harsher scenes (CFL up to 4, speeds up
  to 5e-2 c).

Profiles (a hypothesis ``settings`` object, not loaded globally; derandomized,
so every run draws the same examples):

* ``ci`` (default): 35 examples per test, 315 in all;
* ``long``: 1112 per test, 10^4 in all::

      SKFEM_CONTACT_PROFILE=long OMP_NUM_THREADS=1 python -m pytest -q tests/test_random_scenes.py

* ``SKFEM_CONTACT_EXAMPLES=N`` sets N examples per test in either profile.

Measured on 2 shared cores (load ~3), generation only (no failure to shrink): on the
library of 5e95501 0.12 s per example (10^4 in 22 min); on 13fd7a7 (end-state re-solve)
0.29 s per example, so the ci profile takes about 90 s. A failing property costs more:
hypothesis then shrinks it to a minimal scene (minutes per failing test).

A falsifying example is printed as a ``SceneSpec(...)``; paste it into
``scene_strategies.build`` to replay it.
"""
import importlib
import inspect
import os
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skfem_contact as sc
from skfem_contact.errors import LCPError
from skfem_contact.lcp import solve_lcp
from skfem_contact.lcp.core import make_solution
from skfem_contact.dynamics.step import StepReport, Stepper
from skfem_contact.dynamics.system import body_fields, speed_bounds

from conftest import ENERGY_RISE, PEN_EXACT, ROT
from scene_strategies import BodySpec, SceneSpec, build, scenes

SAME = 1e-9
TIGHT = 1e-12       # the LCP tolerance of the skip comparisons
AT_TOL = 100        # their bound, in units of the default tol, where TIGHT cannot be met
TWIN = 10           # a skip may move the motion by this many round-off spreads (roundoff_spread)
MOMENTUM = 1e-10

_PER_TEST = {"ci": 35, "long": 1112}
_PROFILE = os.environ.get("SKFEM_CONTACT_PROFILE", "ci")
if _PROFILE not in _PER_TEST:
    raise ValueError(f"SKFEM_CONTACT_PROFILE must be one of {sorted(_PER_TEST)}, got {_PROFILE!r}")
PROFILE = settings(
    max_examples=int(os.environ.get("SKFEM_CONTACT_EXAMPLES", _PER_TEST[_PROFILE])),
    derandomize=True, database=None, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much])

_SIMULATE = importlib.import_module("skfem_contact.dynamics.simulate")
DEFAULT_TOL = inspect.signature(sc.simulate).parameters["tol"].default


# ------------------------------------------------------------------ test hooks
class VerifiedLcp(Stepper):
    """The hooks' larger LCPs, with a verified answer where no solver reaches ``tol``.

    The hooks pose LCPs the library never poses: every far-open row in the force LCP,
    every round-off approach in the impulse LCP. Some are degenerate: rows that differ
    by round-off on one rigid body (rank one), far-open rows 1e12 times the touching
    rows' ``q``, which the QP backends' absolute tolerances then drown. Where the
    backends and Lemke fail, this solves the rows with ``q <= 0``, adds every row the
    answer leaves overlapping, and repeats; the answer, padded with zeros, is accepted
    only if it passes the whole problem's own check (:func:`make_solution`, the same
    residual and ``tol``). For a symmetric PSD ``M`` every solution has the same
    ``D^T z``, so the motion of a verified answer is the motion of any solution.
    """

    def _lcp(self, M, q, report, solver=None, slack=0.0):
        # the exact answer first, on every row, then on the closing rows (verified);
        # only then the library's round-off relaxation, which moves the answer by O(slack)
        try:
            return super()._lcp(M, q, report, solver)
        except LCPError:
            sol = self._reduced(np.asarray(M, float), np.asarray(q, float))
            if sol is None:
                return super()._lcp(M, q, report, solver, slack=slack)
            return sol

    def _reduced(self, M, q):
        rows = q <= 0.0
        for _ in range(q.size):
            z = np.zeros(q.size)
            idx = np.flatnonzero(rows)
            if idx.size:
                try:
                    z[idx] = solve_lcp(M[np.ix_(idx, idx)], q[idx], solver=self.solver,
                                       tol=self.tol).z
                except LCPError:
                    return None
            sol = make_solution(M, q, z, self.tol, "verified")
            if sol.found:
                return sol
            short = (sol.w < 0.0) & ~rows
            if not short.any():
                return None
            rows |= short
        return None


class NoLcpSkip(VerifiedLcp):
    """The force LCP on every linearised row, every step (the library skips the
    LCP when no row is predicted to close, and leaves far-open rows out of it)."""

    def step(self, state, geom):
        if geom.size == 0:
            return super().step(state, geom)
        te, sysm = self.te, self.system
        dt = te.dt
        FV, FG = self.step_loads(state)        # the library's loads (turned at mid-step)
        V3, U3 = self.predictor(state, FV, FG)
        report = StepReport(P=np.zeros(geom.size), S=np.zeros(geom.size),
                            contact_of_row=geom.contact_of_row, check=geom.check)
        G3p = geom.DG @ U3 + geom.D @ V3 + geom.G0 + geom.rate * dt
        G_start = geom.D @ state.V + geom.G0
        # as the library's step: a round-off overlap on a row nothing can move is touching
        touching = np.clip(G_start, 0.0, self.penetration_tol)
        touching[(np.diff(geom.D.indptr) > 0) | geom.DG.any(axis=1)] = 0.0
        G3p, G_start = G3p - touching, G_start - touching
        r = -(2.0 / dt) * np.minimum(G_start, 0.0) - (geom.DG @ state.Udot + geom.D @ state.Vdot
                                                       + geom.rate)
        report.speed_scale = float(speed_bounds(sysm, state).max(initial=0.0))
        ops = self.operators(geom.D, geom.DG)
        P, S = self._closed_set(ops, G3p, r, report)
        V3 = V3 - ops.W @ P
        Vdot_p, Udot_p = state.Vdot, state.Udot
        if S.any():
            V3 = V3 - ops.jump_displacement(S)
            Vdot_p, Udot_p = state.Vdot - ops.Y @ S, state.Udot - ops.M0iDGt @ S
            report.jumped = True
        U3 = U3 - ops.M0iDGt @ (dt * S + 0.5 * dt**2 * P)
        report.P[:], report.S[:], report.lcp_solved = P, S, True
        # what the library's step also reports, where it does (its driver may read them)
        report.U3 = U3
        if geom.rate.any():
            report.obstacle_work = float((dt * P + S) @ np.maximum(geom.rate, 0.0))
        return self._advance(state, V3, U3, Vdot_p, Udot_p, FV, FG), report


class NoImpulseSkip(VerifiedLcp):
    """The impulse LCP on every closed set (the library skips it when nothing
    approaches, and zeroes impulses below 1e-10 of the step's speed scale)."""

    #: steps whose impulse LCP no solver could answer, whose approach speeds were all
    #: round-off (below 1e-9 of the speed scale): the library's own answer is taken
    unsolvable_roundoff = 0

    def _solve_S(self, ops, r, closed, P, report, solver):
        S = np.zeros(r.size)
        if closed.any():
            idx = np.flatnonzero(closed)
            try:
                S[closed] = self._lcp(ops.jump_block(idx), r[idx], report, solver).z
            except LCPError:
                # every approach is round-off: an LCP on such data has no meaningful
                # answer, and the library's threshold (1e-10) decides; a real approach raises
                if -r[idx].min() > 1e-9 * report.speed_scale:
                    raise
                type(self).unsolvable_roundoff += 1
                return super()._solve_S(ops, r, closed, P, report, solver)
        return S


# ------------------------------------------------------------------ runs
@dataclass
class Run:
    built: object
    res: sc.Result
    system: object
    states: list            # index 0: t = 0


def run(built, search="broad", stepper=Stepper, geometry_iterations=None, tol=None, ulp=False):
    """Simulate ``built`` with ``stepper`` (patched into the driver), keeping every state.

    ``geometry_iterations`` (default: the library's) bounds the end-state re-solves.
    With them off (``0``, the skip comparisons) an impact step can end overlapping, and
    the next step's push-out then does work: that is what the re-solve is for, and the
    energy guard is off in such runs (both runs of a comparison alike; the energy test
    runs the library's defaults).
    """
    log = {"states": []}

    class Recording(stepper):
        def step(self, state, geom):
            if not log["states"]:          # the initial state; the driver may redo a step
                log["states"].append(state)
                log["system"] = self.system
            return super().step(state, geom)

    if geometry_iterations is not None:
        Recording.geometry_iterations = geometry_iterations

    def accepted(state, report):
        log["states"].append(state)

    original = _SIMULATE.Stepper
    _SIMULATE.Stepper = Recording
    try:
        dt = built.dt * (1.0 + 2.0**-50) if ulp else built.dt     # the round-off twin
        res = sc.simulate(built.scene, dt=dt, t_end=built.steps * dt, search=search,
                          callback=accepted, impact=built.impact, **({} if tol is None else {"tol": tol}),
                          **({"energy_guard": None} if geometry_iterations == 0 else {}))
    finally:
        _SIMULATE.Stepper = original
    assert len(log["states"]) == built.steps + 1
    return Run(built, res, log["system"], log["states"])


def reference(built, stepper, tol=None):
    """The run with a skip turned off, through a test hook (:class:`VerifiedLcp`)."""
    return run(built, stepper=stepper, geometry_iterations=0, tol=tol)


def node_fields(r):
    """(steps + 1, 2, 2, n_nodes_total): global displacement and velocity of every node."""
    out = []
    for s in r.states:
        parts = [body_fields(r.system, i, s) for i in range(len(r.system.bodies))]
        out.append(np.stack([np.hstack([p[0] for p in parts]), np.hstack([p[1] for p in parts])]))
    return np.array(out)


def contact_impulses(r):
    """(steps + 1, n_contacts) N s: ``dt sum P + sum S`` of each contact in each step."""
    return r.built.dt * r.res.contact_force + r.res.impulse


def _rel(a, b, floor):
    scale = max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0), floor)
    return float(np.abs(a - b).max(initial=0.0) / scale)


def differences(a, b):
    """Largest differences of two runs of one scene, relative to the larger of the largest
    value reached and the scene's own scale (``v_ref``, the distance ``v_ref`` covers in
    the run, the impulse per step that changes the total momentum by ``m v_ref`` over the
    run), so that round-off motion of bodies at rest does not count as a difference."""
    fa, fb = node_fields(a), node_fields(b)
    built = a.built
    v, T = built.v_ref, built.steps * built.dt
    m = sum(body.mass_total for body in built.scene.bodies)
    return dict(displacement=_rel(fa[:, 0], fb[:, 0], v * T), velocity=_rel(fa[:, 1], fb[:, 1], v),
                contact=_rel(contact_impulses(a), contact_impulses(b), m * v / built.steps))


def same(d, bound=SAME):
    """The motion is unique; the split of the force among redundant rows (two-way
    contacts) is not, so ``contact`` is reported but not required to agree."""
    return d["displacement"] <= bound and d["velocity"] <= bound


def skip_differences(a, b):
    """``(differences, bound)`` of two runs of a skip comparison, ``a(tol)`` and ``b(tol)``.

    An LCP answer is accepted at a relative residual ``tol`` (1e-8 by default), and
    where the polish cannot make it exact (rank-deficient rows: rigid bodies, two-way
    pairs) two runs that pose the same problem with other rows can differ by ~10 tol:
    1e-9 to 2.3e-7 of the motion in 26 of 2224 examples of the long profile. So both
    runs solve to ``TIGHT``; those 26 then agreed to 5e-12 but for two scenes whose
    LCPs no solver meets at 1e-12. Where a run cannot, or meets one only relaxed
    (``res.stats["relaxed_lcps"]``), both are run again at the library's default and
    compared to ``AT_TOL`` times it (a loosened bound).

    Where the two differ by more than the bound, the scene's own sensitivity to
    round-off decides: :func:`roundoff_spread` runs ``a`` again with its initial
    step moved by ~1 ulp, and the skip passes if it moves the answer by
    no more than ``TWIN`` times that spread (a loosened bound, see there).
    """
    try:
        ra, rb = a(TIGHT), b(TIGHT)
        tol, bound = TIGHT, SAME
        # an LCP met only relaxed (by the accepted overlap) was not met at TIGHT: its
        # answer moves by O(overlap), 7e-7 of the motion in a 10^4-profile scene
        if ra.res.stats["relaxed_lcps"] or rb.res.stats["relaxed_lcps"]:
            ra = None
    except sc.SimulationError as err:
        if "LCP solution" not in str(err):
            raise
        ra = None
    if ra is None:
        ra, rb = a(None), b(None)
        tol, bound = None, AT_TOL * DEFAULT_TOL
    d = differences(ra, rb)
    if same(d, bound):
        return d, bound
    try:
        return d, max(bound, TWIN * roundoff_spread(a, ra, tol))
    except sc.SimulationError as err:
        # the 1-ulp twin's LCPs cannot be met at TIGHT either (10^4 profile: residual
        # 2.7e-12): judge the pair, and the twin, at the default tolerance
        if tol is None or "LCP solution" not in str(err):
            raise
    ra, rb = a(None), b(None)
    d, bound = differences(ra, rb), AT_TOL * DEFAULT_TOL
    if same(d, bound):
        return d, bound
    return d, max(bound, TWIN * roundoff_spread(a, ra, None))


def roundoff_spread(a, ra, tol):
    """How far ~1 ulp of the input moves the motion of run ``ra``: ``a`` run again with
    its step ``dt`` times ``1 + 2^-50`` (the one input every scene has).

    Two-way contact meeting node on node poses LCPs whose rows are near duplicates
    (condition numbers of 1e9 to 1e16 were seen). Their solution is unique, but the
    split between the rows is set by round-off, and the two rows act on different
    nodes, so the next steps' motion depends on that split: a 1e-16 change of the
    Delassus matrix (the unit responses computed in another order, because the
    skip-off run touched a DOF one step earlier) moved a 3-disk scene's velocities by
    2.1e-9 in 15 steps, and so did this twin. Such a scene's motion is determined
    only to this spread, by any method; a skip is safe if it moves it no more.
    """
    d = differences(ra, a(tol, ulp=True))
    return max(d["displacement"], d["velocity"])


def v_max(r):
    """Largest node speed of the run (and of the obstacles), m/s."""
    v = np.linalg.norm(node_fields(r)[:, 1], axis=1).max()
    obs = [np.linalg.norm(d["velocity"]) for _, d in r.built.obstacles]
    return float(max([v] + obs))


# ------------------------------------------------------------------ geometry
def _boundary_loop(body, pos):
    """Boundary facets of ``body`` as (2, f) start and end points with outward normals,
    for its deformed node positions ``pos`` (2, n); the bodies are convex."""
    f = body.mesh.facets[:, body.mesh.boundary_facets()]
    A, B = pos[:, f[0]], pos[:, f[1]]
    t = B - A
    n = np.array([t[1], -t[0]]) / np.linalg.norm(t, axis=0)
    centre = pos.mean(axis=1)
    n = np.where(np.sum(n * (0.5 * (A + B) - centre[:, None]), axis=0) < 0.0, -n, n)
    return A, n


def _depth_in_convex(P, A, n):
    """Depth of points ``P`` (2, m) inside the convex polygon of facets ``(A, n)``; <= 0 outside."""
    return np.min(np.einsum("kf,kmf->mf", n, A[:, None, :] - P[:, :, None]), axis=1)


def _depth_in_obstacle(P, desc, t):
    x = P - (desc["velocity"] * t)[:, None]
    if desc["kind"] == "plane":
        return desc["normal"] @ (desc["point"][:, None] - x)
    if desc["kind"] == "disk":
        return desc["radius"] - np.linalg.norm(x - desc["center"][:, None], axis=0)
    if desc["kind"] == "container":
        return np.linalg.norm(x - desc["center"][:, None], axis=0) - desc["radius"]
    return desc["g"](x) / np.linalg.norm(desc["grad"](x), axis=0)


def geometric_penetration(r):
    """Largest depth of a check point inside its target over the run, m (from node positions)."""
    scene, system = r.built.scene, r.system
    obstacle_desc = {id(o): d for o, d in r.built.obstacles}
    worst = 0.0
    for s in r.states:
        pos = [b.mesh.p + body_fields(system, i, s)[0] for i, b in enumerate(scene.bodies)]
        for c in scene.contacts:
            P = pos[scene.index(c.a)][:, c.check_vertices]
            if c.elastic_target:
                ib = scene.index(c.b)
                depth = _depth_in_convex(P, *_boundary_loop(c.b, pos[ib]))
            else:
                depth = _depth_in_obstacle(P, obstacle_desc[id(c.b)], s.t)
            worst = max(worst, float(depth.max(initial=0.0)))
    return worst


def pen_bound(r):
    return PEN_EXACT * r.built.h + ROT * v_max(r) * r.built.dt


# ------------------------------------------------------------------ skips
@PROFILE
@given(scenes(kind="any"))
def test_broad_phase_is_safe(spec):
    assert_broad_phase_is_safe(build(spec))


def assert_broad_phase_is_safe(built):
    """The broad phase's run against every contact linearised every step (shared with the
    3D suite, as are the two checks below)."""
    d, bound = skip_differences(lambda tol, ulp=False: run(built, search="broad", geometry_iterations=0,
                                                           tol=tol, ulp=ulp),
                                lambda tol: run(built, search="all", geometry_iterations=0, tol=tol))
    assert same(d, bound), d


@PROFILE
@given(st.sampled_from(["collinear", "collinear", "plane"]).flatmap(lambda k: scenes(kind=k)))
def test_rotation_switch_is_safe(spec):
    assert_rotation_switch_is_safe(build(spec), build(spec, rotation=True))


def assert_rotation_switch_is_safe(built, rotating):
    """``built`` (its rotation switches as drawn) against ``rotating`` (every body's on)."""
    d, bound = skip_differences(lambda tol, ulp=False: run(built, geometry_iterations=0, tol=tol,
                                                           ulp=ulp),
                                lambda tol: run(rotating, geometry_iterations=0, tol=tol))
    assert same(d, bound), d


@pytest.mark.parametrize("hook", [NoLcpSkip, NoImpulseSkip], ids=["lcp", "impulse"])
@PROFILE
@given(spec=scenes(kind="any"))
def test_lcp_and_impulse_skips_are_safe(hook, spec):
    assert_skip_is_safe(build(spec), hook)


def assert_skip_is_safe(built, hook):
    """The library's run against the one with the skip ``hook`` turns off."""
    d, bound = skip_differences(lambda tol, ulp=False: run(built, geometry_iterations=0, tol=tol, ulp=ulp),
                                lambda tol: reference(built, hook, tol=tol))
    assert same(d, bound), d


# ------------------------------------------------------------------ invariants
def _masses(r):
    return np.array([b.mass_total for b in r.built.scene.bodies])


@PROFILE
@given(scenes(kind="free"))
def test_linear_momentum_is_conserved(spec):
    r = run(build(spec))
    m = _masses(r)
    axi = spec.model == "axisymmetric"
    v = r.res.com_velocity[:, :, 1:] if axi else r.res.com_velocity    # the axis only
    p = np.einsum("b,tbk->tk", m, v)
    scale = float(m @ np.linalg.norm(v, axis=2).max(axis=0))
    assert np.abs(p - p[0]).max() <= MOMENTUM * scale, np.abs(p - p[0]).max() / scale
    if axi:     # a body of revolution has no radial momentum: its COM stays on the axis
        vr = np.abs(r.res.com_velocity[:, :, 0]).max()
        assert vr <= MOMENTUM * scale / m.sum(), ("radial COM velocity reported", vr * m.sum() / scale)


def angular_momentum(r):
    """(steps + 1,) linearised angular momentum about the origin, kg m^2/s."""
    scene, system = r.built.scene, r.system
    m = _masses(r)
    X, V = r.res.com_position, r.res.com_velocity
    L = np.einsum("b,tb->t", m, X[:, :, 0] * V[:, :, 1] - X[:, :, 1] * V[:, :, 0])
    for i, b in enumerate(scene.bodies):
        J = b.rigid_mass(("theta",))[0, 0]
        L = L + J * r.res.angular_velocity[:, i]
        if b.free_dofs.size:       # the dynamics' own mass (redistribution moves it off the contact)
            phi = system.body_M[i] @ b.rigid_modes(("theta",))[:, 0]
            L = L + np.array([phi @ s.Vdot[system.vslice(i)] for s in r.states])
    return L


@PROFILE
@given(scenes(kind="free_plane"))
def test_angular_momentum_drifts_at_most_first_order(spec):
    r = run(build(spec))
    L = angular_momentum(r)
    impulse = contact_impulses(r).sum()
    m = _masses(r)
    scale = float((m * np.linalg.norm(r.res.com_position, axis=2).max(axis=0)
                   * np.linalg.norm(r.res.com_velocity, axis=2).max(axis=0)).sum())
    bound = r.built.dt * 2.0 * v_max(r) * impulse + MOMENTUM * scale
    drift = np.abs(L - L[0]).max()
    assert drift <= bound, dict(drift=drift, bound=bound, ratio=drift / (bound or 1e-300))


def obstacle_work(r):
    """(steps + 1,) J: work done on the bodies by moving obstacles up to each step (the
    library's energy counts only the loads' work). A constant-velocity obstacle does
    ``v_o . (integral of the force)``: exact for a plane (``(n . v_o) I``), bounded by
    ``|v_o| I`` for a curved one, ``I`` the contact's impulse."""
    scene = r.built.scene
    desc = {id(o): d for o, d in r.built.obstacles}
    imp = contact_impulses(r)
    W = np.zeros(imp.shape[0])
    for k, c in enumerate(scene.contacts):
        d = None if c.elastic_target else desc[id(c.b)]
        if d is None or not np.any(d["velocity"]):
            continue
        rate = d["normal"] @ d["velocity"] if d["kind"] == "plane" else np.linalg.norm(d["velocity"])
        W += np.cumsum(imp[:, k]) * rate
    return W


def energy_scale(r):
    """The larger of the largest kinetic + strain energy reached, the largest |work| and
    (a floor, for scenes at rest where all of them are round-off) ``m v_ref^2 / 2``, J."""
    E = r.res.energy
    floor = 0.5 * _masses(r).sum() * r.built.v_ref**2
    return max((E["kinetic"] + E["strain"]).max(), np.abs(E["potential"]).max(),
               np.abs(obstacle_work(r)).max(), floor)


@PROFILE
@given(scenes(kind="any"))
def test_energy_never_rises(spec):
    assert_energy_never_rises(run(build(spec)))


def assert_energy_never_rises(r):
    """``E(t) <= E(0) + ENERGY_RISE E_scale`` (shared with the 3D suite)."""
    E = r.res.energy
    scale = energy_scale(r)
    # the library's total counts the obstacles' work (their forces' exactly, an impulse's
    # S . rate): subtracting this bound as well would count it twice
    rise = (E["total"] - E["total"][0]).max()
    assert rise <= ENERGY_RISE * scale, rise / scale


@PROFILE
@given(scenes(kind="any"))
def test_penetration_is_bounded(spec):
    r = run(build(spec))
    assert_penetration_is_bounded(r, geometric_penetration(r))


def assert_penetration_is_bounded(r, measured):
    """The ``measured`` depth (m, from the deformed nodes) and the library's own within
    :func:`pen_bound` (shared with the 3D suite)."""
    bound = pen_bound(r)
    assert measured <= bound, dict(measured_over_h=measured / r.built.h, bound_over_h=bound / r.built.h)
    reported = r.res.penetration.max()
    assert reported <= bound, dict(reported_over_h=reported / r.built.h, bound_over_h=bound / r.built.h)


#: What the energy guard says when check points came in behind a target's surface
#: (:func:`test_a_blow_up_from_points_come_in_behind_names_its_cause`).
BEHIND_CAUSE = "come in behind it through facets outside it"


@PROFILE
@given(scenes(kind="any", harsh=True))
def test_no_nan(spec):
    """Every history finite, or the run stopped by the energy guard for check points that
    came in behind a partial contact surface, with that cause named: a harsh scene of the
    10^4 profile (a coarse disk spun by a traction on a partial surface) does that, and a
    stop with the cause named is the library's answer there, not a NaN."""
    try:
        r = run(build(spec))
    except sc.SimulationError as err:
        if spec.whole or BEHIND_CAUSE not in str(err):
            raise
        return
    assert_finite(r)


def test_a_blow_up_from_points_come_in_behind_names_its_cause():
    """The harsh scene the 10^4 profile drew: an octagonal disk spun at 70 rad/s by a
    traction on half its boundary, its check points the half facing a free rigid block.
    Its check arc turns away, other nodes come in behind the block's face unseen, and a
    check point 4.7 mm inside is pushed out in one step (3.3 J, more than the run's
    kinetic energy). The energy guard stops it and names that cause and the remedy;
    with whole boundaries the same scene runs with its energy bounded."""
    disk = BodySpec(shape="disk", rigid=False, size=1.0, aspect=1.0, refine=1, E=1e7, nu=0.0,
                    rho=1000.0, traction=("half", (1.0, 0.0)))
    block = BodySpec(shape="block", rigid=True, size=1.0, aspect=0.25, refine=1, E=1e7, nu=0.0,
                     rho=1000.0)
    spec = SceneSpec(bodies=(disk, block), obstacles=(), model="plane_stress", direction=0.0,
                     length=0.05, mach=0.03162277660168379, cfl=4.0, steps=15,
                     gravity=(0.0, 0.0), two_way=False, whole=False, impact="jumps", passes=1)
    # judged on the step's start pose, no point is deep behind the face there (no
    # SurfaceWarning since then); the push-out stops the run all the same, named
    with pytest.raises(sc.SimulationError) as err:
        run(build(spec))
    assert BEHIND_CAUSE in str(err.value) and "surface_a=None" in str(err.value)
    r = run(build(SceneSpec(**{**spec.__dict__, "whole": True})))
    assert_finite(r)
    assert_energy_never_rises(r)


def assert_finite(r):
    """Every history and state finite (shared with the 3D suite)."""
    res = r.res
    arrays = [res.t, res.contact_force, res.impulse, res.com_position, res.com_velocity,
              res.rotation, res.angular_velocity, res.penetration, res.residual,
              *res.energy.values()]
    assert all(np.all(np.isfinite(a)) for a in arrays)
    assert all(np.all(np.isfinite(s.V)) and np.all(np.isfinite(s.Udot)) for s in r.states)


# ------------------------------------------------------------------ the 10^4 profile's two impulse-skip scenes
def _three_disks(middle, cfl, mach):
    """Three plane-stress disks in a row, two-way contact, the middle one driven."""
    rest = BodySpec(shape="disk", nu=0.0)
    return SceneSpec(bodies=(rest, middle, rest), obstacles=(), model="plane_stress", direction=0.0,
                     length=0.05, mach=mach, cfl=cfl, steps=15, gravity=None, two_way=True,
                     whole=False, passes=1)


def test_impulse_floor_follows_the_lcp_tolerance():
    """An approach of 3e-12 of the speed scale, left by LCPs solved to 1e-12, was
    skipped by a fixed floor of 1e-10 and resolved by the skip-off reference: 1e-8 of
    the velocity apart (10^4 profile). The floor is now ``min(1e-10, tol / 100)``.

    The mirror pair's split is set by round-off (1.7e-8 of its force between 1-ulp twins).
    Since the middle disk's traction is turned at mid-step (a change of 8.5e-12 of the
    motion) that split feeds into the motion from step 13, and the scene's own 1-ulp
    spread rose from 5.5e-12 to 2.8e-9; the skip-off reference differs by just that
    (2.797e-9). A coin flip of these very numbers: the traction 1e-9 larger gives a spread
    of 9e-12 again. So the bound is twice the spread, which is pinned; the fixed floor of
    1e-10 still fails it (1.19e-8, spread 1.9e-9)."""
    spec = _three_disks(BodySpec(shape="disk", nu=0.0, velocity=(1.0, 0.0),
                                 traction=("half", (1e-6, 0.0))), cfl=0.5, mach=1e-3)
    built = build(spec)
    lib = run(built, geometry_iterations=0, tol=TIGHT)
    d = differences(lib, reference(built, NoImpulseSkip, tol=TIGHT))
    spread = roundoff_spread(lambda tol, ulp=False: run(built, geometry_iterations=0, tol=tol,
                                                        ulp=ulp), lib, TIGHT)
    assert spread <= 4e-9                                  # measured 2.8e-9
    assert same(d, max(SAME, 2.0 * spread)), (d, spread)


def test_redundant_rows_take_one_split():
    """Node-on-node two-way contact as the raw explicit pair (each row twice, as the 10^4
    profile drew it before the default dropped the duplicates). The split of the force
    between a row and its twin was each solver's own, and once the disks deformed it
    moved the motion: the impulse-skip and LCP-skip references differed from the
    library by 2.1e-9 and 1.2e-8 of the velocity, and the 1-ulp twin by 2.1e-9. With
    the least-norm split (``lcp/split.py``) every run takes one answer."""
    spec = _three_disks(BodySpec(shape="disk", nu=0.0, body_force=(0.5390625, 0.0625),
                                 traction=("half", (1.5329584461070972e-08, 0.0))),
                        cfl=0.25, mach=1e-2)
    built = build(spec)
    lib = run(built, geometry_iterations=0, tol=TIGHT)
    for hook in (NoImpulseSkip, NoLcpSkip):
        d = differences(lib, reference(built, hook, tol=TIGHT))
        assert same(d), (hook.__name__, d)
    spread = roundoff_spread(lambda tol, ulp=False: run(built, geometry_iterations=0, tol=tol,
                                                        ulp=ulp), lib, TIGHT)
    assert spread <= SAME


def test_a_point_behind_is_judged_on_the_start_pose():
    """The 10^4 profile's pentagon and disk on partial surfaces (drawn after the material
    strategy changed): judged on the end state's rows moved back, a point that the step
    took across the end of the disk's surface looked deep behind it and lost its row under
    ``search="all"``, 1.5e-4 m inside (6e-3 h) and 2.6 % of the motion from the broad
    phase's run, whose redone step judged it on the start pose's rows and kept it. Now both
    judge on the start pose: the two searches agree, and nothing penetrates."""
    pentagon = BodySpec(shape="polygon", rigid=False, size=1.0, aspect=1.0, refine=1,
                        corners=tuple(0.4 * np.pi * np.arange(5)), E=1e7, nu=0.0, rho=1000.0,
                        traction=("surface", (0.0, -1.0)))
    disk = BodySpec(shape="disk", rigid=False, size=1.0, aspect=1.0, refine=1, E=1e7, nu=0.0,
                    rho=1000.0, traction=("half", (-1.0, 0.0)))
    spec = SceneSpec(bodies=(pentagon, disk), obstacles=(), model="plane_stress", direction=0.0,
                     length=0.05, mach=0.01, cfl=0.25, steps=15, gravity=None, two_way=False,
                     whole=False, impact="redistribution", passes=1)
    built = build(spec)
    assert_broad_phase_is_safe(built)
    r = run(built, search="all")
    assert r.res.contact_force.max() > 0.0
    assert_penetration_is_bounded(r, geometric_penetration(r))       # main: 6e-3 h inside
