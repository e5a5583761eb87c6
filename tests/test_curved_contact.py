"""Contact between two curved elastic bodies: symmetry, energy, penetration, Hertz.

Each scene is checked against an independent reference:

* mirror symmetry: two identical disks meeting head on are symmetric about
  the line between them and about the plane where they meet, so the sideways
  velocity and the spins stay zero and the two disks mirror each other;
* energy: without loads the total energy may fall (the impact's velocity
  jumps dissipate) but never rise above its initial value by more than 0.1 %;
* penetration: ``PEN`` of the element size ``h`` at the contact;
* Hertz: two equal balls (R* = R/2, E* = E / (2 (1 - nu^2)), reduced mass
  m/2, closing speed 2 v0) have the peak force and duration of one ball on a
  rigid plane at v0, within the bounds of ``tests/test_sphere.py``.

On the original ``main`` the disks left with a sideways velocity of 19 % of
v0 and a spin (one-way contact), the energy rose 2.5 % (one-way) and 0.12 %
(two-way), and a vertex approaching a vertex got no gap row at all.

Every scene uses one ``Contact`` between the two bodies, which checks both ways
by default (``passes=2``); ``passes=1`` is the paper's one pass.
"""
from types import SimpleNamespace

import numpy as np
import pytest
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.model import contact as C
from skfem_contact.model import meshes
from skfem_contact.apps import paper
from skfem_contact.model.contact import rotation_matrix
from skfem_contact.model.meshes import bar

from conftest import ENERGY_RISE  # x the initial energy

MAT = sc.Material(E=1e7, nu=0.3, rho=1000.0)       # c = 100 m/s
R = 0.05
PEN = 1e-6                 # x h (observed <= 1e-9 h with the end-state re-solve)
SYM = 1e-10                # x v0


def disks(v0, passes=None, nref=3, gap=0.0, turn_b=0.0):
    """Two identical plane-stress disks touching (or ``gap`` apart) on the x axis."""
    m = MeshTri.init_circle(nref)
    a = sc.ElasticBody(MeshTri(m.p * R + np.array([[-R - gap / 2], [0.0]]), m.t), MAT,
                       model="plane_stress", velocity=(v0, 0.0))
    b = sc.ElasticBody(MeshTri(rotation_matrix(turn_b) @ m.p * R + np.array([[R + gap / 2], [0.0]]), m.t),
                       MAT, model="plane_stress", velocity=(-v0, 0.0))
    kw = {} if passes is None else dict(passes=passes)          # None: the library's default
    return sc.Scene([a, b], [sc.Contact(a, b, **kw)]), 2 * np.pi * R / 2 ** (nref + 2)


def annulus(r1, r2, n_theta, n_r):
    th = np.linspace(0.0, 2 * np.pi, n_theta, endpoint=False)
    r = np.linspace(r1, r2, n_r + 1)
    p = np.vstack([np.outer(r, np.cos(th)).ravel(), np.outer(r, np.sin(th)).ravel()])
    i, j = np.meshgrid(np.arange(n_r), np.arange(n_theta), indexing="ij")
    a, b = i * n_theta + j, i * n_theta + (j + 1) % n_theta
    c, d = b + n_theta, a + n_theta
    t = np.hstack([np.vstack([a.ravel(), b.ravel(), c.ravel()]), np.vstack([a.ravel(), c.ravel(), d.ravel()])])
    return MeshTri(p, t)


def disk_in_ring(v0):
    """A disk inside a free elastic ring (inner radius 1.5 R), touching its inner surface."""
    m = MeshTri.init_circle(3)
    h = 2 * np.pi * R / 32
    r1, n_theta = 1.5 * R, int(round(2 * np.pi * 1.5 * R / h))
    ring = annulus(r1, r1 + 3 * h, n_theta, 3)
    mid = 0.5 * (ring.p[:, ring.facets[0]] + ring.p[:, ring.facets[1]])
    inner = np.intersect1d(ring.boundary_facets(), np.nonzero(np.linalg.norm(mid, axis=0) < r1)[0])
    disk = sc.ElasticBody(MeshTri(m.p * R + np.array([[r1 - R], [0.0]]), m.t), MAT,
                          model="plane_stress", velocity=(v0, 0.0))
    body = sc.ElasticBody(ring, MAT, model="plane_stress")
    return sc.Scene([disk, body], [sc.Contact(disk, body, surface_b=inner)]), h


