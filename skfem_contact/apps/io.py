"""Saving, loading and exporting results: NPZ + CSV histories, VTU/PVD and XDMF fields.

Functions
---------
save, load, csv_columns
    The histories of a :class:`~skfem_contact.Result` as NPZ (exact round trip)
    with a CSV of the scalar series beside it (from :mod:`skfem_contact.dynamics.result`,
    which owns a run's file; exported here too).
deformation
    Rigid placement and deformation of a body at a field snapshot.
nodal_stress
    Small-strain stress of the deformation, projected to the vertices.
tributary_areas, contact_pressure
    Nodal contact force over the tributary area at the check vertices.
export_vtk
    One VTU per body per snapshot and a ``.pvd`` collection for ParaView.
export_xdmf
    One XDMF/HDF5 time series of all bodies (needs h5py).

meshio is imported only by the exporters, h5py only by :func:`export_xdmf`.
"""
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from skfem import Basis, ElementHex2, ElementTetP2, FacetBasis, MeshQuad1, MeshTri1

from ..model.contact import rotation_matrix
from ..model.facets import Surface
from ..model.materials import Material
from ..model.models import edge_index
from ..dynamics.result import csv_columns, load, save

__all__ = ["save", "load", "csv_columns", "deformation", "nodal_stress", "tributary_areas",
           "contact_pressure", "export_vtk", "export_xdmf"]


# ------------------------------------------------------------ field helpers
def _need_scene(result, what):
    if getattr(result, "scene", None) is None:
        raise ValueError(f"result: {what} needs result.scene (meshes and models), which only the "
                         "in-memory result of simulate() has; load() cannot restore it")
    return result.scene


def _need_fields(result, what):
    if not result.fields:
        raise ValueError(f"result: {what} needs field snapshots, but result.fields is empty; "
                         "run simulate(..., fields_every=N) to record one every N steps")
    return result.fields


def _snapshot(result, k, what="this"):
    fields = _need_fields(result, what)
    if not (isinstance(k, (int, np.integer)) and -len(fields) <= k < len(fields)):
        raise ValueError(f"k must be a snapshot index in [0, {len(fields)}), got {k!r}")
    return fields[k]


def _labels(result, i):
    labels = result.info.get("labels") or result.scene.rigid_labels()
    return labels[i]


def deformation(result, k, i):
    """Rigid placement and deformation of body ``i`` at snapshot ``k``.

    The frame carries the rigid motion: ``x = X + R r0 + R v``.
    ``X`` is the recorded COM on the frame's translational DOFs (the mean-axis
    rows make them coincide), ``R`` the recorded rotation: ``R(theta)`` in 2D,
    the recorded 3x3 matrix ``result.rotation[step, i]`` in 3D.

    Parameters
    ----------
    result : Result
        With ``scene`` and ``fields`` (``simulate(..., fields_every=N)``).
    k, i : int
        Snapshot and body index.

    Returns
    -------
    (rigid, deformed, theta)
        ``rigid`` (dim, n_vertices) the rigidly placed reference vertices, m;
        ``deformed`` (dim, n_vertices) the deformation ``R v``, global frame, m;
        ``theta`` the frame rotation: an angle in 2D, rad; the (3, 3) matrix ``R`` in 3D.

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.model.meshes import bar
    >>> body = sc.ElasticBody(bar(1.0, 0.2, 4), sc.Material(E=1e3, nu=0.3, rho=1.0),
    ...                       angular_velocity=2.0)
    >>> res = sc.simulate(sc.Scene([body]), dt=0.01, t_end=0.5, fields_every=25)
    >>> rigid, dv, theta = deformation(res, -1, 0)
    >>> round(theta, 6), bool(abs(dv).max() < 1e-12)
    (1.0, True)
    """
    scene = _need_scene(result, "deformation")
    snap = _snapshot(result, k, "deformation")
    body, labels = scene.bodies[i], _labels(result, i)
    if scene.dim == 3:
        theta = np.array(result.rotation[snap["step"], i], dtype=float)
        R = theta
    else:
        theta = float(result.rotation[snap["step"], i])
        R = rotation_matrix(theta)
    X = body.com.copy()
    for c, lab in enumerate("xyz"[:scene.dim]):
        if lab in labels:
            X[c] = result.com_position[snap["step"], i, c]
    rigid = X[:, None] + R @ body.r0
    return rigid, body.mesh.p + snap["displacement"][i] - rigid, theta


