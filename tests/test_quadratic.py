"""Quadratic meshes (MeshTri2, MeshQuad2): the paper's examples against their exact references.

Every surface node (vertices and facet mid-nodes) is a check point; an elastic
target is the polyline through its surface nodes. The meshes are built as a
scikit-fem user would (``MeshX2.from_mesh``) or with ``meshes.quadratic``.
"""
import numpy as np
import pytest
import skfem

import skfem_contact as sc
from skfem_contact.apps import io, paper
from skfem_contact.model import meshes
from skfem_contact.model.meshes import bar

F_EXACT, T_EXACT = paper.bar_reference()
B = paper.BARS
STEEL = sc.Material(E=B["E"], nu=B["nu"], rho=B["rho"])


def _tri_bar(length, height, nx, x0=0.0):
    m = skfem.MeshTri1.init_tensor(np.linspace(x0, x0 + length, nx + 1), np.linspace(0.0, height, 2))
    tol = 0.25 * length / nx
    return m.with_boundaries({"left": lambda x: np.abs(x[0] - x0) < tol,
                              "right": lambda x: np.abs(x[0] - x0 - length) < tol})


def _quadratic_bar(kind, length, nx, x0=0.0):
    """A one-row bar of quadratic elements, built the scikit-fem way (``from_mesh``)."""
    lin = bar(length, B["height"], nx, origin=(x0, 0.0)) if kind == "Q2" \
        else _tri_bar(length, B["height"], nx, x0)
    cls = skfem.MeshQuad2 if kind == "Q2" else skfem.MeshTri2
    return cls.from_mesh(lin).with_boundaries(dict(lin.boundaries))


def _bar_body(kind, length, nx, x0=0.0, mass="consistent", **kw):
    return sc.ElasticBody(_quadratic_bar(kind, length, nx, x0), STEEL, model="plane_stress",
                          thickness=B["thickness"], mass=mass, **kw)


N1 = 16     # elements in bar 1: 33 nodes along it


@pytest.fixture(scope="module", params=["Q2", "T2"])
def bars(request):
    kind = request.param
    b1 = _bar_body(kind, B["L1"], N1, velocity=(B["v0"], 0.0))
    b2 = _bar_body(kind, B["L2"], 2 * N1, x0=B["L1"])
    scene = sc.Scene([b1, b2], contacts=[sc.Contact(b1, b2, surface_a="right", surface_b="left")])
    dt = paper.cfl_dt(2 * N1)             # CFL 1 on the node spacing h/2
    return kind, scene, sc.simulate(scene, dt=dt, t_end=B["t_end"])


def test_two_bar_plateau_is_exact_on_quadratic_meshes(bars):
    kind, scene, res = bars
    row = paper.bar_metrics(res)
    assert scene.contacts[0].check_vertices.size == 3          # two vertices and the mid-node
    assert row["plateau_force"] == pytest.approx(F_EXACT, rel=0.01)
    assert row["duration"] == pytest.approx(T_EXACT, rel=0.015)
    assert 0.995 <= row["energy_ratio"] and row["max_energy_ratio"] <= 1.0 + 1e-9
    assert res.penetration.max() <= 1e-9 * scene.bodies[0].h_min


def test_two_bar_momentum_is_conserved_and_transferred(bars):
    kind, scene, res = bars
    m = np.array([b.mass_total for b in scene.bodies])
    # the masses are the exact rho A L: every node carries its share
    exact = B["rho"] * B["height"] * B["thickness"] * np.array([B["L1"], B["L2"]])
    assert m == pytest.approx(exact, rel=1e-12)
    p = (m[None, :, None] * res.com_velocity).sum(axis=1)
    p0 = m[0] * B["v0"]
    assert np.abs(p[:, 0] - p0).max() <= 1e-10 * p0
    assert abs(res.com_velocity[-1, 0, 0]) <= 0.05 * B["v0"]       # bar 1 stops


# --------------------------------------------------------------- the sphere
def _sphere(mesh, v0):
    res, row = paper.run_sphere(mesh, v0, "quadratic", crosscheck=False)
    return res, row


