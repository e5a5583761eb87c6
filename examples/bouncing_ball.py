"""An elastic ball dropped on a rigid floor under gravity: bouncing, then at rest.
===============================================================================

The ball (radius R = 1, E = 1e5, nu = 0.3, rho = 1) is axisymmetric on the
paper's 72-element half disk (``meshes.half_disk_paper``); it starts at rest
0.05 above the floor (a ``RigidPlane``) and falls under g = 9.81.

What to expect, honestly. The model has no physical damping: nothing in it
turns motion into heat. A perfectly elastic ball would still not return to
its drop height, because each impact leaves part of the energy as vibration
of the ball (waves that keep ringing after it leaves the floor, and come
back as kinetic and strain energy of the deformation). The rest of the loss
is numerical: at each impact the time element's velocity jumps take out a
little energy (a fraction of a percent of the impact energy per bounce here),
and the total energy never rises. So the ball does not come to rest by
itself; it keeps bouncing, ever a little lower, and a ``callback`` ends the
run after a given number of bounces. With a contact time of about 50 steps
this run reports, per bounce, the rebound height, the coefficient of
restitution sqrt(h_k / h_(k-1)), and where the drop energy m g h went:
bounce (the ball's rigid motion: kinetic of the COM plus potential),
vibration (deformation kinetic plus strain; during a contact this is mostly
the strain energy of the squeeze, given back as the ball leaves) and
numerical loss.

The first impact is slow enough (v = sqrt(2 g h) ~ 1, a/R ~ 0.13) for Hertz's
contact time 2.94 d_max / v to be a fair reference.

To see it come to rest, :func:`come_to_rest` gives the ball material
damping (Rayleigh, ``C = beta K`` on the deformation, ``damping=(0, beta)``):
each squeeze against the floor is then dissipative, the rebounds shrink
geometrically, and after five bounces the ball lies on the floor, where the
contact force must equal its weight m g (the static check).

Run ``python bouncing_ball.py`` to print the table and write ``bouncing_ball.png``.
"""
import numpy as np

import skfem_contact as sc
from skfem_contact.model import meshes

R, DROP, G = 1.0, 0.05, 9.81
MATERIAL = sc.Material(E=1e5, nu=0.3, rho=1.0)


class StopAfterBounces:
    """Callback: stop at the top of the flight after the ``n``-th bounce, or at ``t_max``."""

    def __init__(self, n, t_max):
        self.n, self.t_max, self.bounces, self.touching = n, t_max, 0, False

    def __call__(self, state, report):
        touching = bool(report.P.size and report.P.sum() > 0.0)
        if self.touching and not touching:
            self.bounces += 1
        self.touching = touching
        rising = state.Udot[0] > 0.0          # the frame's only rigid DOF: the axial velocity
        done = self.bounces >= self.n and not touching and not rising
        return not (done or state.t >= self.t_max)


def hertz_duration(v, mass):
    """Hertz's contact time of the ball hitting the floor at speed ``v``."""
    Es = MATERIAL.E / (1 - MATERIAL.nu ** 2)
    d = (15 * mass * v ** 2 / (16 * Es * np.sqrt(R))) ** 0.4
    return 2.94 * d / v


def _episodes(res):
    on = res.contact_force[:, 0] > 0.0
    starts = np.nonzero(on[1:] & ~on[:-1])[0] + 1
    ends = np.nonzero(~on[1:] & on[:-1])[0] + 1
    return starts, ends


def energy_split(res, mass):
    """Per step, the energy (J) in ``bounce``, ``vibration`` and ``numerical_loss``.

    The three add up to the drop energy m g h: ``bounce`` is the COM's kinetic
    energy plus its potential energy above the height where the ball first touches.
    """
    E, v = res.energy, res.com_velocity[:, 0, 1]
    rigid_kinetic = 0.5 * mass * v ** 2
    return dict(bounce=rigid_kinetic + E["potential"] + mass * G * DROP,
                vibration=E["kinetic"] + E["strain"] - rigid_kinetic,
                numerical_loss=E["total"][0] - E["total"])


