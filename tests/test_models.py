"""Kinematic models (plane stress, plane strain, axisymmetric) against exact references.

The references are independent of the assembly: closed-form mass, centre and
moments of rectangles, tubes and regular polygons; sums of exact triangle
integrals (Pappus for bodies of revolution); the strain energy of linear
displacement fields, which every element reproduces exactly.
"""
import numpy as np
import pytest
import skfem

import skfem_contact as sc
from skfem_contact.model import models
from skfem_contact.dynamics.timestep import element_bound

MAT = sc.Material(E=2.0e11, nu=0.3, rho=7850.0)
PLANE = ("plane_stress", "plane_strain")
T = 0.02                     # thickness, m


def _rectangle(x0, x1, y0, y1, nx=4, ny=3):
    return skfem.MeshQuad.init_tensor(np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1))


def _element(mesh, kind):
    """The same geometry carried by P1, Q1 or their quadratic versions."""
    if kind == "Q1":
        return mesh
    if kind == "Q2":
        return skfem.MeshQuad2.from_mesh(mesh)
    tri = skfem.MeshTri1(mesh.p, np.hstack([mesh.t[[0, 1, 2]], mesh.t[[0, 2, 3]]]))
    return tri if kind == "P1" else skfem.MeshTri2.from_mesh(tri)


def _disk(refs, radius, centre):
    """``init_circle``: a regular polygon of ``4 * 2^refs`` sides inscribed in the circle."""
    return skfem.MeshTri.init_circle(refs).scaled(radius).translated(centre)


def _triangle_integrals(mesh):
    """Exact ``(int x dA, int x y dA)`` over a P1 mesh, summed triangle by triangle."""
    p = mesh.p[:, mesh.t]                                        # (2, 3, n_triangles)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = 0.5 * np.abs(e1[0] * e2[1] - e1[1] * e2[0])
    x = area * p[0].mean(axis=0)
    xy = area / 12.0 * (p[0].sum(axis=0) * p[1].sum(axis=0) + (p[0] * p[1]).sum(axis=0))
    return x.sum(), xy.sum()


# ------------------------------------------------ mass, centre, inertia
@pytest.mark.parametrize("kind", ["P1", "Q1", "P2", "Q2"])
@pytest.mark.parametrize("model", PLANE)
def test_rectangle_mass_centre_and_inertia_are_exact(model, kind):
    x0, x1, y0, y1 = 0.3, 0.5, -0.1, 0.02
    body = sc.ElasticBody(_element(_rectangle(x0, x1, y0, y1), kind), MAT, model=model, thickness=T)
    w, h = x1 - x0, y1 - y0
    m = MAT.rho * T * w * h
    assert body.mass_total == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(body.com, [(x0 + x1) / 2, (y0 + y1) / 2], rtol=1e-12)
    assert body.inertia.shape == (1, 1)
    assert body.inertia[0, 0] == pytest.approx(m * (w**2 + h**2) / 12.0, rel=1e-12)
    # about the COM the rigid mass is diagonal: the first moments vanish
    M0 = body.rigid_mass(("x", "y", "theta"))
    np.testing.assert_allclose(M0, np.diag([m, m, body.inertia[0, 0]]), rtol=0, atol=1e-12 * m * w)


@pytest.mark.parametrize("model", PLANE)
def test_disk_matches_its_inscribed_polygon_exactly(model):
    refs, R, centre = 3, 0.05, (0.2, -0.7)
    body = sc.ElasticBody(_disk(refs, R, centre), MAT, model=model, thickness=T)
    k = 4 * 2**refs                               # sides of the inscribed regular polygon
    area = 0.5 * k * R**2 * np.sin(2 * np.pi / k)
    polar = k * R**4 / 12.0 * np.sin(2 * np.pi / k) * (2.0 + np.cos(2 * np.pi / k))
    assert body.mass_total == pytest.approx(MAT.rho * T * area, rel=1e-12)
    np.testing.assert_allclose(body.com, centre, rtol=1e-12)
    assert body.inertia[0, 0] == pytest.approx(MAT.rho * T * polar, rel=1e-12)
    # and the polygon is the disk to within its chords: m and J of pi R^2, m R^2 / 2
    assert body.mass_total == pytest.approx(MAT.rho * T * np.pi * R**2, rel=0.01)
    assert body.inertia[0, 0] == pytest.approx(body.mass_total * R**2 / 2, rel=0.01)