@pytest.mark.parametrize("kind,v0,tol_F,tol_T,snapped", [
    ("tri", 0.1, 0.025, 0.03, True),      # the bounds of tests/test_sphere.py (P1, h = 0.03)
    ("tri", 0.3, 0.04, 0.04, False),      # mid-nodes left on the chords, as from_mesh puts them
    ("quad", 0.1, 0.025, 0.03, True),
])
def test_sphere_on_plane_agrees_with_hertz_on_quadratic_mesh(kind, v0, tol_F, tol_T, snapped):
    """h = 0.06: the surface nodes are 0.03 apart, as on the P1 mesh of test_sphere.py."""
    if snapped:
        mesh = meshes.half_disk(paper.SPHERE["R"], h_contact=0.06, kind=kind, order=2)
    else:
        lin = meshes.half_disk(paper.SPHERE["R"], h_contact=0.06, kind=kind)
        mesh = skfem.MeshTri2.from_mesh(lin).with_boundaries(dict(lin.boundaries))
    res, row = _sphere(mesh, v0)
    assert row["complete"]
    assert row["max_force"] == pytest.approx(row["hertz_max_force"], rel=tol_F)
    assert row["duration"] == pytest.approx(row["hertz_duration"], rel=tol_T)
    assert row["max_force"] > row["hertz_max_force"]        # Hertz neglects the finite radius
    assert res.residual.max() <= 1e-8
    assert res.penetration.max() <= 1e-9 * paper.SPHERE["R"]
    E = res.energy["total"]
    assert E.max() <= E[0] * (1 + 1e-9)
    # curved (isoparametric) surface facets carry the sphere's exact mass
    assert abs(row["mass_deficit"]) <= (1e-4 if snapped else 1e-2)


# ----------------------------------------------------------- bookkeeping
@pytest.mark.parametrize("kind", ["Q2", "T2"])
def test_every_surface_node_is_a_check_point(kind):
    body = _bar_body(kind, 0.08, 4)
    c = sc.Contact(body, sc.RigidPlane(point=(0.08, 0.0), normal=(-1.0, 0.0)))
    p = body.mesh.p
    on_boundary = np.isclose(p[0], 0.0) | np.isclose(p[0], 0.08) | np.isclose(p[1], 0.0) \
        | np.isclose(p[1], B["height"])
    assert np.array_equal(c.check_vertices, np.nonzero(on_boundary)[0])
    # the outward normal at the mid-node of the right end is +x
    right_mid = np.nonzero(np.isclose(p[0], 0.08) & np.isclose(p[1], 0.5 * B["height"]))[0]
    j = np.searchsorted(c.check_vertices, right_mid)
    assert c.check_normals[:, j].ravel() == pytest.approx([1.0, 0.0], abs=1e-12)
    # an elastic target: two straight segments per facet, vertex - mid-node - vertex
    other = _bar_body(kind, 0.08, 4, x0=-0.08)
    t = sc.Contact(other, body, surface_b="left")
    assert t.segments.shape == (2, 2)
    ends = p[:, t.segments]
    assert np.allclose(ends[0], 0.0) and np.allclose(np.abs(np.diff(ends[1], axis=0)), 0.5 * B["height"])


@pytest.mark.parametrize("kind", ["Q2", "T2"])
@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_mass_properties_are_exact(kind, mass):
    L, H, t = 0.08, B["height"], B["thickness"]
    body = _bar_body(kind, L, 4, mass=mass)
    m = B["rho"] * L * H * t
    assert body.mass_total == pytest.approx(m, rel=1e-12)
    assert body.com == pytest.approx([L / 2, H / 2], rel=1e-12)
    J = body.rigid_mass(("x", "y", "theta"))
    assert np.diag(J) == pytest.approx([m, m, m * (L**2 + H**2) / 12], rel=1e-12 if mass == "consistent" else 0.05)
    if mass == "lumped":
        assert body.M_full.diagonal().min() > 0.0               # HRZ: positive at every node