def _linear_mesh(mesh):
    """The P1/Q1 cells of ``mesh``, on all its nodes (a quadratic mesh's mid-nodes are
    points that no cell uses: the fields there are exported, the cells drawn straight)."""
    corners = mesh.t.shape[0]
    if corners not in (3, 4) or mesh.p.shape[0] != 2:
        raise ValueError("mesh: only 2D triangle and quadrilateral meshes can be exported")
    cls = MeshTri1 if corners == 3 else MeshQuad1
    return cls(np.ascontiguousarray(mesh.p), np.ascontiguousarray(mesh.t[:corners]))


def _scalar_basis(body):
    """The body's own scalar basis, onto which :meth:`skfem.CellBasis.project` projects.

    Its DOF k is node k (``mesh.p`` column k), P1 to Q2 alike, so the projected
    values are the nodal values; one per body serves every snapshot.
    """
    return Basis(body.mesh, body.mesh.elem())


def _grad_and_value(basis, v):
    """Gradient ``(2, 2, nel, nqp)`` and value ``(2, nel, nqp)`` of a nodal field ``v`` (2, n)."""
    gx, gy = (basis.interpolate(v[c]) for c in range(2))
    return np.array([gx.grad, gy.grad]), np.array([np.asarray(gx), np.asarray(gy)])


def _voigt_stress(body, grad, value, x):
    """Stress (xx, yy, xy, zz) of an anisotropic body, ``C`` times the Voigt strain, Pa.

    Plane strain's ``s_zz`` needs the 3D ``C``'s out-of-plane row, which a 3x3 ``C``
    does not hold: it is NaN (and so is the von Mises stress)."""
    axi = body.kinematics.hoop
    e = [grad[0, 0], grad[1, 1]] + ([value[0] / x[0]] if axi else []) + [grad[0, 1] + grad[1, 0]]
    s = np.einsum("ij,j...->i...", body.voigt, np.array(e))
    if axi:
        return s[0], s[1], s[3], s[2]
    return s[0], s[1], s[2], s[0] * (0.0 if body.model == "plane_stress" else np.nan)


def _stress_qp(body, grad, value, x):
    """Stress components (xx, yy, xy, zz) at quadrature points, body frame, Pa."""
    if not isinstance(body.material, Material):
        return _voigt_stress(body, grad, value, x)
    lam, mu = body.material.lame(body.model)
    exx, eyy = grad[0, 0], grad[1, 1]
    exy = 0.5 * (grad[0, 1] + grad[1, 0])
    # axisymmetric: the hoop strain u_r / r is the third normal strain; the
    # plane models have e_zz = 0 (strain) or s_zz = 0 (stress, lambda reduced)
    ezz = value[0] / x[0] if body.model == "axisymmetric" else 0.0 * exx
    tr = exx + eyy + ezz
    szz = lam * tr + 2 * mu * ezz if body.model != "plane_stress" else 0.0 * exx
    return np.array([lam * tr + 2 * mu * exx, lam * tr + 2 * mu * eyy, 2 * mu * exy, szz])


def _von_mises(s):
    sxx, syy, sxy, szz = s
    return np.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3 * sxy ** 2)


def _solid_stress(result, i, basis, R, dv):
    """Stress of a 3D body (the six components and von Mises), global frame, Pa.

    ``sigma = lambda tr(e) I + 2 mu e`` of the body-frame deformation ``R^T dv``
    at the quadrature points, L2-projected to the nodes like the plane case,
    then turned to the global frame, ``R s R^T``: von Mises is invariant, so it
    is the same in either frame.
    """
    body = result.scene.bodies[i]
    lam, mu = body.kinematics.lame(body.material)
    v = R.T @ dv
    grad = np.array([basis.interpolate(v[c]).grad for c in range(3)])   # (3, 3, nel, nqp)
    e = 0.5 * (grad + np.swapaxes(grad, 0, 1))
    s = 2 * mu * e + lam * np.einsum("ii...->...", e)[None, None] * np.eye(3)[:, :, None, None]
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))
    nodal = {ab: basis.project(s[ab]) for ab in pairs}
    S = np.empty((3, 3, basis.N))
    for (a, b), val in nodal.items():
        S[a, b] = S[b, a] = val
    S = np.einsum("ab,bcn,dc->adn", R, S, R)
    out = {"xx": S[0, 0], "yy": S[1, 1], "zz": S[2, 2], "xy": S[0, 1], "yz": S[1, 2],
           "xz": S[0, 2]}
    out["von_mises"] = np.sqrt(0.5 * ((S[0, 0] - S[1, 1]) ** 2 + (S[1, 1] - S[2, 2]) ** 2
                                      + (S[2, 2] - S[0, 0]) ** 2)
                               + 3 * (S[0, 1] ** 2 + S[1, 2] ** 2 + S[0, 2] ** 2))
    return out


