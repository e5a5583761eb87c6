"""Contact between two elastic bodies treats them alike by default (issue 17, item 1).

``Contact(a, b)`` between elastic bodies checks both ways (``passes=2``): ``a``'s
nodes against ``b``'s surface and ``b``'s against ``a``'s. The second pass keeps
only the rows the first does not hold (:func:`skfem_contact.model.contact.second_pass`).
Each test compares with an independent reference:

* geometry: a vertex of ``b`` placed a known depth inside ``a``'s face, between
  ``a``'s nodes, must be seen (the overlap check at t = 0 refuses it);
* a coarse disk hitting a finer ellipse: the deepest node of *either* body inside
  the other's deformed polygon, measured from the snapshots by a point-in-polygon
  test independent of the library's rows, and the run with the roles swapped;
* flat faces: where the first pass holds every node (flat faces pressed together,
  sliding apart by the strain), the default's rows are the one-pass rows: the run
  is the one-pass run to round-off, and QP and Lemke agree;
* a contact listed together with its mirror image runs one pass of each (the
  pair's rows, not each twice);
* a straight beam struck by a disk: the surfaces do not conform, and the beam's
  nodes keep their rows.
"""
import numpy as np
import pytest
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.model import contact as C
from skfem_contact.model.meshes import bar

from conftest import ENERGY_RISE, PEN_EXACT, ROT, motion_dt
from test_curved_contact import _disk_on_ellipse, beam_and_disk, energy_rise, run

MAT = sc.Material(E=1e4, nu=0.3, rho=1.0)
PEN = 1e-6              # x h, as tests/test_curved_contact.py


def block_and_diamond(depth):
    """A unit block (2 x 2 Q1, right face x = 1, nodes at y = 0, 0.5, 1) and a square
    standing on a corner whose left vertex sits ``depth`` inside the face at y = 0.25,
    between the block's nodes."""
    a = sc.ElasticBody(bar(1.0, 1.0, 2, 2), MAT)
    s = 0.2
    p = np.array([[0.0, s, 2 * s, s], [0.0, -s, 0.0, s]]) + np.array([[1.0 - depth], [0.25]])
    b = sc.ElasticBody(MeshTri(np.hstack([p, p.mean(axis=1, keepdims=True)]),
                               np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]).T), MAT)
    return a, b


def test_elastic_contact_checks_both_ways_by_default():
    a, b = block_and_diamond(-0.01)
    c = sc.Contact(a, b)
    assert c.passes == 2 and c.reverse is not None                      # main: 1, None
    assert sc.Contact(a, sc.RigidPlane()).passes == 1                   # an obstacle has no nodes
    with pytest.raises(ValueError, match="passes"):
        sc.Contact(a, b, passes=3)


def test_a_vertex_of_b_inside_a_is_seen():
    """Rows and the overlap check see b's vertex 1e-3 inside a's face; one pass does not."""
    depth = 1e-3
    a, b = block_and_diamond(depth)
    c = sc.Contact(a, b, surface_a="right")
    pose_a, pose_b = (a.com, 0.0), (b.com, 0.0)
    first = C.elastic_rows(c, pose_a, pose_b)
    second = C.second_pass(first, C.elastic_rows(c.reverse, pose_b, pose_a))
    assert first.G0.max() < 0.0                        # a's nodes are all outside b
    assert second.G0.max() == pytest.approx(depth, rel=1e-9)   # the tip, along a's normal
    with pytest.raises(ValueError, match="overlap"):            # main: ran
        sc.simulate(sc.Scene([a, b], [c]), dt=1e-3, t_end=1e-3)
    one = sc.Scene([a, b], [sc.Contact(a, b, surface_a="right", passes=1)])
    assert sc.simulate(one, dt=1e-3, t_end=1e-3).penetration[0] == 0.0    # unseen


@pytest.fixture(scope="module")
def ellipse_runs():
    return {swap: _disk_on_ellipse(swap=swap) for swap in (False, True)}


