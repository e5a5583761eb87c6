"""Hard scenes: every case checks the same invariants of a run.

* nothing is NaN or inf;
* the largest penetration is bounded relative to the element size ``h`` at the
  contact: ``PEN_EXACT = 1e-9 h`` where the linearised gap is exact (translation
  only, straight targets), plus ``ROT v_max dt`` (``rot=ROT``) where rotation,
  sliding over the target's nodes or convex corners make the gap of ``t_i``
  legitimately miss O(dt) of the motion (``v_max``: the fastest COM speed plus
  spin x size over the run; observed at most 5e-3 v_max dt, corner on a node);
* the total energy (kinetic + strain + potential of the constant loads) never
  rises above its initial value by more than 0.1% of a natural energy of the
  scene (``E0`` itself when it is not ~0);
* QP and Lemke agree on every step, both the answer used (``res.crosscheck``, often the
  warm start's) and the QP backend's own (``res.crosscheck_backend``), ``<= 1e-6``; a Lemke
  run is cross-checked against a QP backend the same way;
* every step's complementarity residual is ``<= 1e-8`` (``TOL``).

The bounds shared with other files (``PEN_EXACT``, ``ROT``, ``ENERGY_RISE``,
``TOL``) and the helpers ``rotated`` and ``motion_dt`` are in ``conftest.py``.

Ten of these cases first failed with "the closed set did not settle": a late
closing point's impulse reopened its own gap and the cycle guard dropped the
wrong impulses. They are kept as regressions of that fix.
"""
import warnings

import numpy as np
import pytest
import skfem

import skfem_contact as sc
from skfem_contact.model import meshes
from skfem_contact.apps import paper
from skfem_contact.model.meshes import bar

from conftest import ENERGY_RISE, FLOOR, PEN_EXACT, ROT, TOL, motion_dt, rotated

CROSSCHECK = 1e-6
# the impact laws a representative subset runs with (tests/test_impact_option.py has the rest)
IMPACTS = pytest.mark.parametrize("impact", ["jumps", "redistribution"])


P = paper.BARS
STEEL = sc.Material(E=P["E"], nu=0.0, rho=P["rho"])
BAR_KW = dict(model="plane_stress", thickness=P["thickness"])
BAR_E0 = 0.5 * P["rho"] * P["L1"] * P["height"] * P["thickness"] * P["v0"] ** 2
SOFT = sc.Material(E=1e4, nu=0.3, rho=1.0)
G = (0.0, -9.81)


# ---------------------------------------------------------------- helpers
def finite(res):
    arrays = [res.t, res.force_time, res.contact_force, res.impulse, res.com_position,
              res.com_velocity, res.rotation, res.angular_velocity, res.penetration,
              res.residual, res.crosscheck, *res.energy.values()]
    return all(np.all(np.isfinite(a)) for a in arrays)


def check(res, h, pen=None, energy_scale=None, label="", rot=None):
    """Assert the invariants.

    The penetration bound is ``pen`` (m) if given, else ``PEN_EXACT h``, plus
    ``rot * v_max dt`` when ``rot`` is given (rotation, sliding, corners).
    """
    E = res.energy["total"]
    scale = abs(E[0]) if energy_scale is None else energy_scale
    bound = (PEN_EXACT * h if pen is None else pen) + (0.0 if rot is None else rot * motion_dt(res))
    m = dict(pen_over_h=res.penetration.max() / h, pen_over_vdt=res.penetration.max() / motion_dt(res),
             energy_rise=(E.max() - E[0]) / scale, crosscheck=res.crosscheck.max(),
             crosscheck_backend=res.crosscheck_backend.max(),
             residual=res.residual.max(), lcp=res.stats["lcp_solves"], steps=res.stats["steps"])
    print(f"\n[{label}] " + ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                                    for k, v in m.items()))
    assert finite(res), "NaN or inf in the result"
    assert scale > 0.0
    assert res.penetration.max() <= bound, (res.penetration.max(), bound)
    assert E.max() - E[0] <= ENERGY_RISE * scale, m["energy_rise"]
    assert res.info["crosscheck_reference"] is not None, "the run was not cross-checked"
    assert res.crosscheck.max() <= CROSSCHECK, m["crosscheck"]
    assert res.crosscheck_backend.max() <= CROSSCHECK, m["crosscheck_backend"]
    assert res.residual.max() <= TOL, m["residual"]
    return m


def run(scene, h, pen=None, energy_scale=None, label="", rot=None, **kw):
    # round end times, CFL-derived steps: run to the step after t_end (stated, not warned)
    kw["t_end"] = paper.whole_steps(kw["t_end"], kw["dt"])
    kw.setdefault("crosscheck", True)       # a Lemke run against a QP backend
    res = sc.simulate(scene, **kw)
    check(res, h, pen, energy_scale, label, rot)
    return res


def lifted(mesh, gap):
    """The mesh moved up so that its lowest node sits at ``y = gap``."""
    return mesh.translated((0.0, gap - mesh.p[1].min()))


def graded_bar(xs, ys):
    """A quad mesh on the tensor grid ``xs x ys`` with the boundaries of ``meshes.bar``."""
    grid = skfem.MeshQuad1.init_tensor(np.asarray(xs, float), np.asarray(ys, float))
    mesh = skfem.MeshQuad1(grid.p, np.ascontiguousarray(grid.t[[0, 3, 2, 1]]))
    x0, x1, y0, y1 = xs[0], xs[-1], ys[0], ys[-1]
    tol = 0.25 * min(np.diff(xs).min(), np.diff(ys).min())
    return mesh.with_boundaries({"left": lambda x: np.abs(x[0] - x0) < tol,
                                 "right": lambda x: np.abs(x[0] - x1) < tol,
                                 "bottom": lambda x: np.abs(x[1] - y0) < tol,
                                 "top": lambda x: np.abs(x[1] - y1) < tol})


def closings(res, contact=0):
    on = res.contact_force[:, contact] > 0.0
    return int(np.sum(on[1:] & ~on[:-1]))


def assert_same_run(a, b, rtol=1e-6, steps=None, energy_scale=None):
    """Two runs of one scene (e.g. daqp and Lemke) agree on the motion and the total forces
    (per-row forces of redundant constraints need not), over the first ``steps`` steps."""
    k = slice(0, None if steps is None else steps + 1)
    size = max(body.size for body in a.scene.bodies)
    floors = dict(com_position=1e-12 * size, com_velocity=1e-12 * size / a.info["dt"], rotation=1e-12)
    for name, floor in floors.items():
        x, y = getattr(a, name)[k], getattr(b, name)[k]
        err = np.abs(x - y).max()
        assert err <= rtol * np.abs(x).max() + floor, (name, err)
    Fa, Fb = a.contact_force[k].sum(axis=1), b.contact_force[k].sum(axis=1)
    assert np.abs(Fa - Fb).max() <= rtol * np.abs(Fa).max()
    Ea, Eb = a.energy["total"][k], b.energy["total"][k]
    assert np.abs(Ea - Eb).max() <= rtol * (np.abs(Ea).max() if energy_scale is None else energy_scale)


