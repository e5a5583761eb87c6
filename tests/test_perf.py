"""The fused and kept computations of the step (issue 11) against the plain ones.

Each shortcut is compared with an independent way to the same number: the
body-by-body diagnostics and momenta, a per-body loop, scipy's own vstack, a
brute-force distance to a polyline, a fresh product. ``tests/test_reference_answers.py``
pins the runs' answers themselves.
"""
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import skfem_contact as sc
from skfem_contact.apps import bench
from skfem_contact.dynamics.reactions import Momenta
from skfem_contact.dynamics.simulate import courant_number
from skfem_contact.dynamics.step import State
from skfem_contact.dynamics.system import (System, body_diagnostics, body_max_abs, linearize,
                                           vstack_csr)
from skfem_contact.errors import CourantWarning
from skfem_contact.model import contact as C
from skfem_contact.model.contact import rotation_matrix
from skfem_contact.model.meshes import bar

MAT = sc.Material(E=1e7, nu=0.3, rho=1000.0)


def _mixed_scene():
    """A spinning free block, a rigid body (no deformation DOFs) between it and a supported
    bar whose support moves: every path of the diagnostics."""
    a = sc.ElasticBody(bar(0.1, 0.05, 4, 2), MAT, velocity=(1.0, 0.5), angular_velocity=3.0)
    r = sc.RigidBody(bar(0.1, 0.1, 1, 1, origin=(0.3, 0.0)), density=500.0, velocity=(0.0, -1.0))
    b = sc.ElasticBody(bar(0.2, 0.02, 6, 1, origin=(0.0, 0.3)), MAT,
                       supports={"left": ("x", lambda t: (1e-4 * np.sin(t), 0.0))})
    c = sc.ElasticBody(bar(0.1, 0.05, 3, 2, origin=(0.6, 0.0)), MAT, velocity=(-0.2, 0.0))
    return sc.Scene([a, r, b, c])


def _random_state(system, seed=0):
    rng = np.random.default_rng(seed)
    n, nr, nb = system.n_dofs, system.n_rigid, len(system.bodies)
    return State(t=0.3, V=1e-3 * rng.standard_normal(n), Vdot=rng.standard_normal(n),
                    Udot=rng.standard_normal(nr), X=rng.standard_normal((nb, 2)),
                    theta=rng.standard_normal(nb))


def _momenta_body_by_body(system, mom, state):
    """The momenta as each body's own products (the loop the fused pass replaced)."""
    nb = len(system.bodies)
    p, L = np.zeros((nb, 2)), np.zeros(nb)
    u = system.rigid_parts(state.Udot)
    for i, b in enumerate(system.bodies):
        vd = state.Vdot[system.vslice(i)]
        p[i] = b.mass_total * u[i, :2] + rotation_matrix(state.theta[i]) @ (system.com_rows[i] @ vd)
        X = state.X[i]
        L[i] = X[0] * p[i, 1] - X[1] * p[i, 0] + mom.polar[i] * u[i, 2] + mom.rows[i] @ vd
    return p, L


@pytest.mark.parametrize("seed", [0, 1])
def test_fused_diagnostics_are_the_body_by_body_ones(seed):
    """COM, its velocity, the energies and the momenta of all bodies in one pass equal each
    body's own products (rigid body without DOFs and a moving support included)."""
    system = System(_mixed_scene(), dt=1e-3)
    state = _random_state(system, seed)
    mom = Momenta(system)
    com, vcom, kinetic, strain, p, L = mom.diagnostics(state)
    ref = [body_diagnostics(system, i, state) for i in range(len(system.bodies))]
    scale = max(abs(x) for d in ref for x in np.ravel(d[:2]))
    assert np.abs(com - [d[0] for d in ref]).max() <= 1e-13 * scale
    assert np.abs(vcom - [d[1] for d in ref]).max() <= 1e-13 * scale
    assert kinetic == pytest.approx(sum(d[2] for d in ref), rel=1e-13)
    assert strain == pytest.approx(sum(d[3] for d in ref), rel=1e-13)
    p_ref, L_ref = _momenta_body_by_body(system, mom, state)
    assert np.abs(p - p_ref).max() <= 1e-13 * np.abs(p_ref).max()
    assert np.abs(L - L_ref).max() <= 1e-13 * np.abs(L_ref).max()


def test_fused_energies_without_moving_supports():
    """The stacked ``M`` and ``K`` give the sum of the bodies' energies (no moving support:
    the single-product path)."""
    a = sc.ElasticBody(bar(0.1, 0.05, 4, 2), MAT, velocity=(1.0, 0.5), angular_velocity=3.0)
    r = sc.RigidBody(bar(0.1, 0.1, 1, 1, origin=(0.3, 0.0)), density=500.0)
    c = sc.ElasticBody(bar(0.1, 0.05, 3, 2, origin=(0.6, 0.0)), MAT, supports={"left": "xy"})
    system = System(sc.Scene([a, r, c]), dt=1e-3)
    state = _random_state(system, 3)
    _, _, kinetic, strain, _, _ = Momenta(system).diagnostics(state)
    ref = [body_diagnostics(system, i, state) for i in range(3)]
    assert kinetic == pytest.approx(sum(d[2] for d in ref), rel=1e-13)
    assert strain == pytest.approx(sum(d[3] for d in ref), rel=1e-13) and strain > 0.0


def test_body_max_abs_matches_a_loop_with_bodies_without_dofs():
    system = System(_mixed_scene(), dt=1e-3)
    x = np.random.default_rng(2).standard_normal(system.n_dofs)
    x[system.vslice(3)] *= 100.0
    ref = [np.abs(x[system.vslice(i)]).max(initial=0.0) for i in range(len(system.bodies))]
    assert np.array_equal(body_max_abs(system, x), ref)
    assert body_max_abs(system, x)[1] == 0.0             # the rigid body has no deformation
    x[system.voff[2]] = np.nan                           # NaN is kept, not hidden
    assert np.isnan(body_max_abs(system, x)[2])


def test_vstack_csr_is_scipys():
    rng = np.random.default_rng(0)
    for t in range(50):
        mats = [sp.random(int(rng.integers(0, 6)), 7, density=rng.random(), format="csr",
                          random_state=10 * t + k) for k in range(int(rng.integers(1, 5)))]
        a, b = vstack_csr(mats), sp.vstack(mats).tocsr()
        assert a.shape == b.shape and (a != b).nnz == 0
        assert np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
    with pytest.raises(ValueError, match="column counts"):
        vstack_csr([sp.csr_matrix((1, 2)), sp.csr_matrix((1, 3))])


def _point_polyline_distance(P, A, B):
    """Brute force: the distance of each point to the closest point on any segment."""
    d = np.full(P.shape[1], np.inf)
    for a, b in zip(A.T, B.T):
        t = b - a
        xi = np.clip(((P.T - a) @ t) / (t @ t), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(P.T - (a + xi[:, None] * t), axis=1))
    return d


