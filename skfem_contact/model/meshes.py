"""Meshes for the contact examples: a bar and half disks (meridian sections of a sphere).

Lengths are in whatever unit the caller uses (the sphere examples use mm).
In every half disk ``x`` is the radial coordinate r >= 0 and ``y`` the axial
coordinate z, so the body is the meridian section of a sphere for an
axisymmetric analysis.  Half disks carry two named boundaries: ``"axis"``
(facets on r = 0) and ``"surface"`` (the curved boundary, every node of which
lies on the true circle).

Functions
---------
bar
    Structured rectangle of bilinear quads with "left", "right", "bottom", "top".
half_disk_paper
    The 72-element, 95-node quad mesh of the sphere of Huh & Kwak (1991), Fig. 5.
half_disk
    Half disk graded towards a contact point, all quads (or all triangles),
    made with scikit-fem's own refinement and smoothing.
quadratic
    The quadratic (P2 / 9-node Q2, 10-node tet / 27-node hex) mesh of a linear one, boundaries kept,
    mid-nodes of a curved boundary optionally moved onto its circle.
node_count_within
    Number of nodes of a named boundary within a distance of a point.
mesh_quality
    Worst angles, aspect ratio, scaled Jacobian and size ratio of a 2D mesh.
"""

from dataclasses import replace
from numbers import Integral, Real

import numpy as np
import skfem
from scipy.optimize import minimize

__all__ = ["bar", "half_disk", "half_disk_paper", "mesh_quality", "node_count_within", "quadratic"]

_PAPER_ROWS, _PAPER_LAYERS = 18, 4  # 19 x 5 = 95 nodes, 18 x 4 = 72 quads
_SMOOTHING_PASSES = 10
_FANS = (2, 3)  # apex angles 90 and 60 degrees: isotropic triangles at the surface


# --------------------------------------------------------------------- checks
def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, Real) or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def _count(name, value, minimum=1):
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _point(name, value):
    try:
        point = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        point = None
    if point is None or point.shape != (2,) or not np.all(np.isfinite(point)):
        raise ValueError(f"{name} must be a pair of finite numbers (x, y), got {value!r}")
    return point


# ------------------------------------------------------------------------ bar
def bar(length, height, nx, ny=1, origin=(0.0, 0.0)):
    """Structured mesh of bilinear quads on a rectangle.

    Parameters
    ----------
    length, height : float
        Side lengths along x and y (length unit of the caller), > 0.
    nx, ny : int
        Number of elements along x and y, >= 1.
    origin : (float, float)
        Lower-left corner ``(x0, y0)``; the mesh covers
        ``[x0, x0 + length] x [y0, y0 + height]``.

    Returns
    -------
    skfem.MeshQuad1
        ``nx * ny`` elements numbered counter-clockwise (positive Jacobians),
        ``(nx + 1) * (ny + 1)`` nodes, named boundaries ``"left"``,
        ``"right"``, ``"bottom"`` and ``"top"``.

    Raises
    ------
    ValueError
        If a size is not positive, a count is below 1 or ``origin`` is not a
        pair of finite numbers.

    Examples
    --------
    >>> from skfem_contact.model.meshes import bar
    >>> m = bar(0.08, 0.01, 4, origin=(0.08, 0.0))
    >>> m.t.shape[1], m.p.shape[1], len(m.boundaries["left"])
    (4, 10, 1)
    """
    length, height = _positive("length", length), _positive("height", height)
    nx, ny = _count("nx", nx), _count("ny", ny)
    x0, y0 = _point("origin", origin)
    x1, y1 = x0 + length, y0 + height
    grid = skfem.MeshQuad1.init_tensor(np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1))
    # init_tensor numbers its quads clockwise; reverse them so every Jacobian is positive
    mesh = skfem.MeshQuad1(grid.p, np.ascontiguousarray(grid.t[[0, 3, 2, 1]]))
    # A facet midpoint off a side is at least half an element away from it, so
    # a quarter element separates the sides robustly whatever the round-off.
    tx, ty = 0.25 * length / nx, 0.25 * height / ny
    return mesh.with_boundaries({
        "left": lambda x: np.abs(x[0] - x0) < tx,
        "right": lambda x: np.abs(x[0] - x1) < tx,
        "bottom": lambda x: np.abs(x[1] - y0) < ty,
        "top": lambda x: np.abs(x[1] - y1) < ty,
    })


