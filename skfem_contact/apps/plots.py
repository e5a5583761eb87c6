"""Matplotlib figures of results. Import matplotlib lazily so the core never needs a display.

Functions
---------
plot_contact_force, plot_energy
    Histories: contact force (with an exact reference) and energies.
check_point_gaps, plot_gaps
    Gap of every check point of a contact at each field snapshot.
plot_check_points
    Contact force of every check point at each field snapshot.
plot_snapshot, animate
    The deformed bodies, the contact pressure and the obstacles at a snapshot,
    and a GIF (or PNG frames) of all snapshots.
"""
from pathlib import Path

import numpy as np

from .io import _need_fields, _need_scene, _snapshot, contact_pressure, deformation
from ..model.obstacles import RigidDisk, RigidPlane

__all__ = ["plot_contact_force", "plot_energy", "check_point_gaps", "plot_gaps",
           "plot_check_points", "plot_snapshot", "animate"]


def _need_plane(result, what):
    """The scene of a plane or axisymmetric result; a 3D one is refused, naming ``what``."""
    scene = _need_scene(result, what)
    if scene.dim != 2:
        raise ValueError(f"result: {what} draws plane and axisymmetric bodies only, not yet 3D "
                         "ones; a 3D result has plot_snapshot, plot_energy, plot_contact_force "
                         "and the exporters")
    return scene


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt
        _, ax = plt.subplots(figsize=(7, 4))
    return ax


def _unit(time_unit):
    return {1e-6: "us", 1e-3: "ms", 1.0: "s"}.get(time_unit, f"{time_unit:g} s")


def time_unit_of(t_end):
    """Seconds per unit of a time axis that ends at ``t_end`` s: 1 (s), 1e-3 (ms) or 1e-6 (us).

    The largest unit that the run lasts at least one of, so the axis reads
    0 ... 1-1000: a 0.05 s run in ms, the paper's 100 us bar impact in us.

    Examples
    --------
    >>> time_unit_of(0.05), time_unit_of(1e-4), time_unit_of(3.0)
    (0.001, 1e-06, 1.0)
    """
    for unit in (1.0, 1e-3):
        if t_end >= unit:
            return unit
    return 1e-6


def _contact_indices(res, contact):
    """Indices of ``contact`` (an index, a name, or a list of them) in ``res``'s contacts."""
    names = res.contact_names
    asked = contact if isinstance(contact, (list, tuple)) else [contact]
    if not asked:
        raise ValueError("contact: give at least one contact (an index or a name)")
    out = []
    for c in asked:
        if isinstance(c, str):
            if c not in names:
                raise ValueError(f"contact: no contact named {c!r}; the run has {names}")
            out.append(names.index(c))
        elif isinstance(c, (int, np.integer)) and 0 <= c < len(names):
            out.append(int(c))
        else:
            raise ValueError(f"contact must be an index in [0, {len(names)}) or one of the names "
                             f"{names}, got {c!r}")
    return out