@pytest.mark.parametrize("seed", range(4))
def test_closest_pairs_gap_is_the_distance_to_a_closed_polygon(seed):
    """Around a closed polygon every point gets a row, and each row's |gap| is the point's
    distance to the polygon (brute force); outside points are open (gap < 0). Points on a
    vertex's bisector tie and take the shared-foot path, the others the single-foot one."""
    rng = np.random.default_rng(seed)
    s = 7
    ang = np.sort(rng.uniform(0, 2 * np.pi, s))
    V = np.array([np.cos(ang), np.sin(ang)])        # convex: inside is every half-plane's
    ends = np.array([np.arange(s), (np.arange(s) + 1) % s])
    A, B = V[:, ends[0]], V[:, ends[1]]
    t = B - A
    normals = np.array([t[1], -t[0]]) / np.linalg.norm(t, axis=0)     # outward (counter-clockwise)
    free = rng.uniform(-2, 2, (2, 40))
    cases = [(free, None), (np.hstack([free, 1.5 * V]), C._end_topology(ends))]   # + ties
    for P, topology in cases:
        chk = -P / np.linalg.norm(P, axis=0)                           # facing the polygon
        j, k, xi, gap, n = C._closest_pairs(P, A, B, normals, chk, 1e-9, ends=ends,
                                            topology=topology)
        d = _point_polyline_distance(P, A, B)
        assert set(j) == set(range(P.shape[1]))
        assert np.abs(np.abs(gap) - d[j]).max() <= 1e-12
        inside = np.array([np.all(normals.T @ p - np.sum(normals * A, axis=0) < 0) for p in P.T])
        assert np.all((gap[~inside[j]] < 0)) and np.all(gap[inside[j]] > 0)
        assert np.allclose(np.linalg.norm(n, axis=0), 1.0, rtol=0, atol=1e-14)


def test_kept_gap_follows_the_deformation_it_is_asked_for():
    """``Geometry.gap(V)`` is ``D V + G0`` for each ``V`` asked, a new array object a new product."""
    body = sc.ElasticBody(bar(1.0, 0.2, 8, 2), MAT)
    scene = sc.Scene([body], [sc.Contact(body, sc.RigidPlane(), surface_a="bottom")])
    system = System(scene, dt=1e-3)
    V = np.random.default_rng(0).standard_normal(system.n_dofs) * 1e-3
    geom = linearize(system, np.array([[0.5, 0.1]]), np.zeros(1), V=V)
    g1 = geom.gap(V)
    assert np.array_equal(g1, geom.D @ V + geom.G0) and geom.gap(V) is g1
    V2 = 2.0 * V
    assert np.array_equal(geom.gap(V2), geom.D @ V2 + geom.G0)


@pytest.mark.parametrize("shape", bench.SHAPES)
def test_bench_shapes_are_in_contact_and_timed(shape):
    """Each shape of ``bench --shapes`` has contact rows and solves an LCP every step; the
    CFL 7 shape runs at Courant number 7."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CourantWarning)
        r = bench.bench_shape(shape, 300, steps=2, warmup=1)
    c, p = r["contact"], r["plain"]
    assert r["rows_mean"] > 0 and c["lcp_steps"] == 2 and p["lcp_steps"] == 0
    assert r["ratio"] == pytest.approx(c["median_step_s"] / p["median_step_s"])
    assert r["kstar_solve_s"] > 0 and np.isfinite(r["ratio"])
    if shape == "cfl7":
        scene, _, dt = bench.shape_scenes(shape, 300)
        assert courant_number(scene, dt)[0] == pytest.approx(7.0, rel=1e-12)
    if shape == "patches":
        assert len(bench.shape_scenes(shape, 300)[0].contacts) == bench.ROLLERS
    assert "ratio" in bench.shapes_table([r])


# -- the small contact's shortcuts (perf2) ------------------------------------------------

def _one_segment(seed):
    """A random segment, its normal, and points around it (beyond its ends too)."""
    rng = np.random.default_rng(seed)
    A, B = rng.uniform(-1, 1, (2, 1)), rng.uniform(-1, 1, (2, 1))
    t = B - A
    n = np.array([t[1], -t[0]]) / np.linalg.norm(t)
    mid, L = 0.5 * (A + B), np.linalg.norm(t)
    P = mid + L * rng.uniform(-1.2, 1.2, (2, 9))
    chk = -n + 0.3 * rng.standard_normal((2, 9))
    return P, A, B, n, chk / np.linalg.norm(chk, axis=0)


@pytest.mark.parametrize("seed", range(6))
def test_one_segment_rows_are_the_general_paths(seed):
    """A single target segment takes its rows without the tie scatters; the same segment
    with a second one far away (never the closest) takes the general path: the rows on the
    first agree exactly, and each |gap| is the brute-force distance (a foot inside the
    segment) or the distance to the end vertex."""
    P, A, B, n, chk = _one_segment(seed)
    ref = (P + 1e-3, A, B)                          # an undeformed placement: open ends decided
    one = C._closest_pairs(P, A, B, n, chk, 1e-9, ends=np.array([[0], [1]]), reference=ref)
    far = 1e3 * np.ones((2, 1))
    A2, B2, n2 = np.hstack([A, A + far]), np.hstack([B, B + far]), np.hstack([n, n])
    two = C._closest_pairs(P, A2, B2, n2, chk, 1e-9, ends=np.array([[0, 2], [1, 3]]),
                           reference=(ref[0], A2, B2))
    assert np.all(two[1] == 0)
    for x, y in zip(one, two):
        assert np.array_equal(x, y)
    j, _, _, gap, _ = one
    assert np.abs(np.abs(gap) - _point_polyline_distance(P, A, B)[j]).max() <= 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_reference_placed_on_demand_is_the_placed_one(seed):
    """``reference`` given as a function (placed only where a foot passes an open end) gives
    the rows the placed tuple gives: with points beyond the ends, some covered, some not."""
    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(-1, 1, 5))
    V = np.vstack([x, 0.1 * rng.standard_normal(5)])
    ends = np.array([np.arange(4), np.arange(1, 5)])
    A, B = V[:, ends[0]], V[:, ends[1]]
    t = B - A
    n = np.array([t[1], -t[0]]) / np.linalg.norm(t, axis=0)
    P = np.vstack([rng.uniform(-1.5, 1.5, 12), rng.uniform(-0.3, 0.3, 12)])
    P[:, :2] = [[x[0] - 0.05, x[-1] + 0.05], [V[1, 0], V[1, -1]]]       # past each end
    chk = np.tile([[0.0], [-1.0]], 12)
    # undeformed, the points past the ends lay over the surface: they keep their rows
    ref = (np.vstack([np.clip(P[0], x[0] + 0.01, x[-1] - 0.01), P[1]]), A, B)
    calls = []
    lazy = C._closest_pairs(P, A, B, n, chk, 1e-9, ends=ends,
                            reference=lambda: calls.append(1) or ref)
    eager = C._closest_pairs(P, A, B, n, chk, 1e-9, ends=ends, reference=ref)
    assert calls == [1]                              # some foot passed an open end
    for u, w in zip(lazy, eager):
        assert np.array_equal(u, w)
    bare = C._closest_pairs(P, A, B, n, chk, 1e-9, ends=ends)
    assert lazy[0].size > bare[0].size               # the reference decided some rows


def test_rows_with_a_reach_are_the_rows_without_on_a_small_contact():
    """Below ``DENSE_PAIRS`` every pair is taken, so the reach (whose radius is no longer
    computed there) leaves the rows as they are without it."""
    b1 = sc.ElasticBody(bar(0.08, 0.01, 4), MAT, velocity=(0.01, 0.0))
    b2 = sc.ElasticBody(bar(0.16, 0.01, 8, origin=(0.0805, 0.0)), MAT)
    c = sc.Contact(b1, b2, surface_a="right", surface_b="left")
    pa, pb = (np.array([0.04, 0.005]), 0.01), (np.array([0.1605, 0.005]), -0.02)
    with_reach, without = C.elastic_rows(c, pa, pb, reach=1e-3), C.elastic_rows(c, pa, pb)
    assert with_reach.size > 0
    assert np.array_equal(with_reach.G0, without.G0)
    assert np.array_equal(with_reach.normal, without.normal)
    for ea, eb in zip(with_reach.entries, without.entries):
        assert all(np.array_equal(x, y) for x, y in zip(ea[1:], eb[1:]))


def test_kept_rotations_are_rotation_matrix():
    """``rotation_of`` is :func:`rotation_matrix`, read-only (it is shared) for any angle."""
    for theta in (0.0, -0.0, 1e-300, 0.3, -2.0, np.float64(7.5), np.pi):
        R = C.rotation_of(theta)
        assert np.array_equal(R, rotation_matrix(theta)) and not R.flags.writeable
    assert C.rotation_of(0.3) is C.rotation_of(np.float64(0.3))


def test_kept_bounds_follow_the_state_they_are_asked_for():
    """The speed and deformation bounds of a state are kept per array object: the same
    arrays give the kept answer, new ones (even of equal values) a fresh one, each equal
    to the bound computed from scratch (a loop over bodies)."""
    from skfem_contact.dynamics.system import deformation_bounds, speed_bounds
    system = System(_mixed_scene(), dt=1e-3)
    s1, s2 = _random_state(system, 0), _random_state(system, 1)

    def fresh(state):
        u = system.rigid_parts(state.Udot)
        out = np.zeros(len(system.bodies))
        for i in range(len(system.bodies)):
            vd = state.Vdot[system.vslice(i)]
            out[i] = (np.hypot(u[i, 0], u[i, 1]) + abs(u[i, 2]) * system.radius[i]
                      + np.sqrt(2.0) * (np.abs(vd).max() if vd.size else 0.0))
        return out
    a = speed_bounds(system, s1)
    assert speed_bounds(system, s1) is a and np.allclose(a, fresh(s1), rtol=1e-15, atol=0)
    assert np.allclose(speed_bounds(system, s2), fresh(s2), rtol=1e-15, atol=0)
    d1 = deformation_bounds(system, s1.V)
    assert deformation_bounds(system, s1.V) is d1
    V = s1.V.copy()
    V[0] += 1.0
    assert deformation_bounds(system, V)[0] == pytest.approx(np.sqrt(2.0) * np.abs(
        V[system.vslice(0)]).max(), rel=1e-15)


@pytest.mark.parametrize("inside", [False, True])
def test_disk_rows_in_one_pass_are_the_generic_ones(inside):
    """A rigid disk's gaps and normals in one pass are those of its ``g`` and ``grad``
    through the generic implicit-surface path, exactly (the centre itself, NaN and a moving
    disk included), and outside the disk the gap is the distance to its circle."""
    from skfem_contact.model.obstacles import ImplicitSurface
    rng = np.random.default_rng(int(inside))
    disk = sc.RigidDisk(center=(0.3, -0.1), radius=0.7, inside=inside,
                        position=lambda t: (0.1 * t, -0.2 * t))
    for t in (0.0, 0.37):
        x = rng.uniform(-2, 2, (2, 40))
        x[:, 0] = disk.center + disk.offset(t)
        x[0, 1] = np.nan
        one, generic = disk._at(x, t), ImplicitSurface._at(disk, x, t)
        assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(one, generic))
        r = np.linalg.norm(x - (disk.center + disk.offset(t))[:, None], axis=0)
        expect = (r - disk.radius) if inside else (disk.radius - r)
        ok = np.isfinite(r)
        assert np.allclose(one[0][ok], expect[ok], rtol=0, atol=1e-15)


# -- the second pass where the rule drops it whole (pass2) ----------------------------------

STEEL = sc.Material(E=0.206e12, nu=0.0, rho=0.785e4)


def _bars(scale=1.0, passes=None):
    """The paper's bars (10 + 20 quads, the scene of the bar benchmark), lengths x ``scale``."""
    b1 = sc.ElasticBody(bar(0.08 * scale, 0.01 * scale, 10), STEEL, model="plane_stress",
                        thickness=0.02, velocity=(0.01, 0.0))
    b2 = sc.ElasticBody(bar(0.16 * scale, 0.01 * scale, 20, origin=(0.08 * scale, 0.0)), STEEL,
                        model="plane_stress", thickness=0.02)
    kw = {} if passes is None else dict(passes=passes)
    return sc.Scene([b1, b2], contacts=[sc.Contact(b1, b2, "right", "left", **kw)])


