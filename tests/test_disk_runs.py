"""The disks of one body in one part (issue 11, task lin) against their contacts one by one.

- ``disk_runs`` gives, per run of contacts of one body against disks, one ``Rows`` whose
  rows are each contact's own ``rows``, bit for bit: disks at rest, moving, prescribed and
  holding from inside, a turned and deformed pose, a NaN check point, with and without
  the tangents' rate; its kept plan is recomputed when the runs change mid-run.
- ``linearize`` stacks such a run as one part: its ``D``, ``D_G``, gaps, rates, contacts
  and check points (and slip rows) are those of the contacts' own rows built and stacked
  one by one, along a run in which contacts come and go (the broad phase drops some).
"""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.dynamics.system import System, linearize, vstack_csr
from skfem_contact.model.meshes import bar
from skfem_contact.model.obstacles import disk_gaps, disk_runs

from test_rows_kept import _states

MAT = sc.Material(E=1e7, nu=0.3, rho=1000.0)


def _eq(x, y):
    return (x is None and y is None) or np.array_equal(x, y, equal_nan=True)


def _scene(gap=0.0, friction=0.0, scale=1.0):
    """A 0.4 x 0.2 block (8 x 4 Q1) over disks, each its own contact with every bottom
    node: at rest, moving, prescribed, at rest again, and a ring holding it from inside;
    ``gap`` lifts the block (m); lengths x ``scale``."""
    s = scale
    body = sc.ElasticBody(bar(0.4 * s, 0.2 * s, 8, 4, origin=(0.0, gap * s)), MAT,
                          rotation=True, velocity=(0.02 * s, -0.3 * s), angular_velocity=0.5)
    r = 0.05 * s
    disks = [sc.RigidDisk(center=(0.05 * s, -r), radius=r),
             sc.RigidDisk(center=(0.15 * s, -r), radius=r, velocity=(0.01 * s, 0.02 * s)),
             sc.RigidDisk(center=(0.25 * s, -r), radius=r,
                          position=lambda t: (0.0, 1e-3 * s * np.sin(40.0 * t))),
             sc.RigidDisk(center=(0.35 * s, -r), radius=r),
             sc.RigidDisk(center=(0.2 * s, (0.1 + gap) * s), radius=(np.hypot(0.2, 0.1) + 2e-3) * s,
                          inside=True)]
    contacts = [sc.Contact(body, d, surface_a="bottom", friction=friction) for d in disks]
    return sc.Scene([body], contacts=contacts, gravity=(0.0, -9.81 * s))


def _own(c, pose, t, v, dt):
    return c.b.rows(c, pose, t, v, dt=dt)


def _assert_run_is_its_contacts(rows, sizes, own, tangents=True):
    """One run's ``rows`` (one entry) are the contacts' ``own`` rows end to end, bit for bit."""
    assert sizes == [o.size for o in own]
    for f in ("G0", "normal", "check", "rate", "bulge") + (("tangent_rate",) if tangents else ()):
        assert _eq(getattr(rows, f), np.concatenate([getattr(o, f) for o in own])), f
    if not tangents:
        assert rows.tangent_rate is None
    (body, *arrays), = rows.entries
    assert all(o.entries[0][0] is body for o in own)
    for j, x in enumerate(arrays):
        assert _eq(x, np.concatenate([o.entries[0][1 + j] for o in own])), j


@pytest.mark.parametrize("t", [0.0, 0.013])
def test_disk_runs_are_each_contacts_rows_and_the_plan_follows_the_runs(t):
    """A run of five contacts, then two runs, a run of one, the five reversed and the five
    again, on one kept plan: every run's rows are its contacts' own, at a turned and
    deformed pose; and with one check point NaN (its rates are the products', whatever
    the BLAS makes of NaN . 0)."""
    scene = _scene()
    body = scene.bodies[0]
    rng = np.random.default_rng(3)
    pose = (np.array([0.21, 0.12]), 0.07)
    v = 1e-3 * rng.standard_normal(body.node_dofs.shape)
    cs = scene.contacts
    kept = {}
    for groups in ([cs], [cs[:2], cs[2:]], [cs[3:4]], [cs[::-1]], [cs]):
        for tangents in (True, False):
            runs = [[(c, pose, v) for c in g] for g in groups]
            out = disk_runs(runs, t, dt=1e-3, tangents=tangents, kept=kept)
            assert len(out) == len(groups)
            for g, (rows, sizes) in zip(groups, out):
                _assert_run_is_its_contacts(rows, sizes, [_own(c, pose, t, v, 1e-3) for c in g],
                                            tangents)
    # a NaN check point: NaN gaps (its normal the first axis) where the disks' own rows have them
    vn = v.copy()
    vn[:, cs[0].check_vertices[2]] = np.nan
    (rows, sizes), = disk_runs([[(c, pose, vn) for c in cs]], t, dt=1e-3, kept=kept)
    own = [_own(c, pose, t, vn, 1e-3) for c in cs]
    _assert_run_is_its_contacts(rows, sizes, own)
    assert np.isnan(rows.G0).any()


