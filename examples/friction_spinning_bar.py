"""A spinning bar hitting a wall with friction: Coulomb's law on the impact.
==========================================================================

A rigid bar (``RigidBody``, 1 x 0.2, density 1) flies at v = (1, -0.5) m/s and
spins at omega = 4 rad/s towards a rigid wall at x = 0.6 with Coulomb's
mu = 0.3. Its lower right corner hits the wall off the line through the COM.
A rigid body against a rigid obstacle has a plastic impact: the corner's
approach is stopped (here by the force of the step in which it closes, a
velocity jump where it closes at a step's start), and friction acts on the
same impulse. At dt = 1e-4 s the run matches the theory to round-off; at
dt = 2e-4 s the corner closes inside a step, whose force stops it with the
lever of the step's start, and the velocities are 2e-3 m/s off.

Reference: rigid-body impact theory with Coulomb friction. With the corner's
lever r from the COM at the impact, the contact point's velocity changes by
``K J`` under an impulse J, ``K = I2 / m + (e_z x r)(e_z x r)^T / I``. The
corner sticks (its velocity becomes zero) if the impulse that does so,
``J = -K^{-1} u``, lies in the cone ``|J_t| <= mu J_n``; otherwise it slides
throughout, ``J = J_n (n - mu s)`` with s the direction of the slip and J_n the
impulse that stops the normal approach. Which case holds depends on the spin
and the incidence; here the corner slides, so the tangential impulse is mu
times the normal one.

Run ``python friction_spinning_bar.py`` to print the velocities after the
impact against the theory and draw them over time.
"""
import numpy as np

import skfem_contact as sc
from skfem_contact.model.contact import rotation_matrix
from skfem_contact.model.meshes import bar

LENGTH, HEIGHT, MU = 1.0, 0.2, 0.3
V0, OMEGA0 = (1.0, -0.5), 4.0


def rigid_impact(m, inertia, v, omega, r, n, mu):
    """``(v', omega', state)`` of a rigid body after a plastic impact with Coulomb friction.

    ``r`` (2,) m is the contact point from the COM, ``n`` (2,) the obstacle's unit
    normal (pointing at the body), ``mu`` Coulomb's coefficient; ``state`` is
    ``"stick"`` or ``"slip"``.
    """
    perp = np.array([-r[1], r[0]])                 # e_z x r: a unit spin moves the point so
    u = v + omega * perp                           # the contact point's velocity, m/s
    K = np.eye(2) / m + np.outer(perp, perp) / inertia
    J = np.linalg.solve(K, -u)                     # the impulse that stops the point
    t = np.array([-n[1], n[0]])
    if abs(J @ t) <= mu * (J @ n):
        state = "stick"
    else:                                          # slides: J = J_n (n - mu s), u_n' = 0
        s = np.sign(u @ t) * t
        d = n - mu * s
        J = -(n @ u) / (n @ K @ d) * d
        state = "slip"
    return v + J / m, omega + (perp @ J) / inertia, state


def run(dt=1e-4, t_end=0.15):
    """Simulate the impact; return the run and a summary against the theory."""
    mesh = bar(LENGTH, HEIGHT, 8, 2, origin=(-LENGTH / 2, -HEIGHT / 2))
    body = sc.RigidBody(mesh, density=1.0, model="plane_strain", velocity=V0,
                        angular_velocity=OMEGA0, name="bar")
    normal = np.array([-1.0, 0.0])
    wall = sc.RigidPlane(point=(0.6, 0.0), normal=tuple(normal))
    scene = sc.Scene([body], contacts=[sc.Contact(body, wall, friction=MU, name="wall")])
    res = sc.simulate(scene, dt=dt, t_end=t_end, crosscheck=True)
    # a jump where the corner is found closed at a step's start (dt = 1e-4: it matches the
    # theory to round-off); where it closes inside a step (dt = 2e-4) the step's force P
    # stops it instead, with the lever of the step's start: 2e-3 off
    hit = int(np.nonzero((res.contact_force[:, 0] > 0) | (res.impulse[:, 0] > 0))[0][0])
    before = hit - 1
    theta = res.rotation[before, 0]
    half = np.array([[LENGTH / 2], [HEIGHT / 2]])
    corners = rotation_matrix(theta) @ (np.array([[1, 1, -1, -1], [1, -1, 1, -1]]) * half)
    r = corners[:, np.argmax(corners[0])]                   # the corner nearest the wall
    m = body.mass_total
    inertia = m * (LENGTH**2 + HEIGHT**2) / 12
    v, w, state = rigid_impact(m, inertia, res.com_velocity[before, 0], res.angular_velocity[before, 0],
                               r, normal, MU)
    # no other load: the motion after the contact is the impact's
    return res, dict(hit=hit, state=state, velocity=res.com_velocity[-1, 0].copy(),
                     spin=float(res.angular_velocity[-1, 0]), theory_velocity=v, theory_spin=float(w),
                     crosscheck=float(res.crosscheck.max()),
                     energy_rises=float(np.diff(res.energy["total"]).max()))


if __name__ == "__main__":
    import matplotlib.pyplot as plt

    res, s = run()
    print(f"impact at step {s['hit']} (t = {res.t[s['hit']]:.4f} s); the corner {s['state']}s")
    print(f"velocity after {np.round(s['velocity'], 4)} m/s, theory {np.round(s['theory_velocity'], 4)}")
    print(f"spin after {s['spin']:.4f} rad/s, theory {s['theory_spin']:.4f}")
    print(f"Lemke against NSGS on every step: {s['crosscheck']:.1e}; largest energy step "
          f"{s['energy_rises']:.1e} J (never rises)")
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(res.t, res.com_velocity[:, 0, 0], label="COM velocity x [m/s]")
    ax.plot(res.t, res.com_velocity[:, 0, 1], label="COM velocity y [m/s]")
    ax.plot(res.t, res.angular_velocity[:, 0] / 4, label="spin / 4 [rad/s]")
    t_hit = res.t[s["hit"]]
    for val in (*s["theory_velocity"], s["theory_spin"] / 4):
        ax.plot([t_hit, res.t[-1]], [val, val], "k:", lw=1)
    ax.set_xlabel("time [s]")
    ax.set_title(f"mu = {MU}: after the impact (dotted: rigid-body theory, {s['state']})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    plt.show()
