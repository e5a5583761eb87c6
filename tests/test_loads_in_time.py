"""Loads and motions that vary in time (issue 16, item 2).

References, each independent of the code under test:

* a clamped one-element body (a 4-DOF spring-mass) under a traction ``p sin(W t)``:
  the textbook Newmark average-acceleration recurrence on its own K, M and load
  (the discrete scheme's exact answer, to round-off), and the modal solution of
  ``M u'' + K u = f sin(W t)`` (the continuous one, whose error must fall as
  ``dt^2``);
* the weighted residual of the time element written out with an explicit weight
  ``W(xi) = 1 + 5 xi^2`` (the paper's ``beta = 1/4, gamma = 1/2``) and integrated
  numerically: one step under a load quadratic in time;
* the energy balance ``kinetic + strain = initial + external work``, the work summed
  by the trapezoidal rule from the recorded nodal fields and the load (a force
  pulse) or the contact force and the plane's exact velocity (a pushing plane);
* momentum: the impulse of the load or of the plane against ``m dv``.
"""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import eigh

import skfem_contact as sc
from skfem_contact.dynamics.timestep import TimeElement
from skfem_contact.model.meshes import bar

MAT = sc.Material(E=1e6, nu=0.3, rho=1000.0)
P, OMEGA = 1e3, 2.0 * np.pi * 5.0        # traction amplitude (Pa), load frequency (rad/s)


def _spring_mass(load=None, **kw):
    """A unit square of one Q1 element, clamped on the left, pulled on the right."""
    load = load or (lambda t: (P * np.sin(OMEGA * t), 0.0))
    return sc.ElasticBody(bar(1.0, 1.0, 1, 1), MAT, model="plane_stress", supports={"left": "xy"},
                          tractions={"right": load}, **kw)


def _unit_load(body):
    """The free-DOF load vector of a unit traction along x on the right face (assembled
    here, not taken from the body's time loads)."""
    from skfem import FacetBasis, asm
    from skfem_contact.model.bodies import boundary_facets
    fb = FacetBasis(body.mesh, body.basis.elem, facets=boundary_facets(body.mesh, "right"))
    return asm(body.kinematics.load(np.array([1.0, 0.0])), fb)[body.free_dofs]


def _run(body, dt, t_end, **kw):
    V = [np.zeros(body.free_dofs.size)]
    sc.simulate(sc.Scene([body]), dt=dt, t_end=t_end,
                callback=lambda s, r: V.append(s.V.copy()), **kw)
    return np.array(V)


def _newmark(K, M, f, dt, n):
    """Average-acceleration Newmark from rest, equilibrium at every step's end."""
    u, v = np.zeros(K.shape[0]), np.zeros(K.shape[0])
    a = np.linalg.solve(M, f(0.0) - K @ u)
    out = [u]
    A = M + 0.25 * dt**2 * K
    for k in range(1, n + 1):
        a_new = np.linalg.solve(A, f(k * dt) - K @ (u + dt * v + 0.25 * dt**2 * a))
        u, v, a = u + dt * v + 0.25 * dt**2 * (a + a_new), v + 0.5 * dt * (a + a_new), a_new
        out.append(u)
    return np.array(out)


def _modal(K, M, b, t):
    """Exact ``u(t)`` of ``M u'' + K u = b P sin(W t)`` from rest (no resonance)."""
    lam, Phi = eigh(K, M)
    w = np.sqrt(lam)
    fk = Phi.T @ (P * b)
    q = fk[:, None] / (lam[:, None] - OMEGA**2) * (np.sin(OMEGA * t)[None]
                                                   - (OMEGA / w)[:, None] * np.sin(np.outer(w, t)))
    return (Phi @ q).T


def test_forced_vibration_is_the_newmark_recurrence_to_round_off():
    body = _spring_mass()
    K, M, b = body.K.toarray(), body.M.toarray(), _unit_load(body)
    dt, n = 2e-3, 150
    V = _run(body, dt, n * dt)
    ref = _newmark(K, M, lambda t: P * np.sin(OMEGA * t) * b, dt, n)
    assert np.abs(V - ref).max() <= 1e-10 * np.abs(ref).max()


