"""Scene: bodies, contacts and loads; decides which effects exist, and why."""
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree
from skfem import FacetBasis, asm

from .bodies import ElasticBody, boundary_facets, check_on_boundary
from .models import finite_vector
from .contact import Contact, auto_contacts
from .naming import scene_names
from .obstacles import RigidPlane


def _mirror_map(points, center, axis, tol):
    """Index of each point's mirror image about ``center + s*axis``, or None if one is missing."""
    if points.shape[1] == 0:
        return np.zeros(0, dtype=int)
    rel = points - center[:, None]
    perp = np.array([-axis[1], axis[0]])
    mirrored = center[:, None] + np.outer(axis, axis @ rel) - np.outer(perp, perp @ rel)
    dist, idx = cKDTree(points.T).query(mirrored.T)
    return idx if np.all(dist <= tol) else None


def _same_cells(cells, image):
    """True if the cells (k, n) mapped vertex by vertex through ``image`` are the same set."""
    before = {tuple(sorted(c)) for c in cells.T}
    return {tuple(sorted(image[c])) for c in cells.T} == before


def _symmetric_body(body, center, axis, tol):
    """True if the mesh (vertices, nodes and elements) is its own mirror image.

    Vertices alone are not enough: a structured triangle mesh whose diagonals
    all lean one way has symmetric vertices but an asymmetric stiffness.
    """
    mesh = body.mesh
    image = _mirror_map(mesh.p, center, axis, tol)
    return (image is not None and _same_cells(mesh.t, image)
            and _mirror_map(body.basis.doflocs, center, axis, tol) is not None
            and body.mirror_invariant(image, axis))     # an anisotropic C may not be


def _symmetric_facets(mesh, facets, center, axis, tol):
    """True if the facet set ``facets`` of ``mesh`` is its own mirror image."""
    image = _mirror_map(mesh.p, center, axis, tol)
    return image is not None and _same_cells(mesh.facets[:, facets], image)


