"""3D contact surfaces: check points at surface nodes against the target's surface triangles.

The 3D counterpart of the 2D node-to-segment geometry of :mod:`.contact`,
with the same rows (:class:`~skfem_contact.model.contact.Rows`): a check
point ``P`` (a node of ``a``'s surface, weight -1) against the closest point
``F`` of ``b``'s surface, a point of one triangle ``(A, B, C)`` with its
barycentric weights ``(w_A, w_B, w_C)``. The gap, with the paper's sign, is

    G = n . (F - P),

``n`` the outward unit normal of ``b`` there: the triangle's where ``F`` is
inside it; on an edge or a vertex (``P`` beyond the triangle) the direction
from ``F`` to ``P``, signed by the edge's or vertex's pseudo-normal (the sum
of the adjacent triangles' normals, angle-weighted at a vertex: Baerentzen
and Aanaes 2005), which tells inside from outside at any convex or concave
corner.

A quadrilateral facet (``MeshHex1``) is four triangles about its centre, the
mean of its corners (:class:`Surface`). A planar quad is exactly its four
triangles, so flat faces pressed together keep exact gaps and normals (split
along either diagonal or in four, the paper's bars gave the same forces to
round-off); a warped one is approximated by the fan, which meets the bilinear
patch at the corners, the edges and the centre. Split along one diagonal, a
check point at the centre of a quad met a fold there (a cube pressed on a
slab sank 2.3e-7 m into it, 7.7e-8 m with the fan). The pairs (check point,
triangle) come from a KD-tree of the triangles' centroids when the surfaces
are large (:data:`DENSE_PAIRS`).

A quadratic body (``MeshTet2``, ``MeshHex2``) has every surface node as a
check point (vertices, edge mid-nodes, ``MeshHex2``'s face centres), and its
target faces are the linear faces through those nodes: a 6-node triangle is
four triangles, a 9-node quad four quads, each then split as above.
"""
from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from .bodies import ElasticBody, boundary_facets
from .models import Solid

#: Above this many (check point, triangle) pairs the closest points are searched through
#: a KD-tree (the 2D value, :data:`skfem_contact.model.contact.DENSE_PAIRS`).
DENSE_PAIRS = 4096


def check_dimension(a, b, passes, friction):
    """Refuse a contact whose two sides differ in dimension, and what 3D contact lacks
    (friction); ``passes`` is the user's (None: the default)."""
    dim = a.kinematics.dim
    kin = getattr(b, "kinematics", None)
    other = kin.dim if kin is not None else getattr(b, "dim", None)
    if other is not None and other != dim:
        what = "body" if kin is not None else "obstacle"
        raise ValueError(f"b: a {other}D {what} cannot touch a {dim}D body (a); give "
                         f"{'a body' if kin is not None else 'an obstacle'} of {dim} components")
    if dim != 3:
        return
    if friction:
        raise ValueError("friction: 3D contact is frictionless for now (friction=0); "
                         "Coulomb friction needs two tangent directions per row")


def _outward(mesh, facets, normals, centres):
    """Per facet: whether ``normals`` (3, n) at the facets' ``centres`` point out of the body
    (away from the centroid of the element the facet bounds)."""
    inner = mesh.p[:, mesh.t[:, mesh.f2t[0, facets]]].mean(axis=1)
    return (normals * (centres - inner)).sum(axis=0) >= 0.0


def _unit(x):
    return x / np.maximum(np.sqrt((x * x).sum(axis=0)), 1e-300)