@pytest.mark.parametrize("beta, gamma", [(0.5, 0.5), (0.25, 0.5)])
def test_forced_vibration_converges_at_second_order_to_the_exact_solution(beta, gamma):
    body = _spring_mass()
    K, M, b = body.K.toarray(), body.M.toarray(), _unit_load(body)
    w_max = np.sqrt(eigh(K, M, eigvals_only=True)[-1])
    T = 0.2
    errors = []
    for dt in (T / 100, T / 200, T / 400):
        assert w_max * dt < 2.0                   # the paper's pair: stable below 4
        V = _run(body, dt, T, beta=beta, gamma=gamma)
        t = np.arange(V.shape[0]) * dt
        exact = _modal(K, M, b, t)
        errors.append(np.abs(V - exact).max() / np.abs(exact).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert errors[0] < 0.05
    assert np.all((ratios > 3.6) & (ratios < 4.4)), (errors, ratios)


def test_the_load_rule_is_the_weighted_residual_of_the_paper_time_element():
    """One step of ``beta = 1/4, gamma = 1/2`` under ``F(t) = f (1 + 3 t/dt - 2 (t/dt)^2)``
    against ``int W (M u'' + K u - F) = 0`` with ``W = 1 + 5 xi^2`` (its moments are
    ``<xi> = 0 = gamma - 1/2`` and ``<xi^2> = 1/2 = 2 beta - gamma + 1/2``), integrated
    numerically: exact for a load quadratic over the step."""
    dt = 1e-3
    shape = lambda t: 1.0 + 3.0 * t / dt - 2.0 * (t / dt) ** 2
    body = _spring_mass(lambda t: (P * shape(t), 0.0))
    K, M, b = body.K.toarray(), body.M.toarray(), _unit_load(body)
    V = _run(body, dt, dt, beta=0.25, gamma=0.5)[-1]
    W = lambda xi: 1.0 + 5.0 * xi**2
    tau = lambda xi: 0.5 * dt * (1.0 + xi)
    mean = lambda g: quad(lambda xi: W(xi) * g(xi), -1.0, 1.0)[0] / quad(W, -1.0, 1.0)[0]
    assert mean(lambda xi: xi) == pytest.approx(0.0, abs=1e-14)
    assert mean(lambda xi: xi**2) == pytest.approx(0.5, rel=1e-12)
    # u = a tau^2 / 2 from rest: <M a + K u> = <F> gives a
    Fm = P * mean(lambda xi: shape(tau(xi))) * b
    tau2 = mean(lambda xi: tau(xi) ** 2)
    a = np.linalg.solve(M + 0.5 * tau2 * K, Fm)
    assert np.abs(V - 0.5 * a * dt**2).max() <= 1e-10 * np.abs(V).max()
    # the rule itself, for the record: the shape functions' W-moments
    assert TimeElement(dt=dt, beta=0.25, gamma=0.5).load_weights == ((0.25, 0.0), (0.5, 0.5), (0.25, 1.0))


def test_a_constant_load_given_as_a_function_gives_the_constant_answer():
    const = _run(_spring_mass(lambda t: (P, 0.0)), 1e-3, 0.05)
    body = sc.ElasticBody(bar(1.0, 1.0, 1, 1), MAT, model="plane_stress", supports={"left": "xy"},
                          tractions={"right": (P, 0.0)})
    assert np.abs(const - _run(body, 1e-3, 0.05)).max() <= 1e-12 * np.abs(const).max()


# -- a force pulse and a pushing plane: energy = initial + external work --------------

def _pulse(T, p):
    return lambda t: (-p * np.sin(np.pi * t / T) if t < T else 0.0, 0.0)


def test_a_force_pulse_does_its_work_and_gives_its_impulse():
    """A free block struck on its right face by a half-sine traction pulse (no contact)."""
    T, p, H, thick = 2e-3, 1e4, 0.1, 0.05
    blk = sc.ElasticBody(bar(0.2, H, 4, 2), MAT, model="plane_stress", thickness=thick,
                         tractions={"right": _pulse(T, p)})
    scene = sc.Scene([blk])
    # f(t) could turn: the rule keeps the rotation (the unit y-load has a moment)
    assert scene.effects()["bodies"][0]["rotation"] is True
    dt = 5e-5
    res = sc.simulate(scene, dt=dt, t_end=4e-3, fields_every=1, energy_guard=1e-6)
    # the work, by the trapezoidal rule from the nodal displacements and the load
    from skfem import FacetBasis, asm
    from skfem_contact.model.bodies import boundary_facets
    fb = FacetBasis(blk.mesh, blk.basis.elem, facets=boundary_facets(blk.mesh, "right"))
    unit = asm(blk.kinematics.load(np.array([1.0, 0.0])), fb)[blk.node_dofs]   # (2, n_nodes)
    F = np.array([_pulse(T, p)(t)[0] for t in res.t])
    u = np.array([f["displacement"][0] for f in res.fields])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (F[1:] + F[:-1]) *
                                            np.einsum("ij,nij->n", unit, np.diff(u, axis=0)))])
    E = res.energy["kinetic"] + res.energy["strain"]
    assert work[-1] > 0.0
    assert np.abs(E - work).max() <= 1e-3 * work.max()
    # the library's own balance (its potential is minus the same work)
    assert np.abs(res.energy["total"]).max() <= 1e-10 * work.max()
    # momentum: the pulse's impulse, -p H thick 2T/pi, to the scheme's O(dt^2)
    m = blk.mass_total
    assert m * res.com_velocity[-1, 0, 0] == pytest.approx(-p * H * thick * 2 * T / np.pi, rel=1e-3)
    assert np.abs(res.rotation).max() <= 1e-12          # no moment: it does not turn


