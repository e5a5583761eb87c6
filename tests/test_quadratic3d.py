"""Quadratic 3D bodies (MeshTet2, MeshHex2; issue 15): the element, the contact, the output.

Every surface node is a check point (vertices, edge mid-nodes, MeshHex2's face
centres); a target face is its linear pieces through its nodes (a 6-node
triangle four triangles, a 9-node quad four quads). References, each
independent of the code under test:

- the elastic energy ``1/2 int e : C : e dV`` and kinetic ``1/2 int rho |u|^2 dV``
  of a linear and a quadratic displacement field by Gauss quadrature on the
  (sheared) box, with no finite element: a quadratic field is in the P2 / Q2
  space, so ``u^T K u`` and ``u^T M u`` hold them to round-off; the six rigid
  motions are ``K``'s whole null space (its eigenvalues);
- Newton's second law and the energy ledger of a free body pushed off centre;
- the paper's bars in 3D: the 1D plateau ``rho c A v0 / 2`` and, on Q2 hexes,
  this library's 2D plane-stress Q2 answer force for force (nu = 0);
- the gap rows against central differences of the exact gap; momentum in an
  impact of two quadratic bodies; the energy never rising;
- VTK's documented node order of ``tetra10`` / ``hexahedron27`` and scikit-fem's
  own ``to_meshio``; Hooke's law for the nodal stress of a quadratic field.
"""
import numpy as np
import pytest
import skfem

import skfem_contact as sc
from skfem_contact.apps import io
from skfem_contact.apps.paper import BARS, bar_metrics, bar_reference, cfl_dt, whole_steps
from skfem_contact.model.meshes import quadratic
from test_contact3d import _row_check, box, check_face_rows_against_the_exact_gap

MAT = sc.Material(E=1.0e3, nu=0.3, rho=2.0)
KINDS = {"Tet2": skfem.MeshTet, "Hex2": skfem.MeshHex}
#: a shear with det 1.02 > 0: the elements stay affine images of the reference cell
SHEAR = np.array([[1.0, 0.3, 0.1], [0.0, 1.0, -0.2], [0.0, 0.15, 1.0]])


def qbox(kind, a=0.3, b=0.2, c=0.1, n=(2, 2, 1), origin=(0.0, 0.0, 0.0)):
    """A quadratic box (``box`` of test_contact3d through ``meshes.quadratic``), named faces."""
    return quadratic(box(a, b, c, n=n, origin=origin, kind=KINDS[kind]))


def sheared(kind, n=(2, 1, 1)):
    """The unit box of ``n`` elements mapped by :data:`SHEAR`, quadratic."""
    lin = KINDS[kind].init_tensor(*(np.linspace(0.0, 1.0, k + 1) for k in n))
    return quadratic(type(lin)(SHEAR @ lin.p, lin.t))


# -- the element: rigid modes, a linear and a quadratic field --------------------------------
def _fields(seed):
    """A linear and a quadratic displacement field (callables of x (3, n) -> (3, n)) and
    their gradients, from random coefficients."""
    rng = np.random.default_rng(seed)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 3, 3))
    B = 0.5 * (B + np.swapaxes(B, 1, 2))             # u_i = A_ij x_j + B_ijk x_j x_k
    lin = (lambda x: A @ x, lambda x: np.broadcast_to(A[:, :, None], (3, 3, x.shape[1])))
    quad = (lambda x: A @ x + np.einsum("ijk,jn,kn->in", B, x, x),
            lambda x: A[:, :, None] + 2.0 * np.einsum("ijk,kn->ijn", B, x))
    return lin, quad


def _gauss_box(f):
    """``int f dV`` over the sheared unit box, 3 Gauss points per axis: exact to degree 5."""
    s, w = np.polynomial.legendre.leggauss(3)
    s, w = 0.5 * (s + 1.0), 0.5 * w
    xi = np.array(np.meshgrid(s, s, s, indexing="ij")).reshape(3, -1)
    wt = np.einsum("i,j,k->ijk", w, w, w).reshape(-1)
    return float(np.sum(wt * f(SHEAR @ xi)) * np.linalg.det(SHEAR))


@pytest.mark.parametrize("kind", ["Tet2", "Hex2"])
def test_the_stiffness_has_six_rigid_modes_and_is_exact_on_quadratic_fields(kind):
    body = sc.ElasticBody(sheared(kind), MAT)
    K, M, x = body.K_full.toarray(), body.M_full, body.mesh.p
    lam, mu = MAT.lame_3d
    eig = np.linalg.eigvalsh(K)
    assert np.sum(eig < 1e-10 * eig[-1]) == 6 and eig[6] > 1e-4 * eig[-1]
    Phi = body.rigid_modes(body.rigid_labels(True), free=False)
    assert np.abs(K @ Phi).max() <= 1e-10 * np.abs(K).max()
    for u, grad in _fields(7):
        U = np.zeros(body.basis.N)
        for c in range(3):
            U[body.node_dofs[c]] = u(x)[c]

        def density(y):
            e = 0.5 * (grad(y) + np.swapaxes(grad(y), 0, 1))
            return lam * np.einsum("iin->n", e) ** 2 + 2.0 * mu * np.einsum("ijn,ijn->n", e, e)
        strain = _gauss_box(density)
        kinetic = _gauss_box(lambda y: MAT.rho * (u(y) ** 2).sum(axis=0))
        assert U @ K @ U == pytest.approx(strain, rel=1e-11)
        assert U @ (M @ U) == pytest.approx(kinetic, rel=1e-11)


@pytest.mark.parametrize("kind", ["Tet2", "Hex2"])
def test_the_hrz_lumped_mass_is_positive_where_row_sums_are_not(kind):
    """HRZ scales the consistent diagonal to each component's total mass: positive on P2
    and Q2, where row sums give the P2 vertices negative mass; the total and the centre
    of mass stay exact."""
    body = sc.ElasticBody(sheared(kind), MAT, mass="lumped")
    consistent = sc.ElasticBody(sheared(kind), MAT)
    d = body.M_full.diagonal()
    volume = np.linalg.det(SHEAR)
    assert d.min() > 0.0
    assert body.mass_total == pytest.approx(MAT.rho * volume, rel=1e-12)
    assert np.allclose(body.com, consistent.com, rtol=0.0, atol=1e-12)
    rows = np.asarray(consistent.M_full.sum(axis=1)).ravel()
    if kind == "Tet2":
        assert rows[consistent.node_dofs[0, :consistent.mesh.nvertices]].max() < 0.0


@pytest.mark.parametrize("kind, mass", [("Tet2", "consistent"), ("Hex2", "consistent"),
                                        ("Tet2", "lumped")])
def test_a_free_quadratic_body_pushed_off_centre_keeps_newton_and_its_energy_ledger(kind, mass):
    """As test_solid3d's linear one: the momentum is the impulse ``F t`` exactly, the energy
    the loads' work to round-off, and the body turns and deforms."""
    body = sc.ElasticBody(qbox(kind, 0.2, 0.1, 0.1, n=(2, 1, 1)),
                          sc.Material(E=1e6, nu=0.3, rho=1000.0), mass=mass,
                          tractions={"right": (0.0, 0.0, 1e3)})
    res = sc.simulate(sc.Scene([body]), dt=2e-4, t_end=0.04)
    F = np.array([0.0, 0.0, 1e3 * 0.1 * 0.1])
    assert np.abs(res.momentum[:, 0] - F * res.t[:, None]).max() <= 1e-12 * np.linalg.norm(F) * res.t[-1]
    assert res.energy["strain"].max() > 1e-3 * res.energy["kinetic"].max()
    assert np.abs(res.rotation[-1, 0] - np.eye(3)).max() > 1e-3
    assert np.abs(res.energy_drift).max() <= 1e-10


# -- contact --------------------------------------------------------------------------------
@pytest.mark.parametrize("kind, checks", [("Tet2", 9 * 9), ("Hex2", 9 * 9)])
def test_every_surface_node_is_a_check_point_and_a_face_is_its_pieces(kind, checks):
    """A 4 x 4 face: 9 x 9 surface nodes (vertices, mid-nodes, Q2 face centres) check; the
    target pieces (4 per face) tile it: their areas sum to the face's, their normals out."""
    from skfem_contact.model import facets
    body = sc.ElasticBody(qbox(kind, 0.4, 0.4, 0.1, n=(4, 4, 1)), MAT)
    floor = sc.RigidPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0))
    c = sc.Contact(body, floor, surface_a="bottom")
    assert c.check_vertices.size == checks
    assert np.allclose(body.mesh.p[2, c.check_vertices], 0.0)
    surf = facets.Surface(body.mesh, sc.model.bodies.boundary_facets(body.mesh, "bottom"),
                          body.kinematics)
    x = surf.placed(body.mesh.p)
    A, B, C = (x[:, surf.tri[k]] for k in range(3))
    cross = np.cross(B - A, C - A, axis=0)
    assert np.all(cross[2] < 0.0)                              # outward: down
    assert 0.5 * np.linalg.norm(cross, axis=0).sum() == pytest.approx(0.16, rel=1e-12)
    faces = 16 * (2 if kind == "Tet2" else 1)
    assert surf.tri.shape[1] == faces * 4 * (1 if kind == "Tet2" else 4)
    assert io.tributary_areas(c).sum() == pytest.approx(0.16, rel=1e-12)


@pytest.mark.parametrize("kind", ["Tet2", "Hex2"])
def test_plane_and_sphere_rows_of_a_quadratic_body_are_the_derivatives_of_the_exact_gap(kind):
    b = sc.ElasticBody(qbox(kind, n=(2, 2, 2)), MAT, rotation=True)
    normal, point = np.array([1.0, -2.0, 3.0]) / np.sqrt(14.0), np.array([0.1, 0.0, -0.4])
    plane = sc.RigidPlane(point=tuple(point), normal=tuple(normal))
    assert _row_check(sc.Scene([b], [sc.Contact(b, plane)]),
                      lambda x: normal @ (point[:, None] - x), b.size) < 1e-8
    centre, r = b.com + (0.0, 0.0, -0.9), 0.7
    ball = sc.RigidSphere(center=tuple(centre), radius=r)
    assert _row_check(sc.Scene([b], [sc.Contact(b, ball)]),
                      lambda x: r - np.linalg.norm(x - centre[:, None], axis=0), b.size) < 1e-7


def test_a_quadratic_ball_dropped_on_a_plane_does_not_sink_or_gain_energy():
    """A MeshTet2 ball (scikit-fem's init_ball, mid-nodes on the chords) on a rigid plane:
    it bounces back up, the penetration is round-off and the energy never rises."""
    mesh = quadratic(skfem.MeshTet.init_ball(1))
    ball = sc.ElasticBody(mesh, sc.Material(E=1e3, nu=0.3, rho=1.0), velocity=(0.0, 0.0, -0.1))
    floor = sc.RigidPlane(point=(0.0, 0.0, mesh.p[2].min()), normal=(0.0, 0.0, 1.0))
    res = sc.simulate(sc.Scene([ball], [sc.Contact(ball, floor)]), dt=0.01, t_end=1.5,
                      fields_every=10)
    assert res.contact_force.max() > 0.0 and res.com_velocity[-1, 0, 2] > 0.05
    for k, snap in enumerate(res.fields):       # a node carrying force shows a pressure
        rows = snap["contact"][0]
        loaded = np.asarray(rows["vertices"], dtype=np.int64)[np.asarray(rows["P"]) > 0.0]
        assert np.all(io.contact_pressure(res, k, 0)[loaded] > 0.0)
    E = res.energy["total"]
    assert (E - E[0]).max() <= 1e-12 * E[0]
    assert res.penetration.max() < 1e-9 * ball.h_min


