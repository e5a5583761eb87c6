"""Scenes of many bodies (issue 16, item 5): automatic pairing, a broad phase that scales,
and the invariants of a pile.

References:

* the automatic pairing against the same contacts written by hand, in another order
  (the answer of a step does not depend on the order of its rows: equal to 1e-12);
* the broad phase against the all-pairs search: every contact that has a row within its
  reach when every contact is linearised is among those the KD-tree keeps, on random piles;
  and a many-body run with ``search="broad"`` against ``search="all"``;
* conservation: without loads or obstacles the total linear momentum of a colliding cluster
  stays what it was to round-off, and the energy never rises above its initial value by
  more than ``ENERGY_RISE``;
* the cost: the number of contacts the broad phase examines per step grows with the
  number of bodies, not with the number of pairs (on main every pair was examined).
"""
import numpy as np
import pytest
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.apps.bench import disk_box_dt, disk_box_scene
from skfem_contact.dynamics import system as system_module
from skfem_contact.dynamics.simulate import reach_of
from skfem_contact.dynamics.system import System, linearize
from skfem_contact.model.contact import auto_contacts

from conftest import ENERGY_RISE

MAT = sc.Material(E=1e6, nu=0.3, rho=1000.0)


def _disk(centre, radius=0.05, refs=1, velocity=(0.0, 0.0), rigid=False):
    mesh = MeshTri.init_circle(refs).scaled(radius).translated(tuple(centre))
    if rigid:
        return sc.RigidBody(mesh, density=1000.0, velocity=velocity)
    return sc.ElasticBody(mesh, MAT, model="plane_strain", velocity=velocity)


# ------------------------------------------------------------------ pairing
def test_auto_pairs_every_pair_both_ways_and_every_body_with_every_obstacle():
    bodies = [_disk((0.2 * i, 0.0)) for i in range(3)]
    walls = [sc.RigidPlane((0.0, -0.06), (0.0, 1.0)), sc.RigidDisk((0.2, 0.0), 1.0, inside=True)]
    scene = sc.Scene(bodies, contacts="auto", obstacles=walls)
    ends = [(scene.index(c.a), scene.index(c.b) if c.elastic_target else
             f"w{[id(w) for w in walls].index(id(c.b))}") for c in scene.contacts]
    assert ends == [(0, 1), (0, 2), (1, 2),
                    (0, "w0"), (0, "w1"), (1, "w0"), (1, "w1"), (2, "w0"), (2, "w1")]
    # one contact per pair, checking both ways (passes=2)
    assert all(p is not None for p in scene.second_passes[:3])
    whole = bodies[0].mesh.boundary_facets()
    assert all(np.array_equal(c.facets_a, c.a.mesh.boundary_facets()) for c in scene.contacts)
    assert np.array_equal(scene.contacts[1].facets_b, whole)
    assert scene.obstacles == walls and len(set(scene.contact_names)) == 9


@pytest.mark.parametrize("kwargs, name", [
    (dict(contacts="every"), "contacts"),
    (dict(contacts=[], obstacles=[sc.RigidPlane()]), "obstacles"),
    (dict(contacts="auto", obstacles=["floor"]), "obstacles"),
    (dict(contacts="auto", obstacles=[sc.RigidPlane()] * 2), "obstacles"),
])
def test_bad_pairing_arguments_are_refused_by_name(kwargs, name):
    bodies = [_disk((0.0, 0.0)), _disk((0.2, 0.0))]
    with pytest.raises(ValueError, match=name):
        sc.Scene(bodies, **kwargs)
    with pytest.raises(ValueError, match="obstacles"):
        sc.Scene(bodies[:1], contacts="auto", obstacles=[bodies[1]])


def test_index_finds_each_body_and_refuses_a_stranger():
    bodies = [_disk((0.2 * i, 0.0)) for i in range(4)]
    scene = sc.Scene(bodies, contacts="auto")
    assert [scene.index(b) for b in bodies] == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="body"):
        scene.index(_disk((1.0, 1.0)))


