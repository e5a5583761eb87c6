"""The API traps of issue 12, one test each: saving and loading, names, energy drift,
plots, the progress bar, axisymmetric COMs, one error behaviour per mistake, no
import circle between the run's file, its exports and the driver."""
import ast
import importlib
import pathlib
import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import skfem_contact as sc  # noqa: E402
from skfem_contact.apps import io, plots  # noqa: E402
from skfem_contact.model import meshes  # noqa: E402
from skfem_contact.model.meshes import bar  # noqa: E402
from skfem_contact.apps.paper import bar_scene  # noqa: E402
from skfem_contact.dynamics.step import Stepper  # noqa: E402

PACKAGE = pathlib.Path(sc.__file__).parent
STEEL = sc.Material(E=0.206e12, nu=0.0, rho=0.785e4)
G = 10.0                 # m/s^2
DROP = 0.05              # m, the fall of the block to the floor


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _bars(named=True, both_ways=False):
    """The paper's two bars (4 + 8 quads); with ``both_ways`` checked from each side."""
    kw = dict(model="plane_stress", thickness=0.02)
    a = sc.ElasticBody(bar(0.08, 0.01, 4), STEEL, velocity=(0.01, 0.0), name="A" if named else None, **kw)
    b = sc.ElasticBody(bar(0.16, 0.01, 8, origin=(0.08, 0.0)), STEEL, name="B" if named else None, **kw)
    contacts = [sc.Contact(a, b, "right", "left", geometry="undeformed")]
    if both_ways:
        contacts.append(sc.Contact(b, a, "left", "right", geometry="undeformed"))
    return sc.Scene([a, b], contacts=contacts)


@pytest.fixture(scope="module")
def two_way():
    """Bar A strikes bar B, the contact checked A on B and B on A: about 31 us of contact."""
    return sc.simulate(_bars(both_ways=True), dt=2e-6, t_end=1e-4)


@pytest.fixture(scope="module")
def drop():
    """A rigid block (2 kg) dropped from rest 5 cm onto a floor: a plastic impact at 0.1 s."""
    block = sc.RigidBody([(-1, 0), (1, 0), (1, 1), (-1, 1)], mass=2.0)
    floor = sc.RigidPlane(point=(0.0, -DROP), normal=(0.0, 1.0))
    scene = sc.Scene([block], [sc.Contact(block, floor)], gravity=(0.0, -G))
    return sc.simulate(scene, dt=0.01, t_end=0.2)


# ------------------------------------------------------------ saving, loading, names
def test_save_adds_npz_as_numpy_does_and_load_takes_either_name(tmp_path):
    res = sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5)
    npz, csv = res.save(tmp_path / "run")
    assert npz == tmp_path / "run.npz" and npz.is_file() and csv == tmp_path / "run.csv"
    assert sc.load is io.load
    for path in (tmp_path / "run", tmp_path / "run.npz", str(tmp_path / "run")):
        assert np.array_equal(sc.load(path).contact_force, res.contact_force)


def test_csv_columns_are_named_after_the_contacts_and_bodies(two_way, tmp_path):
    _, csv = two_way.save(tmp_path / "bars")
    header = csv.read_text().splitlines()[0].split(",")
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    col = {name: table[:, j] for j, name in enumerate(header)}
    for k, name in enumerate(["A-B", "B-A"]):
        assert np.array_equal(col[f"force_{name}"], two_way.contact_force[:, k])
        assert np.array_equal(col[f"impulse_{name}"], two_way.impulse[:, k])
    for i, name in enumerate("AB"):
        assert np.array_equal(col[f"com_x_{name}"], two_way.com_position[:, i, 0])
        assert np.array_equal(col[f"vcom_y_{name}"], two_way.com_velocity[:, i, 1])
    # the names survive the file
    assert sc.load(tmp_path / "bars").contact_names == ["A-B", "B-A"]


def test_default_names_are_readable_and_unique():
    scene = _bars(named=False, both_ways=True)
    assert scene.body_names == ["body 0", "body 1"]
    assert scene.contact_names == ["body 0-body 1", "body 1-body 0"]
    a = scene.bodies[0]
    floor = sc.RigidPlane(point=(0.0, -1.0), normal=(0.0, 1.0), name="floor")
    disk = sc.RigidDisk(center=(0.0, 2.0), radius=0.5)
    scene = sc.Scene([a], [sc.Contact(a, floor, "bottom"), sc.Contact(a, floor, "top"),
                           sc.Contact(a, disk, name="hit")])
    assert scene.contact_names == ["body 0-floor", "body 0-floor (2)", "hit"]