@pytest.mark.parametrize("swap", [False, True], ids=["disk->ellipse", "ellipse->disk"])
def test_coarse_disk_on_fine_ellipse_either_way_round(ellipse_runs, swap):
    """One pass let the ellipse's nodes sink 0.038 h into the disk while res.penetration
    read 8e-10 h; by default neither body's nodes enter the other, whichever is ``a``."""
    h = 0.0625
    res, deep = ellipse_runs[swap]                                      # main: deep 0.038 h
    assert deep <= PEN * h
    assert res.penetration.max() <= PEN * h
    E = res.energy["total"]
    assert E.max() - E[0] <= ENERGY_RISE * E[0]
    other, _ = ellipse_runs[not swap]
    assert np.abs(res.com_velocity[-1] - other.com_velocity[-1]).max() <= 1e-6   # v0 = 1 m/s
    assert np.abs(res.angular_velocity[-1] - other.angular_velocity[-1]).max() <= 1e-5


def _blocks(offset, passes, contrast=1e6):
    """Two 2 x 2 blocks, flat faces pressed together, b heavier by ``contrast`` (the
    flat pair of tests/test_hard_cases.py::test_contrast); Poisson slides the nodes apart."""
    a = sc.ElasticBody(bar(1.0, 1.0, 2, 2), sc.Material(1.0, 0.3, 1.0), velocity=(0.01, 0.0))
    b = sc.ElasticBody(bar(1.0, 1.0, 2, 2, origin=(1.0, offset)), sc.Material(1.0, 0.3, contrast))
    kw = {} if passes is None else dict(passes=passes)          # None: the library's default
    return sc.Scene([a, b], [sc.Contact(a, b, "right", "left", **kw)])


@pytest.mark.parametrize("impact", ["jumps", "redistribution"])
def test_flat_faces_get_the_one_pass_rows(impact):
    """Aligned flat faces: every node of b sits on a's held face, so two passes pose
    exactly the one-pass rows. Posing them (main's ``passes=2``) split QP and Lemke by
    1.07e-6 under the redistribution law."""
    kw = dict(dt=0.02, t_end=8.0, impact=impact, crosscheck=True)
    two = sc.simulate(_blocks(0.0, 2), **kw)
    one = sc.simulate(_blocks(0.0, 1), **kw)
    assert two.stats["lcp_solves"] > 50
    scale = np.abs(one.contact_force).max()
    assert np.abs(two.contact_force - one.contact_force).max() <= 1e-12 * scale
    assert np.array_equal(two.com_velocity, one.com_velocity)
    assert two.crosscheck.max() <= 1e-6 and two.crosscheck_backend.max() <= 1e-6


def test_a_corner_pressing_a_face_keeps_its_row():
    """Offset by half a face, a light block turns against a heavy one until the heavy
    block's corner presses into the light block's face: the first pass does not hold that
    corner (it is b's node), the second keeps its row, and the energy does not rise."""
    kw = dict(dt=0.02, t_end=8.0, impact="redistribution", crosscheck=True)
    res = sc.simulate(_blocks(0.5, None), **kw)
    E = res.energy["total"]
    assert E.max() - E[0] <= ENERGY_RISE * E[0]                         # observed 2.3e-4
    assert res.crosscheck.max() <= 1e-6
    assert res.penetration.max() <= PEN_EXACT * 0.5 + ROT * motion_dt(res)   # test_hard_cases' bound


def test_a_contact_listed_with_its_mirror_runs_one_pass_each():
    """``Contact(a, b)`` and ``Contact(b, a)`` on the same surfaces check both ways
    already: the scene runs one pass of each (two each would pose every row twice)."""
    def pair(passes):
        a = sc.ElasticBody(bar(1.0, 1.0, 2, 2), MAT, velocity=(1.0, 0.0))
        b = sc.ElasticBody(bar(1.0, 1.0, 2, 2, origin=(1.0, 0.3)), MAT)
        kw = {} if passes is None else dict(passes=passes)
        return sc.Scene([a, b], [sc.Contact(a, b, "right", "left", **kw),
                                 sc.Contact(b, a, "left", "right", **kw)])
    scene = pair(None)
    assert scene.second_passes == [None, None]
    res, ref = (sc.simulate(s, dt=2e-3, t_end=0.1) for s in (scene, pair(1)))
    assert res.stats["lcp_solves"] > 5
    assert np.array_equal(res.contact_force, ref.contact_force)
    lone = sc.Scene(scene.bodies, [scene.contacts[0]])           # alone, it checks both ways
    assert lone.second_passes[0] is scene.contacts[0].reverse