def beam_and_disk(v0):
    """A clamped 40 x 4 Q1 beam struck near its tip by a free 32-sided disk, nodes aligned."""
    beam = sc.ElasticBody(bar(1.0, 0.1, 40, 4), MAT, model="plane_stress", supports={"left": "xy"})
    m = MeshTri.init_circle(3)
    disk = sc.ElasticBody(MeshTri(rotation_matrix(-np.pi / 2) @ m.p * R + np.array([[0.95], [0.1 + R + 1e-3]]),
                                  m.t), MAT, model="plane_stress", velocity=(0.0, -v0))
    return sc.Scene([beam, disk], [sc.Contact(disk, beam, surface_b="top")]), 0.025


def run(scene, h, cfl, t_end):
    dt = cfl * h / MAT.wave_speed
    return sc.simulate(scene, dt=dt, t_end=int(np.ceil(t_end / dt)) * dt)


def energy_rise(res):
    E = res.energy["total"]
    return (E.max() - E[0]) / E[0]


# ------------------------------------------------------------------ geometry
def test_a_vertex_approaching_a_vertex_gets_the_distance_to_it():
    """Outside a convex corner the gap is minus the distance to the vertex, along the line to it."""
    scene, h = disks(0.5, passes=1, gap=0.3 * 2 * np.pi * R / 32)
    a, b = scene.bodies
    c = scene.contacts[0]
    rows = C.elastic_rows(c, (a.com, 0.0), (b.com, 0.0))
    tip = np.argmax(a.mesh.p[0, c.check_vertices])                   # A's vertex on the x axis
    assert a.mesh.p[1, c.check_vertices[tip]] == 0.0
    k = np.flatnonzero(rows.check == tip)
    assert k.size == 1                                   # main: no row at all
    gap = a.mesh.p[0].max() - b.mesh.p[0].min()          # the two vertices, on the x axis
    assert rows.G0[k[0]] == pytest.approx(gap, rel=1e-12)
    assert np.allclose(rows.normal[k[0]], [-1.0, 0.0], atol=1e-12)


def test_a_point_on_a_symmetry_line_keeps_both_tied_segments():
    """Inside a convex corner, on its bisector, both segments are equally close: both give rows."""
    P = np.array([[0.0], [-0.1]])
    # a roof: segments (-1, -0.5) -> (0, 0) -> (1, -0.5), outward normals up; P under its ridge
    A = np.array([[-1.0, 0.0], [-0.5, 0.0]])
    B = np.array([[0.0, 1.0], [0.0, -0.5]])
    n = C._segment_normals(A, B, np.array([[0.0, 0.0], [1.0, 1.0]]))
    j, k, xi, gap, normal = C._closest_pairs(P, A, B, n, np.array([[0.0], [1.0]]), 1e-9,
                                             ends=np.array([[0, 1], [1, 2]]))
    assert sorted(k) == [0, 1]
    assert np.allclose(gap, 0.1 * 2 / np.sqrt(5))       # the depth below either line
    assert np.all(j == 0) and np.allclose(xi, [0.96, 0.04])   # (1, 0.4).(1, 0.5) / 1.25
    assert normal[0].sum() == pytest.approx(0.0, abs=1e-15)


# ------------------------------------------------------------------ symmetry
@pytest.mark.parametrize("passes", [1, None], ids=["one-way", "default"])
def test_head_on_disks_stay_mirror_symmetric(passes):
    v0 = 0.5
    scene, h = disks(v0, passes)
    res = run(scene, h, 1.0, 0.006)
    assert res.stats["lcp_solves"] > 10
    v, w = res.com_velocity, res.angular_velocity
    assert np.abs(v[:, :, 1]).max() <= SYM * v0                          # no sideways kick
    assert np.abs(w).max() * R <= SYM * v0                               # no spin
    assert np.abs(v[:, 0, 0] + v[:, 1, 0]).max() <= SYM * v0             # A mirrors B
    assert v[-1, 0, 0] < 0.0 < v[-1, 1, 0]                                # they rebounded


# ------------------------------------------------------------------ energy
SCENES = {
    "disks": lambda v0: disks(v0),
    "disks, vertices mid-segment": lambda v0: disks(v0, turn_b=np.pi / 32),
    "disk in ring": disk_in_ring,
    "beam struck by disk": beam_and_disk,
}


@pytest.mark.parametrize("cfl", [1.0, 0.25])
@pytest.mark.parametrize("v0", [0.5, 0.05])
@pytest.mark.parametrize("name", list(SCENES))
def test_curved_contact_gains_no_energy_and_does_not_penetrate(name, v0, cfl):
    scene, h = SCENES[name](v0)
    t_end = 0.006 if name != "beam struck by disk" else 0.002 + 1e-3 / v0
    res = run(scene, h, cfl, t_end * (1.0 if v0 == 0.5 else 1.6))
    assert res.stats["lcp_solves"] > 5
    assert energy_rise(res) <= ENERGY_RISE
    assert res.penetration.max() <= PEN * h