# ------------------------------------------------------ impact speed and dt
@pytest.fixture(scope="module")
def sphere90():
    """The paper's sphere (its 72-quad mesh) at v0 = 90, 30x the paper's highest 3.0.

    Linear elasticity at this speed flattens the whole lower half (Hertz delta > R):
    no physics, only numerical stability is tested.
    """
    scene = paper.sphere_scene(meshes.half_disk_paper(paper.SPHERE["R"]), 90.0)
    return scene, scene.bodies[0]


def test_sphere_at_30x_the_papers_highest_speed(sphere90):
    scene, ball = sphere90
    res = run(scene, ball.h_min, PEN_EXACT * ball.h_min, label="sphere v0=90",
              dt=paper.SPHERE["dt"], t_end=0.3)
    assert res.stats["lcp_solves"] > 50
    assert res.com_velocity[-1, 0, 1] > 0.8 * 90.0            # it bounced off


def test_sphere_at_30x_speed_whole_run_with_lemke(sphere90):
    scene, ball = sphere90
    kw = dict(dt=paper.SPHERE["dt"], t_end=0.3)
    qp = sc.simulate(scene, crosscheck=False, **kw)
    lk = run(scene, ball.h_min, PEN_EXACT * ball.h_min, label="sphere v0=90 lemke",
             solver="lemke", **kw)
    assert {name for s in lk.solver for name in s.split("+")} <= {"lemke", "warm", ""}
    assert_same_run(qp, lk)


@pytest.mark.parametrize("dt,t_end", [(2e-8, 5e-5), (4e-5, 4e-4)], ids=["dt/100", "dt*20"])
@IMPACTS
def test_bars_at_extreme_steps(dt, t_end, impact):
    """The paper's bars (4 + 8 quads, paper dt = 2e-6 s) at 1/100 and 20x its step."""
    h = P["L1"] / 4
    res = run(paper.bar_scene(4), h, PEN_EXACT * h, BAR_E0, impact=impact, label=f"bars dt={dt}", dt=dt, t_end=t_end)
    assert res.stats["lcp_solves"] >= 1
    m = np.array([b.mass_total for b in paper.bar_scene(4).bodies])
    p = (m[None, :, None] * res.com_velocity).sum(axis=1)[:, 0]
    assert np.abs(p - m[0] * P["v0"]).max() <= 1e-9 * m[0] * P["v0"]


def _graded_bars():
    """Bar 1 (8 coarse quads) and bar 2 (15) with 8x finer quads within one coarse element of contact."""
    hc = P["L1"] / 8
    x1 = np.r_[np.linspace(0.0, P["L1"] - hc, 8), np.linspace(P["L1"] - hc, P["L1"], 9)[1:]]
    x2 = np.r_[np.linspace(P["L1"], P["L1"] + hc, 9), np.linspace(P["L1"] + hc, P["L1"] + P["L2"], 16)[1:]]
    ys = [0.0, P["height"]]
    b1 = sc.ElasticBody(graded_bar(x1, ys), STEEL, velocity=(P["v0"], 0.0), **BAR_KW)
    b2 = sc.ElasticBody(graded_bar(x2, ys), STEEL, **BAR_KW)
    return sc.Scene([b1, b2], [sc.Contact(b1, b2, "right", "left")]), hc, hc / 8


@pytest.mark.parametrize("fine_cfl", [
    8.0, 1.0], ids=["cfl-coarse", "cfl-fine"])
def test_mesh_refined_8x_at_the_contact(fine_cfl):
    """At CFL 1 on the fine elements this once broke at 38 us, in the zero-gap interval."""
    scene, hc, hf = _graded_bars()
    dt = fine_cfl * hf / STEEL.wave_speed
    res = run(scene, hf, PEN_EXACT * hf, BAR_E0, label=f"graded cfl_fine={fine_cfl}",
              dt=dt, t_end=1e-4)
    F = res.contact_force[:, 0]
    plateau = F[(res.force_time > 6e-6) & (res.force_time < 25e-6)].mean()
    assert plateau == pytest.approx(paper.bar_reference()[0], rel=0.02)


# -------------------------------------------------------------- contrast
def _pair(mat_a, mat_b, v=0.01, offset=0.0):
    a = sc.ElasticBody(bar(1.0, 1.0, 2, 2), mat_a, velocity=(v, 0.0))
    b = sc.ElasticBody(bar(1.0, 1.0, 2, 2, origin=(1.0, offset)), mat_b)
    return sc.Scene([a, b], [sc.Contact(a, b, "right", "left")]), 0.5 * a.mass_total * v * v


CONTRAST = {  # (E_a, rho_a, E_b, rho_b), dt from the slower / faster body's transit
    "soft->stiff": ((1.0, 1.0, 1e6, 1.0), "slow"),
    "stiff->soft": ((1e6, 1.0, 1.0, 1.0), "slow"),
    "heavy->light": ((1.0, 1e6, 1.0, 1.0), "fast"),
    "light->heavy": ((1.0, 1.0, 1.0, 1e6), "fast"),
}


@pytest.mark.parametrize("offset", [0.0, 0.5], ids=["aligned", "off-centre"])
@pytest.mark.parametrize("case", [
    "soft->stiff", "stiff->soft",
    "heavy->light", "light->heavy"])
@IMPACTS
def test_contrast(case, offset, impact):
    """E or rho differing by 1e6; the run covers two transits of the slow body (or 400 steps).

    Off-centre pairs turn: on the undeformed rows (the old default) redistribution showed
    their energy rise, +0.1-1.3 %, which the jumps' loss hid; the deformed rows keep it out."""
    (Ea, ra, Eb, rb), which = CONTRAST[case]
    scene, E0 = _pair(sc.Material(Ea, 0.3, ra), sc.Material(Eb, 0.3, rb), offset=offset)
    c = np.sqrt([Ea / ra, Eb / rb])
    T = 4.0 / (c.min() if which == "slow" else c.max())
    h = 0.5
    res = run(scene, h, None, E0, impact=impact, label=f"{case} offset={offset}", rot=ROT if offset else None,
              dt=T / 200, t_end=2 * T)
    assert res.stats["lcp_solves"] > 0


# ------------------------------------------- many contacts closing at once
@pytest.mark.parametrize("n,ny,vx", [(2, 2, 0.0), (8, 2, 0.3), (16, 4, 0.3)])
@IMPACTS
def test_flat_block_lands_flat_on_a_plane(n, ny, vx, impact):
    """All n + 1 bottom nodes close in the same step; with vx the frame may rotate."""
    blk = sc.ElasticBody(bar(1.0, 0.25, n, ny, origin=(0.0, 0.01)), SOFT, velocity=(vx, -1.0))
    scene = sc.Scene([blk], [sc.Contact(blk, FLOOR, surface_a="bottom")])
    h = 1.0 / n
    res = run(scene, h, PEN_EXACT * h, impact=impact, label=f"flat {n}x{ny} vx={vx}", dt=1e-3, t_end=0.2)
    assert res.com_velocity[-1, 0, 1] > 0.5                    # bounced
    assert np.abs(res.rotation).max() <= 1e-12                 # no torque from a flat landing


