"""Output of 3D results (issue 15, the output part): VTU/XDMF fields, history plots, a 3D snapshot.

References, each independent of the exporters under test:

- the placed nodes ``X + R r0`` of a free body spinning without contact (the
  frame's rotation ``res.rotation`` and centre ``res.com_position``; its
  deformation stays zero, the spin-deformation coupling being neglected);
- the VTK hexahedron's corner order (bottom face cyclic, then the top face above
  it: a positive volume) and the tetrahedron's (any order; its volume's sign
  matches the mesh's);
- Hooke's law for a uniform strain given as the initial displacement, turned
  with the mesh;
- statics: a rigid cube resting flat on a plane carries its weight over its
  bottom face, so the pressure is ``m g / a^2`` at every corner.
"""
import numpy as np
import pytest
import skfem

import skfem_contact as sc
from skfem_contact.apps import io
from skfem_contact.dynamics.rotation import expm_so3

meshio = pytest.importorskip("meshio")
MAT = sc.Material(E=1.0e3, nu=0.3, rho=1.0)


def _box(a=0.3, b=0.2, c=0.1, n=(2, 2, 1), kind=skfem.MeshHex, origin=(0.0, 0.0, 0.0)):
    return kind.init_tensor(*(o + np.linspace(0.0, s, k + 1)
                              for o, s, k in zip(origin, (a, b, c), n)))


def _spinning(kind):
    body = sc.ElasticBody(_box(kind=kind), MAT, velocity=(0.1, -0.2, 0.3),
                          angular_velocity=(0.3, -0.5, 1.1))
    return body, sc.simulate(sc.Scene([body]), dt=0.02, t_end=0.6, fields_every=10)


@pytest.mark.parametrize("kind", [skfem.MeshHex, skfem.MeshTet])
def test_export_vtk_writes_the_placed_3d_nodes_and_cells(kind, tmp_path):
    body, res = _spinning(kind)
    pvd = io.export_vtk(res, tmp_path)
    files = sorted(tmp_path.glob("run_0_*.vtu"))
    assert pvd.exists() and len(files) == len(res.fields) == 4
    for f, snap in zip(files, res.fields):
        m = meshio.read(f)
        R, X = res.rotation[snap["step"], 0], res.com_position[snap["step"], 0]
        placed = X[:, None] + R @ body.r0
        assert np.abs(m.points - placed.T).max() < 1e-12 * np.abs(placed).max()
        assert np.abs(m.point_data["displacement"] - (placed - body.mesh.p).T).max() < 1e-12
        # velocity of a rigid motion: V + omega x (x - X)
        w, V = res.angular_velocity[snap["step"], 0], res.com_velocity[snap["step"], 0]
        vel = V[None, :] + np.cross(w, (placed - X[:, None]).T)
        assert np.abs(m.point_data["velocity"] - vel).max() < 1e-9 * np.abs(vel).max()
        assert np.abs(m.point_data["von_mises"]).max() < 1e-9 * MAT.E
        (block,) = m.cells
        c = block.data
        if kind is skfem.MeshHex:
            assert block.type == "hexahedron"
            P = m.points[c]                           # (cells, 8, 3)
            # VTK: corners 0-3 cyclic round the bottom face, 4-7 the top face over them
            for a, b, d in ((0, 1, 3), (1, 2, 0), (2, 3, 1), (3, 0, 2)):
                assert np.all(np.einsum("ij,ij->i", np.cross(P[:, b] - P[:, a], P[:, d] - P[:, a]),
                                        P[:, a + 4] - P[:, a]) > 0)
        else:
            assert block.type == "tetra"
            assert np.array_equal(np.sort(c, axis=1), np.sort(body.mesh.t.T, axis=1))


