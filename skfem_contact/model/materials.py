"""Linear elastic materials and their Lame parameters (3D, and per 2D model by name)."""
from dataclasses import dataclass

import numpy as np

#: The 2D kinematic models a body can use.
MODELS = ("plane_stress", "plane_strain", "axisymmetric")


def _check_positive(name, value):
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


def check_model(model):
    """Return ``model`` if it is one of :data:`MODELS`, else raise ``ValueError``."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    return model


@dataclass(frozen=True)
class Material:
    """An isotropic linear elastic material.

    Parameters
    ----------
    E : float
        Young's modulus, Pa (any consistent unit system works).
    nu : float
        Poisson's ratio, in (-1, 0.5).
    rho : float
        Mass density, kg/m^3.

    Examples
    --------
    >>> steel = Material(E=0.206e12, nu=0.0, rho=0.785e4)
    >>> round(steel.wave_speed)
    5123
    """

    E: float
    nu: float
    rho: float

    def __post_init__(self):
        object.__setattr__(self, "E", _check_positive("E", self.E))
        object.__setattr__(self, "rho", _check_positive("rho", self.rho))
        nu = float(self.nu)
        if not (-1.0 < nu < 0.5):
            raise ValueError(f"nu must lie in (-1, 0.5), got {self.nu!r}")
        object.__setattr__(self, "nu", nu)

    @property
    def wave_speed(self):
        """Bar wave speed ``c = sqrt(E/rho)``, m/s."""
        return float(np.sqrt(self.E / self.rho))

    @property
    def lame_3d(self):
        """Lame parameters ``(lambda, mu)`` of the material in 3D, Pa."""
        mu = self.E / (2.0 * (1.0 + self.nu))
        lam = self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        return lam, mu

    def lame(self, model):
        """Lame parameters ``(lambda, mu)`` for a 2D ``model`` name, Pa.

        Plane stress replaces lambda by ``2 lambda mu / (lambda + 2 mu)``; plane
        strain and axisymmetric use the 3D values (:attr:`lame_3d`). A body's
        own model gives them as ``body.kinematics.lame(material)``.
        """
        check_model(model)
        lam, mu = self.lame_3d
        if model == "plane_stress":
            lam = 2.0 * lam * mu / (lam + 2.0 * mu)
        return lam, mu


def _check_voigt(name, C):
    """``C`` as a finite, symmetric, positive definite square array, or ValueError naming ``name``."""
    C = np.array(C, dtype=float)
    if C.ndim != 2 or C.shape[0] != C.shape[1] or C.shape[0] not in (3, 4):
        raise ValueError(f"{name} must be a 3x3 (plane) or 4x4 (axisymmetric) matrix, "
                         f"got shape {C.shape}")
    if not np.all(np.isfinite(C)):
        raise ValueError(f"{name} must be finite")
    scale = np.abs(C).max()
    if np.abs(C - C.T).max() > 1e-12 * scale:
        raise ValueError(f"{name} must be symmetric (a hyperelastic tensor's Voigt matrix is): "
                         f"max |{name} - {name}^T| = {np.abs(C - C.T).max():.3g}, max |{name}| = {scale:.3g}")
    C = 0.5 * (C + C.T)
    eig = np.linalg.eigvalsh(C)
    # positive definite to round-off of its largest eigenvalue: a strain of zero energy
    # would be a mechanism, not a material
    if eig[0] <= 1e-12 * eig[-1]:
        raise ValueError(f"{name} must be positive definite: its eigenvalues run from "
                         f"{eig[0]:.6g} to {eig[-1]:.6g} Pa")
    return C


@dataclass(frozen=True, eq=False)
class AnisotropicMaterial:
    """A linear elastic material given by its constitutive matrix in Voigt form.

    ``sigma = C epsilon``, with the strains in this order and engineering shear
    (``gamma_xy = 2 e_xy``):

    - plane models, 3x3: ``(e_xx, e_yy, gamma_xy)`` -> ``(s_xx, s_yy, s_xy)``;
    - axisymmetric, 4x4: ``(e_rr, e_zz, e_tt, gamma_rz)`` with the hoop strain
      ``e_tt = u_r / r`` third -> ``(s_rr, s_zz, s_tt, s_rz)``.

    ``C`` is the matrix of the body's own hypothesis: for plane stress the
    inverse of the in-plane block of the 3D compliance, for plane strain the
    in-plane block of the 3D stiffness. The body's ``model`` only sets the
    measure (thickness or ``2 pi r``); it does not reduce ``C``.

    Parameters
    ----------
    C : (3, 3) or (4, 4) array_like
        Pa; symmetric and positive definite (to 1e-12 relative), else ValueError.
    rho : float
        Mass density, kg/m^3.

    Examples
    --------
    An orthotropic plane-stress layer, stiff along x:

    >>> import numpy as np
    >>> E1, E2, G12, nu12 = 140e9, 10e9, 5e9, 0.3
    >>> nu21 = nu12 * E2 / E1
    >>> d = 1.0 - nu12 * nu21
    >>> C = [[E1 / d, nu12 * E2 / d, 0.0], [nu12 * E2 / d, E2 / d, 0.0], [0.0, 0.0, G12]]
    >>> ply = AnisotropicMaterial(C, rho=1600.0)
    >>> round(ply.dilatational_speed("plane_stress"))    # along x: sqrt(C11 / rho)
    9384
    """

    C: np.ndarray
    rho: float

    def __post_init__(self):
        C = _check_voigt("C", self.C)
        C.setflags(write=False)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "rho", _check_positive("rho", self.rho))

    def voigt(self, model):
        """``C`` for a body of ``model`` (a name), Pa; ValueError if its size does not fit."""
        need = 4 if model == "axisymmetric" else 3
        if self.C.shape[0] != need:
            raise ValueError(f"material: C is {self.C.shape[0]}x{self.C.shape[0]} but a "
                             f"{model} body needs {need}x{need} (see AnisotropicMaterial)")
        return self.C

    def dilatational_speed(self, model):
        """The fastest plane wave speed in the model's plane, m/s.

        ``sqrt(max lambda(Gamma(n)) / rho)`` over in-plane directions ``n``
        (sampled every 0.25 degrees), with the acoustic tensor ``Gamma_ik =
        C_ijkl n_j n_l``; for an isotropic ``C`` it is ``sqrt((lambda + 2 mu) / rho)``.
        """
        return float(np.sqrt(max_acoustic(self.voigt(model)) / self.rho))


#: Voigt index of the in-plane strain components (i, j) in the 3x3 / 4x4 orders above.
_IN_PLANE = {3: ((0, 2), (2, 1)), 4: ((0, 3), (3, 1))}


def max_acoustic(C):
    """The largest eigenvalue of the acoustic tensor over in-plane directions, Pa."""
    V = np.array(_IN_PLANE[C.shape[0]])                 # V[i, j]: Voigt index of (i, j)
    Ct = C[V[:, :, None, None], V[None, None, :, :]]    # C_ijkl
    a = np.linspace(0.0, np.pi, 720, endpoint=False)
    n = np.array([np.cos(a), np.sin(a)])
    G = np.einsum("ijkl,ja,la->aik", Ct, n, n)
    return float(np.linalg.eigvalsh(G)[:, -1].max())


def isotropic_voigt(lam, mu, size):
    """The Voigt matrix (3x3 plane, 4x4 axisymmetric, orders of :class:`AnisotropicMaterial`)
    of Lame parameters ``lam``, ``mu``, Pa."""
    normal = size - 1
    C = np.zeros((size, size))
    C[:normal, :normal] = lam
    C[np.arange(normal), np.arange(normal)] = lam + 2.0 * mu
    C[-1, -1] = mu
    return C


def locking_ratio(C):
    """Volumetric over smallest deviatoric stiffness of a Voigt ``C``: ``2 (1 + lambda / mu)``
    (plane), ``3 lambda / mu + 2`` (axisymmetric) for an isotropic one; large when it locks."""
    m = np.ones(C.shape[0])
    m[-1] = 0.0                                          # the normal strains: a volume change
    Q = np.linalg.svd(m[None])[2][1:].T                  # an orthonormal basis orthogonal to m
    return float((m @ C @ m) / (m @ m) / np.linalg.eigvalsh(Q.T @ C @ Q)[0])
