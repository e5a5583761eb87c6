"""Three equal bars in a row, the first moving: momentum runs down the chain.
==========================================================================

Three identical free bars (L = 1, E = 1, rho = 1, A = 1, so each has the mass
1 and c = 1) touch end to end; bar 1 moves at v0 = 1 into the resting bars 2
and 3 (frictionless contacts 1-2 and 2-3).

Exact solution (1D waves): the impact sends a compressive pulse of length
2 L and particle velocity v0 / 2 into bar 2, while the wave in bar 1 reflects
from its free end and unloads contact 1-2 at t = 2 L / c: bar 1 stops. The
pulse crosses the 2-3 interface without reflection (equal impedances, and a
compressive pulse can cross an interface that only pushes), so contact 2-3
carries the force rho c A v0 / 2 = 0.5 from t = L / c to 3 L / c, and when the
pulse reflects from the far end of bar 3 as tension, bar 3 leaves with the
whole momentum: final velocities (0, 0, v0), like Newton's cradle. The
discrete model leaves a little velocity behind in bars 1 and 2 (dispersion of
the pulse's edges); the total momentum is conserved to round-off, because
every contact force acts on both bars equally.

Run ``python three_bars.py`` to print the numbers and write ``three_bars.png``.
"""
import numpy as np

import skfem_contact as sc
from skfem_contact.model.meshes import bar

HEIGHT = 0.05


def run(n=32, t_end=5.0):
    """Simulate with ``n`` elements per bar at Courant number 1.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``final_velocities`` (3,) m/s, ``momentum`` (N s,
        before and after) and the ``exact_velocities`` (0, 0, 1).
    """
    unit = sc.Material(E=1.0, nu=0.0, rho=1.0)
    bars = [sc.ElasticBody(bar(1.0, HEIGHT, n, origin=(float(k), 0.0)), unit, model="plane_stress",
                           thickness=1.0 / HEIGHT, velocity=(1.0 if k == 0 else 0.0, 0.0),
                           name=f"bar {k + 1}") for k in range(3)]
    contacts = [sc.Contact(bars[k], bars[k + 1], "right", "left") for k in range(2)]
    res = sc.simulate(sc.Scene(bars, contacts), dt=1.0 / n, t_end=t_end)
    m = np.array([b.mass_total for b in bars])
    p = (m[None, :] * res.com_velocity[:, :, 0]).sum(axis=1)
    E = res.energy["total"]
    return res, dict(final_velocities=res.com_velocity[-1, :, 0].copy(), momentum=(p[0], p[-1]),
                     energy_ratio=float(E[-1] / E[0]), exact_velocities=np.array([0.0, 0.0, 1.0]))


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from skfem_contact.apps.plots import plot_contact_force

    res, s = run()
    v = s["final_velocities"]
    print(f"final COM velocities {np.round(v, 4)} m/s (exact [0, 0, 1])")
    print(f"momentum before {s['momentum'][0]:.15f}, after {s['momentum'][1]:.15f} N s")
    print(f"energy after / before {s['energy_ratio']:.4f}")
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    plot_contact_force([res], contact=0, labels=["contact 1-2"], ax=a1, time_unit=1.0)
    plot_contact_force([res], contact=1, labels=["contact 2-3"], ax=a1, time_unit=1.0)
    a1.plot([0, 2, 2], [0.5, 0.5, 0], "k:", lw=1, label="exact 1-2")
    a1.plot([1, 1, 3, 3], [0, 0.5, 0.5, 0], "k--", lw=1, label="exact 2-3")
    a1.legend(fontsize=8)
    a1.set_xlabel("")
    for k in range(3):
        a2.plot(res.t, res.com_velocity[:, k, 0], label=f"bar {k + 1}")
    a2.set_xlabel("time [s]")
    a2.set_ylabel("COM velocity [m/s]")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig("three_bars.png", dpi=120)