@pytest.mark.parametrize("kinds", [("Tet2", "Hex2"), ("Hex2", "Tet2")])
def test_node_to_face_rows_between_quadratic_bodies_are_the_derivatives_of_the_exact_gap(kinds):
    """Box a's left face over box b's right face (b's quadratic faces in their pieces; a's
    check points fall inside them, on their edges and on b's mid-nodes), both bodies turned
    and moved, a deformed: the rows against central differences of ``n_b . (q - P)``, the
    distance of a's check points to b's face plane (test_contact3d's linear test)."""
    a = sc.ElasticBody(qbox(kinds[0], 0.2, 0.12, 0.06, n=(1, 2, 1), origin=(0.31, 0.04, 0.02)),
                       MAT, rotation=True, name="a")
    b = sc.ElasticBody(qbox(kinds[1], n=(1, 2, 1)), MAT, rotation=True, name="b")
    assert check_face_rows_against_the_exact_gap(a, b) == 15      # a's 3 x 5 face nodes


def test_an_off_centre_impact_of_two_quadratic_bodies_keeps_momentum():
    """A Hex2 box striking a Tet2 box on a quarter of their faces (offset in y and z), the
    default two passes: momentum to round-off, the energy never rising; the angular
    momentum within test_contact3d's first-order bound ``sum(P) dt r_max |omega|_max dt``
    (measured 35 and 40 times below it, 2.7e-5 and 1.2e-5 kg m^2/s at dt = 1 and 0.5 ms),
    the penetration within the slip of turning faces (conftest's ROT)."""
    from conftest import ROT
    mat = sc.Material(E=1e6, nu=0.3, rho=1000.0)
    errs = []
    for dt in (1e-3, 5e-4):
        a = sc.ElasticBody(qbox("Hex2", 0.2, 0.1, 0.1, n=(2, 1, 1)), mat, velocity=(1.0, 0.0, 0.0))
        b = sc.ElasticBody(qbox("Tet2", 0.2, 0.1, 0.1, n=(2, 1, 1), origin=(0.2, 0.05, 0.03)), mat)
        scene = sc.Scene([a, b], contacts=[sc.Contact(a, b, surface_a="right", surface_b="left")])
        res = sc.simulate(scene, dt=dt, t_end=0.03)
        p, L = res.momentum.sum(axis=1), res.angular_momentum.sum(axis=1)
        assert np.abs(p - p[0]).max() < 1e-8 * np.abs(p[0]).max()
        assert res.com_velocity[-1, 1, 0] > 0.5                  # b was struck and moves on
        spin = np.linalg.norm(res.angular_velocity, axis=2).max()
        bound = res.contact_force.sum() * dt * max(a.radius, b.radius) * spin * dt
        errs.append(np.linalg.norm(L - L[0], axis=1).max())
        assert spin > 3.0 and errs[-1] < bound
        E = res.energy["total"]
        assert E.max() <= E[0] * (1.0 + 1e-12)
        assert res.penetration.max() <= ROT * 1.0 * dt
    assert 1.5 < errs[0] / errs[1] < 4.5            # first order (or better) in dt


# -- the paper's bars in 3D on quadratic elements ----------------------------------------------
def _qbar(kind, L, n, x0, side):
    mesh = KINDS[kind].init_tensor(np.linspace(x0, x0 + L, n + 1), np.linspace(0.0, side, 2),
                                   np.linspace(0.0, side, 2))
    return quadratic(mesh.with_boundaries({"left": lambda x: x[0] < x0 + 1e-9 * L,
                                           "right": lambda x: x[0] > x0 + L - 1e-9 * L}))


@pytest.fixture(scope="module", params=["Hex2", "Tet2"])
def bars(request):
    """The paper's bars (nu = 0, square section of 2e-4 m^2), 8 + 16 quadratic elements
    (17 nodes along bar 1), one across; CFL 1 on the node spacing, as the 2D quadratic bars."""
    kind, n1 = request.param, 8
    side = np.sqrt(BARS["height"] * BARS["thickness"])
    steel = sc.Material(E=BARS["E"], nu=0.0, rho=BARS["rho"])
    b1 = sc.ElasticBody(_qbar(kind, BARS["L1"], n1, 0.0, side), steel,
                        velocity=(BARS["v0"], 0.0, 0.0))
    b2 = sc.ElasticBody(_qbar(kind, BARS["L2"], 2 * n1, BARS["L1"], side), steel)
    scene = sc.Scene([b1, b2], contacts=[sc.Contact(b1, b2, surface_a="right", surface_b="left")])
    dt = cfl_dt(2 * n1)
    return kind, scene, sc.simulate(scene, dt=dt, t_end=whole_steps(BARS["t_end"], dt)), dt