@pytest.mark.parametrize("kind", ["P1", "Q1", "P2", "Q2"])
def test_tube_of_revolution_has_the_exact_volume_and_centre_on_the_axis(kind):
    """An (r, z) rectangle is a tube: V = pi (r1^2 - r0^2) H, COM at mid-height on the axis."""
    r0, r1, z0, z1 = 0.01, 0.04, -0.3, -0.25
    body = sc.ElasticBody(_element(_rectangle(r0, r1, z0, z1), kind), MAT, model="axisymmetric")
    m = MAT.rho * np.pi * (r1**2 - r0**2) * (z1 - z0)
    assert body.mass_total == pytest.approx(m, rel=1e-12)
    assert body.com[0] == 0.0
    assert body.com[1] == pytest.approx((z0 + z1) / 2, rel=1e-12)
    assert body.inertia.shape == (0, 0)           # no rotational DOF
    assert body.rigid_labels(True) == ("y",)


def test_half_disk_of_revolution_is_its_polygon_by_pappus():
    """V = 2 pi int r dA and z_G = int r z dA / int r dA, from exact triangle integrals."""
    disk = _disk(3, 0.05, (0.0, 0.1))
    half = disk.remove_elements(np.nonzero(disk.p[0, disk.t].mean(axis=0) < 0.0)[0])
    body = sc.ElasticBody(half, MAT, model="axisymmetric")
    r, rz = _triangle_integrals(half)
    assert body.mass_total == pytest.approx(MAT.rho * 2 * np.pi * r, rel=1e-12)
    assert body.com == pytest.approx([0.0, rz / r], rel=1e-12)
    assert body.mass_total == pytest.approx(MAT.rho * 4 / 3 * np.pi * 0.05**3, rel=0.02)


@pytest.mark.parametrize("model", PLANE + ("axisymmetric",))
def test_lumped_mass_keeps_the_mass_and_the_centre(model):
    mesh = _element(_rectangle(0.0, 0.1, 0.2, 0.23), "Q2")
    kw = {} if model == "axisymmetric" else {"thickness": T}
    cons = sc.ElasticBody(mesh, MAT, model=model, **kw)
    lump = sc.ElasticBody(mesh, MAT, model=model, mass="lumped", **kw)
    assert lump.mass_total == pytest.approx(cons.mass_total, rel=1e-12)
    np.testing.assert_allclose(lump.com, cons.com, rtol=1e-12)


def test_mean_axis_rows_on_the_rigid_modes_give_the_rigid_mass():
    """``M1 Phi = Phi^T M Phi`` on a free body: the rows and M0 come from the same modes."""
    body = sc.ElasticBody(_disk(2, 0.1, (0.3, 0.0)), MAT, model="plane_strain")
    lab = ("x", "y", "theta")
    M1 = body.mean_axis_rows(lab)
    assert M1.shape == (3, body.free_dofs.size)
    np.testing.assert_allclose(M1 @ body.rigid_modes(lab), body.rigid_mass(lab), rtol=1e-12,
                               atol=1e-14 * body.mass_total)


# ------------------------------------------------ stiffness: rigid modes and exact energies
CASES = [(m, k) for m in PLANE + ("axisymmetric",) for k in ("P1", "Q1", "P2", "Q2")]


@pytest.mark.parametrize("model,kind", CASES)
def test_the_frames_rigid_modes_have_no_strain_energy(model, kind):
    mesh = _element(_rectangle(0.02, 0.1, 0.0, 0.05), kind)
    body = sc.ElasticBody(mesh, MAT, model=model, **({} if model == "axisymmetric" else {"thickness": T}))
    Phi = body.rigid_modes(body.rigid_labels(True), free=False)
    K = body.K_full
    scale = abs(K).max() * np.abs(Phi).max(axis=0)
    assert np.all(np.abs(K @ Phi).max(axis=0) <= 1e-12 * scale)
    if model == "axisymmetric":
        # the plane's "x" field is a uniform radial expansion: hoop strain, not a motion
        radial = body.rigid_modes(("x",), free=False)[:, 0]
        assert np.abs(K @ radial).max() > 1e-3 * abs(K).max()