class Scene:
    """Bodies, the contacts between them, and global loads.

    Parameters
    ----------
    bodies : sequence of ElasticBody
    contacts : sequence of Contact, or "auto"
        The contacts; or ``"auto"``: one ``Contact(A, B)`` for every pair of
        bodies (two passes: the nodes of each against the other's
        surface) and one for every body and obstacle, each on the whole
        boundary (see
        :func:`skfem_contact.model.contact.auto_contacts` for the order).
        Pairs that cannot touch within a step cost no rows: the broad phase
        (:func:`skfem_contact.dynamics.system.linearize`) finds the close ones
        through a KD-tree of the bodies' bounding circles. A contact
        between two elastic bodies checks both ways by default; listed with
        its mirror image (``Contact(a, b)`` and ``Contact(b, a)`` on the
        same surfaces), each runs its one pass, as it did before two passes
        were the default.
    obstacles : sequence of rigid obstacles, optional
        With ``contacts="auto"`` only: the ``RigidPlane``, ``RigidDisk`` or
        ``ImplicitSurface`` objects every body may touch.
    gravity : (2,) float, optional
        Gravitational acceleration, m/s^2, acting on every body.
    friction : float, optional
        With ``contacts="auto"`` only: Coulomb's coefficient of every contact
        made (default 0, frictionless).

    Attributes
    ----------
    body_names, contact_names : list of str
        Each body's and contact's ``name=``, or an automatic one ("body 0",
        "bar 1-bar 2"; see :func:`skfem_contact.model.naming.scene_names`); unique.
    obstacles : list
        The obstacles given with ``contacts="auto"`` (empty otherwise).

    Notes
    -----
    **Piles settle slowly.** Nothing in the model dissipates but the impact
    law and the damping given: without friction (``friction=0``, the
    default) a disk rocking or sliding on its neighbours loses nothing, and each disk rings as a stiff
    spring between them. In persistent contact the rows re-pick their closest
    vertex or segment as the disks rock, and every point that closes gets a
    velocity jump: a damped pile jumps on nearly every step (each jump costs a
    solve). Give the deformation Rayleigh damping, ``ElasticBody(...,
    damping=(0, beta))`` with beta between ``dt`` and ``10 dt`` s: on a pile of
    10 disks dropped into a box, after 1 s the kinetic energy was 15 % of its
    peak undamped, 2.5 % with beta = dt and 1 % with beta = 10 dt (velocity
    jumps on 83 %, 92 % and 93 % of the steps). Keep ``impact="jumps"``, whose
    O(h) loss is the only dissipation of the rigid motion, and stop on a
    condition of your own (``evolve``, ``callback``). The README's section
    "Scenes of many bodies" has the table.

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.model.meshes import bar
    >>> steel = sc.Material(E=0.206e12, nu=0.0, rho=0.785e4)
    >>> b1 = sc.ElasticBody(bar(0.08, 0.01, 4), steel, model="plane_stress",
    ...                     thickness=0.02, velocity=(0.01, 0.0))
    >>> b2 = sc.ElasticBody(bar(0.16, 0.01, 8, origin=(0.08, 0.0)), steel,
    ...                     model="plane_stress", thickness=0.02)
    >>> scene = sc.Scene([b1, b2], contacts=[sc.Contact(b1, b2, "right", "left")])
    >>> scene.rigid_labels()
    [('x', 'y'), ('x', 'y')]

    Every pair and the floor, paired automatically:

    >>> floor = sc.RigidPlane(point=(0.0, -0.01), normal=(0.0, 1.0))
    >>> auto = sc.Scene([b1, b2], contacts="auto", obstacles=[floor], gravity=(0.0, -9.81))
    >>> auto.contact_names
    ['body 0-body 1', 'body 0-plane', 'body 1-plane']
    """

    def __init__(self, bodies, contacts=(), gravity=None, obstacles=None, friction=None):
        self.bodies = list(bodies)
        if not self.bodies:
            raise ValueError("bodies must hold at least one body")
        for b in self.bodies:
            if not isinstance(b, ElasticBody):
                raise ValueError(f"bodies: expected ElasticBody, got {type(b)}")
        if len({id(b) for b in self.bodies}) != len(self.bodies):
            raise ValueError("bodies: the same body is listed twice")
        dims = {b.kinematics.dim for b in self.bodies}
        if len(dims) > 1:
            raise ValueError("bodies: a scene holds 2D or 3D bodies, not both")
        #: the dimension of the scene's bodies, 2 or 3
        self.dim = dims.pop()
        if isinstance(contacts, str):
            if contacts != "auto":
                raise ValueError(f"contacts must be a sequence of Contact or 'auto', got {contacts!r}")
            self.obstacles = list(obstacles or ())
            contacts = auto_contacts(self.bodies, self.obstacles,
                                     0.0 if friction is None else friction)
        elif obstacles is not None:
            raise ValueError("obstacles: only with contacts='auto' (explicit contacts name "
                             "their obstacles themselves)")
        elif friction is not None:
            raise ValueError("friction: only with contacts='auto' (an explicit Contact takes "
                             "its own friction=)")
        else:
            self.obstacles = []
        self.contacts = list(contacts)
        members = {id(b) for b in self.bodies}
        for c in self.contacts:
            if not isinstance(c, Contact):
                raise ValueError(f"contacts: expected Contact, got {type(c)}")
            for body in (c.a,) + ((c.b,) if c.elastic_target else ()):
                if id(body) not in members:
                    raise ValueError("contacts: a contact names a body that is not in bodies")
        # what the CSV columns and plots call each body and contact (unique; refused if given twice)
        self.body_names, self.contact_names = scene_names(self.bodies, self.contacts)
        self.gravity = None if gravity is None else finite_vector("gravity", gravity, self.dim)
        for c in self.contacts:
            self._check_contact(c)
        #: per contact, its second pass (``b``'s nodes against ``a``'s surface) or None;
        #: None too for a contact left at its default passes whose mirror image is listed:
        #: the pair checks both ways already, and two passes each would pose each row twice
        self.second_passes = [None if c.passes_default and any(c.mirrors(o) for o in self.contacts)
                              else c.reverse for c in self.contacts]
        if self.gravity is not None and any(b.model == "axisymmetric" for b in self.bodies) \
                and abs(self.gravity[0]) > 1e-12 * np.linalg.norm(self.gravity):
            raise ValueError("gravity: with an axisymmetric body it must act along the axis, "
                             f"(0, g_z); got {tuple(self.gravity)} (a radial gravity is not "
                             "axisymmetric)")

    @staticmethod
    def _check_contact(c):
        """Contact surfaces on the boundary; an axisymmetric body's obstacle axisymmetric."""
        check_on_boundary(c.a.mesh, c.facets_a, "surface_a")
        if c.elastic_target:
            check_on_boundary(c.b.mesh, c.facets_b, "surface_b")
            if (c.a.model == "axisymmetric") != (c.b.model == "axisymmetric"):
                raise ValueError("contacts: an axisymmetric body cannot touch a plane body")
            return
        if c.a.model != "axisymmetric":
            return
        if isinstance(c.b, RigidPlane) and abs(c.b.normal[0]) > 1e-12:
            raise ValueError(f"contacts: a plane against an axisymmetric body must be normal to "
                             f"the axis, normal=(0, +-1); got {tuple(c.b.normal)} (a tilted "
                             "plane is a cone in (r, z))")
        if getattr(c.b, "position", None) is not None and not isinstance(c.b, RigidPlane):
            raise ValueError("contacts: an obstacle of an axisymmetric body with a prescribed "
                             "position must be a RigidPlane (normal to the axis: only its axial "
                             "motion counts); a curved one could move off the axis")
        v = c.b.velocity
        if abs(v[0]) > 1e-12 * np.linalg.norm(v):
            raise ValueError(f"contacts: an obstacle of an axisymmetric body can only move along "
                             f"the axis, velocity=(0, v_z); got {tuple(v)}")

    @cached_property
    def _positions(self):
        """id(body) -> its index; derived from ``bodies`` (left out of checkpoint fingerprints)."""
        return {id(b): i for i, b in enumerate(self.bodies)}

    def index(self, body):
        """Position of ``body`` in ``bodies`` (a dict look-up: the step asks for it per contact).

        Raises
        ------
        ValueError
            If ``body`` is not one of the scene's bodies.
        """
        i = self._positions.get(id(body))
        if i is None or i >= len(self.bodies) or self.bodies[i] is not body:
            # ids change when a scene is copied or unpickled: look again, then refuse
            self.__dict__.pop("_positions", None)
            i = self._positions.get(id(body))
            if i is None:
                raise ValueError(f"body: {body!r} is not in this scene's bodies")
        return i

    def initial_poses(self):
        """List of ``(X_G, theta)`` at t = 0: the reference COM and zero rotation (in 3D
        the identity matrix)."""
        return [(b.com.copy(), 0.0 if self.dim == 2 else np.eye(3)) for b in self.bodies]

    # -- effects -----------------------------------------------------------
    def _loads(self, body):
        """``(name, F)`` for each constant load of ``body``: global frame, all DOFs, N."""
        out = []
        if body.body_force is not None and not callable(body.body_force):
            out.append(("body_force", asm(body.kinematics.load(body.body_force),
                                          body.basis)))
        for key, trac in body.tractions.items():
            if callable(trac):
                continue
            fb = FacetBasis(body.mesh, body.basis.elem,
                            facets=boundary_facets(body.mesh, key, "tractions"))
            out.append((f"tractions[{key!r}]", asm(body.kinematics.load(trac), fb)))
        if self.gravity is not None:
            out.append(("gravity", body.M_full @ (body._translations @ self.gravity)))
        return out

    def _load_with_moment(self, body):
        """Name of the load with the largest moment about the reference COM, or None
        if together they have none.

        The moment is the loads' work on the rotation mode, ``Phi_theta . F``, the
        very entry the rigid equations receive; zero to round-off (1e-12 of
        ``sum |F| x size``) counts as zero. Only the total matters to the rigid
        motion (equal shears on opposite faces cancel). A load in time,
        ``B f(t)``, cancels nothing at every t: it is torque-free only if each
        unit load in ``B`` has no moment, whatever ``f`` does.
        """
        rots = body.rigid_modes(body.kinematics.rotations or ("theta",), free=False).T
        for name, _, B in body.time_loads:
            if any(np.any(np.abs(rot @ B) > 1e-12 * np.abs(B).sum(axis=0) * body.size)
                   for rot in rots):
                return name
        loads = self._loads(body)
        if not loads:
            return None
        # per load its moment about each rotation axis (one in the plane, three in 3D)
        moments = np.array([[rot @ F for rot in rots] for _, F in loads])
        scale = sum(np.abs(F).sum() for _, F in loads) * body.size
        if np.abs(moments.sum(axis=0)).max() <= 1e-12 * scale:
            return None
        return loads[int(np.argmax(np.abs(moments).max(axis=1)))][0]

    def _components(self):
        """``(group, contacts)``: per body the label of the bodies linked to it through
        contacts (itself included), and per label those contacts.

        One pass of union-find over the contacts: a pile of n bodies paired
        automatically has n (n - 1) / 2 contacts, and a search per body over them
        cost O(n^3).
        """
        parent = list(range(len(self.bodies)))

        def root(i):
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i
        ends = []
        for c in self.contacts:
            ia = self.index(c.a)
            if c.elastic_target:
                parent[root(ia)] = root(self.index(c.b))
            ends.append(ia)
        group = [root(i) for i in range(len(self.bodies))]
        contacts = {}
        for c, ia in zip(self.contacts, ends):
            contacts.setdefault(group[ia], []).append(c)
        return group, contacts

    def _component(self, body, components=None):
        """The bodies linked to ``body`` through contacts (itself included), and those contacts."""
        group, contacts = self._components() if components is None else components
        g = group[self.index(body)]
        return [b for b, k in zip(self.bodies, group) if k == g], contacts.get(g, [])

    def _collinear_line(self, bodies=None, contacts=None):
        """``(point, axis)`` of a line about which the scene (or the given bodies and
        contacts) is its own mirror image, with every COM on it and every velocity,
        load and possible contact normal along it; None if there is none.

        The mirror image of such a scene is the scene itself, so its (unique) motion
        is symmetric and no body can turn. Every ingredient is checked, not only the
        state at t = 0: all target segments' normals (a contact may close later on
        any of them), each load's facets, each contact's check points and segments,
        the supports, and the meshes element by element. Only rigid planes count as
        obstacles: a curved one has normals off the axis.
        """
        bodies = self.bodies if bodies is None else bodies
        contacts = self.contacts if contacts is None else contacts
        if self.dim == 3:
            return None          # no mirror argument in 3D yet: a 3D body in contact may turn
        if any(b.time_loads or b.support_motions for b in bodies):
            return None          # a load or support motion in time may turn: no fixed mirror line
        if any(b.initial_displacement is not None or b.initial_velocity is not None for b in bodies):
            return None         # an initial field is a motion off any line, unless proven otherwise
        vecs = [b.velocity for b in bodies]
        vecs += [b.body_force for b in bodies if b.body_force is not None]
        vecs += [t for b in bodies for t in b.tractions.values()]
        vecs += [self.gravity] if self.gravity is not None else []
        cols = [np.reshape(np.asarray(v, dtype=float), (2, 1)) for v in vecs]
        for c in contacts:
            if c.elastic_target:
                cols.append(c.segment_normals)
            elif isinstance(c.b, RigidPlane):
                cols.append(c.b.normal[:, None])
            else:
                return None
        V = np.hstack(cols) if cols else np.zeros((2, 0))
        norms = np.linalg.norm(V, axis=0)
        V, norms = V[:, norms > 0.0], norms[norms > 0.0]
        if not norms.size:
            return None
        axis = V[:, 0] / norms[0]
        perp = np.array([-axis[1], axis[0]])
        if np.any(np.abs(perp @ V) > 1e-12 * norms):
            return None
        free = [b for b in bodies if not b.supported]
        point = (free or bodies)[0].com
        tol = 1e-9 * max(b.size for b in bodies)
        if any(abs(perp @ (b.com - point)) > tol for b in free):
            return None
        if self._symmetric_parts(bodies, contacts, point, axis, tol):
            return point, axis
        return None

    @staticmethod
    def _symmetric_parts(bodies, contacts, point, axis, tol):
        """True if meshes, load and support facets, check points and segments are symmetric."""
        along_xy = min(abs(axis[0]), abs(axis[1])) <= 1e-12
        for b in bodies:
            if not _symmetric_body(b, point, axis, tol):
                return False
            for key in list(b.tractions) + list(b.supports):
                if not _symmetric_facets(b.mesh, boundary_facets(b.mesh, key), point, axis, tol):
                    return False
            # a support of one component is mapped to itself only by a mirror along x or y
            if any(len(comps) == 1 for comps in b.supports.values()) and not along_xy:
                return False
        for c in contacts:
            if _mirror_map(c.a.mesh.p[:, c.check_vertices], point, axis, tol) is None:
                return False
            if c.elastic_target and not _symmetric_facets(c.b.mesh, c.facets_b, point, axis, tol):
                return False
        return True

    def rotation_reason(self, body, _shared=None):
        """``(on, why)``: whether ``body`` carries a rotational rigid DOF.

        Rotation is left out only where it provably stays zero: no initial spin,
        no load with a moment about the COM, and either no contact that can reach
        the body or a scene that is its own mirror image about a line through
        the COMs (so that no contact force can make a moment either).
        """
        if body.supported:
            return False, "supported: no rigid part"
        if body.model == "axisymmetric":
            return False, "axisymmetric: rigid motion along the axis only"
        if body.rotation != "auto":
            return bool(body.rotation), f"rotation={body.rotation} set by the user"
        if np.any(body.angular_velocity != 0.0):
            return True, "initial spin"
        if body.initial_displacement is not None or body.initial_velocity is not None:
            return True, "an initial field (initial_displacement, initial_velocity) can turn it"
        load = self._load_with_moment(body)
        if load is not None:
            return True, f"the loads have a moment about the centre of mass ({load} the largest)"
        # _shared: the components and each one's line, computed once for all bodies
        components, lines = _shared if _shared is not None else (self._components(), {})
        group, contacts = self._component(body, components)
        if not contacts:
            return False, "no contact and no load with a moment about the centre of mass: no torque"
        key = components[0][self.index(body)]
        if key not in lines:
            lines[key] = self._collinear_line(group, contacts)
        if lines[key] is not None:
            return False, ("collinear scene: COMs, velocities, loads and contact normals share "
                           "one line and everything is mirror-symmetric about it: no torque")
        return True, "off-axis forces can act"

    def _rotation_reasons(self):
        """:meth:`rotation_reason` of every body, the contact graph walked once."""
        shared = (self._components(), {})
        return [self.rotation_reason(b, shared) for b in self.bodies]

    def rigid_labels(self):
        """Per body, the rigid DOFs of its floating frame."""
        return [b.rigid_labels(on) for b, (on, _) in zip(self.bodies, self._rotation_reasons())]

    @staticmethod
    def _rigid_why(body, on, why):
        """Which rigid DOFs ``body``'s frame carries out of its model's, and why."""
        every = body.kinematics.translations + body.kinematics.rotations
        if body.supported:
            return f"none of the {len(every)} rigid DOFs {every}: supported"
        have = body.rigid_labels(on)
        if len(have) == len(every):
            return f"all {len(every)} rigid DOFs {every}: free, and it turns ({why})"
        return (f"the translations {tuple(have)}; not the rotations {body.kinematics.rotations}: "
                f"{why}")

    def effects(self):
        """Which effects the scene calls for, and why, per body and overall."""
        out = {"bodies": []}
        for b, (on, why) in zip(self.bodies, self._rotation_reasons()):
            out["bodies"].append({
                "name": b.name or repr(b), "deformation": b.deformable,
                "rigid": list(b.rigid_labels(on)), "rotation": on, "rotation_why": why,
                # the floating frame's DOFs in words: which of the three (six in 3D) it has
                "rigid_why": self._rigid_why(b, on, why),
                # a rigid body has no deformation to constrain (see System.mean_axis)
                "mean_axis": b.deformable and not b.supported,
                "loads": b.body_force is not None or bool(b.tractions) or self.gravity is not None,
                "damping": b.deformable and any(b.damping),
            })
        out["contact"] = bool(self.contacts)
        # friction is an effect only where a contact has mu > 0: with mu = 0 everywhere the
        # step has no tangential unknowns at all (the frictionless path, unchanged)
        out["friction"] = any(c.friction > 0.0 for c in self.contacts)
        out["friction_contacts"] = [name for name, c in zip(self.contact_names, self.contacts)
                                    if c.friction > 0.0]
        return out