def nodal_stress(result, k, i, basis=None):
    """Small-strain stress of body ``i`` at snapshot ``k``, projected to the vertices.

    The strain is that of the deformation ``v`` in the body frame (the rigid
    motion removed, see :func:`deformation`), so a rigid rotation of any size
    gives zero stress. The stress of the body's model (plane stress, plane
    strain, or axisymmetric with the hoop strain ``u_r / r``) is L2-projected
    onto the body's own nodal basis (:meth:`skfem.CellBasis.project`) and
    rotated to the global frame.
    An ``AnisotropicMaterial``'s stress is ``C`` times the Voigt strain (in
    plane strain its ``zz``, hence ``von_mises``, is NaN: a 3x3 ``C`` has no
    out-of-plane row); a body with its own stiffness form or matrices has no
    constitutive matrix and is refused (ValueError; ``export_vtk`` writes NaN).

    Parameters
    ----------
    result : Result
        With ``scene`` and ``fields``.
    k, i : int
        Snapshot and body index.

    A 3D body's stress is the 3D isotropic law's (its material is a
    :class:`~skfem_contact.Material`), with all six components.

    Returns
    -------
    dict of (n_vertices,) arrays, Pa
        ``xx``, ``yy``, ``xy`` (global frame; ``r``, ``z`` for axisymmetric),
        ``zz`` (out of plane, the hoop stress for axisymmetric) and ``von_mises``;
        in 3D also ``yz`` and ``xz`` (and ``zz`` is the 3D component).

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.model.meshes import bar
    >>> body = sc.ElasticBody(bar(1.0, 0.2, 4), sc.Material(E=1e3, nu=0.3, rho=1.0),
    ...                       angular_velocity=2.0)
    >>> res = sc.simulate(sc.Scene([body]), dt=0.01, t_end=0.5, fields_every=25)
    >>> bool(nodal_stress(res, -1, 0)["von_mises"].max() < 1e-9)
    True
    """
    _, dv, theta = deformation(result, k, i)
    body = result.scene.bodies[i]
    if body.voigt is None:
        raise ValueError(f"i: body {i} has the user's own stiffness (a form or matrices), no "
                         "constitutive matrix, so its stress is not known")
    basis = _scalar_basis(body) if basis is None else basis
    if result.scene.dim == 3:
        return _solid_stress(result, i, basis, theta, dv)
    R = rotation_matrix(theta)
    grad, value = _grad_and_value(basis, R.T @ dv)    # body-frame deformation v
    x = np.asarray(basis.global_coordinates())
    sxx, syy, sxy, szz = (basis.project(s) for s in _stress_qp(body, grad, value, x))
    # rotate the in-plane tensor back to the global frame: R s R^T
    S = np.einsum("ab,bcn,dc->adn", R, np.array([[sxx, sxy], [sxy, syy]]), R)
    out = dict(xx=S[0, 0], yy=S[1, 1], xy=S[0, 1], zz=szz)
    out["von_mises"] = _von_mises((out["xx"], out["yy"], out["xy"], out["zz"]))
    return out


def _segment_shares(contact):
    """``int phi dA`` of each end of each segment of ``contact.check_segments`` (2, s), m^2.

    On P1/Q1 a segment is a facet and each end gets its linear shape's share.
    On P2/Q2 the facet's quadratic shapes are integrated along it (vertex
    ``L/6``, mid-node ``2L/3`` on a straight plane facet) and the mid-node's
    share is split between the facet's two segments. Reference geometry.
    """
    body = contact.a
    nodes = body.facet_nodes(contact.facets_a)               # (order + 1, n_facets)
    p = body.mesh.p
    if body.order == 1:
        L = np.linalg.norm(p[:, nodes[1]] - p[:, nodes[0]], axis=0)
        if body.model != "axisymmetric":
            return np.vstack([body.thickness * L / 2] * 2)
        r0, r1 = p[0, nodes[0]], p[0, nodes[1]]
        return np.vstack([2 * np.pi * L * (2 * r0 + r1) / 6, 2 * np.pi * L * (2 * r1 + r0) / 6])
    # quadratic shapes along the (possibly curved) facet, 4 Gauss points: exact when straight
    s, w = np.polynomial.legendre.leggauss(4)
    s, w = 0.5 * (s + 1.0), 0.5 * w
    phi = np.array([(1 - s) * (1 - 2 * s), 4 * s * (1 - s), s * (2 * s - 1)])
    dphi = np.array([4 * s - 3, 4 - 8 * s, 4 * s - 1])
    x = p[:, nodes]                                          # (2, 3, n_facets)
    pos = np.einsum("dkf,kg->dgf", x, phi)                   # (2, gauss, n_facets)
    jac = np.linalg.norm(np.einsum("dkf,kg->dgf", x, dphi), axis=0)
    weight = body.thickness if body.model != "axisymmetric" else 2 * np.pi * pos[0]
    share = np.einsum("kg,g,gf->kf", phi, w, weight * jac)   # (3, n_facets)
    half = 0.5 * share[1]
    return np.vstack([np.column_stack([share[0], half]).reshape(-1),
                      np.column_stack([half, share[2]]).reshape(-1)])


