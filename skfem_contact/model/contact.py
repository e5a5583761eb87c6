"""Contact geometry: check points, closest points on segments, gap rows.

The paper (eqs 47-50) linearises the gap of check point ``j`` at the pose of
``t_i``, with the paper's sign: ``G <= 0`` admissible, ``G > 0`` penetrating,

    G_j = D_G_j U_G + D_j V + G_0_j.

Names here: ``G0`` is ``G_0`` (between elastic bodies the gap of the
undeformed surfaces placed rigidly at ``t_i``, as in the paper; against a
rigid obstacle ``G(V) - D V`` of the deformed check points, see
:func:`skfem_contact.dynamics.system.linearize`), ``D`` the deformation rows and ``DG``
the rigid rows ``D_G``. A row is assembled from *entries* ``(body, vertex, weight)``: the
check point enters with weight -1 and the target point on a segment of the
other surface with the linear shape weights ``(1 - xi, xi)``. The unit normal
``n`` is the outward normal of the target surface, so that

    G_j = n . (x_target - x_check)  +  n . (u_target - u_check).
"""
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numbers

import numpy as np

from . import facets
from .bodies import ElasticBody, boundary_facets


def rotation_matrix(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


@lru_cache(maxsize=256)
def _rotation(theta):
    R = rotation_matrix(theta)
    R.flags.writeable = False
    return R


def rotation_of(theta):
    """:func:`rotation_matrix` of a scalar ``theta`` (rad), read-only and kept: a step's
    broad phase and rows turn by the same angles, and a body that does not spin keeps one.
    A 3D frame's orientation is its (3, 3) rotation matrix already: given back as it is."""
    if isinstance(theta, np.ndarray) and theta.ndim == 2:
        return theta
    return _rotation(float(theta))


def outward_normals(mesh, facets):
    """(2, n) outward unit normals of boundary ``facets`` (reference frame)."""
    p = mesh.p
    a, b = p[:, mesh.facets[0, facets]], p[:, mesh.facets[1, facets]]
    t = b - a
    n = np.array([t[1], -t[0]]) / np.linalg.norm(t, axis=0)
    centroid = p[:, mesh.t[:, mesh.f2t[0, facets]]].mean(axis=1)
    flip = np.sum(n * (0.5 * (a + b) - centroid), axis=0) < 0.0
    n[:, flip] *= -1.0
    return n


def vertex_normals(mesh, facets, vertices):
    """(2, n) unit normals at ``vertices``: the mean of adjacent facet normals."""
    fn = outward_normals(mesh, facets)
    acc = np.zeros((2, mesh.p.shape[1]))
    for k in range(2):
        np.add.at(acc, (slice(None), mesh.facets[k, facets]), fn)
    acc = acc[:, vertices]
    return acc / np.maximum(np.linalg.norm(acc, axis=0), 1e-300)


def surface_polyline(body, facets):
    """Segments ``(2, s)`` (node numbers) of ``facets`` and their outward unit normals ``(2, s)``.

    The straight segments between consecutive surface nodes (see
    :meth:`ElasticBody.surface_segments`), each oriented outward like the chord
    of its facet: on P1/Q1 the facets themselves.
    """
    segments = body.surface_segments(facets)
    parent = outward_normals(body.mesh, facets)
    parent = np.repeat(parent, body.order, axis=1)   # segments of a facet are consecutive
    p = body.mesh.p
    return segments, _segment_normals(p[:, segments[0]], p[:, segments[1]], parent)


def node_normals(segments, seg_normals, nodes):
    """(2, n) unit normals at ``nodes``: the mean of the normals of adjacent segments."""
    acc = np.zeros((2, int(segments.max()) + 1))
    for k in range(2):
        np.add.at(acc, (slice(None), segments[k]), seg_normals)
    acc = acc[:, nodes]
    return acc / np.maximum(np.linalg.norm(acc, axis=0), 1e-300)


def surface_neighbours(segments, nodes):
    """(2, n) for each of ``nodes``: its neighbours along the polyline ``segments``
    (positions in ``nodes``): two; one and -1 at an open end; -1, -1 where more than
    two segments meet."""
    pos = np.searchsorted(nodes, segments)
    node, other = np.concatenate([pos[0], pos[1]]), np.concatenate([pos[1], pos[0]])
    order = np.argsort(node, kind="stable")
    node, other = node[order], other[order]
    count = np.bincount(node, minlength=nodes.size)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    out = np.full((2, nodes.size), -1)
    two = np.flatnonzero(count == 2)
    out[0, two], out[1, two] = other[start[two]], other[start[two] + 1]
    one = np.flatnonzero(count == 1)
    out[0, one] = other[start[one]]
    return out


class Contact:
    """Unbonded contact, frictionless or with Coulomb friction: check points on ``a`` against surface ``b``.

    Parameters
    ----------
    a : ElasticBody
        The body that carries the check points: every node of ``surface_a``
        (vertices and, on a quadratic mesh, the facet mid-nodes).
    b : ElasticBody or obstacle
        The target: the straight segments between consecutive nodes of
        ``surface_b`` (two per facet on a quadratic mesh), or a rigid obstacle.
    surface_a, surface_b : str or array of int, optional
        Boundary names (``mesh.with_boundaries``) or facet indices; ``None``
        means the whole boundary. A partial ``surface_b`` is open
        (:attr:`open_target`): contact through ``b``'s other facets is not
        seen, and a check point behind the surface at the start of a step,
        deeper than it can have come through it, gets no row (a
        :class:`~skfem_contact.errors.SurfaceWarning`). Give the whole boundary
        where the bodies can turn.
    name : str, optional
    geometry : {"undeformed", "deformed"}
        Between two elastic bodies, where the gap rows are built: on the
        undeformed surfaces placed rigidly at ``t_i`` (the paper's choice;
        exact for translating straight faces and angular momentum), or on the
        deformed surfaces, whose gap ``G0 + D V`` is the true gap at ``t_i``.
        For curved surfaces pressed together the undeformed surfaces overlap
        by the compression and their normals tilt: the energy then rises during
        contact by about the compression over the radius (two balls, v0 = 0.3:
        +0.21 %), which the deformed rows remove (0.00 %).
    passes : {1, 2}, optional
        Between two elastic bodies, ``2`` (the default) checks both ways: ``a``'s
        nodes against ``b``'s surface and ``b``'s against ``a``'s, so that the two
        bodies are treated alike and neither's nodes sink into the other unseen
        (one pass let a coarse disk's target, a finer ellipse, sink 0.038 h into
        it while ``res.penetration`` read 8e-10 h). The second pass keeps only the
        rows that the first does not hold (:func:`second_pass`): a node of ``b``
        meeting a node of ``a``, and one where the two surfaces conform (``b``
        straight there, ``a``'s segment parallel to it as meshed), are dropped,
        so flat faces pressed together get exactly the paper's one-pass rows.
        ``1`` is the paper's one pass. Against an obstacle there is one pass (it
        has no check points).

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.model.meshes import bar
    >>> steel = sc.Material(E=0.206e12, nu=0.0, rho=0.785e4)
    >>> b1 = sc.ElasticBody(bar(0.08, 0.01, 4), steel, model="plane_stress", thickness=0.02)
    >>> b2 = sc.ElasticBody(bar(0.16, 0.01, 8, origin=(0.08, 0.0)), steel,
    ...                     model="plane_stress", thickness=0.02)
    >>> c = sc.Contact(b1, b2, surface_a="right", surface_b="left")
    >>> c.check_vertices.size, c.reverse.check_vertices.size
    (2, 2)
    """

    def __init__(self, a, b, surface_a=None, surface_b=None, name=None, geometry="deformed",
                 passes=None, friction=0.0):
        #: ``passes`` was left to its default (a scene that also lists ``Contact(b, a)`` on
        #: the same surfaces then runs one pass of each: see :class:`~skfem_contact.Scene`)
        self.passes_default = passes is None
        if passes is None:          # both ways between elastic bodies: they are treated alike
            passes = 2 if isinstance(b, ElasticBody) else 1
        if passes not in (1, 2) or isinstance(passes, bool):
            raise ValueError(f"passes must be 1 or 2, got {passes!r}")
        if isinstance(friction, bool) or not isinstance(friction, numbers.Real) \
                or not np.isfinite(friction) or friction < 0:
            raise ValueError(f"friction must be a finite number >= 0 (Coulomb's mu), got {friction!r}")
        #: Coulomb's friction coefficient; 0 is frictionless, with no tangential unknowns
        self.friction = float(friction)
        if not isinstance(a, ElasticBody):
            raise ValueError(f"a must be an ElasticBody (it carries the check points), got {type(a)}")
        if a is b:
            raise ValueError("b must differ from a (self-contact is not supported)")
        #: the bodies' dimension: 3D contact is node-to-face (:mod:`.facets`)
        self.dim = a.kinematics.dim
        facets.check_dimension(a, b, None if self.passes_default else passes, friction)
        if geometry not in ("undeformed", "deformed"):
            raise ValueError(f"geometry must be 'undeformed' or 'deformed', got {geometry!r}")
        self.a, self.b, self.name, self.geometry = a, b, name, geometry
        self.facets_a = _off_axis(a, boundary_facets(a.mesh, surface_a, "surface_a"), surface_a,
                                  "surface_a")
        if self.dim == 3:            # node-to-face, both ways between elastic bodies
            facets.init_surfaces(self, surface_b)
            if passes == 2 and not self.elastic_target:
                raise ValueError("passes=2 needs an elastic body b (an obstacle has no check "
                                 "points)")
            self.passes = passes
            self.reverse = Contact(b, a, surface_b, surface_a, geometry=geometry, passes=1) \
                if self.passes == 2 else None
            return
        # every surface node is a check point: the vertices and, on P2/Q2, the mid-nodes
        self.check_segments, self.check_segment_normals = surface_polyline(a, self.facets_a)
        self.check_vertices = np.unique(self.check_segments)
        self.check_normals = node_normals(self.check_segments, self.check_segment_normals,
                                          self.check_vertices)
        #: (2, n) the neighbours of each check point along ``surface_a`` (indices into
        #: ``check_vertices``; -1 for none, see :func:`surface_neighbours`)
        self.check_neighbours = surface_neighbours(self.check_segments, self.check_vertices)
        self.elastic_target = isinstance(b, ElasticBody)
        if self.elastic_target:
            self.facets_b = _off_axis(b, boundary_facets(b.mesh, surface_b, "surface_b"),
                                      surface_b, "surface_b")
            self.segments, self.segment_normals = surface_polyline(b, self.facets_b)
            self.segment_vertices = np.unique(self.segments)
        elif not hasattr(b, "rows"):
            raise ValueError(f"b must be an ElasticBody or a rigid obstacle, got {type(b)}")
        elif surface_b is not None:
            raise ValueError("surface_b is only meaningful when b is an elastic body")
        if passes == 2 and not self.elastic_target:
            raise ValueError("passes=2 needs an elastic body b (an obstacle has no check points)")
        self.passes = passes if self.elastic_target else 1
        #: the second pass, ``b``'s nodes against ``a``'s surface (``passes=2``), or None
        self.reverse = Contact(b, a, surface_b, surface_a, geometry=geometry, passes=1) \
            if self.elastic_target and passes == 2 else None

    # What the rows of every step read of the reference surfaces, kept (the bodies are
    # frozen once a run takes them; a cached property is left out of the scene's hash).
    @cached_property
    def _check_r0(self):
        """(2, m) reference positions of the check points, m."""
        return self.a.r0[:, self.check_vertices]

    @cached_property
    def _segment_r0(self):
        """(2, 2 s) reference positions of the segments' start nodes, then of their end nodes, m."""
        return self.b.r0[:, self.segments.ravel()]

    @cached_property
    def _target_r0(self):
        """(2, n) reference positions of the target surface's nodes (the broad phase's box), m."""
        return self.b.r0[:, self.segment_vertices]

    @cached_property
    def _boxes(self):
        """``((lo, hi), (lo, hi))``: the boxes of ``_check_r0`` and ``_target_r0``, m."""
        return tuple((r.min(axis=1), r.max(axis=1)) for r in (self._check_r0, self._target_r0))

    @cached_property
    def _meshed_line(self):
        """``(t, r_a, r_b)``: the unit direction of ``b``'s first segment as meshed, and the
        offsets along it of ``a``'s check points (sorted) and of ``b``'s surface nodes from
        their bodies' centres, m (:func:`on_nodes`)."""
        r = self._segment_r0
        t = r[:, self.segments.shape[1]] - r[:, 0]
        t = t / max(float(np.sqrt(t @ t)), 1e-300)
        return t, np.sort(t @ self._check_r0), t @ self.b.r0[:, self.reverse.check_vertices]

    @cached_property
    def shortest_edge(self):
        """The shortest edge of ``a``'s surface as meshed (the first two nodes of each
        segment or facet), m: the scale of :func:`on_nodes` and of the unseen penetration
        of the second pass (``b``'s nodes against it); 0.0 without a second pass."""
        if self.reverse is None:
            return 0.0
        r = self.a.r0[:, self.reverse.segments[:2]]
        return float(np.sqrt(((r[:, 1] - r[:, 0]) ** 2).sum(axis=0)).min())

    @cached_property
    def _topology(self):
        """The segments' ends numbered 0.. (see :func:`_end_topology`)."""
        return _end_topology(self.segments)

    @cached_property
    def open_target(self):
        """Whether the target surface has an open end (a partial boundary of ``b``).

        A point can come behind such a surface through ``b``'s facets that are not
        in it; behind a closed surface it is inside ``b``.
        """
        return self.elastic_target and not bool(self._topology[2].all())

    @cached_property
    def _flat_pairing(self):
        """What :func:`second_pass_void` reads of the two surfaces as meshed, or None where
        some row of the second pass can survive whatever the pose.

        None unless every node of ``b`` conforms with every segment of ``a`` (the
        rule's own :func:`_skew`, on every pairing: flat faces pressed together).
        Else ``(delta, aligned, diameter, chord, rmax, ends)``, in ``b``'s frame: how
        far ``b``'s nodes lie off one line (m); whether they share one coordinate
        exactly (a face along an axis: 0 off it, placed unturned, to the last bit);
        the diameter of their box, the shortest chord of a node's two neighbours (inf
        without one) and their largest coordinate, m; and the ends of ``a``'s segments
        as positions in ``check_vertices``.
        """
        back = self.reverse
        if back is None or not back._all_conform:
            return None
        r = self.b.r0[:, back.check_vertices]
        diameter = float(np.sqrt(((r.max(axis=1) - r.min(axis=1)) ** 2).sum()))
        aligned = bool((r[0] == r[0, 0]).all() or (r[1] == r[1, 0]).all())
        delta = 0.0
        if not aligned:     # the distance from the line of b's first segment, and its round-off
            i0, i1 = np.searchsorted(back.check_vertices, back.check_segments[:, 0])
            t = (r[:, i1] - r[:, i0]) / np.sqrt(((r[:, i1] - r[:, i0]) ** 2).sum())
            w = r - r[:, [i0]]
            delta = float(np.abs(w[0] * t[1] - w[1] * t[0]).max()) + 4.0 * _U * diameter
        prev, nxt = back.check_neighbours
        inner = (prev >= 0) & (nxt >= 0)
        chord = float(np.sqrt(((r[:, nxt[inner]] - r[:, prev[inner]]) ** 2).sum(axis=0)).min()) \
            if inner.any() else np.inf
        ends = np.searchsorted(self.check_vertices, back.segments)
        return delta, aligned, diameter, chord, float(np.abs(r).max()), ends

    @cached_property
    def _angle_table(self):
        """:func:`_angle` of every (check point, segment) pairing, (m, s), where there are at
        most ``DENSE_PAIRS`` of them (as meshed: it never changes); None above."""
        m, s = self.check_vertices.size, self.segments.shape[1] if self.elastic_target else 0
        if not s or m * s > DENSE_PAIRS:
            return None
        j, k = _all_pairs(m, s)
        return _angle(self, j, self.segments[:, k]).reshape(m, s)

    @cached_property
    def _all_conform(self):
        """Whether every check point's surface conforms, as meshed, with every target segment
        (flat faces pressed together): then the bodies' turn does not enter :meth:`_skew_of`."""
        table = self._angle_table
        if table is not None:
            return bool((np.abs(np.sin(table)) <= CONFORM).all())
        nq, nk = self.check_vertices.size, self.segments.shape[1] if self.elastic_target else 0
        if not nk:
            return False
        # in pieces of about 2^16 pairings: a large curved pair fails on its first piece
        for piece in np.array_split(np.arange(nq), min(nq, max(1, nq * nk // 65536))):
            if not (_skew(self, np.repeat(piece, nk), np.tile(self.segments, piece.size))
                    <= CONFORM).all():
                return False
        return True

    def _skew_of(self, rows, seg, turn=0.0):
        """:func:`_skew` of check points ``rows`` against segments ``seg`` (the kept table's),
        as meshed; with the bodies turned apart by ``turn`` (rad), the larger of that and
        the turned sine, unless every pairing conforms as meshed (:attr:`_all_conform`).

        Two flat faces conform whatever their turn: judged turned, an off-centre block's
        turn of 2e-3 rad switched rows on mid-contact, each 4e-10 m inside, and their
        push-out gained 3.5 %. Two curved surfaces that conform here and there as meshed
        (two disks from one mesh, whose facing facets are parallel) do not once one has
        turned: judged as meshed, a spun disk's nodes lost their rows while facing the
        other turned 0.15 rad away, entered it by 9e-3 h and gained 1 %."""
        table = self._angle_table
        phi = _angle(self, rows, self.segments[:, seg]) if table is None else table[rows, seg]
        skew = np.abs(np.sin(phi))
        if turn == 0.0 or self._all_conform:
            return skew
        return np.maximum(skew, np.abs(np.sin(phi + turn)))

    def mirrors(self, other):
        """Whether ``other`` is this contact turned round: ``Contact(b, a)`` on the same surfaces."""
        return (isinstance(other, Contact) and self.elastic_target and other.elastic_target
                and other.a is self.b and other.b is self.a
                and np.array_equal(np.sort(other.facets_a), np.sort(self.facets_b))
                and np.array_equal(np.sort(other.facets_b), np.sort(self.facets_a)))

    def check_point(self, j):
        """``(body, vertex)`` of check point ``j`` of this contact's rows: ``a``'s first,
        then (two passes) ``b``'s, numbered after ``a``'s."""
        n = self.check_vertices.size
        if j < n:
            return self.a, int(self.check_vertices[j])
        return self.b, int(self.reverse.check_vertices[j - n])

    def __repr__(self):
        return f"Contact({self.a!r} -> {self.b!r}, {self.check_vertices.size} check points)"


@dataclass
class Rows:
    """Linearised gap rows of one contact at one pose.

    ``entries`` is a list of ``(body, vertices, weights, normals_body_frame,
    lever_arms)``; row ``j`` of entry ``e`` contributes
    ``weights[j] * normals[j] . v(vertices[j])`` to ``D_j V`` and
    ``weights[j] * n_j . alpha(lever[j]) U_G`` to ``D_G_j U_G``.
    """

    G0: np.ndarray          # (m,) gap of the rigidly placed undeformed surfaces, m
    normal: np.ndarray      # (m, 2) global unit normal
    entries: list
    check: np.ndarray       # (m,) index into Contact.check_vertices
    rate: np.ndarray = None  # (m,) known gap rate from a moving obstacle, m/s
    tangent_rate: np.ndarray = None  # (m,) the obstacle's velocity along tangent(normal), m/s
    bulge: np.ndarray = None  # (m,) how far the undeformed check point stands out toward the target, x chord
    check_ref: np.ndarray = None  # (m, 2) the check point on the undeformed surface placed rigidly, m
    foot_ref: np.ndarray = None   # (m, 2) the foot's material point, placed the same way, m
    facing: np.ndarray = None     # (m,) the check point's surface normal . the row's normal
    skew: np.ndarray = None       # (m,) sine of the angle, as meshed, between the target segment and
                                  # the check point's neighbours' chord (+inf at an open end);
                                  # in 3D 1 + cos of the angle between the check point's and the
                                  # target triangle's normals, and bulge the check point's bend
                                  # (see facets.second_pass_keep)

    def __post_init__(self):
        if self.rate is None:
            self.rate = np.zeros(self.G0.size)
        if self.tangent_rate is None:
            self.tangent_rate = np.zeros(self.G0.size)
        if self.bulge is None:
            self.bulge = np.full(self.G0.size, np.inf)

    def tangent(self):
        """The slip rows of these rows: the same points, along ``t = (-n_y, n_x)``.

        Row ``j`` measures the obstacle's (or target's) displacement along ``t_j``
        relative to check point ``j``; a positive tangential force pushes the check
        point along ``t_j`` (and the target the other way), as a positive normal
        force pushes it along ``n_j``. ``G0`` is zero: a slip is an increment.
        """
        entries = [(body, verts, w, perpendicular(nb), lever) for body, verts, w, nb, lever in self.entries]
        return Rows(G0=np.zeros(self.size), normal=perpendicular(self.normal), entries=entries,
                    check=self.check, rate=self.tangent_rate)

    @property
    def size(self):
        return self.G0.size


def perpendicular(n):
    """Rows ``n`` (m, 2) turned by +90 degrees: the tangents ``(-n_y, n_x)``."""
    n = np.asarray(n, dtype=float)
    return np.column_stack([-n[:, 1], n[:, 0]])


def _placed(body, pose, vertices, v=None):
    """Global positions and lever arms of ``vertices`` at ``pose = (X, theta)``.

    ``v`` (2, n_vertices), the deformation in the body frame, places the deformed
    vertices; without it the undeformed surface is placed rigidly.
    """
    X, theta = pose
    r = body.r0[:, vertices] if v is None else body.r0[:, vertices] + v[:, vertices]
    lever = rotation_of(theta) @ r
    return X[:, None] + lever, lever


def _norms(x):
    """Column norms of ``x`` (2, n): np.linalg.norm's sum, without its per-call checks
    (a fifth of a small contact's rows went into them)."""
    return np.sqrt((x * x).sum(axis=0))


def _dots(x, y):
    """Column dot products of ``x``, ``y`` (2, n): the sum einsum gave, without its parsing."""
    return (x * y).sum(axis=0)


def _segment_normals(A, B, reference):
    """Unit normals of segments ``A -> B``, oriented like ``reference`` (outward)."""
    t = B - A
    n = t[::-1] * _FLIP / _norms(t)      # (t_y, -t_x) / |t|
    return np.where((n * reference).sum(axis=0) < 0.0, -n, n)


_FLIP = np.array([[1.0], [-1.0]])


#: Above this many (check point, segment) pairs the narrow phase uses a KD-tree.
DENSE_PAIRS = 4096


def _candidate_pairs(P, A, B, radius):
    """``(j, k)``: every (check point, segment) pair, or those within ``radius``."""
    m, s = P.shape[1], A.shape[1]
    if radius is None or m * s <= DENSE_PAIRS:
        return _all_pairs(m, s)
    from scipy.spatial import cKDTree
    L = np.sqrt(((B - A) ** 2).sum(axis=0))
    pairs = cKDTree(P.T).sparse_distance_matrix(cKDTree((0.5 * (A + B)).T), radius + 0.5 * L.max(),
                                                output_type="ndarray")
    return pairs["i"].astype(int), pairs["j"].astype(int)


@lru_cache(maxsize=256)
def _all_pairs(m, s):
    """``(j, k)`` of every (check point, segment) pair, point-major; kept read-only, as a
    contact's sizes repeat every step."""
    j, k = np.divmod(np.arange(m * s), s)
    j.flags.writeable = k.flags.writeable = False
    return j, k


def _vertex_normals_of(ends, seg_normals, n_points):
    """(2, n_points) mean of the adjacent segments' normals at each segment end."""
    acc = np.zeros((2, n_points))
    for e in ends:
        np.add.at(acc, (slice(None), e), seg_normals)
    return acc / np.maximum(_norms(acc), 1e-300)


def _end_topology(ends, s=None):
    """``(ends, n, shared)``: segment ends numbered ``0..n-1`` (2, s), and per end whether
    two segments share it; ``ends`` None gives each end its own number."""
    ends = np.arange(2 * s).reshape(2, s) if ends is None else ends
    _, inv = np.unique(ends, return_inverse=True)
    inv = inv.reshape(ends.shape)
    n = int(inv.max()) + 1
    return inv, n, np.bincount(inv.ravel(), minlength=n) >= 2


def _closest_pairs(P, A, B, seg_normals, check_normals, tol, radius=None, ends=None,
                   reference=None, topology=None):
    """The closest point of each check point on the target polyline, with ties kept.

    Returns ``(j, k, xi, gap, normal)``, one entry per row: check point ``j``,
    segment ``k``, the foot's parameter ``xi`` on it, the signed gap ``G =
    n . (foot - P)`` and the unit normal ``n`` (2, rows).

    The gap is the signed distance to the polyline. Where the foot is a segment
    end (a point beyond the ends of both adjacent segments: outside a convex
    corner, inside a concave one) the distance is to that vertex, along the
    direction to it: measured along one adjacent segment's normal instead, a
    point approaching a vertex is seen late, or not at all (a vertex meeting a
    vertex got no row until it had penetrated), and the force is tilted. Where
    the direction is undefined (the point on the vertex, to ``tol`` of the
    segment length) the vertex normal, the mean of the adjacent segments', is
    used. Equally close candidates are narrowed to those whose normal most
    opposes the check point's (a corner on a face takes that face), and any
    that still tie all give rows: a point on a symmetry line keeps its symmetry.

    ``ends`` (2, s) numbers the segment ends so that shared vertices are
    recognised; without it each end is its own vertex. ``reference``, the
    undeformed ``(P, A, B)`` placed rigidly (or a function that returns it, called
    only where a foot passes an open end), decides what an open end covers: a
    point that the undeformed surface covers keeps its row along the end
    segment when the deformation carries it past the end (a Poisson expansion
    of the check body's face, say). ``topology``, :func:`_end_topology` of
    ``ends`` computed once (a contact keeps it), saves that work per call.
    """
    s = A.shape[1]
    ends, n_vert, shared = _end_topology(ends, s) if topology is None else topology
    j, k = _candidate_pairs(P, A, B, radius)
    t = B - A
    L2 = (t**2).sum(axis=0)
    Lmax = np.sqrt(L2.max())
    if s == 1 and (radius is None or P.shape[1] <= DENSE_PAIRS):
        # every point against the one segment, in order (_candidate_pairs took all pairs): its
        # columns broadcast (the same products as gathered), the normals copied (normalised
        # in place below)
        Pj, Ak, tk, L2k, chk_j = P, A, t, L2, check_normals
        n = np.repeat(seg_normals, j.size, axis=1)
    else:
        Pj, Ak, tk, L2k, chk_j = P[:, j], A[:, k], t[:, k], L2[k], check_normals[:, j]
        n = seg_normals[:, k]           # a copy (fancy indexing): normalised in place below
    xi_raw = _dots(Pj - Ak, tk) / L2k
    xi = np.minimum(np.maximum(xi_raw, 0.0), 1.0)       # np.clip, at a third of its cost
    diff = Ak + xi * tk - Pj            # foot - P
    gap = _dots(diff, n)
    # beyond a segment's end: the foot is the vertex, the normal the direction to it;
    # beyond an open end of the surface (a vertex of one segment) the surface stops
    beyond = (xi_raw < -tol) | (xi_raw > 1.0 + tol)
    any_beyond = beyond.any()
    # the vertex nearer each foot: read only where a foot is beyond an end, or for ties
    vert = np.where(xi_raw < 0.5, ends[0, k], ends[1, k]) if any_beyond else None
    if any_beyond:
        vn = _vertex_normals_of(ends, seg_normals, n_vert)[:, vert[beyond]]
        d = _norms(diff[:, beyond])
        sign = np.where(_dots(-diff[:, beyond], vn) < 0.0, -1.0, 1.0)
        on_vertex = d <= tol * np.sqrt(L2[k[beyond]])
        nb = np.where(on_vertex, vn, sign * -diff[:, beyond] / np.maximum(d, 1e-300))
        n[:, beyond] = nb
        gap[beyond] = _dots(diff[:, beyond], nb)
    dist = np.abs(gap)
    facing = _dots(chk_j, n)
    if s == 1:
        # one segment: each pair is its point's only candidate, so its best distance and
        # most opposing normal are its own (the tests below, without the scatters)
        keep = (dist <= dist + tol * Lmax) & (facing <= facing + tol)
    else:
        m = P.shape[1]
        best = np.full(m, np.inf)
        np.minimum.at(best, j, dist)
        tied = dist <= best[j] + tol * Lmax
        most = np.full(m, np.inf)
        np.minimum.at(most, j[tied], facing[tied])
        keep = tied & (facing <= most[j] + tol)
    # Ties with one foot (the two segments that end at a vertex) give one row, along
    # their mean normal: two near-parallel rows through one point make the LCP singular.
    at_vertex = beyond | (xi_raw <= tol) | (xi_raw >= 1.0 - tol)
    xi = np.where(at_vertex, np.where(xi_raw < 0.5, 0.0, 1.0), xi)
    idx = np.flatnonzero(keep)
    whole = False
    if s == 1 or (j[idx[1:]] > j[idx[:-1]]).all():
        # one kept candidate per point, in order (the common case): each its own group
        sel, whole = idx, idx.size == j.size
        if whole:           # every pair kept: the same quotients and sums, without gathers
            n /= np.maximum(_norms(n), 1e-300)
        else:
            n[:, sel] /= np.maximum(_norms(n[:, sel]), 1e-300)
    else:
        if vert is None:
            vert = np.where(xi_raw < 0.5, ends[0, k], ends[1, k])
        key = np.where(at_vertex, vert, -1 - k)
        # the pairs (j, key) as one integer, ordered as the pairs are (0 <= key + s < s + n_vert):
        # unique on it gives what unique over the stacked pairs gave, at a fraction of the cost
        _, first, group = np.unique(j[idx] * (s + n_vert) + (key[idx] + s), return_index=True,
                                    return_inverse=True)
        group = group.reshape(-1)
        mean = np.zeros((2, first.size))
        np.add.at(mean, (slice(None), group), n[:, idx])
        mean /= np.maximum(_norms(mean), 1e-300)
        order = np.argsort(first)
        sel = idx[first[order]]
        n[:, sel] = mean[:, order]
    if whole:
        gap = _dots(diff, n)
    else:
        gap[sel] = _dots(diff[:, sel], n[:, sel])
    if not any_beyond:              # every foot on its segment: no open end to decide
        if sel.size == j.size:      # every pair kept (one segment, say): no gather
            return j[sel], k[sel], xi, gap, n
        return j[sel], k[sel], xi[sel], gap[sel], n[:, sel]
    if not beyond[sel].any():
        return j[sel], k[sel], xi[sel], gap[sel], n[:, sel]
    # a point whose closest point is an open end lies beyond the surface: no row
    covered = np.zeros(sel.size, dtype=bool)
    if reference is not None:
        P0, A0, B0 = reference() if callable(reference) else reference
        js, ks = j[sel], k[sel]
        t0 = B0[:, ks] - A0[:, ks]
        xi0 = _dots(P0[:, js] - A0[:, ks], t0) / (t0**2).sum(axis=0)
        covered = beyond[sel] & ~shared[vert[sel]] & (xi0 >= -tol) & (xi0 <= 1.0 + tol)
        if covered.any():      # the end segment's line, through its end vertex
            c = sel[covered]
            n[:, c] = seg_normals[:, k[c]]
            gap[c] = _dots(diff[:, c], n[:, c])
    sel = sel[~beyond[sel] | shared[vert[sel]] | covered]
    return j[sel], k[sel], xi[sel], gap[sel], n[:, sel]


def _closest_segments(P, A, B, seg_normals, check_normals, tol, radius=None, ends=None):
    """Per point: one closest segment, its xi and signed gap, or -1 where there is none."""
    j, k, xi, gap, _ = _closest_pairs(P, A, B, seg_normals, check_normals, tol, radius, ends)
    m = P.shape[1]
    seg, xis, gaps = -np.ones(m, dtype=int), np.zeros(m), np.full(m, -np.inf)
    seg[j[::-1]], xis[j[::-1]], gaps[j[::-1]] = k[::-1], xi[::-1], gap[::-1]   # the first per point
    return seg, xis, gaps


def elastic_rows(contact, pose_a, pose_b, v_a=None, v_b=None, tol=1e-9, reach=None,
                 measures=True):
    """Rows of a contact between two elastic bodies at the given poses.

    With the deformations ``v_a``, ``v_b`` the closest points, normals and
    levers are those of the deformed surfaces, and ``G0`` is their gap. With
    ``reach`` (m), large surfaces only pair check points with segments within
    twice the longest segment plus ``reach`` (see :func:`_closest_segments`).
    ``measures``: what :func:`second_pass` reads of the rows beside them: True,
    all (a second pass's ``bulge``, ``skew`` and ``check_ref``, and the feet
    ``foot_ref``); ``"feet"``, the feet alone (the first of two passes); False,
    none (a contact of one pass). They change no row.
    """
    if contact.dim == 3:
        G0, n, entries, check, ref = facets.facet_rows(contact, pose_a, pose_b, v_a, v_b, tol,
                                                       reach)
        return Rows(G0=G0, normal=n, entries=entries, check=check, **ref)
    a, b = contact.a, contact.b
    (Xa, theta_a), (Xb, theta_b) = pose_a, pose_b
    Ra, Rb = rotation_of(theta_a), rotation_of(theta_b)
    # as _placed, with the reference positions kept and both segment ends in one product
    r_a, r_b = contact._check_r0, contact._segment_r0
    # a body that does not turn (theta 0.0) takes the contact's constant reference arrays
    # as placed: I x adds to each (finite) component 0 times the other, the same numbers
    still_a = isinstance(theta_a, float) and theta_a == 0.0
    still_b = isinstance(theta_b, float) and theta_b == 0.0
    lever_a = Ra @ (r_a + v_a[:, contact.check_vertices]) if v_a is not None else \
        r_a if still_a else Ra @ r_a
    P = Xa[:, None] + lever_a
    AB = Xb[:, None] + (Rb @ (r_b + v_b[:, contact.segments.ravel()]) if v_b is not None else
                        r_b if still_b else Rb @ r_b)
    s = contact.segments.shape[1]
    A, B = AB[:, :s], AB[:, s:]
    seg_n = _segment_normals(A, B, contact.segment_normals if still_b else
                             Rb @ contact.segment_normals)
    chk_n = contact.check_normals if still_a else Ra @ contact.check_normals
    # the radius only matters where the pairs are not all taken (see _candidate_pairs)
    radius = None if reach is None or P.shape[1] * s <= DENSE_PAIRS else \
        reach + 2.0 * np.sqrt(((B - A) ** 2).sum(axis=0)).max()
    reference = target_ref = None
    if v_a is not None or v_b is not None:
        def target_ref():       # b's undeformed segment ends, placed rigidly
            AB0 = Xb[:, None] + Rb @ r_b
            return AB0[:, :s], AB0[:, s:]

        def reference():        # placed only if a foot passes an open end
            return (Xa[:, None] + Ra @ r_a,) + target_ref()
    keep, seg, xi, gap, n = _closest_pairs(P, A, B, seg_n, chk_n, tol, radius, contact.segments,
                                           reference, contact._topology)
    n = n.T
    n_a = n @ Ra                                     # rows: R_a^T n
    n_b = n @ Rb
    ends = contact.segments[:, seg]
    As = A[:, seg]
    foot = As + xi * (B[:, seg] - As)
    lever_b = foot - Xb[:, None]
    m = keep.size
    entries = [(a, contact.check_vertices[keep], np.full(m, -1.0), n_a, lever_a[:, keep].T),
               (b, ends[0], 1.0 - xi, n_b, lever_b.T),
               (b, ends[1], xi, n_b, lever_b.T)]
    rows = Rows(G0=gap, normal=n, entries=entries, check=keep)
    if not measures:
        return rows
    # the undeformed surfaces, placed rigidly, decide what the second pass leaves out:
    # a property of the meshes and poses, which the strain does not switch on and off
    A0, B0 = (A, B) if target_ref is None else target_ref()
    A0s = A0[:, seg]
    rows.foot_ref = (A0s + xi * (B0[:, seg] - A0s)).T
    if measures == "feet":
        return rows
    P0 = P if reference is None else Xa[:, None] + Ra @ r_a
    rows.facing = (chk_n[:, keep].T * n).sum(axis=1)
    rows.bulge = _bulge(P0, contact.check_neighbours, keep, n)
    rows.check_ref = P0[:, keep].T
    rows.skew = contact._skew_of(keep, seg, float(theta_b) - float(theta_a))
    return rows


def _angle(contact, rows, ends):
    """Per row: the angle (rad) from the check point's surface there (the chord of its two
    neighbours, or its one segment at an open end) to its target segment, each in its
    own body's mesh coordinates (as meshed: neither the strain nor a turn changes it);
    nan without a neighbour. ``|sin|`` of it is the skew (:func:`_skew`)."""
    prev, nxt = contact.check_neighbours[:, rows]
    cv = contact.check_vertices
    first = np.where(nxt >= 0, prev, -1)              # open end: from the point itself
    lo = np.where(first >= 0, cv[np.maximum(first, 0)], cv[rows])
    hi = cv[np.maximum(np.where(nxt >= 0, nxt, prev), 0)]
    out = np.full(rows.size, np.nan)
    ok = (prev >= 0) | (nxt >= 0)
    pa, pb = contact.a.mesh.p, contact.b.mesh.p
    c = pa[:, hi[ok]] - pa[:, lo[ok]]
    d = pb[:, ends[1, ok]] - pb[:, ends[0, ok]]
    out[ok] = np.arctan2(c[0] * d[1] - c[1] * d[0], c[0] * d[0] + c[1] * d[1])
    return out


def _skew(contact, rows, ends):
    """Per row: the sine of the angle between its target segment and the check point's
    surface there, as meshed (:func:`_angle`); +inf without a neighbour."""
    phi = _angle(contact, rows, ends)
    return np.where(np.isnan(phi), np.inf, np.abs(np.sin(phi)))


def _bulge(P, neighbours, rows, n):
    """Per row: how far its check point stands out of the chord of its two neighbours
    toward the target (along ``-n``), over the chord's length (``P``: the undeformed
    check points placed rigidly).

    Zero on a straight surface, negative in a hollow; zero at an open end of the
    surface (one neighbour), which is no hollow.
    """
    prev, nxt = neighbours[:, rows]
    out = np.zeros(rows.size)
    ok = (prev >= 0) & (nxt >= 0)
    Pp, Pn, Pj = P[:, prev[ok]], P[:, nxt[ok]], P[:, rows[ok]]
    c = Pn - Pp
    L2 = (c**2).sum(axis=0)
    w = Pj - Pp - c * (np.einsum("kp,kp->p", Pj - Pp, c) / L2)      # chord -> point
    out[ok] = -np.einsum("kp,pk->p", w, n[ok]) / np.sqrt(L2)
    return out


def select_rows(rows, keep):
    """The rows ``keep`` (a mask or indices) of ``rows``."""
    entries = [(body, v[keep], np.broadcast_to(w, v.shape)[keep], nb[keep], lever[keep])
               for body, v, w, nb, lever in rows.entries]
    return Rows(G0=rows.G0[keep], normal=rows.normal[keep], entries=entries, check=rows.check[keep],
                rate=rows.rate[keep], tangent_rate=rows.tangent_rate[keep], bulge=rows.bulge[keep],
                check_ref=None if rows.check_ref is None else rows.check_ref[keep],
                foot_ref=None if rows.foot_ref is None else rows.foot_ref[keep],
                skew=None if rows.skew is None else rows.skew[keep],
                facing=None if rows.facing is None else rows.facing[keep])


def _foot_vertex(rows, tol):
    """Per row of :func:`elastic_rows`: the target vertex its closest point sits on, or -1."""
    (_, ends0, w0, _, _), (_, ends1, xi, _, _) = rows.entries[1], rows.entries[2]
    out = np.full(rows.size, -1)
    out[xi <= tol] = ends0[xi <= tol]
    out[xi >= 1.0 - tol] = ends1[xi >= 1.0 - tol]
    return out


#: A node of ``b`` standing out of the line through the first pass's feet by at most this
#: fraction of their distance, on the undeformed surfaces, is on a straight stretch.
FLAT = 1e-9
#: A second-pass row whose normal is within this cosine of tangent to ``b``'s surface
#: at its node is a corner of ``a`` passing over ``b`` (:func:`second_pass`).
GRAZE = 0.2
#: ``b``'s surface at a node and the segment of ``a`` it faces conform where, as meshed,
#: the sine of the angle between them is at most this.
CONFORM = 1e-3


def second_pass(first, second, tol=1e-9, flat=FLAT):
    """The rows of the second pass that the first does not already hold.

    Two kinds are dropped:

    - where a node of ``a`` and a node of ``b`` meet (each's closest point on
      the other surface within ``tol`` of a segment's length of the other
      node) along opposed normals (:func:`_node_on_node_twice`), the two passes
      pose one constraint twice: the LCP's rows are then equal to round-off
      (condition numbers of 1e16 were seen), and the split between them is set
      by round-off. Along normals a corner's angle apart (a corner of ``b`` in a
      hollow of ``a``) they are two constraints, and both are kept;
    - ``b``'s node ``Q`` where the surfaces conform: ``b`` runs straight through
      ``Q`` (out of its neighbours' chord by at most ``flat`` of it, see
      :func:`_bulge`) and through the first pass's feet ``F1``, ``F2`` of the
      two ends of the segment of ``a`` that ``Q`` faces (``Q`` out of the line
      ``F1 F2`` by at most ``flat`` of ``|F1 F2|``, see :func:`_sink`; a foot
      on ``Q`` puts any ``Q`` on that line, hence both), and that segment is
      parallel to ``b`` there as meshed (to ``CONFORM``, see :func:`_skew`) and,
      between surfaces that do not conform at every pairing as meshed, also as
      the bodies stand turned apart (:meth:`Contact._skew_of`).
      The first pass keeps the segment's ends out of ``b``'s line, so the
      segment stays out of it. Posed anyway, such a row is nearly a
      combination of the first pass's rows where the strain slides the nodes
      apart, and the LCP answers it less exactly (flat blocks at a 1e6
      stiffness contrast: QP and Lemke 1.07e-6 apart, +0.2 % energy).

    A third kind: ``b``'s node on a straight stretch (``bulge`` within ``flat``) whose row
    is tangent to ``b`` there (its normal within :data:`GRAZE` in cosine of ``b``'s
    surface): ``a``'s corner passing over ``b``'s surface, which the first pass holds.
    Posed, a slab node just ahead of a sliding block's corner faced the block's front
    face, and its force, turned along the slab, snagged the block (a new user's trial).

    Both are decided on the undeformed surfaces, placed rigidly at ``t_i`` or
    as meshed: properties of the meshes and poses. Decided on the deformed
    surfaces, the strain switched rows on and off from step to step, and a row
    switched back on found its node already inside (a block landing on a
    block gained 6.4 %); decided on the placed angle, the turn of an
    off-centre block switched rows on mid-contact (+0.54 %).

    Every other node keeps its row: a node of a curved ``b``, bulging (a
    convex ``b`` against a coarser ``a``) or in a hollow (a ring's inner
    surface round a disk), and
    one of a straight ``b`` that a curved ``a`` faces (a beam bent under a
    disk: without them the disk's nodes entered it by 6e-6 h at CFL 1). In a
    hollow, and where the strain bends a straight ``b`` into one, the first
    pass is not enough: each of its rows follows one segment at ``t_i``, and
    ``a``'s nodes pass the hollow's vertex across the other (a disk in a ring
    gained 0.58 % on the first pass alone).
    """
    if first.size == 0 or second.size == 0:
        return second
    if first.normal.shape[1] == 3:          # node-to-face: the 3D rules
        keep = facets.second_pass_keep(first, second, tol)
        return second if keep.all() else select_rows(second, keep)
    keep = np.ones(second.size, dtype=bool)
    keep[_node_on_node_twice(first, second, tol)] = False
    # straight at Q itself and through the feet: a foot on Q makes any Q look straight
    straight = (np.abs(_sink(first, second)) <= flat) & (np.abs(second.bulge) <= flat)
    conforming = np.full(second.size, False) if second.skew is None else second.skew <= CONFORM
    keep &= ~(straight & conforming)
    # a node of a straight b whose row is tangent to b there: a's corner passing over b's
    # surface, which the first pass holds; posed, its force turns along b (a snag)
    if second.facing is not None:
        keep &= ~((np.abs(second.facing) <= GRAZE) & (np.abs(second.bulge) <= flat))
    return second if keep.all() else select_rows(second, keep)


def _node_on_node_twice(first, second, tol=1e-9):
    """Rows of the second pass where a node of ``a`` and a node of ``b`` meet (each one's
    foot on the other node, to ``tol`` in its weight) and the first pass's row of the
    pair poses the same constraint: its normal opposes the second's, to :data:`CONFORM`
    in sine (flat faces meshed node to node, or two nodes apart on the line between them).

    Where the normals differ the two rows are two constraints: a convex corner of ``b``
    pressed into a hollow of ``a`` (a soft disk wrapped round a stiffer one, their facets
    laid on each other) is held by ``a``'s two facets, and the first pass's row of the
    pair follows one line alone (of ``b``'s facet on ``a``'s). Dropped, ``b``'s node slid
    along that line across ``a``'s other facet (spun P2 disks: 1.1e-4 m, 6e-3 h, in one
    step). Conforming flat faces are dropped by the rule that follows (a foot on ``Q``)."""
    # (a's vertex, b's vertex) of each row as one integer: the passes' pairs compared at once
    span = int(max(first.entries[1][1].max(initial=0), second.entries[0][1].max(initial=0),
                   first.entries[2][1].max(initial=0))) + 2
    held = first.entries[0][1] * span + (_foot_vertex(first, tol) + 1)
    posed = _foot_vertex(second, tol) * span + (second.entries[0][1] + 1)
    order = np.argsort(held, kind="stable")
    at = order[np.minimum(np.searchsorted(held[order], posed), held.size - 1)]
    j = np.flatnonzero(held[at] == posed)
    n1, n2 = first.normal[at[j]], second.normal[j]
    opposed = (_cross(n1, n2) <= CONFORM) & ((n1 * n2).sum(axis=1) < 0.0)
    return j[opposed]


def _cross(n1, n2):
    """Per row: ``|n1 x n2|`` of rows of 2D unit vectors (m, 2), the sine of their angle."""
    return np.abs(n1[:, 0] * n2[:, 1] - n1[:, 1] * n2[:, 0])


def both_passes(first, second, tol=1e-9):
    """``(first, second)``: the first pass's rows and those of the second it does not hold.

    In 3D a node-on-node row the second pass drops is folded into the first's, along
    both passes' normals (:func:`facets.symmetric_node_on_node`); in 2D the first's
    rows are kept as they are."""
    if first.size and second.size and first.normal.shape[1] == 3:
        first = facets.symmetric_node_on_node(first, second, tol)
    return first, second_pass(first, second, tol)


#: unit round-off of a float
_U = np.finfo(float).eps / 2
#: :func:`second_pass_void` asks its round-off bound to be met this many times over
SPARE = 100.0


def second_pass_void(contact, first, pose_b, flat=FLAT):
    """Whether :func:`second_pass` drops every row of ``contact``'s second pass, decided
    from the first pass's rows ``first`` alone, without building the second's.

    True only where the rule must drop each of them as conforming: every node of
    ``b`` conforms with every segment of ``a`` and ``b``'s nodes lie on one line,
    as meshed (:attr:`Contact._flat_pairing`), and every node of ``a`` has a row
    in ``first``, so that any row of the second pass has its feet ``F1``, ``F2``
    on ``b``'s line (:func:`_sink`) and its node ``Q`` on that line too
    (:func:`_bulge`). Both measures are then round-off, and a bound on it must
    hold :data:`SPARE` times below ``flat``. Points within ``eta`` of one line,
    ``Q`` within the diameter ``D`` of ``b``'s nodes of ``F1``, over the
    shortest ``L`` of ``|F1 F2|`` and the chords, measure at most ``(eta (3 +
    2 D / L) + 8 u D) / L`` (``u`` the unit round-off): ``eta`` is the meshed
    ``delta`` plus the placing's ``8 u (|x_b| + 2 max|r0|)``, and 0 for a face
    along an axis placed unturned (every point's coordinate off it is then the
    same float). Otherwise False: the rows are built and judged.

    ``pose_b = (x_b, theta_b)``: ``b``'s position (m) and turn (rad) at ``first``'s pose.
    """
    if contact.dim == 3:            # the 3D second pass is built and judged (facets)
        return False
    kept = contact._flat_pairing
    if kept is None or first.size == 0:
        return False
    delta, aligned, diameter, chord, rmax, ends = kept
    n = contact.check_vertices.size
    if first.size == n and first.check[-1] == n - 1 and (first.check[1:] > first.check[:-1]).all():
        foot = first.foot_ref                        # one row per node of a, in order
    else:
        nodes, row = np.unique(first.check, return_index=True)
        if nodes.size < n:                           # a node of a without a row: kept rows
            return False
        foot = first.foot_ref[row]                   # per node of a, its first row's (as _sink)
    c = foot[ends[1]] - foot[ends[0]]
    L = min(float(np.sqrt((c * c).sum(axis=1).min())), chord)
    x_b, theta_b = pose_b
    eta = 0.0 if aligned and theta_b == 0.0 else \
        delta + 8.0 * _U * (float(np.abs(x_b).max()) + 2.0 * rmax)
    return SPARE * (eta * (3.0 * L + 2.0 * diameter) + 8.0 * _U * diameter * L) <= flat * L * L


def on_nodes(contact, pose_a, pose_b, tol=1e-9):
    """Whether every node of ``b``'s surface faces a check point of ``a`` along their line,
    to ``tol`` of ``a``'s shortest segment, both undeformed and placed rigidly at
    ``pose_a``, ``pose_b``: flat faces meshed node to node. Asked of a void second pass
    (:func:`second_pass_void`: every node of ``a`` held, the faces straight and
    parallel), whose nodes of ``b`` then stand on held nodes of ``a``; between them, the
    strain can bend ``b`` into ``a`` unseen (measured by the caller)."""
    (x_a, theta_a), (x_b, theta_b) = pose_a, pose_b
    t, r_p, r_q = contact._meshed_line
    if r_p.size < 2:
        return False
    if isinstance(theta_a, float) and theta_a == 0.0 and isinstance(theta_b, float) and \
            theta_b == 0.0:         # neither turns: the offsets along the line as meshed
        s_p, s_q = float(x_a @ t) + r_p, float(x_b @ t) + r_q
    else:
        t = rotation_of(theta_b) @ t
        s_p = np.sort(x_a @ t + (rotation_of(theta_a) @ contact._check_r0).T @ t)
        s_q = x_b @ t + (rotation_of(theta_b) @ contact.b.r0[:, contact.reverse.check_vertices]).T @ t
    i = np.clip(np.searchsorted(s_p, s_q), 1, s_p.size - 1)
    near = np.minimum(np.abs(s_q - s_p[i - 1]), np.abs(s_q - s_p[i]))
    return bool((near <= tol * contact.shortest_edge).all())

def _sink(first, second):
    """Per row of the second pass: how far its check point ``Q`` (a node of ``b``) stands
    out, toward ``a``, of the line through the first pass's feet ``F1``, ``F2`` (on
    ``b``) of the two ends of the segment of ``a`` it faces, over ``|F1 F2|``, on the
    undeformed surfaces placed rigidly; +inf where an end has no row in the first pass.

    The first pass keeps the segment's ends out of ``b`` at ``F1`` and ``F2``: where
    ``b`` runs straight through ``F1``, ``Q`` and ``F2`` (a sink of zero), the segment
    stays on ``a``'s side of ``b``'s line and ``Q`` out of ``a``.
    """
    out = np.full(second.size, np.inf)
    held, row = np.unique(first.entries[0][1], return_index=True)    # a's node -> its first row
    ends = [second.entries[1][1], second.entries[2][1]]
    ok = np.isin(ends[0], held) & np.isin(ends[1], held)
    if not ok.any() or first.foot_ref is None or second.check_ref is None:
        return out
    foot = first.foot_ref                       # feet on b (m, 2), placed undeformed
    F1, F2 = (foot[row[np.searchsorted(held, e[ok])]] for e in ends)
    Q = second.check_ref[ok]                    # b's check points, placed undeformed
    c = F2 - F1
    L2 = (c**2).sum(axis=1)
    s = np.einsum("pk,pk->p", Q - F1, c) / np.maximum(L2, 1e-300)
    w = Q - F1 - s[:, None] * c                 # the line F1 F2 -> Q
    sink = -np.einsum("pk,pk->p", w, second.normal[ok]) / np.sqrt(np.maximum(L2, 1e-300))
    out[ok] = np.where(L2 > 0.0, sink, np.inf)
    return out


def _off_axis(body, facets, given, argname):
    """``facets`` less those on the symmetry axis r = 0 of an axisymmetric ``body``.

    The axis is a line of symmetry, not a surface: a check point on it against
    another ball's axis facets found a zero gap along r, and two balls falling
    freely 2e-5 m apart pressed each other with 31 N (10^4 profile, the broad
    phase, which skipped the pair, disagreeing with ``search="all"``). The whole
    boundary (``None``) is taken without them; a surface given with them is
    refused.
    """
    if not body.kinematics.hoop or facets.size == 0:
        return facets
    p = body.mesh.p
    nodes = body.mesh.facets[:, facets]
    on = np.all(np.abs(p[0, nodes]) <= 1e-12 * np.abs(p).max(), axis=0)
    if not on.any():
        return facets
    if given is not None:
        raise ValueError(f"{argname}: {int(on.sum())} of its facets lie on the symmetry axis "
                         "r = 0 of an axisymmetric body, which is not a surface; give the "
                         "boundary without them")
    if on.all():
        raise ValueError(f"{argname}: the body's whole boundary lies on the axis r = 0")
    return facets[~on]


def auto_contacts(bodies, obstacles=(), friction=0.0):
    """Every contact a scene of ``bodies`` and rigid ``obstacles`` can need, on whole boundaries.

    In this order: for each pair ``i < j`` of bodies ``Contact(bodies[i],
    bodies[j])``, which checks both ways (the nodes of each
    against the other's surface, so that a vertex of neither side enters a
    facet of the other unseen); then for each body, ``Contact(body,
    obstacle)`` for each obstacle in turn. The broad phase makes the pairs
    that stay apart cost nothing but a KD-tree query.

    Parameters
    ----------
    bodies : sequence of ElasticBody
    obstacles : sequence of rigid obstacles (``RigidPlane``, ``RigidDisk``, ``ImplicitSurface``)
    friction : float
        Coulomb's coefficient of every contact made (see :class:`Contact`).

    Returns
    -------
    list of Contact

    Raises
    ------
    ValueError
        ``obstacles`` holding something that is not a rigid obstacle (an
        elastic body belongs in ``bodies``), or the same obstacle twice.

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.model.meshes import bar
    >>> mat = sc.Material(E=1e6, nu=0.3, rho=1e3)
    >>> a, b = (sc.ElasticBody(bar(1.0, 1.0, 1, 1, origin=(x, 0.0)), mat) for x in (0.0, 1.5))
    >>> [(c.a is a, c.b is a) for c in auto_contacts([a, b], [sc.RigidPlane()])]
    [(True, False), (True, False), (False, False)]
    """
    bodies, obstacles = list(bodies), list(obstacles)
    for k, o in enumerate(obstacles):
        if isinstance(o, ElasticBody) or not hasattr(o, "rows"):
            raise ValueError(f"obstacles[{k}]: expected a rigid obstacle (RigidPlane, RigidDisk, "
                             f"ImplicitSurface), got {type(o)}; elastic bodies go in bodies")
    if len({id(o) for o in obstacles}) != len(obstacles):
        raise ValueError("obstacles: the same obstacle is listed twice")
    out = []
    for i, a in enumerate(bodies):
        for b in bodies[i + 1:]:
            out.append(Contact(a, b, friction=friction))
    out += [Contact(a, o, friction=friction) for a in bodies for o in obstacles]
    return out