@pytest.mark.parametrize("model,kind", CASES)
def test_a_uniform_strain_has_the_exact_energy(model, kind):
    """Linear displacements are in every element's space and their strain is constant.

    Plane stress: ``u = eps (x, -nu y)``, ``W = E eps^2 / 2``. Plane strain:
    ``u = eps (x, 0)``, ``W = (lambda + 2 mu) eps^2 / 2``. Axisymmetric:
    ``u = eps (r, 0)`` with hoop strain eps, ``W = 2 (lambda + mu) eps^2``.
    """
    x0, x1, y0, y1 = 0.02, 0.1, 0.0, 0.05
    body = sc.ElasticBody(_element(_rectangle(x0, x1, y0, y1), kind), MAT, model=model,
                          **({} if model == "axisymmetric" else {"thickness": T}))
    eps, (lam, mu) = 1e-4, MAT.lame_3d
    u = np.zeros(body.basis.N)
    u[body.node_dofs[0]] = eps * body.mesh.p[0]
    if model == "plane_stress":
        u[body.node_dofs[1]] = -MAT.nu * eps * body.mesh.p[1]
        density, volume = MAT.E * eps**2 / 2, T * (x1 - x0) * (y1 - y0)
    elif model == "plane_strain":
        density, volume = (lam + 2 * mu) * eps**2 / 2, T * (x1 - x0) * (y1 - y0)
    else:
        density, volume = 2 * (lam + mu) * eps**2, np.pi * (x1**2 - x0**2) * (y1 - y0)
    assert 0.5 * u @ (body.K_full @ u) == pytest.approx(density * volume, rel=1e-12)


# ------------------------------------------------ a new model, by subclassing only
class TaperedPlaneStress(models.PlaneStress):
    """Plane stress of a plate whose thickness varies along x: ``t(x) = t0 (1 + a x)``."""

    def __init__(self, t0, a):
        super().__init__(t0)
        self.a = a

    def weight(self, x):
        return self.thickness * (1.0 + self.a * x[0])


def _tapered(a=20.0, **kw):
    mesh = _element(_rectangle(0.0, 0.1, 0.0, 0.01, nx=8, ny=1), "Q1")
    return sc.ElasticBody(mesh, MAT, model=TaperedPlaneStress(T, a), **kw)


def test_a_subclassed_model_changes_mass_and_stiffness_without_touching_the_body():
    L, H, a = 0.1, 0.01, 20.0
    body = _tapered(a)
    assert body.model == "plane_stress" and isinstance(body.kinematics, TaperedPlaneStress)
    mass = MAT.rho * T * H * (L + a * L**2 / 2)                   # int rho t(x) dA
    x_G = (L**2 / 2 + a * L**3 / 3) / (L + a * L**2 / 2)          # int x t / int t
    assert body.mass_total == pytest.approx(mass, rel=1e-12)
    assert body.com[0] == pytest.approx(x_G, rel=1e-12)
    assert body.com[1] == pytest.approx(H / 2, rel=1e-12)
    # the stiffness takes the same measure: a uniform stress E eps in x, energy int W t dA
    eps = 1e-4
    u = np.zeros(body.basis.N)
    u[body.node_dofs[0]] = eps * body.mesh.p[0]
    u[body.node_dofs[1]] = -MAT.nu * eps * body.mesh.p[1]
    assert 0.5 * u @ (body.K_full @ u) == pytest.approx(MAT.E * eps**2 / 2 * mass / MAT.rho, rel=1e-12)
    Phi = body.rigid_modes(body.rigid_labels(True), free=False)
    assert np.abs(body.K_full @ Phi).max() <= 1e-12 * abs(body.K_full).max() * np.abs(Phi).max()


def test_a_subclassed_model_runs_through_the_time_element_and_a_simulation():
    body = _tapered(velocity=(0.5, 0.0), angular_velocity=2.0)
    # the time element re-assembles the element matrices from the model's forms
    assert np.isfinite(element_bound(body))
    res = sc.simulate(sc.Scene([body]), dt=2e-6, t_end=2e-5)
    # free flight: the COM moves at the initial velocity
    np.testing.assert_allclose(res.com_velocity[-1, 0], [0.5, 0.0], rtol=0, atol=1e-9)


def test_model_arguments_are_checked_up_front():
    mesh = _rectangle(0.0, 1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="model must be one of"):
        sc.ElasticBody(mesh, MAT, model="plain_stress")
    with pytest.raises(ValueError, match="thickness: give it to the model"):
        sc.ElasticBody(mesh, MAT, model=models.PlaneStress(0.1), thickness=0.1)
    with pytest.raises(ValueError, match="thickness must be"):
        sc.ElasticBody(mesh, MAT, model=models.PlaneStress(-1.0))
    with pytest.raises(ValueError, match="rigid mode 'z'"):
        sc.ElasticBody(mesh, MAT).rigid_modes(("z",))
