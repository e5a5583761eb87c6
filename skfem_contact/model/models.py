"""Kinematic models: what a body's dimension and kinematic hypothesis decide.

An :class:`~skfem_contact.model.bodies.ElasticBody` keeps the bookkeeping (mesh,
DOF maps, supports, loads, cached mass properties) and asks its model for
everything that depends on the dimension or the hypothesis:

===============  =====================  =======================  ====================
                 plane stress / strain  axisymmetric, (r, z)     a 3D solid
===============  =====================  =======================  ====================
mesh, element    2D: P1, Q1, P2, Q2     2D, r >= 0               3D: tet, hex
measure ``dV``   ``t dA``               ``2 pi r dA``            ``dV``
strain           ``sym_grad u``         and hoop ``u_r / r``     ``sym_grad u``
Lame ``lambda``  reduced (stress)       3D value                 3D value
frame DOFs       x, y, theta            z (the axis)             x, y, z, 3 rotations
imposed          --                     ``u_r = 0`` on the axis  --
===============  =====================  =======================  ====================

A model is chosen by name (``model="plane_stress"``) or given as an instance
of a subclass: a new model overrides what differs and needs no change to the
body (``tests/test_models.py`` adds a plane model of varying thickness).

Rigid fields are named by label: a translation by its axis (``"x"``,
``"y"``...), a rotation by its own label (``"theta"`` in 2D). The body turns
them into modes on its DOFs, and its mass properties (mass, centre of mass,
``M0 = Phi^T M Phi``, the mean-axis rows ``Phi^T M``) follow from those modes
in any dimension.
"""
import numpy as np
from skfem import (Basis, ElementHex1, ElementHex2, ElementQuad1, ElementQuad2, ElementTetP1,
                   ElementTetP2, ElementTriP1, ElementTriP2, ElementVector)
from skfem.helpers import sym_grad

from . import forms
from .materials import AnisotropicMaterial, Material, isotropic_voigt, locking_ratio


_NUMBERS = {2: "two", 3: "three"}


def finite_vector(name, value, dim):
    """``value`` as a finite (dim,) array, or ValueError naming ``name``."""
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {_NUMBERS.get(dim, dim)} finite numbers, got {value!r}")
    return arr


