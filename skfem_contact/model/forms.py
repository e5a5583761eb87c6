"""Weak forms in scikit-fem style: elasticity, mass and loads, for any kinematic model.

Each factory takes the pieces of a body's kinematic model
(:mod:`skfem_contact.model.models`): ``weight(x)``, the measure's factor (the
thickness ``t`` of a plane body, ``2 pi r`` for an axisymmetric one, 1 in 3D),
so that assembled matrices and forces are totals over the whole body, and
``strain(u, x)``, the symmetric gradient and the hoop strain (None where the
model has none, else ``(u_r, r)``).
"""
from skfem import BilinearForm, LinearForm
from skfem.helpers import ddot, dot, trace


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
