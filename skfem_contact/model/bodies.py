"""Elastic bodies: a scikit-fem mesh plus material, model, supports and loads.

Symbols of the paper (Huh & Kwak 1991) and their names here:

=============  ==========================  ===================================
paper          code                        meaning
=============  ==========================  ===================================
``K``          ``body.K``                  stiffness, free DOFs, body frame
``M``, ``M2``  ``body.M``                  mass (consistent or lumped)
``M0``         ``body.rigid_mass(labels)``  rigid mass ``diag(m, m, J_G)``
``M1``         ``body.mean_axis_rows(..)``  mean-axis rows ``Phi^T M``
``r0``         ``body.r0``                 node positions relative to the COM
``V``          deformation vector          free DOFs, relative to the frame
``U_G``        rigid increments            ``(x_G, y_G, theta)`` over a step
=============  ==========================  ===================================

The body keeps the bookkeeping: its mesh and basis, the DOF maps, the named
boundaries, supports and loads as given, and the assembled matrices and mass
properties as cached results. Whatever depends on the dimension or the
kinematic hypothesis (element, forms, measure, strain, rigid fields, the
frame's DOFs) comes from its model, :attr:`ElasticBody.kinematics`
(:mod:`skfem_contact.model.models`).
"""
import warnings
from functools import cached_property

from types import MappingProxyType

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem import BilinearForm, FacetBasis, asm

from ..errors import LockingWarning, SkfemContactWarning
from .frozen import Frozen
from .materials import AnisotropicMaterial, Material, _check_positive
from .models import finite_vector, kinematic_model


def _vector2(name, value):
    """``value`` as two finite numbers (a 2D point, velocity or load), or ValueError."""
    return finite_vector(name, value, 2)


def check_on_boundary(mesh, facets, argname):
    """Refuse interior facets: a contact surface, a traction or a support acts on the boundary.

    scikit-fem's named boundaries may hold interior facets (a marker function
    that selects an inner line); used as a contact surface they would make
    check points and segments inside the body, and as a load or support they
    would act on an inner line, all without a sign of trouble.
    """
    inner = np.setdiff1d(facets, mesh.boundary_facets())
    if inner.size:
        raise ValueError(f"{argname}: {inner.size} of its {np.size(facets)} facets are interior "
                         f"facets (e.g. facet {inner[0]}), not on the mesh's boundary")


def boundary_facets(mesh, surface, argname="surface"):
    """Facet indices of ``surface``: a boundary name, an index array, or None (all)."""
    if surface is None:
        return mesh.boundary_facets()
    if isinstance(surface, str):
        names = sorted((mesh.boundaries or {}).keys())
        if surface not in names:
            hint = "" if names else (" (a mesh made by from_mesh, e.g. MeshTri2.from_mesh, has no "
                                     "names: skfem_contact.model.meshes.quadratic(mesh) keeps them, "
                                     "or name them with mesh.with_boundaries)")
            raise ValueError(f"{argname}: unknown boundary name {surface!r}; "
                             f"the mesh has {names}{hint}")
        return np.asarray(mesh.boundaries[surface])
    facets = np.asarray(surface, dtype=np.int64).reshape(-1)
    if facets.size == 0 or facets.min() < 0 or facets.max() >= mesh.facets.shape[1]:
        raise ValueError(f"{argname}: facet indices out of range")
    return facets


def _check_damping(damping):
    d = np.asarray(damping, dtype=float).reshape(-1)
    if d.shape != (2,) or not np.all(np.isfinite(d)) or np.any(d < 0.0):
        raise ValueError(f"damping must be two finite numbers >= 0 (alpha, beta), got {damping!r}")
    return (float(d[0]), float(d[1]))


def _boundary_dict(mesh, given, argname, value):
    """``{boundary: value(name, v)}`` of a supports/tractions dict, each on the boundary."""
    out = {k: value(f"{argname}[{k!r}]", v) for k, v in (given or {}).items()}
    for key in out:
        check_on_boundary(mesh, boundary_facets(mesh, key, argname=argname), f"{argname}[{key!r}]")
    return out


class _Given:
    """A stiffness and mass assembled elsewhere (:meth:`ElasticBody.from_matrices`)."""

    def __init__(self, K, M):
        self.K, self.M = K, M


def _symmetric_matrix(name, A, n):
    """``A`` as a finite, symmetric (1e-12 relative) (n, n) CSR matrix, or ValueError naming ``name``."""
    A = sp.csr_matrix(A, dtype=float) if sp.issparse(A) or np.ndim(A) == 2 else None
    if A is None or A.shape != (n, n):
        raise ValueError(f"{name} must be an ({n}, {n}) matrix over the body's DOFs, got "
                         f"{'shape ' + str(A.shape) if A is not None else 'no 2D array'}")
    if not np.all(np.isfinite(A.data)):
        raise ValueError(f"{name} must be finite")
    scale = abs(A).max()
    if scale == 0.0 or abs(A - A.T).max() > 1e-12 * scale:
        raise ValueError(f"{name} must be symmetric and nonzero: max |{name} - {name}^T| = "
                         f"{abs(A - A.T).max():.3g}, max |{name}| = {scale:.3g}")
    return A