A_PUSH, W_PUSH = 1e-3, 2.0 * np.pi * 10.0


def _pushed_block(plane_kw, gap=0.0):
    blk = sc.ElasticBody(bar(0.2, 0.1, 4, 2, origin=(-0.1, gap)), MAT, model="plane_stress",
                         thickness=0.05, mass="lumped")
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0), **plane_kw)
    return sc.Scene([blk], [sc.Contact(blk, floor, "bottom")]), blk


def _lift(t):
    """Up by A (1 - cos W t): from rest, pushing for W t < pi/2, then slowing down."""
    return (0.0, A_PUSH * (1.0 - np.cos(W_PUSH * t)))


@pytest.mark.parametrize("impact", ["redistribution", "jumps"])
def test_a_plane_that_pushes_does_the_work_of_its_force(impact):
    scene, blk = _pushed_block(dict(position=_lift))
    dt = 2e-4
    res = sc.simulate(scene, dt=dt, t_end=0.05, energy_guard=1e-3, impact=impact)
    force, S = res.contact_force[:, 0], res.impulse[:, 0]
    assert force.max() > 0.0 and force[-20:].max() == 0.0        # it pushed, then let go
    # the plane's work: its force (the step's W-weighted mean) times its exact speed at
    # the force's time, and its impulses (at each step's start) times its speed there
    speed = lambda t: A_PUSH * W_PUSH * np.sin(W_PUSH * t)
    work = np.cumsum(dt * force * speed(res.force_time) + S * speed(res.t - dt))
    E = res.energy["kinetic"] + res.energy["strain"]
    assert np.abs(E - work).max() <= 1e-3 * work.max()
    # momentum: m v = the plane's impulse; the block leaves at about the plane's top speed
    m = blk.mass_total
    assert m * res.com_velocity[-1, 0, 1] == pytest.approx(dt * force.sum() + S.sum(), rel=1e-9)
    assert res.com_velocity[-1, 0, 1] == pytest.approx(A_PUSH * W_PUSH, rel=0.15)
    # the library's balance counts the plane's work: conserved without velocity jumps;
    # with them the contact nodes' jumps to the plane's speed lose energy, never gain it
    drift = res.energy["total"] / work.max()
    if impact == "redistribution":
        assert S.max() == 0.0 and np.abs(drift).max() <= 1e-4
    else:
        assert S.max() > 0.0 and drift.max() <= 1e-9 and -drift.min() <= 5e-3