def test_flat_block_whole_run_with_lemke():
    blk = sc.ElasticBody(bar(1.0, 0.25, 8, 2, origin=(0.0, 0.01)), SOFT, velocity=(0.3, -1.0))
    scene = sc.Scene([blk], [sc.Contact(blk, FLOOR, surface_a="bottom")])
    qp = sc.simulate(scene, dt=1e-3, t_end=0.2)
    lk = run(scene, 1 / 8, PEN_EXACT / 8, label="flat lemke", dt=1e-3, t_end=0.2, solver="lemke")
    assert_same_run(qp, lk)


@pytest.mark.parametrize("n,shift", [(2, 0.0), (4, 0.0), (2, 0.185), (4, 0.092)])
@IMPACTS
def test_block_lands_flat_on_a_free_block(n, shift, impact):
    """Node-on-node (shift 0) or between nodes (shift: off-centre, rotation)."""
    top = sc.ElasticBody(bar(1.0, 0.25, n, 2, origin=(shift, 0.26)), SOFT, velocity=(0.0, -1.0))
    bot = sc.ElasticBody(bar(1.5, 0.25, n + 2, 2, origin=(-0.25, 0.0)), SOFT)
    scene = sc.Scene([top, bot], [sc.Contact(top, bot, "bottom", "top")])
    h, dt = 0.5 / n, 1e-3
    res = run(scene, h, None, 0.5 * top.mass_total, impact=impact, label=f"block on block n={n} shift={shift}",
              rot=ROT if shift else None, dt=dt, t_end=0.2)
    assert res.stats["lcp_solves"] > 0


@pytest.mark.parametrize("n,shift", [(2, 0.0), (4, 0.0), (2, 0.1)])
def test_two_pass_contact_redundant_constraints(n, shift):
    """Contacts a->b and b->a: coincident nodes give duplicated rows (degenerate LCP).

    Before bc6064a (closed set from G3 = 0) n = 4 failed: the P-LCP's active set is not
    unique on duplicated rows (Lemke: a vertex with z = w = 0 on one copy; OSQP, then the
    default QP backend: a split), the closed set followed round-off and QP and Lemke impulses
    differed (crosscheck 1.25, whole-run energy 7%).
    """
    top = sc.ElasticBody(bar(0.5, 0.25, n, 2, origin=(shift, 0.25)), SOFT, velocity=(0.0, -1.0))
    bot = sc.ElasticBody(bar(0.5, 0.25, n, 2), SOFT, supports={"bottom": "xy"})
    # Two contacts a->b and b->a, on the undeformed rows: on the deformed ones the two
    # passes' rows are nearly, not exactly, parallel (the nodes drift apart by the strain)
    # and the LCP is ill-conditioned (cross-check 4e-6): checking both ways, keep one
    # geometry of exact duplicates, or use one Contact
    scene = sc.Scene([top, bot], [sc.Contact(top, bot, "bottom", "top", geometry="undeformed"),
                                  sc.Contact(bot, top, "top", "bottom", geometry="undeformed")])
    h, dt = 0.5 / n, 1e-3
    E0, rot = 0.5 * top.mass_total, ROT if shift else None
    qp = run(scene, h, None, E0, label=f"two-pass n={n} shift={shift}", rot=rot, dt=dt, t_end=0.1)
    lk = run(scene, h, None, E0, label=f"two-pass n={n} lemke", rot=rot, dt=dt, t_end=0.1,
             solver="lemke")
    assert_same_run(qp, lk)


# ---------------------------------------------- contacts that keep changing
@pytest.mark.parametrize("n", [2, 4])
def test_grazing_block_slides_along_a_plane(n):
    """Tangential speed 2, normal speed 1e-3: a grazing touch, then the block leaves."""
    blk = sc.ElasticBody(bar(0.2, 0.1, n, 2), SOFT, velocity=(2.0, -1e-3))
    scene = sc.Scene([blk], [sc.Contact(blk, FLOOR, surface_a="bottom")])
    h = 0.2 / n
    run(scene, h, PEN_EXACT * h, 0.5 * blk.mass_total * 4.0, label=f"graze plane n={n}",
        dt=1e-3, t_end=0.5)


def test_block_slides_along_a_plane_under_gravity():
    blk = sc.ElasticBody(bar(0.2, 0.1, 2, 2), SOFT, velocity=(2.0, 0.0))
    scene = sc.Scene([blk], [sc.Contact(blk, FLOOR, surface_a="bottom")], gravity=G)
    res = run(scene, 0.1, PEN_EXACT * 0.1, 0.5 * blk.mass_total * 4.0, label="slide plane gravity",
              dt=1e-3, t_end=0.5)
    assert res.stats["lcp_solves"] == res.stats["steps"]
    assert res.com_velocity[-1, 0, 0] == pytest.approx(2.0, rel=1e-9)     # frictionless


@pytest.mark.parametrize("gravity", [None, G], ids=["graze", "gravity"])
def test_block_slides_along_another_body(gravity):
    """Check points cross the target's (deforming) nodes every ~100 steps."""
    n = 3 if gravity is None else 2
    top = sc.ElasticBody(bar(0.2, 0.1, n, 2, origin=(0.0, 0.1)), SOFT,
                         velocity=(1.0, -1e-3 if gravity is None else 0.0))
    bot = sc.ElasticBody(bar(1.5, 0.1, 13, 1, origin=(-0.05, 0.0)), SOFT, supports={"bottom": "xy"})
    scene = sc.Scene([top, bot], [sc.Contact(top, bot, "bottom", "top")], gravity=gravity)
    dt = 1e-3
    # crossing a kink of the deformed target costs O(v dt x kink)
    res = run(scene, 0.2 / n / 2, None, 0.5 * top.mass_total, label=f"slide body gravity={gravity}",
              rot=ROT, dt=dt, t_end=1.0)
    assert res.com_position[-1, 0, 0] > 0.9 + res.com_position[0, 0, 0]


@IMPACTS
def test_chatter_stiff_block_bouncing_under_gravity(impact):
    """A small stiff block tossed up 1 cm/s: the contact opens and closes again and again."""
    mat = sc.Material(E=1e6, nu=0.3, rho=1.0)
    blk = sc.ElasticBody(bar(0.01, 0.01, 2, 2), mat, velocity=(0.0, 0.01))
    scene = sc.Scene([blk], [sc.Contact(blk, FLOOR, surface_a="bottom")], gravity=G)
    res = run(scene, 0.005, PEN_EXACT * 0.005, blk.mass_total * 9.81 * 0.01, impact=impact, label="chatter",
              dt=1e-4, t_end=0.05)
    assert closings(res) >= 5


@pytest.mark.parametrize("n,gap", [(10, 5e-3), (6, 2e-3)])
@IMPACTS
def test_vibrating_cantilever_tip_hits_a_wall(n, gap, impact):
    """A cantilever swinging down onto a plane ``gap`` below it, once per period."""
    beam = sc.ElasticBody(bar(1.0, 0.1, n, 1), SOFT, supports={"left": "xy"}, velocity=(0.0, -0.1))
    wall = sc.RigidPlane(point=(0.0, -gap), normal=(0.0, 1.0))
    scene = sc.Scene([beam], [sc.Contact(beam, wall, surface_a="bottom")])
    res = run(scene, 1.0 / n, PEN_EXACT / n, impact=impact, label=f"cantilever n={n}", dt=5e-3, t_end=3.0)
    assert closings(res) >= 5