def test_ball_runs_are_each_contacts_rows():
    """The same in 3D: a box turned about a skew axis against three balls (one moving, one
    holding it from inside) as one run, and as a run of two and one."""
    import skfem
    from skfem_contact.dynamics.rotation import expm_so3
    mesh = skfem.MeshHex.init_tensor(*(np.linspace(0.0, s, 3) for s in (0.3, 0.2, 0.1)))
    mesh = mesh.with_boundaries({"bottom": lambda x: x[2] < 1e-9})
    body = sc.ElasticBody(mesh, MAT, rotation=True)
    balls = [sc.RigidSphere(center=(0.1, 0.1, -0.5), radius=0.5, velocity=(0.0, 0.1, 0.0)),
             sc.RigidSphere(center=(0.2, 0.1, -0.5), radius=0.5),
             sc.RigidSphere(center=(0.15, 0.1, 0.05), radius=1.0, inside=True)]
    cs = [sc.Contact(body, b, surface_a="bottom") for b in balls]
    rng = np.random.default_rng(5)
    pose = (np.array([0.15, 0.1, 0.05]), expm_so3(np.array([0.3, -0.5, 0.8])))
    v = 1e-3 * rng.standard_normal(body.node_dofs.shape)
    kept = {}
    for groups in ([cs], [cs[:2], cs[2:]]):
        out = disk_runs([[(c, pose, v) for c in g] for g in groups], 0.2, dt=1e-3, kept=kept)
        for g, (rows, sizes) in zip(groups, out):
            _assert_run_is_its_contacts(rows, sizes, [_own(c, pose, 0.2, v, 1e-3) for c in g])


def test_disk_gaps_from_kept_velocities_are_each_disks():
    """``disk_gaps`` on kept shapes (constant velocities at once) and on disks with a
    prescribed motion (translations one by one) is each disk's ``_at`` at ``t``."""
    scene = _scene()
    obs = [c.b for c in scene.contacts]
    rng = np.random.default_rng(4)
    for group in (obs[:2] + obs[3:], obs):      # constant velocities only; with a motion
        x = rng.uniform(-0.3, 0.6, (2, len(group)))
        for t in (0.0, 0.37):
            G, n = disk_gaps(group, x, t)
            for j, o in enumerate(group):
                Gj, nj = o._at(x[:, j:j + 1], t)
                assert np.array_equal(G[j:j + 1], Gj) and np.array_equal(n[:, j:j + 1], nj)


def _one_by_one(system, scene, X, theta, t, reach, V, dt):
    """The rows ``linearize`` stacks, built one contact at a time from each disk's own
    ``rows`` (the broad phase's candidates; a contact whose rows are all beyond its reach
    left out), stacked on a fresh System: ``(D, DG, G0, rate, contact, check, tangent D)``."""
    cands = system.broad.candidates(X, t, reach, np.zeros(1) + np.sqrt(2) *
                                    np.abs(V).max(initial=0.0))
    fresh = System(scene, dt=dt)
    parts, ks = [], []
    for k in cands.tolist():
        c = scene.contacts[k]
        v = np.zeros(c.a.node_dofs.shape)
        dof = fresh.free_maps[0][c.a.node_dofs[:, c.check_vertices]]
        v[:, c.check_vertices] = np.where(dof >= 0, V[np.maximum(dof, 0)], 0.0)
        rows = c.b.rows(c, (X[0], theta[0]), t, v, dt=dt)
        if rows.G0.max() < -reach[k]:
            continue
        parts.append(rows)
        ks.append(k)
    if not parts:
        return None
    mats = [fresh.gap_matrices(r) for r in parts]
    D = vstack_csr([m[0] for m in mats])
    DG = np.vstack([m[1] for m in mats])
    G0 = np.concatenate([r.G0 for r in parts]) - D @ V
    tangent = None
    if system.friction:
        tangent = vstack_csr([fresh.gap_matrices(r.tangent())[0] for r in parts])
    return (D, DG, G0, np.concatenate([r.rate for r in parts]),
            np.repeat(ks, [r.size for r in parts]), np.concatenate([r.check for r in parts]),
            tangent)


