"""Support reactions and momentum (Result.reactions, .momentum, .angular_momentum).

References: the weight of a body in equilibrium, the impulse balance of a
struck clamped beam and its striker (momentum change = the supports' impulse),
and the momentum of the velocity field computed with scikit-fem's own mass
matrix.
"""
import warnings

import numpy as np
import pytest
from skfem import (Basis, BilinearForm, ElementQuad1, ElementVector, LinearForm, MeshTri, asm,
                   condense, solve)
from skfem.models.elasticity import linear_elasticity

import skfem_contact as sc
from skfem_contact.errors import CourantWarning
from skfem_contact.model.meshes import bar

MAT = sc.Material(E=1e9, nu=0.0, rho=1000.0)
G = 9.81


def cantilever_sag(L, H, t, nx, ny):
    """The static deflection of a cantilever (clamped at x = 0) under its weight, plane stress
    with nu = 0, solved with plain scikit-fem."""
    mesh = bar(L, H, nx, ny)
    ib = Basis(mesh, ElementVector(ElementQuad1()))
    K = asm(linear_elasticity(0.0, MAT.E / 2), ib) * t

    @LinearForm
    def weight(v, w):
        return -MAT.rho * G * t * v[1]

    u = solve(*condense(K, asm(weight, ib), D=ib.get_dofs("left")))
    return mesh, u.reshape(-1, 2).T


@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_clamped_bar_at_rest_under_gravity_carries_its_weight(mass):
    """Released from its own static sag, a cantilever stays at rest and the clamp carries
    the weight m g, every step, to round-off."""
    L, H, t = 1.0, 0.1, 0.05
    mesh, sag = cantilever_sag(L, H, t, 10, 2)
    body = sc.ElasticBody(mesh, MAT, model="plane_stress", thickness=t, mass=mass,
                          supports={"left": "xy"}, initial_displacement=sag)
    dt = 1e-4
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CourantWarning)
        res = sc.simulate(sc.Scene([body], gravity=(0.0, -G)), dt=dt, t_end=20 * dt)
    W = body.mass_total * G
    assert body.mass_total == pytest.approx(MAT.rho * L * H * t, rel=1e-12)
    assert np.all(res.reactions[0] == 0.0)
    assert np.abs(res.reactions[1:, 0] - [0.0, W]).max() <= 1e-9 * W
    assert np.abs(res.momentum).max() <= 1e-9 * W * dt


def striker_scene(mass="consistent", x=0.5, damping=(0.0, 0.0)):
    beam = sc.ElasticBody(bar(1.0, 0.05, 20, 2), MAT, model="plane_stress", thickness=0.05,
                          supports={"left": "xy"}, mass=mass, damping=damping)
    R = 0.05
    m = MeshTri.init_circle(2)
    disk = sc.ElasticBody(MeshTri(m.p * R + np.array([[x], [0.05 + R + 1e-4]]), m.t), MAT,
                          model="plane_stress", thickness=0.05, velocity=(0.0, -5.0))
    return beam, disk, sc.Scene([beam, disk], [sc.Contact(disk, beam, surface_b="top")])


@pytest.mark.parametrize("impact, damping", [("jumps", (0.0, 0.0)), ("redistribution", (0.0, 0.0)),
                                             ("jumps", (0.0, 1e-6))])
def test_struck_clamped_beam_momentum_balances_the_reactions(impact, damping):
    """A disk strikes a cantilever mid-span: the change of the two bodies' momentum is the
    time integral of the clamp's reaction, at every step, within 1e-9 of the striker's momentum
    (measured: 3e-12); the beam's momentum is its mass times its COM velocity. Stiffness-
    proportional damping (beta K) moves no momentum: its force at the clamp is in the reaction."""
    beam, disk, scene = striker_scene(damping=damping)
    dt = 2e-6
    res = sc.simulate(scene, dt=dt, t_end=250 * dt, impact=impact)
    p = res.momentum.sum(axis=1)
    impulse = np.cumsum(res.reactions[:, 0] * dt, axis=0)
    p0 = np.linalg.norm(p[0])
    assert p0 == pytest.approx(disk.mass_total * 5.0, rel=1e-12)
    assert np.linalg.norm(impulse[-1]) > 1e-3 * p0                 # the clamp did act
    assert (res.contact_force[:, 0] > 0).sum() > 10
    assert np.abs(p - p[0] - impulse).max() <= 1e-9 * p0
    assert np.all(res.reactions[:, 1] == 0.0)                       # a free body has none
    assert np.abs(res.momentum[:, 0] - beam.mass_total * res.com_velocity[:, 0]).max() <= 1e-12 * p0


def test_a_contact_force_on_a_supported_node_gives_nan_not_a_wrong_reaction():
    """Struck right above the clamp, the contact force acts on the clamped corner node too,
    which the rows leave out: those steps' reactions are NaN; before contact they are numbers."""
    beam, disk, scene = striker_scene(x=0.0)
    res = sc.simulate(scene, dt=2e-6, t_end=60 * 2e-6)
    touching = res.contact_force[:, 0] > 0
    assert touching.any() and np.isnan(res.reactions[touching, 0]).all()
    assert np.isfinite(res.reactions[:np.argmax(touching), 0]).all()


