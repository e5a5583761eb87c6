"""An elastic sphere hitting a rigid plane: the second example of Huh & Kwak (1991).
=================================================================================

A sphere of radius R = 5 (E = 1000, nu = 0.3, rho = 0.01, consistent units)
touches the plane z = -R at t = 0 with the speed v0. The model is
axisymmetric: the mesh is the meridian half disk r >= 0, graded towards the
contact pole (``meshes.half_disk``), and the sphere's only rigid motion is
along the axis.

Hertz's quasi-static theory is the reference: with E* = E / (1 - nu^2) and the
mass m, the approach d obeys m d'' = -(4/3) E* sqrt(R) d^(3/2), so the peak
force, the contact time (2.94 d_max / v0) and the contact radius a = sqrt(R d)
follow in closed form, and the pressure is p0 sqrt(1 - (r/a)^2) with
p0 = 3 F / (2 pi a^2). Hertz neglects the waves in the sphere and its finite
size, so at v0 = 0.1 (a/R ~ 0.05) the FE peak sits 1-3 % above Hertz and the
contact ends a few percent sooner, as the paper's Table 1 also shows.

Run ``python sphere.py`` to print the numbers and write ``sphere_force.png``
(force history and the pressure at the peak against Hertz).
"""
import numpy as np

from skfem_contact.model import meshes
from skfem_contact.apps import paper


def run(v0=0.1, h_contact=0.06):
    """Simulate the impact at ``v0`` on a half disk with elements ``h_contact`` at the pole.

    Returns
    -------
    (Result, dict)
        The run and its Table-1 row from :func:`skfem_contact.apps.paper.run_sphere`:
        ``max_force`` (N, smoothed over T/40), ``duration`` (s) and the Hertz
        values ``hertz_max_force``, ``hertz_duration``.
    """
    mesh = meshes.half_disk(paper.SPHERE["R"], h_contact=h_contact)
    return paper.run_sphere(mesh, v0, f"graded h={h_contact:g}", crosscheck=False)


def hertz_pressure(r, force, R=paper.SPHERE["R"], p=paper.SPHERE):
    """Hertz pressure at radius ``r`` for the total ``force``: ``p0 sqrt(1 - (r/a)^2)``."""
    Es = p["E"] / (1 - p["nu"] ** 2)
    a = (3 * force * R / (4 * Es)) ** (1 / 3)
    return 3 * force / (2 * np.pi * a ** 2) * np.sqrt(np.clip(1 - (r / a) ** 2, 0.0, None))


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import skfem_contact as sc
    from skfem_contact.apps.io import contact_pressure
    from skfem_contact.apps.plots import plot_contact_force

    v0 = 0.1
    res, row = run(v0)
    print(f"peak force {row['max_force']:.3f} N (Hertz {row['hertz_max_force']:.3f} N, "
          f"{100 * (row['max_force'] / row['hertz_max_force'] - 1):+.1f} %)")
    print(f"duration   {row['duration']:.3f} s (Hertz {row['hertz_duration']:.3f} s, "
          f"{100 * (row['duration'] / row['hertz_duration'] - 1):+.1f} %)")
    print(f"{row['elements']} elements, {row['lcp_solves']} LCP solves, "
          f"max penetration {row['max_penetration']:.1e}")

    # the same run again with field snapshots, for the pressure at the peak
    scene = paper.sphere_scene(meshes.half_disk(paper.SPHERE["R"], h_contact=0.06), v0)
    fres = sc.simulate(scene, dt=paper.SPHERE["dt"], t_end=0.4, fields_every=10)
    k = int(np.argmax([f["contact"][0]["P"].sum() for f in fres.fields]))
    ball = scene.bodies[0]
    pres = contact_pressure(fres, k, 0)
    on = np.nonzero(pres > 0)[0]
    force = fres.fields[k]["contact"][0]["P"].sum()
    print(f"peak pressure {pres.max():.2f} (Hertz p0 at the same force "
          f"{hertz_pressure(0.0, force):.2f})")

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    plot_contact_force(res, labels=[row["mesh"]], exact=lambda t: paper.hertz_history(v0, t),
                       ax=a1, time_unit=1.0)
    a1.lines[-1].set_label("Hertz")
    a1.legend(fontsize=8)
    r = np.linspace(0, 1.2 * ball.mesh.p[0, on].max(), 200)
    a2.plot(ball.mesh.p[0, on], pres[on], "o", label=f"FE, t = {fres.fields[k]['t']:.3f} s")
    a2.plot(r, hertz_pressure(r, force), "k-", label="Hertz, same total force")
    a2.set_xlabel("r")
    a2.set_ylabel("contact pressure")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig("sphere_force.png", dpi=120)
