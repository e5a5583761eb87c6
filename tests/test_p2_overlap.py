"""A corner pressed into a hollow keeps its row against the hollow (the P2 disks' 1.1e-4 m).

A new user's trial: two unequal disks, A (E = 1e3) spun at 0.5 rad/s, in oblique impact
with B (E = 3e3, R = 0.3 m), on P2 meshes (``meshes.quadratic`` of ``init_circle(3)``: 32-gons,
the mid-nodes on the chords) at dt = 2 ms. One step left a vertex of B 1.1e-4 m (6e-3 h)
inside A, while P1 on the same nodes left 4e-8 m. The cause: B's corner pressed A's softer
surface into a hollow (A's facets laid on B's, 0.115 rad apart), and the step's third
re-solve ran on rows of a state where B's vertex sat on A's vertex (each one's foot on the
other's node). The second pass dropped B's row as one constraint posed twice, but the
first pass's row of the pair holds one line only (B's facet, on one of A's): B's vertex
slid 1e-3 m along it, across A's other facet. The second pass now drops a node-on-node
row only where the two rows pose one constraint (their normals opposed).

References, independent of the library's rows: the brute-force depth of a point inside
a polygon (ray casting and the distance to its edges), for a kite's corner slid in a
block's hollow and for every node of either disk against the other's deformed polygon
at every step's end; the normals of two squares corner on corner, by hand.
"""
import numpy as np
import pytest
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.model import contact as C
from skfem_contact.model import meshes

MAT = sc.Material(E=1e4, nu=0.3, rho=1.0)


def _fan(p):
    """A convex polygon ``p`` (2, k, counter-clockwise) meshed as a fan round its mean."""
    k = p.shape[1]
    t = np.array([[i, (i + 1) % k, k] for i in range(k)]).T
    return MeshTri(np.hstack([p, p.mean(axis=1, keepdims=True)]), t)


def hollow(phi):
    """A block whose top has a hollow at the origin: its facets rise at ``phi`` (rad) to
    either side. Node 3 is the hollow's vertex."""
    s = np.tan(phi)
    p = np.array([[-1.0, 1.0, 1.0, 0.0, -1.0], [-1.0, -1.0, s, 0.0, s]])
    return MeshTri(p, np.array([[0, 1, 3], [1, 2, 3], [0, 3, 4]]).T)


def tip(psi, turn):
    """A kite standing on its corner at the origin (node 0), its facets rising at ``psi``
    (rad) to either side, turned by ``turn`` about that corner."""
    c, t = 0.3, np.tan(psi)
    p = np.array([[0.0, c, 0.0, -c], [0.0, c * t, 0.5, c * t]])
    R = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    return _fan(R @ p)


def diamond(x):
    """A square standing on a corner, its left vertex (node 2) at ``(x, 0)``, m, 0.2 across."""
    return _fan(np.array([[0.4, 0.2, 0.0, 0.2], [0.0, 0.2, 0.0, -0.2]]) + [[x], [0.0]])


def node_on_node(ma, mb, node_a, node_b):
    """The two passes' rows of ``Contact(a, b)`` between the meshes ``ma``, ``mb`` as placed,
    and the first's row of ``a``'s ``node_a`` and the second's raw row of ``b``'s ``node_b``."""
    a, b = sc.ElasticBody(ma, MAT), sc.ElasticBody(mb, MAT)
    c = sc.Contact(a, b)
    first = C.elastic_rows(c, (a.com, 0.0), (b.com, 0.0), measures="feet")
    raw = C.elastic_rows(c.reverse, (b.com, 0.0), (a.com, 0.0))
    i = np.flatnonzero(c.check_vertices[first.check] == node_a)
    j = np.flatnonzero(c.reverse.check_vertices[raw.check] == node_b)
    assert i.size == 1 and j.size == 1
    kept = C.second_pass(first, raw)
    return c, first, raw, i[0], j[0], bool(np.isin(node_b, c.reverse.check_vertices[kept.check]))


@pytest.mark.parametrize("turn", [0.1, -0.1])
def test_a_corner_in_a_hollow_keeps_its_row_against_the_hollow(turn):
    """A kite's corner (facets at 0.3 rad, turned by ``turn``) on a hollow's vertex (facets
    at 0.1 rad): each one's foot is the other's node. The first pass's row holds the
    hollow's vertex along one facet of the kite; slid along that facet, the kite's corner
    enters the block, by the brute-force distance to the block's polygon. The second
    pass's row of the corner reads that depth exactly, and is kept (main dropped it)."""
    ma, mb = hollow(0.1), tip(0.3, turn)
    c, first, raw, i, j, kept = node_on_node(ma, mb, 3, 0)
    assert abs(first.G0[i]) <= 1e-15 and abs(raw.G0[j]) <= 1e-15          # they touch
    assert kept
    n1, n2 = first.normal[i], raw.normal[j]
    t1 = np.array([-n1[1], n1[0]])
    d = 1e-3
    depths = [depth_inside(ma.p, (sign * d * t1)[:, None])[0] for sign in (1.0, -1.0)]
    assert max(depths) >= 0.2 * d                  # the first row alone lets it in (sin 0.3)
    for sign, true in zip((1.0, -1.0), depths):
        read = -(n2 @ (sign * d * t1))             # G = n . (foot - Q), Q moved by sign d t1
        if true > 0.0:
            assert read == pytest.approx(true, rel=1e-9)
        else:
            assert read < 0.0                       # it opens: no phantom overlap