def test_auto_pairing_gives_the_answer_of_the_contacts_written_by_hand():
    """A 4-disk pile in a box, 80 steps (disks meet each other and the floor): the hand-written
    contacts, in reversed order, give the same motion and forces to 1e-12."""
    dt = disk_box_dt(refs=1)
    auto = disk_box_scene(4, refs=1, seed=3)
    hand = disk_box_scene(4, refs=1, seed=3, contacts="hand")
    hand = sc.Scene(hand.bodies, hand.contacts[::-1], gravity=hand.gravity)
    ra = sc.simulate(auto, dt=dt, t_end=80 * dt)
    rh = sc.simulate(hand, dt=dt, t_end=80 * dt)
    assert ra.stats["lcp_solves"] > 20
    assert (ra.contact_force[:, :6].max(axis=0) > 0).any()           # disks met disks
    scale = np.abs(ra.com_position).max()
    assert np.abs(ra.com_position - rh.com_position).max() <= 1e-12 * scale
    F = ra.contact_force
    assert np.abs(F - rh.contact_force[:, ::-1]).max() <= 1e-12 * np.abs(F).max()
    E = ra.energy["total"]
    assert np.abs(E - rh.energy["total"]).max() <= 1e-12 * np.abs(E).max()


# ------------------------------------------------------------------ broad phase
def _random_pile(rng, n):
    """``n`` disks (radii 0.5-2x, rigid or elastic, some rotated) scattered without overlap."""
    bodies, placed = [], []
    while len(bodies) < n:
        r = 0.05 * 2.0 ** rng.uniform(-1.0, 1.0)
        c = rng.uniform(0.0, 0.6, 2)
        if any(np.hypot(*(c - c2)) < r + r2 + 1e-3 for c2, r2 in placed):
            continue
        placed.append((c, r))
        bodies.append(_disk(c, r, refs=int(rng.integers(1, 3)), rigid=bool(rng.random() < 0.3)))
    walls = [sc.RigidPlane((0.0, -0.11), (0.0, 1.0)), sc.RigidPlane((0.72, 0.0), (-1.0, 0.0)),
             sc.RigidDisk((0.3, 0.3), 0.8, inside=True)]
    return sc.Scene(bodies, contacts="auto", obstacles=walls)


@pytest.mark.parametrize("seed", range(6))
def test_the_broad_phase_keeps_every_contact_the_all_pairs_search_finds(seed):
    """At random poses and reaches, every contact with a row whose gap is within its reach
    (all contacts linearised, the all-pairs search) is linearised by the broad phase too,
    with the same rows; the KD-tree and the test of every pair keep the same contacts."""
    rng = np.random.default_rng(seed)
    scene = _random_pile(rng, 14)
    system = System(scene)
    n = len(scene.bodies)
    X = np.array([b.com for b in scene.bodies]) + rng.normal(0.0, 0.01, (n, 2))
    theta = rng.uniform(-np.pi, np.pi, n)
    V = rng.normal(0.0, 1e-4, system.n_dofs)
    reach = rng.uniform(0.0, 0.1, len(scene.contacts))
    reach[rng.random(reach.size) < 0.1] = np.inf            # contacts never left out
    full = linearize(system, X, theta, V=V)
    near = np.unique(full.contact_of_row[full.G0 >= -reach[full.contact_of_row]])
    assert near.size >= 5
    broad = linearize(system, X, theta, reach=reach, V=V)
    kept = np.unique(broad.contact_of_row)
    assert set(near) <= set(kept)
    for k in near:                                             # the same rows for those
        assert np.array_equal(full.G0[full.contact_of_row == k], broad.G0[broad.contact_of_row == k])
    deform = system_module.deformation_bounds(system, V)
    tree = system.broad.candidates(X, 0.0, reach, deform, tree=True)
    every = system.broad.candidates(X, 0.0, reach, deform, tree=False)
    assert np.array_equal(tree, every) and set(kept) <= set(tree)