def _tilted_blocks(angle, shift=0.0, scale=1.0, offset=0.0):
    """tests/test_symmetric_contact.py's flat blocks (b ``offset`` along their faces), both
    meshes turned by ``angle`` about the origin, x ``scale`` and moved by ``shift`` along x
    (their faces along no axis)."""
    import dataclasses
    from test_symmetric_contact import _blocks
    R = scale * rotation_matrix(angle)
    old = _blocks(offset, None)
    bodies = [sc.ElasticBody(dataclasses.replace(b.mesh, doflocs=R @ b.mesh.doflocs
                                                 + np.array([[shift], [0.0]])),
                             b.material, velocity=tuple(R @ np.asarray(b.velocity))) for b in old.bodies]
    return sc.Scene(bodies, [sc.Contact(*bodies, "right", "left")])


def _pass_decisions(scene, dt, steps):
    """At every state of a run: (second_pass_void, the size of the second pass built in full
    and judged by second_pass), on the deformed surfaces as linearize places them."""
    from itertools import islice
    from skfem_contact.dynamics.system import vertex_deformation
    stepper, state, geom = sc.prepare(scene, dt=dt)
    system, c = stepper.system, scene.contacts[0]
    back, ia, ib = c.reverse, scene.index(c.a), scene.index(c.b)
    out = []
    for state, _, _ in islice(sc.evolve(stepper, state, geom), steps):
        V = state.V
        pa, pb = (state.X[ia], state.theta[ia]), (state.X[ib], state.theta[ib])
        first = C.elastic_rows(c, pa, pb, vertex_deformation(system, V, ia, c.check_vertices),
                               vertex_deformation(system, V, ib, c.segment_vertices))
        second = C.second_pass(first, C.elastic_rows(
            back, pb, pa, vertex_deformation(system, V, ib, back.check_vertices),
            vertex_deformation(system, V, ia, back.segment_vertices)))
        out.append((C.second_pass_void(c, first, pb), second.size))
    return np.array(out)


def _ring():
    from test_curved_contact import MAT as M, disk_in_ring
    scene, h = disk_in_ring(0.5)
    return scene, h / M.wave_speed


VOID_SCENES = {   # scene, dt, steps, whether the shortcut holds at every state
    "bars": (lambda: (_bars(), 2e-6), 50, True),
    "blocks turned 30 deg": (lambda: (_tilted_blocks(np.pi / 6), 0.02), 150, True),
    "blocks offset": (lambda: (__import__("test_symmetric_contact")._blocks(0.5, None), 0.02), 400,
                      False),
    "disk in ring": (lambda: _ring(), 60, False),
}


@pytest.mark.parametrize("name", list(VOID_SCENES))
def test_a_void_second_pass_is_one_the_rule_drops_whole(name):
    """Where ``second_pass_void`` says so, the second pass built in full and judged by the
    rule has no row left; it says so at every state of the bars and of flat blocks turned
    off the axes, and never where the rule keeps rows (a corner of the offset blocks on
    the other's face, the disk in a ring, whose surfaces do not conform)."""
    make, steps, everywhere = VOID_SCENES[name]
    scene, dt = make()
    d = _pass_decisions(scene, dt, steps)
    void, size = d[:, 0].astype(bool), d[:, 1]
    assert np.all(size[void] == 0)
    if everywhere:
        assert void.all()
    else:
        assert not void.any() and size.max() > 0


def _run_arrays(res):
    out = {k: v for k, v in vars(res).items() if isinstance(v, np.ndarray)}
    out.update({f"energy.{k}": v for k, v in res.energy.items()})
    return out