@pytest.mark.parametrize("n1,cfl", [
    (8, 0.1), (8, 0.5), (16, 0.25)])
@IMPACTS
def test_bars_zero_force_zero_gap_interval(n1, cfl, impact):
    """After 2 L1/c the bars separate with zero gap and zero force: run through it to 3x."""
    F_exact, T_exact = paper.bar_reference()
    h = P["L1"] / n1
    res = run(paper.bar_scene(n1), h, PEN_EXACT * h, BAR_E0, impact=impact, label=f"bars n1={n1} cfl={cfl}",
              dt=paper.cfl_dt(n1, cfl), t_end=3 * T_exact)
    assert res.com_velocity[-1, 1, 0] > 0.9 * P["v0"] / 2         # bar 2 carries the momentum on


# ----------------------------------------------------------------- long runs
# the long runs use Lemke for all 10^4 steps and check the first 10^3 (2 10^3) against the
# default QP backend (daqp), cross-checked.
def test_resting_block_for_10k_steps():
    """A 2x2 block resting on a plane under gravity (exactly touching at t = 0)."""
    blk = sc.ElasticBody(bar(0.1, 0.1, 2, 2), SOFT, model="plane_strain")
    scene = sc.Scene([blk], [sc.Contact(blk, FLOOR, surface_a="bottom")], gravity=G)
    E = blk.mass_total * 9.81 * 0.1
    res = run(scene, 0.05, None, E, label="rest 1e4 lemke", dt=1e-3, t_end=10.0, solver="lemke")
    qp = run(scene, 0.05, None, E, label="rest 1e3 daqp", dt=1e-3, t_end=1.0)
    assert_same_run(qp, res, steps=1000, energy_scale=E)
    assert res.stats["steps"] == 10_000 and res.stats["lcp_solves"] == 10_000
    # static sag of the COM: tiny and steady
    assert abs(res.com_position[-1, 0, 1] - 0.05) <= 1e-4


def test_ball_bouncing_for_10k_steps():
    """The paper-mesh ball dropped 5% of R under gravity: ~40 bounces in 10^4 steps (Lemke)."""
    R, drop = 1.0, 0.05
    ball = sc.ElasticBody(meshes.half_disk_paper(R), sc.Material(E=1e5, nu=0.3, rho=1.0),
                          model="axisymmetric")
    floor = sc.RigidPlane(point=(0.0, -R - drop), normal=(0.0, 1.0))
    scene = sc.Scene([ball], [sc.Contact(ball, floor, surface_a="surface")], gravity=G)
    E = ball.mass_total * 9.81 * drop
    res = run(scene, ball.h_min, None, E, label="ball 1e4 lemke", dt=1e-3, t_end=10.0, solver="lemke")
    qp = run(scene, ball.h_min, None, E, label="ball 2e3 daqp", dt=1e-3, t_end=2.0)
    assert_same_run(qp, res, steps=2000, energy_scale=E)
    assert closings(res) >= 20


# -------------------------------------------------------------- three bars
@pytest.mark.parametrize("n,cfl", [(4, 1.0), (8, 0.3)])
@IMPACTS
def test_three_bars_in_a_row(n, cfl, impact):
    """Bar 1 hits bars 2 + 3 at rest and exactly touching (n = 8 once cycled at step 99)."""
    # exact (1D): bar 3 leaves at v0, bars 1 and 2 at rest. With redistribution at n = 4,
    # 4 of the middle bar's 10 nodes are massless and bar 3 leaves at 0.899 v0 (jumps:
    # above 0.9): a loosened bound, reported (docs/study.md: coarse meshes)
    share = 0.85 if (impact == "redistribution" and n == 4) else 0.9
    L = P["L1"]
    bars = [sc.ElasticBody(bar(L, P["height"], n, origin=(i * L, 0.0)), STEEL,
                           velocity=(P["v0"] if i == 0 else 0.0, 0.0), **BAR_KW) for i in range(3)]
    scene = sc.Scene(bars, [sc.Contact(bars[0], bars[1], "right", "left"),
                            sc.Contact(bars[1], bars[2], "right", "left")])
    c = STEEL.wave_speed
    h = L / n
    res = run(scene, h, PEN_EXACT * h, BAR_E0, impact=impact, label=f"three bars n={n}", dt=cfl * h / c,
              t_end=8 * L / c)
    assert res.com_velocity[-1, 2, 0] > share * P["v0"]            # the last bar carries it away
    masses = np.array([b.mass_total for b in bars])
    p = masses @ res.com_velocity[:, :, 0].T
    assert np.abs(p - p[0]).max() <= 1e-10 * abs(p[0])             # no obstacle: momentum exact


# ------------------------------------------------------- awkward geometry
@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_tilted_block_hits_corner_first(dt):
    m = lifted(rotated(bar(0.1, 0.1, 2, 2), np.pi / 6, (0.05, 0.05)), 1e-3)
    blk = sc.ElasticBody(m, SOFT, velocity=(0.5, -1.0))
    scene = sc.Scene([blk], [sc.Contact(blk, FLOOR)])          # every boundary node checks
    res = run(scene, 0.05, None, 0.5 * blk.mass_total * 1.25, label=f"corner dt={dt}", rot=ROT,
              dt=dt, t_end=0.2)
    assert abs(res.angular_velocity[-1, 0]) > 1.0               # the corner impact spins it


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_spinning_block_lands_on_a_corner(dt):
    blk = sc.ElasticBody(bar(0.1, 0.1, 2, 2, origin=(0.0, 0.03)), SOFT, velocity=(0.0, -1.0),
                         angular_velocity=10.0)
    scene = sc.Scene([blk], [sc.Contact(blk, FLOOR)])
    E0 = 0.5 * blk.mass_total * (1.0 + 100.0 * 0.1**2 / 6)
    run(scene, 0.05, None, E0, label=f"spinning dt={dt}", rot=ROT, dt=dt, t_end=0.2)


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_block_corner_hits_another_blocks_face_node(dt):
    """A's corner lands exactly on a node of B's top; both contact directions are checked."""
    A = sc.ElasticBody(lifted(rotated(bar(0.1, 0.1, 2, 2, origin=(0.05, 0.0)), np.pi / 4,
                                      (0.1, 0.05)), 0.1 + 1e-3), SOFT, velocity=(0.0, -1.0))
    B = sc.ElasticBody(bar(0.3, 0.1, 6, 2, origin=(-0.05, 0.0)), SOFT)
    scene = sc.Scene([A, B], [sc.Contact(A, B, None, "top"), sc.Contact(B, A, "top", None)])
    # a check point facing a convex corner sees one side's half-plane only
    run(scene, 0.05, None, 0.5 * A.mass_total, label=f"corner on face dt={dt}", rot=ROT,
        dt=dt, t_end=0.2)


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_block_face_lands_on_another_blocks_corner(dt):
    Bm = rotated(bar(0.1, 0.1, 2, 2), np.pi / 4, (0.05, 0.05))
    B = sc.ElasticBody(Bm, SOFT)
    A = sc.ElasticBody(bar(0.2, 0.05, 4, 1, origin=(-0.03, Bm.p[1].max() + 1e-3)), SOFT,
                       velocity=(0.0, -1.0))
    scene = sc.Scene([A, B], [sc.Contact(B, A, None, "bottom"), sc.Contact(A, B, "bottom", None)])
    res = run(scene, 0.025, None, 0.5 * A.mass_total, label=f"face on corner dt={dt}", rot=ROT,
              dt=dt, t_end=0.2)
    assert abs(res.angular_velocity[-1, 0]) > 1.0               # off-centre: A tips over