@pytest.mark.parametrize("where", ["bodies[1].name", "contacts[1].name", "contacts[1].b.name"])
def test_a_name_given_twice_is_refused_naming_the_argument(where):
    kw = dict(model="plane_stress", thickness=0.02)
    a = sc.ElasticBody(bar(0.08, 0.01, 4), STEEL, name="A", **kw)
    b = sc.ElasticBody(bar(0.16, 0.01, 8, origin=(0.08, 0.0)), STEEL,
                       name="A" if where.startswith("bodies") else "B", **kw)
    wall = sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0), name="A" if ".b." in where else None)
    contacts = [sc.Contact(a, b, "right", "left", name="hit"),
                sc.Contact(b, wall, "right", name="hit" if where == "contacts[1].name" else None)]
    with pytest.raises(ValueError, match=re.escape(where) + ": '(A|hit)' is already the name of"):
        sc.Scene([a, b], contacts)


def test_a_name_that_cannot_head_a_column_is_refused():
    body = sc.ElasticBody(bar(0.08, 0.01, 4), STEEL, name="a,b")
    with pytest.raises(ValueError, match=r"bodies\[0\]\.name"):
        sc.Scene([body])


# ---------------------------------------------------------------- no import circle
def _imports(module):
    """Package modules (``"io"``, ``"lcp.core"``) that ``module`` imports anywhere in its
    file: a lazy import inside a function counts."""
    path = PACKAGE / (module.replace(".", "/") + ".py")
    parts = module.split(".")[:-1]                  # the subpackage the module sits in
    if not path.exists():
        path, parts = PACKAGE / module.replace(".", "/") / "__init__.py", module.split(".")
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = parts[:len(parts) - (node.level - 1)]
            if node.module:
                out.add(".".join(base + [node.module]))
            else:
                out.update(".".join(base + [a.name]) for a in node.names)
    return out


def _reach(module):
    seen, todo = set(), [module]
    while todo:
        for m in _imports(todo.pop()) - seen:
            seen.add(m)
            todo.append(m)
    return seen


def test_the_run_file_the_exports_and_the_driver_import_only_downward():
    io, simulate, result = "apps.io", "dynamics.simulate", "dynamics.result"
    assert simulate not in _reach(io) and io not in _reach(simulate)
    assert result in _imports(io) and result in _imports(simulate)
    assert _imports(result) == set()                      # the bottom: a run's data
    assert importlib.import_module("skfem_contact.dynamics.simulate").Result is sc.Result


# --------------------------------------------------------------------- energy drift
def test_energy_drift_of_a_drop_from_rest_is_finite_and_matches_the_rigid_motion(drop):
    """E(0) = 0: E[-1] / E[0] is -inf. The drift, recomputed from the COM history."""
    assert drop.energy["total"][0] == 0.0
    drift = drop.energy_drift
    assert drift.shape == drop.t.shape and np.all(np.isfinite(drift))
    # independently: a rigid block that never turns has E = m v^2 / 2 - m g (y - y0)
    assert np.all(drop.angular_velocity == 0.0)
    m, y, v = 2.0, drop.com_position[:, 0, 1], drop.com_velocity[:, 0]
    kinetic, work = 0.5 * m * (v**2).sum(axis=1), m * G * (y[0] - y)
    scale = max(kinetic.max(), np.abs(work).max())
    assert np.allclose(drift, (kinetic - work) / scale, rtol=0.0, atol=1e-12)
    # the plastic impact loses all the fall's work, m g h, also the largest kinetic energy
    assert y[0] - y[-1] == pytest.approx(DROP, rel=1e-9)
    assert drift[-1] == pytest.approx(-1.0, abs=1e-9)
    assert np.abs(drift[:10]).max() <= 1e-12             # free fall: no change before


def test_energy_drift_of_the_bars_is_the_loss_over_the_initial_kinetic_energy(two_way):
    a = two_way.scene.bodies[0]
    E0 = 0.5 * a.mass_total * 0.01**2                      # J, bar A at 0.01 m/s
    expected = (two_way.energy["total"] - E0) / E0
    assert np.allclose(two_way.energy_drift, expected, rtol=0.0, atol=1e-9)
    assert -0.1 < two_way.energy_drift[-1] < 0.0           # the impact's numerical loss


# --------------------------------------------------------------------------- plots
def test_plot_energy_includes_the_potential_energy(drop):
    ax = plots.plot_energy(drop)
    lines = {line.get_label(): line for line in ax.lines}
    assert set(lines) == {"kinetic", "strain", "potential", "total"}
    assert np.array_equal(lines["potential"].get_ydata(), drop.energy["potential"])
    assert lines["potential"].get_ydata()[-1] == pytest.approx(-2.0 * G * DROP)


def test_plot_contact_force_picks_the_time_unit_of_the_run(drop, two_way):
    ax = plots.plot_contact_force(drop)                   # 0.2 s
    assert ax.get_xlabel() == "time [ms]"
    assert ax.lines[0].get_xdata().max() == pytest.approx(200.0)
    ax = plots.plot_contact_force(two_way)                # 100 us
    assert ax.get_xlabel() == "time [us]"
    assert ax.lines[0].get_xdata().max() == pytest.approx(100.0)
    assert plots.plot_contact_force(drop, time_unit=1.0).get_xlabel() == "time [s]"