def _patch_facets(body, n, ends, loaded):
    """(2, n_segments) mask: which segment ends belong to the contact patch of the ``loaded`` nodes.

    ``n`` (2, n_segments) are the segments' outward normals; a "facet" below is
    a segment (a facet of P1/Q1, half a facet of P2/Q2).

    A facet with both ends loaded is in the patch. A loaded vertex also takes
    its other facets that continue the patch smoothly (normals within 45
    degrees of the patch's), so the patch edge of a curved surface keeps its
    full share while a corner does not take the side it is not pressed on;
    a loaded vertex with no patch facet (a point contact) takes all its facets.
    """
    both = loaded[ends[0]] & loaded[ends[1]]
    patch_n = np.zeros((2, body.mesh.p.shape[1]))
    for e in range(2):
        np.add.at(patch_n, (slice(None), ends[e, both]), n[:, both])
    has_patch = np.linalg.norm(patch_n, axis=0) > 0
    unit = patch_n / np.maximum(np.linalg.norm(patch_n, axis=0), 1e-300)
    take = np.zeros(ends.shape, dtype=bool)
    for e in range(2):
        j = ends[e]
        smooth = np.sum(n * unit[:, j], axis=0) > np.cos(np.pi / 4)
        take[e] = loaded[j] & (both | ~has_patch[j] | smooth)
    return take


def _face_shares(contact):
    """A 3D contact's check faces: their corner nodes (r, f), each corner's share
    ``int phi dA`` (r, f), m^2, and their outward unit normals (3, f); reference geometry.

    A triangle's corner takes a third of its area (exact for P1); a quad's
    corner the bilinear patch's ``int phi dA`` (a quarter of a parallelogram),
    by 2 x 2 Gauss points.
    """
    body = contact.a
    if body.order == 2:
        return _quadratic_face_shares(body, contact.facets_a)
    f = Surface(body.mesh, contact.facets_a)
    p = body.mesh.p
    if f.quads is None:
        A, B, C = (p[:, f.tri[k]] for k in range(3))
        cross = np.cross(B - A, C - A, axis=0)
        area = 0.5 * np.linalg.norm(cross, axis=0)
        return f.tri, np.vstack([area / 3.0] * 3), cross / (2.0 * area)
    x = p[:, f.quads]                                   # (3, 4, f), corners in cyclic order
    g = 0.5 * (1.0 + np.array([-1.0, 1.0]) / np.sqrt(3.0))
    share = np.zeros(f.quads.shape)
    for s1 in g:
        for s2 in g:
            phi = np.array([(1 - s1) * (1 - s2), s1 * (1 - s2), s1 * s2, (1 - s1) * s2])
            d1 = np.einsum("dkf,k->df", x, [-(1 - s2), 1 - s2, s2, -s2])
            d2 = np.einsum("dkf,k->df", x, [-(1 - s1), -s1, s1, 1 - s1])
            share += 0.25 * phi[:, None] * np.linalg.norm(np.cross(d1, d2, axis=0), axis=0)
    normal = np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 1], axis=0)
    return f.quads, share, normal / np.linalg.norm(normal, axis=0)


def _quadratic_face_shares(body, facets):
    """:func:`_face_shares` of a quadratic body: per facet its element's nodes (r, f), their
    quadratic shapes' ``int phi dA`` over the facet (zero off it; on a flat face P2's
    vertices 0 and mid-nodes A/3, Q2's 1/36, 1/9, 4/9 of A) and the outward normal."""
    # order 6: exact for the quadratic shapes on a flat (affine) face, ample on a curved one
    fb = FacetBasis(body.mesh, body.mesh.elem(), facets=facets, intorder=6)
    # the scalar basis's DOF k is node k (see _scalar_basis)
    share = np.array([np.sum(np.asarray(phi[0]) * fb.dx, axis=1) for phi in fb.basis])
    normal = fb.normals.mean(axis=2)
    return fb.element_dofs, share, normal / np.linalg.norm(normal, axis=0)