# ------------------------------------------------------- half-disk utilities
def _with_half_disk_boundaries(mesh, center):
    # Axis nodes sit at r = 0 exactly, so any tolerance well below the
    # shortest facet tells the axis from the surface next to the poles.
    tol = 0.25 * np.min(np.linalg.norm(np.diff(mesh.p[:, mesh.facets], axis=1), axis=0))
    return mesh.with_boundaries({
        "axis": lambda x: x[0] - center[0] < tol,
        "surface": lambda x: x[0] - center[0] >= tol,
    })


def _snap_surface(mesh, center, radius):
    """Move every node of the "surface" facets radially onto the true circle."""
    nodes = np.unique(mesh.facets[:, mesh.boundaries["surface"]])
    p = mesh.p.copy()
    d = p[:, nodes] - center[:, None]
    p[:, nodes] = center[:, None] + radius * d / np.linalg.norm(d, axis=0)
    return replace(mesh, doflocs=p)


def _corner_dets(p, t):
    """Cross products e_next x e_prev at every corner, shape (corners, elements)."""
    nxt = p[:, np.roll(t, -1, axis=0)] - p[:, t]
    prv = p[:, np.roll(t, 1, axis=0)] - p[:, t]
    return nxt[0] * prv[1] - nxt[1] * prv[0], nxt, prv


def _condition_energy(p, t, delta):
    """Sum over quad corners of (|e1|^2 + |e2|^2) / (2 det) and its gradient.

    This condition number is 1 for a square corner and blows up as a corner
    degenerates; ``delta`` regularises det (Escobar et al. 2003) so the line
    search of the optimiser never meets an infinite value.
    """
    det, e1, e2 = _corner_dets(p, t)
    s = np.sqrt(det ** 2 + 4 * delta ** 2)
    h = 0.5 * (det + s)
    kappa = (np.sum(e1 ** 2, axis=0) + np.sum(e2 ** 2, axis=0)) / (2 * h)
    w = kappa / s  # d(kappa)/d(det) = -kappa / s
    g1 = e1 / h - w * np.array([e2[1], -e2[0]])
    g2 = e2 / h - w * np.array([-e1[1], e1[0]])
    grad = np.zeros_like(p)
    for dim in range(2):
        grad[dim] += np.bincount(np.roll(t, -1, axis=0).ravel(), g1[dim].ravel(), p.shape[1])
        grad[dim] += np.bincount(np.roll(t, 1, axis=0).ravel(), g2[dim].ravel(), p.shape[1])
        grad[dim] -= np.bincount(t.ravel(), (g1[dim] + g2[dim]).ravel(), p.shape[1])
    return kappa.sum(), grad


def _optimize_quads(p, t, free, iterations=200):
    """Move the ``free`` nodes of a quad mesh to minimise the corner condition numbers."""
    delta = 1e-8 * np.ptp(p, axis=1).max() ** 2

    def energy(x):
        q = p.copy()
        q[:, free] = x.reshape(2, -1)
        e, g = _condition_energy(q, t, delta)
        return e, g[:, free].ravel()

    res = minimize(energy, p[:, free].ravel(), jac=True, method="L-BFGS-B",
                   options={"maxiter": iterations})
    q = p.copy()
    q[:, free] = res.x.reshape(2, -1)
    # The regularised energy only penalises folds; keep the start if one slipped through.
    return q if _corner_dets(q, t)[0].min() > 0 else p


# ------------------------------------------------------------ paper mesh
def _paper_grid(rows, layers):
    """Unit half disk as one structured block (Coons patch), nodes ``(rows+1, layers+1, 2)``.

    Index i runs along the axis from the bottom pole to the top pole, j from
    the axis (j = 0) to the outer arc.  The block's four corners are the two
    poles and two points on the arc at +-phi; phi splits the 2 * layers + rows
    arc edges evenly so all surface facets subtend the same angle.
    """
    dtheta = np.pi / (rows + 2 * layers)
    phi = 0.5 * rows * dtheta
    u = np.linspace(0.0, 1.0, rows + 1)[:, None, None]
    v = np.linspace(0.0, 1.0, layers + 1)[None, :, None]

    def arc(theta):
        return np.stack([np.cos(theta), np.sin(theta)], axis=-1)

    axis = np.stack([0 * u[..., 0], 2 * u[..., 0] - 1], axis=-1)  # j = 0
    outer = arc(-phi + 2 * phi * u[..., 0])                        # j = layers
    low = arc(-np.pi / 2 + (np.pi / 2 - phi) * v[..., 0])          # i = 0
    high = arc(np.pi / 2 - (np.pi / 2 - phi) * v[..., 0])          # i = rows
    grid = ((1 - v) * axis + v * outer + (1 - u) * low + u * high
            - (1 - u) * (1 - v) * axis[0] - u * (1 - v) * axis[-1]
            - (1 - u) * v * outer[0] - u * v * outer[-1])
    # The Coons blend is exact on the edges only up to round-off: pin them,
    # the axis last since cos(-pi/2) = 6e-17 would put the poles off r = 0.
    grid[0], grid[-1], grid[:, -1], grid[:, 0] = low[0], high[0], outer[:, 0], axis[:, 0]
    return grid


