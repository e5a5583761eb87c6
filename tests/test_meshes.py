"""Tests of skfem_contact.model.meshes: counts, geometry, orientation, boundaries, grading."""
import doctest

import numpy as np
import pytest
import skfem
from skfem import Basis, BilinearForm, ElementQuad1, ElementTriP1, Functional
from skfem.helpers import dot, grad

from skfem_contact.model import meshes
from skfem_contact.model.meshes import bar, half_disk, half_disk_paper, mesh_quality, node_count_within

R = 5.0
POLE = np.array([0.0, -R])


# ------------------------------------------------------------------ helpers
def corner_cross(m):
    """e_next x e_prev at every element corner, computed from the coordinates."""
    k = m.t.shape[0]
    out = []
    for i in range(k):
        a = m.p[:, m.t[(i + 1) % k]] - m.p[:, m.t[i]]
        b = m.p[:, m.t[(i - 1) % k]] - m.p[:, m.t[i]]
        out.append(a[0] * b[1] - a[1] * b[0])
    return np.array(out)


def signed_areas(m):
    x, y = m.p[0, m.t], m.p[1, m.t]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=0) - np.roll(x, -1, axis=0) * y, axis=0)


def basis(m):
    return Basis(m, ElementQuad1() if m.t.shape[0] == 4 else ElementTriP1())


def integral_of_one(m):
    return Functional(lambda w: 1.0 + 0.0 * w.x[0]).assemble(basis(m))


@BilinearForm
def laplace(u, v, _):
    return dot(grad(u), grad(v))


def facet_nodes(m, name):
    return np.unique(m.facets[:, m.boundaries[name]])


def assert_half_disk(m, center=(0.0, 0.0), radius=R):
    """Geometry, orientation and boundaries every half-disk mesh must have."""
    c = np.asarray(center)
    # orientation: every corner of every element turns left
    assert corner_cross(m).min() > 0
    assert signed_areas(m).min() > 0
    # boundaries: axis and surface split the boundary exactly
    axis, surf = m.boundaries["axis"], m.boundaries["surface"]
    assert len(axis) and len(surf)
    assert np.intersect1d(axis, surf).size == 0
    np.testing.assert_array_equal(np.sort(np.r_[axis, surf]), np.sort(m.boundary_facets()))
    # axis nodes exactly at r = 0 (relative to the centre)
    assert np.all(m.p[0, facet_nodes(m, "axis")] == c[0])
    # both nodes of each surface facet on the circle
    r = np.linalg.norm(m.p[:, m.facets[:, surf]] - c[:, None, None], axis=0)
    np.testing.assert_allclose(r, radius, rtol=1e-12, atol=0)
    # every node inside the closed half disk
    assert np.all(m.p[0] >= c[0])
    assert np.all(np.linalg.norm(m.p - c[:, None], axis=0) <= radius * (1 + 1e-12))
    # polygon inscribed in the circle: skfem's integral of 1 is the polygon area, a bit below pi R^2 / 2
    area = integral_of_one(m)
    assert area == pytest.approx(signed_areas(m).sum(), rel=1e-12)
    assert 0.99 * np.pi * radius ** 2 / 2 < area < np.pi * radius ** 2 / 2


def assert_one_zero_eigenvalue(m):
    K = laplace.assemble(basis(m)).toarray()
    np.testing.assert_allclose(K, K.T, atol=1e-12 * np.abs(K).max())
    lam = np.linalg.eigvalsh(K)
    assert abs(lam[0]) < 1e-10 * lam[-1]
    assert lam[1] > 1e-6 * lam[-1]


def surface_arc_from_pole(m, center=(0.0, 0.0), radius=R):
    s = facet_nodes(m, "surface")
    d = m.p[:, s] - np.asarray(center)[:, None]
    return radius * (np.arctan2(d[1], d[0]) + np.pi / 2)


# ----------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def paper():
    return half_disk_paper()


@pytest.fixture(scope="module")
def graded_quad():
    return half_disk()


@pytest.fixture(scope="module")
def graded_tri():
    return half_disk(kind="tri")


@pytest.fixture(scope="module")
def small_quad():
    return half_disk(h_contact=0.25, h_far=1.0, zone=0.5)


