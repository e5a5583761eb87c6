"""Saving and loading histories, VTU/PVD and XDMF export, stress and contact pressure."""
import dataclasses
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.apps import io
from skfem_contact.model.contact import rotation_matrix
from skfem_contact.model.meshes import bar, half_disk_paper
from skfem_contact.apps.paper import bar_scene

from conftest import UNIT

SOFT = sc.Material(E=1000.0, nu=0.3, rho=1.0)


@pytest.fixture(scope="module")
def bars():
    """Two bars, snapshots every 5 steps: bar 1 presses on bar 2 over 0-31 us, then leaves."""
    return sc.simulate(bar_scene(8), dt=1e-6, t_end=5e-5, fields_every=5)


@pytest.fixture(scope="module")
def wall():
    """The unit bar on a rigid wall at v0 = 0.01: the exact pressure is 0.01 for 0 < t < 2.

    Every boundary vertex is a check point; only those of the right end touch.
    """
    body = sc.ElasticBody(bar(1.0, 0.05, 32), UNIT, model="plane_stress", thickness=20.0,
                          velocity=(0.01, 0.0))
    plane = sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0))
    scene = sc.Scene([body], contacts=[sc.Contact(body, plane)])
    return sc.simulate(scene, dt=1 / 32, t_end=2.5, fields_every=8)


def _same(a, b):
    return type(a) is type(b) and np.array_equal(a, b) and np.asarray(a).dtype == np.asarray(b).dtype


# ------------------------------------------------------------------ save / load
def test_save_load_round_trip_is_exact(bars, tmp_path):
    npz, csv = io.save(bars, tmp_path / "bars.npz")
    assert npz.is_file() and csv == tmp_path / "bars.csv" and csv.is_file()
    back = io.load(npz)
    assert back.scene is None
    for f in dataclasses.fields(bars):
        a, b = getattr(bars, f.name), getattr(back, f.name)
        if f.name in ("scene", "fields"):
            continue
        if f.name == "energy":
            assert a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
        elif isinstance(a, np.ndarray):
            assert _same(a, b), f.name
        else:
            assert a == b, f.name
    assert len(back.fields) == len(bars.fields)
    for s, t in zip(bars.fields, back.fields):
        assert s["t"] == t["t"] and s["step"] == t["step"]
        for key in ("displacement", "velocity"):
            assert all(np.array_equal(x, y) for x, y in zip(s[key], t[key]))
        for c, d in zip(s["contact"], t["contact"]):
            assert np.array_equal(c["vertices"], d["vertices"]) and np.array_equal(c["P"], d["P"])


def test_result_save_method_and_no_fields(tmp_path):
    res = sc.simulate(bar_scene(4), dt=2e-6, t_end=1e-5)
    res.save(tmp_path / "plain.npz")
    assert io.load(tmp_path / "plain.npz").fields == []


def test_csv_has_the_header_and_the_series(bars, tmp_path):
    _, csv = io.save(bars, tmp_path / "bars.npz")
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "force_time", "force_bar 1-bar 2", "impulse_bar 1-bar 2"]
    assert {"energy_total", "penetration", "residual", "com_x_bar 2", "rotation_bar 1",
            "angular_velocity_bar 2"} <= set(header)
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    data = {name: table[:, j] for j, name in enumerate(header)}
    assert table.shape == (bars.t.size, len(header))
    assert np.array_equal(data["t"], bars.t)                       # %.17g: exact
    assert np.array_equal(data["force_bar 1-bar 2"], bars.contact_force[:, 0])
    assert np.array_equal(data["com_x_bar 2"], bars.com_position[:, 1, 0])
    assert np.array_equal(data["energy_kinetic"], bars.energy["kinetic"])


def test_bad_paths_are_refused(bars, tmp_path):
    with pytest.raises(ValueError, match="folder"):
        io.save(bars, tmp_path / "nowhere" / "bars.npz")
    with pytest.raises(ValueError, match="no such file"):
        io.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not written by"):
        io.load(tmp_path / "other.npz")


# ------------------------------------------------------------------ VTU / PVD
def test_vtk_series_is_written_and_reads_back(bars, tmp_path):
    meshio = pytest.importorskip("meshio")
    pvd = io.export_vtk(bars, tmp_path / "vtk", basename="bars")
    sets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    assert len(sets) == 2 * len(bars.fields)
    times = sorted({float(s.get("timestep")) for s in sets})
    assert np.allclose(times, [f["t"] for f in bars.fields], rtol=1e-15, atol=0)
    k, i = 3, 1
    entry = next(s for s in sets if s.get("part") == str(i)
                 and float(s.get("timestep")) == bars.fields[k]["t"])
    mesh = meshio.read(pvd.parent / entry.get("file"))
    body = bars.scene.bodies[i]
    u = bars.fields[k]["displacement"][i]
    assert np.allclose(mesh.points[:, :2], (body.mesh.p + u).T, rtol=0, atol=1e-15)
    assert np.all(mesh.points[:, 2] == 0.0)
    assert mesh.cells[0].type == "quad" and mesh.cells[0].data.shape == (body.mesh.t.shape[1], 4)
    assert set(mesh.point_data) == {"displacement", "velocity", "von_mises", "stress_xx",
                                    "stress_yy", "stress_xy", "stress_zz", "contact_pressure"}
    assert mesh.point_data["velocity"].shape == (body.mesh.p.shape[1], 3)