class KinematicModel:
    """Base of the kinematic models: a vector Lagrange body in ``dim`` dimensions.

    Subclasses set the class attributes and override what differs: the mesh
    (:meth:`check_mesh`), the forms (:meth:`weight`, :meth:`strain`,
    :meth:`lame`), the surface (:meth:`facet_nodes`, :meth:`surface_segments`)
    and the rigid motion (:meth:`rigid_field`, :meth:`spin`).

    Attributes
    ----------
    name : str
        The ``model=`` name; ``body.model``.
    dim : int
        Dimension of the mesh and of the displacement.
    axes : dict
        Component names (for ``supports``) -> component index.
    translations, rotations : tuple of str
        Labels of the floating frame's rigid DOFs (``len(rotations)``: 1 in
        2D, 0 axisymmetric, 3 in 3D).
    locks : bool
        Whether linear elements lock as nu -> 1/2 under this hypothesis.
    thickness : float
        Out-of-plane thickness, m (1 where the model has none).
    """

    name = None
    dim = None
    axes = {}
    translations = ()
    rotations = ()
    locks = True
    #: whether the hoop strain u_r / r is a strain (axisymmetric): 4x4 Voigt matrices
    hoop = False
    thickness = 1.0
    #: element class -> polynomial order along a facet, of the elements the model carries
    elements = {}
    supported_meshes = ""

    def __repr__(self):
        return f"{type(self).__name__}()"

    # -- the mesh and its basis ----------------------------------------------
    def check_mesh(self, mesh):
        """Refuse a mesh this model cannot carry; return its element's order along a facet."""
        raise NotImplementedError

    def basis(self, mesh):
        """The vector basis of the mesh's own (Lagrange) element."""
        return Basis(mesh, ElementVector(mesh.elem()))

    # -- the forms -----------------------------------------------------------
    def weight(self, x):
        """The measure's factor at points ``x``: ``dV = weight(x) dx`` (m^(3 - dim))."""
        raise NotImplementedError

    def strain(self, u, x):
        """``(e, hoop)``: the symmetric gradient of ``u`` and the hoop strain.

        ``hoop`` is None where the model has none, else the pair ``(u_r, r)``
        of the hoop strain ``u_r / r``.
        """
        raise NotImplementedError

    def lame(self, material):
        """Lame parameters ``(lambda, mu)`` under this model's hypothesis, Pa."""
        return material.lame_3d

    def stiffness(self, material):
        """The stiffness :class:`~skfem.BilinearForm` of a :class:`Material` or an
        :class:`AnisotropicMaterial` (its ``C`` as given: see :meth:`voigt`)."""
        if isinstance(material, AnisotropicMaterial):
            return forms.voigt_elasticity(self.voigt(material), self.strain, self.weight)
        lam, mu = self.lame(material)
        return forms.elasticity(lam, mu, self.strain, self.weight)

    def voigt(self, material):
        """The Voigt matrix of ``material`` under this model, Pa (orders of
        :class:`AnisotropicMaterial`): an isotropic one's from :meth:`lame`."""
        size = 4 if self.hoop else 3
        if isinstance(material, Material):
            return isotropic_voigt(*self.lame(material), size)
        return material.voigt("axisymmetric" if self.hoop else "plane")

    def dilatational_speed(self, material):
        """The fastest wave speed of ``material`` under this model, m/s (for the Courant number)."""
        if isinstance(material, Material):
            lam, mu = self.lame(material)
            return float(np.sqrt((lam + 2.0 * mu) / material.rho))
        return material.dilatational_speed("axisymmetric" if self.hoop else "plane")

    def mass(self, rho):
        """The consistent mass :class:`~skfem.BilinearForm`, ``rho`` in kg/m^3."""
        return forms.mass(rho, self.weight)

    def load(self, vector):
        """The load :class:`~skfem.LinearForm` of a constant force density (N/m^3 or Pa)."""
        return forms.load(vector, self.weight)

    # -- the surface ---------------------------------------------------------
    def facet_nodes(self, mesh, order, facets):
        """The nodes of each facet, (nodes per facet, n)."""
        raise NotImplementedError

    def surface_segments(self, mesh, order, facets):
        """The pieces of the contact surface on ``facets``, as node indices."""
        raise NotImplementedError

    # -- rigid motion --------------------------------------------------------
    def rigid_field(self, label, x):
        """(dim, n) the rigid displacement ``label`` at points ``x`` (relative to the COM)."""
        if label in self.axes:
            field = np.zeros(x.shape)
            field[self.axes[label]] = 1.0
            return field
        raise ValueError(f"rigid mode {label!r}: {self.name} knows {tuple(self.axes)} and "
                         f"its rotations {self.rotations}")

    def frame_labels(self, rotation):
        """The floating frame's rigid DOFs: the translations, and the rotations if ``rotation``."""
        return self.translations + (self.rotations if rotation else ())

    def centred_axes(self):
        """Components of the centre of mass that are computed; the others are 0 by symmetry."""
        return [self.axes[t] for t in self.translations]

    # -- checks of the body's arguments --------------------------------------
    def check_mesh(self, mesh):
        """The mesh's element order (1 or 2), or a ValueError naming ``mesh``: a scikit-fem
        mesh of this model's dimension, of a supported element, its nodes as the element
        needs them (:meth:`check_nodes`), finite."""
        if getattr(mesh, "dim", lambda: None)() != self.dim or not hasattr(mesh, "elem"):
            raise ValueError(f"mesh must be a {self.dim}D scikit-fem mesh for model={self.name!r}")
        order = self.order_of(mesh)
        if order is None:
            raise ValueError(f"mesh: {type(mesh).__name__} (element {mesh.elem.__name__}) is not "
                             f"supported in {self.dim}D; supported are {self.supported_meshes}")
        self.check_nodes(mesh, order)
        if not np.all(np.isfinite(mesh.p)):
            raise ValueError("mesh: the node coordinates must be finite")
        return order

    def check_nodes(self, mesh, order):
        """Refuse a mesh whose nodes are not those its element needs (ValueError naming ``mesh``)."""
        raise NotImplementedError

    def vector(self, name, value):
        """``value`` as a finite (dim,) array, or ValueError naming ``name``."""
        return finite_vector(name, value, self.dim)

    def components(self, name, comps):
        """Sorted component indices of a support's ``comps`` (None or "all": every one)."""
        if comps in (None, "all"):
            return list(range(self.dim))
        try:
            return sorted({self.axes[c] for c in comps})
        except (KeyError, TypeError):
            names = "', '".join(self.axes)
            raise ValueError(f"{name}: components must be a string of '{names}', "
                             f"got {comps!r}") from None

    def spin(self, name, value):
        """An initial angular velocity, rad/s, in the model's form (a number in 2D)."""
        raise NotImplementedError

    def rigid_velocities(self, velocity, angular_velocity):
        """``{label: value}`` of a uniform motion over every rigid field the model names.

        The body's frame carries those of its labels; the others (``"x"`` of a
        body of revolution, a rotation left out) become deformation velocity.
        """
        raise NotImplementedError

    def edge_nodes(self, mesh, order):
        """(2, n) neighbouring node pairs along the element edges (for ``h_min``): in 2D
        consecutive nodes of each facet."""
        nodes = self.facet_nodes(mesh, order, np.arange(mesh.facets.shape[1]))
        return np.vstack([nodes[:-1].reshape(-1), nodes[1:].reshape(-1)])

    def check_motion(self, velocity, angular_velocity):
        """Refuse an initial motion the model cannot carry."""

    def imposed_dofs(self, mesh, node_dofs, size):
        """DOFs the model itself fixes to zero (none by default)."""
        return np.zeros(0, dtype=np.int64)

    def locking_message(self, material, mesh):
        """Why this body would lock (nearly incompressible, linear elements), or None.

        An :class:`AnisotropicMaterial` locks like an isotropic one of nu >= 0.45
        when its :func:`~skfem_contact.model.materials.locking_ratio` (volumetric over
        smallest deviatoric stiffness) is at least that of nu = 0.45.
        """
        elem = mesh.elem.__name__
        if not self.locks or self.order_of(mesh) != 1:
            return None
        if isinstance(material, AnisotropicMaterial):
            C = self.voigt(material)
            # lambda / mu = 2 nu / (1 - 2 nu) = 9 at nu = 0.45, where the isotropic warning starts
            ratio, limit = locking_ratio(C), locking_ratio(isotropic_voigt(9.0, 1.0, C.shape[0]))
            if ratio < limit:
                return None
            return (f"material: C's volumetric stiffness is {ratio:.3g} times its smallest "
                    f"deviatoric stiffness ({limit:.3g} is that of an isotropic nu = 0.45), with "
                    f"linear elements ({elem}) in {self.name}: the body locks, it comes out too "
                    "stiff. Use quadratic elements or a less incompressible C.")
        if material.nu < 0.45:
            return None
        nu = material.nu
        ratio = 2.0 * (1.0 + nu) / (3.0 * (1.0 - 2.0 * nu))
        return (f"material: nu = {nu:g} with linear elements ({elem}) in {self.name}: the bulk "
                f"modulus is {ratio:.3g} times the shear modulus, and linear elements cannot "
                "deform at (nearly) constant volume without straining, so the body locks: it comes "
                "out too stiff (forces too high, durations too short). Use quadratic elements, "
                "plane_stress where it applies, or nu < 0.45.")

    def order_of(self, mesh):
        """Polynomial order of the mesh's element, None if the model does not carry it."""
        return self.elements.get(mesh.elem)