# ---------------------------------------------------------------------- bar
def test_bar_counts_area_and_orientation():
    m = bar(2.0, 0.5, 8, 3, origin=(1.0, -0.25))
    assert isinstance(m, skfem.MeshQuad1)
    assert m.t.shape == (4, 24) and m.p.shape == (2, 36)
    assert corner_cross(m).min() > 0
    assert integral_of_one(m) == pytest.approx(1.0)
    np.testing.assert_allclose([m.p[0].min(), m.p[0].max(), m.p[1].min(), m.p[1].max()],
                               [1.0, 3.0, -0.25, 0.25])


def test_bar_named_boundaries():
    m = bar(2.0, 0.5, 8, 3, origin=(1.0, -0.25))
    expect = {"left": (0, 1.0, 3), "right": (0, 3.0, 3), "bottom": (1, -0.25, 8), "top": (1, 0.25, 8)}
    for name, (dim, value, count) in expect.items():
        assert len(m.boundaries[name]) == count, name
        np.testing.assert_allclose(m.p[dim, m.facets[:, m.boundaries[name]]], value, atol=1e-14)
    every = np.concatenate([m.boundaries[n] for n in expect])
    np.testing.assert_array_equal(np.sort(every), np.sort(m.boundary_facets()))


def test_bar_boundaries_survive_round_off_of_a_shifted_origin():
    # a tiny bar far from the origin: exact float comparison would miss facets
    m = bar(1e-3, 1e-4, 5, 1, origin=(0.08 * (1 - 1e-15), 0.3))
    assert [len(m.boundaries[n]) for n in ("left", "right", "bottom", "top")] == [1, 1, 5, 5]


def test_bar_stiffness_has_one_zero_eigenvalue():
    assert_one_zero_eigenvalue(bar(1.0, 0.2, 10, 2))


@pytest.mark.parametrize("kwargs, name", [
    (dict(length=0.0, height=1.0, nx=2), "length"),
    (dict(length=1.0, height=-1.0, nx=2), "height"),
    (dict(length=float("nan"), height=1.0, nx=2), "length"),
    (dict(length=1.0, height=1.0, nx=0), "nx"),
    (dict(length=1.0, height=1.0, nx=2.0), "nx"),
    (dict(length=1.0, height=1.0, nx=2, ny=0), "ny"),
    (dict(length=1.0, height=1.0, nx=2, origin=(0.0,)), "origin"),
])
def test_bar_rejects_bad_input(kwargs, name):
    with pytest.raises(ValueError, match=name):
        bar(**kwargs)


# --------------------------------------------------------------- paper mesh
def test_paper_mesh_counts(paper):
    assert isinstance(paper, skfem.MeshQuad1)
    assert paper.t.shape == (4, 72)
    assert paper.p.shape == (2, 95)
    # Euler: V - E + F = 1 for a disk
    assert paper.p.shape[1] - paper.facets.shape[1] + paper.t.shape[1] == 1
    assert len(paper.boundaries["axis"]) == 18 and len(paper.boundaries["surface"]) == 26


def test_paper_mesh_geometry_and_boundaries(paper):
    assert_half_disk(paper)


def test_paper_mesh_area_is_the_inscribed_26_gon(paper):
    # all 26 surface facets subtend pi/26, so the area is 26 triangles from the centre
    assert integral_of_one(paper) == pytest.approx(13 * R ** 2 * np.sin(np.pi / 26), rel=1e-12)
    deficit = 1 - integral_of_one(paper) / (np.pi * R ** 2 / 2)
    assert 0 < deficit < 3e-3


def test_paper_mesh_stiffness(paper):
    assert_one_zero_eigenvalue(paper)


def test_paper_mesh_scales_and_moves():
    m = half_disk_paper(radius=2.0, center=(1.0, 3.0))
    assert_half_disk(m, center=(1.0, 3.0), radius=2.0)
    np.testing.assert_allclose(m.p, 1.0 * np.array([[1.0], [3.0]]) + 0.4 * half_disk_paper().p,
                               atol=1e-14)


