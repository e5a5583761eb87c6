"""Initial fields (ElasticBody initial_displacement / initial_velocity) and simulate(initial_state=).

References: exact rigid motions (the split must give them back to round-off),
the nodal fields themselves (the split's parts must add up to them), a
Euler-Bernoulli cantilever and the FE eigenfrequency, and the GetFEM 1D
benchmark (exact solution by characteristics: energy 1/8, period 3).
"""
import dataclasses
import warnings

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from skfem import (Basis, ElementQuad2, ElementVector, FacetBasis, LinearForm, MeshQuad2, MeshTri,
                   asm, condense, solve)
from skfem.models.elasticity import linear_elasticity

import skfem_contact as sc
from skfem_contact.dynamics.system import body_fields
from skfem_contact.errors import CourantWarning
from skfem_contact.model.meshes import bar

STEEL = sc.Material(E=0.206e12, nu=0.3, rho=0.785e4)


def disk(radius=0.1, center=(0.3, -0.2), refs=2):
    m = MeshTri.init_circle(refs)
    return MeshTri(m.p * radius + np.asarray(center)[:, None], m.t)


def rotation(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def start(body, **kw):
    stepper, state, geom = sc.prepare(sc.Scene([body]), dt=1e-6, **kw)
    return stepper.system, state


# -- the split --------------------------------------------------------------------
def test_rigid_fields_split_into_the_frame_exactly():
    """A finite rotation and translation, and a rigid velocity field, are all frame:
    no deformation, the pose and velocities given back to round-off."""
    m = disk()
    com = m.p.mean(axis=1)      # replaced by the body's own below
    probe = sc.ElasticBody(m, STEEL)
    com = probe.com
    th, shift, v, w = 0.3, np.array([0.02, -0.01]), np.array([1.5, -0.5]), 7.0
    u = lambda x: shift[:, None] + rotation(th) @ (x - com[:, None]) - (x - com[:, None])
    # velocity of the rigid motion at the displaced nodes: v + w e_z x (x' - x_G')
    ud = lambda x: v[:, None] + w * np.array([-(rotation(th) @ (x - com[:, None]))[1],
                                               (rotation(th) @ (x - com[:, None]))[0]])
    body = sc.ElasticBody(m, STEEL, initial_displacement=u, initial_velocity=ud)
    system, state = start(body)
    assert system.labels == [("x", "y", "theta")]
    scale = body.size
    assert np.abs(state.V).max() <= 1e-12 * scale
    assert np.abs(state.Vdot).max() <= 1e-12 * (np.linalg.norm(v) + w * body.radius)
    assert np.allclose(state.X[0], com + shift, rtol=0, atol=1e-14 * scale)
    assert abs(state.theta[0] - th) <= 1e-13
    assert np.allclose(state.Udot, [v[0], v[1], w], rtol=1e-12, atol=0)


def smooth_fields(body):
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(2, 2, 3))
    one = lambda x: np.ones_like(x[0])
    u = lambda x: 1e-3 * np.array([a[0] @ [np.sin(9 * x[0]), x[1] ** 2, one(x)],
                                   a[1] @ [x[0] * x[1], np.cos(7 * x[1]), one(x)]])
    ud = lambda x: np.array([b[0] @ [np.cos(5 * x[1]), x[0], one(x)], b[1] @ [x[0] ** 2, x[1], one(x)]])
    return u, ud


@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_split_parts_add_up_to_the_fields_and_meet_the_mean_axis(mass):
    """x_G + R (r0 + v) and the reported node velocities are the given fields; M1 V = M1 Vdot = 0."""
    m = disk()
    u, ud = smooth_fields(sc.ElasticBody(m, STEEL))
    body = sc.ElasticBody(m, STEEL, mass=mass, initial_displacement=u, initial_velocity=ud)
    system, state = start(body)
    disp, vel = body_fields(system, 0, state)
    U, Ud = u(m.p), ud(m.p)
    assert np.abs(disp - U).max() <= 1e-12 * np.abs(U).max()
    assert np.abs(vel - Ud).max() <= 1e-12 * np.abs(Ud).max()
    M1 = system.M1T.T
    for x in (state.V, state.Vdot):
        # the rows' own scale: |M1| |x|
        assert np.abs(M1 @ x).max() <= 1e-12 * np.abs(M1).sum(axis=1).max() * np.abs(x).max()