class Planar(KinematicModel):
    """Two-dimensional Lagrange bodies: the common part of the plane and axisymmetric models."""

    dim = 2
    #: The Lagrange elements a 2D body may carry (its mesh's own ``mesh.elem``) and their
    #: order. Each has one node per DOF location, numbered like ``mesh.p``: vertices, then
    #: one mid-node per facet (order 2), then one centre node per quad (``MeshQuad2``).
    elements = {ElementTriP1: 1, ElementQuad1: 1, ElementTriP2: 2, ElementQuad2: 2}
    supported_meshes = "MeshTri1, MeshQuad1 (linear) and MeshTri2, MeshQuad2 (quadratic, 9-node)"
    axes = {"x": 0, "y": 1}
    translations = ("x", "y")
    rotations = ("theta",)

    def check_nodes(self, mesh, order):
        need = mesh.nvertices + (mesh.facets.shape[1] if order == 2 else 0) \
            + (mesh.t.shape[1] if mesh.elem is ElementQuad2 else 0)
        if mesh.p.shape[1] != need:
            # e.g. MeshQuad2.init_tensor, which makes the vertices only
            raise ValueError(f"mesh: a {type(mesh).__name__} of {mesh.t.shape[1]} elements needs "
                             f"{need} nodes, it has {mesh.p.shape[1]}; build it from a linear mesh "
                             f"with skfem_contact.model.meshes.quadratic(mesh), which keeps "
                             f"the boundary names")

    def strain(self, u, x):
        return sym_grad(u), None

    def spin(self, name, value):
        try:
            w = float(0.0 if value is None else value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be one finite number (rad/s) for a 2D body, "
                             f"got {value!r}") from None
        if not np.isfinite(w):
            raise ValueError(f"{name} must be finite, got {value!r}")
        return w

    def rigid_velocities(self, velocity, angular_velocity):
        return {"x": velocity[0], "y": velocity[1], "theta": angular_velocity}

    def facet_nodes(self, mesh, order, facets):
        """(order + 1, n) nodes of each facet in order along it: ``v0, v1`` or ``v0, mid, v1``.

        A facet's mid-node is ``mesh.p`` column ``nvertices + facet`` (scikit-fem's
        numbering of quadratic meshes, checked by the body's ``node_dofs``).
        """
        facets = np.asarray(facets, dtype=np.int64)
        ends = mesh.facets[:, facets]
        if order == 1:
            return ends
        return np.vstack([ends[0], mesh.nvertices + facets, ends[1]])

    def surface_segments(self, mesh, order, facets):
        """(2, n_segments) the straight segments between consecutive nodes of ``facets``.

        The contact surface is the polyline through every surface node: one
        segment per facet for P1/Q1, two (vertex - mid-node - vertex) for P2/Q2.
        Where a quadratic facet is curved the polyline is its chordal
        approximation through its nodes (error ``h^2 kappa / 32``).
        """
        nodes = self.facet_nodes(mesh, order, facets)
        return np.vstack([nodes[:-1].T.reshape(-1), nodes[1:].T.reshape(-1)])

    def rigid_field(self, label, x):
        if label == "theta":
            return np.array([-x[1], x[0]])      # the infinitesimal rotation about the origin of x
        return super().rigid_field(label, x)