def test_a_far_pile_examines_contacts_in_proportion_to_the_bodies(monkeypatch):
    """30 disks far apart: the broad phase places no pair's surfaces (main placed all 870
    of the contacts written both ways)."""
    bodies = [_disk((0.5 * (i % 6), 0.5 * (i // 6)), velocity=(0.1, 0.0)) for i in range(30)]
    scene = sc.Scene(bodies, contacts="auto", obstacles=[sc.RigidPlane((0.0, -1.0), (0.0, 1.0))])
    system = System(scene)
    calls = []
    orig = system_module._far_apart
    monkeypatch.setattr(system_module, "_far_apart", lambda *a: calls.append(1) or orig(*a))
    stepper, state, _ = sc.prepare(scene, dt=1e-3)
    reach = reach_of(stepper.system, 1e-3, state)
    geom = linearize(system, state.X, state.theta, reach=reach, V=state.V)
    assert geom.size == 0 and len(calls) == 0
    # two that come close: only their two contacts are placed
    X = state.X.copy()
    X[1] = X[0] + [0.1005, 0.0]
    geom = linearize(system, X, state.theta, reach=reach, V=state.V)
    assert len(calls) == 1 and set(np.unique(geom.contact_of_row)) <= {0}


def _knock_pile():
    """A heavy disk knocks a light rigid disk into an elastic one behind it, among
    bystanders: the light disk is at rest, so the broad phase skips the pair behind it
    (0.05 mm apart) and the impact step throws it further."""
    heavy = sc.RigidBody(MeshTri.init_circle(2).scaled(0.05), mass=100.0, velocity=(2.0, 0.0))
    light = _disk((0.05 + 1.1e-3 + 0.01, 0.0), 0.01, refs=1, rigid=True)
    target = _disk((0.05 + 1.1e-3 + 0.02 + 5e-5 + 0.05, 0.0), refs=2)
    others = [_disk((0.3 * i, 0.4)) for i in range(8)]
    return sc.Scene([heavy, light, target] + others, contacts="auto")


def test_a_many_body_contact_an_impact_makes_possible_joins_the_step(monkeypatch):
    monkeypatch.setattr(system_module, "TREE_CONTACTS", 0)      # the KD-tree path
    runs = {s: sc.simulate(_knock_pile(), dt=2e-4, t_end=30 * 2e-4, search=s)
            for s in ("broad", "all")}
    broad, full = runs["broad"], runs["all"]
    assert broad.info["redone_steps"] >= 1 and full.info["redone_steps"] == 0
    assert broad.contact_names[10] == "body 1-body 2"
    assert broad.contact_force[:, 10].max() > 0.0
    for name in ("com_position", "com_velocity", "contact_force", "impulse"):
        a, b = getattr(broad, name), getattr(full, name)
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), name
    h = min(b.h_min for b in _knock_pile().bodies)
    assert broad.penetration.max() <= 1e-6 * h


# ------------------------------------------------------------------ invariants
def test_a_colliding_cluster_keeps_its_momentum_and_gains_no_energy():
    """Seven elastic disks thrown together, no loads or obstacles: the total momentum is
    conserved to round-off and the energy never rises above its initial value."""
    rng = np.random.default_rng(7)
    centres = [(0.0, 0.0)] + [(0.11 * np.cos(a), 0.11 * np.sin(a)) for a in np.arange(6) * np.pi / 3]
    bodies = [_disk(c, refs=2, velocity=tuple(-2.0 * np.array(c) + rng.normal(0.0, 0.05, 2)))
              for c in centres]
    scene = sc.Scene(bodies, contacts="auto")
    dt = disk_box_dt(refs=2)
    res = sc.simulate(scene, dt=dt, t_end=120 * dt)
    assert res.stats["lcp_solves"] > 30 and res.stats["impulses"] > 3
    m = np.array([b.mass_total for b in bodies])
    p = (m[None, :, None] * res.com_velocity).sum(axis=1)
    scale = (m[:, None] * np.abs(res.com_velocity[0])).sum()
    assert np.abs(p - p[0]).max() <= 1e-10 * scale
    E = res.energy["total"]
    assert (E.max() - E[0]) / E[0] <= ENERGY_RISE
    assert E[-1] < E[0]                                   # the impacts' jumps dissipate


def test_a_pile_in_a_box_gains_no_energy_and_stays_in_the_box():
    """Nine disks dropped in a closed box under gravity: kinetic plus strain energy plus
    the loads' potential never rises above its start, and no disk leaves the box."""
    scene = disk_box_scene(9, refs=1, seed=1, top=True)
    dt = disk_box_dt(refs=1)
    res = sc.simulate(scene, dt=dt, t_end=150 * dt, fields_every=150)
    E = res.energy["total"]
    scale = max(res.energy["kinetic"].max(), np.abs(res.energy["potential"]).max())
    assert res.stats["lcp_solves"] > 50
    assert (E - E[0]).max() <= ENERGY_RISE * scale
    width = scene.obstacles[2].point[0]
    top = scene.obstacles[3].point[1]
    for b, u in zip(scene.bodies, res.fields[-1]["displacement"]):
        x = b.mesh.p + u
        h = b.h_min
        assert x[0].min() >= -1e-6 * h and x[0].max() <= width + 1e-6 * h
        assert x[1].min() >= -1e-6 * h and x[1].max() <= top + 1e-6 * h


# ------------------------------------------------------------------ resume
def test_a_moved_obstacle_of_an_auto_scene_is_refused_on_resume(tmp_path):
    def scene(floor_y):
        return sc.Scene([_disk((0.0, 0.06)), _disk((0.2, 0.06))], contacts="auto",
                        obstacles=[sc.RigidPlane((0.0, floor_y), (0.0, 1.0))], gravity=(0.0, -9.81))
    path = tmp_path / "pile.ckpt"
    sc.simulate(scene(0.0), dt=1e-3, t_end=5e-3, checkpoint=path)
    sc.simulate(scene(0.0), dt=1e-3, t_end=6e-3, checkpoint=path, resume=True)
    with pytest.raises(ValueError, match="different scene"):
        sc.simulate(scene(-1e-3), dt=1e-3, t_end=8e-3, checkpoint=path, resume=True)


def test_auto_contacts_is_the_scene_pairing():
    bodies = [_disk((0.2 * i, 0.0)) for i in range(3)]
    plane = sc.RigidPlane()
    made = auto_contacts(bodies, [plane])
    scene = sc.Scene(bodies, contacts="auto", obstacles=[plane])
    assert [(c.a, c.b) for c in made] == [(c.a, c.b) for c in scene.contacts]


@pytest.mark.parametrize("depth", [1e-3, 0.04])
def test_overlapping_bodies_among_many_are_refused(monkeypatch, depth):
    """The rows at t = 0 come from the broad phase: a pair whose circles meet is in full, so
    an overlap is found however deep, also between faces (whose box test alone said "far":
    the face of one bar lies beyond the face of the other)."""
    from skfem_contact.model.meshes import bar
    monkeypatch.setattr(system_module, "TREE_CONTACTS", 0)
    others = [_disk((0.3 * i, 0.5)) for i in range(6)]
    disks = [_disk((0.0, 0.0)), _disk((0.1 - depth, 0.0))]
    with pytest.raises(ValueError, match="overlap"):
        sc.prepare(sc.Scene(others + disks, contacts="auto"), dt=1e-4)
    a = sc.ElasticBody(bar(0.1, 0.02, 4, 1), MAT, model="plane_strain")
    b = sc.ElasticBody(bar(0.1, 0.02, 4, 1, origin=(0.1 - depth, 0.0)), MAT, model="plane_strain")
    pairs = [sc.Contact(a, b, "right", "left"), sc.Contact(b, a, "left", "right")]
    with pytest.raises(ValueError, match="overlap"):
        sc.prepare(sc.Scene(others + [a, b], pairs), dt=1e-4)
