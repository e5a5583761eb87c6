"""A user's own skfem model with an anisotropic material: an orthotropic block landing flat.
=========================================================================================

A scikit-fem user has an orthotropic plane-stress model of their own: a
stiffness ``BilinearForm`` written with ``skfem.helpers`` from the Voigt
matrix ``C`` (strains ``(e_xx, e_yy, gamma_xy)``, engineering shear), four
times stiffer along x than along y, with no Poisson coupling (``C12 = 0``).
The block, 0.05 m wide, 0.1 m high and 1 m thick, of density 1000 kg/m^3,
falls flat at v0 = 0.1 m/s onto a rigid floor.

The model goes into skfem_contact three ways, which give the same run:

1. the user's form as it is, ``ElasticBody(mesh, form, density=rho)``;
2. the same ``C`` as ``AnisotropicMaterial(C, rho)``;
3. ``K`` and ``M`` assembled by plain scikit-fem, ``ElasticBody.from_matrices``.

Reference: with ``C12 = C23 = 0`` a uniform compression along y stresses
nothing else, so the landing is an exact 1D wave at ``c = sqrt(C22 / rho)``
= 1000 m/s (the stiffer x direction plays no part): the floor pushes with
``rho c A v0`` = 5000 N for ``2 H / c`` = 0.2 ms, then the block leaves.

Run ``python anisotropic_block.py`` to print the plateaus and write ``anisotropic_block.png``.
"""
import numpy as np
from skfem import Basis, BilinearForm, ElementQuad1, ElementVector, asm
from skfem.helpers import dot, sym_grad

import skfem_contact as sc
from skfem_contact.model.meshes import bar

WIDTH, HEIGHT, RHO, V0 = 0.05, 0.1, 1000.0, 0.1          # m, m, kg/m^3, m/s
C = np.array([[4e9, 0.0, 0.0],
              [0.0, 1e9, 0.0],
              [0.0, 0.0, 0.3e9]])                        # Pa, (xx, yy, xy), engineering shear


# --------------------------------------------------------------- the user's skfem model
@BilinearForm
def orthotropic(u, v, w):
    """``eps(v)^T C eps(u)`` per metre of thickness (the block is 1 m thick)."""
    eu, ev = sym_grad(u), sym_grad(v)
    a = [eu[0, 0], eu[1, 1], 2.0 * eu[0, 1]]
    b = [ev[0, 0], ev[1, 1], 2.0 * ev[0, 1]]
    return sum(C[i, j] * b[i] * a[j] for i in range(3) for j in range(3) if C[i, j] != 0.0)


@BilinearForm
def mass(u, v, w):
    return RHO * dot(u, v)


# ------------------------------------------------------------------- the landing
def land(how, ny=20, nx=4):
    """The block, given ``how`` ("form", "material" or "matrices"), landing flat.

    Returns
    -------
    (Result, dict)
        The run and its ``plateau_force`` (mean force over the middle 60 % of
        the exact contact time, N), with ``exact_force`` and ``duration`` (s).
    """
    mesh = bar(WIDTH, HEIGHT, nx, ny)
    kw = dict(model="plane_stress", thickness=1.0, velocity=(0.0, -V0), name=how)
    if how == "form":
        block = sc.ElasticBody(mesh, orthotropic, density=RHO, **kw)
    elif how == "material":
        block = sc.ElasticBody(mesh, sc.AnisotropicMaterial(C, RHO), **kw)
    else:
        basis = Basis(mesh, ElementVector(ElementQuad1()))
        block = sc.ElasticBody.from_matrices(basis, asm(orthotropic, basis), asm(mass, basis), **kw)
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    scene = sc.Scene([block], contacts=[sc.Contact(block, floor, surface_a="bottom")])
    c = np.sqrt(C[1, 1] / RHO)
    dt, T = HEIGHT / ny / c, 2.0 * HEIGHT / c                 # CFL 1 along y
    res = sc.simulate(scene, dt=dt, t_end=round(1.5 * T / dt) * dt)
    tf, F = res.force_time, res.contact_force[:, 0]
    on = F > 0.0
    return res, dict(plateau_force=float(F[(tf >= 0.2 * T) & (tf <= 0.8 * T)].mean()),
                     exact_force=float(RHO * c * WIDTH * 1.0 * V0),
                     duration=float(tf[on][-1] - tf[on][0] + dt), exact_duration=float(T))


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for how, style in (("form", "-"), ("material", "--"), ("matrices", ":")):
        res, s = land(how)
        print(f"{how:9s} plateau {s['plateau_force']:.1f} N (rho c A v0 = {s['exact_force']:.0f} N), "
              f"contact {s['duration'] * 1e3:.3f} ms (2 H / c = {s['exact_duration'] * 1e3:.3f} ms)")
        ax.plot(res.force_time * 1e3, res.contact_force[:, 0], style, label=how)
    ax.axhline(s["exact_force"], color="k", lw=0.8, label="rho c A v0")
    ax.set_xlabel("t (ms)")
    ax.set_ylabel("floor force (N)")
    ax.legend()
    fig.tight_layout()
    fig.savefig("anisotropic_block.png", dpi=120)