class Plane(Planar):
    """A plane body of uniform ``thickness`` (m): ``dV = t dA``."""

    def __init__(self, thickness=None):
        if thickness is not None:
            t = float(thickness)
            if not np.isfinite(t) or t <= 0.0:
                raise ValueError(f"thickness must be a finite number > 0, got {thickness!r}")
            self.thickness = t

    def __repr__(self):
        return f"{type(self).__name__}(thickness={self.thickness!r})"

    def weight(self, x):
        return self.thickness + 0.0 * x[0]


class PlaneStress(Plane):
    """Plane stress: ``s_zz = 0``, through a reduced ``lambda``; it never locks."""

    name = "plane_stress"
    locks = False

    def lame(self, material):
        return material.lame("plane_stress")


class PlaneStrain(Plane):
    """Plane strain: ``e_zz = 0``, the 3D Lame parameters."""

    name = "plane_strain"


class Axisymmetric(Planar):
    """A body of revolution in the (r, z) = (x, y) half plane: ``dV = 2 pi r dA``.

    The hoop strain ``u_r / r`` joins the in-plane strains. The only rigid
    motion is along the axis; the plane fields ``"x"`` and ``"theta"`` are
    still defined (moments of the mass in the half plane) but are not motions.
    """

    name = "axisymmetric"
    axes = {"r": 0, "z": 1, "x": 0, "y": 1}
    translations = ("y",)
    rotations = ()
    hoop = True

    def __init__(self, thickness=None):
        if thickness is not None:
            # the forms integrate over 2 pi r: a thickness would be silently ignored
            raise ValueError("thickness: an axisymmetric body has no thickness (its forms "
                             "integrate over the circumference 2 pi r); leave it out")

    def check_mesh(self, mesh):
        order = super().check_mesh(mesh)
        size = np.linalg.norm(mesh.p.max(axis=1) - mesh.p.min(axis=1))
        if mesh.p[0].min() < -1e-12 * size:
            raise ValueError("mesh: an axisymmetric body needs r = x >= 0 everywhere")
        return order

    def weight(self, x):
        return 2.0 * np.pi * x[0]

    def strain(self, u, x):
        return sym_grad(u), (u[0], x[0])       # the hoop strain u_r / r

    def check_motion(self, velocity, angular_velocity):
        if velocity[0] != 0.0 or angular_velocity != 0.0:
            raise ValueError("velocity: an axisymmetric body can only move along the axis "
                             "(velocity=(0, vz), angular_velocity=0)")

    def imposed_dofs(self, mesh, node_dofs, size):
        # Gauss points never sit on the axis, so u_r = 0 there is imposed, not implied.
        on_axis = np.nonzero(np.abs(mesh.p[0]) <= 1e-9 * size)[0]
        return node_dofs[0, on_axis]


