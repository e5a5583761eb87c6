"""A bar hitting a rigid wall: the textbook wave problem, in units where everything is 1.
======================================================================================

A bar of length L = 1, Young's modulus E = 1, density rho = 1 and cross
section A = 1 (height 0.05, thickness 20) moves at v0 = 1 into a rigid wall
(``RigidPlane`` at x = 1, normal -x). The wave speed is c = sqrt(E / rho) = 1.

Exact solution: at impact a compressive wave of stress rho c v0 = 1 starts at
the wall and brings the bar to rest behind it. It reaches the free end at
t = L / c = 1, reflects as an unloading wave that sends the bar back at -v0,
and arrives at the wall at t = 2 L / c = 2, when the bar leaves. So the
contact force is exactly rho c A v0 = 1 for 0 < t < 2 and zero after, and the
bar leaves at -1 with all its energy back in rigid motion (the discrete model
keeps a small vibration and loses a fraction of a percent at the impacts).
The strain behind the wave is v0 / c = 1: a linear-theory exercise (the bar
is squeezed to zero length at t = 1), not a realistic impact. The COM
velocity falls linearly from +1 to -1 over the contact: the wall's constant
force 1 acting on the mass 1.

Run ``python bar_on_wall.py`` to print the numbers and write ``bar_on_wall.png``.
"""
import numpy as np

import skfem_contact as sc
from skfem_contact.model.meshes import bar

HEIGHT = 0.05


def run(n=64, cfl=1.0, t_end=3.0, fields_every=None):
    """Simulate with ``n`` elements along the bar at Courant number ``cfl``.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``plateau_force`` (mean force for 0.1 < t < 1.9, N),
        ``duration`` (the last step carrying force, s), ``final_velocity`` (m/s)
        and ``energy_ratio``.
    """
    unit = sc.Material(E=1.0, nu=0.0, rho=1.0)
    body = sc.ElasticBody(bar(1.0, HEIGHT, n), unit, model="plane_stress",
                          thickness=1.0 / HEIGHT, velocity=(1.0, 0.0), name="bar")
    wall = sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0))
    scene = sc.Scene([body], contacts=[sc.Contact(body, wall, surface_a="right")])
    res = sc.simulate(scene, dt=cfl / n, t_end=t_end, fields_every=fields_every)
    tf, F = res.force_time, res.contact_force[:, 0]
    window = (tf > 0.1) & (tf < 1.9)
    E = res.energy["total"]
    return res, dict(plateau_force=float(F[window].mean()),
                     duration=float(res.t[np.nonzero(F > 0)[0][-1]]),
                     final_velocity=float(res.com_velocity[-1, 0, 0]),
                     energy_ratio=float(E[-1] / E[0]), exact_force=1.0, exact_duration=2.0)


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from skfem_contact.apps.plots import plot_contact_force

    res, s = run()
    print(f"plateau force  {s['plateau_force']:.4f} N   (exact 1)")
    print(f"contact ends   {s['duration']:.3f} s     (exact 2)")
    print(f"final velocity {s['final_velocity']:.4f} m/s (exact -1)")
    print(f"energy after / before {s['energy_ratio']:.4f}")
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    plot_contact_force(res, labels=["64 quads, c dt / h = 1"], ax=a1, time_unit=1.0,
                       exact=lambda t: np.where((t > 0) & (t < 2), 1.0, 0.0))
    a1.set_xlabel("")
    a2.plot(res.t, res.com_velocity[:, 0, 0], label="FE")
    a2.plot([0, 2, 3], [1, -1, -1], "k-", lw=1, label="exact (linear from +1 to -1)")
    a2.set_xlabel("time [s]")
    a2.set_ylabel("COM velocity [m/s]")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig("bar_on_wall.png", dpi=120)