def test_quadratic_consistent_mass_row_sums():
    """Why lumping means HRZ: P2's vertex row sums are zero, so row-sum lumping would give
    vertices no mass. skfem's MeshQuad2 is the 9-node Lagrange quad (not the 8-node
    serendipity one, whose vertex row sums are negative): its vertex rows sum to 1/36 of
    each element's mass. Both consistent matrices are SPD."""
    for kind in ("T2", "Q2"):
        body = _bar_body(kind, 0.08, 4)
        M = body.M_full
        rows = np.asarray(M.sum(axis=1)).ravel()[body.node_dofs[0, :body.mesh.nvertices]]
        m_elem = body.mass_total / body.mesh.t.shape[1]
        if kind == "T2":
            assert np.abs(rows).max() <= 1e-12 * m_elem
        else:
            corners = np.bincount(body.mesh.t.ravel(), minlength=body.mesh.nvertices)
            assert rows == pytest.approx(corners * m_elem / 36, rel=1e-12)
        assert np.linalg.eigvalsh(M.toarray()).min() > 0.0


def test_supports_and_axis_fix_every_node_on_them():
    body = _bar_body("Q2", 0.08, 4, supports={"left": "xy"})
    left = np.nonzero(np.isclose(body.mesh.p[0], 0.0))[0]
    assert left.size == 3
    assert np.array_equal(np.sort(body.fixed_dofs), np.sort(body.node_dofs[:, left].ravel()))
    ball = sc.ElasticBody(meshes.half_disk(1.0, h_contact=0.05, order=2, kind="quad"),
                          sc.Material(E=1.0, nu=0.3, rho=1.0), model="axisymmetric")
    axis = np.nonzero(ball.mesh.p[0] == 0.0)[0]
    assert np.array_equal(np.sort(ball.fixed_dofs), np.sort(ball.node_dofs[0, axis]))


def test_quadratic_mesh_puts_mid_nodes_on_the_circle():
    m = meshes.half_disk(1.0, h_contact=0.05, order=2, kind="quad")
    assert type(m) is skfem.MeshQuad2
    nodes = np.unique(sc.ElasticBody(m, sc.Material(E=1.0, nu=0.3, rho=1.0))
                      .facet_nodes(m.boundaries["surface"]))
    assert np.abs(np.linalg.norm(m.p[:, nodes], axis=0) - 1.0).max() <= 1e-14
    assert meshes.node_count_within(m, "surface", (0.0, -1.0), 0.25) \
        > meshes.node_count_within(meshes.half_disk(1.0, h_contact=0.05, kind="quad"),
                                   "surface", (0.0, -1.0), 0.25)


def test_unsupported_meshes_are_refused_up_front():
    lin = skfem.MeshTri1.init_tensor(np.linspace(0, 1, 3), np.linspace(0, 1, 2))
    with pytest.raises(ValueError, match="mesh: MeshTri1DG.*supported are"):
        sc.ElasticBody(skfem.MeshTri1DG.from_mesh(lin), STEEL)
    # MeshQuad2.init_tensor makes the vertices only: refused, not an IndexError deep inside
    with pytest.raises(ValueError, match="mesh: a MeshQuad2 .* needs 15 nodes"):
        sc.ElasticBody(skfem.MeshQuad2.init_tensor([0, 1, 2], [0, 1]), STEEL)
    with pytest.raises(ValueError, match="mesh: a MeshTet2 .* needs 125 nodes"):   # 3D alike
        sc.ElasticBody(skfem.MeshTet2.init_tensor(*[np.linspace(0, 1, 3)] * 3), STEEL)