def test_a_beam_bent_under_a_disk():
    """The beam's top is straight but the disk's segments are not parallel to it: the
    beam's nodes keep their rows. Left to the first pass (as on a straight stretch that
    conforms), the beam bent under the disk let the disk's nodes in by 6.1e-6 h at CFL 1."""
    scene, h = beam_and_disk(0.5)
    assert scene.second_passes[0] is not None
    res = run(scene, h, 1.0, 0.004)
    assert res.penetration.max() <= PEN * h                              # observed 2e-10 h
    assert energy_rise(res) <= ENERGY_RISE


def _spinning_disks(swap, dt=5e-4):
    """Two disks whose boundaries run straight through every other node (P1, each facet of
    a 32-gon split at its midpoint), from the same mesh: as meshed, the facets that face
    each other are parallel. A spins at 0.5 rad/s and hits B obliquely (the new user's
    trial, finding 1)."""
    def disk(r, c):
        return MeshTri.init_circle(3).refined().scaled(r).translated(c)
    A = sc.ElasticBody(disk(0.5, (0.0, 0.0)), sc.Material(E=1e3, nu=0.3, rho=1.0),
                       velocity=(1.0, 0.2), angular_velocity=0.5, name="A")
    B = sc.ElasticBody(disk(0.3, (1.0, 0.45)), sc.Material(E=3e3, nu=0.2, rho=2.0),
                       velocity=(-0.3, 0.0), name="B")
    c = sc.Contact(B, A) if swap else sc.Contact(A, B)
    return sc.simulate(sc.Scene([A, B], contacts=[c]), dt=dt, t_end=0.6)


def test_conforming_is_judged_with_the_bodies_turned_apart():
    """Conforming (the second pass's drop) holds only where ``a``'s segment is parallel to
    ``b`` both as meshed and as the bodies stand turned: judged as meshed alone, the spun
    disk's nodes lost their rows while facing B at 0.15 rad, B's nodes entered it, and the
    energy rose 0.79 % (closing work -5.7e-3 J) with ``Contact(A, B)`` while
    ``Contact(B, A)`` stayed below E(0); the two orders' velocities were 4.5e-3 apart."""
    ab, ba = _spinning_disks(False), _spinning_disks(True)
    h = 2 * np.pi * 0.3 / 64                                   # B's node spacing
    for res in (ab, ba):
        E = res.energy["total"]
        assert E.max() <= E[0] * (1.0 + 1e-6)                 # observed 1.000000
        assert res.penetration.max() <= 1e-5 * h               # main: 6.5e-6 h here, 9e-3 h in P2
        assert res.energy["closing"][-1] >= 0.0                # main: -5.7e-3 J with (A, B)
    v = np.abs(ba.com_velocity).max()
    assert np.abs(ab.com_velocity - ba.com_velocity).max() <= 1e-4 * v   # observed 2e-5


def test_flat_faces_conform_whatever_their_turn():
    """The other side of the rule: two flat faces conform at every pairing as meshed, and
    their turn does not enter it. Judged with the turn, the block offset by a quarter
    face switched rows on mid-contact as it turned (2e-3 rad), each 4e-10 m inside, and
    their push-out gained 3.5 % (closing work -1.8e-6 J)."""
    res = sc.simulate(_blocks(0.25, None), dt=0.02, t_end=8.0, impact="redistribution")
    E = res.energy["total"]
    assert E.max() <= E[0] * (1.0 + 1e-9)                      # observed: never above
    assert res.energy["closing"].min() >= -1e-9 * E[0]
