"""The paper's examples, their exact references and their metrics.

Example 1 (paper Fig. 3-4): two steel bars in longitudinal impact; bar 1
(L = 0.08 m) hits bar 2 (L = 0.16 m) at v0 = 0.01 m/s. Both have the area
0.2e-3 m^2 (height 0.01 m, thickness 0.02 m), E = 0.206e12 Pa, nu = 0,
rho = 7850 kg/m^3. The exact contact force is ``rho c A v0 / 2 = 40.2 N`` for
``2 L1 / c = 31.2 us``, then the bars separate.
"""
import time
import warnings
from types import MappingProxyType

import numpy as np

from ..model.bodies import ElasticBody
from ..model.contact import Contact
from ..errors import CourantWarning
from ..lcp import DEFAULT_SOLVER
from ..model.materials import Material
from ..model.meshes import bar
from ..model.scene import Scene
from ..dynamics.simulate import simulate

#: The two-bar example's data, SI (read-only: ``dict(BARS, v0=...)`` makes a variant).
BARS = MappingProxyType(dict(E=0.206e12, nu=0.0, rho=0.785e4, v0=0.01, L1=0.08, L2=0.16,
                             height=0.01, thickness=0.02, dt=2e-6, t_end=1e-4, beta=0.25,
                             gamma=0.5))


def bar_reference(p=None):
    """Exact ``(force N, duration s)`` of the two-bar impact (equal impedances)."""
    p = BARS if p is None else p
    c = np.sqrt(p["E"] / p["rho"])
    area = p["height"] * p["thickness"]
    return p["rho"] * c * area * p["v0"] / 2.0, 2.0 * p["L1"] / c


def bar_scene(n1, mass="consistent", p=None):
    """The two-bar scene with ``n1`` elements in bar 1 and ``2 n1`` in bar 2."""
    p = BARS if p is None else p
    steel = Material(E=p["E"], nu=p["nu"], rho=p["rho"])
    kw = dict(model="plane_stress", thickness=p["thickness"], mass=mass)
    b1 = ElasticBody(bar(p["L1"], p["height"], n1), steel, velocity=(p["v0"], 0.0), name="bar 1", **kw)
    b2 = ElasticBody(bar(p["L2"], p["height"], 2 * n1, origin=(p["L1"], 0.0)), steel,
                     name="bar 2", **kw)
    return Scene([b1, b2], contacts=[Contact(b1, b2, surface_a="right", surface_b="left")])


def cfl_dt(n1, cfl=1.0, p=None):
    """The step with Courant number ``c dt / h = cfl`` on ``n1`` elements in bar 1."""
    p = BARS if p is None else p
    return cfl * p["L1"] / n1 / np.sqrt(p["E"] / p["rho"])


def first_episode(res, contact=0):
    """``(start, end)`` of the first contact episode, s.

    ``start`` is the beginning of the first step that carries force (contact
    closes at its ``tau = 0``); ``end`` is the half-force crossing on the way
    down, interpolated on ``res.force_time``. The bar has an exact zero-force,
    zero-gap interval after separation, where a discrete model may touch again,
    so later episodes are ignored.
    """
    force, tf = res.contact_force[:, contact], res.force_time
    on = np.nonzero(force > 0.0)[0]
    if on.size == 0:
        return np.nan, np.nan
    k0 = on[0]
    half = 0.5 * force[k0:].max()
    k = k0 + np.nonzero(force[k0:] >= half)[0][0]
    while k + 1 < force.size and force[k + 1] >= half:
        k += 1
    if k + 1 >= force.size:
        return res.t[k0 - 1], np.nan
    f0, f1 = force[k], force[k + 1]
    return res.t[k0 - 1], tf[k] + (tf[k + 1] - tf[k]) * (f0 - half) / (f0 - f1)


def bar_metrics(res, p=None):
    """Plateau, duration, RMS error and energy ratio of a two-bar run vs the exact solution."""
    p = BARS if p is None else p
    F_exact, T_exact = bar_reference(p)
    t, F = res.force_time, res.contact_force[:, 0]
    start, end = first_episode(res)
    window = (t >= start + 0.2 * T_exact) & (t <= start + 0.8 * T_exact)
    e = res.energy["total"]
    return dict(plateau_force=float(F[window].mean()), exact_force=float(F_exact),
                duration=float(end - start), exact_duration=float(T_exact),
                force_rms_error=float(np.sqrt(np.mean((F[window] - F_exact) ** 2)) / F_exact),
                peak_force=float(F.max()), energy_ratio=float(e[-1] / e[0]),
                min_energy_ratio=float(e.min() / e[0]), max_energy_ratio=float(e.max() / e[0]))


def whole_steps(t_end, dt):
    """``t_end`` rounded up to a whole number of steps ``dt`` (the run covers ``t_end``)."""
    return float(np.ceil(t_end / dt - 1e-9) * dt)