def _tributary_3d(contact, loaded):
    """:func:`tributary_areas` of a 3D contact: the faces' corner shares, and with
    ``loaded`` the same patch rule as in 2D (``_patch_facets``) over faces."""
    nodes, shares, n = _face_shares(contact)
    n_nodes = contact.a.mesh.p.shape[1]
    if loaded is not None:
        mask = np.zeros(n_nodes, dtype=bool)
        mask[contact.check_vertices[np.asarray(loaded, dtype=bool)]] = True
        # faces with every node loaded that a uniform pressure loads (a flat P2 face's
        # vertices take none of it: they need not be loaded)
        carries = shares > 1e-9 * shares.sum(axis=0)
        full = (mask[nodes] | ~carries).all(axis=0)
        patch_n = np.zeros((3, n_nodes))
        for r in range(nodes.shape[0]):
            np.add.at(patch_n, (slice(None), nodes[r, full]), n[:, full])
        norm = np.linalg.norm(patch_n, axis=0)
        unit = patch_n / np.maximum(norm, 1e-300)
        for r in range(nodes.shape[0]):
            j = nodes[r]
            smooth = np.sum(n * unit[:, j], axis=0) > np.cos(np.pi / 4)
            shares[r] *= mask[j] & (full | (norm[j] == 0) | smooth)
    area = np.zeros(n_nodes)
    for r in range(nodes.shape[0]):
        np.add.at(area, nodes[r], shares[r])
    return area[contact.check_vertices]


def tributary_areas(contact, loaded=None):
    """Per check vertex of ``contact``, the area its nodal force acts on, m^2.

    ``int phi_j dA`` over the contact facets of body ``a`` next to node ``j``
    (reference geometry): half of each facet's length times the thickness, or
    for an axisymmetric body ``2 pi L (2 r_j + r_other) / 6`` per facet; on a
    quadratic mesh the quadratic shapes' integrals (``L/6`` at a vertex,
    ``2L/3`` at a mid-node of a straight plane facet), so that a uniform
    pressure gives the same value at every node. In 3D the facets are the
    triangles (a third of the area per corner) or quads (the bilinear
    shapes' integrals) of ``surface_a``; on ``MeshTet2`` / ``MeshHex2`` the quadratic
    shapes' (zero at a flat P2 face's vertices; 1/36, 1/9, 4/9 of a flat Q2 face's area
    at its corners, mid-nodes and centre).

    Parameters
    ----------
    contact : Contact
    loaded : (n_check,) bool, optional
        Which check vertices carry force. Given, only the facets of the contact
        patch count (see ``_patch_facets``): a bar's end pressed on a wall
        gets the area of its end face, not of the sides that meet it there.

    Returns
    -------
    (n_check,) ndarray

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.model.meshes import bar
    >>> body = sc.ElasticBody(bar(1.0, 0.5, 2, 1), sc.Material(E=1.0, nu=0.0, rho=1.0),
    ...                       thickness=2.0)
    >>> c = sc.Contact(body, sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0)))
    >>> right = body.mesh.p[0, c.check_vertices] == 1.0     # the end pressed on the wall
    >>> float(tributary_areas(c).sum()), tributary_areas(c, right)[right].tolist()
    (6.0, [0.5, 0.5])
    """
    if contact.a.mesh.p.shape[0] == 3:
        return _tributary_3d(contact, loaded)
    body = contact.a
    ends = contact.check_segments
    shares = _segment_shares(contact)
    if loaded is not None:
        mask = np.zeros(body.mesh.p.shape[1], dtype=bool)
        mask[contact.check_vertices[np.asarray(loaded, dtype=bool)]] = True
        shares = shares * _patch_facets(body, contact.check_segment_normals, ends, mask)
    area = np.zeros(body.mesh.p.shape[1])
    for e in range(2):
        np.add.at(area, ends[e], shares[e])
    return area[contact.check_vertices]


