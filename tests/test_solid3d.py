"""3D bodies (``model="solid"``) and the 3D floating frame, without contact (issue 15, part 1).

References, each independent of the code under test:

- a free box spun near its intermediate axis flips (Dzhanibekov): the rigid
  Euler equations conserve the kinetic energy and the spatial angular momentum,
  and their exact solution (Jacobi elliptic functions) gives the time between
  flips, ``2 K(k) / lambda`` (Landau & Lifshitz, Mechanics, sec. 37);
- a bar (nu = 0, square section) moving against a fixed support: the support's
  force is ``rho c v0 A`` with ``c = sqrt(E / rho)`` until the wave has gone to
  the free end and back, and the momentum changes sign at ``t = L / c``;
- a bar pulled by an end traction, damped to rest: the static stretch ``sigma L / E``
  (linear elements carry the linear displacement exactly);
- a free body spinning in free fall: its centre of mass on the parabola
  ``x0 + v0 t + g t^2 / 2`` (the trapezoidal rule is exact for it), and the elastic
  body's frame the same as a rigid body's (the mean-axis rows).
"""
import numpy as np
import pytest
import skfem
from scipy.special import ellipk

import skfem_contact as sc
from skfem_contact.dynamics import checkpoint
from skfem_contact.dynamics.result import csv_columns
from skfem_contact.dynamics.rotation import cayley_so3, expm_so3, rotation_increment

STEEL = sc.Material(E=0.206e12, nu=0.3, rho=7850.0)
UNIT = sc.Material(E=1.0, nu=0.0, rho=1.0)


def box(a=0.3, b=0.2, c=0.1, n=(1, 1, 1), kind=skfem.MeshHex):
    """A box ``[0, a] x [0, b] x [0, c]`` of ``n`` elements per side, named faces."""
    mesh = kind.init_tensor(*(np.linspace(0.0, s, k + 1) for s, k in zip((a, b, c), n)))
    return mesh.with_boundaries({"left": lambda x: x[0] < 1e-12 * a,
                                 "right": lambda x: x[0] > (1.0 - 1e-12) * a})


# -- the free asymmetric body: Dzhanibekov ------------------------------------------
W0 = np.array([0.05, 10.0, 0.0])        # rad/s: near the intermediate axis y of the box


def flip_time(J, omega):
    """Time between two flips (sign changes of the intermediate component) of the rigid
    Euler equations, s: ``2 K(k) / lambda`` with the body's energy and momentum."""
    I = np.diag(J).copy()
    E, L2 = 0.5 * np.sum(I * omega**2), np.sum((I * omega)**2)
    if L2 < 2.0 * E * I[1]:
        I = I[::-1]                 # the motion circles axis 1 rather than 3: swap them
    I1, I2, I3 = I
    lam = np.sqrt((I3 - I2) * (L2 - 2.0 * E * I1) / (I1 * I2 * I3))
    k2 = (I2 - I1) * (2.0 * E * I3 - L2) / ((I3 - I2) * (L2 - 2.0 * E * I1))
    return 2.0 * ellipk(k2) / lam


def spin(dt, flips=10):
    """A rigid box spun at ``W0`` for ``flips`` flips (and a bit): its result and flip time."""
    body = sc.RigidBody(box(), density=1000.0, angular_velocity=W0)
    T = flip_time(body.inertia, W0)
    res = sc.simulate(sc.Scene([body]), dt=dt, t_end=round((flips + 0.6) * T / dt) * dt)
    return body, res, T


def body_spin(res):
    """(n+1, 3) the body-frame angular velocity ``R^T omega``, rad/s."""
    return np.einsum("nji,nj->ni", res.rotation[:, 0], res.angular_velocity[:, 0])


def crossings(t, y):
    """Times where ``y`` changes sign, linearly interpolated, s."""
    i = np.flatnonzero(np.sign(y[1:]) != np.sign(y[:-1]))
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


@pytest.fixture(scope="module")
def flips():
    return {dt: spin(dt) for dt in (8e-3, 4e-3)}