def _grid_quads(rows, layers):
    """Counter-clockwise quads of a ``(rows+1) x (layers+1)`` node grid (i up, j outwards)."""
    idx = np.arange((rows + 1) * (layers + 1)).reshape(rows + 1, layers + 1)
    # i grows with y and j with x, so (i,j) -> (i,j+1) -> (i+1,j+1) -> (i+1,j) turns left.
    return np.array([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]]).reshape(4, -1)


def half_disk_paper(radius=5.0, center=(0.0, 0.0)):
    """The coarse quad mesh of the sphere of Huh & Kwak (1991), Fig. 5: 72 quads, 95 nodes.

    A half disk with 72 quads and 95 nodes has, by Euler's formula
    (V - E + F = 1 with 4F = 2E - B), B = 2(V - F - 1) = 44 boundary edges,
    and the only structured block with 72 cells and 44 boundary edges is
    18 x 4 (19 x 5 nodes).  An O-grid (inner block plus ring) cannot reach
    these counts.  The block here runs 18 cells along the axis and 4 cells
    out to the arc; its corners are the two poles and two points on the arc
    at +-62.3 degrees, the 26 surface facets all subtend pi/26 and the 18 axis
    facets are equal.  Interior nodes are placed by a Coons patch and then
    moved to minimise the corner condition numbers.

    Parameters
    ----------
    radius : float
        Sphere radius R (length unit of the caller), > 0.
    center : (float, float)
        Sphere centre (r, z); the axis is the line x = center[0].

    Returns
    -------
    skfem.MeshQuad1
        Half disk {x >= x_c, |p - c| <= R} with boundaries ``"axis"`` and
        ``"surface"``; every surface node lies on the circle.  The mesh is
        uniform: it is not graded towards the contact pole.  The two cells at
        the block's arc corners are nearly triangles (one angle of
        180 - 180/26 = 173.1 degrees); all Jacobians are positive.

    Examples
    --------
    >>> from skfem_contact.model.meshes import half_disk_paper
    >>> m = half_disk_paper()
    >>> m.t.shape[1], m.p.shape[1], len(m.boundaries["axis"]), len(m.boundaries["surface"])
    (72, 95, 18, 26)
    """
    radius = _positive("radius", radius)
    center = _point("center", center)
    rows, layers = _PAPER_ROWS, _PAPER_LAYERS
    p = _paper_grid(rows, layers).reshape(-1, 2).T
    t = _grid_quads(rows, layers)
    on_edge = np.zeros((rows + 1, layers + 1), dtype=bool)
    on_edge[[0, -1]] = on_edge[:, [0, -1]] = True
    # Optimised on the unit disk, so every radius gets the same (scaled) mesh.
    p = _optimize_quads(p, t, np.flatnonzero(~on_edge.ravel()))
    mesh = skfem.MeshQuad1(center[:, None] + radius * p, t)
    return _with_half_disk_boundaries(mesh, center)


# --------------------------------------------------------- graded half disk
def _sizing(h_contact, h_far, growth, zone, contact_point):
    """Target edge length h(p) = min(h_far, h_c + (growth - 1) * max(0, |p - p_c| - zone)).

    Moving one element (length h) outwards multiplies h by ``growth``.
    """
    def size(p):
        dist = np.linalg.norm(p - contact_point[:, None], axis=0)
        return np.minimum(h_far, h_contact + (growth - 1.0) * np.maximum(0.0, dist - zone))
    return size


def _fan(k):
    """The unit half disk {x >= 0, |p| <= 1} as ``k`` triangles around the centre (apex pi / k)."""
    theta = np.linspace(-np.pi / 2, np.pi / 2, k + 1)
    p = np.hstack([[[0.0], [0.0]], [np.cos(theta), np.sin(theta)]])
    p[0, [1, k + 1]] = 0.0  # cos(+-pi/2) = 6e-17 would put the poles off the axis
    return skfem.MeshTri1(p, np.array([np.zeros(k, dtype=int), np.arange(1, k + 1), np.arange(2, k + 2)]))


