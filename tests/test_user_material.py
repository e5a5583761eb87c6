"""A user's own constitutive model: an anisotropic C, a skfem BilinearForm, or assembled K and M.

References: the exact 1D wave of a block whose C decouples the axes (C12 = C13 =
C23 = 0: a uniform compression along y stresses nothing else, so the block's
motion is a 1D bar's, plateau ``rho c A v0`` with ``c = sqrt(C22 / rho)``); and
the isotropic run of ``Material``, which a textbook C, a plain scikit-fem form
and plain scikit-fem matrices must reproduce to round-off.
"""
import dataclasses
import warnings

import numpy as np
import pytest
from skfem import Basis, BilinearForm, ElementQuad1, ElementTriP1, ElementVector, asm
from skfem.helpers import dot
from skfem.models.elasticity import lame_parameters, linear_elasticity

import skfem_contact as sc
from skfem_contact.apps import io
from skfem_contact.dynamics.simulate import courant_number
from skfem_contact.model.meshes import bar

RHO, W, H, V0 = 1000.0, 0.05, 0.1, 0.1          # kg/m^3, m, m, m/s
ORTHO = np.array([[4e9, 0.0, 0.0], [0.0, 1e9, 0.0], [0.0, 0.0, 0.3e9]])   # Pa
E, NU = 1e9, 0.3


def _at_rest_with(body, u):
    """A result of ``body`` at rest whose last snapshot has the displacement ``u`` (2, n)."""
    res = sc.simulate(sc.Scene([body]), dt=1e-6, t_end=2e-6, fields_every=1)
    return dataclasses.replace(res, fields=res.fields[:-1] + [dict(res.fields[-1], displacement=[u])])


def _run(body, surface, plane, dt, t_end, **kw):
    scene = sc.Scene([body], [sc.Contact(body, plane, surface)])
    return sc.simulate(scene, dt=dt, t_end=round(t_end / dt) * dt, **kw)


def _plateau(res, T):
    t, F = res.force_time, res.contact_force[:, 0]
    return F[(t >= 0.2 * T) & (t <= 0.8 * T)].mean()


@pytest.mark.parametrize("axis", ["y", "x"])
def test_an_orthotropic_block_lands_with_the_plateau_of_its_own_wave_speed(axis):
    # flat on its bottom: c from C22 (1000 m/s); on its side against a wall: C11 (2000 m/s)
    n = 20
    if axis == "y":
        mesh, c, surface = bar(W, H, 4, n), np.sqrt(ORTHO[1, 1] / RHO), "bottom"
        plane, v = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0)), (0.0, -V0)
    else:
        mesh, c, surface = bar(H, W, n, 4), np.sqrt(ORTHO[0, 0] / RHO), "left"
        plane, v = sc.RigidPlane(point=(0.0, 0.0), normal=(1.0, 0.0)), (-V0, 0.0)
    body = sc.ElasticBody(mesh, sc.AnisotropicMaterial(ORTHO, RHO), model="plane_stress",
                          velocity=v)
    T = 2.0 * H / c
    res = _run(body, surface, plane, dt=H / n / c, t_end=1.5 * T)
    exact = RHO * c * W * V0                     # 5000 N flat, 10000 N on its side
    assert _plateau(res, T) == pytest.approx(exact, rel=2e-3)
    # the momentum it gains is the contact's impulse (forces over the steps, and jumps)
    k = {"x": 0, "y": 1}[axis]
    gained = body.mass_total * (res.com_velocity[-1, 0, k] - v[k])
    impulse = res.contact_force[1:, 0].sum() * (H / n / c) + res.impulse[:, 0].sum()
    assert gained == pytest.approx(impulse, rel=1e-9)
    assert res.com_velocity[-1, 0, k] * v[k] < 0.0              # it bounced