def test_an_asymmetric_body_flips_and_keeps_energy_and_angular_momentum(flips):
    body, res, T = flips[4e-3]
    Om = body_spin(res)
    tc = crossings(res.t, Om[:, 1])
    assert tc.size >= 10                               # ten flips, each a full reversal
    assert Om[:, 1].min() < -0.99 * W0[1] and Om[:, 1].max() > 0.99 * W0[1]
    E = res.energy["kinetic"]
    assert np.abs(E / E[0] - 1.0).max() <= 1e-10       # measured 4e-13
    L = res.angular_momentum[:, 0]                     # the spatial vector, about the origin
    assert np.abs(L - L[0]).max() <= 1e-10 * np.linalg.norm(L[0])   # measured 2e-13
    # and independently of the recorder: R J Omega from the rotations and spins
    Ls = np.einsum("nij,jk,nk->ni", res.rotation[:, 0], body.inertia, Om)
    assert np.abs(Ls - Ls[0]).max() <= 1e-10 * np.linalg.norm(Ls[0])
    # the frame stays a rotation
    R = res.rotation[:, 0]
    assert np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max() <= 1e-13
    assert np.allclose(np.linalg.det(R), 1.0, rtol=0.0, atol=1e-13)


def test_the_flip_time_is_the_elliptic_integral_to_second_order_in_dt(flips):
    """Stated bound: the time between flips within ``(|Omega| dt)^2 / 20`` of the exact
    ``2 K(k) / lambda``; the error falls fourfold when dt halves (a second-order step:
    the discrete orbit lies on the exact one, energy and momentum being kept, and only
    its phase lags). Measured: -6.7e-5 at |Omega| dt = 0.08, -1.7e-5 at 0.04."""
    err = {}
    for dt, (_, res, T) in flips.items():
        period = np.diff(crossings(res.t, body_spin(res)[:, 1])).mean()
        err[dt] = period / T - 1.0
        assert abs(err[dt]) <= (np.linalg.norm(W0) * dt)**2 / 20.0
    assert 3.5 <= err[8e-3] / err[4e-3] <= 4.5


def test_cayley_and_the_exponential_map_keep_energy_in_one_step():
    """Both increments keep the kinetic energy of a torque-free step to round-off (the
    choice between them is by the flip time; see rotation.INCREMENT), and with a torque
    its energy changes by exactly ``N . Theta``."""
    J = np.array([[2.0, 0.1, 0.0], [0.1, 3.0, 0.2], [0.0, 0.2, 5.0]])
    Jinv = np.linalg.inv(J)
    w, N, dt = np.array([0.3, 2.0, -1.0]), np.array([0.5, -0.2, 0.1]), 0.05
    for Q in (cayley_so3, expm_so3):
        for torque in (np.zeros(3), N):
            th = rotation_increment(J, Jinv, w, torque, dt, increment=Q)
            w1 = 2.0 * th / dt - w
            dE = 0.5 * w1 @ J @ w1 - 0.5 * w @ J @ w
            assert abs(dE - torque @ th) <= 1e-14 * (w @ J @ w)
            # the spatial momentum: R_{n+1} Pi_{n+1} = R_n (Pi_n + dt N) with R_n = I
            assert np.allclose(Q(th) @ (J @ w1), J @ w + dt * torque, rtol=1e-14, atol=0.0)