def _onto_circle(mesh):
    """Boundary nodes off the axis moved radially onto the unit circle.

    Refinement puts a new boundary node at a facet midpoint: on the axis that
    is x = 0 exactly, on the surface a chord midpoint, which goes out to the arc.
    """
    nodes = mesh.boundary_nodes()
    nodes = nodes[mesh.p[0, nodes] > 0]
    p = mesh.p.copy()
    p[:, nodes] /= np.linalg.norm(p[:, nodes], axis=0)
    return replace(mesh, doflocs=p)


def _fan_levels(h):
    """``(k, spacing)``: the largest surface spacing pi / (k 2^m) <= h of a fan of k = 2 or 3.

    Bisection only halves sizes, so the spacing at the contact is one of
    these; with both fans (2, 3, 4, 6, 8, 12, ... arcs) it is at most h and
    more than 2 h / 3.  Fans of more triangles would have finer steps, but
    their triangles are long in the radial direction (1.5 times the surface
    spacing at k = 5), and the sphere's contact force came out further from
    the converged one (two balls at h_contact = 0.06: +2.8 % against Hertz
    at k = 5, +2.4 % at k = 3, +2.0 % converged).
    """
    options = []
    for k in _FANS:
        m = max(0, int(np.ceil(np.log2(np.pi / (k * h)) - 1e-9)))
        options.append((np.pi / (k * 2 ** m), -k))
    spacing, k = max(options)
    return -k, spacing


def _graded_triangles(size, k):
    """The unit half-disk fan of ``k`` triangles, refined where a triangle is larger than ``size``.

    A triangle's size is its level's surface spacing, pi / k times the square
    root of its area relative to the fan's triangle (area quarters with each
    red refinement), so the sizes at the mesh's levels are compared with the
    target to a factor sqrt(2): a level is refined only where the next one is
    nearer the target.  New surface nodes go onto the circle after every pass.
    """
    mesh = _fan(k)
    fan_area = 0.5 * np.sin(np.pi / k)
    while True:
        area = 0.5 * np.abs(_corner_dets(mesh.p, mesh.t)[0][0])
        level = np.pi / k * np.sqrt(area / fan_area)
        marked = np.flatnonzero(level > np.sqrt(2) * size(mesh.p[:, mesh.t].mean(axis=1)))
        if marked.size == 0:
            return mesh
        mesh = _onto_circle(mesh.refined(marked))


def _smoothed(mesh, passes=_SMOOTHING_PASSES):
    """Laplacian smoothing (scikit-fem's) of the unit half disk, the axis nodes sliding along the axis.

    The surface nodes stay: bisection spaced them evenly along the arc, and
    the spacing at the contact is what the caller asked for.
    """
    bnd = mesh.boundary_nodes()
    axis = bnd[mesh.p[0, bnd] == 0]
    fixed = np.union1d(bnd[mesh.p[0, bnd] > 0], axis[np.abs(mesh.p[1, axis]) == 1])  # surface, poles
    for _ in range(passes):
        p = mesh.smoothed(fixed_nodes=fixed).p.copy()
        p[0, axis] = 0.0
        mesh = replace(mesh, doflocs=p)
    return mesh


def _pin_contact_node(mesh, target, where, contact_point):
    """Warp the unit half disk so that the node nearest ``target`` (of the same kind) lands on it.

    Angles and radii are mapped piecewise linearly, each fixing the axis, the
    centre and the circle, so axis nodes stay on the axis and surface nodes
    on the circle.  The node is less than an element away, so every element
    is stretched by a factor near 1 unless the target lies within a few
    elements of a pole or of the centre: that is refused.
    """
    bnd = mesh.boundary_nodes()
    if where == "surface":
        nodes = bnd[mesh.p[0, bnd] > 0]
    elif where == "axis":
        nodes = bnd[(mesh.p[0, bnd] == 0) & (np.sign(mesh.p[1, bnd]) == np.sign(target[1]))]
    else:
        nodes = mesh.interior_nodes()
    dist = np.linalg.norm(mesh.p[:, nodes] - target[:, None], axis=0)
    index = nodes[np.argmin(dist)]
    node = mesh.p[:, index]
    if dist.min() == 0.0:
        return mesh, index
    p = mesh.p
    r, th = np.linalg.norm(p, axis=0), np.arctan2(p[1], p[0])
    (r0, r1), (t0, t1) = np.linalg.norm([node, target], axis=1), np.arctan2([node[1], target[1]], [node[0], target[0]])
    stretch = [1.0]
    if where != "surface":      # a surface node keeps r = 1
        r = np.interp(r, [0.0, r0, 1.0], [0.0, r1, 1.0])
        stretch += [r1 / r0, (1 - r1) / (1 - r0)]
    if where != "axis":         # an axis node keeps its angle +-pi/2
        th = np.interp(th, [-np.pi / 2, t0, np.pi / 2], [-np.pi / 2, t1, np.pi / 2])
        stretch += [(t1 + np.pi / 2) / (t0 + np.pi / 2), (np.pi / 2 - t1) / (np.pi / 2 - t0)]
    if not 2 / 3 <= min(stretch) <= max(stretch) <= 3 / 2:
        raise ValueError(f"contact_point must be a pole, the centre or a few elements (h_contact) "
                         f"away from them (and from the boundary if inside), got {contact_point!r}")
    q = r * np.array([np.cos(th), np.sin(th)])
    q[0, p[0] == 0] = 0.0
    q[:, index] = target  # exactly, not to the round-off of the polar map
    return replace(mesh, doflocs=q), index