def test_supported_body_com_velocity_is_that_of_its_velocity_field():
    """m com_velocity of a clamped beam (consistent mass) is sum_ab M_ab udot_b over all rows,
    with M assembled by scikit-fem: the clamp's rows couple to the moving nodes."""
    beam, disk, scene = striker_scene()
    dt = 2e-6
    res = sc.simulate(scene, dt=dt, t_end=100 * dt, fields_every=100)
    snap = res.fields[-1]
    ib = Basis(beam.mesh, ElementVector(ElementQuad1()))

    @BilinearForm
    def mass(u, v, w):
        return MAT.rho * 0.05 * (u[0] * v[0] + u[1] * v[1])

    M = asm(mass, ib)
    assert np.allclose(ib.doflocs[:, ::2], beam.mesh.p)
    vel = snap["velocity"][0].T.reshape(-1)                        # node by node, as scikit-fem
    p = np.array([(M @ vel)[0::2].sum(), (M @ vel)[1::2].sum()])
    assert np.abs(p).max() > 0.0
    assert np.abs(beam.mass_total * res.com_velocity[-1, 0] - p).max() <= 1e-10 * np.abs(p).max()
    assert np.abs(res.momentum[-1, 0] - p).max() <= 1e-10 * np.abs(p).max()


def test_free_bodies_momentum_and_angular_momentum():
    """Two free blocks colliding off-centre: total linear momentum kept to round-off; the angular
    momentum about the origin (m x_G x v_G + J_G omega for free bodies) within 1e-6 of its
    value, though both turn (measured 4e-8: the step's ``m x_G x v_G`` changes by ``m dt/2
    v_1 x v_3`` beyond the forces' moment, O(dt^2) while a force turns a velocity)."""
    R = 0.05
    a = sc.ElasticBody(bar(R, R, 4, 4), MAT, velocity=(2.0, 0.0))
    b = sc.ElasticBody(bar(R, R, 4, 4, origin=(R + 1e-5, 0.5 * R)), MAT)
    scene = sc.Scene([a, b], [sc.Contact(a, b, "right", "left")])
    dt = 2e-6
    res = sc.simulate(scene, dt=dt, t_end=200 * dt)
    p = res.momentum.sum(axis=1)
    L = res.angular_momentum.sum(axis=1)
    p0 = a.mass_total * 2.0
    assert np.abs(p - p[0]).max() <= 1e-10 * p0
    assert np.abs(res.angular_velocity[-1]).max() > 0.0                # it did turn them
    assert np.abs(L - L[0]).max() <= 1e-6 * abs(L[0])
    x, v = res.com_position, res.com_velocity
    frame = [m.mass_total * (x[:, k, 0] * v[:, k, 1] - x[:, k, 1] * v[:, k, 0])
             + m.inertia[0, 0] * res.angular_velocity[:, k] for k, m in enumerate((a, b))]
    assert np.abs(res.angular_momentum.T - frame).max() <= 1e-10 * p0 * R
    assert np.all(res.reactions == 0.0)


def test_new_histories_survive_save_and_load(tmp_path):
    beam, disk, scene = striker_scene()
    res = sc.simulate(scene, dt=2e-6, t_end=20 * 2e-6)
    back = sc.load(res.save(tmp_path / "run")[0])
    for name in ("reactions", "momentum", "angular_momentum"):
        assert np.array_equal(getattr(back, name), getattr(res, name))


def _clamped_bar(**kw):
    mat = sc.Material(E=1e6, nu=0.0, rho=1000.0)
    body = sc.ElasticBody(bar(1.0, 0.1, 20), mat, model="plane_stress", **kw)
    dt = (1.0 / 20) / mat.wave_speed
    return sc.simulate(sc.Scene([body]), dt=dt, t_end=100 * dt), dt


def test_reactions_balance_a_load_in_time():
    """Clamped bar under a body force ``1e3 sin(40 t)`` N/m^3 (it acts on the clamped nodes
    too): the momentum change is the impulse of the reactions and of the load (the step's
    W-mean: trapezoidal), exactly."""
    res, dt = _clamped_bar(supports={"left": "xy"},
                           body_force=lambda t: (1e3 * np.sin(40.0 * t), 0.0))
    f = lambda t: 1e3 * np.sin(40.0 * t) * 0.1            # N: density times the volume
    F = np.array([0.0] + [0.5 * (f(t - dt) + f(t)) for t in res.t[1:]])
    R = res.reactions[:, 0, 0]
    dp = res.momentum[-1, 0, 0] - res.momentum[0, 0, 0]
    assert abs(dp - dt * (R + F).sum()) <= 1e-12 * dt * np.abs(R).sum()


def test_reactions_of_a_moving_support():
    """The support itself moves, ``u = 1e-3 sin(40 t)``: its reaction carries the body.
    The prescribed velocity is the motion's own (the step quadratic's end slope), not the
    time element's end velocity, so the balance holds to second order in dt (2.5e-6)."""
    res, dt = _clamped_bar(supports={"left": ("xy", lambda t: (1e-3 * np.sin(40.0 * t), 0.0))})
    R = res.reactions[:, 0, 0]
    dp = res.momentum[-1, 0, 0] - res.momentum[0, 0, 0]
    assert abs(dp - dt * R.sum()) <= 1e-5 * dt * np.abs(R).sum()