def _iso_voigt(model):
    """A textbook isotropic C, Voigt (xx, yy, [tt,] xy) with engineering shear."""
    lam, mu = lame_parameters(E, NU)
    if model == "plane_stress":
        d = E / (1.0 - NU**2)
        return np.array([[d, NU * d, 0.0], [NU * d, d, 0.0], [0.0, 0.0, mu]])
    n = 4 if model == "axisymmetric" else 3
    C = np.full((n, n), lam)
    C[-1, :] = C[:, -1] = 0.0
    C[np.arange(n - 1), np.arange(n - 1)] = lam + 2 * mu
    C[-1, -1] = mu
    return C


@pytest.mark.parametrize("model", ["plane_stress", "plane_strain", "axisymmetric"])
def test_an_isotropic_c_assembles_the_materials_stiffness(model):
    mesh = bar(0.04, 0.02, 4, 2, origin=(0.01, 0.0))
    iso = sc.ElasticBody(mesh, sc.Material(E, NU, RHO), model=model)
    voigt = sc.ElasticBody(mesh, sc.AnisotropicMaterial(_iso_voigt(model), RHO), model=model)
    assert abs(voigt.K_full - iso.K_full).max() <= 1e-12 * abs(iso.K_full).max()
    assert abs(voigt.M_full - iso.M_full).max() == 0.0
    assert voigt.dilatational_speed == pytest.approx(iso.dilatational_speed, rel=1e-12)


def _strike_scene(body):
    # a spinning block hits a tilted-free floor off-centre: rotation, several contact episodes
    floor = sc.RigidPlane(point=(0.0, -1e-4), normal=(0.0, 1.0))
    return sc.Scene([body], [sc.Contact(body, floor, "bottom")])


def _body(material, **kw):
    mesh = bar(W, H, 4, 8)
    return sc.ElasticBody(mesh, material, model="plane_strain", velocity=(0.2, -1.0),
                          angular_velocity=3.0, **kw)