def _finish_half_disk(cls, p, t, center, radius):
    """Counter-clockwise mesh with "axis"/"surface" boundaries and its surface nodes on the circle."""
    t = t.copy()
    flip = _corner_dets(p, t)[0][0] < 0
    t[:, flip] = t[::-1, flip]
    # sort_t=False: skfem would otherwise sort each triangle's nodes and lose the orientation
    mesh = _with_half_disk_boundaries(cls(np.ascontiguousarray(p), np.ascontiguousarray(t),
                                          sort_t=False), center)
    mesh = _snap_surface(mesh, center, radius)
    if _corner_dets(mesh.p, mesh.t)[0].min() <= 0:
        raise RuntimeError("half_disk: an element degenerated; "
                           "try a slightly different h_contact or growth")
    return mesh


def _split_into_quads(mesh):
    """Three quads per triangle (vertex, edge midpoints, centroid); surface midpoints go onto the unit circle."""
    t, t2f = mesh.t, mesh.t2f
    nv, nf = mesh.p.shape[1], mesh.facets.shape[1]
    mid = mesh.p[:, mesh.facets].mean(axis=1)
    surf = mesh.boundary_facets()
    surf = surf[mid[0, surf] > 0]
    mid[:, surf] /= np.linalg.norm(mid[:, surf], axis=0)
    p = np.hstack([mesh.p, mid, mesh.p[:, t].mean(axis=1)])
    g = nv + nf + np.arange(t.shape[1])
    # skfem's triangle facets are ordered (0, 1), (1, 2), (0, 2)
    m01, m12, m20 = nv + t2f[0], nv + t2f[1], nv + t2f[2]
    quads = np.hstack([[t[0], m01, g, m20], [t[1], m12, g, m01], [t[2], m20, g, m12]])
    return skfem.MeshQuad1(p, quads, sort_t=False)


def _check_half_disk_args(radius, h_contact, h_far, growth, zone, kind, refine, center):
    radius = _positive("radius", radius)
    h_contact = _positive("h_contact", h_contact)
    h_far = radius / 6 if h_far is None else _positive("h_far", h_far)
    zone = 0.15 * radius if zone is None else zone
    if h_contact >= radius:
        raise ValueError(f"h_contact must be smaller than radius={radius}, got {h_contact!r}")
    if h_far < h_contact:
        raise ValueError(f"h_far must be >= h_contact={h_contact}, got {h_far!r}")
    if isinstance(growth, bool) or not isinstance(growth, Real) or not 1.0 <= growth <= 2.0:
        raise ValueError(f"growth must be a number in [1, 2], got {growth!r}")
    if isinstance(zone, bool) or not isinstance(zone, Real) or not 0 <= zone < np.inf:
        raise ValueError(f"zone must be a finite number >= 0, got {zone!r}")
    if kind not in ("quad", "tri"):
        raise ValueError(f"kind must be 'quad' or 'tri', got {kind!r}")
    return (radius, h_contact, h_far, float(growth), float(zone), _count("refine", refine, 0),
            _point("center", center))


def _contact_node(contact_point, center, radius):
    """``(point, where)``: the contact point on the unit half disk, snapped onto the boundary when
    within 1e-9 R of it; ``where`` is "surface", "axis" or "interior"."""
    if contact_point is None:
        return np.array([0.0, -1.0]), "axis"  # the bottom pole
    q = (_point("contact_point", contact_point) - center) / radius
    r, tol = np.linalg.norm(q), 1e-9
    if r > 1 + tol or q[0] < -tol:
        raise ValueError(f"contact_point must lie in the closed half disk, got {contact_point!r}")
    if r >= 1 - tol:
        q = q / r
        return (np.array([0.0, np.sign(q[1])]), "axis") if q[0] <= tol else (q, "surface")
    if q[0] <= tol:
        return np.array([0.0, q[1]]), "axis"
    return q, "interior"


