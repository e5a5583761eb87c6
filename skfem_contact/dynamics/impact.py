"""The impact law: the paper's velocity jumps, or a mass matrix without mass at the contact.

``impact="jumps"`` (the paper, the default)
    The contact nodes keep their mass; at impact their velocity jumps by
    ``Mc^{-1} D^T S`` (paper eqs 98-101). The jump removes kinetic energy in
    proportion to the mass of the contact nodes: O(h) per impact.

``impact="redistribution"``
    The mass of every node that can carry a contact force (the check points
    of every contact and, for an elastic target, its segment nodes) is moved
    onto the body's other nodes, after Khenous, Laborde & Renard (Eur. J.
    Mech. A/Solids 27 (2008) 918-932). A massless node needs no velocity
    jump (``Mc^{-1}`` does not exist), and the trapezoidal rule then keeps the
    energy in persistent contact. What it still loses is the work of the
    force over the gap a point had at the start of the step in which it
    closes, ``P g`` (KLR's ``lambda_{n+1} g_n``): nothing where contact closes
    at a step's start, O(h) otherwise (a third of the jumps' loss on a bar
    at a wall at CFL 1). tests/test_impact_option.py checks that balance.

How the mass is moved (our construction; KLR obtain theirs from an
optimisation under the same constraints). Each massless node ``k`` lends its
kinetic energy to a patch of donors ``j`` (the nearest rings of other nodes,
grown until they span the plane): the energy is evaluated as if ``k`` moved
with the patch's mass-weighted mean velocity. With ``E`` that map (identity
on the other nodes, zero columns at the massless ones), per component,

    M' = E^T M E + D.

``E 1 = 1``, so ``E^T M E`` keeps the total mass and the momentum of every
rigid translation exactly. The donors lie inside the body, so it moves the
centre of mass inwards (by about ``m_k h / m``) and changes the inertia; the
diagonal ``D`` on the other nodes, a smooth modulation ``w_j (b0 + b1 x_j +
b2 y_j + b3 r_j^2)``, puts back the moments the body's rigid modes see: both
first moments (the centre of mass, the frame's origin) of a free body, and
the polar moment of one that turns; the axial moment of an axisymmetric
body; nothing but the mass of a supported one. So ``M0`` and the mean-axis
rows ``M1 = Phi^T M'`` are those of the body (to round-off). The modulation falls as ``1/n^2`` (``n``
elements across): +-1 % for the first moment of a 20-element bar, but the
polar moment of a coarse slender body needs tens of percent.
``E^T M E`` is a congruence, so positive semidefinite with zero rows exactly
at the massless DOFs; that ``M'`` stays positive definite on the other DOFs
is checked (Cholesky-like pivots). Where it would not (most of the mass on
contact nodes, e.g. a coarse body whose whole boundary can touch), the
affine extension below is used instead: it keeps every moment by itself and
is definite by construction. ``K* = (2/dt^2) M'
+ theta2 K`` is then SPD: a null vector of ``M'`` lives on the massless nodes
alone, where ``K`` has no rigid mode.

Why a patch mean and not an exact affine extension: an extension exact for
``1, x, y`` (``E^T M E`` alone would then keep every moment) must
extrapolate from inside the body, weights ``(2, -1)`` along the normal,
which puts four times the moved mass on the node behind the surface. That
mass step rings: the steel bar at the wall rebounded at 95.6 m/s instead of
98.0 m/s (20 elements). Wider patches rebound better still (98.6 m/s with
four rings) but smear the contact force (its standard deviation on the wall
grows from 0.009 to 0.016 of the exact force): the nearest spanning patch
is the compromise.

The same construction serves consistent and lumped mass. A lumped ``M``
does not stay diagonal: each massless node adds a small dense block over its
donors. A diagonal ``M' >= 0`` could not keep the centre of mass (positive
masses inside a body cannot have their centroid on its surface).
"""
import numpy as np
import scipy.sparse as sp

#: The impact laws ``simulate`` accepts.
IMPACT_LAWS = ("jumps", "redistribution")