def _check_positive_definite(name, M):
    """ValueError naming ``name`` unless the symmetric ``M`` is positive definite.

    A symmetric elimination without pivoting (SuperLU on the diagonal) has the
    inertia of ``M`` in its pivots (Sylvester); a positive definite ``M`` never
    needs an off-diagonal pivot, so one is a refusal too. Pivots are compared
    with the largest, so the check is scale-free.
    """
    try:
        lu = spla.splu(M.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options=dict(SymmetricMode=True))
        d = lu.U.diagonal()
        ok = np.array_equal(lu.perm_r, lu.perm_c) and d.min() > 1e-14 * d.max()
    except RuntimeError:                # exactly singular
        ok = False
    if not ok:
        raise ValueError(f"{name} must be positive definite (a mass matrix is): its symmetric "
                         "elimination meets a pivot <= 0")


def hrz_lumped(M, node_dofs):
    """HRZ-lumped (diagonal) ``M``: each component keeps its total mass.

    It stays positive for any element (row sums would give P2 triangles' vertices
    zero mass and P2 tetrahedra's vertices negative mass; the 9- and 27-node Q2
    elements' row sums happen to be positive).
    """
    d = M.diagonal().copy()
    for idx in node_dofs:
        total = M[idx][:, idx].sum()
        d[idx] *= total / d[idx].sum()
    return sp.diags(d).tocsr()