class Surface:
    """A body's surface as triangles, and what their pseudo-normals need, built once.

    Its faces are the model's linear pieces of the facets
    (:meth:`~skfem_contact.model.models.Solid.surface_segments`): each facet on
    P1 / Q1; on P2 a facet's four triangles through its mid-nodes, on Q2 its
    four quads through its mid-nodes and centre. A triangular face is its own
    triangle. A quadrilateral face is four
    triangles about its centre, the mean of its four corners: the centre is
    where the bilinear patch is at the mean of the corners too, so the fan
    matches the patch there and at the corners and edges, and a check point
    at the centre of a target quad (a node of a mesh offset by half an
    element) meets the patch's centre instead of a fold along one diagonal.

    Attributes
    ----------
    tri : (3, t) corners, outward ordered (``(B - A) x (C - A)`` points out), in
        the numbering of :meth:`placed`: the mesh's nodes, then the quads' centres.
    pieces : (r, t) the mesh nodes each triangle moves with (r = 3: its corners;
        r = 4: its quad's corners).
    corner : (t, r, 3) the weight of each triangle corner on each of ``pieces``.
    nodes : (n,) the surface's mesh nodes.
    edges : (3, t) per triangle side (AB, BC, CA) its edge number.
    open : bool, whether some edge has one triangle (a partial boundary).
    rim_edges, rim_nodes : bool per edge and per node of :meth:`placed`, on such an edge.
    """

    def __init__(self, mesh, facets, kinematics=None):
        facets = np.asarray(facets, dtype=np.int64)
        model = Solid() if kinematics is None else kinematics
        # the linear faces through every node of the facets (each facet itself on P1 / Q1),
        # a facet's pieces consecutive and in its cyclic order
        f = model.surface_segments(mesh, model.order_of(mesh), facets).copy()
        p = mesh.p
        self.n_mesh = p.shape[1]
        corners = mesh.facets[:, facets]
        centres = p[:, corners].mean(axis=1)
        if corners.shape[0] == 3:
            normal = np.cross(p[:, corners[1]] - p[:, corners[0]],
                              p[:, corners[2]] - p[:, corners[0]], axis=0)
        else:
            normal = np.cross(p[:, corners[2]] - p[:, corners[0]],
                              p[:, corners[3]] - p[:, corners[1]], axis=0)
        # a facet's pieces turn with it: reversed order, the normal turns outward
        inward = np.repeat(~_outward(mesh, facets, normal, centres), f.shape[1] // facets.size)
        f[1:, inward] = f[:0:-1, inward]
        self.nodes = np.unique(f)
        if f.shape[0] == 3:
            self.quads = None
            self.tri = self.pieces = f
            self.corner = np.broadcast_to(np.eye(3), (f.shape[1], 3, 3))
        else:
            q = f.shape[1]
            self.quads = f
            centre = self.n_mesh + np.arange(q)
            self.tri = np.hstack([np.vstack([f[i], f[(i + 1) % 4], centre]) for i in range(4)])
            self.pieces = np.tile(f, 4)
            corner = np.zeros((4, 4, 3))
            for i in range(4):
                corner[i, i, 0] = corner[i, (i + 1) % 4, 1] = 1.0
            corner[:, :, 2] = 0.25
            self.corner = np.repeat(corner, q, axis=0)
        t = self.tri.shape[1]
        pairs = np.hstack([self.tri[[0, 1]], self.tri[[1, 2]], self.tri[[2, 0]]])
        _, inv, count = np.unique(np.sort(pairs, axis=0), axis=1, return_inverse=True,
                                  return_counts=True)
        self.edges = inv.reshape(3, t)
        self.n_edges = count.size
        self.rim_edges = count == 1
        self.open = bool(self.rim_edges.any())
        self.rim_nodes = np.zeros(self.n_mesh + (0 if self.quads is None else self.quads.shape[1]),
                                  dtype=bool)
        for k in range(3):
            rim = self.rim_edges[self.edges[k]]
            self.rim_nodes[self.tri[k][rim]] = True
            self.rim_nodes[self.tri[(k + 1) % 3][rim]] = True

    def placed(self, x):
        """The triangles' corner positions from the mesh nodes' ``x`` (3, n_nodes): the
        nodes, then the quads' centres."""
        if self.quads is None:
            return x
        return np.hstack([x, x[:, self.quads].mean(axis=1)])

    def node_weights(self, k, w):
        """(r, rows) the weights on ``pieces[:, k]`` of feet with corner weights ``w`` (3, rows)
        on triangles ``k``."""
        return np.einsum("krc,ck->rk", self.corner[k], w)

    def normals(self, x):
        """``(face, edge, vertex)`` unit (pseudo-)normals of the triangles at corner positions
        ``x`` (:meth:`placed`): per triangle, per edge, per corner (angle-weighted)."""
        A, B, C = (x[:, self.tri[k]] for k in range(3))
        cross = np.cross(B - A, C - A, axis=0)
        face = _unit(cross)
        edge = np.zeros((3, self.n_edges))
        for k in range(3):
            np.add.at(edge, (slice(None), self.edges[k]), face)
        vert = np.zeros((3, x.shape[1]))
        for k, (P, Q, R) in enumerate(((A, B, C), (B, C, A), (C, A, B))):
            u, v = _unit(Q - P), _unit(R - P)
            angle = np.arccos(np.clip((u * v).sum(axis=0), -1.0, 1.0))
            np.add.at(vert, (slice(None), self.tri[k]), angle * face)
        return face, _unit(edge), _unit(vert)


def init_surfaces(contact, surface_b):
    """A 3D :class:`~skfem_contact.model.contact.Contact`'s check points and target surface.

    The check points are every node of ``surface_a`` (the vertices of its
    triangles or quads); the target is ``b``'s :class:`Surface` (elastic
    ``b``) or the obstacle itself.
    """
    a, b = contact.a, contact.b
    own = Surface(a.mesh, contact.facets_a, a.kinematics)
    contact.check_vertices = own.nodes
    face, _, vert = own.normals(own.placed(a.mesh.p))
    contact.check_normals = vert[:, own.nodes]
    #: per check point, as meshed: how far the adjacent faces' normals stray from its own
    #: (1 - cos of the largest angle; 0 on a flat stretch of surface_a)
    bend = np.zeros(vert.shape[1])
    for c in range(3):
        np.maximum.at(bend, own.tri[c], 1.0 - (face * vert[:, own.tri[c]]).sum(axis=0))
    contact.check_bend = bend[own.nodes]
    contact.elastic_target = isinstance(b, ElasticBody)
    if contact.elastic_target:
        contact.facets_b = boundary_facets(b.mesh, surface_b, "surface_b")
        contact.surface = Surface(b.mesh, contact.facets_b, b.kinematics)
        contact.segment_vertices = contact.surface.nodes
        contact.segments = contact.surface.pieces       # the target's pieces' nodes, as in 2D
        contact.__dict__["open_target"] = contact.surface.open     # the cached property's value
    elif not hasattr(b, "rows"):
        raise ValueError(f"b must be an ElasticBody or a rigid obstacle, got {type(b)}")
    elif surface_b is not None:
        raise ValueError("surface_b is only meaningful when b is an elastic body")


def closest_on_triangles(P, A, B, C):
    """Closest points of points ``P`` on triangles ``(A, B, C)``, pair by pair (all (3, k)).

    Returns ``(w, region)``: the barycentric weights (3, k) of the foot, and
    where it lies: 0 inside, 1-3 on the edge AB, BC, CA, 4-6 on the vertex A,
    B, C (Ericson, *Real-Time Collision Detection*, 5.1.5).
    """
    def dot(x, y):
        return (x * y).sum(axis=0)
    ab, ac = B - A, C - A
    ap, bp, cp = P - A, P - B, P - C
    d1, d2, d3, d4, d5, d6 = dot(ab, ap), dot(ac, ap), dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        weights = np.array([1.0 - v - w, v, w])
        region = np.zeros(P.shape[1], dtype=np.int64)
        # Ericson's tests in reverse order: the first that holds is written last
        s = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        cases = [
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), 2, (0.0 * s, 1.0 - s, s)),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), 3, (1.0 - d2 / (d2 - d6), 0.0 * d2, d2 / (d2 - d6))),
            ((d6 >= 0) & (d5 <= d6), 6, (0.0, 0.0, 1.0)),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1, (1.0 - d1 / (d1 - d3), d1 / (d1 - d3), 0.0 * d1)),
            ((d3 >= 0) & (d4 <= d3), 5, (0.0, 1.0, 0.0)),
            ((d1 <= 0) & (d2 <= 0), 4, (1.0, 0.0, 0.0)),
        ]
        for mask, code, wts in cases:
            region[mask] = code
            for k in range(3):
                weights[k][mask] = np.broadcast_to(wts[k], mask.shape)[mask]
    return weights, region