def test_stress_of_a_uniform_strain_is_hookes_law_in_the_global_frame(tmp_path):
    Q = expm_so3(np.array([0.4, -0.3, 0.7]))
    mesh = _box(kind=skfem.MeshTet)
    mesh = skfem.MeshTet(Q @ mesh.p, mesh.t)
    eps = np.diag([1e-3, -2e-4, 5e-4])
    E = Q @ eps @ Q.T                                  # the strain in the global axes
    body = sc.ElasticBody(mesh, MAT, initial_displacement=lambda x: np.einsum("ij,j...->i...", E, x))
    res = sc.simulate(sc.Scene([body]), dt=1e-3, t_end=1e-3, fields_every=1)
    lam, mu = MAT.lame_3d
    S = Q @ (lam * np.trace(eps) * np.eye(3) + 2 * mu * eps) @ Q.T
    s = io.nodal_stress(res, 0, 0)
    for key, (a, b) in dict(xx=(0, 0), yy=(1, 1), zz=(2, 2), xy=(0, 1), yz=(1, 2), xz=(0, 2)).items():
        assert np.abs(s[key] - S[a, b]).max() < 1e-9 * np.abs(S).max(), key
    d = np.diag([lam * np.trace(eps) + 2 * mu * e for e in np.diag(eps)])     # principal stresses
    vm = np.sqrt(0.5 * ((d[0, 0] - d[1, 1]) ** 2 + (d[1, 1] - d[2, 2]) ** 2 + (d[2, 2] - d[0, 0]) ** 2))
    assert np.abs(s["von_mises"] - vm).max() < 1e-9 * vm
    io.export_vtk(res, tmp_path)
    m = meshio.read(sorted(tmp_path.glob("*.vtu"))[0])
    assert np.abs(m.point_data["stress_yz"] - S[1, 2]).max() < 1e-9 * np.abs(S).max()


def _resting_cube(a=0.2, g=9.81):
    """A rigid cube (one hex) resting flat on the plane z = 0 under gravity."""
    body = sc.RigidBody(_box(a, a, a, n=(1, 1, 1)), density=1000.0)
    floor = sc.RigidPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0))
    scene = sc.Scene([body], contacts="auto", obstacles=[floor], gravity=(0.0, 0.0, -g))
    return body, sc.simulate(scene, dt=1e-3, t_end=5e-3, fields_every=5)


def test_a_resting_cube_carries_its_weight_as_a_uniform_pressure():
    a, g = 0.2, 9.81
    body, res = _resting_cube(a, g)
    p = io.contact_pressure(res, -1, 0)
    bottom = np.isclose(body.mesh.p[2], 0.0)
    weight = body.mass_total * g / a ** 2
    assert np.abs(p[bottom] - weight).max() < 1e-9 * weight
    assert np.all(p[~bottom] == 0.0)


@pytest.mark.parametrize("kind", [skfem.MeshHex, skfem.MeshTet])
def test_3d_tributary_areas_add_up_to_the_surface_and_the_pressed_face(kind):
    a, b, c = 0.3, 0.2, 0.1
    body = sc.ElasticBody(_box(a, b, c, n=(3, 2, 2), kind=kind), MAT)
    contact = sc.Contact(body, sc.RigidPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0)))
    area = io.tributary_areas(contact)
    assert area.sum() == pytest.approx(2 * (a * b + b * c + c * a), rel=1e-12)
    bottom = np.isclose(body.mesh.p[2, contact.check_vertices], 0.0)
    # loaded: the bottom face only, not the sides that meet it at its rim
    assert io.tributary_areas(contact, bottom)[bottom].sum() == pytest.approx(a * b, rel=1e-12)