@pytest.mark.parametrize("kwargs, name", [
    (dict(radius=0.0), "radius"), (dict(radius=-1.0), "radius"), (dict(center=(0.0, "a")), "center"),
])
def test_paper_mesh_rejects_bad_input(kwargs, name):
    with pytest.raises(ValueError, match=name):
        half_disk_paper(**kwargs)


# --------------------------------------------------------- graded half disk
def expected_count(m, h_contact, h_far=R / 6, zone=0.15 * R, growth=1.2):
    """Element count of the size field h(d) = min(h_far, h_c + (growth - 1) max(0, d - zone)).

    d is the distance from the pole, h_c the spacing the mesh has at the pole. Triangles are
    equilateral of edge h (area sqrt(3)/4 h^2); quads come three to a triangle of edge 2 h that
    follows the field of 2 h_c and 2 h_far, so their own size grows at half the slope.
    """
    h_c = surface_facets_from_pole(m)[0][0]
    assert 2 / 3 * h_contact < h_c <= h_contact
    r = (np.arange(600) + 0.5) / 600 * R
    th = (np.arange(600) + 0.5) / 600 * np.pi - np.pi / 2
    r, th = np.meshgrid(r, th)
    d = np.hypot(r * np.cos(th), r * np.sin(th) + R)
    quad = m.t.shape[0] == 4
    h = np.minimum(h_far, h_c + (growth - 1) / (2 if quad else 1) * np.maximum(0.0, d - zone))
    area = np.sqrt(3) / 4 * h ** 2 * (4 / 3 if quad else 1)
    return np.sum(r / area) * (R / 600) * (np.pi / 600)


@pytest.mark.parametrize("which, cls", [("graded_quad", skfem.MeshQuad1), ("graded_tri", skfem.MeshTri1)])
def test_graded_default_kind_and_count(which, cls, request):
    m = request.getfixturevalue(which)
    assert type(m) is cls
    assert_half_disk(m)
    # sizes come in bisection levels within sqrt(2) of the target, so areas within a factor 2
    assert 0.5 < m.t.shape[1] / expected_count(m, 0.03) < 2


@pytest.mark.parametrize("which", ["graded_quad", "graded_tri"])
def test_graded_resolves_the_hertz_contact_radius(which, request):
    m = request.getfixturevalue(which)
    assert node_count_within(m, "surface", POLE, 0.26) >= 8
    assert np.count_nonzero(surface_arc_from_pole(m) <= 0.26) >= 8


def surface_facets_from_pole(m, center=(0.0, 0.0)):
    """Surface facet lengths and midpoint angles from the bottom pole, ordered along the arc."""
    f = m.facets[:, m.boundaries["surface"]]
    mid = m.p[:, f].mean(axis=1) - np.asarray(center)[:, None]
    order = np.argsort(np.arctan2(mid[1], mid[0]))
    length = np.linalg.norm(m.p[:, f[0]] - m.p[:, f[1]], axis=0)[order]
    return length, np.sort(np.arctan2(mid[1], mid[0])) + np.pi / 2


@pytest.mark.parametrize("which", ["graded_quad", "graded_tri"])
def test_graded_sizes_follow_the_size_field(which, request):
    m = request.getfixturevalue(which)
    length, angle = surface_facets_from_pole(m)
    # inside the fine zone (0.15 R) the spacing is the largest bisection level <= h, above 2 h / 3
    near = R * angle < 0.15 * R - 0.03
    assert np.all((2 / 3 * 0.03 < length[near]) & (length[near] <= 0.03))
    # graded: the far spacing reaches h_far = R / 6 within the level factor sqrt(2), never above 1.3 R / 6
    assert R / 6 / np.sqrt(2) < length.max() < 1.3 * R / 6
    # one bisection level at a time along the arc, and coarser away from the contact only
    ratio = length[1:] / length[:-1]
    assert np.max(np.maximum(ratio, 1 / ratio)) <= 2 * (1 + 1e-9)
    assert np.all(np.diff(length[angle < np.pi / 2]) >= -1e-12 * R)