def _pairs(P, centroids, spread, radius):
    """``(j, k)``: every (check point, triangle) pair, or those within ``radius`` of a
    triangle (``spread``: the largest centroid-to-vertex distance)."""
    m, t = P.shape[1], centroids.shape[1]
    if radius is None or m * t <= DENSE_PAIRS:
        j, k = np.divmod(np.arange(m * t), t)
        return j, k
    pairs = cKDTree(P.T).sparse_distance_matrix(cKDTree(centroids.T), radius + spread,
                                                output_type="ndarray")
    return pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)


def closest_points(P, x, surface, check_normals, tol=1e-9, radius=None):
    """Per check point ``P`` (3, m) its closest point on ``surface`` placed at ``x`` (3, n).

    Returns ``(j, k, w, gap, n)`` per row: check point ``j``, triangle ``k``,
    the foot's weights ``w`` (3, rows) on its corners, the signed gap and the
    unit normal ``n`` (3, rows). Of equally close triangles (to ``tol`` of the
    longest edge) the one whose normal most opposes the check point's
    (``check_normals``) is taken, then the first: one row per point.
    """
    tri = surface.tri
    x = surface.placed(x)
    A, B, C = x[:, tri[0]], x[:, tri[1]], x[:, tri[2]]
    centroids = (A + B + C) / 3.0
    spread = np.sqrt(np.max([((V - centroids) ** 2).sum(axis=0) for V in (A, B, C)]))
    j, k = _pairs(P, centroids, spread, radius)
    if j.size == 0:
        return j, k, np.zeros((3, 0)), np.zeros(0), np.zeros((3, 0))
    Pj = P[:, j]
    w, region = closest_on_triangles(Pj, A[:, k], B[:, k], C[:, k])
    foot = w[0] * A[:, k] + w[1] * B[:, k] + w[2] * C[:, k]
    face, edge, vert = surface.normals(x)
    pseudo = face[:, k].copy()
    on_edge = (region >= 1) & (region <= 3)
    e = surface.edges[region[on_edge] - 1, k[on_edge]]
    pseudo[:, on_edge] = edge[:, e]
    on_vert = region >= 4
    pseudo[:, on_vert] = vert[:, tri[region[on_vert] - 4, k[on_vert]]]
    d = Pj - foot
    dist = np.sqrt((d * d).sum(axis=0))
    size = np.sqrt(max(((B - A) ** 2).sum(axis=0).max(), ((C - A) ** 2).sum(axis=0).max()))
    # beyond the triangle and off its edge or vertex: the direction to the point, signed
    # by the pseudo-normal; inside it, or on the surface itself, the (pseudo-)normal
    along = (region > 0) & (dist > tol * size)
    sign = np.where((d * pseudo).sum(axis=0) < 0.0, -1.0, 1.0)
    n = np.where(along, sign * d / np.maximum(dist, 1e-300), pseudo)
    gap = ((foot - Pj) * n).sum(axis=0)
    # one row per point: the nearest, then the most opposing normal, then the first
    absg = np.abs(gap)
    m = P.shape[1]
    best = np.full(m, np.inf)
    np.minimum.at(best, j, absg)
    tied = absg <= best[j] + tol * size
    facing = (check_normals[:, j] * n).sum(axis=0)
    most = np.full(m, np.inf)
    np.minimum.at(most, j[tied], facing[tied])
    keep = np.flatnonzero(tied & (facing <= most[j] + tol))
    _, first = np.unique(j[keep], return_index=True)
    sel = keep[first]
    # a point whose closest point is on the rim of an open surface lies beyond it: no row
    # (its direction to the rim is no normal of the surface), as beyond an open end in 2D
    rim = np.zeros(j.size, dtype=bool)
    rim[on_edge] = surface.rim_edges[e]
    rim[on_vert] = surface.rim_nodes[tri[region[on_vert] - 4, k[on_vert]]]
    sel = sel[~(rim & along)[sel]]
    return j[sel], k[sel], w[:, sel], gap[sel], n[:, sel]


