"""Two steel bars in longitudinal impact: the first example of Huh & Kwak (1991).
==============================================================================

Bar 1 (L1 = 0.08 m) moves at v0 = 0.01 m/s into bar 2 (L2 = 0.16 m) at rest.
Both are steel (E = 0.206e12 Pa, rho = 7850 kg/m^3, nu = 0) with the same
cross section A = 0.01 m x 0.02 m, so their impedances rho c A are equal.

One-dimensional wave theory gives the exact answer. At impact the interface
moves at v0 / 2 and a compressive wave of stress rho c v0 / 2 runs into each
bar: the contact force is rho c A v0 / 2 = 40.2 N. The wave in bar 1 reflects
from its free end as a tension wave and, arriving back at the interface at
t = 2 L1 / c = 31.2 us, unloads it: the force drops to zero, bar 1 stops and
bar 2 carries the whole momentum. The finite element model with the paper's
time element reproduces the plateau (with the usual Gibbs overshoot at the
jumps) and loses a fraction of a percent of the energy at the impact.

Run ``python bars.py`` to print the numbers and write ``bars_force.png``.
"""
import numpy as np

from skfem_contact.apps import paper


def run(n1=32):
    """Simulate with ``n1`` elements in bar 1 (``2 n1`` in bar 2) at Courant number 1.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``plateau_force`` (N), ``duration`` (s),
        ``energy_ratio`` and the exact ``exact_force``, ``exact_duration``.
    """
    res, row = paper.run_bars(n1, crosscheck=False)
    return res, row


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from skfem_contact.apps.plots import plot_contact_force

    res, row = run()
    F, T = paper.bar_reference()
    print(f"plateau force {row['plateau_force']:.2f} N   (exact {F:.2f} N)")
    print(f"duration      {row['duration'] * 1e6:.2f} us (exact {T * 1e6:.2f} us)")
    print(f"energy after / before {row['energy_ratio']:.4f}; "
          f"{res.stats['lcp_solves']} LCP solves, max residual {res.residual.max():.1e}")
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_contact_force(res, labels=[f"{row['mesh']}, dt = {row['dt'] * 1e6:.3g} us"], ax=ax,
                       exact=lambda t: np.where((t > 0) & (t < T), F, 0.0))
    ax.set_title("Two bars in longitudinal impact")
    fig.tight_layout()
    fig.savefig("bars_force.png", dpi=120)
