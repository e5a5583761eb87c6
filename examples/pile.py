"""A pile of 30 disks in a box: every pair found automatically.
==============================================================

Thirty elastic disks (radius 5 cm, 8-sided: ``MeshTri.init_circle(1)``,
E = 1 MPa, rho = 1000, plane strain) start on a 6 x 5 grid in a box open at
the top, 5 mm apart, with random velocities of 0.1 m/s, and fall under
gravity: over 100 steps (0.1 s) the grid collapses onto its bottom row. No
contact is written by hand: ``Scene(bodies, contacts="auto",
obstacles=[floor, left, right])`` makes one contact per two disks (each
checks both ways, the library's default) and one per disk and wall, 525
contacts. Only the pairs that can close within a step cost anything: the
broad phase queries a KD-tree of the disks' bounding circles, so a step
examines the few close pairs, not all 435. What a step
costs then is those pairs' rows: about 1 ms per contact that can close,
solved again when the end of the step shows the rows moved (the end-state
re-solve), so that this run takes about 0.1 s per step.

The disks are damped (Rayleigh, ``damping=(0, beta)`` with beta = 2 dt on the
deformation): undamped, a pile keeps ringing, because each disk is a stiff
spring between its neighbours and every reclosing gap is another impact (see
the Scene docstring and the README, "Scenes of many bodies").

Reference, exact for the whole pile at every step: Newton's second law. The
walls are frictionless and vertical, so only the floor and gravity change the
vertical momentum, ``sum m v_y(t) - sum m v_y(0) = int F_floor dt - M g t``
(the floor's forces times dt plus its impulses, summed over the steps), and
only the walls change the horizontal momentum. The run checks both balances
to round-off, that the total energy (kinetic, strain and gravity's potential)
never rises, and plots the final configuration.

Run ``python pile.py`` to print the numbers and write ``pile.png``.
"""
import time

import numpy as np
from skfem import MeshTri

import skfem_contact as sc

N, COLS, R = 30, 6, 0.05
MATERIAL = sc.Material(E=1e6, nu=0.3, rho=1000.0)
G = 9.81


def dt_cfl1(refs=1):
    """The step at Courant number 1: the shortest facet over the dilatational wave speed, s."""
    h = 2.0 * R * np.sin(np.pi / (4 * 2 ** refs))
    lam, mu = MATERIAL.lame("plane_strain")
    return float(h / np.sqrt((lam + 2.0 * mu) / MATERIAL.rho))


def scene(n=N, refs=1, seed=0, beta=None, pitch=2.1 * R):
    """``n`` disks on a grid of ``COLS`` columns in a box, paired automatically."""
    rng = np.random.default_rng(seed)
    beta = 2.0 * dt_cfl1(refs) if beta is None else beta
    mesh = MeshTri.init_circle(refs).scaled(R)
    disks = [sc.ElasticBody(mesh.translated((pitch * (i % COLS + 0.5), R + pitch * (i // COLS))),
                            MATERIAL, model="plane_strain", damping=(0.0, beta),
                            velocity=tuple(0.1 * rng.standard_normal(2)), name=f"disk {i}")
             for i in range(n)]
    walls = [sc.RigidPlane((0.0, 0.0), (0.0, 1.0), name="floor"),
             sc.RigidPlane((0.0, 0.0), (1.0, 0.0), name="left"),
             sc.RigidPlane((COLS * pitch, 0.0), (-1.0, 0.0), name="right")]
    return sc.Scene(disks, contacts="auto", obstacles=walls, gravity=(0.0, -G))


def _momentum_balance(res, s):
    """Largest misfit of the momentum balances over the run, relative to M v_scale."""
    m = np.array([b.mass_total for b in s.bodies])
    p = (m[None, :, None] * res.com_velocity).sum(axis=1)             # (steps + 1, 2), N s
    dt = res.t[1] - res.t[0]
    given = dt * res.contact_force + res.impulse                     # per step and contact, N s
    names = res.contact_names
    floor = [k for k, c in enumerate(names) if c.endswith("-floor")]
    left = [k for k, c in enumerate(names) if c.endswith("-left")]
    right = [k for k, c in enumerate(names) if c.endswith("-right")]
    py = np.cumsum(given[:, floor].sum(axis=1)) - m.sum() * G * res.t
    px = np.cumsum(given[:, left].sum(axis=1) - given[:, right].sum(axis=1))
    scale = m.sum() * max(np.abs(res.com_velocity).max(), G * res.t[-1])
    return max(np.abs(p[:, 1] - p[0, 1] - py).max(), np.abs(p[:, 0] - p[0, 0] - px).max()) / scale


def run(n=N, steps=100, fields_every=None, cfl=1.0, **kw):
    """Simulate ``steps`` steps at Courant number ``cfl``; ``kw`` go to :func:`scene`.

    Returns
    -------
    (Result, dict)
        The run and its summary: ``contacts`` (how many the pairing made),
        ``pairs_touching`` (disk pairs with a force or impulse at the end),
        ``momentum_misfit`` (relative, see :func:`_momentum_balance`),
        ``energy_rise`` (largest rise of the total energy over the largest
        kinetic energy), ``ms_per_step`` (process time) and ``impulse_steps``
        (the fraction of steps with a velocity jump).
    """
    s = scene(n, **kw)
    dt = cfl * dt_cfl1()
    t0 = time.process_time()
    res = sc.simulate(s, dt=dt, t_end=steps * dt, fields_every=fields_every)
    wall = time.process_time() - t0
    E, K = res.energy["total"], res.energy["kinetic"]
    between = [k for k, c in enumerate(s.contacts) if c.elastic_target]
    last = (res.contact_force[-1] > 0) | (res.impulse[-1] > 0)
    return res, dict(contacts=len(s.contacts), pairs_touching=int(last[between].sum()),
                     momentum_misfit=float(_momentum_balance(res, s)),
                     energy_rise=float((E - E[0]).max() / K.max()),
                     ms_per_step=1e3 * wall / steps,
                     impulse_steps=float((res.impulse[1:] > 0).any(axis=1).mean()))


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from skfem_contact.apps.plots import plot_snapshot

    res, s = run(fields_every=100)
    print(f"{s['contacts']} contacts from contacts='auto'; {s['pairs_touching']} disk pairs "
          f"touching at the end; {s['ms_per_step']:.1f} ms per step")
    print(f"momentum balance misfit {s['momentum_misfit']:.1e} (relative); energy rise "
          f"{s['energy_rise']:.1e} of the largest kinetic energy; velocity jumps on "
          f"{100 * s['impulse_steps']:.0f} % of the steps")
    fig, ax = plt.subplots(figsize=(6, 5))
    plot_snapshot(res, -1, ax=ax, colorbar=False)
    ax.set_title(f"{N} disks at t = {res.t[-1]:.3f} s")
    fig.tight_layout()
    fig.savefig("pile.png", dpi=120)