@pytest.mark.parametrize("gap", [1e-12, 0.0, -1e-12], ids=["gap", "touching", "overlap"])
@pytest.mark.parametrize("n1", [4, 16])
def test_bars_initial_gap_relative_1e_12(gap, n1):
    """Bar 2 placed 1e-12 L1 away from, exactly at, or 1e-12 L1 into bar 1."""
    L1 = P["L1"]
    b1 = sc.ElasticBody(bar(L1, P["height"], n1), STEEL, velocity=(P["v0"], 0.0), **BAR_KW)
    b2 = sc.ElasticBody(bar(P["L2"], P["height"], 2 * n1, origin=(L1 * (1 + gap), 0.0)), STEEL, **BAR_KW)
    scene = sc.Scene([b1, b2], [sc.Contact(b1, b2, "right", "left")])
    h = L1 / n1
    # a round-off overlap at t = 0 may stay, but must not grow
    pen = PEN_EXACT * h + max(-gap, 0.0) * L1 * (1 + 1e-6)
    res = run(scene, h, pen, BAR_E0, label=f"bars gap={gap} n1={n1}", dt=paper.cfl_dt(n1), t_end=paper.whole_steps(1e-4, paper.cfl_dt(n1)))
    ref = sc.simulate(paper.bar_scene(n1), dt=paper.cfl_dt(n1), t_end=paper.whole_steps(1e-4, paper.cfl_dt(n1)))
    F, Fr = res.contact_force[:, 0], ref.contact_force[:, 0]
    # 1e-12 L1 = 8e-14 m times the bar stiffness E A / h ~ 2e9 N/m: ~1e-5 of the force
    assert np.abs(F - Fr).max() <= 1e-4 * Fr.max()


@pytest.mark.parametrize("gap", [1e-12, 0.0, -1e-12], ids=["gap", "touching", "overlap"])
@pytest.mark.parametrize("vy", [0.0, -0.1], ids=["rest", "tap"])
def test_block_on_plane_initial_gap_relative_1e_12(gap, vy):
    """A block under gravity starting 1e-12 L above, on, or into the plane; sliding sideways."""
    L = 0.1
    blk = sc.ElasticBody(bar(L, L, 2, 2, origin=(0.0, gap * L)), SOFT, velocity=(0.05, vy))
    scene = sc.Scene([blk], [sc.Contact(blk, FLOOR, surface_a="bottom")], gravity=G)
    h = L / 2
    pen = PEN_EXACT * h + max(-gap, 0.0) * L * (1 + 1e-6)
    run(scene, h, pen, blk.mass_total * 9.81 * L, label=f"block gap={gap} vy={vy}",
        dt=1e-3, t_end=0.3)


# --------------------------------------------------------------------- units
def _scene_bars(L=1.0, E=1.0):
    mat = sc.Material(E=P["E"] * E, nu=0.0, rho=P["rho"])
    kw = dict(model="plane_stress", thickness=P["thickness"] * L)
    b1 = sc.ElasticBody(bar(P["L1"] * L, P["height"] * L, 8), mat, velocity=(P["v0"] * np.sqrt(E), 0.0), **kw)
    b2 = sc.ElasticBody(bar(P["L2"] * L, P["height"] * L, 16, origin=(P["L1"] * L, 0.0)), mat, **kw)
    return sc.Scene([b1, b2], [sc.Contact(b1, b2, "right", "left")])


def _scene_blocks(L=1.0, E=1.0):
    """Off-centre block on a free block: rotation, two frames, between-node contact."""
    mat = sc.Material(E=1e4 * E, nu=0.3, rho=1.0)
    v = np.sqrt(E)
    top = sc.ElasticBody(bar(1.0 * L, 0.25 * L, 2, 2, origin=(0.185 * L, 0.26 * L)), mat,
                         model="plane_stress", thickness=0.1 * L, velocity=(0.0, -v))
    bot = sc.ElasticBody(bar(1.5 * L, 0.25 * L, 4, 2, origin=(-0.25 * L, 0.0)), mat,
                         model="plane_stress", thickness=0.1 * L)
    return sc.Scene([top, bot], [sc.Contact(top, bot, "bottom", "top")])


def _scene_sphere(L=1.0, E=1.0):
    p = dict(paper.SPHERE, E=paper.SPHERE["E"] * E, R=paper.SPHERE["R"] * L)
    return paper.sphere_scene(meshes.half_disk_paper(p["R"]), 3.0 * np.sqrt(E), p)


UNIT_SCENES = {"bars": (_scene_bars, paper.cfl_dt(8), 1e-4, P["L1"] / 8),
               "blocks": (_scene_blocks, 1e-3, 0.2, 0.125),
               "sphere": (_scene_sphere, paper.SPHERE["dt"], 0.2, 0.5)}


SCALES = {"1e6": (1e6, 1e-8), "2^20": (2.0**20, 1e-12)}


@pytest.mark.parametrize("name,kind,scale", [
    (name, kind, scale) for name in UNIT_SCENES for kind in ("length", "modulus")
    for scale in (SCALES if name != "sphere" else ["1e6"])])
def test_rescaled_units_scale_exactly(name, kind, scale):
    """Lengths x s (times x s, forces x s^2, energies x s^3) or moduli x s (wave speed and
    velocities x sqrt(s), times / sqrt(s), forces and energies x s).

    With s = 2^20 every scaled number is exact in binary and the runs must agree to round-off
    (1e-12). With s = 1e6 the coordinates are rounded differently (1e-16 of a node position
    far from the origin, against displacements of 1e-7 of it per step): forces differ by up to
    1.3e-9 (the bars), so the tolerance is 1e-8 rather than 1e-9.
    """
    make, dt, t_end, h = UNIT_SCENES[name]
    s, rtol = SCALES[scale]
    base_scene = make()
    t_end = paper.whole_steps(t_end, dt)
    base = sc.simulate(base_scene, dt=dt, t_end=t_end, crosscheck=True)
    if kind == "length":
        scene, tsc, xsc = make(L=s), s, s
        fsc = s**2                             # stress x area (thickness, or 2 pi r, scales too)
    else:
        scene, tsc, xsc, fsc = make(E=s), 1 / np.sqrt(s), 1.0, s
    res = sc.simulate(scene, dt=dt * tsc, t_end=t_end * tsc, crosscheck=True)
    check(base, h, label=f"units {name} base", rot=ROT)
    check(res, h * xsc, label=f"units {name} {kind}", rot=ROT)
    assert res.t.shape == base.t.shape
    assert np.abs(res.t - tsc * base.t).max() <= 1e-12 * tsc * base.t[-1]
    assert res.stats["lcp_solves"] == base.stats["lcp_solves"]
    np.testing.assert_array_equal(res.contact_force > 0, base.contact_force > 0)   # same on/off steps

    def same(a, b, floor=0.0):
        err = np.abs(a - b).max()
        assert err <= rtol * np.abs(b).max() + floor, err / max(np.abs(b).max(), 1e-300)

    same(res.contact_force, fsc * base.contact_force)
    # impulses relative to the force scale times dt (round-off impulses of 1e-20 N s exist)
    same(res.impulse, fsc * tsc * base.impulse, rtol * fsc * np.abs(base.contact_force).max() * dt * tsc)
    same(res.com_position, xsc * base.com_position)
    vsc = xsc / tsc
    same(res.com_velocity, vsc * base.com_velocity)
    same(res.rotation, base.rotation, 1e-12)
    # penetrations: exact up to a round-off floor of 1e-12 h
    same(res.penetration, xsc * base.penetration, 1e-12 * h * xsc)
    esc = fsc * xsc
    same(res.energy["total"], esc * base.energy["total"])