def _crosscheck_columns(res, crosscheck):
    """The README's "QP-Lemke" column: the QP backend's own answer against Lemke
    (``qp_lemke_max_diff``), and the answer used (often the warm start's) against
    Lemke (``used_lemke_max_diff``); None without a cross-check."""
    if not crosscheck:
        return dict(qp_lemke_max_diff=None, used_lemke_max_diff=None)
    return dict(qp_lemke_max_diff=float(res.crosscheck_backend.max()),
                used_lemke_max_diff=float(res.crosscheck.max()))


def run_bars(n1, dt=None, beta=0.5, gamma=0.5, mass="consistent", solver=DEFAULT_SOLVER, label=None,
             crosscheck=True, p=None, impact="jumps"):
    """Run the two-bar example and return ``(result, summary row)``."""
    p = BARS if p is None else p
    dt = cfl_dt(n1) if dt is None else dt
    start = time.perf_counter()
    res = simulate(bar_scene(n1, mass, p), dt=dt, t_end=whole_steps(p["t_end"], dt), beta=beta,
                   gamma=gamma, solver=solver, crosscheck=crosscheck, impact=impact)
    row = dict(mesh=label or f"{n1}+{2 * n1} quads", n1=n1, dt=dt, beta=beta, gamma=gamma,
               mass=mass, solver=solver, cfl=dt * np.sqrt(p["E"] / p["rho"]) * n1 / p["L1"],
               impact=impact)
    row.update(bar_metrics(res, p))
    row.update(_crosscheck_columns(res, crosscheck))
    row["max_residual"] = float(res.residual.max())
    row["max_penetration"] = float(res.penetration.max())
    row["lcp_solves"] = res.stats["lcp_solves"]
    row["wall_time"] = time.perf_counter() - start
    return res, row


# ---------------------------------------------------------------------------
# Example 2 (paper Fig. 5-6, Table 1): an elastic sphere on a rigid plane.
#: The sphere example's data (read-only: ``dict(SPHERE, R=...)`` makes a variant).
SPHERE = MappingProxyType(dict(E=1000.0, nu=0.3, rho=0.01, R=5.0, dt=0.5e-3))
#: Table 1 of the paper: v0 -> (Hertz F, paper F, Hertz T, paper T).
TABLE1 = MappingProxyType({0.1: (4.96, 5.05, 0.388, 0.380), 0.3: (18.52, 19.50, 0.311, 0.303),
                           3.0: (293.8, 331.2, 0.197, 0.183)})


def hertz(v0, p=None, mass=None):
    """Hertz's quasi-static impact of a sphere on a rigid plane.

    Returns ``(F_max N, duration s, delta_max m)``; ``mass`` defaults to the
    exact sphere mass ``rho 4/3 pi R^3``.
    """
    p = SPHERE if p is None else p
    Es = p["E"] / (1.0 - p["nu"] ** 2)
    m = p["rho"] * 4.0 / 3.0 * np.pi * p["R"] ** 3 if mass is None else mass
    delta = (15.0 * m * v0**2 / (16.0 * Es * np.sqrt(p["R"]))) ** 0.4
    return 4.0 / 3.0 * Es * np.sqrt(p["R"]) * delta**1.5, 2.94 * delta / v0, delta


def sphere_scene(mesh, v0, p=None, mass="consistent"):
    """The axisymmetric sphere touching the plane ``z = -R`` at t = 0, moving at ``-v0``."""
    p = SPHERE if p is None else p
    from ..model.obstacles import RigidPlane
    ball = ElasticBody(mesh, Material(E=p["E"], nu=p["nu"], rho=p["rho"]), model="axisymmetric",
                       velocity=(0.0, -v0), mass=mass, name="sphere")
    plane = RigidPlane(point=(0.0, -p["R"]), normal=(0.0, 1.0))
    return Scene([ball], contacts=[Contact(ball, plane, surface_a="surface")])


def moving_average(t, f, window):
    """Centred moving average of ``f`` over ``window`` seconds (uniform steps)."""
    dt = t[1] - t[0]
    k = max(1, int(round(window / dt)))
    return np.convolve(f, np.ones(k) / k, mode="same")


def sphere_metrics(res, v0, p=None):
    """Peak force (smoothed over T/40 and pointwise) and the first episode's duration.

    The episode runs from the start of the first step that carries force to the
    end of the last step above ``1e-3`` of the peak.
    """
    p = SPHERE if p is None else p
    t, F = res.t, res.contact_force[:, 0]
    F_h, T_h, _ = hertz(v0, p)
    thresh = 1e-3 * F.max()
    on = np.nonzero(F > thresh)[0]
    k0 = on[0]
    off = k0 + np.nonzero(F[k0:] <= thresh)[0]
    k1 = off[0] if off.size else F.size - 1
    smooth = moving_average(t, F, T_h / 40.0)
    return dict(max_force=float(smooth[:k1 + 1].max()), max_force_pointwise=float(F[:k1 + 1].max()),
                duration=float(t[k1 - 1] - t[k0 - 1]), complete=bool(off.size))