def test_plot_contact_force_draws_every_contact_asked_for(two_way):
    ax = plots.plot_contact_force(two_way, ["A-B", "B-A"])
    assert [line.get_label() for line in ax.lines] == ["A-B", "B-A"]
    for k, line in enumerate(ax.lines):
        assert np.array_equal(line.get_ydata(), two_way.contact_force[:, k])
    assert two_way.contact_force[:, 1].max() > 0.0        # B on A carries force too
    assert len(plots.plot_contact_force([two_way, two_way], [0, 1], labels=["x", "y"]).lines) == 4
    with pytest.raises(ValueError, match="contact: no contact named 'C-D'"):
        plots.plot_contact_force(two_way, ["A-B", "C-D"])


# ------------------------------------------------------------------ progress bar
def test_progress_bar_writes_its_final_line_once(capsys):
    sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5, progress=True)
    err = capsys.readouterr().err
    assert err.count("10/10") == 1 and err.count("\n") == 1 and err.endswith("\n")
    sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5)        # off by default under pytest
    assert capsys.readouterr().err == ""


# ------------------------------------------------------------- axisymmetric COMs
def test_an_axisymmetric_body_has_no_radial_com_motion():
    """The only rigid DOF of an axisymmetric body is its axis: r of the COM is exactly 0."""
    mat = sc.Material(E=1000.0, nu=0.3, rho=0.01)
    ball = sc.ElasticBody(meshes.half_disk_paper(5.0), mat, model="axisymmetric", velocity=(0.0, -3.0))
    floor = sc.RigidPlane(point=(0.0, -5.0 - 1e-3), normal=(0.0, 1.0))
    res = sc.simulate(sc.Scene([ball], [sc.Contact(ball, floor)], gravity=(0.0, -1.0)),
                      dt=5e-3, t_end=0.1)
    assert res.contact_force[:, 0].max() > 0.0            # it hits the floor
    assert np.all(res.com_position[:, 0, 0] == 0.0) and np.all(res.com_velocity[:, 0, 0] == 0.0)


# --------------------------------------------------------- one behaviour per mistake
def test_stability_error_is_a_skfem_contact_error():
    assert issubclass(sc.StabilityError, sc.SkfemContactError)
    with pytest.raises(sc.SkfemContactError) as err:
        sc.simulate(bar_scene(4), dt=1e-5, t_end=1e-4, beta=0.25)    # omega_max dt far past 4
    assert isinstance(err.value, sc.StabilityError) and isinstance(err.value, ValueError)


def test_a_programming_error_in_a_step_is_not_relabelled(monkeypatch):
    bug = ValueError("a bug, not a failed step")

    def broken(self, state, geom):
        raise bug
    monkeypatch.setattr(Stepper, "step", broken)
    with pytest.raises(ValueError) as err:
        sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5)
    assert err.value is bug and not isinstance(err.value, sc.SimulationError)


def test_a_failure_of_the_method_still_names_its_step(monkeypatch):
    def failing(self, state, geom):
        raise sc.LCPError("no acceptable answer")
    monkeypatch.setattr(Stepper, "step", failing)
    with pytest.raises(sc.SimulationError, match=r"^step 1 \(t = 0 s .*failed: no acceptable") as err:
        sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5)
    assert isinstance(err.value.__cause__, sc.LCPError) and err.value.result.t.size == 1


def test_save_and_load_refuse_a_path_that_is_not_one(tmp_path):
    import skfem_contact as sc
    from skfem_contact.apps.paper import bar_scene
    res = sc.simulate(bar_scene(4), dt=2e-6, t_end=4e-6)
    for bad in (5, None, ["run"]):
        with pytest.raises(ValueError, match="path"):
            res.save(bad)
        with pytest.raises(ValueError, match="path"):
            sc.load(bad)


def test_a_name_that_is_not_a_string_is_refused_before_the_first_step():
    import skfem_contact as sc
    from skfem_contact.model.meshes import bar
    body = sc.ElasticBody(bar(0.1, 0.02, 4), sc.Material(E=1e7, nu=0.3, rho=1000.0))
    plane = sc.RigidPlane(point=(0.0, -1e-3), normal=(0.0, 1.0))
    for bad in (3, ""):
        with pytest.raises(ValueError, match=r"contacts\[0\]\.name"):
            sc.Scene([body], [sc.Contact(body, plane, name=bad)])


def test_a_body_in_use_by_a_run_cannot_change():
    """Issue 16: a run caches a body's matrices and loads, so a change after it took the
    body would be ignored (a traction changed mid-run was). Before a run it is free."""
    body = sc.ElasticBody(bar(1.0, 0.1, 4), sc.Material(E=1e6, nu=0.0, rho=1000.0),
                          model="plane_stress", tractions={"right": (1.0, 0.0)})
    body.rotation = True                                   # configuring: fine
    sc.simulate(sc.Scene([body]), dt=1e-3, t_end=2e-3)
    with pytest.raises(AttributeError, match="in use by a run"):
        body.tractions = {}
    with pytest.raises(TypeError):
        body.tractions["right"] = (5.0, 0.0)
    with pytest.raises(ValueError, match="read-only"):
        body.velocity[0] = 5.0