# ======================================================================= 3D
# The same invariants (``check``) on 3D scenes (issue 15), each with its own reference:
# the momentum balance with the plane's impulse, rigid-body impact theory, a mirror
# symmetry, the angular momentum about the contact within a first-order bound, and the
# rescaled run. Frictionless: a plane normal to z takes no x or y momentum.
FLOOR3 = sc.RigidPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0))
EZ = np.array([0.0, 0.0, 1.0])


def box3(side, n, origin=(0.0, 0.0, 0.0), kind=skfem.MeshHex):
    """A cube ``origin + [0, side]^3`` with ``n`` elements per side (hex or tet), face
    ``bottom`` named."""
    mesh = kind.init_tensor(*(o + np.linspace(0.0, side, n + 1) for o in origin))
    return mesh.with_boundaries({"bottom": lambda x: x[2] < origin[2] + 1e-9 * side})


def turned3(mesh, theta, gap=0.0):
    """``mesh`` turned by the rotation vector ``theta`` about its centroid, then lifted so
    that its lowest node sits at ``z = gap`` (boundaries are dropped: contact on all)."""
    from skfem_contact.dynamics.rotation import expm_so3
    c = mesh.p.mean(axis=1, keepdims=True)
    p = c + expm_so3(np.asarray(theta, float)) @ (mesh.p - c)
    p[2] += gap - p[2].min()
    return type(mesh)(p, mesh.t)


def ball3(radius, centre, refine=1, mirror=False):
    """``MeshTet.init_ball(refine)`` scaled to ``radius`` at ``centre``; ``mirror``: reflected
    through the plane z = centre_z (the element orientation kept)."""
    m = skfem.MeshTet.init_ball(refine)
    p, t = radius * m.p, m.t
    if mirror:
        p, t = p * np.array([[1.0], [1.0], [-1.0]]), t[[1, 0, 2, 3]]
    return skfem.MeshTet(p + np.asarray(centre, float)[:, None], np.ascontiguousarray(t))


def plane_impulse(res):
    """(n+1, n_contacts) N s: each contact's impulse over each step, ``dt sum P + sum S``."""
    return res.info["dt"] * res.contact_force + res.impulse


def check_momentum_against_the_plane(res, normal=EZ):
    """A free scene whose only external force is a frictionless plane's: the momentum
    changes by the plane's impulse along its normal, step by step, and not at all across."""
    p = res.momentum.sum(axis=1)
    expected = p[0] + np.outer(np.cumsum(plane_impulse(res).sum(axis=1)), normal)
    scale = np.abs(p).max()
    err = np.abs(p - expected).max()
    assert err <= 1e-10 * scale, err / scale
    return err / scale


def contact_drift(res, contact=0):
    """m: the farthest any check point that carried a force of ``contact`` has moved from
    where it was at t = 0 (from the node positions in ``res.fields``, every step)."""
    c = res.scene.contacts[contact]
    body = res.scene.index(c.a)
    drift = 0.0
    for f in res.fields:
        rows = f["contact"][contact]
        loaded = np.asarray(rows["vertices"])[np.asarray(rows["P"]) > 0.0]
        if loaded.size:
            drift = max(drift, float(np.linalg.norm(f["displacement"][body][:, loaded], axis=0).max()))
    return drift


def angular_momentum_about(res, point):
    """(n+1, 3) kg m^2/s: the scene's angular momentum about a fixed ``point``."""
    L = res.angular_momentum.sum(axis=1)
    return L - np.cross(point, res.momentum.sum(axis=1))


# ------------------------------------------------------- a cube landing flat
@pytest.mark.parametrize("kind,n", [(skfem.MeshHex, 2), (skfem.MeshHex, 3), (skfem.MeshTet, 2)],
                         ids=["hex2", "hex3", "tet2"])
def test_3d_cube_lands_flat_on_a_plane(kind, n):
    """Every bottom node ((n + 1)^2, redundant rows) closes in one step, the cube sliding
    sideways: the momentum balance with the plane's impulse to round-off.

    The hex cube, symmetric about its COM, does not turn. The tet cube does (dropped
    straight, ``|omega| size`` came to 3.6 % of the impact speed at 2 elements per side): ``MeshTet.init_tensor`` splits every hex
    the same way, so the mesh has no mirror symmetry and the bottom nodes' impulses do
    not act through the COM; a discretisation effect, 6.6, 5.3 and 3.0 % at 3, 4 and 6
    elements per side (about first order in h), not asserted here."""
    side = 0.1
    cube = sc.ElasticBody(box3(side, n, (0.0, 0.0, 1e-3), kind), SOFT, velocity=(0.3, -0.2, -1.0))
    scene = sc.Scene([cube], [sc.Contact(cube, FLOOR3, surface_a="bottom")])
    h = side / n
    res = run(scene, h, PEN_EXACT * h, label=f"3D flat {kind.__name__} n={n}", dt=1e-3, t_end=0.1)
    check_momentum_against_the_plane(res)
    assert res.com_velocity[-1, 0, 2] > 0.5                    # bounced
    assert np.abs(res.com_velocity[:, 0, :2] - [0.3, -0.2]).max() <= 1e-12   # frictionless
    if kind is skfem.MeshHex:
        assert np.abs(res.angular_velocity).max() <= 1e-9       # no torque from a flat landing


def test_3d_flat_cube_whole_run_with_lemke():
    cube = sc.ElasticBody(box3(0.1, 2, (0.0, 0.0, 1e-3)), SOFT, velocity=(0.3, -0.2, -1.0))
    scene = sc.Scene([cube], [sc.Contact(cube, FLOOR3, surface_a="bottom")])
    qp = sc.simulate(scene, dt=1e-3, t_end=0.1)
    lk = run(scene, 0.05, PEN_EXACT * 0.05, label="3D flat lemke", dt=1e-3, t_end=0.1, solver="lemke")
    assert_same_run(qp, lk)


# --------------------------------------------------- on an edge, on a vertex
TILTS = {"edge": (0.0, np.radians(25.0), 0.0), "vertex": (np.radians(20.0), np.radians(30.0), 0.0)}