def test_export_errors_are_clear(bars, tmp_path):
    no_fields = dataclasses.replace(bars, fields=[])
    with pytest.raises(ValueError, match="fields_every"):
        io.export_vtk(no_fields, tmp_path)
    with pytest.raises(ValueError, match="scene"):
        io.export_vtk(dataclasses.replace(bars, scene=None), tmp_path)
    (tmp_path / "afile").write_text("")
    with pytest.raises(ValueError, match="folder"):
        io.export_vtk(bars, tmp_path / "afile")
    with pytest.raises(ValueError, match="basename"):
        io.export_vtk(bars, tmp_path, basename="")


def test_xdmf_series(bars, tmp_path):
    meshio = pytest.importorskip("meshio")
    pytest.importorskip("h5py")
    path = io.export_xdmf(bars, tmp_path / "bars.xdmf")
    assert (tmp_path / "bars.h5").is_file()
    with meshio.xdmf.TimeSeriesReader(path) as reader:
        points, _ = reader.read_points_cells()
        assert reader.num_steps == len(bars.fields)
        t, data, _ = reader.read_data(2)
    assert t == pytest.approx(bars.fields[2]["t"])
    n0 = bars.scene.bodies[0].mesh.p.shape[1]
    assert np.array_equal(data["displacement"][n0:, :2], bars.fields[2]["displacement"][1].T)
    assert set(np.unique(data["body"])) == {0.0, 1.0}


def test_missing_meshio_and_bad_xdmf_path(bars, tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="xdmf"):
        io.export_xdmf(bars, tmp_path / "bars.h5")
    monkeypatch.setitem(sys.modules, "meshio", None)
    with pytest.raises(ImportError, match="pip install meshio"):
        io.export_vtk(bars, tmp_path)


def test_xdmf_without_h5py_names_the_extra(bars, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "h5py", None)          # makes `import h5py` fail
    with pytest.raises(ImportError, match=r"pip install skfem-contact\[xdmf\]"):
        io.export_xdmf(bars, tmp_path / "bars.xdmf")


# ------------------------------------------------------------------ stress
def test_free_spinning_body_has_no_stress():
    body = sc.ElasticBody(bar(1.0, 0.2, 8, 2), SOFT, velocity=(1.0, 0.5), angular_velocity=3.0)
    res = sc.simulate(sc.Scene([body]), dt=1e-2, t_end=1.0, fields_every=25)
    assert res.rotation[-1, 0] == pytest.approx(3.0)                 # turned by 172 degrees
    u = res.fields[-1]["displacement"][0]
    assert np.abs(u).max() > 0.5                                     # large displacements
    for k in range(len(res.fields)):
        assert io.nodal_stress(res, k, 0)["von_mises"].max() <= 1e-12 * SOFT.E


def _with_field(res, displacement, theta, com):
    """A copy of a one-body result whose last snapshot is replaced by a given state."""
    snap = dict(res.fields[-1], displacement=[displacement])
    step = snap["step"]
    rotation, com_position = res.rotation.copy(), res.com_position.copy()
    rotation[step, 0], com_position[step, 0] = theta, com
    return dataclasses.replace(res, fields=res.fields[:-1] + [snap], rotation=rotation,
                               com_position=com_position)


@pytest.mark.parametrize("theta", [0.0, 0.7, 2.5])
def test_rotated_uniform_stretch_gives_the_rotated_stress(theta):
    """Body-frame v = (a x, 0) placed at rotation theta: sigma = R diag(s, s') R^T."""
    body = sc.ElasticBody(bar(1.0, 0.2, 8, 2, origin=(-0.5, -0.1)), SOFT, model="plane_strain",
                          rotation=True)
    res = sc.simulate(sc.Scene([body]), dt=1e-2, t_end=2e-2, fields_every=1)
    a = 1e-3
    v = np.vstack([a * body.r0[0], 0.0 * body.r0[0]])
    R, shift = rotation_matrix(theta), np.array([0.3, -0.2])
    x = (body.com + shift)[:, None] + R @ (body.r0 + v)
    res = _with_field(res, x - body.mesh.p, theta, body.com + shift)
    s = io.nodal_stress(res, -1, 0)
    lam, mu = SOFT.lame("plane_strain")
    local = np.diag([(lam + 2 * mu) * a, lam * a])
    glob = R @ local @ R.T
    assert np.allclose(s["xx"], glob[0, 0], atol=1e-9) and np.allclose(s["yy"], glob[1, 1], atol=1e-9)
    assert np.allclose(s["xy"], glob[0, 1], atol=1e-9) and np.allclose(s["zz"], lam * a, atol=1e-9)


