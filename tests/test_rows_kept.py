"""The step's rows built together and its loads kept (issue 11, task rows) against the
one-by-one and the fresh computation.

- Rows against several disks (balls) in one pass (``disk_rows``, ``disk_gaps``) are each
  disk's own ``rows`` and ``_at``, bit for bit.
- The rows of all contacts of a step in one CSR (``System.stacked_rows``) on kept layouts
  are a fresh ``System``'s, bit for bit, while the set of contacts, the vertices and the
  values change mid-run; the same objects come back only while the rows are unchanged.
- The loads kept per rotation and load samples are a fresh ``System``'s when the rotation
  or the time changes, and they are read-only.
"""
import warnings

import numpy as np
import pytest
import skfem

import skfem_contact as sc
from skfem_contact.dynamics.rotation import expm_so3
from skfem_contact.dynamics.simulate import _reach
from skfem_contact.dynamics.step import State
from skfem_contact.dynamics.system import System, linearize
from skfem_contact.model.meshes import bar
from skfem_contact.model.obstacles import disk_gaps, disk_rows

MAT = sc.Material(E=1e7, nu=0.3, rho=1000.0)


def _same_rows(a, b):
    """Two ``Rows`` hold the same arrays, bit for bit (NaN equal to NaN)."""
    def eq(x, y):
        return (x is None and y is None) or np.array_equal(x, y, equal_nan=True)
    assert all(eq(getattr(a, f), getattr(b, f)) for f in ("G0", "normal", "check", "rate",
                                                          "tangent_rate", "bulge"))
    assert len(a.entries) == len(b.entries)
    for ea, eb in zip(a.entries, b.entries):
        assert ea[0] is eb[0] and all(eq(x, y) for x, y in zip(ea[1:], eb[1:]))


def _same_geometry(g, h):
    """Two :class:`Geometry` of the same rows: D's arrays (canonical CSR), D_G and the rest
    equal bit for bit."""
    assert g.D.shape == h.D.shape
    for f in ("indptr", "indices", "data"):
        assert np.array_equal(getattr(g.D, f), getattr(h.D, f))
    for f in ("DG", "G0", "rate", "contact_of_row", "check"):
        assert np.array_equal(getattr(g, f), getattr(h, f))
    assert ("_gap_at" in g.__dict__) == ("_gap_at" in h.__dict__)
    if "_gap_at" in g.__dict__:
        assert np.array_equal(g.__dict__["_gap_at"][1], h.__dict__["_gap_at"][1])


def _block_on_disks(gap=0.0, scale=1.0):
    """A 0.4 x 0.2 block (8 x 4 Q1) above three disks, each its own contact with every
    bottom node: one at rest, one moving, one prescribed, and a ring holding a corner
    from inside; ``gap`` lifts the block (m); lengths x ``scale``."""
    s = scale
    body = sc.ElasticBody(bar(0.4 * s, 0.2 * s, 8, 4, origin=(0.0, gap * s)), MAT,
                          rotation=True, velocity=(0.0, -0.3 * s), angular_velocity=0.5)
    r = 0.05 * s
    disks = [sc.RigidDisk(center=(0.05 * s, -r), radius=r),
             sc.RigidDisk(center=(0.2 * s, -r), radius=r, velocity=(0.01 * s, 0.02 * s)),
             sc.RigidDisk(center=(0.35 * s, -r), radius=r,
                          position=lambda t: (0.0, 1e-3 * s * np.sin(40.0 * t)))]
    contacts = [sc.Contact(body, d, surface_a="bottom") for d in disks]
    # a ring about the block's centre that its bottom corners reach after some mm
    ring = sc.RigidDisk(center=(0.2 * s, (0.1 + gap) * s), radius=(np.hypot(0.2, 0.1) + 2e-3) * s,
                        inside=True)
    contacts.append(sc.Contact(body, ring, surface_a="bottom"))
    return sc.Scene([body], contacts=contacts, gravity=(0.0, -9.81 * s))