def run_sphere(mesh, v0, label, dt=None, solver=DEFAULT_SOLVER, crosscheck=True, p=None,
               impact="jumps"):
    """Run the sphere impact; return ``(result, Table-1 row)``."""
    p = SPHERE if p is None else p
    dt = p["dt"] if dt is None else dt
    F_h, T_h, _ = hertz(v0, p)
    scene = sphere_scene(mesh, v0, p)
    start = time.perf_counter()
    with warnings.catch_warnings():
        # the paper's dt on the converged meshes is CFL 16-33 by design: the impact is
        # quasi-static, and the refinement study shows the answer does not move
        warnings.simplefilter("ignore", CourantWarning)
        res = simulate(scene, dt=dt, t_end=whole_steps(1.3 * T_h, dt), solver=solver,
                       crosscheck=crosscheck, impact=impact)
    row = dict(v0=v0, mesh=label, elements=int(mesh.t.shape[1]), nodes=int(mesh.p.shape[1]), dt=dt,
               impact=impact)
    row.update(sphere_metrics(res, v0, p))
    F_m, T_m, _ = hertz(v0, p, mass=scene.bodies[0].mass_total)
    hF, pF, hT, pT = TABLE1.get(v0, (np.nan,) * 4)
    row.update(hertz_max_force=float(F_h), hertz_duration=float(T_h), paper_max_force=pF,
               paper_duration=pT, hertz_max_force_mesh_mass=float(F_m),
               hertz_duration_mesh_mass=float(T_m),
               mass_deficit=float(1.0 - scene.bodies[0].mass_total / (p["rho"] * 4 / 3 * np.pi * p["R"] ** 3)),
               **_crosscheck_columns(res, crosscheck),
               max_residual=float(res.residual.max()), max_penetration=float(res.penetration.max()),
               lcp_solves=res.stats["lcp_solves"], wall_time=time.perf_counter() - start)
    return res, row


def hertz_history(v0, t, p=None):
    """Hertz's quasi-static force history ``F(t)``, N: ``m d'' = -k d^1.5`` integrated exactly."""
    p = SPHERE if p is None else p
    from scipy.integrate import solve_ivp
    Es = p["E"] / (1.0 - p["nu"] ** 2)
    k = 4.0 / 3.0 * Es * np.sqrt(p["R"])
    m = p["rho"] * 4.0 / 3.0 * np.pi * p["R"] ** 3
    _, T, _ = hertz(v0, p)
    sol = solve_ivp(lambda _, y: [y[1], -k / m * max(y[0], 0.0) ** 1.5], (0.0, 1.2 * T),
                    [0.0, v0], dense_output=True, rtol=1e-10, atol=1e-14, max_step=T / 200)
    d = sol.sol(np.clip(t, 0.0, 1.2 * T))[0]
    return np.where((t >= 0.0) & (d > 0.0), k * np.maximum(d, 0.0) ** 1.5, 0.0)


def impact_table(bars=(16, 64), sphere_h=("paper", 0.06), v0=0.1):
    """The two bars (CFL 1) and the sphere (Table 1, v0 = 0.1) with both impact laws.

    Returns a markdown table: plateau, RMS error, duration, peak and energy of
    the bars; peak (T/40 average), duration and energy of the sphere. Run it
    with ``python -c "from skfem_contact.apps.paper import impact_table; print(impact_table())"``.
    """
    from ..model.meshes import half_disk, half_disk_paper
    F_ref, T_ref = bar_reference()
    lines = [f"| example | impact | plateau N (exact {F_ref:.2f}) | RMS error | duration us "
             f"(exact {T_ref * 1e6:.2f}) | peak N | energy end/start |", "|---|---|---|---|---|---|---|"]
    for n1 in bars:
        for law in ("jumps", "redistribution"):
            _, r = run_bars(n1, impact=law, crosscheck=False)
            lines.append(f"| bars n1={n1}, CFL 1 | {law} | {r['plateau_force']:.3f} | "
                         f"{r['force_rms_error']:.2e} | {r['duration'] * 1e6:.2f} | "
                         f"{r['peak_force']:.2f} | {r['energy_ratio']:.5f} |")
    F_h, T_h, _ = hertz(v0)
    lines += ["", f"| sphere, v0 = {v0:g} | impact | peak N (Hertz {F_h:.2f}) | duration s "
                  f"(Hertz {T_h:.3f}) | energy end/start |", "|---|---|---|---|---|"]
    for h in sphere_h:
        mesh = half_disk_paper(SPHERE["R"]) if h == "paper" else half_disk(SPHERE["R"], h_contact=h)
        for law in ("jumps", "redistribution"):
            res, r = run_sphere(mesh, v0, str(h), impact=law, crosscheck=False)
            E = res.energy["total"]
            lines.append(f"| {'paper mesh' if h == 'paper' else f'h={h:g}'} | {law} | "
                         f"{r['max_force']:.4f} | {r['duration']:.4f} | {E[-1] / E[0]:.6f} |")
    return "\n".join(lines)