def test_the_paper_bars_on_quadratic_3d_elements_give_the_1d_plateau(bars):
    """Measured: plateau +0.35 % (Hex2), +0.15 % (Tet2) of 40.2 N; held to 1 %, the 2D
    quadratic bars' bound. Duration within 1.5 % (both +0.6 %), energy kept to 1 % and
    never rising, penetration round-off. On Hex2 the run is the 2D plane-stress Q2 run of
    the same grid force for force (nu = 0: the section moves as one)."""
    kind, scene, res, dt = bars
    got = bar_metrics(res)
    F_exact, T_exact = bar_reference()
    assert scene.contacts[0].check_vertices.size == 9
    assert abs(got["plateau_force"] / F_exact - 1.0) < 0.01
    assert abs(got["duration"] / T_exact - 1.0) < 0.015
    assert got["energy_ratio"] >= 0.99 and got["max_energy_ratio"] <= 1.0 + 1e-12
    assert res.penetration.max() < 1e-9 * scene.bodies[0].h_min
    if kind == "Hex2":
        from skfem_contact.model.meshes import bar
        steel = sc.Material(E=BARS["E"], nu=0.0, rho=BARS["rho"])

        def flat(L, n, x0, **kw):
            return sc.ElasticBody(quadratic(bar(L, BARS["height"], n, origin=(x0, 0.0))), steel,
                                  model="plane_stress", thickness=BARS["thickness"], **kw)
        a, b = flat(BARS["L1"], 8, 0.0, velocity=(BARS["v0"], 0.0)), flat(BARS["L2"], 16, BARS["L1"])
        two = sc.simulate(sc.Scene([a, b], [sc.Contact(a, b, surface_a="right", surface_b="left")]),
                          dt=dt, t_end=res.t[-1])
        assert np.abs(res.contact_force[:, 0] - two.contact_force[:, 0]).max() < 1e-9 * F_exact


def test_the_quadratic_bars_pass_their_momentum_on(bars):
    kind, scene, res, dt = bars
    m = np.array([b.mass_total for b in scene.bodies])
    exact = BARS["rho"] * BARS["height"] * BARS["thickness"] * np.array([BARS["L1"], BARS["L2"]])
    assert m == pytest.approx(exact, rel=1e-12)
    p = res.momentum.sum(axis=1)[:, 0]
    assert np.abs(p - p[0]).max() < 1e-10 * abs(p[0])


# -- output ---------------------------------------------------------------------------------
#: VTK's node order (vtkQuadraticTetra, vtkTriQuadraticHexahedron documentation): the
#: corners' pairs of the mid-edge nodes, and the hexahedron's faces of nodes 20-25
VTK_TET10_EDGES = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]
VTK_HEX27_EDGES = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5),
                   (2, 6), (3, 7)]
VTK_HEX27_FACES = [(0, 4, 7, 3), (1, 2, 6, 5), (0, 1, 5, 4), (3, 2, 6, 7), (0, 1, 2, 3),
                   (4, 5, 6, 7)]


