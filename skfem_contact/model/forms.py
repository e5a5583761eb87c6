"""Weak forms in scikit-fem style: elasticity, mass and loads, for any kinematic model.

Each factory takes the pieces of a body's kinematic model
(:mod:`skfem_contact.model.models`): ``weight(x)``, the measure's factor (the
thickness ``t`` of a plane body, ``2 pi r`` for an axisymmetric one, 1 in 3D),
so that assembled matrices and forces are totals over the whole body, and
``strain(u, x)``, the symmetric gradient and the hoop strain (None where the
model has none, else ``(u_r, r)``).
"""
import numpy as np
from skfem import BilinearForm, LinearForm
from skfem.helpers import ddot, div, dot, trace, transpose


def elasticity(lam, mu, strain, weight):
    """Stiffness form ``int (lambda tr(e) tr(e') + 2 mu e:e') weight`` (Pa, Lame parameters).

    ``strain(u, x)`` returns ``(e, hoop)``; a hoop strain ``u_r / r``
    (axisymmetric), given as the pair ``(u_r, r)``, is the third normal
    strain: it adds to the trace and to the double contraction.
    """

    @BilinearForm
    def stiffness(u, v, w):
        (eu, hu), (ev, hv) = strain(u, w.x), strain(v, w.x)
        tu, tv, inner = trace(eu), trace(ev), ddot(eu, ev)
        if hu is not None:
            # u_r v_r / r^2, not (u_r / r)(v_r / r): K to the last bit as before, as an
            # ill-conditioned contact LCP of the sphere suite turned on a 1e-17 change in K
            (ur, r), (vr, _) = hu, hv
            tu, tv = tu + ur / r, tv + vr / r
            inner = inner + ur * vr / r**2
        return (lam * tu * tv + 2.0 * mu * inner) * weight(w.x)

    return stiffness


def solid_elasticity(lam, mu):
    """3D isotropic stiffness form ``int (lambda div u div v + 2 mu e(u):e(v)) dV`` (Pa).

    :func:`elasticity`'s form for a 3D body (weight 1, no hoop strain), written on
    the gradients: ``2 e(u):e(v) = grad u : (grad v + grad v^T)``, so that no
    symmetrised copy is made for each of the element's (24 x 24 on a hex) pairs of
    basis functions. The same matrix to round-off (5e-16), assembled 4x faster.
    """

    @BilinearForm
    def stiffness(u, v, w):
        gu, gv = u.grad, v.grad
        return lam * div(u) * div(v) + mu * (ddot(gu, gv) + ddot(gu, transpose(gv)))

    return stiffness


def _voigt(e, hoop):
    """Strain in Voigt order with engineering shear: ``(e_xx, e_yy, [u_r / r,] 2 e_xy)``."""
    normal = [e[0, 0], e[1, 1]] + ([hoop[0] / hoop[1]] if hoop is not None else [])
    return normal + [2.0 * e[0, 1]]


def voigt_elasticity(C, strain, weight):
    """Stiffness form ``int eps(v)^T C eps(u) weight`` of a Voigt matrix ``C`` (Pa).

    The strain vector is :func:`_voigt`'s (the orders of
    :class:`~skfem_contact.model.materials.AnisotropicMaterial`); ``strain`` and
    ``weight`` as for :func:`elasticity`.
    """
    terms = [(i, j, float(c)) for (i, j), c in np.ndenumerate(C) if c != 0.0]

    @BilinearForm
    def stiffness(u, v, w):
        eu, ev = _voigt(*strain(u, w.x)), _voigt(*strain(v, w.x))
        return sum(c * ev[i] * eu[j] for i, j, c in terms) * weight(w.x)

    return stiffness


def mass(rho, weight):
    """Consistent mass form ``int rho u.v weight`` on a vector basis (rho in kg/m^3)."""

    @BilinearForm
    def mass_form(u, v, w):
        return rho * dot(u, v) * weight(w.x)

    return mass_form


def load(vector, weight):
    """Load form ``int f.v weight`` for a constant force density ``vector``.

    On a cell basis ``vector`` is a body force (N/m^3); on a facet basis it is a
    traction (Pa).
    """
    f = [float(c) for c in vector]

    @LinearForm
    def load_form(v, w):
        return sum(fc * v[c] for c, fc in enumerate(f)) * weight(w.x)

    return load_form