def come_to_rest(beta=2e-3, t_end=4.0, dt=1e-3):
    """The damped ball (``C = beta K``, beta in s) dropped until it lies still.

    Returns
    -------
    (Result, dict)
        ``bounces`` (contact episodes), ``rest_time`` (start of the last one, s),
        ``final_speed`` (largest COM speed over the last 0.2 s, m/s) and
        ``force_over_weight`` (the final contact force over m g).
    """
    ball = sc.ElasticBody(meshes.half_disk_paper(R), MATERIAL, model="axisymmetric",
                          damping=(0.0, beta), name="damped ball")
    floor = sc.RigidPlane(point=(0.0, -R - DROP), normal=(0.0, 1.0))
    scene = sc.Scene([ball], contacts=[sc.Contact(ball, floor, surface_a="surface")],
                     gravity=(0.0, -G))
    res = sc.simulate(scene, dt=dt, t_end=t_end)
    starts, _ = _episodes(res)
    last = res.t > t_end - 0.2
    return res, dict(bounces=int(starts.size), rest_time=float(res.t[starts[-1]]),
                     final_speed=float(np.abs(res.com_velocity[last, 0, 1]).max()),
                     force_over_weight=float(res.contact_force[-1, 0] / (ball.mass_total * G)))


def run(bounces=4, t_max=2.0, dt=1e-3):
    """Drop the ball and stop at the top of the flight after ``bounces`` bounces.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``rebound_heights`` (of the bottom of the
        ball above the floor at each apex, m), ``restitution``, the energy split
        ``bounce``, ``vibration``, ``numerical_loss`` at each apex (fractions of
        m g h), and ``contact_time`` / ``hertz_contact_time`` of the first impact (s).
    """
    ball = sc.ElasticBody(meshes.half_disk_paper(R), MATERIAL, model="axisymmetric", name="ball")
    floor = sc.RigidPlane(point=(0.0, -R - DROP), normal=(0.0, 1.0))
    scene = sc.Scene([ball], contacts=[sc.Contact(ball, floor, surface_a="surface")],
                     gravity=(0.0, -G))
    res = sc.simulate(scene, dt=dt, t_end=t_max, callback=StopAfterBounces(bounces, t_max))
    m, y = ball.mass_total, res.com_position[:, 0, 1]
    starts, ends = _episodes(res)
    apex = [a + int(np.argmax(y[a:b])) for a, b in zip(ends, list(starts[1:]) + [y.size])]
    heights = DROP + y[apex] - y[0]
    split = {k: v[apex] / (m * G * DROP) for k, v in energy_split(res, m).items()}
    return res, dict(rebound_heights=heights, restitution=np.sqrt(heights / np.r_[DROP, heights[:-1]]),
                     bounces=len(apex), contact_time=float(res.t[ends[0]] - res.t[starts[0] - 1]),
                     hertz_contact_time=float(hertz_duration(np.sqrt(2 * G * DROP), m)), **split)


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, rest = come_to_rest()
    print(f"damped (beta = 2e-3 s): {rest['bounces']} bounces, at rest from t = {rest['rest_time']:.3f} s, "
          f"final speed {rest['final_speed']:.1e} m/s, contact force / weight {rest['force_over_weight']:.5f}")
    res, s = run()
    print(f"first contact time {s['contact_time']:.4f} s (Hertz {s['hertz_contact_time']:.4f} s)")
    print(" bounce  rebound height  restitution  bounce E  vibration  numerical loss  (of m g h)")
    for k in range(s["bounces"]):
        print(f"{k + 1:7d}  {s['rebound_heights'][k]:14.5f}  {s['restitution'][k]:11.4f}  "
              f"{s['bounce'][k]:8.4f}  {s['vibration'][k]:9.4f}  {s['numerical_loss'][k]:14.4f}")
    m = res.scene.bodies[0].mass_total
    split = energy_split(res, m)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.plot(res.t, DROP + res.com_position[:, 0, 1] - res.com_position[0, 0, 1])
    a1.axhline(DROP, color="k", ls=":", lw=1)
    a1.set_ylabel("COM height - R [m]")
    a1.grid(alpha=0.3)
    for key, val in split.items():
        a2.plot(res.t, val / (m * G * DROP), label=key)
    a2.set_xlabel("time [s]")
    a2.set_ylabel("energy / (m g h)")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig("bouncing_ball.png", dpi=120)