def check_impact(impact, scene=None, te=None):
    """Refuse an unknown impact law, or redistribution where it cannot hold.

    Raises ``ValueError`` naming ``impact`` for a contact in which neither
    side has a deformable node (a rigid body on an obstacle or on another
    rigid body: no node can be massless, so only a jump can stop it), and for
    a conditionally stable time element (a massless node's frequency is
    infinite).
    """
    if impact not in IMPACT_LAWS:
        raise ValueError(f"impact must be one of {IMPACT_LAWS}, got {impact!r}")
    if impact != "redistribution":
        return
    if te is not None and not te.unconditionally_stable:
        raise ValueError(f"impact='redistribution' needs an unconditionally stable time element "
                         f"(massless nodes have infinite frequencies); (beta, gamma) = "
                         f"({te.beta}, {te.gamma}) is only conditionally stable")
    if scene is not None and scene.dim == 3:
        # its donor patches and rigid modes are plane ones: a 3D node graph read memory
        # never written (a new user's trial: a different error every run)
        raise ValueError("impact='redistribution' is plane and axisymmetric only; a 3D "
                         "scene takes impact='jumps'")
    for c in (scene.contacts if scene is not None else ()):
        if not c.a.deformable and not (c.elastic_target and c.b.deformable):
            raise ValueError(f"impact='redistribution' needs a deformable side in every contact; "
                             f"{c!r} has none (use impact='jumps')")


def massless_nodes(scene, body):
    """Nodes of ``body`` that can carry a contact force: they lose their mass."""
    nodes = [c.check_vertices for c in scene.contacts if c.a is body]
    nodes += [c.segment_vertices for c in scene.contacts if c.elastic_target and c.b is body]
    return np.unique(np.concatenate(nodes)) if nodes else np.zeros(0, dtype=np.int64)


def _node_graph(body):
    """Sparse node adjacency (nodes sharing an element), every node of ``mesh.p``."""
    node_of_dof = np.empty(body.basis.N, dtype=np.int64)
    node_of_dof[body.node_dofs[0]] = np.arange(body.node_dofs.shape[1])
    node_of_dof[body.node_dofs[1]] = np.arange(body.node_dofs.shape[1])
    elem = node_of_dof[body.basis.element_dofs]         # both components: repeats are harmless
    k = elem.shape[0]
    rows = np.repeat(elem, k, axis=0).ravel()
    cols = np.tile(elem, (k, 1)).ravel()
    n = body.node_dofs.shape[1]
    return sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n))


def donor_patches(body, massless):
    """``{k: donors}``: for each massless node, the nodes that take its mass.

    The nearest rings of other nodes around ``k`` (by element adjacency),
    grown until they span the plane (three not on a line): a patch with depth
    into the body, the same rule on every mesh. Where no patch spans it (a
    body one element thick, touching along a whole side) the nearest ring
    with other nodes is taken. Raises ``ValueError`` naming ``impact`` if
    the body has no other node.
    """
    A = _node_graph(body)
    is_massless = np.zeros(A.shape[0], dtype=bool)
    is_massless[massless] = True
    p = body.mesh.p
    out = {}
    for k in massless:
        seen = np.zeros(A.shape[0], dtype=bool)
        seen[k] = True
        front, nearest = np.array([k]), None
        while True:
            nxt = np.unique(A[front].indices)
            nxt = nxt[~seen[nxt]]
            if nxt.size == 0:
                if nearest is None:
                    raise ValueError(f"impact='redistribution': {body!r} has no node off its "
                                     f"contact surfaces to carry their mass")
                out[int(k)] = nearest
                break
            seen[nxt] = True
            front = nxt
            donors = np.flatnonzero(seen & ~is_massless)
            nearest = donors if nearest is None and donors.size else nearest
            if _spans_plane(p[:, donors]):
                out[int(k)] = donors
                break
    return out


def _spans_plane(x):
    if x.shape[1] < 3:
        return False
    d = x - x.mean(axis=1, keepdims=True)
    s = np.linalg.svd(d, compute_uv=False)
    return s[-1] > 1e-6 * s[0]