def facet_rows(contact, pose_a, pose_b, v_a=None, v_b=None, tol=1e-9, reach=None):
    """``(G0, normal, entries, check)`` of the rows of a 3D contact between two elastic
    bodies at the given poses (see :class:`~skfem_contact.model.contact.Rows`).

    ``pose = (X, R)``, ``R`` the frame's (3, 3) rotation matrix. With the
    deformations ``v_a``, ``v_b`` (3, n_nodes, body frames) the check points
    and the target surface are the deformed ones and ``G0`` their gap; with
    ``reach`` (m), only check points within ``reach`` of a triangle are paired
    (a KD-tree), as in 2D.
    """
    a, b = contact.a, contact.b
    (Xa, Ra), (Xb, Rb) = pose_a, pose_b
    cv = contact.check_vertices
    r_a = a.r0[:, cv] if v_a is None else a.r0[:, cv] + v_a[:, cv]
    lever_a = Ra @ r_a
    P = Xa[:, None] + lever_a
    r_b = b.r0 if v_b is None else b.r0 + v_b
    x_b = Xb[:, None] + Rb @ r_b
    radius = None if reach is None else float(reach)
    j, k, w, gap, n = closest_points(P, x_b, contact.surface, Ra @ contact.check_normals, tol,
                                     radius)
    surface = contact.surface
    nodes, weights = surface.pieces[:, k], surface.node_weights(k, w)
    foot = sum(weights[c] * x_b[:, nodes[c]] for c in range(nodes.shape[0]))
    lever_b = (foot - Xb[:, None]).T
    n = n.T
    n_a, n_b = n @ Ra, n @ Rb                          # rows: R^T n, the body-frame normals
    entries = [(a, cv[j], -np.ones(j.size), n_a, lever_a[:, j].T)]
    entries += [(b, nodes[c], weights[c], n_b, lever_b) for c in range(nodes.shape[0])]
    # the undeformed surfaces placed rigidly, for what a second pass leaves out
    P0 = Xa[:, None] + Ra @ a.r0[:, cv[j]]
    x0 = Xb[:, None] + Rb @ b.r0
    foot0 = sum(weights[c] * x0[:, nodes[c]] for c in range(nodes.shape[0]))
    # as meshed: the check point's bend (0 where surface_a is flat there), and 1 + cos of
    # the angle between its normal and the faced triangle's (0 where they oppose)
    pb = surface.placed(b.mesh.p)
    tri = surface.tri[:, k]
    n_tri = _unit(np.cross(pb[:, tri[1]] - pb[:, tri[0]], pb[:, tri[2]] - pb[:, tri[0]], axis=0))
    skew = 1.0 + (n_tri * contact.check_normals[:, j]).sum(axis=0)
    return gap, n, entries, j, dict(check_ref=P0.T, foot_ref=foot0.T, bulge=contact.check_bend[j],
                                    skew=skew)


