"""A ball dropped on an elastic plate clamped at its edges, in 3D.
==================================================================

An elastic ball (radius 5 cm, ``MeshTet.init_ball(2)``, 129 nodes) meets a
square plate (30 x 30 x 2 cm, 8 x 8 x 2 hexahedra, clamped on its four sides)
at 1 m/s under gravity. Both are of the same soft material (E = 1e7 Pa,
nu = 0.3, 1000 kg/m^3). The plate gives way and rings, and the ball bounces
back at about 0.8 of its speed. Contact checks both ways (the ball's nodes on
the plate's top face and the plate's on the ball).

Reference: the balance of momentum. The only external forces are gravity on
both bodies and the clamps' reactions (``res.reactions``, the force the
supports exert), so at every step

    p(t) - p(0) = sum dt * reactions - (m_ball + m_plate) g t e_z,

with ``p`` the momentum of both bodies (the plate's clamped nodes do not move).
The balance holds however the contact force is shared out. It holds because
the contact forces are equal and opposite (the plate's support takes the
ball's rebound). The total energy, potential included, must never rise.

Run ``python ball_on_plate.py`` to print the rebound and the balance. It also
draws the bodies at the largest contact force, coloured by the magnitude of
their deformation (the figure is also written as a PNG into a temporary
folder).
"""
import numpy as np
import skfem

import skfem_contact as sc

SIDE, THICK, RADIUS = 0.3, 0.02, 0.05
MATERIAL = sc.Material(E=1e7, nu=0.3, rho=1000.0)
G, V0 = 9.81, 1.0


def scene():
    """The ball just above the plate's centre (a gap of 1e-4 R), falling at ``V0``."""
    mesh = skfem.MeshHex.init_tensor(np.linspace(0.0, SIDE, 9), np.linspace(0.0, SIDE, 9),
                                     np.linspace(-THICK, 0.0, 3))
    tol = 1e-9 * SIDE
    mesh = mesh.with_boundaries({
        "edges": lambda x: (x[0] < tol) | (x[0] > SIDE - tol) | (x[1] < tol) | (x[1] > SIDE - tol),
        "top": lambda x: x[2] > -tol})
    plate = sc.ElasticBody(mesh, MATERIAL, supports={"edges": "xyz"}, name="plate")
    ball = skfem.MeshTet.init_ball(2)
    ball = skfem.MeshTet(RADIUS * ball.p + np.array([[SIDE / 2], [SIDE / 2], [1.0001 * RADIUS]]),
                         ball.t)
    ball = sc.ElasticBody(ball, MATERIAL, velocity=(0.0, 0.0, -V0), name="ball")
    return sc.Scene([ball, plate], contacts=[sc.Contact(ball, plate, surface_b="top")],
                    gravity=(0.0, 0.0, -G))


def run(dt=2e-4, t_end=0.03, fields_every=5):
    """Drop the ball.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``rebound`` (the ball's z velocity at the end over
        ``V0``), ``balance`` (the largest mismatch of the momentum balance, kg m/s),
        ``support_impulse`` (the largest ``|sum dt reactions|``, kg m/s), ``contact_time``
        (s, from the first to the last step with force) and ``max_energy_ratio``.
    """
    sc_ = scene()
    res = sc.simulate(sc_, dt=dt, t_end=t_end, fields_every=fields_every)
    mass = sum(b.mass_total for b in sc_.bodies)
    p = res.momentum.sum(axis=1)
    impulse = np.cumsum(res.reactions.sum(axis=1), axis=0) * dt
    gravity = np.outer(res.t, [0.0, 0.0, -G]) * mass
    touching = np.nonzero(res.contact_force.sum(axis=1) > 0.0)[0]
    E = res.energy["total"]
    return res, dict(rebound=float(res.com_velocity[-1, 0, 2] / V0),
                     balance=float(np.abs(p - p[0] - impulse - gravity).max()),
                     support_impulse=float(np.abs(impulse).max()),
                     contact_time=float(res.t[touching[-1]] - res.t[touching[0] - 1]),
                     max_energy_ratio=float(E.max() / E[0]))


def draw(res, path=None):
    """Both bodies at the snapshot of the largest contact force, coloured by ``|v|``."""
    import matplotlib.pyplot as plt
    from skfem_contact.apps.plots import plot_snapshot
    steps = np.array([f["step"] for f in res.fields])
    k = int(np.argmax(res.contact_force.sum(axis=1)[steps]))
    ax = plt.figure(figsize=(7, 6)).add_subplot(projection="3d")
    plot_snapshot(res, k, ax=ax, color="deformation")
    ax.view_init(elev=15, azim=-60)
    if path is not None:
        ax.figure.savefig(path, dpi=100)
    return ax


if __name__ == "__main__":
    import tempfile
    from pathlib import Path

    import matplotlib.pyplot as plt

    res, s = run()
    print(f"the ball leaves at {s['rebound']:.3f} of its speed after {1e3 * s['contact_time']:.1f} ms")
    print(f"momentum balance against the clamps' impulse ({s['support_impulse']:.3f} kg m/s): "
          f"{s['balance']:.1e} kg m/s")
    print(f"largest total energy / initial: {s['max_energy_ratio']:.6f}")
    with tempfile.TemporaryDirectory() as folder:
        draw(res, Path(folder) / "ball_on_plate.png")
    plt.show()