@pytest.mark.parametrize("name", ["bars", "blocks", "blocks offset"])
def test_the_shortcut_run_is_the_built_run_bitwise(name, monkeypatch):
    """A run that skips the void second pass is, to the last bit, the run that builds and
    judges it every step (the shortcut turned off)."""
    from test_symmetric_contact import _blocks
    from skfem_contact.dynamics import system as S
    make = {"bars": lambda: (_bars(), 2e-6, 1e-4), "blocks": lambda: (_blocks(0.0, None), 0.02, 4.0),
            "blocks offset": lambda: (_blocks(0.5, None), 0.02, 4.0)}[name]
    scene, dt, t_end = make()
    fast = sc.simulate(scene, dt=dt, t_end=t_end, fields_every=5)
    monkeypatch.setattr(S, "second_pass_void", lambda *a, **k: False)
    built = sc.simulate(scene, dt=dt, t_end=t_end, fields_every=5)
    a, b = _run_arrays(fast), _run_arrays(built)
    # a void pass whose nodes of b face a's is not measured: they stand on held nodes of
    # a, in by the faces' bend over their offset at most (built, measured 1.5e-9 of the
    # blocks' size offset by a face, 3e-17 of the bars'; the measure is not the run)
    size = np.ptp(np.concatenate([x.r0 for x in (scene.contacts[0].a, scene.contacts[0].b)],
                                 axis=1), axis=1).max()
    for x in (a, b):
        assert x.pop("unseen_penetration").max() <= 1e-8 * size
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    for f, g in zip(fast.fields, built.fields):
        assert all(np.array_equal(x, y) for x, y in zip(f["displacement"] + f["velocity"],
                                                        g["displacement"] + g["velocity"]))
    assert fast.stats["lcp_solves"] > 5


def test_the_second_pass_is_not_built_on_flat_faces(monkeypatch):
    """The bars' second pass, which the rule drops at every step, is never built (main built
    it every step, ~0.3 ms of the bar's 0.7 ms); the disk in a ring, whose rows it keeps,
    still builds it."""
    from skfem_contact.dynamics import system as S
    built = []

    def counted(contact, *args, **kw):
        built.append(contact)
        return C.elastic_rows(contact, *args, **kw)
    monkeypatch.setattr(S, "elastic_rows", counted)
    scene = _bars()
    sc.simulate(scene, dt=2e-6, t_end=1e-4)
    assert len(built) > 30 and scene.contacts[0].reverse not in built
    built.clear()
    scene, dt = _ring()
    sc.simulate(scene, dt=dt, t_end=5 * dt)
    assert scene.contacts[0].reverse in built


def _void_at_rest(scene):
    """``second_pass_void`` of the scene's first contact with the bodies as meshed."""
    c = scene.contacts[0]
    pa, pb = (c.a.com, 0.0), (c.b.com, 0.0)
    first = C.elastic_rows(c, pa, pb)
    assert first.size == c.check_vertices.size
    return C.second_pass_void(c, first, pb)


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
def test_the_void_second_pass_is_scale_free(scale):
    """The bars and the turned blocks, every length x 1e-6 or x 1e6, take the shortcut as
    at scale 1; the turned blocks moved 1e7 of their size off the origin do not (the
    round-off of placing them there is above the bound), nor do two flat faces with a
    vertex of b out of line by 1e-6 of a segment."""
    assert _void_at_rest(_bars(scale)) and _void_at_rest(_tilted_blocks(np.pi / 6, scale=scale))
    assert not _void_at_rest(_tilted_blocks(np.pi / 6, shift=1e7 * scale, scale=scale))
    import dataclasses
    a, b = _tilted_blocks(0.0, scale=scale).bodies
    p = b.mesh.doflocs.copy()
    p[0, (p[0] == p[0].min()) & (p[1] == 0.5 * scale)] -= 0.5e-6 * scale   # b's left face bent
    b = sc.ElasticBody(dataclasses.replace(b.mesh, doflocs=p), b.material)
    assert not _void_at_rest(sc.Scene([a, b], [sc.Contact(a, b, "right", "left")]))


def test_kept_skew_table_is_skew_on_every_pairing():
    """The skew kept per contact is :func:`_skew` of each (check point, segment) pairing, to
    the bit (the disk in a ring's second pass, which reads it); above ``DENSE_PAIRS``
    pairings none is kept and the rows' own are computed."""
    scene, _ = _ring()
    back = scene.contacts[0].reverse
    m, s = back.check_vertices.size, back.segments.shape[1]
    j, k = np.divmod(np.arange(m * s), s)
    table = np.abs(np.sin(back._angle_table))
    assert np.array_equal(table[j, k], C._skew(back, j, back.segments[:, k]))
    assert np.isfinite(table).all() and (table > C.CONFORM).any()
    big = sc.Contact(*(sc.ElasticBody(bar(1.0, 1.0, 40, 2, origin=(x, 0.0)), MAT) for x in (0.0, 1.0)))
    assert big.check_vertices.size * big.segments.shape[1] > C.DENSE_PAIRS
    rows, seg = np.array([0, 5, 7]), np.array([3, 0, 60])
    assert big._angle_table is None
    assert np.array_equal(big._skew_of(rows, seg), C._skew(big, rows, big.segments[:, seg]))


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
def test_unturned_box_is_the_placed_box(scale):
    """The broad phase's box of an unturned body, from the kept box of its reference
    positions, is the box of the placed positions to the bit, at any scale and offset."""
    from skfem_contact.dynamics.system import _placed_box
    rng = np.random.default_rng(int(np.log10(scale)) + 6)
    for _ in range(20):
        r0 = scale * rng.standard_normal((2, 30))
        x = scale * 10.0 ** rng.uniform(-3, 6) * rng.standard_normal(2)
        box = (r0.min(axis=1), r0.max(axis=1))
        for theta in (0.0, -0.0):
            P = x[:, None] + rotation_matrix(theta) @ r0
            lo, hi = _placed_box(x, theta, r0, box)
            assert np.array_equal(lo, P.min(axis=1)) and np.array_equal(hi, P.max(axis=1))


def test_rows_without_measures_are_the_same_rows():
    """The first pass's rows built without the measures only a second pass is judged by
    are the rows built with them, the same feet included."""
    a, b = _tilted_blocks(0.3).bodies
    c = sc.Contact(a, b, "right", "left")
    rng = np.random.default_rng(0)
    va, vb = 1e-3 * rng.standard_normal(a.r0.shape), 1e-3 * rng.standard_normal(b.r0.shape)
    pa, pb = (a.com, 0.1), (b.com + 0.01, 0.1)
    full = C.elastic_rows(c, pa, pb, va, vb)
    for measures in ("feet", False):
        part = C.elastic_rows(c, pa, pb, va, vb, measures=measures)
        assert all(np.array_equal(getattr(full, f), getattr(part, f)) for f in ("G0", "normal", "check"))
        for ea, eb in zip(full.entries, part.entries):
            assert ea[0] is eb[0] and all(np.array_equal(x, y) for x, y in zip(ea[1:], eb[1:]))
        assert part.skew is None and part.check_ref is None
        assert np.array_equal(part.foot_ref, full.foot_ref) if measures else part.foot_ref is None