#: A node of ``b`` standing out of the plane through the first pass's feet by at most this
#: fraction of their spread, on the undeformed surfaces, is on a flat stretch (2D's FLAT).
FLAT = 1e-9
#: ``b``'s surface at a node and the triangle of ``a`` it faces conform where, as meshed,
#: ``1 - cos`` of the angle between their normals is at most this (2D's CONFORM, squared
#: and halved: 1e-3 rad).
CONFORM = 0.5e-6


def _foot_node(rows, tol):
    """Per row: the target node its foot sits on (a weight of 1 to ``tol``), or -1."""
    out = np.full(rows.size, -1)
    for _, nodes, w, _, _ in rows.entries[1:]:
        on = np.asarray(w) >= 1.0 - tol
        out[on] = nodes[on]
    return out


def node_on_node_pairs(first, second, tol=1e-9):
    """``(i, j)``: first-pass row ``i`` and second-pass row ``j`` where a node of ``a`` and
    a node of ``b`` meet (each one's foot on the other node, to ``tol`` in its weight)."""
    if first.size == 0 or second.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    a_nodes = first.entries[0][1]
    span = int(max(a_nodes.max(), second.entries[0][1].max(),
                   max(e[1].max() for e in first.entries[1:]),
                   max(e[1].max() for e in second.entries[1:]))) + 2
    held = a_nodes * span + (_foot_node(first, tol) + 1)
    posed = _foot_node(second, tol) * span + (second.entries[0][1] + 1)
    order = np.argsort(held, kind="stable")
    at = np.minimum(np.searchsorted(held[order], posed), held.size - 1)
    j = np.flatnonzero(held[order][at] == posed)
    return order[at[j]], j