def test_mirror_corners_meet_as_one_constraint():
    """Two squares corner on corner along the x-axis: both rows lie along that axis,
    opposed, one constraint posed twice; the second pass drops it (as on main)."""
    c, first, raw, i, j, kept = node_on_node(diamond(-0.4), diamond(0.0), 0, 2)
    assert np.abs(first.normal[i] - [-1.0, 0.0]).max() <= 1e-15
    assert np.abs(raw.normal[j] - [1.0, 0.0]).max() <= 1e-15
    assert not kept


def _disk_pair(dt=2e-3, t_end=0.32):
    """The trial's scene (08_disks_quadratic), P2 on init_circle(3), to just past the impact."""
    ma, mb = sc.Material(E=1e3, nu=0.3, rho=1.0), sc.Material(E=3e3, nu=0.2, rho=2.0)
    A = sc.ElasticBody(meshes.quadratic(MeshTri.init_circle(3).scaled(0.5)), ma,
                       velocity=(1.0, 0.2), angular_velocity=0.5)
    B = sc.ElasticBody(meshes.quadratic(MeshTri.init_circle(3).scaled(0.3).translated((1.0, 0.45))),
                       mb, velocity=(-0.3, 0.0))
    res = sc.simulate(sc.Scene([A, B], [sc.Contact(A, B)]), dt=dt, t_end=t_end, fields_every=1)
    return A, B, res


def surface_loop(body):
    """The surface nodes of a disk's P2 mesh (vertices and facet mid-nodes), in order
    round its centre (a disk is star-shaped about it)."""
    m = body.mesh
    f = m.boundary_facets()
    nodes = np.unique(np.concatenate([m.facets[:, f].ravel(), m.nvertices + f]))
    c = m.p[:, nodes].mean(axis=1)
    return nodes[np.argsort(np.arctan2(m.p[1, nodes] - c[1], m.p[0, nodes] - c[0]))]


def depth_inside(poly, q):
    """Per point of ``q`` (2, n): how deep it is inside the closed polygon ``poly`` (2, k),
    m (0 outside): an even-odd ray cast along +x, then the distance to the nearest edge."""
    a, b = poly, np.roll(poly, -1, axis=1)
    x, y = q[0][:, None], q[1][:, None]
    crosses = (a[1] > y) != (b[1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
    inside = (crosses & (x < xc)).sum(axis=1) % 2 == 1
    e = b - a
    t = np.clip(((x - a[0]) * e[0] + (y - a[1]) * e[1]) / (e * e).sum(axis=0), 0.0, 1.0)
    dist = np.hypot(a[0] + t * e[0] - x, a[1] + t * e[1] - y).min(axis=1)
    return np.where(inside, dist, 0.0)


def deepest(bodies, fields):
    """The deepest node of either body inside the other's deformed polygon over the
    snapshots, m."""
    loops = [surface_loop(b) for b in bodies]
    out = 0.0
    for f in fields:
        x = [b.mesh.p[:, s] + f["displacement"][k][:, s] for k, (b, s) in enumerate(zip(bodies, loops))]
        out = max(out, depth_inside(x[0], x[1]).max(), depth_inside(x[1], x[0]).max())
    return out


@pytest.fixture(scope="module")
def disk_pair():
    return _disk_pair()


def test_spun_p2_disks_stay_out_of_each_other(disk_pair):
    """main: B's vertex 1.08e-4 m (5.8e-3 h) inside A at step 138, by the brute force and
    by res.penetration alike; now both at the first-order linearisation's 2e-6 h."""
    A, B, res = disk_pair
    h = min(A.h_min, B.h_min)
    deep = deepest([A, B], res.fields)
    print(f"[P2 disks] deepest {deep:.3g} m = {deep / h:.3g} h, res.penetration "
          f"{res.penetration.max():.3g} m")
    assert res.impulse.sum() > 0.0 or res.contact_force.sum() > 0.0      # they met
    assert deep <= 1e-5 * h
    assert res.penetration.max() <= 1e-5 * h
    E = res.energy["total"]
    assert E.max() <= E[0] * (1.0 + 1e-12)
