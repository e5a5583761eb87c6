"""The energy balance of contact runs, term by term (issue 13).

With the trapezoidal rule (``beta = gamma = 1/2``) a step conserves the energy
but for the work of its loads; contact adds three exactly computable terms:

* ``energy["friction"]``: the tangential forces' ``Pt . s3`` and impulses'
  ``St . (s- + s+)/2`` (already recorded);
* ``energy["impact"]``: the normal impulses' ``S . (g- + g+)/2`` (``g`` the gap
  rates before and after the jump): the exact kinetic energy the jumps remove;
* ``energy["closing"]``: the normal force's ``P . (G3 - G(0))``, the work the
  force phase removes from a row that closes within a step (``G(0) < 0``); negative
  where a row starts a step inside the accepted overlap (``G(0) > 0``).

Reference: the conservation law ``E(0) = E(t) + friction + impact + closing``
(``E`` already subtracts the external work), which holds to round-off; tested to
1e-9 of the kinetic peak (1e-14 to 5e-15 measured) in sliding, touchdowns, rolling
and frictionless impacts, rigid and elastic. The only energy a step gains is the
overlap's, bounded by ``P . penetration_tol``.
"""
from functools import lru_cache

import numpy as np
import pytest
from skfem import MeshQuad, MeshTri

import skfem_contact as sc
from skfem_contact.apps import paper

G, R = 9.81, 0.05
FLOOR = dict(point=(0.0, 0.0), normal=(0.0, 1.0))
BALANCE = 1e-9


def _defect(res):
    """``E(t) + losses - E(0)`` relative to the kinetic peak (dimensionless, (n+1,))."""
    E = res.energy
    lost = E["impact"] + E["closing"] + E.get("friction", 0.0)
    scale = (E["kinetic"] + E["strain"]).max()
    return (E["total"] + lost - E["total"][0]) / scale


def _check_losses(res):
    """The jumps and friction only remove energy (per step, to round-off).

    The normal jumps' share alone is >= 0, and with friction's; friction's own share
    is not always: a rigid polygon's vertex touching down off the centre line couples
    the normal impulse to the slip (``C``'s off-diagonal block), which drives the slip
    to the stick, so the tangential impulse's ``St . (s- + s+)/2`` is negative
    (-4.3e-7 of the energy in the rolling run), while the jump's whole loss is not."""
    E = res.energy
    scale = (E["kinetic"] + E["strain"]).max()
    assert np.diff(E["impact"]).min() >= -1e-13 * scale
    if "friction" in E:
        assert np.diff(E["impact"] + E["friction"]).min() >= -1e-13 * scale


def _block(rigid, v0=1.0):
    m = MeshQuad.init_tensor(np.linspace(0, 0.1, 11), np.linspace(0, 0.05, 6)).with_boundaries(
        {"bottom": lambda x: np.isclose(x[1], 0.0)})
    if rigid:
        return sc.RigidBody(m, density=7850.0, model="plane_strain", velocity=(v0, 0.0))
    return sc.ElasticBody(m, sc.Material(E=2e9, nu=0.3, rho=7850.0), model="plane_strain",
                          velocity=(v0, 0.0))


@lru_cache(maxsize=None)      # one run per setting: two tests read the T/400 one
def _slide(rigid, steps_per_T, mu=0.3, v0=1.0):
    blk = _block(rigid, v0)
    scene = sc.Scene([blk], [sc.Contact(blk, sc.RigidPlane(**FLOOR), surface_a="bottom",
                                        friction=mu)], gravity=(0.0, -G))
    T = v0 / (mu * G)
    dt = T / steps_per_T
    return sc.simulate(scene, dt=dt, t_end=round(1.25 * steps_per_T) * dt), T


@pytest.mark.parametrize("rigid, steps", [(True, 200), (False, 200), (False, 400)],
                         ids=["rigid", "elastic", "elastic-T/400"])