def half_disk(radius=5.0, h_contact=0.03, h_far=None, contact_point=None, center=(0.0, 0.0),
              kind="quad", *, growth=1.2, zone=None, refine=0, order=1):
    """Half disk graded towards a contact point, for axisymmetric sphere impact.

    The target edge length is ``h_contact`` within ``zone`` of the contact
    point, then grows linearly with the distance (geometrically from layer to
    layer) up to ``h_far``.  The mesh is made with scikit-fem alone: a fan of
    k = 2 or 3 triangles around the centre is refined by bisection
    (``Mesh.refined(marked)``, red-green-blue) wherever a triangle is larger
    than the target, every new surface node is moved onto the circle after
    each pass, and the interior nodes are then smoothed (``Mesh.smoothed``),
    the axis nodes sliding along the axis.  For ``kind="quad"`` the
    triangulation is made at twice the size and every triangle is cut into
    three quads (vertex, two edge midpoints, centroid) before the smoothing.
    Surface nodes always lie on the true circle, those of refinements
    included, since a faceted sphere behaves like a cone in contact.

    Bisection halves sizes, so the element sizes come in levels a factor 2
    apart: the surface spacing at the contact is pi R / (k 2^m) for a fan
    of k = 2 or 3, the largest of these that is at most ``h_contact`` (so
    between 2/3 and 1 times it: 0.0205 for R = 5 and h_contact = 0.03),
    and elsewhere a level is kept wherever the target is within a factor
    sqrt(2) of it.  Neighbouring surface facets differ by a factor 1 or 2,
    neighbouring elements by about sqrt(2) in size.

    Parameters
    ----------
    radius : float
        Sphere radius R (length unit of the caller), > 0.
    h_contact : float
        Element edge length near the contact point, 0 < h_contact < R: the
        largest spacing of the surface nodes there, which is above 2/3 of it
        (quads cut from a triangle have edges of about h and 0.58 h).
    h_far : float, optional
        Largest element edge length (to a factor sqrt(2)), >= h_contact.
        Default R / 6.
    contact_point : (float, float), optional
        Centre of the refinement (absolute coordinates, not relative to
        ``center``), in the closed half disk.  Default the
        bottom pole ``center + (0, -R)``, where a sphere moving in -y first
        touches a plane.  It becomes a node (snapped exactly onto the circle
        or the axis when within 1e-9 R of it): the nearest node of its kind
        (surface, axis or interior) is moved onto it by a piecewise-linear
        map of the polar angle and radius that keeps the axis and the circle.
    center : (float, float)
        Sphere centre (r, z); the axis is the line x = center[0].
    kind : {"quad", "tri"}
        All bilinear quads (MeshQuad1) or all linear triangles (MeshTri1).
    growth : float, keyword-only
        One plus the slope of the target size, in [1, 2]; 1.2 by default:
        one triangle outwards multiplies the target by ``growth``, so a level
        is followed by the next, twice as large, after about
        log 2 / log growth (3.8) of its triangles.  Quads come three to a
        triangle of twice their size, so their size grows at half the slope.
    zone : float, keyword-only
        Radius of the uniformly fine disk around the contact point, >= 0.
        Default 0.15 R (2.9 x the Hertz radius a = 0.26 of the examples).
    refine : int, keyword-only
        Number of uniform refinements applied afterwards (each halves every
        element size and multiplies the element count by 4, keeping the
        grading; new surface nodes are projected onto the circle).  Use it for
        nested meshes in a convergence study; calling with h_contact = 0.06,
        0.03, 0.015 instead refines the contact region only.
    order : {1, 2}, keyword-only
        2 returns the quadratic mesh (``MeshQuad2`` or ``MeshTri2``, see
        :func:`quadratic`) with its surface mid-nodes on the circle: the
        surface nodes are then half ``h_contact`` apart.

    Returns
    -------
    skfem.MeshQuad1 or skfem.MeshTri1 (MeshQuad2, MeshTri2 for order=2)
        Boundaries ``"axis"`` (r = 0 exactly) and ``"surface"`` (every node
        on the circle), counter-clockwise elements.  The mesh is deterministic
        (no random numbers) and scales with R: the same call at 10^6 R gives
        10^6 times the nodes.  For R = 5 the default has 3621 quads with 13
        surface nodes within 0.26 of the pole (spacing 0.0205); the corner
        angles stay within about 32-143 degrees for quads and 25-107 for
        triangles (bisection at most halves the fans' smallest angle, 45
        degrees; see :func:`mesh_quality`).

    Raises
    ------
    ValueError
        For a non-positive size, h_far < h_contact, growth outside [1, 2],
        an unknown kind, a negative refine, a contact point outside the
        half disk or one off a pole and the centre but within a few
        elements of them, where pinning a node onto it would distort the
        elements by more than a factor 1.5.
    RuntimeError
        If an element came out degenerate (not seen in practice; the check
        guards the Jacobians the caller relies on).

    Examples
    --------
    >>> from skfem_contact.model.meshes import half_disk, node_count_within
    >>> m = half_disk(radius=5.0, h_contact=0.03)
    >>> 2000 <= m.t.shape[1] <= 5000
    True
    >>> node_count_within(m, "surface", (0.0, -5.0), 0.26) >= 8
    True
    """
    radius, h_contact, h_far, growth, zone, refine, center = _check_half_disk_args(
        radius, h_contact, h_far, growth, zone, kind, refine, center)
    if order not in (1, 2) or isinstance(order, bool):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    target, where = _contact_node(contact_point, center, radius)
    # Built on the unit half disk, so every radius gets the same (scaled) mesh;
    # quads come three to a triangle of twice their size.
    scale = (2.0 if kind == "quad" else 1.0) / radius
    k, spacing = _fan_levels(scale * h_contact)
    mesh = _graded_triangles(_sizing(spacing, scale * h_far, growth, zone / radius, target), k)
    if kind == "quad":
        mesh = _split_into_quads(mesh)
    mesh, node = _pin_contact_node(_smoothed(mesh), target, where, contact_point)
    p = center[:, None] + radius * mesh.p
    p[:, node] = contact_point if where == "interior" else center + radius * target
    mesh = _finish_half_disk(type(mesh), p, mesh.t, center, radius)
    for _ in range(refine):
        fine = mesh.refined()  # skfem re-sorts refined triangles, so re-orient them
        mesh = _finish_half_disk(type(mesh), fine.p, fine.t, center, radius)
    return mesh if order == 1 else quadratic(mesh, circle=("surface", center, radius))