def test_breathing_disk_has_no_rigid_part_and_keeps_zero_momentum():
    """A breathing velocity about the centre of mass: frame at rest, momentum zero all along;
    the uniform velocity and spin add to the frame's velocities."""
    m = disk()
    com = sc.ElasticBody(m, STEEL).com
    c = 50.0                                                    # 1/s
    breathe = lambda x: c * (x - com[:, None])
    body = sc.ElasticBody(m, STEEL, initial_velocity=breathe)
    system, state = start(body)
    vscale = c * body.radius
    assert np.abs(state.Udot).max() <= 1e-12 * vscale
    assert np.abs(body_fields(system, 0, state)[1] - breathe(m.p)).max() <= 1e-12 * vscale
    dt = 2e-7
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CourantWarning)
        res = sc.simulate(sc.Scene([body]), dt=dt, t_end=40 * dt)
    m_tot = body.mass_total
    assert np.abs(res.momentum).max() <= 1e-12 * m_tot * vscale
    assert np.abs(res.angular_momentum).max() <= 1e-12 * m_tot * vscale * body.radius
    assert res.energy["strain"].max() > 1e-3 * res.energy["kinetic"][0]        # it does breathe
    # combined with a uniform velocity and spin: they are the frame's
    moving = sc.ElasticBody(m, STEEL, initial_velocity=breathe, velocity=(2.0, -1.0), angular_velocity=30.0)
    _, state2 = start(moving)
    assert np.allclose(state2.Udot, [2.0, -1.0, 30.0], rtol=1e-12, atol=1e-12 * vscale)
    assert np.allclose(state2.Vdot, state.Vdot, rtol=0, atol=1e-12 * vscale)


# -- what is refused, and what the effects rule sees -----------------------------
def test_bad_initial_fields_are_refused():
    m = bar(0.1, 0.01, 4)
    n = m.p.shape[1]
    with pytest.raises(ValueError, match="initial_displacement"):
        sc.ElasticBody(m, STEEL, initial_displacement=np.zeros((2, n + 1)))
    with pytest.raises(ValueError, match="initial_velocity"):
        sc.ElasticBody(m, STEEL, initial_velocity=lambda x: x[0])
    with pytest.raises(ValueError, match="initial_velocity"):
        sc.ElasticBody(m, STEEL, initial_velocity=np.full((2, n), np.nan))
    # a supported body: the fields must vanish on its supports
    with pytest.raises(ValueError, match="initial_displacement.*supports"):
        sc.ElasticBody(m, STEEL, supports={"left": "xy"}, initial_displacement=lambda x: 1e-4 + 0 * x)
    with pytest.raises(ValueError, match="initial_velocity.*supports"):
        sc.ElasticBody(m, STEEL, supports={"left": "x"}, initial_velocity=lambda x: np.array([1.0 + 0 * x[0], 0 * x[1]]))
    # a roller in x leaves y free: a y field is allowed there
    sc.ElasticBody(m, STEEL, supports={"left": "x"}, initial_velocity=lambda x: np.array([0 * x[0], 1.0 + 0 * x[1]]))


def test_an_initial_field_turns_rotation_on():
    """Two bars on one line, at rest, one with a velocity field off the line: the rule that
    drops rotation must see the field (of either body: it makes the contact forces off-line)."""
    b1 = sc.ElasticBody(bar(0.1, 0.01, 4), STEEL, velocity=(1.0, 0.0))
    shear = lambda x: np.array([0 * x[0], 0.1 * (x[0] - 0.1)])
    b2 = sc.ElasticBody(bar(0.1, 0.01, 4, origin=(0.1, 0.0)), STEEL, initial_velocity=shear)
    labels = sc.Scene([b1, b2], [sc.Contact(b1, b2, "right", "left")]).rigid_labels()
    assert labels == [("x", "y", "theta"), ("x", "y", "theta")]
    b2_plain = sc.ElasticBody(bar(0.1, 0.01, 4, origin=(0.1, 0.0)), STEEL)
    assert sc.Scene([b1, b2_plain], [sc.Contact(b1, b2_plain, "right", "left")]).rigid_labels() == \
        [("x", "y"), ("x", "y")]