def contact_pressure(result, k, i):
    """Contact pressure at the check vertices of body ``i`` at snapshot ``k``, Pa.

    The nodal contact force ``P`` of every contact whose check points lie on
    body ``i``, divided by the vertex's tributary area on the contact patch
    (:func:`tributary_areas` with the loaded vertices); zero at every other
    vertex. ``P`` is the W-weighted force of the step that ends at the snapshot.
    On a quadratic 3D body the areas are the quadratic shapes' (a uniform pressure
    comes out uniform), and a ``MeshTet2`` face's vertices, to which a uniform
    pressure gives no force, show the mean of the loaded mid-nodes beside them.

    Returns
    -------
    (n_vertices,) ndarray

    Examples
    --------
    >>> from skfem_contact.apps.paper import bar_scene
    >>> import skfem_contact as sc
    >>> res = sc.simulate(bar_scene(8), dt=1e-6, t_end=2e-5, fields_every=10)
    >>> p = contact_pressure(res, 1, 0)     # bar 1 at 10 us: about 40.2 N / 2e-4 m^2
    >>> round(float(p.max()) / 1e5, 1)
    2.0
    """
    scene = _need_scene(result, "contact_pressure")
    snap = _snapshot(result, k, "contact_pressure")
    body = scene.bodies[i]
    pressure = np.zeros(body.mesh.p.shape[1])
    passes = [(c, rows) for c, rows in zip(scene.contacts, snap["contact"])]
    # a second pass carries forces at b's nodes: b's own check points
    passes += [(c.reverse, rows["reverse"]) for c, rows in passes if rows.get("reverse")]
    for c, rows in passes:
        if c.a is not body or len(rows["vertices"]) == 0:
            continue
        force = np.zeros(body.mesh.p.shape[1])
        np.add.at(force, np.asarray(rows["vertices"], dtype=np.int64), np.asarray(rows["P"]))
        f = force[c.check_vertices]
        area = tributary_areas(c, loaded=f > 0.0)
        on = (f > 0.0) & (area > 0.0)
        p = np.zeros(f.size)
        p[on] = f[on] / area[on]
        pressure[c.check_vertices] += _zero_share_vertices(c, p, f)
    return pressure


def _zero_share_vertices(contact, p, f):
    """``p`` (per check vertex) with a P2 face's vertices given the mean pressure of the
    loaded mid-nodes beside them along the surface's edges: a uniform pressure puts no
    force on them (their ``int phi dA`` is zero on a flat face), so none is theirs to
    divide. A vertex that carries force ``f`` with no loaded mid-node beside it (a point
    contact) takes it over its share of the face's four linear triangles (A / 12 a face).
    Elsewhere ``p`` as it is."""
    body = contact.a
    if body.order != 2 or body.mesh.elem is not ElementTetP2:
        return p
    cv = contact.check_vertices
    nodes = body.facet_nodes(contact.facets_a)                  # corners, then side mid-nodes
    pairs = np.hstack([np.vstack([nodes[i], nodes[3 + i]]) for i in range(3)]
                      + [np.vstack([nodes[(i + 1) % 3], nodes[3 + i]]) for i in range(3)])
    at = np.searchsorted(cv, np.unique(pairs, axis=1))          # (vertex, mid-node), once each
    value = p[at[1]]
    total, count = np.zeros(p.size), np.zeros(p.size)
    np.add.at(total, at[0], value)
    np.add.at(count, at[0], value > 0.0)
    out = p.copy()
    vertex = cv < body.mesh.nvertices
    out[vertex] = np.where(count[vertex] > 0, total[vertex] / np.maximum(count[vertex], 1), 0.0)
    lone = vertex & (count == 0) & (f > 0.0)
    if lone.any():
        area = _quadratic_face_shares(body, contact.facets_a)[1].sum(axis=0)
        corner = np.zeros(body.mesh.p.shape[1])
        for i in range(3):
            np.add.at(corner, nodes[i], area / 12.0)
        out[lone] = f[lone] / corner[cv[lone]]
    return out


# ------------------------------------------------------------------- export
def _meshio():
    try:
        import meshio
    except ImportError as err:
        raise ImportError("exporting fields needs meshio: pip install meshio") from err
    return meshio


def _pad3(a):
    """(dim, n) -> (n, 3): VTK vectors have three components (z = 0 in 2D)."""
    return np.column_stack([a.T] + [np.zeros(a.shape[1])] * (3 - a.shape[0]))


def _stress_keys(dim):
    return ("von_mises", "xx", "yy", "zz", "xy") + (("yz", "xz") if dim == 3 else ())


def _point_data(result, k, i, basis):
    snap = result.fields[k]
    keys = _stress_keys(result.scene.dim)
    if result.scene.bodies[i].voigt is None:    # the user's own K: no stress to show
        s = dict.fromkeys(keys, np.full(basis.N, np.nan))
    else:
        s = nodal_stress(result, k, i, basis)
    data = {"displacement": _pad3(snap["displacement"][i]),
            "velocity": _pad3(snap["velocity"][i]), "von_mises": s["von_mises"]}
    data.update({f"stress_{c}": s[c] for c in keys[1:]})
    data["contact_pressure"] = contact_pressure(result, k, i)
    return data