def quadratic(mesh, circle=None):
    """The quadratic mesh of a linear one: ``MeshTri1 -> MeshTri2``, ``MeshQuad1 -> MeshQuad2``,
    ``MeshTet1 -> MeshTet2`` (10-node), ``MeshHex1 -> MeshHex2`` (27-node).

    scikit-fem's ``from_mesh`` adds a node at each edge midpoint (and, for
    quads and hexahedra, at each face and element centre) but drops the named
    boundaries; they are kept here (the facets are the same).

    Parameters
    ----------
    mesh : skfem.MeshTri1, MeshQuad1, MeshTet1 or MeshHex1
    circle : (boundary, center, radius), optional
        2D only: move the mid-nodes of that named boundary's facets radially onto the
        circle, so those facets become curved (isoparametric); a quad's centre
        node follows by transfinite interpolation of its edges.

    Returns
    -------
    skfem.MeshTri2, MeshQuad2, MeshTet2 or MeshHex2

    Examples
    --------
    >>> from skfem_contact.model.meshes import bar, quadratic
    >>> q = quadratic(bar(0.08, 0.01, 4))
    >>> type(q).__name__, q.p.shape[1], sorted(q.boundaries)     # 10 vertices, 13 mid-nodes, 4 centres
    ('MeshQuad2', 27, ['bottom', 'left', 'right', 'top'])
    """
    kinds = {skfem.MeshTri1: skfem.MeshTri2, skfem.MeshQuad1: skfem.MeshQuad2,
             skfem.MeshTet1: skfem.MeshTet2, skfem.MeshHex1: skfem.MeshHex2}
    if type(mesh) not in kinds:
        raise ValueError(f"mesh must be a MeshTri1, MeshQuad1, MeshTet1 or MeshHex1, got "
                         f"{type(mesh).__name__}")
    if circle is not None and mesh.dim() != 2:
        raise ValueError("circle: only a 2D mesh's boundary can be moved onto a circle")
    out = kinds[type(mesh)].from_mesh(mesh)
    if mesh.boundaries:
        out = out.with_boundaries(dict(mesh.boundaries))
    if circle is None:
        return out
    name, center, radius = circle
    center, radius = _point("circle center", center), _positive("circle radius", radius)
    facets = np.asarray(out.boundaries[name])
    p = out.p.copy()
    nv = out.nvertices
    d = p[:, nv + facets] - center[:, None]
    p[:, nv + facets] = center[:, None] + radius * d / np.linalg.norm(d, axis=0)
    if type(out) is skfem.MeshQuad2:
        # centre = sum(edge mid-nodes) / 2 - sum(corners) / 4: bilinear for straight edges
        centre = nv + out.facets.shape[1] + np.arange(out.t.shape[1])
        p[:, centre] = p[:, nv + out.t2f].sum(axis=1) / 2 - p[:, out.t].sum(axis=1) / 4
    return replace(out, doflocs=p)