def test_export_xdmf_merges_3d_bodies(tmp_path):
    pytest.importorskip("h5py")
    body, res = _spinning(skfem.MeshHex)
    path = io.export_xdmf(res, tmp_path / "spin.xdmf")
    with meshio.xdmf.TimeSeriesReader(path) as reader:
        points, cells = reader.read_points_cells()
        assert cells[0].type == "hexahedron"
        assert np.array_equal(points, body.mesh.p.T)
        for k in range(reader.num_steps):
            t, point_data, _ = reader.read_data(k)
            snap = res.fields[k]
            R, X = res.rotation[snap["step"], 0], res.com_position[snap["step"], 0]
            placed = X[:, None] + R @ body.r0
            assert t == pytest.approx(snap["t"], rel=1e-15)
            assert np.abs(points + point_data["displacement"] - placed.T).max() < 1e-12


def test_history_plots_and_a_3d_snapshot_of_a_resting_cube(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    from skfem_contact.apps import plots
    a, g = 0.2, 9.81
    body, res = _resting_cube(a, g)
    ax = plots.plot_energy(res)
    assert np.array_equal(ax.lines[0].get_ydata(), res.energy["kinetic"])
    ax = plots.plot_contact_force(res, 0)
    assert np.array_equal(ax.lines[0].get_ydata(), res.contact_force[:, 0])
    plt.close("all")
    ax = plots.plot_snapshot(res, -1)
    (faces,) = [c for c in ax.collections if isinstance(c, Poly3DCollection) and c.get_array() is not None]
    v = np.asarray(faces.get_array())
    # six faces coloured by their corners' mean pressure: the bottom carries the weight
    # m g / a^2 (statics), each side has two of its four corners on the floor, the top none
    p = body.mass_total * g / a ** 2
    assert v.size == 6
    assert np.allclose(np.sort(v), [0.0] + [p / 2] * 4 + [p], rtol=1e-9, atol=0.0)
    ax.figure.savefig(tmp_path / "cube.png", dpi=60)
    assert (tmp_path / "cube.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="ax"):
        plots.plot_snapshot(res, -1, ax=plt.subplots()[1])
    with pytest.raises(ValueError, match="view"):
        plots.plot_snapshot(res, -1, view=(0.0, 1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="color"):
        plots.plot_snapshot(res, -1, color="speed")
    plt.close("all")


# -- the two 3D examples against their references ------------------------------------------------
def _example(name):
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parent.parent / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"examples_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _renders_a_png(ex, res, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ex.draw(res, path)
    plt.close("all")
    assert path.stat().st_size > 10_000


def test_tumbling_cube_takes_the_jump_of_rigid_impact_theory(tmp_path):
    """The corner impact of a spinning rigid cube: the velocities after the jump are the
    plastic frictionless impact law's, and the angular momentum about the corner is kept."""
    ex = _example("tumbling_cube")
    res, s = ex.run()
    assert np.abs(s["velocity"] - s["theory_velocity"]).max() < 1e-6 * np.abs(ex.V0).max()
    assert np.abs(s["spin"] - s["theory_spin"]).max() < 1e-6 * np.abs(s["theory_spin"]).max()
    assert np.abs(s["spin"] - ex.OMEGA0).max() > 1.0            # the impact did change the spin
    before, after = s["corner_momentum"]
    assert np.abs(after - before).max() < 1e-9 * np.abs(before).max()
    assert s["max_energy_ratio"] <= 1.0 + 1e-12
    assert res.penetration.max() < 1e-9 * ex.SIDE
    _renders_a_png(ex, res, tmp_path / "cube.png")


def test_ball_on_plate_balances_momentum_with_the_clamps_impulse(tmp_path):
    """Momentum of ball and plate against the clamps' reactions and gravity, step by step;
    the ball rebounds slower than it came (the plate keeps some of the energy ringing)."""
    ex = _example("ball_on_plate")
    res, s = ex.run()
    assert s["support_impulse"] > 1.0                     # the clamps did take the rebound
    assert s["balance"] < 1e-12 * s["support_impulse"]
    assert 0.0 < s["rebound"] < 1.0
    assert s["max_energy_ratio"] <= 1.0 + 1e-12
    _renders_a_png(ex, res, tmp_path / "ball.png")