def symmetric_node_on_node(first, second, tol=1e-9):
    """``first`` with each node-on-node row posed along both passes' normals.

    Where a node ``P`` of ``a`` and a node ``Q`` of ``b`` meet, the two passes pose
    one constraint twice and :func:`second_pass_keep` drops the second's row. The
    first's alone would hold ``P`` along ``n_1``, the normal of the triangle of ``b``
    it faces; the second's along ``n_2``, of the triangle of ``a`` that ``Q`` faces
    (of ``b``'s outward normal ``n_1`` and ``a``'s ``n_2``). On a fan of triangles
    round a pole neither is the pole's own direction, and one of them alone pushed
    two mirror-image balls apart sideways at 0.17 of their speed. The row kept is
    their sum, normalised: the gap ``(Q - P) . n`` along ``n = (n_1 - n_2) / |n_1 -
    n_2|``, so ``G0 = (G0_1 + G0_2) / |n_1 - n_2|`` and its body-frame normals are
    the same combination of the two rows' (each pass's rows carry both bodies' ``R^T
    n``). Mirror images then meet along their axis. Where the two normals do not
    oppose (``|n_1 - n_2| < 1``: more than 120 degrees from opposing) the first's row
    is kept as it is.
    """
    i, j = node_on_node_pairs(first, second, tol)
    if i.size == 0:
        return first
    n1, n2 = first.normal[i], second.normal[j]
    c = np.linalg.norm(n1 - n2, axis=1)
    ok = c >= 1.0
    i, j, c = i[ok], j[ok], c[ok]
    if i.size == 0:
        return first
    G0, normal = first.G0.copy(), first.normal.copy()
    G0[i] = (first.G0[i] + second.G0[j]) / c
    normal[i] = (first.normal[i] - second.normal[j]) / c[:, None]
    # second's entries: b's check point first (its R_b^T n_2), then a's corners (R_a^T n_2)
    n_b2, n_a2 = second.entries[0][3], second.entries[1][3]
    entries = []
    for e, (body, nodes, w, nb, lever) in enumerate(first.entries):
        nb = np.array(nb, dtype=float)
        nb[i] = (nb[i] - (n_a2 if e == 0 else n_b2)[j]) / c[:, None]
        entries.append((body, nodes, w, nb, lever))
    return replace(first, G0=G0, normal=normal, entries=entries)


def second_pass_keep(first, second, tol=1e-9, flat=FLAT, conform=CONFORM):
    """Which rows of the second pass (``b``'s nodes against ``a``'s triangles) to keep.

    The 3D form of :func:`skfem_contact.model.contact.second_pass`; two kinds are dropped:

    - where a node of ``a`` and a node of ``b`` meet (each one's foot on the other
      node), the two passes pose one constraint twice (the first's row is then
      posed along both passes' normals, :func:`symmetric_node_on_node`);
    - ``b``'s node ``Q`` where the surfaces conform: ``b`` flat at ``Q`` as meshed
      (``bulge``: its adjacent faces' normals within ``flat`` of its own), the
      triangle of ``a`` it faces parallel to ``b`` there as meshed (``skew`` at
      most ``conform``), and ``Q`` on the plane through the first pass's feet
      of that triangle's first three nodes (to ``flat`` of their spread, on the
      undeformed surfaces placed at ``t_i``): the first pass keeps those nodes
      out of ``b``'s plane, so the triangle stays out of it.
    """
    keep = np.ones(second.size, dtype=bool)
    if first.size == 0 or second.size == 0:
        return keep
    keep[node_on_node_pairs(first, second, tol)[1]] = False
    a_nodes = first.entries[0][1]
    # conforming flat faces
    bent = second.bulge > flat
    parallel = second.skew <= conform
    # the first pass's feet of the faced triangle's nodes, and Q against their plane
    # (a's nodes are the first pass's check points in order: one row each, sorted)
    feet = []
    for _, nodes, _, _, _ in second.entries[1:4]:
        at = np.minimum(np.searchsorted(a_nodes, nodes), a_nodes.size - 1)
        feet.append(np.where((a_nodes[at] == nodes)[:, None], first.foot_ref[at], np.nan))
    F0, F1, F2 = feet
    normal = np.cross(F1 - F0, F2 - F0)
    size = np.linalg.norm(normal, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        # NaN (a node without a row in the first pass, or collinear feet) is not on it
        on_plane = np.abs(((second.check_ref - F0) * normal).sum(axis=1)) <= flat * size**1.5
    return keep & ~(~bent & parallel & on_plane)