@pytest.mark.parametrize("kind", ["Tet2", "Hex2"])
def test_quadratic_cells_are_written_in_vtks_node_order(kind):
    from skfem.io.meshio import to_meshio
    lin = box(n=(2, 2, 1), kind=KINDS[kind])
    mesh = quadratic(type(lin)(lin.p + 0.01 * np.sin(7.0 * lin.p[[1, 2, 0]]), lin.t))  # no grid
    (cell_type, cells), = io._cells(mesh)
    x = mesh.p[:, cells.T]                                       # (3, nodes per cell, n)
    if kind == "Tet2":
        assert cell_type == "tetra10"
        pairs, faces = VTK_TET10_EDGES, []
        vol = np.einsum("in,in->n", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], axis=0),
                        x[:, 3] - x[:, 0])
    else:
        assert cell_type == "hexahedron27"
        pairs, faces = VTK_HEX27_EDGES, VTK_HEX27_FACES
        assert np.allclose(x[:, 26], x[:, :8].mean(axis=1))
        # VTK's hexahedron: 0-1-2-3 counter-clockwise seen from 4-7 (a positive volume)
        vol = np.einsum("in,in->n", np.cross(x[:, 1] - x[:, 0], x[:, 3] - x[:, 0], axis=0),
                        x[:, 4] - x[:, 0])
    assert np.all(vol > 0.0)
    first = 4 if kind == "Tet2" else 8
    for k, (i, j) in enumerate(pairs):                           # mid-node of its edge
        assert np.allclose(x[:, first + k], 0.5 * (x[:, i] + x[:, j]))
    for k, face in enumerate(faces):                             # centre of its face
        assert np.allclose(x[:, 20 + k], x[:, list(face)].mean(axis=1))
    ref = to_meshio(mesh).cells[0].data                          # scikit-fem's own export
    if kind == "Hex2":
        assert np.array_equal(cells, ref)
    else:       # the same nodes, scikit-fem's tetrahedra not all turned VTK's way
        assert np.array_equal(np.sort(cells, axis=1), np.sort(ref, axis=1))


def test_linear_tetrahedra_are_written_positively_oriented():
    """VTK's tetrahedron has 0-1-2 counter-clockwise seen from 3; scikit-fem's
    init_tensor turns half of its tetrahedra the other way (negative volume in ParaView)."""
    mesh = skfem.MeshTet.init_tensor(*[np.linspace(0.0, 1.0, 3)] * 3)
    (cell_type, cells), = io._cells(mesh)
    x = mesh.p[:, cells.T]
    vol = np.einsum("in,in->n", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], axis=0),
                    x[:, 3] - x[:, 0]) / 6.0
    assert cell_type == "tetra" and np.all(vol > 0.0) and vol.sum() == pytest.approx(1.0)
    assert np.array_equal(np.sort(cells, axis=1), np.sort(mesh.t.T, axis=1))


def _strained(kind):
    """A free quadratic box at rest with the displacement ``s (x'^2 - <x'^2>, 0, 0)`` about its
    centre (no rigid part: its mean and its moments vanish), one snapshot."""
    mesh = qbox(kind, 0.2, 0.2, 0.2, n=(2, 2, 2), origin=(-0.1, -0.1, -0.1))
    s = 1e-3

    def u0(x):
        return np.vstack([s * (x[0] ** 2 - 0.01 / 3.0), 0.0 * x[0], 0.0 * x[0]])
    body = sc.ElasticBody(mesh, MAT, initial_displacement=u0)
    res = sc.simulate(sc.Scene([body]), dt=1e-6, t_end=1e-6, fields_every=1)
    return body, res, s


@pytest.mark.parametrize("kind", ["Tet2", "Hex2"])
def test_the_nodal_stress_of_a_quadratic_field_is_hookes_law_at_every_node(kind):
    """``u_x = s x^2``: ``e_xx = 2 s x``, linear, so its stress is in the P2 / Q2 space and the
    projection returns Hooke's law exactly at vertices, mid-nodes and centres alike."""
    body, res, s = _strained(kind)
    lam, mu = MAT.lame_3d
    x = body.mesh.p[0]
    got = io.nodal_stress(res, 0, 0)
    assert got["xx"].shape == (body.mesh.p.shape[1],)
    scale = (lam + 2 * mu) * 2 * s * 0.1
    assert np.abs(got["xx"] - (lam + 2 * mu) * 2 * s * x).max() < 1e-9 * scale
    assert np.abs(got["yy"] - lam * 2 * s * x).max() < 1e-9 * scale
    assert np.abs(got["zz"] - lam * 2 * s * x).max() < 1e-9 * scale
    for c in ("xy", "yz", "xz"):
        assert np.abs(got[c]).max() < 1e-9 * scale