def test_the_broad_phase_bounds_a_prescribed_motion():
    """A plane 5 mm below a block, rising fast: the broad phase must not skip it."""
    rise = lambda t: (0.0, 0.5 * 200.0 * t**2)          # 200 m/s^2 from rest
    scene, _ = _pushed_block(dict(position=rise), gap=5e-3)
    plane = scene.contacts[0].b
    t, dt = 4e-3, 1e-3
    exact = 200.0 * (t + dt)                              # the largest speed over the step
    assert plane.speed_bound(t, dt) >= exact
    broad = sc.simulate(scene, dt=2e-4, t_end=0.012, search="broad")
    every = sc.simulate(scene, dt=2e-4, t_end=0.012, search="all")
    assert broad.contact_force.max() > 0.0
    assert np.array_equal(broad.contact_force, every.contact_force)
    assert broad.info["redone_steps"] == 0


def test_a_constant_velocity_is_the_same_motion_given_as_a_position():
    v = (0.0, 0.05)
    moving, _ = _pushed_block(dict(velocity=v), gap=1e-3)
    prescribed, _ = _pushed_block(dict(position=lambda t: (0.0, 0.05 * t)), gap=1e-3)
    a = sc.simulate(moving, dt=2e-4, t_end=0.03)
    b = sc.simulate(prescribed, dt=2e-4, t_end=0.03)
    assert a.contact_force.max() > 0.0
    assert np.allclose(a.contact_force, b.contact_force, rtol=0.0, atol=1e-9 * a.contact_force.max())
    assert np.allclose(a.energy["total"], b.energy["total"], rtol=0.0,
                       atol=1e-9 * np.abs(a.energy["kinetic"]).max())


# -- obstacles are immutable; bad input is refused up front ---------------------------

@pytest.mark.parametrize("obstacle", [
    lambda: sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0)),
    lambda: sc.RigidDisk(center=(0.0, 0.0), radius=1.0),
    lambda: sc.ImplicitSurface(lambda x: -x[1], lambda x: np.vstack([0 * x[0], -1 + 0 * x[0]]))])
def test_an_obstacle_cannot_be_changed_after_construction(obstacle):
    """Setting ``plane.velocity`` mid-run moved the plane to ``point + v t`` at once."""
    ob = obstacle()
    with pytest.raises(AttributeError, match="immutable"):
        ob.velocity = np.array([0.0, 1.0])
    with pytest.raises(AttributeError, match="immutable"):
        ob.name = "moved"


def test_a_user_obstacle_subclass_may_set_its_attributes_in_its_own_init():
    class Bump(sc.ImplicitSurface):
        def __init__(self, height):
            super().__init__(lambda x: x[1] - height, lambda x: np.vstack([0 * x[0], 1 + 0 * x[0]]))
            self.height = height
    bump = Bump(0.5)
    assert bump.height == 0.5
    with pytest.raises(AttributeError, match="immutable"):
        bump.height = 0.6


@pytest.mark.parametrize("make, match", [
    (lambda: _spring_mass(lambda t: (1.0, 2.0, 3.0)), r"tractions\['right'\]\(0.0\)"),
    (lambda: sc.ElasticBody(bar(1.0, 1.0, 1, 1), MAT, body_force=lambda t: np.nan), r"body_force\(0.0\)"),
    (lambda: sc.RigidPlane(position=(0.0, 1.0)), "position must be a callable"),
    (lambda: sc.RigidPlane(position=lambda t: (0.0, t), velocity=(0.0, 1.0)), "velocity: give either"),
    (lambda: sc.RigidDisk(position=lambda t: (0.0,)), r"position\(0.0\)")])
def test_bad_loads_and_motions_are_refused_naming_the_argument(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_a_curved_obstacle_moving_along_a_function_is_refused_for_an_axisymmetric_body():
    ball = sc.ElasticBody(bar(1.0, 1.0, 2, 2, origin=(0.0, 1.0)), MAT, model="axisymmetric")
    disk = sc.RigidDisk(center=(0.0, -1.0), radius=1.0, position=lambda t: (0.0, t))
    with pytest.raises(ValueError, match="prescribed position must be a RigidPlane"):
        sc.Scene([ball], [sc.Contact(ball, disk, "bottom")])
    plane = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0), position=lambda t: (0.0, t))
    sc.Scene([ball], [sc.Contact(ball, plane, "bottom")])