def test_axisymmetric_radial_expansion_has_the_hoop_stress():
    """u = (a r, 0): e_rr = e_tt = a, e_zz = 0, so s_rr = s_tt = 2 (lam + mu) a, s_zz = 2 lam a."""
    ball = sc.ElasticBody(half_disk_paper(1.0), SOFT, model="axisymmetric")
    res = sc.simulate(sc.Scene([ball]), dt=1e-2, t_end=2e-2, fields_every=1)
    a = 1e-3
    u = np.vstack([a * ball.mesh.p[0], 0.0 * ball.mesh.p[0]])
    res = _with_field(res, u, 0.0, ball.com)
    s = io.nodal_stress(res, -1, 0)
    lam, mu = SOFT.lame("axisymmetric")
    assert np.allclose(s["xx"], 2 * (lam + mu) * a, rtol=1e-9)       # radial
    assert np.allclose(s["zz"], 2 * (lam + mu) * a, rtol=1e-9)       # hoop
    assert np.allclose(s["yy"], 2 * lam * a, rtol=1e-9)              # axial
    assert np.allclose(s["xy"], 0.0, atol=1e-12)


def test_bar_stress_behind_the_wave_is_exact(bars):
    """At 10 us the wave stress rho c v0 / 2 = 0.201 MPa fills 51 mm of bar 1 from the interface."""
    k = 2
    s = io.nodal_stress(bars, k, 0)
    p = bars.scene.bodies[0].mesh.p
    behind = (p[0] > 0.08 - 0.035) & (p[0] < 0.08 - 0.005)
    c = np.sqrt(0.206e12 / 0.785e4)
    assert np.median(s["xx"][behind]) == pytest.approx(-0.785e4 * c * 0.01 / 2, rel=0.03)


# ------------------------------------------------------------------ pressure
def test_contact_pressure_only_at_contacting_check_vertices(wall):
    body = wall.scene.bodies[0]
    right = np.nonzero(np.isclose(body.mesh.p[0], 1.0))[0]
    for k, snap in enumerate(wall.fields):
        p = io.contact_pressure(wall, k, 0)
        loaded = snap["contact"][0]["vertices"][snap["contact"][0]["P"] > 0]
        assert np.array_equal(np.nonzero(p > 0)[0], np.sort(loaded))
        assert np.all(p >= 0)
        if 0.2 < snap["t"] < 1.8:
            assert set(loaded) == set(right)
            assert p[right] == pytest.approx(0.01, rel=0.02)           # rho c v0 = 0.01 Pa
        if snap["t"] > 2.1:
            assert not p.any()


def test_tributary_areas_add_up_to_the_surface():
    body = sc.ElasticBody(half_disk_paper(2.0), SOFT, model="axisymmetric")
    c = sc.Contact(body, sc.RigidPlane(point=(0.0, -2.0)), surface_a="surface")
    # the lateral area of a polygonal sphere: close to 4 pi R^2
    assert io.tributary_areas(c).sum() == pytest.approx(4 * np.pi * 4.0, rel=0.01)
    plate = sc.ElasticBody(bar(2.0, 0.5, 4, 2), SOFT, thickness=0.3)
    c = sc.Contact(plate, sc.RigidPlane(point=(0.0, 0.0)))
    assert io.tributary_areas(c).sum() == pytest.approx(2 * (2.0 + 0.5) * 0.3, rel=1e-12)


def test_a_3d_result_is_refused_by_the_2d_only_drawing_tools(tmp_path):
    """The check-point gap tools and animate are plane and axisymmetric only; a 3D
    result gets a ValueError naming the tool, not a TypeError from deep inside (the
    exporters and plot_snapshot draw 3D results: tests/test_output3d.py)."""
    import skfem
    from skfem_contact.apps import plots
    mesh = skfem.MeshHex.init_tensor(*(np.linspace(0.0, 0.1, 2),) * 3)
    body = sc.ElasticBody(mesh, sc.Material(E=1e7, nu=0.3, rho=1000.0), velocity=(0.0, 0.0, 1.0))
    floor = sc.RigidPlane(point=(0.0, 0.0, -1.0), normal=(0.0, 0.0, 1.0))
    res = sc.simulate(sc.Scene([body], contacts="auto", obstacles=[floor]), dt=1e-5, t_end=2e-5,
                      fields_every=1)
    calls = {"check_point_gaps": lambda: plots.check_point_gaps(res),
             "plot_gaps": lambda: plots.plot_gaps(res),
             "plot_check_points": lambda: plots.plot_check_points(res),
             "animate": lambda: plots.animate(res, tmp_path / "run.gif")}
    for name, call in calls.items():
        with pytest.raises(ValueError, match="not yet 3D"):
            call()