class Solid(KinematicModel):
    """A three-dimensional body (3D linear elasticity): ``dV = dx``, the 3D Lame parameters.

    Its floating frame has six rigid DOFs: the translations ``"x"``, ``"y"``,
    ``"z"`` and the rotations ``"rx"``, ``"ry"``, ``"rz"``, whose rigid fields
    are the infinitesimal rotations ``e_k x r`` about the centre of mass.
    Linear and quadratic tetrahedra and hexahedra: every surface node (vertex,
    edge mid-node, face centre) is a check point, and a target face is the
    linear faces through its nodes (:meth:`surface_segments`).
    """

    name = "solid"
    dim = 3
    #: The Lagrange elements a 3D body may carry and their order. Nodes are numbered like
    #: ``mesh.p``: vertices, then one mid-node per edge (order 2), then (``MeshHex2``) one
    #: centre per facet and one per element.
    elements = {ElementTetP1: 1, ElementHex1: 1, ElementTetP2: 2, ElementHex2: 2}
    supported_meshes = ("MeshTet1, MeshHex1 (linear) and MeshTet2, MeshHex2 (quadratic, "
                        "10- and 27-node)")
    axes = {"x": 0, "y": 1, "z": 2}
    translations = ("x", "y", "z")
    rotations = ("rx", "ry", "rz")

    def __init__(self, thickness=None):
        if thickness is not None:
            raise ValueError("thickness: a 3D body has no thickness (its forms integrate over "
                             "its volume); leave it out")

    def check_nodes(self, mesh, order):
        need = mesh.nvertices
        if order == 2:
            need += mesh.edges.shape[1]
            if mesh.elem is ElementHex2:
                need += mesh.facets.shape[1] + mesh.t.shape[1]
        if mesh.p.shape[1] != need:
            # e.g. MeshTet2.init_tensor, which makes the vertices only
            raise ValueError(f"mesh: a {type(mesh).__name__} of {mesh.t.shape[1]} elements needs "
                             f"{need} nodes, it has {mesh.p.shape[1]}"
                             + ("; build it from a linear mesh with "
                                "skfem_contact.model.meshes.quadratic(mesh), which keeps the "
                                "boundary names" if order == 2 else ""))

    def weight(self, x):
        return 1.0          # a number, not a field of ones: it multiplies every form's kernel

    def strain(self, u, x):
        return sym_grad(u), None

    def voigt(self, material):
        """The 6x6 Voigt matrix, orders ``(e_xx, e_yy, e_zz, 2 e_yz, 2 e_xz, 2 e_xy)``, Pa.

        An :class:`AnisotropicMaterial` is refused: its matrices are 2D (3x3, 4x4)."""
        if not isinstance(material, Material):
            raise ValueError("material: an AnisotropicMaterial is 2D (its C is 3x3 or 4x4); "
                             "a 3D body takes an isotropic Material or its own stiffness form")
        lam, mu = self.lame(material)
        C = np.zeros((6, 6))
        C[:3, :3] = lam
        C[np.arange(6), np.arange(6)] = [lam + 2.0 * mu] * 3 + [mu] * 3
        return C

    def stiffness(self, material):
        self.voigt(material)            # refuses an AnisotropicMaterial, naming material
        return forms.solid_elasticity(*self.lame(material))

    def dilatational_speed(self, material):
        lam, mu = self.lame(material)
        return float(np.sqrt((lam + 2.0 * mu) / material.rho))

    def locking_message(self, material, mesh):
        return super().locking_message(material, mesh) if isinstance(material, Material) else None

    def facet_nodes(self, mesh, order, facets):
        """(nodes per facet, n) every node of each facet: its 3 or 4 vertices in cyclic order,
        then (order 2) the mid-node of each side ``v_i v_(i+1)``, then (``MeshHex2``) its centre.

        A mid-node is ``mesh.p`` column ``nvertices + edge``, a facet centre
        ``nvertices + n_edges + facet`` (scikit-fem's numbering, checked by the
        body's ``node_dofs``); each side's edge is looked up by its two vertices.
        """
        facets = np.asarray(facets, dtype=np.int64)
        corners = mesh.facets[:, facets]
        if order == 1:
            return corners
        mids = mesh.nvertices + edge_index(mesh, corners, np.roll(corners, -1, axis=0))
        if mesh.elem is not ElementHex2:
            return np.vstack([corners, mids])
        return np.vstack([corners, mids, mesh.nvertices + mesh.edges.shape[1] + facets[None]])

    def surface_segments(self, mesh, order, facets):
        """(3 or 4, n_pieces) the linear faces through the nodes of ``facets``, in the cyclic
        order of their facet's corners (so oriented like it), a facet's pieces consecutive.

        P1 / Q1: each facet itself. P2: a 6-node triangle is four triangles
        (one at each corner, one through the mid-nodes); Q2: a 9-node quad is
        four quads (corner, mid-node, centre, mid-node). Where a quadratic face
        is curved they are its facets through its nodes (a chordal error
        ``O(h^2 kappa)``, as the 2D polyline's).
        """
        nodes = self.facet_nodes(mesh, order, facets)
        if order == 1:
            return nodes
        k = mesh.facets.shape[0]
        c, m = nodes[:k], nodes[k:2 * k]            # corners; m[i] between c[i] and c[i + 1]
        if k == 3:
            pieces = [(c[0], m[0], m[2]), (m[0], c[1], m[1]), (m[2], m[1], c[2]), (m[0], m[1], m[2])]
        else:
            z = nodes[2 * k]
            pieces = [(c[i], m[i], z, m[i - 1]) for i in range(4)]
        return np.stack([np.vstack(p) for p in pieces], axis=-1).reshape(k, -1)

    def edge_nodes(self, mesh, order):
        """(2, n) neighbouring node pairs: the edges, halved through their mid-nodes (order 2)."""
        if order == 1:
            return mesh.edges
        mid = mesh.nvertices + np.arange(mesh.edges.shape[1])
        return np.hstack([np.vstack([mesh.edges[0], mid]), np.vstack([mid, mesh.edges[1]])])

    def rigid_field(self, label, x):
        k = {"rx": 0, "ry": 1, "rz": 2}.get(label)
        if k is None:
            return super().rigid_field(label, x)
        e = np.zeros((3, 1))
        e[k] = 1.0
        return np.cross(e, x, axis=0)     # e_k x r: the infinitesimal rotation about axis k

    def spin(self, name, value):
        return finite_vector(name, (0.0, 0.0, 0.0) if value is None else value, 3)

    def rigid_velocities(self, velocity, angular_velocity):
        return {**dict(zip(self.translations, velocity)),
                **dict(zip(self.rotations, angular_velocity))}