def plot_contact_force(results, contact=0, labels=None, exact=None, ax=None, time_unit=None):
    """Contact force against time, one line per result and contact asked for.

    Parameters
    ----------
    results : Result or list of Result
    contact : int, str or list of them
        Which contacts of the scene: indices or names (``res.contact_names``,
        e.g. ``["A-B", "B-A"]``). A name the run does not have is a ``ValueError``.
    labels : list of str, optional
        One per result (default: "run k", or nothing with one result); with
        several contacts each line's label adds the contact's name.
    exact : callable, optional
        ``exact(t)`` in N for t in s, drawn as a black line.
    ax : matplotlib Axes, optional
    time_unit : float, optional
        Seconds per unit on the time axis; default from the longest run
        (:func:`time_unit_of`: s, ms or us).

    Returns
    -------
    matplotlib Axes

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> res = sc.simulate(bar_scene(4), dt=2e-6, t_end=4e-5)
    >>> ax = plot_contact_force(res, "bar 1-bar 2")
    >>> len(ax.lines), ax.get_xlabel()
    (1, 'time [us]')
    """
    results = results if isinstance(results, (list, tuple)) else [results]
    if labels is not None and len(labels) != len(results):
        raise ValueError(f"labels: {len(labels)} labels for {len(results)} results (one each; "
                         "the contacts to plot are the contact argument)")
    picks = [_contact_indices(res, contact) for res in results]
    if labels is None:
        labels = [f"run {k}" for k in range(len(results))] if len(results) > 1 else [None]
    if time_unit is None:
        time_unit = time_unit_of(max(float(r.t[-1]) for r in results))
    ax = _axes(ax)
    for res, lab, pick in zip(results, labels, picks):
        for k in pick:
            name = res.contact_names[k]
            text = name if lab is None else (f"{lab}: {name}" if len(pick) > 1 else lab)
            ax.step(res.t / time_unit, res.contact_force[:, k], where="pre", label=text, lw=1.2)
    if exact is not None:
        t = np.linspace(0.0, max(r.t[-1] for r in results), 2000)
        ax.plot(t / time_unit, exact(t), "k-", lw=1.5, label="exact")
    ax.set_xlabel(f"time [{_unit(time_unit)}]")
    ax.set_ylabel("contact force [N]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_energy(res, ax=None, time_unit=None):
    """Kinetic, strain, potential and total energy against time.

    The potential energy is minus the work of the loads and gravity (see
    :attr:`skfem_contact.Result.energy`); the total, their sum, is what contact
    and damping change.

    Parameters
    ----------
    res : Result
    ax : matplotlib Axes, optional
    time_unit : float, optional
        Seconds per unit on the time axis; default from the run (:func:`time_unit_of`).

    Returns
    -------
    matplotlib Axes
        One line per energy, labelled by its key.
    """
    ax = _axes(ax)
    time_unit = time_unit or time_unit_of(float(res.t[-1]))
    for key in ("kinetic", "strain", "potential", "total"):
        ax.plot(res.t / time_unit, res.energy[key], label=key)
    ax.set_xlabel(f"time [{_unit(time_unit)}]")
    ax.set_ylabel("energy [J]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


# -------------------------------------------------------------- check points
def _contact(scene, contact):
    if not (isinstance(contact, (int, np.integer)) and 0 <= contact < len(scene.contacts)):
        raise ValueError(f"contact must be an index in [0, {len(scene.contacts)}), got {contact!r}")
    return scene.contacts[contact]


def _placed(result, k, body):
    """Deformed vertices (2, n) of ``body`` at snapshot ``k`` and its frame rotation."""
    i = result.scene.index(body)
    snap = result.fields[k]
    return body.mesh.p + snap["displacement"][i], float(result.rotation[snap["step"], i])


def _segment_distance(x, A, B):
    """(m,) distance of each point ``x`` (2, m) to the nearest of the segments ``A -> B``."""
    out = np.empty(x.shape[1])
    t = B - A
    L2 = np.maximum((t**2).sum(axis=0), np.finfo(float).tiny)
    for lo in range(0, x.shape[1], 256):           # chunks keep (2, m, s) small
        rel = x[:, lo:lo + 256, None] - A[:, None, :]
        xi = np.clip(np.einsum("kms,ks->ms", rel, t) / L2, 0.0, 1.0)
        d = rel - xi[None] * t[:, None, :]
        out[lo:lo + 256] = np.sqrt((d**2).sum(axis=0)).min(axis=1)
    return out


def _inside(mesh, xb, x):
    """(m,) True where a point ``x`` lies in an element of the mesh with vertices ``xb``.

    Quadrilaterals are split into two triangles; only elements whose centroid
    lies within the largest element radius are tested.
    """
    from scipy.spatial import cKDTree
    t = mesh.t
    tris = t[:3] if t.shape[0] == 3 else np.hstack([t[[0, 1, 2]], t[[0, 2, 3]]])
    P = xb[:, tris]                                   # (2, 3, n_tri)
    centroid = P.mean(axis=1)
    reach = np.sqrt(((P - centroid[:, None]) ** 2).sum(axis=0)).max()
    inside = np.zeros(x.shape[1], dtype=bool)
    for j, cand in enumerate(cKDTree(centroid.T).query_ball_point(x.T, reach * (1 + 1e-9))):
        if not cand:
            continue
        a, b, c = P[:, 0, cand], P[:, 1, cand], P[:, 2, cand]
        det = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        r = x[:, j:j + 1] - a
        s1 = (r[0] * (c[1] - a[1]) - r[1] * (c[0] - a[0])) / det
        s2 = ((b[0] - a[0]) * r[1] - (b[1] - a[1]) * r[0]) / det
        inside[j] = bool(np.any((s1 >= -1e-12) & (s2 >= -1e-12) & (s1 + s2 <= 1.0 + 1e-12)))
    return inside


def _gaps_at(result, k, c):
    """The nonlinear gap ``G`` (m, > 0 penetrates) of every check point of ``c`` at snapshot ``k``.

    Against an elastic body it is the distance to the nearest point of the
    target surface, positive where the check point lies inside the deformed
    target body: a half-plane test per segment would call a point on the far
    side of a closed surface "inside" the segment behind it.
    """
    x_all, _ = _placed(result, k, c.a)
    x = x_all[:, c.check_vertices]
    if not c.elastic_target:
        xs = x - c.b.offset(result.fields[k]["t"])[:, None]
        return np.asarray(c.b.g(xs)) / np.linalg.norm(c.b.grad(xs), axis=0)
    xb, _ = _placed(result, k, c.b)
    i0, i1 = c.segments
    dist = _segment_distance(x, xb[:, i0], xb[:, i1])
    return np.where(_inside(c.b.mesh, xb, x), dist, -dist)


def check_point_gaps(result, contact=0):
    """Gap of every check point of a contact at every field snapshot.

    The gap is measured on the deformed configuration of the snapshot (not the
    step's linearisation), with the library's sign: ``G <= 0`` is open and
    ``G > 0`` penetrates, in m. Against an elastic target it is the distance
    to the target surface, positive only inside the deformed target body.

    Parameters
    ----------
    result : Result
        The in-memory result of ``simulate(..., fields_every=N)``.
    contact : int
        Index of the contact in the scene.

    Returns
    -------
    (t, vertices, gaps)
        Snapshot times (n_snap,) s, the check vertices (n_check,) of body
        ``a``, and the gaps (n_snap, n_check) m.

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> res = sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5, fields_every=5)
    >>> t, verts, G = check_point_gaps(res)
    >>> G.shape, bool(abs(G).max() < 1e-9)
    ((3, 2), True)
    """
    scene = _need_plane(result, "check_point_gaps")
    fields = _need_fields(result, "check_point_gaps")
    c = _contact(scene, contact)
    gaps = np.array([_gaps_at(result, k, c) for k in range(len(fields))])
    return np.array([f["t"] for f in fields]), c.check_vertices.copy(), gaps


def _colour_lines(ax, t, curves, order, cmap="viridis"):
    """One line per column, coloured by its rank in ``order`` (dark = first)."""
    import matplotlib
    rank = np.empty(order.size, dtype=int)
    rank[np.argsort(order, kind="stable")] = np.arange(order.size)
    colours = matplotlib.colormaps[cmap](rank / max(order.size - 1, 1))
    for j in range(curves.shape[1]):
        ax.plot(t, curves[:, j], color=colours[j], lw=1.0)


def _closeness(gaps):
    """Per check point, its gap at the first snapshot (NaN last): what orders the colours."""
    g0 = gaps[0] if gaps.size else np.zeros(0)
    return np.where(np.isnan(g0), -np.inf, -g0)


def plot_gaps(result, contact=0, ax=None, time_unit=1.0):
    """Gap of every check point of a contact against time (one line each).

    Lines are coloured by the initial gap (dark: closest to contact); the
    dashed line is ``G = 0``. See :func:`check_point_gaps`.

    Parameters
    ----------
    result : Result
        The in-memory result of ``simulate(..., fields_every=N)``.
    contact : int
    ax : matplotlib Axes, optional
    time_unit : float
        Seconds per unit on the time axis.

    Returns
    -------
    matplotlib Axes

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> res = sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5, fields_every=5)
    >>> len(plot_gaps(res).lines)       # two check points and the zero line
    3
    """
    t, _, gaps = check_point_gaps(result, contact)
    ax = _axes(ax)
    _colour_lines(ax, t / time_unit, gaps, _closeness(gaps))
    ax.axhline(0.0, color="k", ls="--", lw=0.8)
    ax.set_xlabel(f"time [{_unit(time_unit)}]")
    ax.set_ylabel("gap G [m]  (< 0 open, > 0 penetrating)")
    ax.grid(alpha=0.3)
    return ax


def plot_check_points(result, contact=0, ax=None, time_unit=1.0):
    """Contact force of each check point against time, from the field snapshots.

    One line per check point that carries force in at least one snapshot,
    coloured by its initial gap (dark: closest to contact); ``P`` is the
    W-weighted nodal force of the step that ends at each snapshot.

    Parameters
    ----------
    result : Result
        The in-memory result of ``simulate(..., fields_every=N)``.
    contact : int
    ax : matplotlib Axes, optional
    time_unit : float

    Returns
    -------
    matplotlib Axes

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> res = sc.simulate(bar_scene(4), dt=2e-6, t_end=4e-5, fields_every=2)
    >>> len(plot_check_points(res).lines)
    2
    """
    scene = _need_plane(result, "plot_check_points")
    fields = _need_fields(result, "plot_check_points")
    c = _contact(scene, contact)
    where = {v: j for j, v in enumerate(c.check_vertices.tolist())}
    P = np.zeros((len(fields), c.check_vertices.size))
    for k, f in enumerate(fields):
        rows = f["contact"][contact]
        cols = [where[int(v)] for v in rows["vertices"]]
        P[k, cols] = rows["P"]
    loaded = np.any(P > 0.0, axis=0)
    order = _closeness(check_point_gaps(result, contact)[2])[loaded]
    ax = _axes(ax)
    t = np.array([f["t"] for f in fields]) / time_unit
    _colour_lines(ax, t, P[:, loaded], order)
    ax.set_xlabel(f"time [{_unit(time_unit)}]")
    ax.set_ylabel("check-point force P [N]")
    ax.grid(alpha=0.3)
    return ax


# ----------------------------------------------------------------- snapshots
def _shape(result, k, i, scale):
    """Vertices of body ``i`` at snapshot ``k`` with the deformation (not the rigid motion) scaled."""
    rigid, dv, _ = deformation(result, k, i)
    return rigid + scale * dv


def _view(result, k, scale):
    """``(xmin, xmax, ymin, ymax)`` around the bodies and the nearby parts of obstacles."""
    pts = [_shape(result, k, i, scale) for i in range(len(result.scene.bodies))]
    pts = np.hstack(pts)
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    centre, size = 0.5 * (lo + hi), max(np.ptp(pts, axis=1).max(), 1e-300)
    t = result.fields[k]["t"]
    for ob in _obstacles(result.scene):
        if isinstance(ob, RigidPlane):
            q = ob.point + ob.offset(t)
            near = [centre - ob.normal * (ob.normal @ (centre - q))]
        elif isinstance(ob, RigidDisk) and ob.radius <= 2 * size:
            c = ob.center + ob.offset(t)
            near = [c - ob.radius, c + ob.radius]
        else:
            continue
        lo, hi = np.minimum(lo, np.min(near, axis=0)), np.maximum(hi, np.max(near, axis=0))
    pad = 0.08 * max(np.ptp(np.vstack([lo, hi]), axis=0).max(), 1e-300)
    return lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad


def _obstacles(scene):
    seen = {}
    for c in scene.contacts:
        if not c.elastic_target:
            seen.setdefault(id(c.b), c.b)
    return list(seen.values())


def _draw_plane(ax, plane, t, view):
    """The plane's trace across the view, and a thin shaded strip on the obstacle side."""
    q = plane.point + plane.offset(t)
    tangent = np.array([-plane.normal[1], plane.normal[0]])
    span = np.hypot(view[1] - view[0], view[3] - view[2])
    ends = np.array([q - span * tangent, q + span * tangent])
    depth = 0.04 * span * plane.normal
    ax.fill(*np.array([ends[0], ends[1], ends[1] - depth, ends[0] - depth]).T,
            color="0.75", zorder=0)
    ax.plot(ends[:, 0], ends[:, 1], color="k", lw=1.5)


def _draw_disk(ax, disk, t):
    from matplotlib.patches import Circle
    centre = disk.center + disk.offset(t)
    ax.add_patch(Circle(centre, disk.radius, facecolor="none" if disk.inside else "0.75",
                        edgecolor="k", lw=1.5, zorder=0))


def _draw_implicit(ax, surface, t, view):
    x, y = np.meshgrid(np.linspace(view[0], view[1], 200), np.linspace(view[2], view[3], 200))
    pts = np.vstack([x.ravel(), y.ravel()]) - surface.offset(t)[:, None]
    ax.contour(x, y, np.asarray(surface.g(pts)).reshape(x.shape), levels=[0.0], colors="k")


def _draw_obstacles(ax, scene, t, view):
    for ob in _obstacles(scene):
        if isinstance(ob, RigidPlane):
            _draw_plane(ax, ob, t, view)
        elif isinstance(ob, RigidDisk):
            _draw_disk(ax, ob, t)
        else:
            _draw_implicit(ax, ob, t, view)


def _draw_body(ax, body, x):
    from matplotlib.collections import PolyCollection
    corners = 3 if body.mesh.t.shape[0] in (3, 6) else 4
    polys = np.transpose(x[:, body.mesh.t[:corners]], (2, 1, 0))
    ax.add_collection(PolyCollection(polys, facecolors="#cfe0f3", edgecolors="#30506e",
                                     linewidths=0.4))


def _pressure_points(result, k, scale):
    """``(xy (2, m), p (m,))`` of every check vertex with positive pressure at snapshot ``k``."""
    xy, p = [], []
    for i in range(len(result.scene.bodies)):
        pres = contact_pressure(result, k, i)
        on = np.nonzero(pres > 0.0)[0]
        xy.append(_shape(result, k, i, scale)[:, on])
        p.append(pres[on])
    return np.hstack(xy), np.concatenate(p)


def plot_snapshot(result, k, ax=None, scale=1.0, view=None, pressure_max=None, colorbar=True,
                  color="pressure"):
    """The deformed bodies at field snapshot ``k``, their contact pressure and the obstacles.

    Every body is drawn as its elements at ``X + R (r0 + scale v)``: ``scale``
    magnifies the deformation ``v`` but not the rigid motion. Check vertices
    under pressure (:func:`skfem_contact.apps.io.contact_pressure`) are coloured
    markers; a RigidPlane is a line with a shaded strip on its solid side, a
    RigidDisk a circle, any other ImplicitSurface the contour ``g = 0``.
    With ``scale != 1`` a face pressed on an obstacle is drawn off it (a gap for
    ``scale > 1``, an overlap below 1): only ``scale = 1`` is the true geometry.

    A 3D result is drawn on matplotlib's 3D axes (``ax`` must be one, made with
    ``projection="3d"``; by default a new one): each body's boundary faces as a
    ``Poly3DCollection`` coloured by the mean contact pressure of its corners
    (``color="pressure"``) or by the mean magnitude of its deformation ``|v|``
    (``color="deformation"``, m); a RigidPlane is a grey square under the
    bodies, a RigidSphere a wireframe, other ImplicitSurfaces are not drawn.

    Parameters
    ----------
    result : Result
        The in-memory result of ``simulate(..., fields_every=N)``.
    k : int
        Snapshot index (negative counts from the end).
    ax : matplotlib Axes, optional
    scale : float
        Deformation magnification, > 0.
    view : (xmin, xmax, ymin, ymax), optional
        Axis limits, m; default: around the bodies and nearby obstacles.
        In 3D ``(xmin, xmax, ymin, ymax, zmin, zmax)``, default a cube around the bodies.
    pressure_max : float, optional
        Top of the pressure colour scale, Pa; default: this snapshot's maximum.
    colorbar : bool
        Add a colour bar when any vertex is under pressure.
    color : {"pressure", "deformation"}
        3D only: what colours the faces.

    Returns
    -------
    matplotlib Axes
        One PolyCollection per body, then one PathCollection of pressure
        markers if any vertex is under pressure. In 3D the 3D axes, with one
        Poly3DCollection of every body's faces, body by body (after the
        obstacles' artists), whose ``get_array()`` is the faces' values (Pa or m).

    Examples
    --------
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> res = sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5, fields_every=5)
    >>> len(plot_snapshot(res, 1, scale=1e4).collections)   # two bars and the markers
    3
    """
    scene = _need_scene(result, "plot_snapshot")
    snap = _snapshot(result, k, "plot_snapshot")
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a finite number > 0, got {scale!r}")
    if color not in ("pressure", "deformation"):
        raise ValueError(f"color must be 'pressure' or 'deformation', got {color!r}")
    if scene.dim == 3:
        return _snapshot_3d(result, k, ax, scale, view, pressure_max, colorbar, color)
    ax = _axes(ax)
    view = view or _view(result, k, scale)
    _draw_obstacles(ax, result.scene, snap["t"], view)
    for i, body in enumerate(result.scene.bodies):
        _draw_body(ax, body, _shape(result, k, i, scale))
    xy, p = _pressure_points(result, k, scale)
    if p.size:
        dots = ax.scatter(xy[0], xy[1], c=p, cmap="inferno", vmin=0.0,
                          vmax=pressure_max or p.max(), s=18, zorder=3, edgecolors="k",
                          linewidths=0.3)
        if colorbar:
            ax.figure.colorbar(dots, ax=ax, label="contact pressure [Pa]", shrink=0.8)
    ax.set_xlim(view[0], view[1])
    ax.set_ylim(view[2], view[3])
    ax.set_aspect("equal")
    ax.set_title(f"t = {snap['t']:.4g} s" + (f", deformation x{scale:g}" if scale != 1 else ""))
    return ax


def _faces_3d(body, x):
    """(f, r, 3) corner positions of ``body``'s boundary faces at node positions ``x``, and
    (r, f) their nodes (quads in cyclic order: the contact code's own surface)."""
    from ..model.facets import Surface
    surface = Surface(body.mesh, body.mesh.boundary_facets())
    nodes = surface.tri if surface.quads is None else surface.quads
    return np.transpose(x[:, nodes], (2, 1, 0)), nodes


def _view_3d(result, k, scale):
    """(lo, hi) (3,) corners of a cube around every body at snapshot ``k``."""
    pts = np.hstack([_shape(result, k, i, scale) for i in range(len(result.scene.bodies))])
    centre, half = 0.5 * (pts.min(axis=1) + pts.max(axis=1)), 0.6 * np.ptp(pts, axis=1).max()
    return centre - half, centre + half


def _draw_obstacles_3d(ax, scene, t, lo, hi):
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo).max()
    for ob in _obstacles(scene):
        if isinstance(ob, RigidPlane):
            n = ob.normal
            q = ob.point + ob.offset(t)
            foot = centre - n * (n @ (centre - q))
            e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(n, e1)
            s, u = np.meshgrid([-half, half], [-half, half])
            X = foot[:, None, None] + e1[:, None, None] * s + e2[:, None, None] * u
            ax.plot_surface(*X, color="0.8", alpha=0.6, shade=False, zorder=0)
        elif isinstance(ob, RigidDisk):
            c = ob.center + ob.offset(t)
            a, b = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
            sph = np.array([np.cos(a) * np.sin(b), np.sin(a) * np.sin(b), np.cos(b)])
            ax.plot_wireframe(*(c[:, None, None] + ob.radius * sph), color="0.5", lw=0.4,
                              zorder=0)


def _snapshot_3d(result, k, ax, scale, lims, pressure_max, colorbar, color):
    """:func:`plot_snapshot` of a 3D result (see there)."""
    import matplotlib
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    if ax is None:
        import matplotlib.pyplot as plt
        ax = plt.figure(figsize=(7, 6)).add_subplot(projection="3d")
    if lims is not None and np.shape(lims) != (6,):
        raise ValueError(f"view: a 3D result's view is (xmin, xmax, ymin, ymax, zmin, zmax), "
                         f"got {lims!r}")
    if getattr(ax, "name", None) != "3d":
        raise ValueError("ax: a 3D result needs matplotlib 3D axes (projection='3d')")
    # matplotlib sorts whole artists by their mean depth, which puts a large floor in front
    # of the bodies standing on it; the obstacles are drawn first and behind instead
    ax.computed_zorder = False
    snap = result.fields[k]
    lo, hi = (np.asarray(lims[0::2], float), np.asarray(lims[1::2], float)) if lims \
        else _view_3d(result, k, scale)
    _draw_obstacles_3d(ax, result.scene, snap["t"], lo, hi)
    values, faces = [], []
    for i, body in enumerate(result.scene.bodies):
        rigid, dv, _ = deformation(result, k, i)
        polys, nodes = _faces_3d(body, rigid + scale * dv)
        node_value = (contact_pressure(result, k, i) if color == "pressure"
                      else np.linalg.norm(dv, axis=0))
        faces.append(polys)
        values.append(node_value[nodes].mean(axis=0))
    top = (pressure_max if color == "pressure" else None) or max(v.max() for v in values)
    # zero pressure is the 2D drawing's body colour: the faces out of contact look unloaded
    cmap = (matplotlib.colors.LinearSegmentedColormap.from_list(
        "pressure", ["#cfe0f3", "#fdae61", "#d7191c"]) if color == "pressure"
        else matplotlib.colormaps["viridis"])
    norm = matplotlib.colors.Normalize(0.0, top or 1.0)
    # one collection for all bodies: matplotlib sorts the faces by depth within a collection
    coll = Poly3DCollection([f for polys in faces for f in polys], edgecolors="#30506e", linewidths=0.3,
                            cmap=cmap, norm=norm, zorder=2)
    coll.set_array(np.concatenate(values))    # the faces' values: get_array() gives them back
    ax.add_collection3d(coll)
    if colorbar and top > 0:
        label = "contact pressure [Pa]" if color == "pressure" else "deformation |v| [m]"
        ax.figure.colorbar(matplotlib.cm.ScalarMappable(norm, cmap), ax=ax, label=label,
                           shrink=0.7)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"t = {snap['t']:.4g} s" + (f", deformation x{scale:g}" if scale != 1 else ""))
    return ax


def _union_view(result, scale):
    views = np.array([_view(result, k, scale) for k in range(len(result.fields))])
    return views[:, 0].min(), views[:, 1].max(), views[:, 2].min(), views[:, 3].max()


def _have_pillow():
    try:
        import PIL  # noqa: F401
    except ImportError:
        return False
    return True


def animate(result, path, fps=20, scale=1.0, dpi=100):
    """All field snapshots as a GIF (with Pillow) or as PNG frames (without it).

    Every frame is :func:`plot_snapshot` with the same view and pressure scale.

    Parameters
    ----------
    result : Result
        The in-memory result of ``simulate(..., fields_every=N)``.
    path : str or pathlib.Path
        The GIF to write. Without Pillow the frames go to the folder
        ``path.with_suffix("")`` as ``frame_0000.png``, ...
    fps : float
        Frames per second of the GIF, > 0.
    scale : float
        Deformation magnification (see :func:`plot_snapshot`).
    dpi : int

    Returns
    -------
    list of pathlib.Path
        ``[path]``, or the PNG frames.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import matplotlib; matplotlib.use("Agg")
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> res = sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5, fields_every=5)
    >>> animate(res, pathlib.Path(tempfile.mkdtemp()) / "bars.gif")[0].suffix
    '.gif'
    """
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    _need_plane(result, "animate")
    fields = _need_fields(result, "animate")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    path = Path(path)
    if not path.parent.is_dir():
        raise ValueError(f"path: the folder {str(path.parent)!r} does not exist")
    view = _union_view(result, scale)
    pmax = max([_pressure_points(result, k, scale)[1].max(initial=0.0)
                for k in range(len(fields))]) or 1.0
    fig, ax = plt.subplots(figsize=(7, 5))
    fig.colorbar(ScalarMappable(Normalize(0.0, pmax), "inferno"), ax=ax,
                 label="contact pressure [Pa]", shrink=0.8)

    def frame(k):
        ax.clear()
        plot_snapshot(result, k, ax=ax, scale=scale, view=view, pressure_max=pmax, colorbar=False)

    try:
        if _have_pillow():
            from matplotlib.animation import PillowWriter
            writer = PillowWriter(fps=fps)
            with writer.saving(fig, str(path), dpi):
                for k in range(len(fields)):
                    frame(k)
                    writer.grab_frame()
            return [path]
        folder = path.with_suffix("")
        folder.mkdir(exist_ok=True)
        files = []
        for k in range(len(fields)):
            frame(k)
            files.append(folder / f"frame_{k:04d}.png")
            fig.savefig(files[-1], dpi=dpi)
        return files
    finally:
        plt.close(fig)
