"""A spinning bar hitting a rigid wall with a corner: the impact changes the spin.
===============================================================================

A free bar (1 x 0.2, plane strain, E = 1e5, nu = 0.3, rho = 1) flies at
v = (1, 0) and spins at omega = 4 rad/s about its centre of mass, towards a
frictionless rigid wall (``RigidPlane`` at x = 0.6). After 0.1 s it has
turned by about 0.4 rad and its lower right corner hits the wall well off
the line through the COM, so the wall's push makes a torque: the bar leaves
spinning faster and with most of its forward speed gone.

Reference: rigid-body impact theory. With the lever r of the contact corner
(its height r_y above the COM at the moment of impact), the normal speed of
the corner is u = v_x - omega r_y and an impulse J along -x gives

    v_x' = v_x - J / m,    omega' = omega + r_y J / I,    J = (1 + e) u / (1/m + r_y^2 / I),

with the restitution e = 1 for a perfectly elastic rigid bar. An elastic bar
keeps part of the energy as vibration, so its effective e is below 1 and its
spin-up a little below the rigid e = 1 value. The wall is frictionless, so
the y momentum does not change at all.

On the energy: it must not rise, and it does not (the run ends at 0.9985 of
the initial energy, the loss being the velocity jump at the impact). An early
version placed the undeformed check points for the gap rows (lever arms
R r0): while the bar turned during the contact the term omega x (R v) of the
contact point's velocity was missing from the constraint and the wall did
work, +4.8 % for E = 1e3. Rigid obstacles now use the deformed check points.

Run ``python spinning_bar.py`` to print spin and velocity before and after
and write ``spinning_bar.png``.
"""
import numpy as np

import skfem_contact as sc
from skfem_contact.model.contact import rotation_matrix
from skfem_contact.model.meshes import bar

LENGTH, HEIGHT = 1.0, 0.2
MATERIAL = sc.Material(E=1e5, nu=0.3, rho=1.0)


def rigid_impact(m, inertia, v, omega, r_y, e=1.0):
    """``(v_x', omega')`` of a rigid body after a frictionless impact on a wall with normal -x."""
    u = v - omega * r_y
    J = (1 + e) * u / (1 / m + r_y ** 2 / inertia)
    return v - J / m, omega + r_y * J / inertia


def run(omega=4.0, dt=2e-4, t_end=0.2, fields_every=None):
    """Simulate the spinning bar's impact on the wall.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``spin_before``, ``spin_after`` (rad/s),
        ``velocity_before``, ``velocity_after`` ((2,) m/s), the rigid e = 1
        prediction ``rigid_spin_after``, ``rigid_velocity_after`` and
        ``energy_ratio``.
    """
    mesh = bar(LENGTH, HEIGHT, 16, 4, origin=(-LENGTH / 2, -HEIGHT / 2))
    body = sc.ElasticBody(mesh, MATERIAL, model="plane_strain", velocity=(1.0, 0.0),
                          angular_velocity=omega, name="bar")
    wall = sc.RigidPlane(point=(0.6, 0.0), normal=(-1.0, 0.0))
    scene = sc.Scene([body], contacts=[sc.Contact(body, wall)])
    res = sc.simulate(scene, dt=dt, t_end=t_end, fields_every=fields_every)
    first = np.nonzero(res.contact_force[:, 0] > 0)[0][0] - 1   # the step that closes contact
    theta = res.rotation[first, 0]
    half = np.array([[LENGTH / 2], [HEIGHT / 2]])
    corners = rotation_matrix(theta) @ (np.array([[1, 1, -1, -1], [1, -1, 1, -1]]) * half)
    r_y = corners[1, np.argmax(corners[0])]                     # the corner nearest the wall
    inertia = body.mass_total * (LENGTH ** 2 + HEIGHT ** 2) / 12
    v_rigid, w_rigid = rigid_impact(body.mass_total, inertia, 1.0, omega, r_y)
    E = res.energy["total"]
    return res, dict(spin_before=float(res.angular_velocity[first, 0]),
                     spin_after=float(res.angular_velocity[-1, 0]),
                     velocity_before=res.com_velocity[first, 0].copy(),
                     velocity_after=res.com_velocity[-1, 0].copy(),
                     rigid_spin_after=float(w_rigid), rigid_velocity_after=float(v_rigid),
                     impact_time=float(res.t[first]), lever_y=float(r_y),
                     energy_ratio=float(E[-1] / E[0]), max_energy_ratio=float(E.max() / E[0]))


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from skfem_contact.apps.plots import plot_snapshot

    res, s = run(fields_every=500)
    print(f"impact at t = {s['impact_time']:.4f} s, corner {s['lever_y']:.4f} above the COM")
    print(f"spin     before {s['spin_before']:.4f} rad/s, after {s['spin_after']:.4f} rad/s "
          f"(rigid, e = 1: {s['rigid_spin_after']:.4f})")
    print(f"velocity before {np.round(s['velocity_before'], 4)}, after "
          f"{np.round(s['velocity_after'], 4)} m/s (rigid, e = 1: vx = {s['rigid_velocity_after']:.4f})")
    print(f"energy after / before {s['energy_ratio']:.5f} (max {s['max_energy_ratio']:.5f})")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].plot(res.t, res.angular_velocity[:, 0], label="spin [rad/s]")
    axes[0].plot(res.t, res.com_velocity[:, 0, 0], label="COM velocity x [m/s]")
    axes[0].axhline(s["rigid_spin_after"], color="k", ls=":", lw=1, label="rigid e = 1")
    axes[0].axhline(s["rigid_velocity_after"], color="k", ls=":", lw=1)
    axes[0].set_xlabel("time [s]")
    axes[0].grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    view = (-0.6, 0.8, -0.6, 0.6)
    for k in range(len(res.fields)):
        plot_snapshot(res, k, ax=axes[1], view=view, colorbar=False)
    axes[1].set_title("t = 0, 0.1 s (just before the impact) and 0.2 s")
    fig.tight_layout()
    fig.savefig("spinning_bar.png", dpi=120)
