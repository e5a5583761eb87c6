"""Floating frame: free flight, off-centre impact, rigid DOF selection."""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.model.meshes import bar
from skfem_contact.apps import paper
from skfem_contact.apps.paper import bar_scene
from skfem_contact.dynamics.system import System

MAT = sc.Material(E=1000.0, nu=0.3, rho=1.0)


def test_free_flight_translates_and_spins_exactly():
    body = sc.ElasticBody(bar(1.0, 0.2, 8, 2), MAT, model="plane_strain", velocity=(1.0, 0.5),
                          angular_velocity=3.0)
    res = sc.simulate(sc.Scene([body]), dt=1e-3, t_end=2.0)
    x_exact = body.com + np.outer(res.t, [1.0, 0.5])
    assert np.abs(res.com_position[:, 0] - x_exact).max() <= 1e-8 * np.abs(x_exact).max()
    assert np.abs(res.rotation[:, 0] - 3.0 * res.t).max() <= 1e-8 * 6.0
    assert res.rotation[-1, 0] == pytest.approx(6.0)          # almost a full turn
    assert res.energy["strain"].max() <= 1e-16 * res.energy["kinetic"][0]
    assert res.stats["lcp_solves"] == 0


def _off_centre(dt_factor):
    n = 8
    a = sc.ElasticBody(bar(1.0, 1.0, n, n), MAT, model="plane_strain", velocity=(1.0, 0.0))
    b = sc.ElasticBody(bar(1.0, 1.0, n, n, origin=(1.0, 0.5)), MAT, model="plane_strain")
    scene = sc.Scene([a, b], contacts=[sc.Contact(a, b, "right", "left")])
    lam, mu = MAT.lame("plane_strain")
    c = np.sqrt((lam + 2 * mu) / MAT.rho)
    dt = dt_factor / n / c
    res = sc.simulate(scene, dt=dt, t_end=paper.whole_steps(0.6, dt), crosscheck=True)
    m = np.array([x.mass_total for x in scene.bodies])
    J = np.diag(System(scene).M0)[[2, 5]]
    X, V = res.com_position, res.com_velocity
    p = (m[None, :, None] * V).sum(axis=1)
    L = (m * (X[..., 0] * V[..., 1] - X[..., 1] * V[..., 0]) + J * res.angular_velocity).sum(axis=1)
    return res, p, L


@pytest.fixture(scope="module")
def off_centre():
    return {f: _off_centre(f) for f in (1.0, 0.5, 0.1)}


def test_off_centre_impact_makes_rotation_and_keeps_momentum(off_centre):
    res, p, L = off_centre[0.1]
    assert res.stats["lcp_solves"] > 0
    assert res.rotation[-1].min() > 0.3                       # both bodies spin up
    assert np.abs(p - p[0]).max() <= 1e-8 * np.abs(p[0]).max()
    # first order in dt (see the next test): 3.8e-6 at CFL 0.1 on the deformed rows
    assert np.abs(L - L[0]).max() <= 5e-5 * 0.1 * abs(L[0])
    assert res.crosscheck.max() <= 1e-6


def test_linearised_gap_cost_is_first_order_in_dt(off_centre):
    """The gap rows use the levers of t_i: angular momentum drifts O(dt), measured
    4.1e-5, 2.0e-5, 3.8e-6 at CFL 1, 0.5, 0.1 on the (default) deformed rows (9.3e-6,
    4.3e-6, 8.2e-7 on the undeformed ones, which gain 0.05 % energy here instead). The
    penetration that this once cost too (O(dt)) is removed by solving a penetrating
    step again on the rows of its end state: below that re-solve's threshold, 1e-9 h,
    at CFL <= 0.5; at CFL 1 three re-solves leave 4.3e-7 h (they do not converge there)."""
    h = 0.125
    drift = {f: np.abs(L - L[0]).max() / abs(L[0]) for f, (_, _, L) in off_centre.items()}
    pen = {f: r.penetration.max() for f, (r, _, _) in off_centre.items()}
    assert 1.6 < drift[1.0] / drift[0.5] < 2.4
    assert all(drift[f] <= 5e-5 * f for f in drift)
    assert pen[1.0] <= 1e-6 * h and pen[0.5] <= 1e-9 * h and pen[0.1] <= 1e-9 * h
    for f, (r, _, _) in off_centre.items():
        E = r.energy["total"]
        assert E.max() <= 1.001 * E[0]


def test_rotation_is_chosen_where_it_can_arise():
    assert System(bar_scene(4)).labels == [("x", "y"), ("x", "y")]
    free = sc.ElasticBody(bar(1.0, 1.0, 2, 2), MAT, velocity=(1.0, 0.0))
    spun = sc.ElasticBody(bar(1.0, 1.0, 2, 2, origin=(3.0, 0.0)), MAT, angular_velocity=1.0)
    fixed = sc.ElasticBody(bar(1.0, 1.0, 2, 2, origin=(6.0, 0.0)), MAT, supports={"left": "xy"})
    # no torque can act on `free` (one line carries every COM and velocity)
    labels = System(sc.Scene([free, spun, fixed])).labels
    assert labels == [("x", "y"), ("x", "y", "theta"), ()]
    # gravity across the motion, no contact: a uniform field has no moment about the COM
    labels = System(sc.Scene([free, spun, fixed], gravity=(0.0, -9.81))).labels
    assert labels == [("x", "y"), ("x", "y", "theta"), ()]
    # a traction on one face does have one
    pulled = sc.ElasticBody(bar(1.0, 1.0, 2, 2), MAT, tractions={"top": (1.0, 0.0)})
    assert System(sc.Scene([pulled])).labels == [("x", "y", "theta")]


def test_forcing_rotation_on_changes_nothing_for_the_collinear_bars():
    off = sc.simulate(bar_scene(8), dt=1e-6, t_end=5e-5)
    scene = bar_scene(8)
    for b in scene.bodies:
        b.rotation = True
    on = sc.simulate(scene, dt=1e-6, t_end=5e-5)
    assert on.info["labels"][0] == ("x", "y", "theta")
    scale = np.abs(off.contact_force).max()
    assert np.abs(on.contact_force - off.contact_force).max() <= 1e-10 * scale
    assert np.abs(on.rotation).max() <= 1e-12