def _same_run(a, b, rel=2e-12):
    # 1.1e-12 of the largest force since the force LCP is answered by exact solves on guessed
    # active sets (Stepper._warm_start) from the first contact step: the two stiffnesses'
    # round-off, through -Q11 on the corner rows; 1e-12 held before (loosened, reported)
    for name in ("contact_force", "com_position", "com_velocity", "rotation", "angular_velocity"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.abs(x - y).max() <= rel * np.abs(x).max(), name
    assert np.abs(a.energy["total"] - b.energy["total"]).max() <= rel * a.energy["total"][0]


@pytest.fixture(scope="module")
def material_run():
    body = _body(sc.Material(E, NU, RHO))
    dt = 0.5 * body.h_min / body.dilatational_speed
    return dt, sc.simulate(_strike_scene(body), dt=dt, t_end=150 * dt)


@pytest.fixture(scope="module")
def skfem_matrices():
    """K and M of the block by plain scikit-fem (its own elasticity model, our mass form)."""
    basis = Basis(bar(W, H, 4, 8), ElementVector(ElementQuad1()))

    @BilinearForm
    def mass(u, v, w):
        return RHO * dot(u, v)

    return basis, asm(linear_elasticity(*lame_parameters(E, NU)), basis), mass


def test_an_isotropic_c_runs_as_the_material(material_run):
    dt, ref = material_run
    # the scene tests rotation and several contact steps: the spin changes by the contact
    assert ref.stats["lcp_solves"] > 10 and abs(ref.angular_velocity[-1, 0] - 3.0) > 0.03
    res = sc.simulate(_strike_scene(_body(sc.AnisotropicMaterial(_iso_voigt("plane_strain"), RHO))),
                      dt=dt, t_end=150 * dt)
    _same_run(ref, res)


def test_a_users_skfem_form_runs_as_the_material(material_run, skfem_matrices):
    dt, ref = material_run
    _, _, mass = skfem_matrices
    form = linear_elasticity(*lame_parameters(E, NU))
    with_density = sc.simulate(_strike_scene(_body(form, density=RHO)), dt=dt, t_end=150 * dt)
    _same_run(ref, with_density)
    with_mass_form = sc.simulate(_strike_scene(_body(form, mass=mass)), dt=dt, t_end=150 * dt)
    _same_run(ref, with_mass_form)


def test_matrices_from_plain_skfem_run_as_the_material(material_run, skfem_matrices):
    dt, ref = material_run
    basis, K, mass = skfem_matrices
    body = sc.ElasticBody.from_matrices(basis, K, asm(mass, basis), model="plane_strain",
                                        velocity=(0.2, -1.0), angular_velocity=3.0)
    own = _body(sc.Material(E, NU, RHO))
    # the floating frame follows from the given M: mass, centre of mass, M0, mean-axis rows
    assert body.mass_total == pytest.approx(RHO * W * H, rel=1e-12)
    assert np.allclose(body.com, (W / 2, H / 2), rtol=0.0, atol=1e-12 * H)
    labels = ("x", "y", "theta")
    assert np.allclose(body.rigid_mass(labels), own.rigid_mass(labels), rtol=1e-12, atol=0.0)
    assert np.allclose(body.mean_axis_rows(labels), own.mean_axis_rows(labels), rtol=0,
                       atol=1e-12 * abs(own.mean_axis_rows(labels)).max())
    # (J_G of a W x H block: m (W^2 + H^2) / 12)
    assert body.inertia[0, 0] == pytest.approx(RHO * W * H * (W**2 + H**2) / 12, rel=1e-12)
    _same_run(ref, sc.simulate(_strike_scene(body), dt=dt, t_end=150 * dt))


def test_damping_of_given_matrices_is_the_materials(material_run, skfem_matrices):
    # Rayleigh damping C = alpha M + beta K is built from whatever K and M the body has
    dt, _ = material_run
    basis, K, mass = skfem_matrices
    kw = dict(model="plane_strain", velocity=(0.2, -1.0), angular_velocity=3.0,
              damping=(50.0, 1e-6))
    own = sc.ElasticBody(basis.mesh, sc.Material(E, NU, RHO), **kw)
    # the material's own matrices, handed over: the same run to the last bit
    given = sc.ElasticBody.from_matrices(basis, own.K_full, own.M_full, **kw)
    ref = sc.simulate(_strike_scene(own), dt=dt, t_end=150 * dt)
    assert ref.energy["total"][-1] < 0.99 * ref.energy["total"][0]       # it does damp
    _same_run(ref, sc.simulate(_strike_scene(given), dt=dt, t_end=150 * dt), rel=0.0)


def test_lumping_a_given_mass_gives_the_materials_lumped_mass(skfem_matrices):
    basis, K, mass = skfem_matrices
    given = sc.ElasticBody.from_matrices(basis, K, asm(mass, basis), mass="lumped")
    own = sc.ElasticBody(basis.mesh, sc.Material(E, NU, RHO), mass="lumped")
    assert abs(given.M_full - own.M_full).max() <= 1e-15 * own.M_full.max()


def test_a_stiffer_given_mass_moves_the_floating_frame(skfem_matrices):
    # a mass twice as dense at the top: the centre of mass is where that M puts it
    basis, K, mass = skfem_matrices

    @BilinearForm
    def graded(u, v, w):
        return RHO * (1.0 + w.x[1] / H) * dot(u, v)

    body = sc.ElasticBody(basis.mesh, linear_elasticity(*lame_parameters(E, NU)), mass=graded)
    # int y (1 + y/H) dy / int (1 + y/H) dy over [0, H] = (1/2 + 1/3) / (3/2) H = 5/9 H
    assert body.com[1] == pytest.approx(5.0 / 9.0 * H, rel=1e-12)
    assert body.mass_total == pytest.approx(1.5 * RHO * W * H, rel=1e-12)


# ------------------------------------------------------------- what depends on the material
def test_the_courant_number_uses_the_anisotropic_wave_speed():
    body = sc.ElasticBody(bar(W, H, 4, 8), sc.AnisotropicMaterial(ORTHO, RHO), model="plane_stress")
    cfl, dt1 = courant_number(sc.Scene([body]), 1e-6)
    # the fastest plane wave runs along x: sqrt(C11 / rho) = 2000 m/s
    assert dt1 == pytest.approx(body.h_min / 2000.0, rel=1e-9)


@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_a_form_body_counts_its_courant_number_from_omega_max(mass):
    # without a C the estimate is omega_max dt / 2: exact for a uniform lumped bar, and
    # never below the wave-speed count of the same material (it warns no later)
    from skfem import MeshTri
    for mesh in (bar(1.0, 1.0 / 16, 16, 1), bar(W, H, 4, 8), MeshTri.init_sqsymmetric().refined(2)):
        for nu in (0.0, 0.3):
            own = sc.ElasticBody(mesh, linear_elasticity(*lame_parameters(E, nu)), density=RHO,
                                 mass=mass)
            ref = sc.ElasticBody(mesh, sc.Material(E, nu, RHO), mass=mass)
            ratio = courant_number(sc.Scene([own]), 1e-6)[0] / courant_number(sc.Scene([ref]), 1e-6)[0]
            assert 1.0 - 1e-9 <= ratio <= 2.6
            if mass == "lumped" and nu == 0.0 and mesh.t.shape[1] == 16:
                assert ratio == pytest.approx(1.0, rel=1e-9)


def test_locking_is_seen_in_an_isotropic_c_as_in_the_material():
    mesh = bar(W, H, 2, 2)
    for nu, locks in ((0.3, False), (0.47, True)):
        lam, mu = lame_parameters(E, nu)
        C = np.array([[lam + 2 * mu, lam, 0], [lam, lam + 2 * mu, 0], [0, 0, mu]])
        for material in (sc.Material(E, nu, RHO), sc.AnisotropicMaterial(C, RHO)):
            with warnings.catch_warnings(record=True) as seen:
                warnings.simplefilter("always")
                sc.ElasticBody(mesh, material, model="plane_strain")
            assert any(issubclass(w.category, sc.LockingWarning) for w in seen) == locks


def test_a_monoclinic_c_keeps_the_rotation_of_a_symmetric_landing():
    # C23 != 0 couples e_yy to shear: a flat landing's compression shears the block and it
    # turns; the rotation switch must see the stiffness, not only the mesh's symmetry
    mono = ORTHO.copy()
    mono[1, 2] = mono[2, 1] = 0.3e9
    plane = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    dt = H / 8 / 2000.0
    runs = {}
    for C, on in ((ORTHO, False), (mono, True)):
        for rotation in ("auto", False):
            body = sc.ElasticBody(bar(W, H, 4, 8), sc.AnisotropicMaterial(C, RHO), model="plane_stress",
                                  velocity=(0.0, -V0), rotation=rotation)
            scene = sc.Scene([body], [sc.Contact(body, plane, "bottom")])
            if rotation == "auto":
                assert scene.rotation_reason(body)[0] == on
            runs[on, rotation] = sc.simulate(scene, dt=dt, t_end=80 * dt)
    assert np.abs(runs[True, "auto"].rotation).max() > 1e-5          # it does turn (9e-5 rad)
    # and leaving the rotation out would have changed the forces
    F, F_off = runs[True, "auto"].contact_force, runs[True, False].contact_force
    assert np.abs(F - F_off).max() > 1e-5 * F.max()


def test_stress_of_an_anisotropic_body_is_c_times_the_strain():
    # a uniform strain e_yy = s at rest: stress = C[:, 1] s (plane stress, zz = 0)
    body = sc.ElasticBody(bar(W, H, 2, 2), sc.AnisotropicMaterial(ORTHO, RHO), model="plane_stress")
    s = 1e-4
    out = io.nodal_stress(_at_rest_with(body, np.vstack([0 * body.mesh.p[1],
                                                                 s * body.mesh.p[1]])), -1, 0)
    for key, want in (("xx", ORTHO[0, 1] * s), ("yy", ORTHO[1, 1] * s), ("xy", ORTHO[2, 1] * s)):
        assert np.allclose(out[key], want, rtol=0.0, atol=1e-9 * ORTHO[1, 1] * s), key
    assert np.all(out["zz"] == 0.0)


@pytest.mark.parametrize("model", ["plane_stress", "plane_strain", "axisymmetric"])
def test_stress_of_an_isotropic_c_is_the_materials(model):
    # a non-affine field (hoop strain too): C e in the Voigt order of each model
    mesh = bar(0.04, 0.02, 4, 2, origin=(0.01, 0.0))
    x, y = mesh.p
    u = 1e-4 * np.vstack([x**2 + x * y, x * y**2 / 0.02])
    out = [io.nodal_stress(_at_rest_with(sc.ElasticBody(mesh, m, model=model), u), -1, 0)
           for m in (sc.Material(E, NU, RHO), sc.AnisotropicMaterial(_iso_voigt(model), RHO))]
    scale = np.abs(out[0]["xx"]).max()
    for key in ("xx", "yy", "xy") + (("zz", "von_mises") if model != "plane_strain" else ()):
        assert np.abs(out[1][key] - out[0][key]).max() <= 1e-13 * scale, key
    if model == "plane_strain":      # a 3x3 C has no out-of-plane row: not known, not 0
        assert np.all(np.isnan(out[1]["zz"])) and np.all(np.isnan(out[1]["von_mises"]))


def test_stress_of_a_form_body_is_refused():
    form = linear_elasticity(*lame_parameters(E, NU))
    body = sc.ElasticBody(bar(W, H, 2, 2), form, density=RHO)
    with pytest.raises(ValueError, match="constitutive matrix"):
        io.nodal_stress(_at_rest_with(body, 0.0 * body.mesh.p), -1, 0)


def test_a_changed_user_form_is_refused_on_resume(tmp_path):
    def run(E_form, **kw):
        body = sc.ElasticBody(bar(W, H, 2, 4), linear_elasticity(*lame_parameters(E_form, NU)),
                              density=RHO, velocity=(0.0, -V0))
        plane = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
        return _run(body, "bottom", plane, dt=2e-5, t_end=2e-4, checkpoint=tmp_path / "r.ckpt", **kw)
    run(E)
    # the same code with another closure value inside skfem's form object: K differs
    with pytest.raises(ValueError, match="checkpoint"):
        run(2 * E, resume=True)


def test_changed_matrices_are_refused_on_resume(tmp_path, skfem_matrices):
    basis, K, mass = skfem_matrices
    M = asm(mass, basis)

    def run(K, **kw):
        body = sc.ElasticBody.from_matrices(basis, K, M, velocity=(0.0, -V0))
        plane = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
        return _run(body, "bottom", plane, dt=2e-5, t_end=2e-4, checkpoint=tmp_path / "m.ckpt", **kw)
    run(K)
    with pytest.raises(ValueError, match="checkpoint"):
        run(1.01 * K, resume=True)


# ------------------------------------------------------------- refusals, each naming its argument
def test_a_non_symmetric_or_indefinite_c_is_refused():
    bad = ORTHO.copy()
    bad[0, 1] = 1e8
    with pytest.raises(ValueError, match="^C must be symmetric"):
        sc.AnisotropicMaterial(bad, RHO)
    indefinite = np.array([[1e9, 2e9, 0.0], [2e9, 1e9, 0.0], [0.0, 0.0, 1e9]])
    with pytest.raises(ValueError, match="^C must be positive definite"):
        sc.AnisotropicMaterial(indefinite, RHO)
    with pytest.raises(ValueError, match="^C must be a 3x3"):
        sc.AnisotropicMaterial(np.eye(2), RHO)
    with pytest.raises(ValueError, match="^rho"):
        sc.AnisotropicMaterial(ORTHO, -1.0)
    with pytest.raises(ValueError, match="^material: C is 3x3 but a axisymmetric body needs 4x4"):
        sc.ElasticBody(bar(W, H, 2, 2), sc.AnisotropicMaterial(ORTHO, RHO), model="axisymmetric")


def test_bad_matrices_are_refused(skfem_matrices):
    basis, K, mass = skfem_matrices
    M = asm(mass, basis)
    N = basis.N
    with pytest.raises(ValueError, match=rf"^K must be an \({N}, {N}\) matrix"):
        sc.ElasticBody.from_matrices(basis, K[:-2, :-2], M)
    with pytest.raises(ValueError, match=rf"^M must be an \({N}, {N}\) matrix"):
        sc.ElasticBody.from_matrices(basis, K, np.ones(N))
    skew = K.tolil()
    skew[0, 1] += 1e-6 * abs(K).max()
    with pytest.raises(ValueError, match="^K must be symmetric"):
        sc.ElasticBody.from_matrices(basis, skew.tocsr(), M)
    # K + M resists every rigid motion: not a free body's stiffness
    with pytest.raises(ValueError, match="^K: the stiffness must not resist rigid motion"):
        sc.ElasticBody.from_matrices(basis, K + 1e-3 * abs(K).max() * M / abs(M).max(), M)
    d = np.linalg.eigvalsh(M.toarray())
    with pytest.raises(ValueError, match="^M must be positive definite"):
        sc.ElasticBody.from_matrices(basis, K, M - 1.5 * d[0] * np.eye(N))
    with pytest.raises(ValueError, match="^M must be finite"):
        sc.ElasticBody.from_matrices(basis, K, M * np.nan)
    with pytest.raises(ValueError, match="^basis: K and M must be on the body's vector basis"):
        sc.ElasticBody.from_matrices(_other_basis(basis), K, M)
    with pytest.raises(ValueError, match="^from_matrices: a RigidBody has no stiffness"):
        sc.RigidBody.from_matrices(basis, K, M)


def _other_basis(basis):
    from skfem import ElementQuad2
    return Basis(basis.mesh, ElementVector(ElementQuad2()))


def test_bad_forms_and_densities_are_refused(skfem_matrices):
    basis, K, mass = skfem_matrices
    form = linear_elasticity(*lame_parameters(E, NU))
    mesh = basis.mesh
    with pytest.raises(ValueError, match="^density: with a stiffness form"):
        sc.ElasticBody(mesh, form)
    with pytest.raises(ValueError, match="^density: with a stiffness form"):
        sc.ElasticBody(mesh, form, density=RHO, mass=mass)
    with pytest.raises(ValueError, match="^density: the material carries"):
        sc.ElasticBody(mesh, sc.Material(E, NU, RHO), density=RHO)
    with pytest.raises(ValueError, match="^mass: a mass form goes with a stiffness form"):
        sc.ElasticBody(mesh, sc.Material(E, NU, RHO), mass=mass)
    with pytest.raises(ValueError, match="^density must be a finite number > 0"):
        sc.ElasticBody(mesh, form, density=0.0)

    @BilinearForm
    def springs(u, v, w):                     # ties every point to the ground: not elasticity
        return 1e9 * dot(u, v)

    with pytest.raises(ValueError, match="^material: the stiffness must not resist rigid motion"):
        sc.ElasticBody(mesh, springs, density=RHO)
    # held by a support it has no rigid motion: an elastic foundation is a model like any
    sc.ElasticBody(mesh, springs, density=RHO, supports={"left": "xy"})

    @BilinearForm
    def negative(u, v, w):
        return -RHO * dot(u, v)

    with pytest.raises(ValueError, match="^mass must be positive definite"):
        sc.ElasticBody(mesh, form, mass=negative)
    with pytest.raises(ValueError, match="^material must be a skfem_contact.Material"):
        sc.ElasticBody(mesh, K)


def test_a_rescaled_scene_checks_the_same(skfem_matrices):
    # every check is relative: K and M scaled by 1e6 and 1e-6 pass and fail alike
    basis, K, mass = skfem_matrices
    M = asm(mass, basis)
    for s in (1e-6, 1.0, 1e6):
        sc.ElasticBody.from_matrices(basis, s * K, s * M)
        with pytest.raises(ValueError, match="^K: the stiffness"):
            sc.ElasticBody.from_matrices(basis, s * (K + 1e-6 * abs(K).max() * M / abs(M).max()),
                                         s * M)