@pytest.mark.parametrize("seed", range(3))
def test_void_holds_wherever_it_is_claimed_at_random_poses(seed):
    """Flat blocks turned, scaled, offset along their faces, placed at random near their
    meshed poses with random deformations: wherever ``second_pass_void`` says so, the
    second pass built in full and judged by the rule is empty; it says so in a good part of
    the cases (unturned, turned, deformed), and never where a node of a has no row."""
    rng = np.random.default_rng(seed)
    claimed = 0
    for _ in range(40):
        angle = rng.choice([0.0, np.pi / 2, rng.uniform(-np.pi, np.pi)])
        scale = 10.0 ** rng.uniform(-3, 3)
        offset = rng.choice([0.0, rng.uniform(-0.6, 0.6)])
        scene = _tilted_blocks(angle, scale=scale, offset=offset)
        c = scene.contacts[0]
        a, b = c.a, c.b
        turn = rng.choice([0.0, rng.uniform(-0.3, 0.3)])             # the pair, about the origin
        R = rotation_matrix(turn)
        normal = R @ rotation_matrix(angle) @ np.array([1.0, 0.0])   # the faces' normal, placed
        if rng.random() < 0.5:      # moved and strained across the faces only: nodes stay aligned
            pa = (R @ a.com + scale * 1e-3 * rng.standard_normal() * normal, turn)
            va, vb = (scale * 1e-3 * (R.T @ normal)[:, None] * rng.standard_normal(x.r0.shape[1])
                      for x in (a, b))
        else:                       # any way
            pa = (R @ a.com + scale * 1e-3 * rng.standard_normal(2), turn + rng.choice([0.0, 1e-4]))
            va, vb = (scale * 1e-3 * rng.standard_normal(x.r0.shape) for x in (a, b))
        pb = (R @ b.com, turn)
        first = C.elastic_rows(c, pa, pb, va, vb, measures="feet")
        second = C.second_pass(first, C.elastic_rows(c.reverse, pb, pa, vb, va))
        void = C.second_pass_void(c, first, pb)
        assert not void or second.size == 0
        assert not void or np.unique(first.check).size == c.check_vertices.size
        claimed += void
    assert claimed >= 10


# -- the 3D factorisation (issue 15: bench --solid --factorisations) ------------------
def _solid_kstar(n=5):
    return bench.solid_kstar(n)[0]


def _splu_x(A, b):
    import scipy.sparse.linalg as spla
    return spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A").solve(b)


@pytest.mark.parametrize("backend, module", [("pardiso", "pypardiso"), ("cholmod", "sksparse")])
def test_3d_backend_is_splu_to_roundoff(backend, module):
    """Each optional 3D factorisation solves K* as SuperLU does, to round-off, for one and
    several right-hand sides; the relative residual is round-off too (independent of splu)."""
    pytest.importorskip(module)
    from skfem_contact.dynamics import factor
    A = _solid_kstar()
    solve = factor._FACTORISERS[backend](sp.csc_matrix(A))
    assert solve is not None
    b = np.random.default_rng(1).standard_normal((A.shape[0], 3))
    for rhs in (b[:, 0], b):
        x, ref = solve(rhs), _splu_x(A, rhs)
        assert x.shape == rhs.shape
        assert np.linalg.norm(x - ref) <= 1e-12 * np.linalg.norm(ref)
        assert np.linalg.norm(A @ x - rhs) <= 1e-13 * np.linalg.norm(rhs)


@pytest.mark.parametrize("backend, module", [("pardiso", "pypardiso"), ("cholmod", "sksparse")])
def test_3d_run_agrees_with_splu(monkeypatch, backend, module):
    """A 3D block resting on a plane: the contact forces and velocities of a run with each
    optional 3D factorisation equal those of a run with SuperLU to round-off."""
    pytest.importorskip(module)
    from skfem_contact.dynamics import factor

    def run(order):
        monkeypatch.setattr(factor, "BACKENDS_3D", order)
        return sc.simulate(bench.solid_scene(3), dt=bench.block_dt(), t_end=6 * bench.block_dt())
    monkeypatch.setattr(factor, "PARDISO_MIN_DOFS", 0)      # this block is small
    with_default = run((backend,))
    with_splu = run(("splu",))
    P, Q = with_default.contact_force, with_splu.contact_force
    assert np.abs(Q).max() > 0                       # the block presses on the plane
    assert np.abs(P - Q).max() <= 1e-10 * np.abs(Q).max()
    # velocities against the free fall's over the run (the block barely moves, resting)
    V, W = with_default.com_velocity, with_splu.com_velocity
    assert np.abs(V - W).max() <= 1e-9 * bench.BLOCK["gravity"] * with_splu.t[-1]


def test_3d_falls_back_when_refused():
    """A symmetric indefinite matrix, which no Cholesky takes: the 3D path falls through to
    SuperLU and still solves it (residual), as does a 2D system, always by SuperLU."""
    from skfem_contact.dynamics.factor import spd_solve
    A = sp.diags([np.r_[np.ones(5), -np.ones(5)] * 3.0, np.ones(9), np.ones(9)], [0, 1, -1],
                 format="csc")
    b = np.arange(1.0, 11.0)
    for dim in (2, 3):
        x = spd_solve(A, dim)(b)
        assert np.linalg.norm(A @ x - b) <= 1e-13 * np.linalg.norm(b)
    # 2D: not SPD, so SuperLU with partial pivoting, bit for bit
    assert np.array_equal(spd_solve(A, 2)(b), _splu_x(A, b))


def test_2d_factorisation_is_the_symmetric_elimination_and_agrees_with_pivoting():
    """From SYMMETRIC_MIN_DOFS up the 2D ``K*`` (the 1e4-DOF flat block's) is eliminated on
    the diagonal: every pivot there and positive (Sylvester: ``K*`` is SPD), and its answers
    agree with SuperLU's partial pivoting to round-off, with a round-off residual, on
    several right-hand sides. Below, the solve is partial pivoting's, bit for bit."""
    import scipy.sparse.linalg as spla
    from skfem_contact.dynamics import factor
    scene, _, dt = bench.shape_scenes("flat", 1e4)
    stepper, _, _ = sc.prepare(scene, dt)
    A = sp.csc_matrix(stepper.Kstar)
    assert A.shape[0] >= factor.SYMMETRIC_MIN_DOFS
    solve = factor.spd_solve(A, 2)
    assert factor._positive_diagonal_pivots(solve.__self__)
    b = np.random.default_rng(1).standard_normal((A.shape[0], 3))
    x, ref = solve(b), _splu_x(A, b)
    assert not np.array_equal(x, ref)            # the other elimination, not partial pivoting's
    assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max()
    assert np.linalg.norm(A @ x - b) <= 1e-13 * np.linalg.norm(b)
    small, _, dt = bench.shape_scenes("flat", 1e3)
    As = sp.csc_matrix(sc.prepare(small, dt)[0].Kstar)
    assert As.shape[0] < factor.SYMMETRIC_MIN_DOFS
    assert np.array_equal(factor.spd_solve(As, 2)(b[:As.shape[0]]), _splu_x(As, b[:As.shape[0]]))


def test_2d_run_on_the_symmetric_elimination_agrees_with_partial_pivoting(monkeypatch):
    """The 1e4-DOF flat block, pressed on its plane for 6 steps: its contact force and
    velocity histories on the symmetric elimination agree with the same run on partial
    pivoting (the threshold moved above the model) to round-off of their scales."""
    from skfem_contact.dynamics import factor
    scene, _, dt = bench.shape_scenes("flat", 1e4)

    def run():
        return sc.simulate(scene, dt=dt, t_end=6 * dt)
    fast = run()
    monkeypatch.setattr(factor, "SYMMETRIC_MIN_DOFS", 10**9)
    pivoting = run()
    P, Q = fast.contact_force, pivoting.contact_force
    assert np.abs(P).max() > 0.0
    assert np.abs(P - Q).max() <= 1e-10 * np.abs(Q).max()
    V, W = fast.com_velocity, pivoting.com_velocity
    assert np.abs(V - W).max() <= 1e-10 * bench.BLOCK["gravity"] * fast.t[-1]


