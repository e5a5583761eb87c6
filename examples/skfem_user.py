"""From a static scikit-fem script to an impact: what skfem_contact adds.
======================================================================

Part 1 is the script a scikit-fem user already has: a steel part, 2 m long
and 0.2 m high (plane strain, per metre of thickness), clamped at its left
end and loaded by a downward traction of 1 MPa on its right end, solved
with ``asm``, ``condense`` and ``solve``. Its tip deflection is checked
against Euler-Bernoulli beam theory, P L^3 / (3 E' I) with E' = E / (1 - nu^2)
for plane strain. The FE tip comes out about 3 % smaller on the 40 x 4 mesh:
bilinear quads are too stiff in bending when coarse (shear locking), which
outweighs the shear deformation that beam theory leaves out (80 x 8 gives
0.5 % smaller).

Part 2 takes the same mesh and material and, in a handful of lines, gives
the part (now free) an initial velocity of 1 m/s along its axis into a rigid
wall (``RigidPlane``) at its right end. Simple estimate: a long part carries
the impact as a plane wave at the plate speed c = sqrt(E' / rho), so the
wall's force is rho c A v0 (A = H x 1 m) for 2 L / c, after which the part
bounces off. Right at the impact the free top and bottom faces have not
yet had time to expand sideways, so the very first force follows the
stiffer P-wave speed sqrt((lambda + 2 mu) / rho) and the discrete model adds
a Gibbs overshoot; the peak therefore sits above the plateau. The force
also swings by about 10 % about the plateau: the 2D wave is dispersive, and
its front rings at the frequency of the part's thickness mode.

Run ``python skfem_user.py`` to print both parts and write ``skfem_user.png``.
"""
import numpy as np
from skfem import (Basis, ElementQuad1, ElementVector, FacetBasis, LinearForm, MeshQuad, asm,
                   condense, solve)
from skfem.models.elasticity import lame_parameters, linear_elasticity

LENGTH, HEIGHT = 2.0, 0.2                # m
E, NU, RHO = 210e9, 0.3, 7850.0          # Pa, -, kg/m^3


# --------------------------------------------------------------- plain scikit-fem
def part_mesh(nx=40, ny=4):
    """The part as a scikit-fem quad mesh with "left" and "right" boundaries."""
    mesh = MeshQuad.init_tensor(np.linspace(0, LENGTH, nx + 1), np.linspace(0, HEIGHT, ny + 1))
    return mesh.with_boundaries({"left": lambda x: np.isclose(x[0], 0.0),
                                 "right": lambda x: np.isclose(x[0], LENGTH)})


def static_tip_deflection(mesh, q=1e6):
    """Clamped left, downward traction ``q`` (Pa) on the right: ``(FE tip, beam theory)``, m."""
    basis = Basis(mesh, ElementVector(ElementQuad1()))
    K = asm(linear_elasticity(*lame_parameters(E, NU)), basis)

    @LinearForm
    def traction(v, w):
        return -q * v[1]

    f = asm(traction, FacetBasis(mesh, basis.elem, facets=mesh.boundaries["right"]))
    u = solve(*condense(K, f, D=basis.get_dofs("left")))
    tip = u[basis.nodal_dofs[1, np.isclose(mesh.p[0], LENGTH)]].mean()
    beam = -q * HEIGHT * LENGTH ** 3 / (3 * E / (1 - NU ** 2) * HEIGHT ** 3 / 12)
    return float(tip), float(beam)


# ------------------------------------------------------ what skfem_contact adds
def impact(mesh, dt, t_end, v0=1.0):
    """The same mesh and material, free, hitting a rigid wall at ``v0`` (m/s)."""
    import skfem_contact as sc
    part = sc.ElasticBody(mesh, sc.Material(E=E, nu=NU, rho=RHO), model="plane_strain",
                          thickness=1.0, velocity=(v0, 0.0), name="part")
    wall = sc.RigidPlane(point=(LENGTH, 0.0), normal=(-1.0, 0.0))
    scene = sc.Scene([part], contacts=[sc.Contact(part, wall, surface_a="right")])
    return sc.simulate(scene, dt=dt, t_end=t_end)


# ------------------------------------------------------------------ the estimates
def plate_speed():
    """Plane-strain plate (long-wave) speed ``sqrt(E / ((1 - nu^2) rho))``, m/s."""
    return float(np.sqrt(E / ((1 - NU ** 2) * RHO)))


def p_wave_speed():
    lam, mu = lame_parameters(E, NU)
    return float(np.sqrt((lam + 2 * mu) / RHO))


def run(nx=40, ny=4, v0=1.0):
    """Both parts on one mesh.

    Returns
    -------
    (Result, dict)
        The impact run and the summary: ``tip`` and ``tip_beam`` (m) of the
        static part; ``plateau_force`` (mean for 0.2 < t / (2L/c) < 0.8, N per m
        of thickness), ``peak_force`` (N/m), ``duration`` (s) and the estimates
        ``plate_force`` = rho c A v0, ``p_wave_force``, ``plate_duration`` = 2 L / c.
    """
    mesh = part_mesh(nx, ny)
    tip, beam = static_tip_deflection(mesh)
    c, T = plate_speed(), 2 * LENGTH / plate_speed()
    res = impact(mesh, dt=LENGTH / nx / c, t_end=1.5 * T, v0=v0)   # one element per step
    tf, F = res.force_time, res.contact_force[:, 0]
    window = (tf > 0.2 * T) & (tf < 0.8 * T)
    return res, dict(tip=tip, tip_beam=beam, plateau_force=float(F[window].mean()),
                     peak_force=float(F.max()), duration=float(res.t[np.nonzero(F > 0)[0][-1]]),
                     plate_force=RHO * c * HEIGHT * v0, p_wave_force=RHO * p_wave_speed() * HEIGHT * v0,
                     plate_duration=T, energy_ratio=float(res.energy["total"][-1] / res.energy["total"][0]))


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    from skfem_contact.apps.plots import plot_contact_force

    res, s = run()
    print(f"static tip deflection {s['tip'] * 1e3:.4f} mm (Euler-Bernoulli {s['tip_beam'] * 1e3:.4f} mm)")
    print(f"impact plateau {s['plateau_force'] / 1e6:.3f} MN/m (rho c A v0 = {s['plate_force'] / 1e6:.3f}), "
          f"peak {s['peak_force'] / 1e6:.3f} MN/m (P-wave impedance {s['p_wave_force'] / 1e6:.3f})")
    print(f"contact ends {s['duration'] * 1e6:.1f} us (2 L / c = {s['plate_duration'] * 1e6:.1f} us); "
          f"energy after / before {s['energy_ratio']:.4f}")
    F, T = s["plate_force"], s["plate_duration"]
    ax = plot_contact_force(res, labels=["40 x 4 quads"], exact=lambda t: np.where((t > 0) & (t < T), F, 0.0))
    ax.lines[-1].set_label("rho c A v0 for 2 L / c")
    ax.legend(fontsize=8)
    ax.set_ylabel("contact force [N per m of thickness]")
    ax.figure.tight_layout()
    ax.figure.savefig("skfem_user.png", dpi=120)
