"""Matplotlib figures of results. Import matplotlib lazily so the core never needs a display."""
import numpy as np


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt
        _, ax = plt.subplots(figsize=(7, 4))
    return ax


def plot_contact_force(results, labels=None, exact=None, contact=0, ax=None, time_unit=1e-6):
    """Contact force against time for one or more results, with an exact reference.

    Parameters
    ----------
    results : Result or list of Result
    labels : list of str, optional
    exact : callable, optional
        ``exact(t)`` in N for t in s, drawn as a black line.
    contact : int
        Which contact of the scene.
    time_unit : float
        Seconds per unit on the time axis (1e-6: microseconds).
    """
    results = results if isinstance(results, (list, tuple)) else [results]
    labels = labels or [f"run {k}" for k in range(len(results))]
    ax = _axes(ax)
    for res, lab in zip(results, labels):
        ax.step(res.t / time_unit, res.contact_force[:, contact], where="pre", label=lab, lw=1.2)
    if exact is not None:
        t = np.linspace(0.0, max(r.t[-1] for r in results), 2000)
        ax.plot(t / time_unit, exact(t), "k-", lw=1.5, label="exact")
    unit = {1e-6: "us", 1e-3: "ms", 1.0: "s"}.get(time_unit, f"{time_unit:g} s")
    ax.set_xlabel(f"time [{unit}]")
    ax.set_ylabel("contact force [N]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_energy(res, ax=None):
    """Kinetic, strain and total energy against time."""
    ax = _axes(ax)
    for key in ("kinetic", "strain", "total"):
        ax.plot(res.t, res.energy[key], label=key)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy [J]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax
