"""A spinning cube thrown onto a rigid floor, landing on a corner.
=================================================================

A rigid cube (side 0.2 m, 1000 kg/m^3, one hexahedron) is turned so that one
corner is lowest. It spins at omega = (3, -5, 2) rad/s and flies at
v = (0.5, 0.2, -1) m/s. At t = 0 that corner touches a frictionless rigid
floor (``RigidPlane`` z = z_corner). There is no gravity, so the only force is
the floor's. The floor stops the corner, and the cube goes on tumbling. Other
corners may strike the floor later.

Reference: rigid-body impact theory for the first impact. The library's
velocity jump is plastic and frictionless. With ``r`` the lever from the COM
to the corner and ``n = e_z``, the impulse ``J n`` makes the corner's normal
speed zero:

    (v + J n / m + omega' x r) . n = 0,    omega' = omega + I^-1 (r x J n),

with I = m a^2 / 6 (a cube's inertia is isotropic, so the gyroscopic term
of Euler's equations is zero). The impulse acts at the corner, so the angular
momentum about the corner is kept through the impact. The energy can only
fall.

Run ``python tumbling_cube.py`` to print the jump against the theory and to
draw the cube at a few instants (the figure is also written as a PNG into a
temporary folder).
"""
import numpy as np
import skfem

import skfem_contact as sc
from skfem_contact.dynamics.rotation import expm_so3

SIDE, DENSITY = 0.2, 1000.0
V0, OMEGA0 = np.array([0.5, 0.2, -1.0]), np.array([3.0, -5.0, 2.0])
TURN = np.array([0.5, 0.3, 0.1])     # rotation vector of the cube's placement, rad


def cube():
    """The cube turned by ``TURN`` about its centre, and the index of its lowest corner."""
    mesh = skfem.MeshHex.init_tensor(*(np.linspace(0.0, SIDE, 2),) * 3)
    c = np.full((3, 1), 0.5 * SIDE)
    mesh = skfem.MeshHex(c + expm_so3(TURN) @ (mesh.p - c), mesh.t)
    return mesh, int(np.argmin(mesh.p[2]))


def impact_theory(m, inertia, r, v, omega):
    """``(v', omega')`` after a plastic frictionless impact of a rigid body on the floor
    (normal +z) at lever ``r`` from its COM (all in m, m/s, rad/s)."""
    n = np.array([0.0, 0.0, 1.0])
    Iinv = np.linalg.inv(inertia)
    u = (v + np.cross(omega, r)) @ n                     # the corner's normal speed, < 0
    J = -u / (1.0 / m + np.cross(Iinv @ np.cross(r, n), r) @ n)
    return v + J * n / m, omega + Iinv @ np.cross(r, J * n)


def run(dt=2e-3, t_end=0.5, fields_every=50):
    """Throw the cube at the floor.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``velocity``, ``spin`` after the first step (the
        jump), ``theory_velocity``, ``theory_spin`` (impact theory), the angular
        momentum about the corner ``corner_momentum`` (before, after) in kg m^2/s,
        and ``max_energy_ratio``.
    """
    mesh, low = cube()
    body = sc.RigidBody(mesh, density=DENSITY, velocity=V0, angular_velocity=OMEGA0, name="cube")
    floor = sc.RigidPlane(point=(0.0, 0.0, mesh.p[2, low]), normal=(0.0, 0.0, 1.0), name="floor")
    res = sc.simulate(sc.Scene([body], contacts="auto", obstacles=[floor]), dt=dt, t_end=t_end,
                      fields_every=fields_every)
    m, r = body.mass_total, mesh.p[:, low] - body.com
    v, w = impact_theory(m, body.inertia, r, V0, OMEGA0)
    corner = mesh.p[:, low]

    def about_corner(k):
        """Angular momentum about the (fixed) corner point at step k."""
        return body.inertia @ res.angular_velocity[k, 0] + m * np.cross(
            res.com_position[k, 0] - corner, res.com_velocity[k, 0])

    E = res.energy["total"]
    return res, dict(velocity=res.com_velocity[1, 0].copy(), spin=res.angular_velocity[1, 0].copy(),
                     theory_velocity=v, theory_spin=w,
                     corner_momentum=(about_corner(0), about_corner(1)),
                     max_energy_ratio=float(E.max() / E[0]))


def draw(res, path=None):
    """The cube at every field snapshot on one 3D axes, coloured by contact pressure;
    saved as a PNG at ``path`` if given."""
    import matplotlib.pyplot as plt
    from skfem_contact.apps.plots import plot_snapshot
    ax = plt.figure(figsize=(7, 6)).add_subplot(projection="3d")
    pts = np.hstack([res.com_position[f["step"], 0][:, None] for f in res.fields])
    lo, hi = pts.min(axis=1) - 0.2, pts.max(axis=1) + 0.2
    lo[2] = res.scene.contacts[0].b.point[2] - 0.05
    view = (lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])
    for k in range(len(res.fields)):
        plot_snapshot(res, k, ax=ax, view=view, colorbar=False)
    ax.set_title(f"the cube every {res.fields[1]['t']:.2g} s")
    if path is not None:
        ax.figure.savefig(path, dpi=100)
    return ax


if __name__ == "__main__":
    import tempfile
    from pathlib import Path

    import matplotlib.pyplot as plt

    res, s = run()
    print(f"after the jump: v = {np.round(s['velocity'], 6)} m/s, theory "
          f"{np.round(s['theory_velocity'], 6)}")
    print(f"                omega = {np.round(s['spin'], 6)} rad/s, theory "
          f"{np.round(s['theory_spin'], 6)}")
    before, after = s["corner_momentum"]
    print(f"angular momentum about the corner: {np.round(before, 8)} -> {np.round(after, 8)}")
    print(f"largest energy / initial: {s['max_energy_ratio']:.6f}; "
          f"{int((res.contact_force[1:, 0] > 0).sum())} later steps with a contact force "
          "(the first impact is the velocity jump)")
    with tempfile.TemporaryDirectory() as folder:
        draw(res, Path(folder) / "tumbling_cube.png")
    plt.show()