def test_one_way_disks_gain_no_energy():
    scene, h = disks(0.5, passes=1)
    res = run(scene, h, 1.0, 0.006)
    assert energy_rise(res) <= ENERGY_RISE                                # main: +2.5 %


# ------------------------------------------------------------------ Hertz
def _mirrored(mesh):
    """``mesh`` mirrored through z = 0 (elements kept counter-clockwise), surface r > 0."""
    p = mesh.p * np.array([[1.0], [-1.0]])
    return type(mesh)(p, mesh.t[[0, 3, 2, 1]]).with_boundaries(
        {"surface": lambda x: x[0] > 1e-9 * paper.SPHERE["R"]})


def two_balls(v0, geometry="deformed"):
    """Two equal axisymmetric balls closing at 2 v0, the lower one the mirror image (h = 0.06)."""
    p = paper.SPHERE
    mat = sc.Material(E=p["E"], nu=p["nu"], rho=p["rho"])
    top = meshes.half_disk(p["R"], h_contact=0.06, center=(0.0, p["R"]), contact_point=(0.0, 0.0))
    a = sc.ElasticBody(top, mat, model="axisymmetric", velocity=(0.0, -v0))
    b = sc.ElasticBody(_mirrored(top), mat, model="axisymmetric", velocity=(0.0, v0))
    scene = sc.Scene([a, b], [sc.Contact(a, b, "surface", "surface", geometry=geometry)])
    _, T, _ = paper.hertz(v0)
    res = sc.simulate(scene, dt=p["dt"], t_end=1.3 * T)
    total = SimpleNamespace(t=res.t, contact_force=res.contact_force.sum(axis=1, keepdims=True))
    return res, paper.sphere_metrics(total, v0), v0


@pytest.fixture(scope="module")
def balls():
    return two_balls(0.1)


def test_two_equal_balls_agree_with_hertz(balls):
    res, m, v0 = balls
    F, T, _ = paper.hertz(v0)           # = two balls with R* = R/2, E* = E / (2 (1 - nu^2))
    assert m["complete"]
    assert m["max_force"] == pytest.approx(F, rel=0.025)                 # test_sphere's bounds
    assert m["duration"] == pytest.approx(T, rel=0.03)
    assert m["max_force"] > F


def test_two_equal_balls_stay_symmetric_and_gain_no_energy(balls):
    res, _, v0 = balls
    v = res.com_velocity[:, :, 1]
    assert np.abs(v[:, 0] + v[:, 1]).max() <= SYM * v0
    assert energy_rise(res) <= ENERGY_RISE
    assert res.penetration.max() <= PEN * 0.06


# ------------------------------------------------------ deformed-surface rows
def test_deformed_rows_remove_the_energy_rise_of_pressed_balls():
    """At v0 = 0.3 the undeformed surfaces overlap by ~1 % of R and the energy rose 0.21 %."""
    res, m, v0 = two_balls(0.3, geometry="deformed")
    F, T, _ = paper.hertz(v0)
    assert m["max_force"] == pytest.approx(F, rel=0.04)                  # test_sphere's bounds
    assert m["duration"] == pytest.approx(T, rel=0.04)
    assert energy_rise(res) <= ENERGY_RISE
    v = res.com_velocity[:, :, 1]
    assert np.abs(v[:, 0] + v[:, 1]).max() <= SYM * v0
    assert res.penetration.max() <= PEN * 0.06


@pytest.mark.parametrize("cfl", [1.0, 0.25])
def test_deformed_rows_keep_head_on_disks_symmetric_and_conservative(cfl):
    v0 = 0.5
    m = MeshTri.init_circle(3)
    a = sc.ElasticBody(MeshTri(m.p * R + np.array([[-R], [0.0]]), m.t), MAT, model="plane_stress",
                       velocity=(v0, 0.0))
    b = sc.ElasticBody(MeshTri(m.p * R + np.array([[R], [0.0]]), m.t), MAT, model="plane_stress",
                       velocity=(-v0, 0.0))
    scene = sc.Scene([a, b], [sc.Contact(a, b, geometry="deformed")])
    h = 2 * np.pi * R / 32
    res = run(scene, h, cfl, 0.006)
    assert energy_rise(res) <= 1e-9                                       # observed: round-off
    assert np.abs(res.com_velocity[:, :, 1]).max() <= SYM * v0
    assert np.abs(res.angular_velocity).max() * R <= SYM * v0
    assert res.penetration.max() <= PEN * h


def test_geometry_is_checked():
    scene, _ = disks(0.5)
    with pytest.raises(ValueError, match="geometry"):
        sc.Contact(*scene.bodies, geometry="mortar")