def test_3d_rigid_cube_landing_on_a_vertex_jumps_as_impact_theory_says():
    """Frictionless plastic impact at one point: ``(v + J n / m + omega' x r) . n = 0``,
    ``omega' = I^-1 (r x J n)``; then the vertex lifts off (the jump's velocities stay)."""
    mesh = turned3(box3(1.0, 1), TILTS["vertex"])
    low = int(np.argmin(mesh.p[2]))
    assert np.sum(np.isclose(mesh.p[2], mesh.p[2, low])) == 1
    v0 = np.array([0.2, -0.1, -1.0])
    body = sc.RigidBody(mesh, density=1000.0, velocity=tuple(v0))
    res = run(sc.Scene([body], [sc.Contact(body, FLOOR3)]), 1.0, None, label="3D rigid vertex",
              dt=1e-4, t_end=5e-4)
    m, Iinv, r = body.mass_total, np.linalg.inv(body.inertia), mesh.p[:, low] - body.com
    J = -v0[2] / (1.0 / m + np.cross(Iinv @ np.cross(r, EZ), r)[2])
    v, w = v0 + J * EZ / m, Iinv @ np.cross(r, J * EZ)
    assert np.allclose(res.com_velocity[1:, 0], v, rtol=0.0, atol=1e-9)
    assert np.allclose(res.angular_velocity[1:, 0], w, rtol=0.0, atol=1e-9 * np.abs(w).max())
    assert np.abs(res.impulse.sum() - J) <= 1e-9 * J
    check_momentum_against_the_plane(res)


@pytest.mark.parametrize("where", ["edge", "vertex"])
@pytest.mark.parametrize("kind", [skfem.MeshHex, skfem.MeshTet], ids=["hex", "tet"])
def test_3d_elastic_cube_lands_on_an_edge_or_a_vertex(where, kind):
    """The elastic cube (2 elements per side) dropped on an edge or a vertex spins up.

    The plane pushes along z at the loaded check points only, which start on the edge (a
    line ``Q + s e``) or at the vertex ``Q``: the angular momentum about ``Q`` (about the
    edge's axis, ``e``-component) moves only by the lever those points gain as they move,
    ``|dL| <= I * drift`` (``I`` the plane's total impulse, ``drift`` the farthest a loaded
    check point moved, both measured). The momentum balance with the plane's impulse holds
    to round-off."""
    side, n = 0.1, 2
    mesh = turned3(box3(side, n, kind=kind), TILTS[where], gap=1e-4)
    low = np.flatnonzero(mesh.p[2] < mesh.p[2].min() + 1e-9 * side)
    assert low.size == (n + 1 if where == "edge" else 1)
    cube = sc.ElasticBody(mesh, SOFT, velocity=(0.0, 0.0, -1.0))
    scene = sc.Scene([cube], [sc.Contact(cube, FLOOR3)])
    dt = 1e-3
    res = run(scene, side / n, None, label=f"3D {where} {kind.__name__}", rot=ROT, dt=dt, t_end=0.03,
              fields_every=1)
    check_momentum_against_the_plane(res)
    spin = np.linalg.norm(res.angular_velocity[-1, 0])
    assert spin > 1.0                                            # the impact spins it
    Q = mesh.p[:, low].mean(axis=1)
    dL = angular_momentum_about(res, Q) - angular_momentum_about(res, Q)[0]
    if where == "edge":
        e = mesh.p[:, low[-1]] - mesh.p[:, low[0]]
        dL = dL @ (e / np.linalg.norm(e))
    bound = plane_impulse(res).sum() * contact_drift(res)
    err = np.abs(dL).max()
    print(f"[3D {where}] |dL| = {err:.3g}, bound I * drift = {bound:.3g} ({err / bound:.3g}), spin {spin:.3g}")
    assert err <= bound


# ---------------------------------------------------------- a ball on a ball
def _balls(offset=0.0, refine=1, v=1.0, R=0.05, pairing="default"):
    """Two elastic tetrahedral balls of radius ``R`` meeting head-on at ``v`` each, ``b`` the
    mirror of ``a`` through z = 0; ``offset`` (of R) shifts ``b`` along x. ``pairing``:
    the default ``Contact(a, b)`` (two passes) or the explicit pair of one-pass contacts."""
    gap = 1e-4 * R
    a = sc.ElasticBody(ball3(R, (0.0, 0.0, R + gap), refine), SOFT, velocity=(0.0, 0.0, -v), name="a")
    b = sc.ElasticBody(ball3(R, (offset * R, 0.0, -R - gap), refine, mirror=True), SOFT,
                       velocity=(0.0, 0.0, v), name="b")
    contacts = [sc.Contact(a, b)] if pairing == "default" else \
        [sc.Contact(a, b, passes=1), sc.Contact(b, a, passes=1)]
    return sc.Scene([a, b], contacts), a, b


BALL_DT = 1e-3


@pytest.mark.parametrize("pairing", ["pair", "default"])
def test_3d_ball_on_a_ball_head_on_is_symmetric(pairing):
    """Mirror images (through z = 0) meeting head-on, pole node on pole node: the motion is
    the mirror's, so with the momentum kept nothing moves sideways (the mirror keeps x and
    y, the momentum flips them) and neither spins about z; the energy never rises.

    Found here: the default two-pass ``Contact(a, b)`` dropped the second pass's pole row
    as a node-on-node duplicate of the first's, and the one row left faced one triangle
    of the other pole's fan (``init_ball``'s fans are not symmetric), so it pushed
    sideways: the balls slid apart at 0.17 of their speed (0.33 at dt / 4) and rebounded
    at 0.52 instead of 0.97. The row kept is now posed along both passes' normals
    (``facets.symmetric_node_on_node``), and the default is the mirror's as the
    explicit pair of one-pass contacts is."""
    scene, a, b = _balls(pairing=pairing)
    h = min(a.h_min, b.h_min)
    res = run(scene, h, None, label=f"3D balls head-on {pairing}", rot=ROT, dt=BALL_DT, t_end=0.06)
    assert res.stats["lcp_solves"] > 0
    v = res.com_velocity
    p = res.momentum.sum(axis=1)
    assert np.abs(p).max() <= 1e-12 * a.mass_total
    mirror = np.abs(v[:, 0, 2] + v[:, 1, 2]).max()
    side = np.abs(v[:, :, :2]).max()
    print(f"[3D balls head-on {pairing}] mirror {mirror:.3g}, sideways {side:.3g}, "
          f"rebound {v[-1, 0, 2]:.3g}")
    assert mirror <= 1e-12 and side <= 1e-9
    # a spin vector mirrors to (-wx, -wy, wz): with the angular momentum kept, wz = 0, and
    # the coarse poles' fans may turn the balls about opposite horizontal axes
    w = res.angular_velocity
    assert np.abs(w[:, 1] - w[:, 0] * [-1.0, -1.0, 1.0]).max() * a.radius <= 1e-9
    assert np.abs(w[:, :, 2]).max() * a.radius <= 1e-9
    assert v[-1, 0, 2] > 0.9                                       # they bounced apart