@pytest.mark.parametrize("kind", ["Tet2", "Hex2"])
def test_a_quadratic_run_exports_its_quadratic_cells_and_every_nodes_fields(kind, tmp_path):
    meshio = pytest.importorskip("meshio")
    body, res, s = _strained(kind)
    pvd = io.export_vtk(res, tmp_path)
    back = meshio.read(tmp_path / "run_0_0.vtu")
    assert pvd.exists() and back.cells[0].type == {"Tet2": "tetra10", "Hex2": "hexahedron27"}[kind]
    assert back.points.shape[0] == body.mesh.p.shape[1]
    assert np.allclose(back.point_data["displacement"][:, 0], res.fields[0]["displacement"][0][0])
    pytest.importorskip("h5py")
    io.export_xdmf(res, tmp_path / "run.xdmf")
    with meshio.xdmf.TimeSeriesReader(tmp_path / "run.xdmf") as reader:
        points, cells = reader.read_points_cells()
    assert cells[0].type == back.cells[0].type and np.array_equal(cells[0].data, back.cells[0].data)


@pytest.mark.parametrize("kind", ["Hex2", "Tet2"])
def test_a_quadratic_bar_on_a_wall_has_the_exact_pressure_at_every_end_node(kind):
    """The unit bar (nu = 0, 0.05 x 0.05 section) on a wall, as test_quadratic's 2D one: the
    pressure ``rho c v0 = 0.01 Pa``. The areas are the quadratic shapes' ``int phi dA``, so
    on Hex2 (forces 1 : 4 : 16 at corners, mid-nodes, centre) it is uniform to round-off;
    on Tet2 the vertices, which a uniform pressure leaves unloaded, show their mid-nodes'
    mean. P2's dispersion ripples as in 2D; the mean is exact."""
    mesh = quadratic(KINDS[kind].init_tensor(np.linspace(0.0, 1.0, 17), *[np.linspace(0, 0.05, 2)] * 2))
    body = sc.ElasticBody(mesh, sc.Material(E=1.0, nu=0.0, rho=1.0), velocity=(0.01, 0.0, 0.0))
    wall = sc.RigidPlane(point=(1.0, 0.0, 0.0), normal=(-1.0, 0.0, 0.0))
    c = sc.Contact(body, wall)
    res = sc.simulate(sc.Scene([body], contacts=[c]), dt=1 / 32, t_end=2.5, fields_every=8)
    right = np.nonzero(np.isclose(body.mesh.p[0], 1.0))[0]
    assert right.size == 9
    mid = [k for k, f in enumerate(res.fields) if 0.2 < f["t"] < 1.8]
    p = np.array([io.contact_pressure(res, k, 0)[right] for k in mid])
    if kind == "Hex2":
        assert np.ptp(p, axis=1).max() <= 1e-9 * 0.01
    else:                               # measured 6.3 %: the tetrahedra are not symmetric
        assert np.ptp(p, axis=1).max() <= 0.08 * 0.01
    assert np.abs(p - 0.01).max() <= 0.08 * 0.01      # measured 6.4 % (Hex2), 7.0 % (Tet2)
    assert p.mean() == pytest.approx(0.01, rel=0.01)
    assert io.tributary_areas(c).sum() == pytest.approx(4 * 0.05 + 2 * 0.05**2, rel=1e-12)


def test_plot_snapshot_draws_a_quadratic_body_by_its_pieces():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    from skfem_contact.apps.plots import plot_snapshot
    body, res, s = _strained("Hex2")
    ax = plot_snapshot(res, 0, color="deformation")
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    coll, = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    assert coll.get_array().size == 4 * body.mesh.boundary_facets().size     # 4 quads a face
    # |v| of each piece: the field is s (x^2 - <x^2>), largest at the box's faces x = +-0.1
    assert coll.get_array().max() == pytest.approx(s * (0.01 - 0.01 / 3.0), rel=1e-9)


def test_refusals():
    with pytest.raises(ValueError, match="mesh: a MeshTet2 of 48 elements needs 125 nodes"):
        sc.ElasticBody(skfem.MeshTet2.init_tensor(*[np.linspace(0.0, 1.0, 3)] * 3), MAT)
    with pytest.raises(ValueError, match="circle: only a 2D mesh"):
        quadratic(skfem.MeshTet1(), circle=("surface", (0.0, 0.0), 1.0))
    with pytest.raises(ValueError, match="mesh must be a MeshTri1, MeshQuad1, MeshTet1 or MeshHex1"):
        quadratic(skfem.MeshTet2())