@pytest.mark.parametrize("which", ["graded_quad", "graded_tri", "small_quad"])
def test_graded_area_is_the_inscribed_polygon(which, request):
    m = request.getfixturevalue(which)
    # the axis passes through the centre, so the polygon is the fan of the surface facets' triangles
    f = m.facets[:, m.boundaries["surface"]]
    a, b = m.p[:, f[0]], m.p[:, f[1]]
    dtheta = np.abs(np.arctan2(a[0] * b[1] - a[1] * b[0], np.sum(a * b, axis=0)))
    assert dtheta.sum() == pytest.approx(np.pi, rel=1e-12)
    assert integral_of_one(m) == pytest.approx(0.5 * R ** 2 * np.sum(np.sin(dtheta)), rel=1e-12)
    # second order in the facet angle: each chord cuts off R^2 (dtheta - sin dtheta) / 2 <= R^2 dtheta^3 / 12
    deficit = np.pi * R ** 2 / 2 - integral_of_one(m)
    assert 0 < deficit <= R ** 2 * np.sum(dtheta ** 3) / 12 * (1 + 1e-9)


@pytest.mark.parametrize("which", ["graded_quad", "graded_tri"])
def test_graded_quality(which, request):
    q = mesh_quality(request.getfixturevalue(which))
    # longest-edge bisection at most halves the smallest angle of the starting fan, 45 degrees for
    # the fan of 2 right triangles (Rivara 1984); snapping onto the circle and smoothing must not
    # spoil that. A triangle's other two angles are then >= 22.5 degrees each.
    lo = 45 / 2
    assert q["min_angle"] > lo and q["max_angle"] < 180 - (2 * lo if which == "graded_tri" else lo)
    assert q["min_scaled_jacobian"] > np.sin(np.radians(lo))
    # elements sharing a facet are about one bisection level apart: sqrt of an area ratio 2 to 4
    assert q["max_size_ratio"] < 2


def test_graded_scales_with_the_radius():
    small = half_disk(radius=2.0, h_contact=0.05, center=(1.0, -1.0))
    big = half_disk(radius=2e6, h_contact=5e4, center=(1e6, -1e6))
    np.testing.assert_array_equal(big.t, small.t)
    np.testing.assert_allclose(big.p, 1e6 * small.p, rtol=0, atol=1e-12 * 2e6)


def test_graded_small_mesh_stiffness(small_quad):
    assert_half_disk(small_quad)
    assert_one_zero_eigenvalue(small_quad)


def test_graded_is_deterministic(small_quad):
    np.testing.assert_array_equal(half_disk(h_contact=0.25, h_far=1.0, zone=0.5).p, small_quad.p)


def test_graded_counts_grow_with_finer_contact(graded_quad):
    meshes_ = [half_disk(h_contact=h) for h in (0.12, 0.06)] + [graded_quad]
    counts = [m.t.shape[1] for m in meshes_]
    assert counts[0] < counts[1] < counts[2]
    for m, h in zip(meshes_, (0.12, 0.06, 0.03)):
        assert 0.5 < m.t.shape[1] / expected_count(m, h) < 2


@pytest.mark.parametrize("kind", ["quad", "tri"])
def test_graded_refine_keeps_circle_and_quadruples(kind):
    base = half_disk(h_contact=0.2, h_far=1.0, kind=kind)
    fine = half_disk(h_contact=0.2, h_far=1.0, kind=kind, refine=1)
    assert fine.t.shape[1] == 4 * base.t.shape[1]
    assert len(fine.boundaries["surface"]) == 2 * len(base.boundaries["surface"])
    assert_half_disk(fine)
    assert integral_of_one(base) < integral_of_one(fine)  # refined surface nodes pushed out to the circle


def test_graded_contact_point_and_center():
    c, cp = (1.0, 3.0), (3.0, 3.0)  # contact at the equator of a shifted sphere of radius 2
    m = half_disk(radius=2.0, h_contact=0.05, contact_point=cp, center=c)
    assert_half_disk(m, center=c, radius=2.0)
    assert np.min(np.linalg.norm(m.p - np.array(cp)[:, None], axis=0)) == 0.0  # it is a node
    near_contact = node_count_within(m, "surface", cp, 0.2)
    near_pole = node_count_within(m, "surface", (1.0, 1.0), 0.2)
    assert near_contact >= 7 and near_pole <= 2


@pytest.mark.parametrize("cp", [(2.0 * np.cos(0.3), 2.0 * np.sin(0.3)), (0.0, -0.7), (0.55, 0.9)],
                         ids=["surface", "axis", "interior"])