def test_a_block_sliding_to_rest_balances(rigid, steps):
    """The elastic block's friction is 0.99998 (T/200) and 0.9988 (T/400) of the drop:
    the rest is the force phase of its bottom nodes closing within steps (they
    vibrate normal to the floor), ``closing``, with which the balance holds to 1e-14."""
    res, T = _slide(rigid, steps)
    assert np.abs(_defect(res)).max() <= BALANCE
    _check_losses(res)
    E = res.energy
    drop = E["total"][0] - E["total"][-1]
    assert E["friction"][-1] == pytest.approx(drop, rel=1e-9 if rigid else 2e-3)


def test_an_elastic_block_slides_by_coulombs_momentum_law_at_any_dt():
    """While every row slips, ``m dvx = -mu N dt`` and ``m dvy = (N - m g) dt``:
    ``vx + mu vy = v0 - mu g t`` exactly, however the block's vertical vibration
    (vy up to 5e-3 m/s, set off by gravity on the undeformed block) modulates N.
    The stop time v0 / (mu g) is therefore that of ``vx + mu vy``; the COM's own vx
    reaches 1e-6 v0 up to 3 steps (1.0075 T at T/400) later, as the block,
    stuck, keeps vibrating: the elastic test in test_friction.py cannot hold to one
    step at T/400, by no fault of the method."""
    mu, v0 = 0.3, 1.0
    res, T = _slide(False, 400, mu, v0)
    vx, vy = res.com_velocity[:, 0, 0], res.com_velocity[:, 0, 1]
    slipping = res.t < 0.99 * T
    assert np.abs(vx + mu * vy - (v0 - mu * G * res.t))[slipping].max() <= 1e-9 * v0
    assert np.abs(vy).max() > 1e-3          # the vibration is there (not a trivial check)


def _drop(velocity, omega, mu, rigid=True, dt=1e-5, t_end=4e-4, **elastic):
    """A 64-gon disk (R = 0.05 m) 0.37 dt vn above the floor: it touches down within a step."""
    lift = 0.37 * dt * -velocity[1]
    m0 = MeshTri.init_circle(4)
    mesh = MeshTri(m0.p * R + np.array([[0.0], [R + lift]]), m0.t)
    kw = dict(model="plane_strain", velocity=velocity, angular_velocity=omega)
    disk = sc.RigidBody(mesh, density=1000.0, **kw) if rigid else \
        sc.ElasticBody(mesh, sc.Material(E=1e8, nu=0.3, rho=1000.0), **kw, **elastic)
    scene = sc.Scene([disk], [sc.Contact(disk, sc.RigidPlane(**FLOOR), friction=mu)])
    return sc.simulate(scene, dt=dt, t_end=t_end), disk


@pytest.fixture(scope="module")
def oblique_elastic():
    """The elastic disk at 5 deg from the normal, mu = 0.2 (E = 1e8 Pa: ~120 steps of impact)."""
    return _drop((np.tan(np.radians(5)), -1.0), 0.0, 0.2, rigid=False, t_end=2e-3)


@pytest.mark.parametrize("vt, spin", [(0.0, 0.8), (np.tan(np.radians(15)), 0.0), (0.5, -0.2)],
                         ids=["spin", "15deg", "spin-back"])
def test_a_rigid_touchdown_loses_the_plastic_normal_energy(vt, spin):
    """Rigid impact theory: a plastic impact through the centre removes m vn^2 / 2 from
    the normal motion whatever friction does. Touching down 0.37 of a step in, the jump
    takes 0.45 of it and the force phase (``closing``) 0.55: their sum is m vn^2 / 2."""
    vn = 1.0
    res, disk = _drop((vt, -vn), spin / R, 0.2)
    assert np.abs(_defect(res)).max() <= BALANCE
    _check_losses(res)
    E = res.energy
    assert E["impact"][-1] + E["closing"][-1] == pytest.approx(0.5 * disk.mass_total * vn**2,
                                                               rel=1e-9)
    assert 0.0 < E["impact"][-1] < 0.5 * disk.mass_total * vn**2      # both parts act