def test_a_node_on_node_row_is_posed_along_both_passes_normals():
    """The mirror balls placed pole into pole by 1e-11 R (each foot on the other pole to
    1e-9 in its weights, as a run's steps find them): the second pass's pole row is
    dropped, and the first's is posed along ``n_1 - n_2``, the axis (each pass's own
    normal is a fan triangle's, tilted by 30 degrees); its gap is the poles' distance
    along it, its body-frame normals the global one (frames unturned); every other row
    is the first pass's own."""
    from skfem_contact.model import facets
    from skfem_contact.model.contact import both_passes, elastic_rows
    scene, a, b = _balls()
    c, back = scene.contacts[0], scene.second_passes[0]
    touch = np.array([0.0, 0.0, (1e-4 + 1e-11) * a.radius])     # _balls' gap, closed
    pa, pb = (a.com - touch, np.eye(3)), (b.com + touch, np.eye(3))
    first, raw = elastic_rows(c, pa, pb, measures="feet"), elastic_rows(back, pb, pa)
    i, j = facets.node_on_node_pairs(first, raw)
    assert i.size == 1
    tilt = np.hypot(*first.normal[i[0], :2])
    assert tilt > 1e-3                          # the pass's own normal is off the axis
    kept, second = both_passes(first, raw)
    assert second.size < raw.size and not np.isin(raw.check[j], second.check).any()
    n = kept.normal[i[0]]
    assert np.abs(n - [0.0, 0.0, 1.0]).max() <= 1e-15
    P = a.mesh.p[:, c.check_vertices[first.check[i[0]]]] - touch
    Q = b.mesh.p[:, back.check_vertices[raw.check[j[0]]]] + touch
    assert abs(kept.G0[i[0]] - (Q - P) @ n) <= 1e-15 * a.radius      # (Q - P) . n = 2e-11 R
    for body, nodes, w, nb, lever in kept.entries:
        assert np.abs(nb[i[0]] - n).max() <= 1e-15
    rest = np.arange(first.size) != i[0]
    assert np.array_equal(kept.G0[rest], first.G0[rest])
    assert np.array_equal(kept.normal[rest], first.normal[rest])


def test_3d_ball_on_a_ball_off_centre_keeps_angular_momentum_to_first_order():
    """Off-centre by R / 2: the linear momentum to round-off; each force pair acts on one
    line (a check point and its foot), so the angular momentum moves only as the levers
    turn within a step, ``|dL| <= I r_max |omega|_max dt`` (as in test_contact3d)."""
    scene, a, b = _balls(offset=0.5)
    h = min(a.h_min, b.h_min)
    res = run(scene, h, None, label="3D balls off-centre", rot=ROT, dt=BALL_DT, t_end=0.06)
    p, L = res.momentum.sum(axis=1), res.angular_momentum.sum(axis=1)
    assert np.abs(p - p[0]).max() <= 1e-10 * a.mass_total
    spin = np.linalg.norm(res.angular_velocity, axis=2).max()
    bound = plane_impulse(res).sum() * a.radius * spin * BALL_DT
    err = np.linalg.norm(L - L[0], axis=1).max()
    print(f"[3D balls off-centre] |dL| = {err:.3g}, bound {bound:.3g} ({err / bound:.3g}), spin {spin:.3g}")
    assert spin > 1.0 and err <= bound


# ------------------------------------------------------------ a tumbling body
@pytest.mark.parametrize("kind", [skfem.MeshHex, skfem.MeshTet], ids=["hex", "tet"])
def test_3d_tumbling_cube_hits_a_plane(kind):
    """An elastic cube spinning fast about a tilted axis (its corners at 2x the COM speed)
    flying down onto the plane: contacts open and close at every corner that comes round."""
    side = 0.1
    mesh = turned3(box3(side, 2, kind=kind), (0.5, 0.3, 0.1), gap=2e-3)
    w = 40.0 * np.array([1.0, -2.0, 1.0]) / np.sqrt(6.0)
    cube = sc.ElasticBody(mesh, SOFT, velocity=(0.5, 0.2, -1.0), angular_velocity=tuple(w))
    scene = sc.Scene([cube], [sc.Contact(cube, FLOOR3)])
    res = run(scene, side / 2, None, label=f"3D tumbling {kind.__name__}", rot=ROT, dt=5e-4, t_end=0.05)
    check_momentum_against_the_plane(res)
    assert closings(res) >= 1 and res.stats["lcp_solves"] > 5


# ------------------------------------------------------- a step past the CFL
def test_3d_cube_lands_at_cfl_above_5():
    """The flat tet landing at CFL 8 (dt = 8 h / c): stable, the balance exact."""
    side, n = 0.1, 2
    cube = sc.ElasticBody(box3(side, n, (0.0, 0.0, 1e-3), skfem.MeshTet), SOFT,
                          velocity=(0.3, -0.2, -1.0))
    scene = sc.Scene([cube], [sc.Contact(cube, FLOOR3, surface_a="bottom")])
    dt = 8.0 * cube.h_min / SOFT.wave_speed
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sc.CourantWarning)
        res = run(scene, cube.h_min, PEN_EXACT * cube.h_min, label="3D flat cfl 8", dt=dt, t_end=40 * dt)
    check_momentum_against_the_plane(res)
    assert res.com_velocity[-1, 0, 2] > 0.0


# --------------------------------------------------------------------- units
def _scene_tilted_cube(L=1.0):
    """The tumbling tet cube, lengths x L (speeds kept: times x L)."""
    mesh = turned3(box3(0.1 * L, 2, kind=skfem.MeshTet), (0.5, 0.3, 0.1), gap=2e-3 * L)
    cube = sc.ElasticBody(mesh, SOFT, velocity=(0.5, 0.2, -1.0),
                          angular_velocity=tuple(np.array([10.0, -20.0, 10.0]) / L))
    return sc.Scene([cube], [sc.Contact(cube, FLOOR3)])


def test_3d_rescaled_by_1e6_in_length_scales_exactly():
    """Lengths and times x 1e6 (speeds kept, forces x 1e12, energies x 1e18): the same run."""
    s, rtol, dt, t_end = 1e6, 1e-8, 5e-4, 0.03
    base = sc.simulate(_scene_tilted_cube(), dt=dt, t_end=t_end, crosscheck=True)
    res = sc.simulate(_scene_tilted_cube(s), dt=dt * s, t_end=t_end * s, crosscheck=True)
    check(base, 0.05, label="3D units base", rot=ROT)
    check(res, 0.05 * s, label="3D units x1e6", rot=ROT)
    assert base.stats["lcp_solves"] > 5
    assert res.stats["lcp_solves"] == base.stats["lcp_solves"]
    np.testing.assert_array_equal(res.contact_force > 0, base.contact_force > 0)

    def same(a, b, floor=0.0):
        err = np.abs(a - b).max()
        assert err <= rtol * np.abs(b).max() + floor, err / max(np.abs(b).max(), 1e-300)
    same(res.contact_force, s**2 * base.contact_force)
    same(res.com_position, s * base.com_position)
    same(res.com_velocity, base.com_velocity)
    same(res.angular_velocity * s, base.angular_velocity)
    same(res.rotation, base.rotation, 1e-12)
    same(res.penetration, s * base.penetration, 1e-12 * 0.05 * s)
    same(res.energy["total"], s**3 * base.energy["total"])