def test_graded_contact_point_off_the_levels_becomes_a_node(cp):
    # points that no bisection level hits: a node is moved onto each, the mesh stays valid and fine there
    m = half_disk(radius=2.0, h_contact=0.05, contact_point=cp, kind="tri")
    assert_half_disk(m, radius=2.0)
    # a surface point is the node snapped onto the circle, so equal to round-off only
    assert np.min(np.linalg.norm(m.p - np.array(cp)[:, None], axis=0)) <= 1e-15 * 2.0
    assert mesh_quality(m)["min_angle"] > 45 / 2 / 1.5
    h = np.linalg.norm(np.diff(m.p[:, m.facets], axis=1)[:, 0], axis=0)
    mid = m.p[:, m.facets].mean(axis=1)
    assert h[np.linalg.norm(mid - np.array(cp)[:, None], axis=0) < 0.1].max() < 2 * 0.05


@pytest.mark.parametrize("kwargs, name", [
    (dict(radius=0.0), "radius"),
    (dict(h_contact=0.0), "h_contact"),
    (dict(h_contact=6.0), "h_contact"),
    (dict(h_far=0.01), "h_far"),
    (dict(growth=0.9), "growth"),
    (dict(growth=3.0), "growth"),
    (dict(zone=-1.0), "zone"),
    (dict(kind="hex"), "kind"),
    (dict(refine=-1), "refine"),
    (dict(refine=1.5), "refine"),
    (dict(contact_point=(0.0, -6.0)), "contact_point"),
    (dict(contact_point=(-1.0, 0.0)), "contact_point"),
    (dict(contact_point=(5.0 * np.sin(0.001), -5.0 * np.cos(0.001))), "contact_point"),  # 5e-3 from the pole
    (dict(contact_point=(0.0, 0.005)), "contact_point"),                                   # 5e-3 from the centre
    (dict(order=3), "order"),
    (dict(center=(0.0, 0.0, 0.0)), "center"),
])
def test_graded_rejects_bad_input(kwargs, name):
    with pytest.raises(ValueError, match=name):
        half_disk(**kwargs)


# ------------------------------------------------------------------ queries
def test_node_count_within_counts_nodes_at_the_distance():
    m = bar(1.0, 1.0, 4, 4)
    assert node_count_within(m, "bottom", (0.0, 0.0), 0.5) == 3
    assert node_count_within(m, "bottom", (0.0, 0.0), 0.0) == 1
    assert node_count_within(m, "left", (5.0, 5.0), 1.0) == 0


def test_node_count_within_on_the_paper_mesh(paper):
    # surface nodes 5 * pi / 26 = 0.60 apart: within 0.26 only the pole, within 0.7 two nodes
    assert node_count_within(paper, "surface", POLE, 0.26) == 1
    assert node_count_within(paper, "surface", POLE, 0.7) == 2


@pytest.mark.parametrize("args, name", [
    (("nope", (0.0, 0.0), 1.0), "boundary"),
    (("left", (0.0,), 1.0), "point"),
    (("left", (0.0, 0.0), -1.0), "distance"),
])
def test_node_count_within_rejects_bad_input(args, name):
    with pytest.raises(ValueError, match=name):
        node_count_within(bar(1.0, 1.0, 2), *args)


def test_mesh_quality_of_a_square_grid_and_the_paper_mesh(paper):
    q = mesh_quality(bar(2.0, 1.0, 2, 1))
    assert q["min_angle"] == pytest.approx(90) and q["max_angle"] == pytest.approx(90)
    assert q["max_aspect"] == pytest.approx(1) and q["min_scaled_jacobian"] == pytest.approx(1)
    qp = mesh_quality(paper)
    # the two cells at the block's arc corners have one angle of 180 - 180/26 degrees
    assert qp["max_angle"] == pytest.approx(180 - 180 / 26)
    assert qp["min_scaled_jacobian"] > 0.1
    assert qp["min_angle"] > 25  # the Coons patch alone has 16.7 degrees at the poles


def test_docstring_examples_run():
    result = doctest.testmod(meshes)
    assert result.attempted > 0 and result.failed == 0