@pytest.mark.parametrize("spin", [0.0, 0.8], ids=["oblique", "spinning"])
def test_an_elastic_touchdown_balances(spin, oblique_elastic):
    """The elastic disk, oblique (5 deg) and spinning (omega R = 0.8 m/s, dropped straight):
    friction, jumps and force phase account for the drop of the total energy."""
    res = oblique_elastic[0] if spin == 0.0 else _drop((0.0, -1.0), spin / R, 0.2,
                                                       rigid=False, t_end=2e-3)[0]
    assert np.abs(_defect(res)).max() <= BALANCE
    _check_losses(res)
    E = res.energy
    assert E["friction"][-1] > 0.0 and E["impact"][-1] > 0.0 and E["closing"][-1] > 0.0


def test_the_energy_a_step_gains_is_the_accepted_overlaps(oblique_elastic):
    """The only energy a step gains: a row that starts it inside the accepted overlap
    (``G(0) <= penetration_tol = 1e-9 h_min``; more and the step is solved again on the
    end-state rows) is pushed out by its force, which does ``-P G(0)`` of work
    (``closing`` then falls). The overlap is the linear gap's second-order remainder
    in the rotating frame (the spinning disk's, 2 rad/s here; none without spin, nor
    with ``rotation=False``).
    So a step's rise is at most ``P penetration_tol``: 1.1e-8 of the energy at 5 deg
    (the 'not understood' rise of test_friction_rolling.py), 0.72 of that bound."""
    res, disk = oblique_elastic
    E = res.energy
    rise = np.diff(E["total"])
    bound = res.contact_force[1:].sum(axis=1) * 1e-9 * disk.h_min
    scale = E["kinetic"].max()
    assert np.all(rise <= bound + 1e-13 * scale)
    assert np.all(rise <= -np.diff(E["closing"]) + 1e-13 * scale)   # the gain is closing's
    assert rise.max() > 1e-9 * scale            # and it is there
    # the frame's rotation makes it: the same disk with a frame that does not rotate gains
    # 3.7e-14 at most
    res, _ = _drop((np.tan(np.radians(5)), -1.0), 0.0, 0.2, rigid=False, t_end=2e-3,
                   rotation=False)
    assert np.diff(res.energy["total"]).max() <= 1e-12 * res.energy["kinetic"].max()
    assert np.abs(_defect(res)).max() <= BALANCE


def test_a_sliding_rigid_polygon_that_starts_rolling_balances():
    """A rigid 64-gon slid at v0 without spin, mu = 0.3: it slides, then rolls, each
    vertex touching down plastically; friction, jumps and force phase add up to the drop."""
    mu, v0 = 0.3, 1.0
    m0 = MeshTri.init_circle(4)
    disk = sc.RigidBody(MeshTri(m0.p * R + np.array([[0.0], [R]]), m0.t), density=1000.0,
                        model="plane_strain", velocity=(v0, 0.0))
    scene = sc.Scene([disk], [sc.Contact(disk, sc.RigidPlane(**FLOOR), friction=mu)],
                     gravity=(0.0, -G))
    T = v0 / (3 * mu * G)
    res = sc.simulate(scene, dt=T / 100, t_end=150 * T / 100)
    assert np.abs(_defect(res)).max() <= BALANCE
    _check_losses(res)
    assert res.energy["impact"][-1] > 0.0          # the vertices' touchdowns
    assert res.com_velocity[-1, 0, 0] == pytest.approx(2 * v0 / 3, rel=0.05)   # it rolls


def test_frictionless_impacts_balance():
    """The paper's two bars (the trapezoidal rule; jumps at impact, and the
    redistribution law) and an elastic disk dropped on a plane: jumps and force phase
    are the whole drop. (With the paper's beta = 1/4 the scheme itself does not
    conserve the energy: 5e-3 of the peak is left, which is not contact's.)"""
    res, _ = paper.run_bars(4, dt=2e-6, crosscheck=False)
    assert np.abs(_defect(res)).max() <= BALANCE
    _check_losses(res)
    assert res.energy["impact"][-1] > 0.0 and not res.energy["friction"].any()
    # the redistribution law has no jumps: the force phase is all (2.5e-11 of the peak)
    res, _ = paper.run_bars(4, dt=2e-6, crosscheck=False, impact="redistribution")
    assert np.abs(_defect(res)).max() <= BALANCE
    assert res.energy["impact"][-1] == 0.0 and res.energy["closing"][-1] != 0.0
    res, _ = _drop((0.0, -1.0), 0.0, 0.0, rigid=False, t_end=1.5e-3)
    assert np.abs(_defect(res)).max() <= BALANCE
    _check_losses(res)
    assert res.energy["impact"][-1] > 0.0 and res.energy["closing"][-1] > 0.0