def test_bar_on_wall_pressure_and_fields_on_quadratic_mesh():
    """The unit bar on a wall (as in test_io.py): the exact pressure rho c v0 = 0.01 Pa."""
    body = sc.ElasticBody(meshes.quadratic(bar(1.0, 0.05, 16)), sc.Material(E=1.0, nu=0.0, rho=1.0),
                          model="plane_stress", thickness=20.0, velocity=(0.01, 0.0))
    wall = sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0))
    res = sc.simulate(sc.Scene([body], contacts=[sc.Contact(body, wall)]), dt=1 / 32, t_end=2.5,
                      fields_every=8)
    right = np.nonzero(np.isclose(body.mesh.p[0], 1.0))[0]
    mid = [k for k, f in enumerate(res.fields) if 0.2 < f["t"] < 1.8]
    p = np.array([io.contact_pressure(res, k, 0)[right] for k in mid])
    # uniform over the end's three nodes: the areas are the quadratic shapes' (L/6, 2L/3, L/6)
    assert np.ptp(p, axis=1).max() <= 1e-9 * 0.01
    # P2's dispersion leaves +-6 % ripples at CFL 1 (P1: 2 %); their mean is exact
    assert np.abs(p - 0.01).max() <= 0.08 * 0.01
    assert p.mean() == pytest.approx(0.01, rel=0.01)
    s = io.nodal_stress(res, mid[len(mid) // 2], 0)
    assert s["xx"].shape == (body.mesh.p.shape[1],)
    assert np.median(s["xx"]) == pytest.approx(-0.01, rel=0.1)
    disp = res.fields[-1]["displacement"][0]
    assert disp.shape == body.mesh.p.shape


# ------------------------------------------------ figures: python tests/test_quadratic.py
def _figures():
    """Print the P1 vs P2 table of the report: bars at CFL 1 on the node spacing, sphere."""
    print("bars (plateau N, peak N, duration us, RMS %, energy final/initial)")
    for kind, n1, mass in [("Q1", 32, "consistent"), ("Q1", 32, "lumped"), ("T1", 32, "consistent"),
                           ("Q2", 16, "consistent"), ("Q2", 16, "lumped"),
                           ("T2", 16, "consistent"), ("T2", 16, "lumped")]:
        def body(length, nx, x0=0.0, **kw):
            if kind == "T1":
                mesh = _tri_bar(length, B["height"], nx, x0)
            elif kind == "Q1":
                mesh = bar(length, B["height"], nx, origin=(x0, 0.0))
            else:
                mesh = _quadratic_bar(kind, length, nx, x0)
            return sc.ElasticBody(mesh, STEEL, model="plane_stress", thickness=B["thickness"],
                                  mass=mass, **kw)
        b1, b2 = body(B["L1"], n1, velocity=(B["v0"], 0.0)), body(B["L2"], 2 * n1, x0=B["L1"])
        scene = sc.Scene([b1, b2], contacts=[sc.Contact(b1, b2, surface_a="right", surface_b="left")])
        nodes = n1 * (2 if kind.endswith("2") else 1)
        r = paper.bar_metrics(sc.simulate(scene, dt=paper.cfl_dt(nodes), t_end=B["t_end"]))
        print(f"{kind} {n1}+{2 * n1} {mass:10s} {r['plateau_force']:.3f} {r['peak_force']:.2f} "
              f"{r['duration'] * 1e6:.2f} {100 * r['force_rms_error']:.2f} {r['energy_ratio']:.5f}")
    print("sphere (v0, F/Hertz - 1 %, T/Hertz - 1 %, mass deficit, energy max/initial)")
    for kind, h, order in [("quad", 0.03, 1), ("tri", 0.03, 1), ("quad", 0.06, 2), ("tri", 0.06, 2)]:
        mesh = meshes.half_disk(paper.SPHERE["R"], h_contact=h, kind=kind, order=order)
        for v0 in (0.1, 0.3, 3.0):
            res, row = _sphere(mesh, v0)
            E = res.energy["total"]
            print(f"{type(mesh).__name__} h={h} nodes={mesh.p.shape[1]} v0={v0}: "
                  f"F {row['max_force']:.3f} ({100 * (row['max_force'] / row['hertz_max_force'] - 1):+.2f}) "
                  f"T {row['duration']:.4f} ({100 * (row['duration'] / row['hertz_duration'] - 1):+.2f}) "
                  f"deficit {row['mass_deficit']:.1e} Emax {E.max() / E[0]:.6f}")


if __name__ == "__main__":
    _figures()
