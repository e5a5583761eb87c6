"""One benchmark line per effect: the time a switch saves, and whether it changes the answer.

Each line runs the same scene twice, with the effect forced on and with the
library's own choice (or with the effect off), times the ``simulate`` call
(median of ``repeat`` runs) and compares the histories. Effects that are
exact switches (rotation on a collinear scene, contact search, zero loads)
must agree to 1e-10; the others (jumps, a rigid hammer) change the model and
only their cost is reported.
"""
import time

import numpy as np


def _time(make, repeat, **kw):
    from ..dynamics.simulate import simulate
    runs = []
    for _ in range(repeat):
        scene, args = make()
        t0 = time.perf_counter()
        res = simulate(scene, **args, **kw)
        runs.append((time.perf_counter() - t0, res))
    runs.sort(key=lambda r: r[0])
    return runs[len(runs) // 2]


def _bars():
    from . import paper
    return paper.bar_scene(32), dict(dt=paper.cfl_dt(32), t_end=1e-4)


def _bars_rotating():
    scene, args = _bars()
    for b in scene.bodies:
        b.rotation = True
    return scene, args


def _flight(gravity=None):
    from .. import Contact, ElasticBody, Material, RigidPlane, Scene
    from ..model.meshes import bar
    body = ElasticBody(bar(1.0, 0.2, 40, 8), Material(E=1e3, nu=0.3, rho=1.0), velocity=(1.0, 0.0))
    wall = RigidPlane(point=(100.0, 0.0), normal=(-1.0, 0.0))
    return Scene([body], contacts=[Contact(body, wall)], gravity=gravity), dict(dt=1e-3, t_end=0.5)


def _passing_blocks():
    """Two blocks flying apart, whole boundaries as contact surfaces: the narrow phase
    would pair every check point with every segment at every step."""
    from .. import Contact, ElasticBody, Material, Scene
    from ..model.meshes import bar
    mat = Material(E=1e3, nu=0.3, rho=1.0)
    a = ElasticBody(bar(1.0, 1.0, 24, 24), mat, velocity=(-0.5, 0.0))
    b = ElasticBody(bar(1.0, 1.0, 24, 24, origin=(3.0, 0.0)), mat, velocity=(0.5, 0.0))
    return Scene([a, b], contacts=[Contact(a, b), Contact(b, a)]), dict(dt=1e-3, t_end=0.2)


def _hammer(rigid):
    from .. import Contact, ElasticBody, Material, RigidBody, Scene
    from ..model.meshes import bar
    unit = Material(E=1.0, nu=0.0, rho=1.0)
    rod = ElasticBody(bar(1.0, 0.05, 128), unit, model="plane_stress", thickness=20.0)
    shape = bar(0.1, 0.05, 4, 1, origin=(-0.1, 0.0))   # as many check points as the rod face has nodes
    kw = dict(model="plane_stress", thickness=20.0, velocity=(1.0, 0.0))
    hammer = RigidBody(shape, mass=1.0, **kw) if rigid else \
        ElasticBody(shape, Material(E=1e4, nu=0.0, rho=100.0), **kw)
    return Scene([hammer, rod], contacts=[Contact(hammer, rod, "right", "left")]), \
        dict(dt=1.0 / 128, t_end=2.0)


def _diff(a, b):
    scale = max(np.abs(a.com_position).max(), 1e-300)
    force = max(np.abs(a.contact_force).max(), 1e-300)
    return max(np.abs(a.com_position - b.com_position).max() / scale,
               np.abs(a.contact_force - b.contact_force).max() / force)


LINES = [
    ("rotation (paper bars, 32+64 quads)", _bars_rotating, {}, _bars, {}, True),
    ("contact search (free flight, far wall)", _flight, dict(search="all"), _flight, {}, True),
    ("contact search (two blocks apart, 2 x 96 x 96)", _passing_blocks, dict(search="all"),
     _passing_blocks, {}, True),
    ("loads (zero gravity given vs none)", lambda: _flight((0.0, 0.0)), {}, _flight, {}, True),
    ("velocity jumps (paper bars)", _bars, {}, _bars, dict(jumps=False), False),
    ("deformation (stiff elastic vs rigid hammer)", lambda: _hammer(False), {}, lambda: _hammer(True), {}, False),
]


def run_effects(repeat=5):
    """Rows of ``(effect, on s, off s, saved %, max relative difference, exact switch)``."""
    rows = []
    for name, make_on, kw_on, make_off, kw_off, exact in LINES:
        t_on, r_on = _time(make_on, repeat, **kw_on)
        t_off, r_off = _time(make_off, repeat, **kw_off)
        rows.append(dict(effect=name, on_s=t_on, off_s=t_off, saved=1.0 - t_off / t_on,
                         difference=_diff(r_on, r_off), exact=exact,
                         lcp_solves=(r_on.stats["lcp_solves"], r_off.stats["lcp_solves"])))
    return rows


def print_effects(rows):
    print("effect                                          | on [s]  | chosen/off [s] | saved | "
          "LCP solves  | max rel. diff")
    for r in rows:
        tag = "" if r["exact"] else " (model changes)"
        print(f"{r['effect']:<47} | {r['on_s']:7.4f} | {r['off_s']:14.4f} | "
              f"{100 * r['saved']:4.0f}% | {r['lcp_solves'][0]:4d} / {r['lcp_solves'][1]:<4d} | "
              f"{r['difference']:.1e}{tag}")


def paper_bar_step(n1=10, repeat=7):
    """Time per step of the paper's bar impact (50 steps of 2 us) on ``n1 + 2 n1`` quads.

    Returns medians of ``repeat`` runs: ``loop_ms`` (the step loop of ``simulate``)
    and ``total_ms`` (scene building, assembly, factorisation and the loop, per step).
    """
    from . import paper
    from ..dynamics.simulate import simulate
    loop, total = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = simulate(paper.bar_scene(n1), dt=paper.BARS["dt"], t_end=paper.BARS["t_end"])
        total.append((time.perf_counter() - t0) / res.stats["steps"])
        loop.append(res.stats["wall_time"] / res.stats["steps"])
    return dict(elements=3 * n1, steps=res.stats["steps"], loop_ms=1e3 * float(np.median(loop)),
                total_ms=1e3 * float(np.median(total)))