def extension_operator(body, massless, affine=False):
    """The (N, N) DOF map ``E``: identity off the massless nodes; there, the donors' mean.

    The mean is mass-weighted (the diagonal of ``M``): a massless node moves
    with its patch's momentum. With ``affine`` the weights are instead the
    minimum-norm ones exact for ``1, x, y`` (an extrapolation from the patch).
    """
    N = body.basis.N
    keep = np.ones(N, dtype=bool)
    keep[body.node_dofs[:, massless].ravel()] = False
    I, J, X = [np.flatnonzero(keep)], [np.flatnonzero(keep)], [np.ones(int(keep.sum()))]
    diag = body.M_full.diagonal()
    for k, donors in donor_patches(body, massless).items():
        for c in range(2):
            dofs = body.node_dofs[c, donors]
            I.append(np.full(donors.size, body.node_dofs[c, k]))
            J.append(dofs)
            X.append(_affine_weights(body.mesh.p, k, donors) if affine
                     else diag[dofs] / diag[dofs].sum())
    return sp.csr_matrix((np.concatenate(X), (np.concatenate(I), np.concatenate(J))), shape=(N, N))


def _affine_weights(p, k, donors):
    d = p[:, donors] - p[:, [k]]
    P = np.column_stack([np.ones(donors.size), (d / np.abs(d).max()).T])
    return P @ np.linalg.solve(P.T @ P, np.array([1.0, 0.0, 0.0]))


def redistributed_mass(body, massless, labels=("x", "y", "theta")):
    """``(M', variant)``: ``E^T M E + D`` on all DOFs of ``body``, no mass at the ``massless`` nodes.

    ``variant`` says which was built: ``"patch mean"`` (the default), or
    ``"affine"`` where the correction ``D`` would make ``M'`` indefinite.

    ``E^T M E`` keeps the total mass and the momentum of every rigid
    translation (``E 1 = 1``); the diagonal ``D`` on the other nodes restores
    the centre of mass and the rotary inertia. Raises ``ValueError`` naming
    ``impact`` if the result is not positive definite off the massless DOFs.
    """
    if len(massless) == 0:
        return body.M_full, "unchanged"
    E = extension_operator(body, massless)
    M = (E.T @ body.M_full @ E).tocsr()
    D = moment_correction(body, massless, M, labels)
    if D is not None and _definite(body, massless, _symmetric(M + D)):
        return _symmetric(M + D), "patch mean"
    # Most of the mass on the contact nodes (a body whose whole boundary can touch, on
    # a coarse mesh): the diagonal correction would need negative masses. The affine
    # extension keeps every moment by itself and is definite by construction.
    if not all(_spans_plane(body.mesh.p[:, d]) for d in donor_patches(body, massless).values()):
        raise ValueError(f"impact='redistribution': the redistributed mass of {body!r} is not "
                         f"positive definite off its contact nodes (too few nodes off them)")
    E = extension_operator(body, massless, affine=True)
    M = _symmetric(E.T @ body.M_full @ E)
    if not _definite(body, massless, M):      # not expected: a congruence of an SPD M
        raise ValueError(f"impact='redistribution': the redistributed mass of {body!r} is not "
                         f"positive definite off its contact nodes")
    return M, "affine"


def _symmetric(M):
    M = (0.5 * (M + M.T)).tocsr()          # exact symmetry: the solvers factor it as SPD
    M.eliminate_zeros()
    return M


def _kept_moments(body, labels):
    """Which of (mass, S_y, S_x, J) the equations of motion of ``body`` see.

    Its rigid modes do: ``M0 = Phi^T M Phi`` and the mean-axis rows. A free
    plane body needs its centre and polar moment (also where the rotation
    switch leaves the rotation out: the same mass either way), an
    axisymmetric body its axial moment; a supported body none but its mass,
    which ``E`` keeps. (On a coarse slender body the polar moment's
    correction is the large one: tens of percent of the nodal masses.)
    """
    if not labels and body.angular_velocity == 0.0:
        return [0]
    if body.model == "axisymmetric":
        return [0, 1]
    # a plane body that could turn keeps its polar moment whether or not the rotation
    # switch gave it a rotation: the mass must not depend on a switch (issue 17), and
    # with it, a disk pushed by a plane moved 14 % apart with rotation forced on
    return [0, 1, 2, 3]