def test_a_load_in_time_is_seen_by_the_rotation_rule():
    shear = sc.ElasticBody(bar(1.0, 0.2, 4, 1), MAT, tractions={"top": lambda t: (np.sin(t), 0.0)})
    on, why = sc.Scene([shear]).rotation_reason(shear)
    assert on and "tractions['top']" in why
    uniform = sc.ElasticBody(bar(1.0, 0.2, 4, 1), MAT, body_force=lambda t: (np.sin(t), np.cos(t)))
    assert sc.Scene([uniform]).rotation_reason(uniform)[0] is False     # no moment at any t
    # against a plane the mirror argument needs a fixed load direction: rotation stays on
    floor = sc.RigidPlane(point=(0.0, -0.1), normal=(0.0, 1.0))
    pushed = sc.ElasticBody(bar(1.0, 0.2, 4, 1), MAT, body_force=lambda t: (0.0, -np.sin(t)))
    assert sc.Scene([pushed], [sc.Contact(pushed, floor, "bottom")]).rotation_reason(pushed)[0]


@pytest.mark.parametrize("what", ["load", "plane"])
def test_resuming_with_a_changed_function_is_refused(tmp_path, what):
    def scene(amplitude):
        if what == "load":
            return sc.Scene([_spring_mass(lambda t: (amplitude * np.sin(OMEGA * t), 0.0))])
        return _pushed_block(dict(position=lambda t: (0.0, amplitude * 1e-6 * t)))[0]
    path = tmp_path / "run.ckpt"
    sc.simulate(scene(P), dt=1e-3, t_end=5e-3, checkpoint=path)
    same = sc.simulate(scene(P), dt=1e-3, t_end=8e-3, checkpoint=path, resume=True)
    assert same.t.size == 9
    with pytest.raises(ValueError, match="checkpoint"):
        sc.simulate(scene(2 * P), dt=1e-3, t_end=1e-2, checkpoint=path, resume=True)


# -- a support that moves: u_p(t) prescribed on a boundary ----------------------------

A_SUP, W_SUP = 1e-3, 2.0 * np.pi * 5.0


def _shaken(u=None, **kw):
    """A bar clamped on the left, its right end moved along x by ``A (1 - cos W t)``."""
    u = u or (lambda t: (A_SUP * (1.0 - np.cos(W_SUP * t)), 0.0))
    return sc.ElasticBody(bar(1.0, 0.2, 4, 1), MAT, model="plane_stress",
                          supports={"left": "xy", "right": ("x", u)}, **kw)


def _shaken_exact(body, t):
    """Modal solution of ``M_ff u'' + K_ff u = -K_fp u_p - M_fp u_p''`` from rest, and the
    energy of the whole body (all DOFs, the prescribed ones at u_p and u_p')."""
    (_, _, _, p), = body.moving_supports
    f = body.free_dofs
    K, M = body.K_full.toarray(), body.M_full.toarray()
    e = np.ones(p.size)
    c0 = -A_SUP * K[np.ix_(f, p)] @ e                       # the constant part of the load
    c1 = A_SUP * (K[np.ix_(f, p)] @ e - W_SUP**2 * M[np.ix_(f, p)] @ e)   # times cos W t
    lam, Phi = eigh(K[np.ix_(f, f)], M[np.ix_(f, f)])
    w = np.sqrt(lam)
    a0, a1 = Phi.T @ c0, Phi.T @ c1 / (lam - W_SUP**2)
    wt = np.outer(w, t)
    q = (a0 / lam)[:, None] * (1.0 - np.cos(wt)) + a1[:, None] * (np.cos(W_SUP * t)[None] - np.cos(wt))
    qd = (a0 / w)[:, None] * np.sin(wt) + a1[:, None] * (w[:, None] * np.sin(wt)
                                                         - W_SUP * np.sin(W_SUP * t)[None])
    u, ud = np.zeros((t.size, body.basis.N)), np.zeros((t.size, body.basis.N))
    u[:, f], ud[:, f] = (Phi @ q).T, (Phi @ qd).T
    u[:, p] = A_SUP * (1.0 - np.cos(W_SUP * t))[:, None]
    ud[:, p] = A_SUP * W_SUP * np.sin(W_SUP * t)[:, None]
    energy = 0.5 * np.einsum("ni,ij,nj->n", ud, M, ud) + 0.5 * np.einsum("ni,ij,nj->n", u, K, u)
    return u[:, f], energy


