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
    ``asm`` of it takes :class:`SolidStiffness`'s vectorised path.
    """

    def stiffness(u, v, w):
        gu, gv = u.grad, v.grad
        return lam * div(u) * div(v) + mu * (ddot(gu, gv) + ddot(gu, transpose(gv)))

    return SolidStiffness(stiffness, lam, mu)


#: Elements per block of :meth:`SolidStiffness._assemble`: bounds its scratch (about
#: 100 MB for hexahedra with 64 quadrature points).
ELEMENT_BLOCK = 4096


class SolidStiffness(BilinearForm):
    """The 3D isotropic stiffness form, assembled for all pairs of basis functions at once.

    skfem's loop evaluates the form once per pair of the element's basis functions
    (576 on a hexahedron, 64 quadrature points each): at 1e5 DOFs that took minutes.
    On a vector basis, function ``j`` is the scalar ``N_a`` on component ``c``, its
    gradient ``e_c (grad N_a)^T``; with ``H[e, (a,k), (b,l)] = sum_q dx d_k N_a d_l N_b``
    (one batched product per block of elements) the form's element matrix is

        K[(a,c), (b,d)] = lambda H[(a,c), (b,d)] + mu delta_cd sum_k H[(a,k), (b,k)]
                          + mu H[(a,d), (b,c)]

    the same integrand as :func:`solid_elasticity`'s, summed in another order: equal
    to round-off (tests/test_perf.py). Any other use (two bases, extra arguments, a
    basis whose functions are not of that form) takes skfem's loop.
    """

    def __init__(self, form, lam, mu):
        super().__init__(form)
        self.lam, self.mu = float(lam), float(mu)

    def _assemble(self, ubasis, vbasis=None, **kwargs):
        # asm passes its product index ``idx`` along: the form reads nothing else
        if (vbasis is not None and vbasis is not ubasis) or set(kwargs) - {"idx"}:
            return super()._assemble(ubasis, vbasis, **kwargs)
        split = _scalar_gradients(ubasis)
        if split is None:
            return super()._assemble(ubasis, vbasis, **kwargs)
        comp, grads = split                # (nb,), nb views (dim, nt, nq): d_k N of function j
        nb, (dim, nt, _) = comp.size, grads[0].shape
        data = np.empty((nb, nb, nt))
        same = comp[:, None] == comp[None, :]
        j, i = np.arange(nb)[:, None], np.arange(nb)[None, :]
        cu, cv = comp[:, None], comp[None, :]      # u = function j, v = function i
        for start in range(0, nt, ELEMENT_BLOCK):
            e = slice(start, min(nt, start + ELEMENT_BLOCK))
            G = np.stack([g[:, e] for g in grads], axis=1)        # (dim, nb, ne, nq)
            G = np.ascontiguousarray(G.transpose(2, 1, 0, 3)).reshape(-1, nb * dim, G.shape[-1])
            H = np.matmul(G * ubasis.dx[e][:, None, :], G.transpose(0, 2, 1))
            H = H.reshape(-1, nb, dim, nb, dim)            # [e, j, k, i, l] = int d_k N_j d_l N_i
            divs = H[:, j, cu, i, cv]                      # div u div v
            inner = np.trace(H, axis1=2, axis2=4)          # grad N_j . grad N_i
            cross = H[:, j, cv, i, cu]                     # grad u : grad v^T
            K = self.lam * divs + self.mu * (np.where(same, inner, 0.0) + cross)
            data[:, :, e] = K.transpose(1, 2, 0)
        dofs = ubasis.element_dofs
        rows = np.broadcast_to(dofs[None, :, :], (nb, nb, nt)).ravel()
        cols = np.broadcast_to(dofs[:, None, :], (nb, nb, nt)).ravel()
        return (np.array([rows, cols], dtype=np.int32), data.ravel(),
                (ubasis.N, ubasis.N), (nb, nb))


def _scalar_gradients(basis):
    """``(comp, grads)`` of a vector basis whose function ``j`` is a scalar on one component
    ``comp[j]`` (the other rows of its gradient exactly 0), ``grads[j] = d_k N_j``; else None."""
    comp, grads = [], []
    for fields in basis.basis:
        if len(fields) != 1 or fields[0].grad.ndim != 4:
            return None
        g = fields[0].grad                   # (dim, dim, nt, nq)
        rows = [k for k in range(g.shape[0]) if np.any(g[k])]
        if len(rows) != 1:
            return None
        comp.append(rows[0])
        grads.append(g[rows[0]])             # a view: the basis keeps them already
    return np.array(comp), grads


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
