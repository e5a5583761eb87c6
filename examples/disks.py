"""Two elastic disks in an off-centre collision: momentum is shared along the line of centres.
===========================================================================================

Disk A (radius R = 0.5) moves at v0 = (1, 0) towards disk B of the same size
and material (E = 1000, nu = 0.3, rho = 1, plane strain), at rest with its
centre 0.4 above A's path. The meshes are scikit-fem's ``MeshTri.init_circle``
(refined four times, the boundary nodes on the circle), scaled and
translated; the contact uses the whole boundaries: every boundary vertex of
A is a check point against every boundary segment of B.

Reference: for frictionless rigid disks the contact force acts along the
line of centres at the moment of impact, which makes the angle
phi = asin(b / 2R) = 23.6 degrees with the path (b = 0.4 the offset). B
leaves along that line whatever the restitution; with equal masses and
e = 1, A leaves at right angles to B. The elastic disks keep a little energy
as vibration (so the angle between the outgoing velocities is slightly
below 90 degrees), B's direction turns by a fraction of a degree while the
contact patch rolls around, and the total momentum is conserved to round-off.
The polygonal boundary makes the contact normals miss the centres by a
hair, so the disks pick up a small spin.

Run ``python disks.py`` to print the numbers and write ``disks.png`` and ``disks.gif``.
"""
import numpy as np
from skfem import MeshTri

import skfem_contact as sc

RADIUS, OFFSET = 0.5, 0.4
MATERIAL = sc.Material(E=1e3, nu=0.3, rho=1.0)


def disk_mesh(center, radius=RADIUS, nrefs=4):
    """A triangle mesh of the disk: scikit-fem's unit circle, scaled and translated."""
    return MeshTri.init_circle(nrefs).scaled(radius).translated(center)


def run(dt=2e-3, t_end=0.5, fields_every=None):
    """Simulate the collision.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``momentum`` ((2, 2): total before and after,
        N s), ``velocities`` ((2, 2) m/s, after), ``angle_b`` (direction of B's
        velocity, degrees), the rigid reference ``angle_line_of_centres``,
        ``angle_between`` the outgoing velocities (degrees), ``spin`` (rad/s)
        and ``energy_ratio``.
    """
    a = sc.ElasticBody(disk_mesh((0.0, 0.0)), MATERIAL, model="plane_strain",
                       velocity=(1.0, 0.0), name="disk A")
    b = sc.ElasticBody(disk_mesh((1.2, OFFSET)), MATERIAL, model="plane_strain", name="disk B")
    res = sc.simulate(sc.Scene([a, b], contacts=[sc.Contact(a, b)]), dt=dt, t_end=t_end,
                      fields_every=fields_every)
    m = np.array([a.mass_total, b.mass_total])
    p = (m[None, :, None] * res.com_velocity).sum(axis=1)
    va, vb = res.com_velocity[-1]
    E = res.energy["total"]
    cos = va @ vb / np.linalg.norm(va) / np.linalg.norm(vb)
    return res, dict(momentum=np.array([p[0], p[-1]]), velocities=res.com_velocity[-1].copy(),
                     angle_b=float(np.degrees(np.arctan2(vb[1], vb[0]))),
                     angle_line_of_centres=float(np.degrees(np.arcsin(OFFSET / (2 * RADIUS)))),
                     angle_between=float(np.degrees(np.arccos(cos))),
                     spin=res.angular_velocity[-1].copy(), energy_ratio=float(E[-1] / E[0]),
                     max_energy_ratio=float(E.max() / E[0]))


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from skfem_contact.apps.plots import animate, plot_contact_force, plot_snapshot

    res, s = run(fields_every=10)
    print(f"momentum before {s['momentum'][0]}, after {s['momentum'][1]} N s")
    print(f"velocities after: A {np.round(s['velocities'][0], 4)}, B {np.round(s['velocities'][1], 4)} m/s")
    print(f"B leaves at {s['angle_b']:.2f} deg (line of centres {s['angle_line_of_centres']:.2f} deg); "
          f"angle between A and B {s['angle_between']:.2f} deg (rigid, e = 1: 90)")
    print(f"spin after {np.round(s['spin'], 4)} rad/s; energy after / before {s['energy_ratio']:.4f}")
    k = int(np.argmax([f["contact"][0]["P"].sum() for f in res.fields]))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    plot_contact_force(res, labels=["A on B"], ax=a1, time_unit=1.0)
    plot_snapshot(res, k, ax=a2)
    fig.tight_layout()
    fig.savefig("disks.png", dpi=120)
    print("wrote", animate(res, "disks.gif", fps=10)[0])
