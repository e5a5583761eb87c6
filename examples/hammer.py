"""A hammer driven by a force pulse: a half-sine blow into a clamped beam.
=======================================================================

A stiff block (the hammer head, 1 kg) rests 10 mm above the middle of a soft
beam clamped at both ends (1 m long, 50 mm deep). A traction pulse on its top
face, a half sine ``p(t) = p0 sin(pi t / T)`` of ``T = 10 ms`` given as a
function of time (``tractions={"top": p}``), drives it down; it strikes the
beam and is thrown back. The load in time enters each step through the time
element's own quadrature (for the default trapezoidal rule, the mean of its
values at the step's ends), so that its work is counted exactly in the energy.

What the run must reproduce, independently of the method:

* the hammer's momentum at the end of the pulse is the pulse's impulse,
  ``2 p0 A T / pi`` (``A`` the face's area), to the scheme's O(dt^2);
* its momentum changes in contact by the contact impulse (``dt sum P + sum S``,
  the sum of normal forces: to 1e-3, as the normals at the head's corners
  tilt by a degree);
* the total energy (kinetic + strain minus the work of the pulse) never rises:
  the beam's vibration and the hammer's rebound share what the pulse did,
  less the loss of the velocity jumps at impact.

Run ``python hammer.py`` to print the numbers and write ``hammer.png``.
"""
import numpy as np

import skfem_contact as sc
from skfem_contact.model.meshes import bar

LENGTH, DEPTH, THICK = 1.0, 0.05, 0.05            # the beam, m
HEAD, GAP, MASS = 0.1, 0.01, 1.0                   # the head's width and height (m), gap (m), kg
T_PULSE, P0 = 0.01, 3.0e4                          # s, Pa


def pulse(t):
    """The traction on the head's top face, (2,) Pa: down, a half sine of T_PULSE."""
    return (0.0, -P0 * np.sin(np.pi * t / T_PULSE) if t < T_PULSE else 0.0)


def run(n=40, dt=2.5e-4, t_end=0.08):
    """Simulate with ``n`` elements along the beam.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``v_pulse`` (the head's velocity at the end of
        the pulse, m/s) and ``v_exact`` (impulse over mass), ``momentum_error``
        (the head's momentum change against the contact impulse, relative),
        ``work`` (J, the pulse's), ``max_gain`` (the largest rise of the total
        energy over the work) and ``peak_force`` (N).
    """
    beam = sc.ElasticBody(bar(LENGTH, DEPTH, n, 2), sc.Material(E=1e7, nu=0.3, rho=1000.0),
                          model="plane_stress", thickness=THICK,
                          supports={"left": "xy", "right": "xy"}, name="beam")
    rho_head = MASS / (HEAD * HEAD * THICK)
    head = sc.ElasticBody(bar(HEAD, HEAD, 2, 2, origin=(0.5 * (LENGTH - HEAD), DEPTH + GAP)),
                          sc.Material(E=1e9, nu=0.3, rho=rho_head), model="plane_stress",
                          thickness=THICK, tractions={"top": pulse}, name="hammer")
    scene = sc.Scene([beam, head], [sc.Contact(head, beam, "bottom", "top")])
    res = sc.simulate(scene, dt=dt, t_end=t_end)
    i_pulse = int(round(T_PULSE / dt))
    v = res.com_velocity[:, 1, 1]
    hit = res.contact_force[:, 0] > 0
    impulse = dt * res.contact_force[:, 0].sum() + res.impulse[:, 0].sum()
    E, work = res.energy["total"], -res.energy["potential"]
    return res, dict(
        v_pulse=float(v[i_pulse]), v_exact=-2.0 * P0 * HEAD * THICK * T_PULSE / np.pi / MASS,
        momentum_error=float(abs(MASS * (v[-1] - v[i_pulse]) - impulse) / abs(impulse)),
        work=float(work[-1]), max_gain=float((E - E[0]).max() / work.max()),
        peak_force=float(res.contact_force[:, 0].max()), first_contact=float(res.t[hit.argmax()]))


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res, s = run()
    print(f"head velocity after the pulse {s['v_pulse']:.5f} m/s (impulse / mass {s['v_exact']:.5f})")
    print(f"first contact at {1e3 * s['first_contact']:.2f} ms, peak force {s['peak_force']:.1f} N")
    print(f"momentum change against the contact impulse: {s['momentum_error']:.2e}")
    print(f"work of the pulse {s['work']:.4f} J; the total energy rises by at most "
          f"{s['max_gain']:.1e} of it")
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ms = 1e3 * res.t
    a1.plot(ms, [-pulse(t)[1] * HEAD * THICK for t in res.t], label="applied pulse")
    a1.plot(1e3 * res.force_time, res.contact_force[:, 0], label="contact force")
    a1.set_ylabel("force [N]")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    for key in ("kinetic", "strain", "potential", "total"):
        a2.plot(ms, res.energy[key], label=key)
    a2.set_xlabel("time [ms]")
    a2.set_ylabel("energy [J]")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig("hammer.png", dpi=120)