@pytest.mark.parametrize("friction", [0.0, 0.4])
def test_linearize_stacks_a_run_as_its_contacts_one_by_one(friction):
    """Along a run in which the block falls onto the disks (no contact, some, all: the run
    of disks is cut by the broad phase mid-run) the step's rows, with the disks of the
    block as one part on kept layouts, are the contacts' own rows stacked one by one."""
    scene = _scene(gap=2e-3, friction=friction)
    dt = 2e-4
    stepper, run = _states(scene, dt, 60)
    warm = stepper.system
    counts = set()
    for state, reach in run[::3] + run[:2]:
        g = linearize(warm, state.X, state.theta, state.t, reach=reach, V=state.V, dt=dt)
        ref = _one_by_one(warm, scene, state.X, state.theta, state.t, reach, state.V, dt)
        counts.add(len(set(g.contact_of_row.tolist())))
        if ref is None:
            assert g.size == 0
            continue
        D, DG, G0, rate, cid, chk, TD = ref
        for f in ("indptr", "indices", "data"):
            assert np.array_equal(getattr(g.D, f), getattr(D, f))
        assert np.array_equal(g.DG, DG)
        assert np.array_equal(g.G0, G0)
        assert np.array_equal(g.rate, rate) and np.array_equal(g.contact_of_row, cid)
        assert np.array_equal(g.check, chk)
        if friction:
            for f in ("indptr", "indices", "data"):
                assert np.array_equal(getattr(g.tangent.D, f), getattr(TD, f))
            assert np.array_equal(g.tangent.mu, np.full(g.size, friction))
    assert 0 in counts and len(counts) >= 3          # the set of contacts did change


@pytest.mark.parametrize("passes", [1, 2])
def test_unturned_elastic_rows_are_the_turned_products(passes):
    """Two bodies that do not turn (theta 0.0: their reference arrays taken as placed) give
    the rows that the products with the identity rotation give (theta a 0-d array, which
    takes them), bit for bit: a block on a longer one, its corners pressed 1 um into it;
    and one of them turned, the products as before."""
    from skfem_contact.model.contact import elastic_rows
    low = sc.ElasticBody(bar(0.4, 0.1, 8, 2), MAT)
    top = sc.ElasticBody(bar(0.3, 0.1, 5, 2, origin=(0.05, 0.1)), MAT)
    c = sc.Contact(top, low, surface_a="bottom", surface_b="top", passes=passes)
    contacts = [c] + ([c.reverse] if passes == 2 else [])
    for k, cc in enumerate(contacts):
        pa = np.array(cc.a.com, dtype=float) - (0.0, 1e-6 * (1 - 2 * k))
        pb = np.array(cc.b.com, dtype=float)
        for measures, ta, tb in ((False, 0.0, 0.0), ("feet", 0.0, 0.0), (True, 0.0, 0.0),
                                 (True, 0.0, 2e-3), (True, -1e-3, 0.0)):
            rows = elastic_rows(cc, (pa, ta), (pb, tb), measures=measures)
            ref = elastic_rows(cc, (pa, np.array(ta)), (pb, np.array(tb)), measures=measures)
            assert rows.size == ref.size > 0
            for f in ("G0", "normal", "check", "rate", "bulge", "foot_ref", "check_ref", "skew"):
                assert _eq(getattr(rows, f), getattr(ref, f)), f
            for ea, eb in zip(rows.entries, ref.entries):
                assert ea[0] is eb[0] and all(_eq(x, y) for x, y in zip(ea[1:], eb[1:]))