# -- a pre-bent cantilever -------------------------------------------------------
def bent_cantilever(L=1.0, H=0.05, t=0.05, E=200e9, rho=7800.0, nx=20, ny=2, tip_load=1e3):
    """A Q2 cantilever and its static deflection under a tip load, solved with plain scikit-fem
    (plane stress, nu = 0: lambda = 0, mu = E / 2)."""
    mesh = MeshQuad2.from_mesh(bar(L, H, nx, ny)).with_boundaries(
        {"left": lambda x: x[0] < 1e-9 * L, "right": lambda x: x[0] > L * (1 - 1e-9)})
    ib = Basis(mesh, ElementVector(ElementQuad2()))
    K = asm(linear_elasticity(0.0, E / 2), ib) * t

    @LinearForm
    def shear(v, w):
        return -tip_load / H * v[1]               # a traction over the tip face, N/m^2 x t

    f = asm(shear, FacetBasis(mesh, ib.elem, facets=mesh.boundaries["right"]))
    u = solve(*condense(K, f, D=ib.get_dofs("left")))
    assert np.allclose(ib.doflocs[:, ::2], mesh.p)      # scikit-fem numbers node by node
    return mesh, u.reshape(-1, 2).T


def test_pre_bent_cantilever_vibrates_at_the_beam_frequency():
    """Released from its static tip-load deflection, a clamped beam (L/H = 20) swings at the
    first Euler-Bernoulli frequency, omega_1 = 1.8751^2 sqrt(EI / (rho A L^4)): its period,
    from 5 cycles of the centre of mass, within 0.5 % of beam theory (shear and the 2D clamp
    make the FE beam 0.16 % slower) and within 0.2 % of the FE model's own first eigenfrequency
    (the trapezoidal rule's period error at 100 steps a period is 3e-4)."""
    L, H, t, E, rho = 1.0, 0.05, 0.05, 200e9, 7800.0
    mesh, u0 = bent_cantilever(L, H, t, E, rho)
    body = sc.ElasticBody(mesh, sc.Material(E=E, nu=0.0, rho=rho), model="plane_stress", thickness=t,
                          supports={"left": "xy"}, initial_displacement=u0)
    w_eb = 1.87510407 ** 2 * np.sqrt(E * H ** 2 / (12.0 * rho * L ** 4))
    T_eb = 2 * np.pi / w_eb
    dt = T_eb / 100
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CourantWarning)     # a slow bending mode: waves need not be resolved
        res = sc.simulate(sc.Scene([body]), dt=dt, t_end=500 * dt)
    y = res.com_position[:, 0, 1] - res.com_position[:, 0, 1].mean()
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    crossings = res.t[up] - y[up] * dt / (y[up + 1] - y[up])
    T = (crossings[-1] - crossings[0]) / (crossings.size - 1)
    assert crossings.size >= 5
    assert abs(T / T_eb - 1) < 5e-3
    w_fe = np.sqrt(spla.eigsh(body.K, k=1, M=body.M, sigma=0, which="LM")[0][0])
    assert abs(T / (2 * np.pi / w_fe) - 1) < 2e-3
    # the energy released is the static deflection's strain energy, kept by the trapezoidal rule
    assert res.energy["strain"][0] > 0 and abs(res.energy_drift).max() < 1e-8


# -- the GetFEM 1D benchmark -----------------------------------------------------
def getfem_bar(n, impact):
    """A unit bar (E = rho = A = 1, L = 1) fixed at x = 1, released at rest from
    u0 = 1/2 - x/2 against a rigid wall at x = 0, at CFL 1 (dt = h)."""
    H = 0.1
    body = sc.ElasticBody(bar(1.0, H, n, 1), sc.Material(E=1.0, nu=0.0, rho=1.0), model="plane_stress",
                          thickness=1.0 / H, supports={"right": "xy"},
                          initial_displacement=lambda x: np.array([0.5 - 0.5 * x[0], 0.0 * x[1]]))
    wall = sc.RigidPlane(point=(0.0, 0.0), normal=(1.0, 0.0))
    return sc.simulate(sc.Scene([body], [sc.Contact(body, wall, "left")]), dt=1.0 / n, t_end=9.0,
                       impact=impact)


@pytest.mark.parametrize("impact, loss50", [("jumps", 0.02), ("redistribution", 0.05)])
def test_getfem_bar_benchmark(impact, loss50):
    """The exact solution (characteristics): free flight for t in (0, 1), the end at the wall with
    a force of 1/2 for t in (1, 2), free again in (2, 3), back at rest at u0: period 3, energy
    1/8 (the initial strain energy, exact for linear elements).

    Checked over three periods with 50 elements: every contact onset and release within 3 h
    (h = dt = 0.02) of 1 + 3k and 2 + 3k, the mean force in contact within 10 % of 1/2, the
    energy never above 1/8 and its loss at most ``loss50`` (measured: 1.1 % with jumps, 3.6 %
    with redistribution: this bar is one element thick and touches with its whole end, where
    the redistributed mass is the poorest); halved or better with 100 elements (O(h))."""
    h = 1.0 / 50
    res = getfem_bar(50, impact)
    E = res.energy["total"]
    assert E[0] == pytest.approx(0.125, rel=1e-12)
    F = res.contact_force[:, 0]
    on = F > 1e-3 * 0.5
    edges = res.force_time[np.flatnonzero(np.diff(on.astype(int))) + 1]
    exact = np.array([1.0, 2.0, 4.0, 5.0, 7.0, 8.0])
    assert edges.size == exact.size, edges
    assert np.abs(edges - exact).max() <= 3 * h
    assert abs(F[on].mean() - 0.5) < 0.05
    assert E.max() <= 0.125 * (1 + 1e-9)
    loss = 1 - E[-1] / E[0]
    assert 0 <= loss <= loss50
    loss100 = 1 - getfem_bar(100, impact).energy["total"][-1] / 0.125
    assert 0 <= loss100 <= 0.7 * loss