def test_a_too_long_step_for_the_spin_is_refused():
    J = np.diag([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="dt: the rotation step did not converge"):
        rotation_increment(J, np.linalg.inv(J), np.array([5.0, 50.0, 0.0]), np.zeros(3), 1.0)


# -- the elastic body's frame -----------------------------------------------------
def test_an_elastic_body_spinning_in_free_fall_is_a_rigid_one_on_the_parabola():
    """A free elastic hex box (mean-axis rows, six of them) and the rigid box of the same
    mesh and density, spun and thrown under gravity: the same rotation (the inertia
    ``Phi^T M Phi`` is the rigid body's), no deformation (a uniform gravity strains a free
    body nowhere, and the spin-deformation coupling is neglected, as in the paper), and
    the centre of mass on the exact parabola."""
    g, v0 = np.array([0.0, 0.0, -9.81]), np.array([1.0, 0.5, 3.0])
    mesh = box(n=(2, 2, 1))
    soft = sc.ElasticBody(mesh, sc.Material(E=1e7, nu=0.3, rho=1000.0), velocity=v0,
                          angular_velocity=W0)
    hard = sc.RigidBody(mesh, density=1000.0, velocity=v0, angular_velocity=W0)
    dt, n = 4e-3, 150
    a, b = (sc.simulate(sc.Scene([x], gravity=g), dt=dt, t_end=n * dt) for x in (soft, hard))
    assert sc.Scene([soft]).effects()["bodies"][0]["mean_axis"]
    assert np.abs(a.energy["strain"]).max() <= 1e-20 * a.energy["kinetic"][0]
    assert np.abs(a.rotation - b.rotation).max() <= 1e-12
    assert np.abs(a.angular_velocity - b.angular_velocity).max() <= 1e-12 * np.linalg.norm(W0)
    t = a.t[:, None]
    exact = soft.com + v0 * t + 0.5 * g * t**2
    scale = np.abs(exact - soft.com).max()
    assert np.abs(a.com_position[:, 0] - exact).max() <= 1e-12 * scale
    assert np.abs(a.momentum[:, 0] - soft.mass_total * (v0 + g * t)).max() \
        <= 1e-12 * soft.mass_total * np.linalg.norm(v0 + g * a.t[-1])
    assert np.abs(a.energy_drift).max() <= 1e-10


def test_a_free_elastic_body_pushed_off_centre_keeps_newton_and_its_energy_ledger():
    """A traction along z on one end of a free elastic box turns it (the load has a moment)
    and deforms it: the momentum is the load's impulse ``F t`` exactly (the trapezoidal
    rule), and kinetic plus strain energy is the loads' work (the rotation's share
    ``N . Theta`` exactly: see dynamics/rotation.py) to round-off."""
    mesh = box(n=(4, 1, 1))
    body = sc.ElasticBody(mesh, sc.Material(E=1e6, nu=0.3, rho=1000.0),
                          tractions={"right": (0.0, 0.0, 1e3)})
    assert sc.Scene([body]).effects()["bodies"][0]["rotation"]
    res = sc.simulate(sc.Scene([body]), dt=2e-4, t_end=0.1)
    F = np.array([0.0, 0.0, 1e3 * 0.2 * 0.1])                        # N
    p = res.momentum[:, 0]
    assert np.abs(p - F * res.t[:, None]).max() <= 1e-12 * np.linalg.norm(F) * res.t[-1]
    assert res.energy["strain"].max() > 1e-3 * res.energy["kinetic"].max()   # it deforms
    assert np.abs(res.rotation[-1, 0] - np.eye(3)).max() > 1e-2              # and turns
    assert np.abs(res.energy_drift).max() <= 1e-10


def test_what_the_neglected_spin_stretch_would_add_is_small_and_measured():
    """The frame neglects the coupling of spin and deformation (as the paper): a bar spun
    about a transverse axis does not stretch. What that misses, measured on the body's own
    K and M: the static centrifugal stretch under ``omega^2 M r`` (the six mean-axis rows
    holding the frame) adds ``dJ = 2 sum_M r . u`` to the inertia. The 1D bar's exact
    value is ``(omega L / c)^2 / 5`` of J; the hex bar gives 0.997 of it (nu = 0)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    L, a, w = 1.0, 0.05, 0.1                     # omega L / c = 0.1
    body = sc.ElasticBody(box(L, a, a, n=(32, 1, 1)), UNIT)
    x = body.basis.doflocs - body.com[:, None]
    comp = np.argmax(body._translations, axis=1)
    r = np.where(comp < 2, x[comp, np.arange(body.basis.N)], 0.0)     # (x, y, 0): about z
    rows = body.M_full @ body.rigid_modes(body.rigid_labels(True), free=False)
    A = sp.bmat([[body.K_full, sp.csr_matrix(rows)], [sp.csr_matrix(rows.T), None]]).tocsc()
    u = spla.spsolve(A, np.concatenate([w**2 * (body.M_full @ r), np.zeros(6)]))[:body.basis.N]
    J = r @ (body.M_full @ r)
    missed = 2.0 * r @ (body.M_full @ u) / J
    assert abs(missed / ((w * L)**2 / 5.0) - 1.0) <= 1e-2


# -- supports, tractions, damping, both masses ---------------------------------------
@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_a_bar_against_a_support_carries_the_wave_speed(mass):
    """A hex bar, nu = 0, square section, moving at v0 onto a support at x = 0, at CFL 1:
    the support's force is rho c v0 A over the wave's round trip (measured: 2.5e-4
    low, consistent mass; 6.9e-4 low, lumped), and the momentum is zero at t = L / c
    (the wave has stopped the whole bar), within one step."""
    L, a, n, v0 = 1.0, 0.05, 32, 0.01
    bar = sc.ElasticBody(box(L, a, a, n=(n, 1, 1)), UNIT, mass=mass, supports={"left": "xyz"},
                         velocity=(-v0, 0.0, 0.0))
    dt, c = L / n, 1.0                                   # c = sqrt(E / rho), CFL 1
    res = sc.simulate(sc.Scene([bar]), dt=dt, t_end=2.5)
    ref = UNIT.rho * c * v0 * a * a
    plateau = (res.force_time > 0.2) & (res.force_time < 1.8)
    assert abs(res.reactions[plateau, 0, 0].mean() / ref - 1.0) <= 1e-2
    assert np.abs(res.reactions[plateau, 0, 1:]).max() <= 1e-12 * ref     # nu = 0: no lateral force
    p = res.momentum[:, 0, 0]
    assert abs(crossings(res.t, p)[0] - L / c) <= dt
    assert np.abs(res.energy_drift).max() <= 1e-10


@pytest.mark.parametrize("kind", [skfem.MeshHex, skfem.MeshTet])
def test_a_damped_bar_pulled_by_a_traction_comes_to_the_static_stretch(kind):
    """The same bar, held at x = 0 and pulled by a traction sigma on x = L, with Rayleigh
    damping: it comes to rest at the exact static stretch ``u = sigma x / E`` (linear
    elements carry it exactly), whose mean is ``sigma L / 2 E``; the work of the traction
    is then twice the strain energy, the rest having been damped."""
    # a stocky bar: a slender tet bar's slow bending mode (the tets couple it to the
    # pull) is overdamped by alpha and creeps (4e-6 left at t = 40 with a = L / 10)
    L, a, sigma = 1.0, 0.4, 1e-3
    mesh = box(L, a, a, n=(8, 1, 1), kind=kind)
    bar = sc.ElasticBody(mesh, UNIT, supports={"left": "xyz"}, tractions={"right": (sigma, 0, 0)},
                         damping=(1.0, 0.02))
    res = sc.simulate(sc.Scene([bar]), dt=1.0 / 16.0, t_end=40.0)
    mean_u = res.com_position[-1, 0, 0] - bar.com[0]
    assert abs(mean_u / (sigma * L / 2.0) - 1.0) <= 1e-8          # measured 6e-10
    assert np.abs(res.com_position[-1, 0, 1:] - bar.com[1:]).max() <= 1e-8 * mean_u
    strain = 0.5 * sigma**2 / UNIT.E * L * a * a
    assert abs(res.energy["strain"][-1] / strain - 1.0) <= 1e-8
    assert abs(-res.energy["potential"][-1] / (2.0 * strain) - 1.0) <= 1e-8


def test_a_3d_bar_of_nu_0_is_the_2d_plane_stress_bar():
    """nu = 0 decouples the section: a hex bar one element across, a moving support and a
    traction given in time, runs as the 2D plane-stress bar of the same section (a second
    code path's answer: the 2D model), the out-of-plane motion zero."""
    from skfem_contact.model.meshes import bar as bar2d
    L, a = 1.0, 0.1
    move = (lambda t: (1e-3 * np.sin(t), 0.0)), (lambda t: (1e-3 * np.sin(t), 0.0, 0.0))
    pull = (lambda t: (0.0, 1e-4 * t)), (lambda t: (0.0, 1e-4 * t, 0.0))
    flat = sc.ElasticBody(bar2d(L, a, 8, 1), UNIT, model="plane_stress", thickness=a,
                          supports={"left": ("xy", move[0])}, tractions={"right": pull[0]})
    solid = sc.ElasticBody(box(L, a, a, n=(8, 1, 1)), UNIT, supports={"left": ("xyz", move[1])},
                           tractions={"right": pull[1]})
    r2, r3 = (sc.simulate(sc.Scene([b]), dt=1 / 8, t_end=2.0) for b in (flat, solid))
    scale = np.abs(r2.com_position[:, 0] - flat.com).max()
    assert np.abs(r3.com_position[:, 0, :2] - r2.com_position[:, 0]).max() <= 1e-10 * scale
    assert np.abs(r3.com_position[:, 0, 2] - solid.com[2]).max() <= 1e-10 * scale
    for key in ("kinetic", "strain", "potential"):
        e = r2.energy[key]
        assert np.abs(r3.energy[key] - e).max() <= 1e-10 * np.abs(e).max()
    assert np.abs(r3.reactions[:, 0, :2] - r2.reactions[:, 0]).max() \
        <= 1e-10 * np.abs(r2.reactions).max()


@pytest.mark.parametrize("kind", [skfem.MeshHex, skfem.MeshTet])
def test_the_3d_stiffness_is_elasticity_with_six_rigid_modes(kind):
    """The solid's stiffness (written on gradients) is the textbook form on sym_grad to
    round-off, and its null space is exactly the six rigid modes of the frame."""
    from skfem.helpers import sym_grad
    from skfem_contact.model import forms
    body = sc.ElasticBody(box(n=(2, 2, 1), kind=kind), STEEL)
    lam, mu = STEEL.lame_3d
    ref = skfem.asm(forms.elasticity(lam, mu, lambda u, x: (sym_grad(u), None),
                                     lambda x: 1.0 + 0.0 * x[0]), body.basis)
    assert abs(body.K_full - ref).max() <= 1e-14 * abs(ref).max()
    ev = np.linalg.eigvalsh(body.K_full.toarray())
    assert np.sum(np.abs(ev) <= 1e-10 * ev.max()) == 6
    Phi = body.rigid_modes(body.rigid_labels(True), free=False)
    assert np.abs(body.K_full @ Phi).max() <= 1e-12 * abs(body.K_full).max()


def test_a_body_force_in_three_components_is_the_resultant():
    mesh = box(n=(2, 1, 1))
    f = (1.0, -2.0, 3.0)
    b = sc.ElasticBody(mesh, STEEL, body_force=f)
    per_axis = b.F_full[b.node_dofs].sum(axis=1)
    assert np.allclose(per_axis, np.array(f) * 0.3 * 0.2 * 0.1, rtol=1e-12, atol=0.0)


# -- what the scene says, and what a checkpoint sees -----------------------------------
def test_effects_name_the_six_rigid_dofs_and_why():
    spinning = sc.RigidBody(box(), density=1.0, angular_velocity=(0.0, 1.0, 0.0))
    still = sc.ElasticBody(box(), STEEL)
    held = sc.ElasticBody(box(), STEEL, supports={"left": "xyz"})
    fx = sc.Scene([spinning, still, held]).effects()["bodies"]
    assert fx[0]["rigid"] == ["x", "y", "z", "rx", "ry", "rz"] and "all 6" in fx[0]["rigid_why"]
    assert fx[1]["rigid"] == ["x", "y", "z"] and "not the rotations" in fx[1]["rigid_why"]
    assert fx[2]["rigid"] == [] and "supported" in fx[2]["rigid_why"]
    # a load with a moment about any axis turns the body
    pushed = sc.ElasticBody(box(), STEEL, tractions={"right": (0.0, 0.0, 1e3)})
    assert sc.Scene([pushed]).effects()["bodies"][0]["rotation"]


def test_a_checkpoint_fingerprints_the_spin_vector():
    info = dict(dt=1e-3, beta=0.5, gamma=0.5)

    def key(w):
        return checkpoint.fingerprint(sc.Scene([sc.RigidBody(box(), density=1.0,
                                                             angular_velocity=w)]), info)
    assert key((0.0, 1.0, 0.0)) == key((0.0, 1.0, 0.0))
    assert key((0.0, 1.0, 0.0)) != key((0.0, 1.0, 1e-9))


# -- refusals ----------------------------------------------------------------------
TRI = skfem.MeshTri.init_tensor([0.0, 1.0], [0.0, 1.0])


@pytest.mark.parametrize("model", ["plane_stress", "plane_strain", "axisymmetric"])
def test_a_2d_model_on_a_3d_mesh_is_refused(model):
    with pytest.raises(ValueError, match=f"model: '{model}' is a 2D model"):
        sc.ElasticBody(box(), STEEL, model=model)


def test_solid_on_a_2d_mesh_is_refused():
    with pytest.raises(ValueError, match="model: 'solid' is a 3D model"):
        sc.ElasticBody(TRI, STEEL, model="solid")


@pytest.mark.parametrize("mesh, match", [
    # quadratic meshes are carried (tests/test_quadratic3d.py); still refused: a
    # quadratic mesh of its vertices only, and an element the solid model does not carry
    (skfem.MeshTet2.init_tensor(*[np.linspace(0.0, 1.0, 3)] * 3), "mesh: a MeshTet2 of 48 "
     "elements needs 125 nodes, it has 27"),
    (skfem.MeshHex2.init_tensor(*[np.linspace(0.0, 1.0, 3)] * 3), "mesh: a MeshHex2 of 8 "
     "elements needs 125 nodes, it has 27"),
    (skfem.MeshWedge1(), "mesh: MeshWedge1"),
])
def test_3d_meshes_the_solid_cannot_carry_are_refused(mesh, match):
    with pytest.raises(ValueError, match=match):
        sc.ElasticBody(mesh, STEEL)


@pytest.mark.parametrize("kwargs, match", [
    (dict(velocity=(1.0, 0.0)), "velocity must be three"),
    (dict(angular_velocity=1.0), "angular_velocity must be three"),
    (dict(angular_velocity=(0.0, np.nan, 0.0)), "angular_velocity must be three finite"),
    (dict(body_force=(0.0, -1.0)), "body_force must be three"),
    (dict(tractions={"right": (1.0, 0.0)}), r"tractions\['right'\] must be three"),
    (dict(supports={"left": "xw"}), r"supports\['left'\]: components must be"),
    (dict(thickness=0.1), "thickness: a 3D body has no thickness"),
    (dict(material=sc.AnisotropicMaterial(np.eye(3), rho=1.0)),
     "material: an AnisotropicMaterial is 2D"),
])
def test_bad_3d_arguments_are_refused(kwargs, match):
    material = kwargs.pop("material", STEEL)
    with pytest.raises(ValueError, match=match):
        sc.ElasticBody(box(), material, **kwargs)


def test_a_spin_vector_on_a_2d_body_is_refused():
    with pytest.raises(ValueError, match="angular_velocity must be one finite number"):
        sc.ElasticBody(TRI, STEEL, angular_velocity=(0.0, 0.0, 1.0))


def test_a_scene_of_2d_and_3d_bodies_and_a_2d_gravity_in_3d_are_refused():
    with pytest.raises(ValueError, match="bodies: a scene holds 2D or 3D bodies"):
        sc.Scene([sc.ElasticBody(box(), STEEL), sc.ElasticBody(TRI, STEEL)])
    with pytest.raises(ValueError, match="gravity must be three"):
        sc.Scene([sc.ElasticBody(box(), STEEL)], gravity=(0.0, -9.81))


# -- initial fields: split by the mean-axis conditions in 3D --------------------------
def _prepared(body):
    stepper, state, _ = sc.prepare(sc.Scene([body]), dt=1e-4)
    return stepper.system, state


def test_a_rigidly_turned_initial_field_is_the_frame_and_no_deformation():
    """An initial displacement that is a rigid rotation ``R0`` and a shift ``d``, and a
    velocity that is a rigid spin ``w0`` and a drift ``v0`` (both of the displaced body):
    the split gives the frame exactly those (``R0``, ``x_G = com + d``, spin ``w0`` in
    the global frame) and no deformation."""
    R0, d = expm_so3(np.array([0.3, -0.2, 0.5])), np.array([0.01, 0.02, -0.03])
    w0, v0 = np.array([1.0, -2.0, 0.5]), np.array([0.1, 0.0, 0.2])
    mesh = box(n=(2, 2, 1))
    com = sc.ElasticBody(mesh, STEEL).com

    def u(x):
        return R0 @ (x - com[:, None]) + com[:, None] + d[:, None] - x

    def udot(x):
        return v0[:, None] + np.cross(w0, R0 @ (x - com[:, None]), axis=0)
    body = sc.ElasticBody(mesh, STEEL, initial_displacement=u, initial_velocity=udot)
    sysm, state = _prepared(body)
    assert np.abs(state.theta[0] - R0).max() <= 1e-13
    assert np.abs(state.X[0] - (com + d)).max() <= 1e-13 * body.size
    assert np.abs(state.V).max() <= 1e-13 * body.size
    assert np.abs(state.Udot[:3] - v0).max() <= 1e-13 * np.linalg.norm(v0)
    assert np.abs(sysm.spins(state.Udot, state.theta)[0] - w0).max() <= 1e-13 * np.linalg.norm(w0)
    assert np.abs(state.Vdot).max() <= 1e-12 * np.linalg.norm(w0) * body.size


def test_a_general_initial_field_is_split_exactly():
    """Any field: the frame and the deformation give back the given nodal positions and
    velocities (``x_G + R (r0 + v)``, ``xdot_G + omega x R (r0 + v) + R vdot``), and the
    deformation meets the six mean-axis conditions, to round-off."""
    from skfem_contact.dynamics.system import body_fields
    rng = np.random.default_rng(3)
    mesh = box(n=(2, 2, 1), kind=skfem.MeshTet)
    u0 = 1e-2 * rng.standard_normal(mesh.p.shape)
    ud0 = rng.standard_normal(mesh.p.shape)
    body = sc.ElasticBody(mesh, STEEL, initial_displacement=u0, initial_velocity=ud0)
    sysm, state = _prepared(body)
    disp, vel = body_fields(sysm, 0, state)
    assert np.abs(disp - u0).max() <= 1e-13 * body.size
    assert np.abs(vel - ud0).max() <= 1e-13 * np.abs(ud0).max()
    rows = body.mean_axis_rows(sysm.labels[0], sysm.body_M[0])
    assert np.abs(rows @ state.V).max() <= 1e-13 * body.mass_total * body.size
    assert np.abs(rows @ state.Vdot).max() <= 1e-13 * body.mass_total * np.abs(ud0).max()


def test_a_3d_result_saves_and_loads(tmp_path):
    body = sc.RigidBody(box(), density=1000.0, angular_velocity=W0)
    res = sc.simulate(sc.Scene([body]), dt=1e-2, t_end=0.1)
    npz, _ = res.save(tmp_path / "spin")
    back = sc.load(npz)
    assert np.array_equal(back.rotation, res.rotation)
    assert np.array_equal(back.angular_momentum, res.angular_momentum)
    names, table = csv_columns(res)
    assert "rotation_zx_body 0" in names and "angular_velocity_z_body 0" in names
    col = table[:, names.index("rotation_zx_body 0")]
    assert np.array_equal(col, res.rotation[:, 0, 2, 0])


def test_a_3d_run_continues_from_its_final_state():
    """Two halves, the second from the first's ``final_state``, are the whole run."""
    body = sc.ElasticBody(box(n=(2, 1, 1)), sc.Material(E=1e6, nu=0.3, rho=1000.0),
                          angular_velocity=W0, tractions={"right": (0.0, 0.0, 1e2)})
    scene = sc.Scene([body])
    whole = sc.simulate(scene, dt=1e-3, t_end=0.2)
    half = sc.simulate(scene, dt=1e-3, t_end=0.1)
    rest = sc.simulate(scene, dt=1e-3, t_end=0.2, initial_state=half.final_state)
    assert np.array_equal(rest.rotation[-1], whole.rotation[-1])
    assert np.array_equal(rest.com_position[-1], whole.com_position[-1])
    assert sc.Scene([body]).initial_poses()[0][1].shape == (3, 3)


def test_a_3d_run_resumes_from_its_checkpoint(tmp_path):
    """A checkpointed run stopped half way and resumed gives the uninterrupted histories."""
    def scene():
        return sc.Scene([sc.RigidBody(box(), density=1000.0, angular_velocity=W0)])
    path = tmp_path / "spin.ckpt"
    whole = sc.simulate(scene(), dt=4e-3, t_end=0.4)
    sc.simulate(scene(), dt=4e-3, t_end=0.2, checkpoint=path, every=10)
    resumed = sc.simulate(scene(), dt=4e-3, t_end=0.4, checkpoint=path, every=10, resume=True)
    assert np.array_equal(resumed.rotation, whole.rotation)
    assert np.array_equal(resumed.angular_momentum, whole.angular_momentum)