@pytest.mark.parametrize("t", [0.0, 0.013])
def test_disk_rows_together_are_each_disks_rows(t):
    """``disk_rows`` of four contacts (at rest, moving, prescribed, inside) at a turned,
    deformed pose is each obstacle's own ``rows``; ``disk_gaps`` each one's ``_at``
    (a point at a centre and a NaN point included)."""
    scene = _block_on_disks()
    body = scene.bodies[0]
    rng = np.random.default_rng(1)
    pose = (np.array([0.21, 0.12]), 0.07)
    items = []
    for c in scene.contacts:
        v = 1e-3 * rng.standard_normal(body.node_dofs.shape)
        items.append((c, pose, v))
    together = disk_rows(items, t, dt=1e-3)
    for (c, p, v), rows in zip(items, together):
        _same_rows(rows, c.b.rows(c, p, t, v, dt=1e-3))
    # with the disks kept between calls: all four, two of them, all four again (the key
    # changes twice); without the tangents' rate, None and nothing else changes
    kept = {}
    for group in (items, items[1:3], items, items[::-1]):
        for (c, p, v), rows in zip(group, disk_rows(group, t, dt=1e-3, kept=kept)):
            _same_rows(rows, c.b.rows(c, p, t, v, dt=1e-3))
        for (c, p, v), rows in zip(group, disk_rows(group, t, 1e-3, tangents=False, kept=kept)):
            own = c.b.rows(c, p, t, v, dt=1e-3)
            assert rows.tangent_rate is None
            rows.tangent_rate = own.tangent_rate
            _same_rows(rows, own)
    obs = [c.b for c in scene.contacts]
    x = rng.uniform(-0.3, 0.6, (2, len(obs)))
    x[:, 0] = obs[0].center + obs[0].offset(t)
    x[1, 2] = np.nan
    G, n = disk_gaps(obs, x, t)
    for j, o in enumerate(obs):
        Gj, nj = o._at(x[:, j:j + 1], t)
        assert np.array_equal(G[j:j + 1], Gj, equal_nan=True)
        assert np.array_equal(n[:, j:j + 1], nj, equal_nan=True)


def test_ball_rows_together_are_each_balls_rows():
    """The same in 3D: a box turned about a skew axis against two balls (one inside)."""
    mesh = skfem.MeshHex.init_tensor(*(np.linspace(0.0, s, 3) for s in (0.3, 0.2, 0.1)))
    mesh = mesh.with_boundaries({"bottom": lambda x: x[2] < 1e-9})
    body = sc.ElasticBody(mesh, MAT, rotation=True)
    balls = [sc.RigidSphere(center=(0.1, 0.1, -0.5), radius=0.5, velocity=(0.0, 0.1, 0.0)),
             sc.RigidSphere(center=(0.15, 0.1, 0.05), radius=1.0, inside=True)]
    scene = sc.Scene([body], contacts=[sc.Contact(body, b, surface_a="bottom") for b in balls])
    rng = np.random.default_rng(2)
    pose = (np.array([0.15, 0.1, 0.05]), expm_so3(np.array([0.3, -0.5, 0.8])))
    items = [(c, pose, 1e-3 * rng.standard_normal(body.node_dofs.shape)) for c in scene.contacts]
    for (c, p, v), rows in zip(items, disk_rows(items, 0.2, dt=1e-3)):
        _same_rows(rows, c.b.rows(c, p, 0.2, v, dt=1e-3))
    # and stacked on kept layouts (3D values entry by entry) as a fresh System stacks them
    warm = System(scene, dt=1e-3)
    X, theta = pose[0][None, :], np.array([pose[1]])
    for V in (np.zeros(warm.n_dofs), 1e-3 * rng.standard_normal(warm.n_dofs)):
        kept = linearize(warm, X, theta, 0.2, V=V, dt=1e-3)
        _same_geometry(kept, linearize(System(scene, dt=1e-3), X, theta, 0.2, V=V, dt=1e-3))
        assert kept.size == 2 * scene.contacts[0].check_vertices.size