# -- continuing from a state -----------------------------------------------------
def two_bars(E=STEEL.E):
    mat = sc.Material(E=E, nu=0.0, rho=STEEL.rho)
    b1 = sc.ElasticBody(bar(0.08, 0.01, 4), mat, model="plane_stress", thickness=0.02, velocity=(0.01, 0.0))
    b2 = sc.ElasticBody(bar(0.16, 0.01, 8, origin=(0.08, 0.0)), mat, model="plane_stress", thickness=0.02)
    return sc.Scene([b1, b2], [sc.Contact(b1, b2, "right", "left")])


def test_a_run_continues_from_its_final_state():
    """Two halves are the whole run, step for step; the time goes on from the state's t."""
    scene, dt = two_bars(), 2e-6
    whole = sc.simulate(scene, dt=dt, t_end=60 * dt)
    first = sc.simulate(scene, dt=dt, t_end=25 * dt)
    second = sc.simulate(scene, dt=dt, t_end=60 * dt, initial_state=first.final_state)
    assert second.t[0] == first.t[-1] and second.t.size == 36
    assert np.allclose(second.t, whole.t[25:], rtol=1e-12, atol=0)
    for name in ("contact_force", "com_velocity", "momentum"):
        a, b = getattr(second, name), getattr(whole, name)[25:]
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), name
    assert second.energy["total"][0] == first.energy["total"][-1]
    # and from prepare()'s state, changed by hand (a breathing field on the second bar)
    stepper, state, geom = sc.prepare(scene, dt=dt)
    i = stepper.system.vslice(1)
    Vdot = state.Vdot.copy()
    Vdot[i] = 0.0
    res = sc.simulate(scene, dt=dt, t_end=5 * dt, initial_state=dataclasses.replace(state, Vdot=Vdot))
    assert res.t[-1] == pytest.approx(5 * dt) and np.isfinite(res.energy["total"]).all()


def test_a_state_of_another_scene_is_refused():
    dt = 2e-6
    state = sc.simulate(two_bars(), dt=dt, t_end=5 * dt).final_state
    with pytest.raises(ValueError, match="initial_state.*another scene"):
        sc.simulate(two_bars(E=1.01 * STEEL.E), dt=dt, t_end=10 * dt, initial_state=state)
    one = sc.Scene([sc.ElasticBody(bar(0.08, 0.01, 4), STEEL)])
    with pytest.raises(ValueError, match="initial_state: its V has shape"):
        sc.simulate(one, dt=dt, t_end=10 * dt, initial_state=state)
    with pytest.raises(ValueError, match="initial_state must be a State"):
        sc.simulate(one, dt=dt, t_end=10 * dt, initial_state={"t": 0.0})
    with pytest.raises(ValueError, match="t_end"):
        sc.simulate(two_bars(), dt=dt, t_end=state.t, initial_state=state)


def test_a_checkpoint_refuses_a_changed_initial_field(tmp_path):
    """The fields enter the checkpoint's fingerprint (as the sampled nodal arrays)."""
    def scene(c):
        b = sc.ElasticBody(disk(), STEEL, initial_velocity=lambda x: c * (x - x.mean(axis=1)[:, None]))
        return sc.Scene([b])
    path = tmp_path / "run.ckpt"
    dt = 2e-7
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CourantWarning)
        sc.simulate(scene(50.0), dt=dt, t_end=4 * dt, checkpoint=path, every=2)
        sc.simulate(scene(50.0), dt=dt, t_end=6 * dt, checkpoint=path, resume=True)     # same: resumes
        with pytest.raises(ValueError, match="checkpoint"):
            sc.simulate(scene(50.5), dt=dt, t_end=8 * dt, checkpoint=path, resume=True)