def edge_index(mesh, u, v):
    """The edge numbers of the vertex pairs ``(u, v)`` (arrays of one shape) in ``mesh.edges``."""
    n = mesh.nvertices
    keys = np.sort(mesh.edges, axis=0)
    keys = keys[0] * n + keys[1]
    order = np.argsort(keys)
    want = np.minimum(u, v) * n + np.maximum(u, v)
    at = order[np.searchsorted(keys, want, sorter=order)]
    if not np.array_equal(keys[at], want):
        raise ValueError("mesh: a facet side is not an edge of the mesh")
    return at


#: The models a body can name, by ``model=``.
MODELS = {m.name: m for m in (PlaneStress, PlaneStrain, Axisymmetric, Solid)}

#: The model of a mesh when ``model`` is not given, by the mesh's dimension.
DEFAULT_MODELS = {2: "plane_strain", 3: "solid"}


def kinematic_model(model, thickness=None, mesh=None):
    """The :class:`KinematicModel` for a body's ``model`` and ``thickness`` arguments.

    Parameters
    ----------
    model : str, KinematicModel or None
        A name in :data:`MODELS`, or a model instance (which carries its own
        thickness); None: the default of the ``mesh``'s dimension
        (:data:`DEFAULT_MODELS`, plane strain in 2D, ``"solid"`` in 3D).
    thickness : float, optional
        m; for the plane models named by ``model``.
    mesh : skfem.Mesh, optional
        The body's mesh: a named model of another dimension is refused, naming ``model``.
    """
    dim = getattr(mesh, "dim", lambda: None)() if mesh is not None else None
    if model is None:
        model = DEFAULT_MODELS.get(dim, "plane_strain")
    if isinstance(model, KinematicModel):
        if thickness is not None:
            raise ValueError("thickness: give it to the model instance, not to the body "
                             f"(model={model!r})")
        return model
    if model not in MODELS:
        raise ValueError(f"model must be one of {tuple(MODELS)} or a KinematicModel, got {model!r}")
    if dim in DEFAULT_MODELS and MODELS[model].dim != dim:
        fits = [n for n, m in MODELS.items() if m.dim == dim]
        raise ValueError(f"model: {model!r} is a {MODELS[model].dim}D model, the mesh "
                         f"({type(mesh).__name__}) is {dim}D; use one of {fits}")
    return MODELS[model](thickness)