def test_spd_solve_refuses_unknown_backend():
    from skfem_contact.dynamics.factor import spd_solve
    with pytest.raises(ValueError, match="backends"):
        spd_solve(sp.identity(3, format="csc"), 3, backends=("umfpack",))


def test_bench_solid_block_rests_on_its_whole_bottom_face():
    """``bench --solid``'s cube: every node of its bottom face, (n + 1)^2, is an active row
    on every timed step (the model the figures are for), and the K* solve is timed."""
    r = bench.bench_solid_size(200, steps=2, warmup=1)
    n = r["n"]
    assert r["dofs"] == 3 * (n + 1) ** 3
    assert r["contact"]["active_rows_min"] == r["contact_rows"] == (n + 1) ** 2
    assert r["contact"]["lcp_steps"] == 2 and r["kstar_solve_s"] > 0


def test_bench_factorisations_agree():
    """Every direct factorisation on offer solves the cube's K* to round-off, and agrees with
    SuperLU's answer; the iterative one meets its own tolerance."""
    rows = bench.bench_factorisations(3, repeats=1)
    assert rows[0]["method"] == "splu MMD_AT_PLUS_A"
    for r in rows:
        assert r["status"] == "ok", r
        bound = 1e-7 if "rtol 1e-08" in r["method"] else 1e-11
        assert r["residual"] <= bound and r["change"] <= bound, r


# -- impulse steps without a second solve (impulse1) -----------------------------------------

def _jump_scenes():
    """Scenes with impulses: a turning floating disk (mean-axis rows), two floating disks with
    different Rayleigh damping (per-body coefficients), a rigid hammer on a damped supported
    bar (a body without deformation DOFs), and a lumped bar pair (diagonal mass)."""
    from skfem import MeshTri
    from skfem_contact.apps import paper
    m = MeshTri.init_circle(2).scaled(0.05)
    a = sc.ElasticBody(m, MAT, model="plane_stress", velocity=(0.5, 0.0), damping=(200.0, 1e-5))
    b = sc.ElasticBody(m.translated((0.1, 0.0)), MAT, model="plane_stress", velocity=(-0.5, 0.0),
                       damping=(0.0, 3e-5))
    hammer = sc.RigidBody(bar(0.1, 0.1, 1, 1, origin=(-0.1, 0.0)), density=500.0, velocity=(1.0, 0.0))
    beam = sc.ElasticBody(bar(0.3, 0.1, 6, 2), MAT, supports={"right": "xy"}, damping=(10.0, 1e-5))
    return [(bench.disk_scene(2), 2e-3, {}), (sc.Scene([a, b], [sc.Contact(a, b)]), 2e-5, {}),
            (sc.Scene([hammer, beam], [sc.Contact(hammer, beam)]), 2e-5, {}),
            (paper.bar_scene(8, mass="lumped"), paper.cfl_dt(8), dict(beta=0.3, gamma=0.6))]


@pytest.mark.parametrize("case", range(4))
def test_jump_displacement_without_a_solve_is_the_solve(case):
    """``dt M* B Y S`` from the kept responses (``a Y S + b W S``) equals the solve with
    ``K*`` it replaced (``B = K* - c_v K - (1 - 2 theta1)/dt C``, written out here), and
    ``Q12 S`` its rows, on every impulse step of each scene."""
    scene, dt, kw = _jump_scenes()[case]
    stepper, state, geom = sc.prepare(scene, dt, **kw)
    te, sysm = stepper.te, stepper.system
    seen = []
    gen = sc.evolve(stepper, state, geom)
    for _ in range(60):
        _, report, _ = next(gen)
        ops = stepper._ops
        if not report.jumped or ops._jump is None:
            continue
        S = ops._jump[0]
        y = ops.Y @ S
        load = stepper.Kstar @ y - te.velocity_coef * (sysm.K @ y)
        if sysm.C is not None:
            load -= (1.0 - 2.0 * te.theta1) / dt * (sysm.C @ y)
        ref = dt * stepper.kss.solve(load)
        scale = np.abs(ref).max()
        seen.append(np.abs(ops.jump_displacement(S) - ref).max() / scale)
        q_ref = -dt * (ops.A0 @ S) - ops.D @ ref
        assert np.abs(ops.q12(S) - q_ref).max() <= 1e-12 * np.abs(q_ref).max()
    assert seen, "no impulse step: the scene tests nothing"
    assert max(seen) <= 1e-12          # measured <= 3e-14 (the turning disk at a large dt)


def test_an_impulse_step_solves_with_kstar_once():
    """Issue 11: one back-substitution with ``K*`` per step, impulse steps included (the
    predictor's); the only others are the unit-load responses of DOFs touched for the
    first time (a 2-D right-hand side, each DOF once). On the original main an impulse
    step solved twice, the jump's ``M* B Y S`` being a second solve."""
    stepper, state, geom = sc.prepare(bench.disk_scene(3), 2e-3)
    kss, calls = stepper.kss, []
    raw = kss.raw_solve
    kss.raw_solve = lambda b: (calls.append(np.ndim(b)), raw(b))[1]
    gen = sc.evolve(stepper, state, geom)
    per_step = []
    for _ in range(40):
        calls.clear()
        solved = stepper.kmob.solves
        _, report, _ = next(gen)
        per_step.append((report.jumped, calls.count(1), calls.count(2), stepper.kmob.solves - solved))
    jumps = [s for s in per_step if s[0]]
    assert len(jumps) >= 5
    assert all(s[1] == 1 for s in per_step)                 # one solve of a vector a step
    assert all((s[2] > 0) == (s[3] > 0) for s in per_step)  # matrices only for new responses


@pytest.mark.parametrize("seed", [0, 1])
def test_take_rows_is_scipys_row_indexing(seed):
    """The candidate rows gathered from the CSR arrays are scipy's ``A[rows]``, entry for
    entry (repeated, unsorted and empty rows included)."""
    from skfem_contact.dynamics.step import take_rows
    rng = np.random.default_rng(seed)
    A = sp.random(40, 300, density=0.02, format="lil", random_state=seed)
    A[7] = 0.0                                   # an empty row
    A = A.tocsr()
    for rows in (np.arange(40), rng.integers(0, 40, 12), np.array([7, 3, 7]), np.zeros(0, dtype=int)):
        got, ref = take_rows(A, rows), A[rows]
        assert got.shape == ref.shape
        assert all(np.array_equal(getattr(got, k), getattr(ref, k)) for k in ("indptr", "indices", "data"))