def test_a_moving_support_drives_the_body_at_second_order():
    body = _shaken()
    errors = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        V = _run(body, dt, 0.2)
        exact, _ = _shaken_exact(body, np.arange(V.shape[0]) * dt)
        errors.append(np.abs(V - exact).max() / np.abs(exact).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert errors[0] < 0.01 and np.all((ratios > 3.6) & (ratios < 4.4)), (errors, ratios)


def test_a_moving_support_does_the_work_of_its_reaction():
    body = _shaken()
    dt = 5e-4
    res = sc.simulate(sc.Scene([body]), dt=dt, t_end=0.2, fields_every=1, energy_guard=1e-3)
    _, E_exact = _shaken_exact(body, res.t)
    scale = E_exact.max()
    # the energies count the prescribed DOFs, and the support's work is what changes them
    E = res.energy["kinetic"] + res.energy["strain"]
    assert np.abs(E - E_exact).max() <= 1e-3 * scale
    assert np.abs(-res.energy["potential"] - (E_exact - E_exact[0])).max() <= 1e-3 * scale
    assert np.abs(res.energy["total"] - res.energy["total"][0]).max() <= 1e-5 * scale
    # the fields show the support where it was moved
    (_, _, _, p), = body.moving_supports
    right = np.flatnonzero(np.isin(body.node_dofs[0], p))
    ux = np.array([fl["displacement"][0][0, right] for fl in res.fields])
    assert np.allclose(ux, A_SUP * (1.0 - np.cos(W_SUP * res.t))[:, None], rtol=0.0, atol=1e-15)


def test_bad_moving_supports_are_refused():
    with pytest.raises(ValueError, match=r"supports\['right'\]\[1\]\(0.0\)"):
        _shaken(lambda t: 0.0)
    with pytest.raises(ValueError, match=r"supports\['bottom'\]: a moving support shares DOFs"):
        sc.ElasticBody(bar(1.0, 0.2, 4, 1), MAT, supports={"left": "xy",
                                                           "bottom": ("y", lambda t: (0.0, t))})
    with pytest.raises(ValueError, match="damping"):
        sc.prepare(sc.Scene([_shaken(damping=(1.0, 0.0))]), dt=1e-3)
    floor = sc.RigidPlane(point=(0.0, -0.1), normal=(0.0, 1.0))
    body = _shaken()
    with pytest.raises(ValueError, match=r"supports\['right'\]: contact 0"):
        sc.prepare(sc.Scene([body], [sc.Contact(body, floor, "right")]), dt=1e-3)
    with pytest.raises(ValueError, match=r"supports\['right'\]: contact 0"):   # a corner is shared
        sc.prepare(sc.Scene([body], [sc.Contact(body, floor, "top")]), dt=1e-3)


def test_resuming_with_a_changed_support_motion_is_refused(tmp_path):
    def scene(a):
        return sc.Scene([_shaken(lambda t: (a * (1.0 - np.cos(W_SUP * t)), 0.0))])
    path = tmp_path / "run.ckpt"
    sc.simulate(scene(A_SUP), dt=1e-3, t_end=5e-3, checkpoint=path)
    assert sc.simulate(scene(A_SUP), dt=1e-3, t_end=8e-3, checkpoint=path, resume=True).t.size == 9
    with pytest.raises(ValueError, match="checkpoint"):
        sc.simulate(scene(2 * A_SUP), dt=1e-3, t_end=1e-2, checkpoint=path, resume=True)