#: VTK's (and meshio's) corner pairs of the mid-nodes of a ``tetra10`` and a
#: ``hexahedron27`` cell, in its node order after the corners (VTK_QUADRATIC_TETRA,
#: VTK_TRIQUADRATIC_HEXAHEDRON), and the hexahedron's faces of its nodes 20-25.
VTK_EDGES = {4: ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)),
             8: ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4),
                 (0, 4), (1, 5), (2, 6), (3, 7))}
VTK_HEX_FACES = ((0, 3, 7, 4), (1, 2, 6, 5), (0, 1, 5, 4), (3, 2, 6, 7), (0, 1, 2, 3),
                 (4, 5, 6, 7))


def _facet_of(mesh, corners, face):
    """Per element, the facet (of ``mesh.t2f``) whose vertices are ``corners[face]``."""
    want = np.sort(corners[list(face)], axis=0)
    out = np.full(corners.shape[1], -1)
    for f in mesh.t2f:
        hit = (np.sort(mesh.facets[:, f], axis=0) == want).all(axis=0)
        out[hit] = f[hit]
    return out


def _cells(mesh):
    """meshio's cells of ``mesh``: in 3D ``tetra``, ``hexahedron`` and the quadratic
    ``tetra10``, ``hexahedron27`` in VTK's node order (each mid-node found by its
    edge's corners, each face node by its face's: not by scikit-fem's local order),
    every tetrahedron positively oriented as VTK defines it."""
    if mesh.p.shape[0] == 3:
        hexa = mesh.t.shape[0] == 8
        if hexa:
            from skfem.io.meshio import HEX_MAPPING      # scikit-fem's hex corners -> VTK's order
            corners = mesh.t[HEX_MAPPING[:8]]
        else:
            # VTK's tetrahedron has 0-1-2 counter-clockwise seen from 3 (scikit-fem's may turn
            # either way): swap 1 and 2 of the others, their mid-nodes follow below
            corners = mesh.t.copy()
            x = mesh.p[:, corners]
            turned = np.einsum("in,in->n", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], axis=0),
                               x[:, 3] - x[:, 0]) < 0.0
            corners[1:3, turned] = corners[2:0:-1, turned]
        if mesh.elem not in (ElementTetP2, ElementHex2):
            return [("hexahedron" if hexa else "tetra", corners.T.astype(np.int64))]
        nv, ne = mesh.nvertices, mesh.edges.shape[1]
        mids = [nv + edge_index(mesh, corners[a], corners[b]) for a, b in VTK_EDGES[len(corners)]]
        if not hexa:
            return [("tetra10", np.vstack([corners] + mids).T.astype(np.int64))]
        faces = [nv + ne + _facet_of(mesh, corners, f) for f in VTK_HEX_FACES]
        centre = nv + ne + mesh.facets.shape[1] + np.arange(mesh.t.shape[1])
        return [("hexahedron27",
                 np.vstack([corners] + mids + faces + [centre]).T.astype(np.int64))]
    lin = _linear_mesh(mesh)
    return [("quad" if lin.t.shape[0] == 4 else "triangle", lin.t.T.astype(np.int64))]