def test_sparse_responses_combine_as_scipy_does():
    """A few sparse stored responses combined from the CSC arrays give scipy's product
    bitwise (the same terms summed in the same order); all of them, the full pass."""
    from skfem_contact.dynamics.step import take_rows
    stepper, state, geom = sc.prepare(bench.disk_scene(5), 2e-3)
    mob = stepper.mmob                       # the mass's responses decay: kept sparse
    n = stepper.system.n_dofs
    mob.apply(take_rows(sp.identity(n, format="csr"), np.arange(0, n, n // 24)))
    assert mob._sparse and mob.k >= 16
    rng = np.random.default_rng(0)
    for cols in (np.array([0]), np.array([5, 1]), rng.choice(mob.k, mob.k // 4, replace=False)):
        u = rng.standard_normal(cols.size)
        assert mob._few(cols.size)
        assert np.array_equal(mob.combine(cols, u), mob.R[:, cols] @ u)
    u = rng.standard_normal(mob.k)
    assert np.allclose(mob.combine(np.arange(mob.k), u), mob.R @ u, rtol=0, atol=1e-14 * np.abs(mob.R @ u).max())


def test_turning_rows_on_the_same_points_warm_start():
    """A turning disk's rows are new every step (its operators are rebuilt), while the same
    check points touch: the force LCP's last active set carries over to them, and the warm
    start answers most steps, as a cold Lemke solve would (the cross-check). On the original
    main it answered 6 of 40 steps (only an impulse step's second force problem)."""
    stepper, state, geom = sc.prepare(bench.disk_scene(3), 2e-3, crosscheck=True)
    gen = sc.evolve(stepper, state, geom)
    reports = [next(gen)[1] for _ in range(40)]
    assert stepper.operator_builds >= 40 and all(r.lcp_solved for r in reports)
    warm = sum("warm" in r.solver.split("+") for r in reports)
    assert warm >= 30                                      # 37 measured
    assert max(r.crosscheck for r in reports) <= 1e-12     # 5e-16 measured


@pytest.mark.parametrize("seed", range(4))
def test_impulses_on_the_approaching_rows_are_lemkes(seed):
    """The impulse LCP's shortcut (every approaching row takes an impulse, one Cholesky
    solve, checked as a backend's answer is) returns Lemke's answer or nothing: on random
    Delassus matrices, where approaching rows may also have to be left alone."""
    from skfem_contact.dynamics.step import StepReport
    from skfem_contact.lcp import solve_lcp
    rng = np.random.default_rng(seed)
    stepper = sc.prepare(bench.disk_scene(2), 2e-3)[0]
    answered = 0
    for m in (1, 2, 5, 9):
        for _ in range(10):
            L = rng.standard_normal((m, m + 2))
            C, r = L @ L.T, rng.standard_normal(m)
            sol = stepper._approaching_impulses(C, r, StepReport())
            ref = solve_lcp(C, r, solver="lemke", tol=1e-10).z
            if sol is not None:
                answered += 1
                assert np.abs(sol.z - ref).max() <= 1e-9 * np.abs(ref).max(initial=1.0)
    assert answered >= 10


def test_impulse_steps_of_the_bars_answer_warm_as_lemke_does():
    """On the paper's bars no impulse LCP goes to the backend (the shortcut answers every
    one; on the original main each impulse step set up a QP for it), and the step's
    outcome is the Lemke cross-check's."""
    from skfem_contact.apps import paper
    stepper, state, geom = sc.prepare(paper.bar_scene(8), paper.cfl_dt(8), crosscheck=True)
    lcp, backend = stepper._lcp, []
    def counted(M, q, report, solver=None, slack=0.0):
        # the force LCPs are relaxed by the gap round-off, the impulse LCPs by a speed's
        backend.append(solver is None and slack != stepper.penetration_tol)
        return lcp(M, q, report, solver, slack)
    stepper._lcp = counted
    gen = sc.evolve(stepper, state, geom)
    reports = [next(gen)[1] for _ in range(40)]
    assert sum(r.jumped for r in reports) >= 3 and not any(backend)
    assert max(r.crosscheck for r in reports) <= 1e-12


# -- the 3D step's cost (issue 15, performance: perf3d) -------------------------------
def _solid_run(n=3, steps=6, **kw):
    """The bench cube resting on its plane: (stepper, [(state, report, geom)]) of ``steps``."""
    stepper, state, geom = sc.prepare(bench.solid_scene(n), bench.block_dt(), **kw)
    gen = sc.evolve(stepper, state, geom)
    return stepper, [next(gen) for _ in range(steps)]


def test_round_off_row_entries_are_dropped_relative_to_the_row():
    """drop_round_off zeroes an entry only at or below ``tol`` times its own row's largest:
    a turned normal's 1e-6 component stays, a 1e-20 one goes, whatever the rows' scale."""
    from skfem_contact.dynamics.system import drop_round_off
    I = np.array([0, 0, 0, 1, 1, 1])
    for scale in (1.0, 1e-6, 1e6):
        X = scale * np.array([1.0, -1e-6, 1e-20, 1e-20, 2e-20, -1e-35])
        out = drop_round_off(I, X, 2, tol=1e-14)
        assert np.array_equal(out, scale * np.array([1.0, -1e-6, 0.0, 1e-20, 2e-20, 0.0]))
    assert np.array_equal(drop_round_off(I, X, 2, tol=0.0), X)


def test_cube_on_plane_rows_touch_one_dof_per_node_and_responses_are_kept():
    """The cube resting on z = 0: each row touches only its node's z DOF (the round-off
    components of the turned frame's normal, 1e-25, dropped), so one unit-load response per
    bottom node is solved; the rows D stay the same entry for entry, so the responses
    W and their -Q11 block are built once over the run, while the rigid rows (the levers
    follow the deformation) change every step and the operators' rigid parts with them. On the original main the rows
    touched all three DOFs (3 (n + 1)^2 responses) and everything was rebuilt every step."""
    n = 3
    stepper, out = _solid_run(n, steps=8)
    nodes = (n + 1) ** 2
    D = out[-1][2].D
    assert D.shape[0] == nodes and np.array_equal(np.diff(D.indptr), np.ones(nodes))
    z = stepper.system.bodies[0].node_dofs[2]
    assert np.isin(D.indices, z).all()
    assert stepper.kmob.solves == nodes
    assert stepper.kmob.builds == 1
    assert stepper.operator_builds == 8          # the cheap rigid parts follow the levers


def test_cube_on_plane_same_answers_with_the_drop_switched_off(monkeypatch):
    """Dropping the rows' round-off entries moves the run by round-off only: forces,
    deformation and velocities against a run that keeps every entry (and solves 3x the
    responses). Kept responses and the refined warm-start factor (one Cholesky factor
    over the run instead of one per step) give the answers of responses and factors
    built afresh every step, to round-off; every step answers warm."""
    from skfem_contact.dynamics import mobility, step, system
    steps = 8
    factors = []
    cho = step._cho_factor
    monkeypatch.setattr(step, "_cho_factor", lambda a: factors.append(a.shape) or cho(a))
    _, ref = _solid_run(steps=steps)
    assert len(factors) == 1                  # refined from then on
    assert all("warm" in r.solver.split("+") for _, r, _ in ref)
    monkeypatch.setattr(system, "ROW_DROP", 0.0)
    kept_all, off = _solid_run(steps=steps)
    assert kept_all.kmob.solves == 3 * 16 and off[-1][2].D.nnz == 3 * 16
    monkeypatch.setattr(system, "ROW_DROP", 1e-14)
    monkeypatch.setattr(mobility, "_same_rows", lambda kept, D: False)
    factors.clear()
    fresh, again = _solid_run(steps=steps)
    # one a step: the first step's guess too (its penetrating rows), no backend
    assert fresh.kmob.builds == steps and len(factors) == steps
    for (s, r, _), (s0, r0, _), (s1, r1, _) in zip(ref, off, again):
        assert np.abs(r.P).max() > 0
        for x, y in ((r.P, r0.P), (s.V, s0.V), (s.Vdot, s0.Vdot), (s.Udot, s0.Udot),
                     (r.P, r1.P), (s.V, s1.V), (s.Vdot, s1.Vdot), (s.Udot, s1.Udot)):
            assert np.abs(x - y).max() <= 1e-12 * np.abs(y).max()


@pytest.mark.parametrize("mesh", ["hex", "tet", "tet2"])
def test_solid_stiffness_vectorised_equals_the_form_loop_and_skfem(mesh):
    """The 3D stiffness assembled for all pairs at once equals skfem's pair-by-pair loop of the
    same form (the matrix of the original main) and skfem's own ``linear_elasticity`` to
    round-off (1e-15 of the largest entry), on a distorted mesh; any other call takes the loop."""
    import skfem
    from skfem.models.elasticity import linear_elasticity

    from skfem_contact.model import forms
    x = np.linspace(0.0, 1.0, 4)
    m = (skfem.MeshHex if mesh == "hex" else skfem.MeshTet).init_tensor(x, x, 0.5 * x)
    rng = np.random.default_rng(0)
    m = m.__class__(m.p + 0.05 * rng.standard_normal(m.p.shape), m.t)     # not affine
    if mesh == "tet2":
        m = skfem.MeshTet2.from_mesh(m)
    basis = skfem.Basis(m, skfem.ElementVector(m.elem()))
    lam, mu = 2.1e9, 0.7e9
    form = forms.solid_elasticity(lam, mu)
    assert isinstance(form, forms.SolidStiffness)
    K = skfem.asm(form, basis)
    loop = skfem.asm(skfem.BilinearForm(form.form), basis)
    ref = skfem.asm(linear_elasticity(lam, mu), basis)
    top = abs(ref).max()
    assert abs(K - loop).max() <= 1e-15 * top and abs(K - ref).max() <= 1e-15 * top
    assert abs(K - K.T).max() <= 1e-15 * top
    w = basis.interpolate(np.ones(basis.N))             # an extra argument: skfem's loop
    assert abs(skfem.asm(form, basis, extra=w) - loop).max() <= 1e-15 * top


def test_bench_solid_reports_the_kept_responses():
    """``bench --solid``: one K* response per bottom node, formed into W once over the run,
    and the table says so."""
    r = bench.bench_solid_size(200, steps=3, warmup=1)
    assert r["response_solves"] == r["contact_rows"] and r["response_builds"] == 1
    assert f"{r['response_solves']}/{r['mass_solves']} (1)" in bench.solid_table([r])


# -- perf3d2: the 3D step's -Q11 and warm start, and the large-size bench -----------------
def test_sym_blocked_is_the_mean_with_the_transpose_bit_for_bit():
    """``step._sym`` mirrors large matrices block by block in place: the same sums, so the
    same bits as ``0.5 (A + A^T)``, on sizes that are and are not multiples of the block."""
    from skfem_contact.dynamics import step
    rng = np.random.default_rng(3)
    for m in (5, step.SYM_BLOCK, step.SYM_BLOCK + 1, 2 * step.SYM_BLOCK + 37):
        A = rng.standard_normal((m, m)) * 10.0 ** rng.integers(-8, 8, (m, m))
        ref = 0.5 * (A + A.T)
        out = step._sym(A.copy())
        assert np.array_equal(out, ref) and np.array_equal(out, out.T)


def test_refined_factor_takes_a_backward_stable_answer_and_refines_a_far_base():
    """``RefinedFactor``: with the base factor of a matrix 1e-16 away (round-off), the base's own answer
    has a fresh factor's residual and is taken with no pass; 1e-6 away, passes bring it to
    a fresh solve's answer (1e-13 relative: a fresh solve's own error is cond * eps); a
    base too far to converge in ``PASSES`` gives way to ``F``'s own factor. On the original
    main the passes were not counted (the rule: stop once a correction is below 1e-15)."""
    import scipy.linalg as sla

    from skfem_contact.dynamics.system import RefinedFactor
    rng = np.random.default_rng(4)
    m = 300
    B = rng.standard_normal((m, m))
    F0 = B @ B.T + m * np.eye(m)
    base = sla.cho_factor(F0)
    b = rng.standard_normal(m)
    for delta, passes, factorised in ((1e-16, 0, False), (1e-6, (1, 4), False), (3e-3, 4, True)):
        E = rng.standard_normal((m, m))
        F = F0 + delta * np.abs(F0).max() * (E + E.T)
        fresh = sla.cho_solve(sla.cho_factor(F), b)
        f = RefinedFactor(base, F)
        z = f.solve(b)
        assert np.abs(z - fresh).max() <= 1e-13 * np.abs(fresh).max()
        assert f.factorised == factorised
        if isinstance(passes, tuple):
            assert passes[0] <= f.passes <= passes[1]
        else:
            assert f.passes == passes
        assert np.abs(b - F @ z).max() <= f.ROUND_OFF * f.norm * np.abs(z).max()


def test_cube_on_plane_warm_start_takes_the_base_answer_without_passes(monkeypatch):
    """The resting cube: the kept factor's own answer is a backward-stable solve with each
    step's ``-Q11`` (its rigid part moves by round-off), so each warm solve is one pair of
    triangular solves, no refinement pass (on the original main: two solves here, three or
    four on the bench block at 1e4 DOFs), and
    every step after the first answers warm. (That its answers are a fresh factor's to
    1e-12 is checked by the test with the drop switched off.)"""
    from skfem_contact.dynamics import system
    calls, per = [], []
    cho, solve = system._cho_solve, system.RefinedFactor.solve
    monkeypatch.setattr(system, "_cho_solve", lambda f, b: calls.append(1) or cho(f, b))

    def counted(self, b):
        calls.clear()
        out = solve(self, b)
        per.append(len(calls))
        return out
    monkeypatch.setattr(system.RefinedFactor, "solve", counted)
    _, out = _solid_run(steps=8)
    assert len(per) >= 6 and all(c == 1 for c in per), per
    assert all("warm" in r.solver.split("+") for _, r, _ in out[1:])


def test_bench_solid_one_model_after_the_other_with_quadrature_freed(monkeypatch):
    """Above ``SOLID_ALTERNATE_DOFS`` the bench times the contact model, frees it, then the
    plain one, each body's quadrature data freed: the same responses and rows as taking
    turns, the table marks the size, and the freed body refuses a new assembly."""
    import skfem
    monkeypatch.setattr(bench, "SOLID_ALTERNATE_DOFS", 0)
    r = bench.bench_solid_size(200, steps=2, warmup=1)
    assert r["alternating"] is False and r["dofs"] == 3 * (r["n"] + 1) ** 3
    assert r["response_solves"] == r["contact_rows"] and r["response_builds"] == 1
    assert r["contact"]["active_rows_min"] == r["contact_rows"]
    assert f"{r['dofs']}*" in bench.solid_table([r])
    body = bench.solid_scene(r["n"]).bodies[0]
    K = body.K_full
    body.release_quadrature()
    assert body.basis.basis is None and body.K_full is K
    with pytest.raises(TypeError):
        skfem.asm(body.mass_form, body.basis)


def test_pardiso_factor_is_freed_with_its_solve(monkeypatch):
    """A PARDISO factor lives outside Python's heap: it is freed once its ``solve`` is
    dropped. On the original main the finaliser was tied to the solver through its own
    bound method, so it never ran and every 3D factor stayed until exit."""
    import gc

    import scipy.sparse as sp

    from skfem_contact.dynamics import factor
    pypardiso = pytest.importorskip("pypardiso")
    freed = []
    free = pypardiso.PyPardisoSolver.free_memory
    monkeypatch.setattr(pypardiso.PyPardisoSolver, "free_memory",
                        lambda self, everything=False: freed.append(everything) or free(self, everything))
    n = factor.PARDISO_MIN_DOFS
    A = sp.diags([-np.ones(n - 1), 4.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csc")
    solve = factor.spd_solve(A, dim=3, backends=("pardiso",))
    b = np.ones(n)
    assert np.abs(A @ solve(b) - b).max() <= 1e-12
    assert freed == []
    del solve
    gc.collect()
    assert freed == [True]