def _states(scene, dt, steps):
    """The states of a run of ``scene`` and their reach (``evolve``'s broad phase)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        stepper, state, geom = sc.prepare(scene, dt)
        out = []
        for state, _, _ in sc.evolve(stepper, state, geom):
            out.append((state, _reach(stepper, state)))
            if len(out) == steps:
                return stepper, out


def test_rows_on_kept_layouts_are_a_fresh_systems_while_contacts_come_and_go():
    """Along a run in which the block falls onto the disks (none, then some, then every
    contact has rows: the stacked layout changes mid-run) the rows of the run's System,
    on its kept layouts and stacked once, are a fresh System's, bit for bit; asked again
    at a state whose rows are unchanged, the same matrices come back (the step then
    recognises its operators), else new ones."""
    scene = _block_on_disks(gap=2e-3)
    dt = 2e-4
    stepper, run = _states(scene, dt, 60)
    warm = stepper.system
    rng = np.random.default_rng(0)
    sizes = []
    for state, reach in run[::3] + run[:3]:      # back to the start: the layouts change again
        args = (state.X, state.theta, state.t)
        kept = linearize(warm, *args, reach=reach, V=state.V, dt=dt)
        fresh = linearize(System(scene, dt=dt), *args, reach=reach, V=state.V, dt=dt)
        _same_geometry(kept, fresh)
        sizes.append(len(set(kept.contact_of_row.tolist())))
        again = linearize(warm, *args, reach=reach, V=state.V, dt=dt)
        assert again.D is kept.D and again.DG is kept.DG      # (no rows: the empty one, shared)
        # deformed by 10 um more: the check points' normals turn, the rows are new
        Vm = state.V + 1e-5 * rng.standard_normal(state.V.size)
        moved = linearize(warm, *args, reach=reach, V=Vm, dt=dt)
        assert (moved.D is not kept.D) == (kept.size > 0)
        _same_geometry(moved, linearize(System(scene, dt=dt), *args, reach=reach, V=Vm, dt=dt))
    assert 0 in sizes and max(sizes) >= 3 and len(set(sizes)) >= 3    # the set did change


@pytest.mark.parametrize("scale", [1.0, 1e6])
def test_loads_kept_are_a_fresh_systems_when_the_rotation_or_time_changes(scale):
    """A turning body under gravity and a traction given in time: the loads at one rotation
    and time, another, and the first again are a fresh System's each, bit for bit; the
    same arrays come back only for the same key, and they are read-only."""
    body = sc.ElasticBody(bar(0.4 * scale, 0.1 * scale, 4, 2), MAT, rotation=True,
                          tractions={"right": lambda t: (0.0, 1e3 * np.cos(t))})
    still = sc.ElasticBody(bar(0.4 * scale, 0.1 * scale, 4, 2, origin=(0.0, scale)), MAT,
                           rotation=True)
    scene = sc.Scene([body, still], gravity=(0.0, -9.81 * scale))
    warm = System(scene, dt=1e-3)
    keys = [(np.array([0.0, 0.0]), [(0.5, 0.0), (0.5, 1e-3)]),
            (np.array([0.3, 0.0]), [(0.5, 0.0), (0.5, 1e-3)]),
            (np.array([0.3, 0.0]), [(0.5, 1e-3), (0.5, 2e-3)]),
            (np.array([0.0, 0.0]), [(0.5, 0.0), (0.5, 1e-3)])]
    for theta, samples in keys:
        FV, FG = warm.loads(theta, samples)
        fV, fG = System(scene, dt=1e-3).loads(theta.copy(), list(samples))
        assert np.array_equal(FV, fV) and np.array_equal(FG, fG)
        assert not FV.flags.writeable and not FG.flags.writeable
        again = warm.loads(theta.copy(), list(samples))
        assert again[0] is FV and again[1] is FG
    # without loads in time the samples do not matter: gravity alone is kept across times
    grav = System(sc.Scene([still], gravity=(0.0, -9.81 * scale)), dt=1e-3)
    a = grav.loads(np.array([0.0]), [(1.0, 0.0)])
    assert grav.loads(np.array([0.0]), [(1.0, 5.0)])[0] is a[0]
    b = grav.loads(np.array([0.2]))
    assert b[0] is not a[0] and np.array_equal(
        b[1], System(sc.Scene([still], gravity=(0.0, -9.81 * scale)), dt=1e-3).loads(np.array([0.2]))[1])


def test_a_run_with_kept_rows_and_loads_is_the_run_rebuilt_every_step(monkeypatch):
    """The block falling onto the disks, run as it is and with every cache of the rows and
    the loads missed (each step's rows and loads built afresh): the same states, bit for bit."""
    scene = _block_on_disks(gap=1e-3)
    dt = 2e-4
    _, kept = _states(scene, dt, 40)
    # no kept signature, layout or loads: every call builds its answer anew
    monkeypatch.setattr(System, "_entries_signature",
                        lambda self, entries: ((object(),), (), np.zeros(0)))
    monkeypatch.setattr(System, "_part_layout",
                        lambda self, key, m, ents: self._layout(m, ents))
    orig = System._loads
    monkeypatch.setattr(System, "loads", lambda self, thetas, samples=None: orig(self, thetas, samples))
    _, fresh = _states(scene, dt, 40)
    for (a, _), (b, _) in zip(kept, fresh):
        assert a.step == b.step
        for f in ("V", "Vdot", "Udot", "X", "theta"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), (a.step, f)
    assert any(np.abs(s.V).max() > 0 for s, _ in kept)
