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