def coarse_balls(v0, cfl, h=0.2):
    """Two equal axisymmetric balls closing at 2 v0, the default contact, ``c dt = cfl h``."""
    p = paper.SPHERE
    mat = sc.Material(E=p["E"], nu=p["nu"], rho=p["rho"])
    top = meshes.half_disk(p["R"], h_contact=h, center=(0.0, p["R"]), contact_point=(0.0, 0.0))
    a = sc.ElasticBody(top, mat, model="axisymmetric", velocity=(0.0, -v0))
    b = sc.ElasticBody(_mirrored(top), mat, model="axisymmetric", velocity=(0.0, v0))
    scene = sc.Scene([a, b], [sc.Contact(a, b, "surface", "surface")])
    lam, mu = mat.lame("axisymmetric")
    dt = cfl * h / np.sqrt((lam + 2 * mu) / p["rho"])
    _, T, _ = paper.hertz(v0)
    return sc.simulate(scene, dt=dt, t_end=paper.whole_steps(1.3 * T, dt))


@pytest.mark.parametrize("cfl", [1.0, 0.25])
@pytest.mark.parametrize("v0", [0.3, 3.0])
def test_two_balls_gain_no_energy_at_low_and_high_speed(v0, cfl):
    """The undeformed rows (h = 0.06, CFL 1) gained +0.21 % at v0 = 0.3 and +1.2 % at 3.0."""
    res = coarse_balls(v0, cfl)
    assert res.stats["lcp_solves"] > 20
    assert energy_rise(res) <= ENERGY_RISE
    v = res.com_velocity[:, :, 1]
    assert np.abs(v[:, 0] + v[:, 1]).max() <= SYM * v0                     # mirror images
    assert v[-1, 0] > 0.0 > v[-1, 1]                                        # they rebounded


# ------------------------------------------------------ two passes
def _disk_on_ellipse(passes=None, swap=False):
    """A new user's scene: a 32-gon disk (R = 0.5) hits a larger, stiffer ellipse
    off-centre (plane strain), with one Contact."""
    from matplotlib.path import Path
    m0 = MeshTri.init_circle(3)
    disk = MeshTri(m0.p * 0.5 + np.array([[-1.9661543623663287], [0.3]]), m0.t)
    ell = MeshTri(m0.p * np.array([[1.5], [1.0]]), m0.t)
    A = sc.ElasticBody(disk, sc.Material(1000.0, 0.3, 0.01), model="plane_strain", velocity=(1.0, 0.0))
    B = sc.ElasticBody(ell, sc.Material(4000.0, 0.3, 0.02), model="plane_strain")
    kw = {} if passes is None else dict(passes=passes)          # None: the library's default
    c = sc.Contact(B, A, **kw) if swap else sc.Contact(A, B, **kw)
    dt = 1.7e-4
    res = sc.simulate(sc.Scene([A, B], [c]), dt=dt, t_end=176 * dt, fields_every=1)
    deep = 0.0           # the deepest node of either body inside the other's deformed polygon
    for f in res.fields:
        for host, mh, other, mo in ((0, disk, 1, ell), (1, ell, 0, disk)):
            ph = (mh.p + f["displacement"][host])[:, mh.boundary_nodes()]
            ph = ph[:, np.argsort(np.arctan2(ph[1] - ph[1].mean(), ph[0] - ph[0].mean()))]
            po = (mo.p + f["displacement"][other])[:, mo.boundary_nodes()]
            inside = Path(ph.T).contains_points(po.T)
            s0, s1 = ph.T, np.roll(ph.T, -1, 0)
            d = s1 - s0
            for q in po.T[inside]:
                t = np.clip(((q - s0) * d).sum(1) / (d * d).sum(1), 0, 1)
                deep = max(deep, np.linalg.norm(s0 + t[:, None] * d - q, axis=1).min())
    return res, deep


def test_one_contact_between_elastic_bodies_checks_both_ways():
    """One pass let the ellipse's nodes sink 0.04 h into the disk, unreported, and spun
    the disk at 1.34 rad/s; two passes check both ways, and the order does not matter."""
    h = 0.0625
    one, deep_one = _disk_on_ellipse(passes=1)
    assert deep_one > 0.01 * h                     # the defect the second pass removes
    res, deep = _disk_on_ellipse()
    swapped, _ = _disk_on_ellipse(swap=True)
    assert deep <= PEN * h and res.penetration.max() <= PEN * h
    v0 = 1.0
    assert np.abs(res.com_velocity[-1] - swapped.com_velocity[-1]).max() <= 1e-6 * v0
    assert abs(res.angular_velocity[-1, 0] - one.angular_velocity[-1, 0]) > 0.5   # 0.45 vs 1.34
    E = res.energy["total"]
    assert E.max() - E[0] <= ENERGY_RISE * E[0]