class ElasticBody(Frozen):
    """A linear elastic body on a scikit-fem mesh, under a kinematic model.

    Parameters
    ----------
    mesh : skfem.Mesh
        A 2D Lagrange mesh, coordinates in m: ``MeshTri1``, ``MeshQuad1``, or
        the quadratic ``MeshTri2``, ``MeshQuad2`` (9-node, biquadratic; build
        either with ``meshes.quadratic(mesh)``, which keeps the boundary names, or
        ``MeshTri2.from_mesh(mesh)``, which drops them). The body's element is the
        mesh's own (P1, Q1, P2, Q2). Every surface node, vertex or mid-node,
        is a check point. For ``model="axisymmetric"`` the coordinates are
        (r, z) with r >= 0. A 3D mesh: ``MeshTet1``, ``MeshHex1``, ``MeshTet2``,
        ``MeshHex2`` (``meshes.quadratic`` keeps the names here too).
    material : Material, AnisotropicMaterial or skfem.BilinearForm
        The constitutive model: an isotropic :class:`Material`, an
        :class:`~skfem_contact.model.materials.AnisotropicMaterial` (a Voigt
        matrix ``C``), or the user's own stiffness form. A form is assembled
        as given on :attr:`basis` (the body's vector basis), so it must carry
        the measure itself (the thickness ``t`` of a plane body, ``2 pi r``
        of an axisymmetric one) to give the whole body's ``K`` (N/m); its
        ``K`` must be symmetric and, without supports, have the rigid motions
        of the model as null space (checked, to 1e-9 relative), else ValueError naming
        ``material``. With a form give ``density`` or a mass form as
        ``mass``. Stress output (:func:`~skfem_contact.apps.io.nodal_stress`)
        and the locking check need a constitutive matrix, so a form has
        neither; its Courant number is estimated from ``omega_max`` (see
        :func:`~skfem_contact.dynamics.simulate.courant_number`). To bring
        matrices assembled elsewhere, see :meth:`from_matrices`.
    model : {"plane_stress", "plane_strain", "axisymmetric", "solid"} or KinematicModel
        The kinematic model by name, or an instance of a
        :class:`~skfem_contact.model.models.KinematicModel` subclass (which carries
        its own thickness). ``body.model`` is its name, ``body.kinematics`` the
        model itself. Default: ``"plane_strain"`` for a 2D mesh, ``"solid"``
        (3D linear elasticity) for a 3D one, ``MeshTet1`` or ``MeshHex1``; a
        model of the other dimension is refused (ValueError naming ``model``).
    thickness : float, optional
        Out-of-plane thickness, m, default 1 (plane models named by ``model``
        only; refused for ``model="axisymmetric"``, where it would be ignored).
    velocity : (2,) or (3,) float
        Initial translational velocity, m/s, global frame; default 0. On a
        supported body (no floating frame) it is deformation velocity of the free
        DOFs only: the supports hold theirs at zero, so a clamped body starts with
        the kinetic energy of its free nodes (less than ``m v^2 / 2``), and its
        velocity jumps at the clamp. Give ``initial_velocity`` for another field.
    angular_velocity : float or (3,) float
        Initial spin about the centre of mass, rad/s: a number for plane
        models, the spin vector ``(wx, wy, wz)`` in the global frame for a 3D
        body; default 0. With ``rotation=False`` it warns (see ``rotation``).
    mass : {"consistent", "lumped"} or skfem.BilinearForm
        Consistent mass, or HRZ-lumped (diagonal) mass; or, with a stiffness
        form as ``material``, the user's own (consistent) mass form, assembled
        as given (with its measure, like the stiffness form); its ``M`` must be
        symmetric positive definite, else ValueError naming ``mass``. The mass
        properties (mass, centre of mass, ``M0``, mean-axis rows) follow from it.
    supports : dict, optional
        ``{boundary: components}``; components ``"xy"``, ``"x"`` or ``"y"``
        (``"r"``, ``"z"`` for axisymmetric). A supported body has no rigid part.
        A support may move: ``{boundary: (components, u)}`` with ``u(t)`` (t in
        s) returning the (2,) displacement, m, global frame, of which the named
        components are prescribed, e.g. ``{"left": "xy", "right": ("x", lambda
        t: (1e-3 * np.sin(50.0 * t), 0.0))}``. It enters each step as a known
        motion of those DOFs (:meth:`support_motion`); no contact surface may
        hold its nodes.
    body_force : (2,) float or callable, optional
        Force per volume, N/m^3, in the global frame: constant, or a function
        of time ``body_force(t)`` (t in s) returning the (2,) vector.
    tractions : dict, optional
        ``{boundary: (tx, ty)}`` tractions, Pa, in the global frame; each value
        constant or a function of time returning the (2,) vector, e.g.
        ``{"top": lambda t: (0.0, -1e5 * np.sin(np.pi * t / 1e-3) * (t < 1e-3))}``,
        a half-sine pulse of 1 ms. A load in time enters each step through the
        time element's own quadrature (:meth:`TimeElement.load_weights
        <skfem_contact.dynamics.timestep.TimeElement.load_weights>`).
    rotation : {"auto", True, False}
        Whether the floating frame may rotate. ``"auto"`` lets the scene decide.
        ``False`` with a nonzero ``angular_velocity`` warns: the spin then enters the
        deformation as a linearised turn (small angles only).
    damping : (alpha, beta), optional
        Rayleigh damping of the deformation, ``C = alpha M + beta K`` (1/s, s);
        not in the paper, off by default. It damps the deformation only, never
        the floating frame's rigid motion.
    name : str, optional
    density : float, optional
        kg/m^3, with a stiffness form as ``material`` only (a material carries its own ``rho``).
    initial_displacement, initial_velocity : callable or (2, n_nodes) array, optional
        Initial fields in the global frame, m and m/s: nodal values at the
        columns of ``mesh.p``, or a function ``f(x)`` of such coordinates
        ((2, n) in, (2, n) out), sampled at the nodes here (``body.initial_displacement``
        and ``body.initial_velocity`` hold the samples; None for none). A run
        splits them by the mean-axis conditions into the floating frame's
        rigid motion and a deformation (:mod:`skfem_contact.dynamics.initial`).
        ``velocity`` and ``angular_velocity`` add to the rigid part of the
        field's split: the node velocities are ``velocity + angular_velocity
        e_z x (x - x_G) + initial_velocity``, ``x`` the initially displaced
        nodes and ``x_G`` their centre of mass. On a supported body both must
        vanish on the supports (and the axis of an axisymmetric body): refused
        otherwise.

    Examples
    --------
    >>> from skfem import MeshQuad
    >>> import skfem_contact as sc
    >>> mesh = MeshQuad.init_tensor([0.0, 0.04, 0.08], [0.0, 0.01])
    >>> bar = sc.ElasticBody(mesh, sc.Material(E=0.206e12, nu=0.0, rho=0.785e4),
    ...                      model="plane_stress", thickness=0.02, velocity=(0.01, 0.0))
    >>> round(bar.mass_total, 6)
    0.1256

    A bar stretched by 1 % and at rest (a callable of the coordinates):

    >>> pulled = sc.ElasticBody(mesh, sc.Material(E=0.206e12, nu=0.0, rho=0.785e4),
    ...                         initial_displacement=lambda x: [0.01 * x[0], 0.0 * x[1]])
    >>> pulled.initial_displacement.shape, pulled.initial_velocity is None
    ((2, 6), True)

    The same bar from the user's own scikit-fem form (Lame parameters of nu = 0,
    thickness 0.02 m in the form) and a density:

    >>> from skfem import BilinearForm
    >>> from skfem.helpers import ddot, sym_grad
    >>> mu = 0.206e12 / 2.0
    >>> form = BilinearForm(lambda u, v, w: 0.02 * 2.0 * mu * ddot(sym_grad(u), sym_grad(v)))
    >>> own = sc.ElasticBody(mesh, form, model="plane_stress", thickness=0.02, density=0.785e4)
    >>> bool(abs(own.K - bar.K).max() <= 1e-12 * abs(bar.K).max())
    True

    or with the user's own mass form instead of a density (kg, the thickness in it):

    >>> from skfem.helpers import dot
    >>> mass = BilinearForm(lambda u, v, w: 0.02 * 0.785e4 * dot(u, v))
    >>> round(sc.ElasticBody(mesh, form, model="plane_stress", mass=mass).mass_total, 6)
    0.1256

    A half-sine pulse of 1 ms on the right end, and a left end moved along x:

    >>> import numpy as np
    >>> from skfem_contact.model.meshes import bar as bar_mesh       # named boundaries
    >>> mesh = bar_mesh(0.08, 0.01, 4)
    >>> pulse = lambda t: (-1e5 * np.sin(np.pi * t / 1e-3) if t < 1e-3 else 0.0, 0.0)   # Pa
    >>> struck = sc.ElasticBody(mesh, sc.Material(E=0.206e12, nu=0.0, rho=0.785e4),
    ...                         model="plane_stress", thickness=0.02, tractions={"right": pulse},
    ...                         supports={"left": ("x", lambda t: (1e-3 * t, 0.0))})      # m
    >>> round(float(struck.F_at(0.5e-3).sum()), 6)                   # N: -1e5 Pa x 0.01 x 0.02 m^2
    -20.0
    >>> float(struck.support_motion(2.0).max())                     # m, at t = 2 s
    0.002
    """

    def __init__(self, mesh, material, model=None, thickness=None,
                 velocity=None, angular_velocity=None, mass="consistent",
                 supports=None, body_force=None, tractions=None, rotation="auto",
                 damping=(0.0, 0.0), name=None, density=None, initial_displacement=None,
                 initial_velocity=None):
        self.kinematics = kinematic_model(model, thickness, mesh)
        self.order = self.kinematics.check_mesh(mesh)
        self.mesh, self.model = mesh, self.kinematics.name
        self._constitute(material, density, mass)
        self.thickness = self.kinematics.thickness
        self.velocity = self.kinematics.vector(
            "velocity", np.zeros(self.kinematics.dim) if velocity is None else velocity)
        self.angular_velocity = self.kinematics.spin("angular_velocity", angular_velocity)
        self.kinematics.check_motion(self.velocity, self.angular_velocity)
        given = _boundary_dict(mesh, supports, "supports", self._support)
        self.supports = {key: comps for key, (comps, _) in given.items()}
        self.support_motions = {key: u for key, (_, u) in given.items() if u is not None}
        self.body_force = None if body_force is None else self._load("body_force", body_force)
        self.tractions = _boundary_dict(mesh, tractions, "tractions", self._load)
        locking = self.voigt is not None and self.kinematics.locking_message(material, mesh)
        if locking:
            warnings.warn(locking, LockingWarning, stacklevel=2)
        if rotation not in ("auto", True, False):
            raise ValueError(f"rotation must be 'auto', True or False, got {rotation!r}")
        self.rotation = rotation
        self.damping = _check_damping(damping)
        self.name = name
        self.node_dofs          # the DOF layout is checked now, not deep inside a run
        self._check_user_matrices()
        if self.support_motions:
            self.moving_supports    # and supports that move, against the others
        self.initial_displacement = self._initial_field("initial_displacement", initial_displacement)
        self.initial_velocity = self._initial_field("initial_velocity", initial_velocity)
        self._check_uniform_motion()

    def _check_uniform_motion(self):
        """Warn of an ``angular_velocity`` on a body with ``rotation=False``: without a
        turning frame the spin enters the deformation as the linearised turn ``omega e_z
        x r``, which linear strain does not see, valid for small angles only (a spun
        block's diagonal grew from 0.447 to 0.632 m in 1 s with no strain energy; a new
        user's trial)."""
        if self.rotation is False and np.any(np.asarray(self.angular_velocity) != 0.0):
            warnings.warn("angular_velocity with rotation=False: without a turning frame the spin "
                          "enters the linear deformation as a linearised turn, which stretches "
                          "the body as it turns (small angles only); give rotation=True, or "
                          "'auto', which turns the frame on for a spin", SkfemContactWarning,
                          stacklevel=3)

    def _initial_field(self, name, given):
        """``given`` sampled at the nodes, (2, n_nodes), or None if absent or zero.

        Only the samples are kept: they are all a run uses, and they enter a
        checkpoint's fingerprint as arrays (a callable's closure need not be
        reachable). A field that does not vanish on a fixed DOF is refused: the
        supports hold those DOFs at zero for the whole run.
        """
        if given is None:
            return None
        p = self.mesh.p
        try:
            value = np.array(given(p.copy()) if callable(given) else given, dtype=float)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{name}: not a (2, n_nodes) array of numbers ({err})") from None
        if value.shape != p.shape or not np.all(np.isfinite(value)):
            raise ValueError(f"{name}: expected {p.shape} finite nodal values (the columns of "
                             f"mesh.p), got shape {value.shape}"
                             + ("" if value.shape != p.shape else " with NaN or inf"))
        full = np.zeros(self.basis.N)
        full[self.node_dofs] = value
        bad = np.abs(full[self.fixed_dofs]) > 1e-12 * np.abs(value).max(initial=0.0)
        if bad.any():
            node = int(np.nonzero(np.isin(self.node_dofs, self.fixed_dofs[bad]))[1][0])
            raise ValueError(f"{name}: the field does not vanish on the supports (or the axis): "
                             f"{int(bad.sum())} fixed DOFs, e.g. at node {node}, "
                             f"x = {tuple(np.round(p[:, node], 12))}")
        return value if value.any() else None

    def _frozen_message(self, name):
        return (f"{type(self).__name__} {self.name or ''} is in use by a run and cannot change: "
                f"{name} (a run assembles and caches the body's matrices and loads, so a change "
                f"would be ignored, or half applied). Build a new body, or give loads in time "
                f"as functions f(t)")

    def freeze(self):
        """Make the body immutable: a run has taken it (attributes, and its arrays in place).

        Called by :class:`~skfem_contact.dynamics.system.System`; a body may be
        configured freely until then.
        """
        for name, value in list(vars(self).items()):
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
            elif name in ("supports", "support_motions", "tractions"):
                object.__setattr__(self, name, MappingProxyType(value))
        self._freeze()

    def __repr__(self):
        return (f"ElasticBody({self.name or type(self.mesh).__name__}, model={self.model!r}, "
                f"{self.mesh.p.shape[1]} nodes, mass={self.mass_kind!r})")

    # -- the constitutive model: a material, the user's forms, or matrices ----
    def _constitute(self, material, density, mass):
        """Set the stiffness and mass sources (``stiffness_form``, ``mass_form`` or the
        given matrices) from the ``material``, ``density`` and ``mass`` arguments."""
        mass_form = mass if isinstance(mass, BilinearForm) else None
        if mass_form is None and mass not in ("consistent", "lumped"):
            raise ValueError(f"mass must be 'consistent', 'lumped' or a BilinearForm, got {mass!r}")
        self.mass_kind = "consistent" if mass_form is not None else mass
        self.material, self.density, self._given = material, None, None
        if isinstance(material, (Material, AnisotropicMaterial)):
            if density is not None:
                raise ValueError("density: the material carries its own density (rho); leave it out")
            if mass_form is not None:
                raise ValueError("mass: a mass form goes with a stiffness form as material; "
                                 "this material carries its own density (rho)")
            self.stiffness_form = self.kinematics.stiffness(material)
            self.mass_form = self.kinematics.mass(material.rho)
        elif isinstance(material, BilinearForm):
            if (density is None) == (mass_form is None):
                raise ValueError("density: with a stiffness form as material, give exactly one of "
                                 "density (kg/m^3) and mass=BilinearForm")
            self.stiffness_form = material
            if density is not None:
                self.density = _check_positive("density", density)
            self.mass_form = mass_form or self.kinematics.mass(self.density)
        elif isinstance(material, _Given):
            if density is not None or mass_form is not None:
                raise ValueError("mass: the matrices carry the mass; give neither density nor a mass form")
            self.stiffness_form = self.mass_form = None
            self._given, self.material = material, None
        else:
            raise ValueError("material must be a skfem_contact.Material, an AnisotropicMaterial or "
                             f"a skfem BilinearForm (or use ElasticBody.from_matrices), got {type(material)}")

    @classmethod
    def from_matrices(cls, basis, K, M, model=None, thickness=None, **kwargs):
        """A body whose stiffness and mass were assembled elsewhere.

        Parameters
        ----------
        basis : skfem.Basis or skfem.Mesh
            The mesh, or the vector basis ``K`` and ``M`` were assembled on; it
            must number the DOFs as the body's own :attr:`basis` does (the
            mesh's element in an ``ElementVector``), else ValueError naming ``basis``.
        K : (N, N) sparse or array
            Stiffness over all N DOFs (supports not yet applied), N/m, in the
            body's measure (thickness or ``2 pi r`` included). Symmetric (1e-12
            relative) and, for a free body, with the model's rigid motions as
            null space (1e-9 relative to ``|K| |phi|``), else ValueError naming ``K``.
        M : (N, N) sparse or array
            Consistent mass over all DOFs, kg; symmetric positive definite,
            else ValueError naming ``M``. ``mass="lumped"`` HRZ-lumps it. The
            mass properties (mass, centre of mass, ``M0``, mean-axis rows)
            follow from it.
        model, thickness, **kwargs
            As for :class:`ElasticBody` (``thickness`` only weighs the loads
            here; ``K`` and ``M`` carry their own). Without a constitutive
            matrix there is no stress output and no locking check.

        Examples
        --------
        >>> import skfem_contact as sc
        >>> from skfem_contact.model.meshes import bar
        >>> ref = sc.ElasticBody(bar(0.08, 0.01, 4), sc.Material(E=0.206e12, nu=0.0, rho=0.785e4),
        ...                      model="plane_stress", thickness=0.02)
        >>> copy = sc.ElasticBody.from_matrices(ref.basis, ref.K_full, ref.M_full,
        ...                                     model="plane_stress", thickness=0.02)
        >>> bool(copy.mass_total == ref.mass_total)
        True
        """
        if not cls.deformable:
            raise ValueError("from_matrices: a RigidBody has no stiffness; give its density or mass")
        mesh = getattr(basis, "mesh", basis)
        kin = kinematic_model(model, thickness, mesh)
        if hasattr(basis, "mesh"):
            own = kin.basis(mesh)
            if (type(basis.elem) is not type(own.elem) or basis.N != own.N
                    or not np.array_equal(basis.element_dofs, own.element_dofs)):
                raise ValueError(f"basis: K and M must be on the body's vector basis "
                                 f"(ElementVector({mesh.elem.__name__}()), {own.N} DOFs), got "
                                 f"{type(basis.elem).__name__} with {basis.N} DOFs")
        return cls(mesh, _Given(K, M), model=kin, **kwargs)

    def _check_user_matrices(self):
        """Refuse a user's K or M that the method cannot carry (shape, symmetry, definiteness,
        null space), naming the argument; our own materials' matrices are right by construction."""
        if isinstance(self.material, (Material, AnisotropicMaterial)):
            return
        given, names = self._given, (("K", "M") if self._given is not None else ("material", "mass"))
        K = _symmetric_matrix(names[0], given.K if given else asm(self.stiffness_form, self.basis),
                              self.basis.N)
        M = _symmetric_matrix(names[1], given.M if given else asm(self.mass_form, self.basis),
                              self.basis.N)
        if given or self.density is None:
            _check_positive_definite(names[1], M)
        if given:
            self._given = _Given(K, M)
        else:
            self.K_full = K                             # assembled once
        if self.supported:
            return          # its supports hold it: a K with springs to the ground is fine
        labels = self.kinematics.translations + self.kinematics.rotations
        Phi = self.rigid_modes(labels, free=False)
        bad = [lab for lab, phi in zip(labels, Phi.T)
               if np.abs(K @ phi).max() > 1e-9 * (abs(K) @ np.abs(phi)).max()]
        if bad:
            raise ValueError(f"{names[0]}: the stiffness must not resist rigid motion, but K phi != 0 "
                             f"for the rigid mode(s) {bad} of {self.model}")

    @property
    def voigt(self):
        """The constitutive matrix in Voigt form under the body's model, Pa, or None for the
        user's own form or matrices (orders of :class:`~skfem_contact.model.materials.AnisotropicMaterial`)."""
        if isinstance(self.material, (Material, AnisotropicMaterial)):
            return self.kinematics.voigt(self.material)
        return None

    @cached_property
    def dilatational_speed(self):
        """The fastest wave speed of the material under the body's model, m/s; None for the
        user's own form or matrices."""
        if self.voigt is None:
            return None
        return self.kinematics.dilatational_speed(self.material)

    def mirror_invariant(self, image, axis):
        """Whether K and M are their own mirror image about a line along ``axis`` (2,).

        ``image`` is each node's mirror node (the mesh is known to be symmetric).
        An isotropic material is invariant by isotropy; an anisotropic one, or a
        user's form or matrices, is checked on the matrices (1e-12 relative).
        """
        if isinstance(self.material, Material):
            return True
        a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        R = 2.0 * np.outer(a, a) - np.eye(2)             # reflects the displacement
        nd = self.node_dofs
        rows = np.concatenate([nd[i, image] for i in range(2) for _ in range(2)])
        cols = np.concatenate([nd[j] for _ in range(2) for j in range(2)])
        vals = np.concatenate([np.full(nd.shape[1], R[i, j]) for i in range(2) for j in range(2)])
        P = sp.csr_matrix((vals, (rows, cols)), shape=(self.basis.N,) * 2)
        P.eliminate_zeros()
        return all(abs(P @ A @ P.T - A).max() <= 1e-12 * abs(A).max()
                   for A in (self.K_full, self.M_full))

    def _support(self, name, value):
        """``(components, u)`` of a support; ``u`` None unless it is a prescribed motion."""
        if isinstance(value, tuple) and len(value) == 2 and callable(value[1]):
            self.kinematics.vector(f"{name}[1](0.0)", value[1](0.0))
            return self.kinematics.components(name, value[0]), value[1]
        return self.kinematics.components(name, value), None

    def _load(self, name, value):
        """A constant load vector, or a callable of t whose value at t = 0 is one."""
        if callable(value):
            self.kinematics.vector(f"{name}(0.0)", value(0.0))
            return value
        return self.kinematics.vector(name, value)

    # -- geometry --------------------------------------------------------
    @cached_property
    def size(self):
        """Diameter of the bounding box, m: the length scale for relative tolerances."""
        return float(np.linalg.norm(self.mesh.p.max(axis=1) - self.mesh.p.min(axis=1)))

    @cached_property
    def radius(self):
        """Largest distance of a node from the COM, m."""
        return float(np.sqrt((self.r0**2).sum(axis=0)).max())

    @cached_property
    def h_min(self):
        """Shortest distance between neighbouring nodes of a facet, m (half an edge for P2);
        in 3D the shortest element edge (the model's ``edge_nodes``)."""
        ends = self.kinematics.edge_nodes(self.mesh, self.order)
        e = self.mesh.p[:, ends[1]] - self.mesh.p[:, ends[0]]
        return float(np.sqrt((e**2).sum(axis=0)).min())

    def facet_nodes(self, facets):
        """The nodes of each facet in order along it, (order + 1, n): the model's."""
        return self.kinematics.facet_nodes(self.mesh, self.order, facets)

    def surface_segments(self, facets):
        """The contact surface's segments on ``facets``, (2, n_segments) node pairs: the model's."""
        return self.kinematics.surface_segments(self.mesh, self.order, facets)

    # -- basis and DOF maps ----------------------------------------------
    @cached_property
    def basis(self):
        return self.kinematics.basis(self.mesh)

    @cached_property
    def node_dofs(self):
        """(dim, n_nodes) global DOF numbers of each node (column of ``mesh.p``).

        Vertices, then edge mid-nodes (3D), facet mid-nodes or centres, element centres:
        scikit-fem numbers a vector Lagrange basis node by node in this order, which is checked here
        against the DOF locations so that a change there cannot mis-index.
        """
        b, dim = self.basis, self.mesh.p.shape[0]
        dofs = np.hstack([d for d in (b.nodal_dofs, b.edge_dofs, b.facet_dofs, b.interior_dofs)
                          if d is not None and d.size])
        if dofs.shape != (dim, self.mesh.p.shape[1]) or dofs.max() >= b.N or not all(
                np.allclose(b.doflocs[:, dofs[c]], self.mesh.p, rtol=0.0, atol=1e-12 * self.size)
                for c in range(dim)):
            raise ValueError(f"mesh: the DOFs of {type(self.mesh).__name__} are not one per node "
                             f"of mesh.p; supported are {self.kinematics.supported_meshes}")
        return dofs

    @cached_property
    def fixed_dofs(self):
        """DOFs held at zero: the supports', and those the model imposes (an axis)."""
        fixed = [self.node_dofs[c, np.unique(self.facet_nodes(boundary_facets(self.mesh, key)))]
                 for key, comps in self.supports.items() for c in comps]
        fixed.append(self.kinematics.imposed_dofs(self.mesh, self.node_dofs, self.size))
        return np.unique(np.concatenate(fixed)).astype(np.int64)

    @cached_property
    def free_dofs(self):
        return np.setdiff1d(np.arange(self.basis.N), self.fixed_dofs)

    @cached_property
    def moving_supports(self):
        """``[(name, u, components, dofs)]`` of the supports with a prescribed motion.

        Each DOF of ``dofs`` (among :attr:`fixed_dofs`) follows component
        ``components[k]`` of ``u(t)``; a DOF held by two supports is refused.
        """
        out, held = [], [self.kinematics.imposed_dofs(self.mesh, self.node_dofs, self.size)]
        for key, comps in self.supports.items():
            if key not in self.support_motions:
                nodes = np.unique(self.facet_nodes(boundary_facets(self.mesh, key)))
                held += [self.node_dofs[c, nodes] for c in comps]
        held = np.concatenate(held)
        for key, u in self.support_motions.items():
            nodes = np.unique(self.facet_nodes(boundary_facets(self.mesh, key)))
            comps = np.repeat(self.supports[key], nodes.size)
            dofs = self.node_dofs[comps, np.tile(nodes, len(self.supports[key]))]
            if np.intersect1d(dofs, held).size:
                raise ValueError(f"supports[{key!r}]: a moving support shares DOFs with another "
                                 f"support (a node on both boundaries): give them apart")
            held = np.concatenate([held, dofs])
            out.append((f"supports[{key!r}]", u, comps, dofs))
        return out

    def support_motion(self, t):
        """(N_all,) displacement the moving supports prescribe at ``t`` (s), m; 0 elsewhere."""
        u = np.zeros(self.basis.N)
        for name, f, comps, dofs in self.moving_supports:
            u[dofs] = self.kinematics.vector(f"{name}[1]({t!r})", f(t))[comps]
        return u

    @property
    def supported(self):
        """True if the body has supports, hence no rigid part."""
        return bool(self.supports)

    # -- assembled matrices and loads: all DOFs, then the free ones ------
    @cached_property
    def K_full(self):
        """Stiffness over all DOFs, N/m: the given matrix, or the stiffness form assembled."""
        if self._given is not None:
            return self._given.K
        return asm(self.stiffness_form, self.basis).tocsr()

    @cached_property
    def M_full(self):
        """Mass over all DOFs, kg: the given matrix or the mass form assembled; HRZ-lumped
        for ``mass="lumped"``."""
        M = self._given.M if self._given is not None else asm(self.mass_form, self.basis).tocsr()
        return M if self.mass_kind == "consistent" else hrz_lumped(M, self.node_dofs)

    def release_quadrature(self):
        """Free the basis' fields at the quadrature points once ``K``, ``M`` and the loads are
        assembled: no step reads them, and a 3D body holds GBs there (the hexahedral block
        of 1e5 DOFs 1.6 GB of its 1.8 GB basis, 64 points per element). Used by ``bench
        --solid`` at its largest sizes; assembling on the body afterwards raises."""
        for name in ("K_full", "M_full", "F_full", "time_loads"):
            getattr(self, name)
        self.basis.basis = None        # each basis function's value and gradient per point
        self.basis.dx = None

    def _load_bases(self):
        """``(name, value, basis)`` of each load: ``body_force``, then each traction."""
        out = [] if self.body_force is None else [("body_force", self.body_force, self.basis)]
        for key, trac in self.tractions.items():
            out.append((f"tractions[{key!r}]", trac, FacetBasis(
                self.mesh, self.basis.elem, facets=boundary_facets(self.mesh, key, "tractions"))))
        return out

    @cached_property
    def F_full(self):
        """Constant external load vector (global frame), N; zeros without loads.

        Loads given as functions of time are not in it: see :attr:`time_loads`.
        """
        F = np.zeros(self.basis.N)
        for _, value, basis in self._load_bases():
            if not callable(value):
                F += asm(self.kinematics.load(value), basis)
        return F

    @cached_property
    def time_loads(self):
        """``[(name, f, B)]``, the loads given as functions of time ``f(t)``.

        ``B`` (N_all, dim) holds the load vectors of unit densities along each
        axis: the load at ``t`` is ``B @ f(t)``, N (the density is uniform in
        space, so the vector is linear in ``f(t)``).
        """
        out = []
        for name, f, basis in self._load_bases():
            if callable(f):
                dim = self.node_dofs.shape[0]
                B = np.column_stack([asm(self.kinematics.load(e), basis) for e in np.eye(dim)])
                out.append((name, f, B))
        return out

    def F_at(self, t):
        """The external load vector at time ``t`` (s), global frame, all DOFs, N."""
        F = self.F_full
        for name, f, B in self.time_loads:
            F = F + B @ self.kinematics.vector(f"{name}({t!r})", f(t))
        return F

    @cached_property
    def K(self):
        f = self.free_dofs
        return self.K_full[f][:, f].tocsr()

    @cached_property
    def M(self):
        f = self.free_dofs
        return self.M_full[f][:, f].tocsr()

    @cached_property
    def F(self):
        return self.F_full[self.free_dofs]

    # -- rigid modes and mass properties, in any dimension ---------------
    @cached_property
    def _translations(self):
        """(N_all, dim) unit translation fields on all DOFs."""
        T = np.zeros((self.basis.N, self.node_dofs.shape[0]))
        for c, dofs in enumerate(self.node_dofs):
            T[dofs, c] = 1.0     # Lagrange: the interpolant of 1 is 1 at every node
        return T

    @cached_property
    def mass_total(self):
        """Total mass, kg (the whole circumference for axisymmetric bodies)."""
        t = self._translations[:, 0]
        return float(t @ (self.M_full @ t))

    @cached_property
    def com(self):
        """Reference centre of mass, m (global frame); on the axis of a body of revolution."""
        x, T = self.basis.doflocs, self._translations
        return np.array([T[:, c] @ (self.M_full @ x[c]) / self.mass_total
                         if c in self.kinematics.centred_axes() else 0.0 for c in range(x.shape[0])])

    @cached_property
    def r0(self):
        """(dim, n_nodes) node positions relative to the COM, body frame, m."""
        return self.mesh.p - self.com[:, None]

    @cached_property
    def inertia(self):
        """Rotational inertia about the COM over the model's rotations, kg m^2.

        ``(k, k)``: ``[[J_G]]`` in 2D, empty for a body of revolution, the
        inertia tensor for three rotations.
        """
        return self.rigid_mass(self.kinematics.rotations)

    deformable = True

    def rigid_modes(self, labels, free=True):
        """(n, k) rigid modes ``Phi`` for rigid DOF ``labels``, on the free DOFs or all.

        Each is the model's rigid field (:meth:`KinematicModel.rigid_field`,
        about the COM) at the DOF locations: ``"x"``, ``"y"`` unit
        translations, ``"theta"`` the infinitesimal rotation ``(-y0, x0)``.
        """
        x = self.basis.doflocs - self.com[:, None]
        comp, every = np.argmax(self._translations, axis=1), np.arange(self.basis.N)
        cols = [self.kinematics.rigid_field(lab, x)[comp, every] for lab in labels]
        Phi = np.column_stack(cols) if cols else np.zeros((self.basis.N, 0))
        return Phi[self.free_dofs] if free else Phi

    def rigid_mass(self, labels, M=None):
        """``M0 = Phi^T M Phi`` over all DOFs (``M``: the body's own by default).

        ``diag(m, m, J_G)`` for ``("x", "y", "theta")``.
        """
        Phi = self.rigid_modes(labels, free=False)
        return Phi.T @ ((self.M_full if M is None else M) @ Phi)

    def mean_axis_rows(self, labels, M=None):
        """The mean-axis rows ``M1 = Phi^T M`` on the free DOFs, (k, n_free) (eqs 62-63).

        ``M`` is a mass on the free DOFs, the body's own :attr:`M` by default.
        """
        return ((self.M if M is None else M) @ self.rigid_modes(labels)).T

    def rigid_labels(self, rotation):
        """The rigid DOFs this body carries: none if supported, else its model's frame."""
        return () if self.supported else self.kinematics.frame_labels(rotation)


