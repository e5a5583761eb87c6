"""Every plot function draws what it promises (Agg backend, small runs)."""
import matplotlib

matplotlib.use("Agg")

import dataclasses  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import PathCollection, PolyCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

import skfem_contact as sc  # noqa: E402
from skfem_contact.apps import plots  # noqa: E402
from skfem_contact.model.meshes import bar  # noqa: E402
from skfem_contact.apps.paper import bar_scene  # noqa: E402

MAT = sc.Material(E=1000.0, nu=0.3, rho=1.0)


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def bars():
    return sc.simulate(bar_scene(4), dt=2e-6, t_end=4e-5, fields_every=4)


@pytest.fixture(scope="module")
def block():
    """A block bouncing off a rigid disk, with a plane and a user surface far away."""
    body = sc.ElasticBody(bar(0.4, 0.4, 4, 4, origin=(0.8, -0.2)), MAT, velocity=(1.0, 0.0))
    disk = sc.RigidDisk(center=(2.0, 0.0), radius=0.7)
    plane = sc.RigidPlane(point=(0.0, -1.0), normal=(0.0, 1.0))
    user = sc.ImplicitSurface(lambda x: -x[0] - 0.5,
                              lambda x: np.vstack([-np.ones(x.shape[1]), np.zeros(x.shape[1])]))
    scene = sc.Scene([body], contacts=[sc.Contact(body, disk), sc.Contact(body, plane),
                                       sc.Contact(body, user)])
    return sc.simulate(scene, dt=5e-3, t_end=0.3, fields_every=4)


def test_history_plots_keep_their_signatures(bars):
    ax = plots.plot_contact_force([bars, bars], labels=["a", "b"], exact=lambda t: 40.2 + 0 * t)
    assert len(ax.lines) == 3
    assert len(plots.plot_energy(bars).lines) == 4      # kinetic, strain, potential, total


def test_gaps_one_line_per_check_point(bars):
    t, verts, G = plots.check_point_gaps(bars)
    assert G.shape == (len(bars.fields), verts.size) == (len(t), 2)
    assert np.nanmax(G) <= 1e-9 * 0.08          # no penetration beyond round-off
    ax = plots.plot_gaps(bars, time_unit=1e-6)
    assert len(ax.lines) == verts.size + 1       # and the zero line


def test_gaps_against_an_obstacle_open_and_close(block):
    t, verts, G = plots.check_point_gaps(block, contact=0)
    right = np.isclose(block.scene.bodies[0].mesh.p[0, verts], 1.2)
    assert G[0, right].max() < 0                # open at the start
    assert np.abs(G[:, right]).min() <= 1e-3    # touching at some snapshot


def test_check_point_forces(bars):
    ax = plots.plot_check_points(bars)
    P = np.array([f["contact"][0]["P"].sum() for f in bars.fields])
    assert P.max() > 0
    assert len(ax.lines) == 2                   # both check points of the bar's end carry force


def test_snapshot_draws_bodies_pressure_and_obstacles(block):
    k = int(np.argmax([f["contact"][0]["P"].sum() for f in block.fields]))
    ax = plots.plot_snapshot(block, k)
    polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(polys) >= 1 and len(polys[0].get_paths()) == 16      # the block's 16 quads
    markers = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert len(markers) == 1 and np.all(markers[0].get_array() > 0)
    assert sum(isinstance(p, Circle) for p in ax.patches) == 1       # the disk
    assert len(ax.lines) == 1                                        # the plane's trace
    assert len(ax.figure.axes) == 2                                  # with a colour bar


def test_snapshot_scale_moves_only_the_deformation(bars):
    a = plots.plot_snapshot(bars, 3, scale=1.0, colorbar=False)
    b = plots.plot_snapshot(bars, 3, scale=1e5, colorbar=False)
    va = a.collections[1].get_paths()[0].vertices
    vb = b.collections[1].get_paths()[0].vertices
    assert 0 < np.abs(va - vb).max() < 0.01


def test_snapshot_errors(bars):
    with pytest.raises(ValueError, match="k must"):
        plots.plot_snapshot(bars, 99)
    with pytest.raises(ValueError, match="scale"):
        plots.plot_snapshot(bars, 0, scale=0.0)
    with pytest.raises(ValueError, match="fields_every"):
        plots.plot_snapshot(dataclasses.replace(bars, fields=[]), 0)
    with pytest.raises(ValueError, match="contact must"):
        plots.plot_gaps(bars, contact=3)


def test_animate_writes_a_gif(bars, tmp_path):
    from PIL import Image
    files = plots.animate(bars, tmp_path / "bars.gif", fps=5)
    assert files == [tmp_path / "bars.gif"]
    with Image.open(files[0]) as im:
        assert im.n_frames == len(bars.fields)


def test_animate_without_pillow_writes_frames(bars, tmp_path, monkeypatch):
    monkeypatch.setattr(plots, "_have_pillow", lambda: False)
    files = plots.animate(bars, tmp_path / "bars.gif")
    assert len(files) == len(bars.fields)
    assert all(f.parent == tmp_path / "bars" and f.suffix == ".png" and f.is_file() for f in files)
    with pytest.raises(ValueError, match="fps"):
        plots.animate(bars, tmp_path / "x.gif", fps=0)


def test_plot_contact_force_names_a_bad_contact_index():
    import skfem_contact as sc
    from skfem_contact.apps.paper import bar_scene
    from skfem_contact.apps.plots import plot_contact_force
    res = sc.simulate(bar_scene(4), dt=2e-6, t_end=1e-5)
    with pytest.raises(ValueError, match="contact"):
        plot_contact_force(res, contact=3)