def _moments(body, M):
    """``(m, S_y, S_x, J)``: mass, first moments and polar moment about the body's COM."""
    M0 = body.rigid_mass(("x", "y", "theta"), M)
    return np.array([M0[0, 0], -M0[0, 2], M0[1, 2], M0[2, 2]])


def moment_correction(body, massless, M, labels=("x", "y", "theta")):
    """The diagonal ``D`` (both components alike) with ``Phi^T (M + D) Phi = Phi^T M_body Phi``
    for the moments the body's rigid modes see (:func:`_kept_moments`).

    ``D_j = w_j (b0 + b1 x_j + b2 y_j + b3 r_j^2)`` on the nodes that keep
    mass (``w``: their diagonal mass, coordinates about the COM): a smooth
    modulation whose coefficients match the kept moments. ``None`` if the
    nodes that keep mass cannot carry them (all on one line).
    """
    use = _kept_moments(body, labels)
    if len(use) == 1:
        return sp.csr_matrix(M.shape)          # E 1 = 1 kept the mass: nothing else enters
    target = (_moments(body, body.M_full) - _moments(body, M))[use]
    keep = np.setdiff1d(np.arange(body.node_dofs.shape[1]), massless)
    x = body.mesh.p[:, keep] - body.com[:, None]
    s = np.abs(x).max()
    w = M.diagonal()[body.node_dofs[0, keep]]
    P = np.column_stack([np.ones(keep.size), x[1] / s, x[0] / s, (x[0]**2 + x[1]**2) / s**2])[:, use]
    # what D adds to (m, S_y = sum D y, S_x = sum D x, J = sum D r^2), per unit of each
    # coefficient, in lengths of s: the moments' own units made the condition number grow
    # as s^4 (a scene scaled by 1e6 fell back to the affine extension)
    units = np.array([1.0, s, s, s**2])[use]
    A = P.T @ (w[:, None] * P)
    if np.linalg.cond(A) > 1e10:
        return None
    d = w * (P @ np.linalg.solve(A, target / units))
    idx = body.node_dofs[:, keep].ravel()
    N = body.basis.N
    return sp.csr_matrix((np.tile(d, 2), (idx, idx)), shape=(N, N))


def _definite(body, massless, M):
    """Positive pivots of ``M`` off the massless DOFs (an SPD matrix factors without pivoting)."""
    import scipy.sparse.linalg as spla
    off = np.setdiff1d(body.free_dofs, body.node_dofs[:, massless].ravel())
    try:
        lu = spla.splu(M[off][:, off].tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options=dict(SymmetricMode=True))
    except RuntimeError:
        return False
    # positive by a margin: a pivot at round-off (a nodal mass the correction brought to
    # ~0) decided the variant by the scene's scale (patch mean at 1, affine at 1e6)
    piv = lu.U.diagonal()
    return bool(np.all(piv > 1e-10 * np.abs(piv).max(initial=0.0)))


def body_mass_matrices(scene, impact, labels):
    """Per body, ``(M_full, M_free, variant)``: the mass the impact law calls for, on all and free DOFs.

    ``labels`` are the bodies' rigid DOFs: they decide which moments are kept
    beyond the mass (see :func:`_kept_moments`).
    """
    out = []
    for b, lab in zip(scene.bodies, labels):
        if impact == "redistribution" and b.deformable:
            M, variant = redistributed_mass(b, massless_nodes(scene, b), lab)
            f = b.free_dofs
            out.append((M, M[f][:, f].tocsr(), variant))
        else:
            out.append((b.M_full, b.M, "body"))
    return out