def test_an_elastic_disk_starts_rolling_as_the_rigid_polygon():
    """An elastic 64-gon (E = 1e8 Pa) slid at v0 without spin on a floor, mu = 0.3,
    dt = T / 100 with T = v0 / (3 mu g): its contact point stops slipping (to 1e-2 v0)
    at the speed of the exact rigid 64-gon's onset of rolling (the event-driven
    reference of test_friction_rolling.py), 0.6568 v0, to 1e-2 (6e-4 measured; 1.6e-3
    at T / 200), and within 3e-2 T of its time (7.5e-3 T measured). Both are 1.5 %
    below the disk's 2/3 v0: the polygon's touchdowns. The balance holds throughout,
    the force phase of the touchdowns removing 2.6 % of the energy."""
    from test_friction_rolling import _polygon_reference
    mu, v0 = 0.3, 1.0
    m0 = MeshTri.init_circle(4)
    mesh = MeshTri(m0.p * R + np.array([[0.0], [R]]), m0.t)
    rig = sc.RigidBody(mesh, density=1000.0, model="plane_strain", velocity=(v0, 0.0))
    disk = sc.ElasticBody(mesh, sc.Material(E=1e8, nu=0.3, rho=1000.0), model="plane_strain",
                          velocity=(v0, 0.0))
    scene = sc.Scene([disk], [sc.Contact(disk, sc.RigidPlane(**FLOOR), friction=mu)],
                     gravity=(0.0, -G))
    T = v0 / (3 * mu * G)
    res = sc.simulate(scene, dt=T / 100, t_end=130 * T / 100)
    ref = _polygon_reference(rig, mu, v0)
    vx, w = res.com_velocity[:, 0, 0], res.angular_velocity[:, 0]
    k = int(np.argmax(np.abs(vx + w * R) <= 1e-2 * v0))
    assert k > 0
    assert vx[k] == pytest.approx(ref["vx"], rel=1e-2)
    assert res.t[k] == pytest.approx(ref["t"], abs=3e-2 * T)
    assert np.abs(_defect(res)).max() <= BALANCE
    _check_losses(res)


@pytest.mark.parametrize("rigid", [True, False], ids=["rigid", "elastic"])
def test_a_moving_plane_hitting_a_disk_balances(rigid):
    """A floor moving at (0.3, 1) m/s, mu = 0.2, hits a disk at rest 0.37 of a step in:
    the obstacle's work (in ``potential``) and the losses balance. For the rigid disk
    the normal loss is the plastic one in the floor's frame, m (1 m/s)^2 / 2."""
    dt = 1e-5
    m0 = MeshTri.init_circle(4)
    mesh = MeshTri(m0.p * R + np.array([[0.0], [R + 0.37 * dt]]), m0.t)
    disk = sc.RigidBody(mesh, density=1000.0, model="plane_strain") if rigid else \
        sc.ElasticBody(mesh, sc.Material(E=1e8, nu=0.3, rho=1000.0), model="plane_strain")
    floor = sc.RigidPlane(**FLOOR, velocity=(0.3, 1.0))
    res = sc.simulate(sc.Scene([disk], [sc.Contact(disk, floor, friction=0.2)]), dt=dt,
                      t_end=(3e-4 if rigid else 1e-3))
    assert np.abs(_defect(res)).max() <= BALANCE
    _check_losses(res)
    E = res.energy
    assert E["friction"][-1] > 0.0
    if rigid:
        assert E["impact"][-1] + E["closing"][-1] == pytest.approx(0.5 * disk.mass_total,
                                                                   rel=1e-9)