def _folder(folder):
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"folder: {str(folder)!r} exists and is not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _write_pvd(path, entries):
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "<Collection>"]
    lines += [f'<DataSet timestep="{t:.17g}" group="" part="{part}" name={quoteattr(name)} '
              f'file={quoteattr(file)}/>' for t, part, name, file in entries]
    lines += ["</Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines))


def export_vtk(result, folder, basename="run"):
    """Write the deformed meshes of every body at every snapshot for ParaView.

    Files: ``{basename}_{body}_{snapshot}.vtu`` (``body`` is the body's index,
    ``snapshot`` zero-padded) and ``{basename}.pvd``, a collection listing
    every VTU with its time and with the body as its part, so ParaView opens
    the whole run as one time series with a block per body. The points are the
    deformed nodes (z = 0 in 2D; in 3D ``X + R r0 + R v``). Cells: triangles
    and quads (a quadratic 2D mesh's mid-nodes are points, its cells drawn straight),
    in 3D tetrahedra and hexahedra, linear or quadratic (``tetra10``,
    ``hexahedron27``, VTK's node order). Point data: ``displacement`` and
    ``velocity`` (global, rigid motion included, 3 components, m and m/s),
    ``stress_xx``, ``stress_yy``, ``stress_xy``, ``stress_zz`` (in 3D also
    ``stress_yz``, ``stress_xz``) and ``von_mises`` (:func:`nodal_stress`, Pa)
    and ``contact_pressure`` (:func:`contact_pressure`, Pa).

    Parameters
    ----------
    result : Result
        The in-memory result of ``simulate(..., fields_every=N)``.
    folder : str or pathlib.Path
        Created if missing.
    basename : str
        Prefix of the file names.

    Returns
    -------
    pathlib.Path
        The ``.pvd`` file.

    Raises
    ------
    ValueError
        Without snapshots, without a scene (a loaded result), or if ``folder``
        is an existing file.
    ImportError
        If meshio is missing (``pip install meshio``).

    Examples
    --------
    >>> import tempfile
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> res = sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5, fields_every=5)
    >>> export_vtk(res, tempfile.mkdtemp()).name
    'run.pvd'
    """
    scene = _need_scene(result, "export_vtk")
    fields = _need_fields(result, "export_vtk")
    if not isinstance(basename, str) or not basename or "/" in basename:
        raise ValueError(f"basename must be a non-empty file name prefix, got {basename!r}")
    folder = _folder(folder)
    meshio = _meshio()
    width = len(str(len(fields) - 1))
    entries = []
    for i, body in enumerate(scene.bodies):
        basis, cells = _scalar_basis(body), _cells(body.mesh)
        for k, snap in enumerate(fields):
            name = f"{basename}_{i}_{k:0{width}d}.vtu"
            points = _pad3(body.mesh.p + snap["displacement"][i])
            meshio.write(folder / name, meshio.Mesh(points, cells,
                                                    point_data=_point_data(result, k, i, basis)))
            entries.append((snap["t"], i, scene.body_names[i], name))
    pvd = folder / f"{basename}.pvd"
    _write_pvd(pvd, sorted(entries, key=lambda e: (e[0], e[1])))
    return pvd


def _merged(scene):
    """All bodies as one reference mesh: points, cells by type, and vertex offsets."""
    offsets = np.concatenate([[0], np.cumsum([b.mesh.p.shape[1] for b in scene.bodies])])
    points = np.vstack([_pad3(b.mesh.p) for b in scene.bodies])
    cells = [(kind, conn + off) for b, off in zip(scene.bodies, offsets)
             for kind, conn in _cells(b.mesh)]
    return points, cells, offsets


def export_xdmf(result, path):
    """Write every snapshot of all bodies as one XDMF time series (with its HDF5 file).

    The bodies are merged into one mesh in the reference configuration; the
    point data are those of :func:`export_vtk` plus ``body`` (the body index).
    In ParaView apply *Warp By Vector* with ``displacement`` to see the motion.

    Parameters
    ----------
    result : Result
        The in-memory result of ``simulate(..., fields_every=N)``.
    path : str or pathlib.Path
        File name ending in ``.xdmf``; the ``.h5`` goes beside it.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ImportError
        If h5py is missing (``pip install skfem-contact[xdmf]``).
    ValueError
        Without snapshots or scene, or on a bad ``path``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> res = sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5, fields_every=5)
    >>> export_xdmf(res, pathlib.Path(tempfile.mkdtemp()) / "bars.xdmf").suffix  # doctest: +SKIP
    '.xdmf'
    """
    scene = _need_scene(result, "export_xdmf")
    fields = _need_fields(result, "export_xdmf")
    path = Path(path)
    if path.suffix != ".xdmf" or not path.parent.is_dir():
        raise ValueError(f"path must end in .xdmf and sit in an existing folder, got {str(path)!r}")
    try:
        import h5py  # noqa: F401  (meshio's XDMF writer imports it itself, late)
    except ImportError as err:
        raise ImportError("export_xdmf needs h5py: pip install skfem-contact[xdmf]") from err
    meshio = _meshio()
    points, cells, offsets = _merged(scene)
    body_id = np.repeat(np.arange(len(scene.bodies)), np.diff(offsets)).astype(float)
    bases = [_scalar_basis(b) for b in scene.bodies]
    path = path.resolve()
    with _xdmf_writer(meshio, path) as writer:
        writer.write_points_cells(points, cells)
        for k, snap in enumerate(fields):
            parts = [_point_data(result, k, i, bases[i]) for i in range(len(scene.bodies))]
            data = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
            data["body"] = body_id
            writer.write_data(snap["t"], point_data=data)
    return path


def _xdmf_writer(meshio, path):
    """meshio's XDMF time-series writer for ``path``, its .h5 beside the .xdmf.

    meshio 5.3 opens the .h5 as ``stem + ".h5"``, in the working directory; the
    .xdmf names it without a folder, so it must sit beside it. Changing the
    working directory instead changed it for the whole process.
    """
    class Writer(meshio.xdmf.TimeSeriesWriter):
        def __enter__(self):
            import h5py
            self.h5_filename = str(self.filename.with_suffix(".h5"))
            self.h5_file = h5py.File(self.h5_filename, "w")
            return self

    return Writer(path)
