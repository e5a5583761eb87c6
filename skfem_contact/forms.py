"""Weak forms in scikit-fem style: elasticity, mass and loads.

Every form carries the out-of-plane measure ``weight(x)``: the thickness ``t``
in plane stress/strain, ``2 pi r`` for an axisymmetric body in the (r, z) plane,
so assembled matrices and forces are totals over the whole body.
"""
import numpy as np
from skfem import BilinearForm, LinearForm
from skfem.helpers import ddot, dot, sym_grad, trace


def measure(model, thickness):
    """Return ``weight(x)``: thickness for plane models, ``2 pi r`` for axisymmetric."""
    if model == "axisymmetric":
        return lambda x: 2.0 * np.pi * x[0]
    return lambda x: thickness + 0.0 * x[0]


def elasticity(lam, mu, model, thickness=1.0):
    """Stiffness form ``int (lambda tr(e) tr(e') + 2 mu e:e') weight``.

    The axisymmetric form adds the hoop strain ``u_r / r`` to the trace and to
    the double contraction (``x[0]`` is r).
    """
    weight = measure(model, thickness)
    hoop = model == "axisymmetric"

    @BilinearForm
    def stiffness(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        tu, tv, inner = trace(eu), trace(ev), ddot(eu, ev)
        if hoop:
            r = w.x[0]
            tu, tv = tu + u[0] / r, tv + v[0] / r
            inner = inner + u[0] * v[0] / r**2
        return (lam * tu * tv + 2.0 * mu * inner) * weight(w.x)

    return stiffness


def mass(rho, model, thickness=1.0):
    """Consistent mass form ``int rho u.v weight`` on a vector basis."""
    weight = measure(model, thickness)

    @BilinearForm
    def mass_form(u, v, w):
        return rho * dot(u, v) * weight(w.x)

    return mass_form


def load(vector, model, thickness=1.0):
    """Load form ``int f.v weight`` for a constant force density ``vector``.

    On a cell basis ``vector`` is a body force (N/m^3); on a facet basis it is a
    traction (Pa).
    """
    weight = measure(model, thickness)
    f = np.asarray(vector, dtype=float)

    @LinearForm
    def load_form(v, w):
        return (f[0] * v[0] + f[1] * v[1]) * weight(w.x)

    return load_form