class RigidBody(ElasticBody):
    """A body with no deformation DOFs: only its rigid motion and ``M0``.

    Parameters
    ----------
    mesh : skfem.Mesh or (n, 2) array
        The body's shape (used for its mass properties and its surface), m:
        a mesh, or the vertices of a convex polygon (fanned into triangles
        from its centroid; the boundary is named ``"surface"``).
    density : float, optional
        kg/m^3; or give ``mass`` (kg) instead and the density follows from the area.
    mass : float, optional
    model, thickness, velocity, angular_velocity, rotation, name
        As for :class:`ElasticBody`.

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.model.meshes import bar
    >>> hammer = sc.RigidBody(bar(0.1, 0.1, 1, 1), mass=2.0, model="plane_stress",
    ...                       thickness=0.1, velocity=(1.0, 0.0))
    >>> round(hammer.mass_total, 12)
    2.0
    >>> wedge = sc.RigidBody([(0, 0), (1, 0), (0, 1)], density=3.0)
    >>> round(wedge.mass_total, 12), sorted(wedge.mesh.boundaries)
    (1.5, ['surface'])
    """

    deformable = False

    def __init__(self, mesh, density=None, mass=None, model=None, thickness=None,
                 velocity=None, angular_velocity=None, rotation="auto", name=None):
        if (density is None) == (mass is None):
            raise ValueError("give exactly one of density (kg/m^3) and mass (kg)")
        if not hasattr(mesh, "p"):
            mesh = polygon_mesh(mesh)
        rho = 1.0 if density is None else density
        super().__init__(mesh, Material(E=1.0, nu=0.0, rho=rho), model=model, thickness=thickness,
                         velocity=velocity, angular_velocity=angular_velocity, rotation=rotation,
                         name=name)
        if mass is not None:
            mass = float(mass)
            if not np.isfinite(mass) or mass <= 0.0:
                raise ValueError(f"mass must be a finite number > 0, got {mass!r}")
            self.material = Material(E=1.0, nu=0.0, rho=mass / self.mass_total)
            self.mass_form = self.kinematics.mass(self.material.rho)
            for key in ("M_full", "mass_total", "com", "r0", "inertia"):
                self.__dict__.pop(key, None)

    @cached_property
    def free_dofs(self):
        return np.zeros(0, dtype=np.int64)

    def __repr__(self):
        return f"RigidBody({self.name or type(self.mesh).__name__}, m={self.mass_total:.4g} kg)"


def polygon_mesh(vertices):
    """A ``MeshTri1`` of a convex polygon, fanned from its centroid; boundary ``"surface"``.

    Parameters
    ----------
    vertices : (n, 2) array
        The corners, m, in order around the polygon (either direction), n >= 3.
    """
    from skfem import MeshTri
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
        raise ValueError("shape: a convex polygon needs an (n, 2) array of n >= 3 finite corners")
    area2 = np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    if area2 == 0.0:
        raise ValueError("shape: the polygon has no area")
    if area2 < 0.0:
        v = v[::-1]
    edges = np.roll(v, -1, axis=0) - v
    turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    if np.any(turns < 0.0):
        raise ValueError("shape: the polygon must be convex (give a mesh for other shapes)")
    n = v.shape[0]
    p = np.vstack([v, v.mean(axis=0)]).T
    t = np.array([np.arange(n), (np.arange(n) + 1) % n, np.full(n, n)])
    mesh = MeshTri(p, t)
    return mesh.with_boundaries({"surface": lambda x: np.ones(x.shape[1], dtype=bool)})