# ------------------------------------------------------------------ queries
def node_count_within(mesh, boundary, point, distance):
    """Number of nodes of a named boundary within a (Euclidean) distance of a point.

    Parameters
    ----------
    mesh : skfem.Mesh
        A 2D mesh with named boundaries.
    boundary : str
        Name of the boundary, a key of ``mesh.boundaries``.
    point : (float, float)
        Reference point, e.g. the contact pole.
    distance : float
        Radius (length unit of the mesh), >= 0; nodes exactly at it count.

    Returns
    -------
    int

    Examples
    --------
    >>> from skfem_contact.model.meshes import bar, node_count_within
    >>> node_count_within(bar(1.0, 1.0, 4, 4), "bottom", (0.0, 0.0), 0.5)
    3
    """
    names = sorted(mesh.boundaries or {})
    if boundary not in names:
        raise ValueError(f"boundary must be one of {names}, got {boundary!r}")
    point = _point("point", point)
    if isinstance(distance, bool) or not isinstance(distance, Real) or not distance >= 0:
        raise ValueError(f"distance must be a number >= 0, got {distance!r}")
    facets = np.asarray(mesh.boundaries[boundary])
    nodes = mesh.facets[:, facets]
    if mesh.p.shape[1] > mesh.nvertices:          # a quadratic mesh: its facet mid-nodes too
        nodes = np.vstack([nodes, mesh.nvertices + facets])
    nodes = np.unique(nodes)
    dist = np.linalg.norm(mesh.p[:, nodes] - point[:, None], axis=0)
    # relative slack so a node placed exactly at the distance is not lost to round-off
    return int(np.count_nonzero(dist <= distance * (1 + 1e-12)))


def mesh_quality(mesh):
    """Worst-element measures of a 2D triangle or quad mesh.

    Parameters
    ----------
    mesh : skfem.Mesh
        MeshTri1 or MeshQuad1 (nodes of each element counter-clockwise).

    Returns
    -------
    dict
        ``min_angle`` and ``max_angle`` (degrees, interior corner angles),
        ``min_scaled_jacobian`` (min over corners of sin(angle); negative for a
        clockwise or folded element), ``max_aspect`` (longest over shortest
        edge of an element) and ``max_size_ratio`` (largest ratio of sqrt(area)
        between elements sharing a facet).

    Examples
    --------
    >>> from skfem_contact.model.meshes import bar, mesh_quality
    >>> q = mesh_quality(bar(2.0, 1.0, 2, 1))
    >>> round(q["min_angle"], 6), round(q["max_aspect"], 6)
    (90.0, 1.0)
    """
    det, nxt, prv = _corner_dets(mesh.p, mesh.t)
    ln, lp = np.linalg.norm(nxt, axis=0), np.linalg.norm(prv, axis=0)
    angle = np.degrees(np.arctan2(det, np.sum(nxt * prv, axis=0)))
    area = 0.5 * np.sum(mesh.p[0, mesh.t] * mesh.p[1, np.roll(mesh.t, -1, axis=0)]
                        - mesh.p[0, np.roll(mesh.t, -1, axis=0)] * mesh.p[1, mesh.t], axis=0)
    pairs = mesh.f2t[:, mesh.f2t[1] >= 0]
    size = np.sqrt(np.abs(area))
    ratio = size[pairs[0]] / size[pairs[1]]
    return {
        "min_angle": float(angle.min()),
        "max_angle": float(angle.max()),
        "min_scaled_jacobian": float(np.min(det / (ln * lp))),
        "max_aspect": float(np.max(ln.max(axis=0) / ln.min(axis=0))),
        "max_size_ratio": float(np.max(np.maximum(ratio, 1 / ratio))) if ratio.size else 1.0,
    }
