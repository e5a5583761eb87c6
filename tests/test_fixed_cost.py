"""The fixed cost of a step outside the linearisation and the step itself (issue 11, task
fix): each shortcut against the computation it replaces, done apart, bit for bit; what a
shortcut keeps is read again where it can change.

- the reach contact by contact on floats (a few contacts) against its array expressions;
- every obstacle's speed in the reach, a moving disk's too (main left disks and balls out);
- a library obstacle at rest skips its speed bound: read off its velocity at every call;
- the recorder's COM and momenta, taken for all rows at the run's end, against
  ``Momenta.bodies`` of each state;
- the open-surface test without its per-row mask where every target is open.

``tests/test_reference_answers.py`` pins whole runs; ``tests/test_step_overhead.py`` the
earlier shortcuts.
"""
import numpy as np
import pytest
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.apps import paper
from skfem_contact.dynamics import simulate as driver
from skfem_contact.dynamics.reactions import Momenta
from skfem_contact.dynamics.simulate import evolve, prepare, reach_of, travel_of
from skfem_contact.model import meshes

MAT = sc.Material(E=1e5, nu=0.3, rho=1e3)


def _disk(center, radius=0.1, refine=2, **kw):
    m = MeshTri.init_circle(refine)
    return sc.ElasticBody(MeshTri(m.p * radius + np.array(center, float)[:, None], m.t), MAT,
                          model="plane_strain", **kw)


def _mixed():
    """Two disks over a moving plane and a fixed disk obstacle, one pair between them:
    body-body, plane and disk contacts in one scene."""
    a = _disk((0.0, 0.105), velocity=(0.3, -1.0), angular_velocity=4.0, name="a")
    b = _disk((0.25, 0.16), velocity=(-0.2, -0.5), name="b")
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0), velocity=(0.05, 0.2))
    post = sc.RigidDisk(center=(0.5, 0.05), radius=0.05)
    return sc.Scene([a, b], contacts=[sc.Contact(a, b), sc.Contact(a, floor), sc.Contact(b, floor),
                                      sc.Contact(b, post)], gravity=(0.0, -9.81))


def _states(scene, dt, n):
    stepper, state, geom = prepare(scene, dt=dt)
    out = [state]
    for state, _, _ in evolve(stepper, state, geom):
        out.append(state)
        if len(out) == n:
            return stepper, out


@pytest.mark.parametrize("scene, dt", [(_mixed, 2e-3),
                                       (lambda: paper.bar_scene(10), paper.cfl_dt(10))])
def test_reach_of_a_few_contacts_is_the_array_expressions(monkeypatch, scene, dt):
    """``reach_of`` and ``travel_of`` on floats (up to ``FEW_CONTACTS`` contacts) give the
    array path's values bit for bit, on every state of a run (speeds, deformation, a moving
    plane, gravity)."""
    stepper, states = _states(scene(), dt, 20)
    sysm = stepper.system
    few = [(reach_of(sysm, dt, s), travel_of(sysm, dt, s)) for s in states]
    monkeypatch.setattr(driver, "FEW_CONTACTS", 0)
    driver._TABLES.pop(sysm)                 # built again, now without the float path
    arrays = [(reach_of(sysm, dt, s), travel_of(sysm, dt, s)) for s in states]
    assert driver._table(sysm).rows is None
    for (r, t), (ra, ta) in zip(few, arrays):
        assert r.dtype == ra.dtype and np.array_equal(r, ra) and np.array_equal(t, ta)
    assert any((r > t).any() for r, t in few)       # the deformation counted
    assert min(float(t.min()) for _, t in few) > 0.0


def _disk_thrown_at(speed):
    body = _disk((0.0, 0.5053))
    disk = sc.RigidDisk(center=(0.0, 0.0), radius=0.2, velocity=(0.0, speed))
    return sc.Scene([body], contacts=[sc.Contact(body, disk)]), disk


def test_a_moving_disk_counts_in_the_reach():
    """A rigid disk at 10 m/s: the reach bounds three times its travel in a step, so the
    broad phase never skips the contact it closes, and no step is done again. On main the
    disk's speed was left out (the reach of a disk at rest, 3e-10 m) and its impact was
    caught only after the fact, by a redone step."""
    dt = 1e-3
    scene, _ = _disk_thrown_at(10.0)
    stepper, state, _ = prepare(scene, dt=dt)
    assert reach_of(stepper.system, dt, state)[0] >= 3.0 * 10.0 * dt
    res = sc.simulate(scene, dt=dt, t_end=40 * dt)
    assert res.contact_force.max() > 0.0 and res.info["redone_steps"] == 0


def test_an_obstacle_speed_is_read_at_every_call():
    """An obstacle at rest skips its speed bound; the velocity is read at every call, so one
    set in place later (the array is the obstacle's own) counts at once, as the plane's
    ``speed_bound`` counts it."""
    dt = 1e-3
    scene, disk = _disk_thrown_at(0.0)
    stepper, state, _ = prepare(scene, dt=dt)
    before = reach_of(stepper.system, dt, state)[0]
    assert before < 1e-6
    disk.velocity[1] = 10.0                  # bypasses the freeze: the rows read it too
    after = reach_of(stepper.system, dt, state)[0]
    assert after == pytest.approx(before + 3.0 * disk.speed_bound(state.t, dt) * dt, rel=1e-12)
    disk.velocity[1] = 0.0
    assert reach_of(stepper.system, dt, state)[0] == before


def _ten_disks():
    bodies = [_disk((0.25 * i, 0.12 + 0.01 * (i % 3)), refine=1, velocity=(0.1 * (-1) ** i, -0.5),
                    angular_velocity=float(i), name=f"d{i}") for i in range(10)]
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0), velocity=(0.0, 0.01))
    return sc.Scene(bodies, contacts=[sc.Contact(x, floor) for x in bodies], gravity=(0.0, -9.81))


@pytest.mark.parametrize("scene, dt", [
    (_mixed, 2e-3), (_ten_disks, 1e-3),
    (lambda: paper.sphere_scene(meshes.half_disk_paper(), 0.1), 1e-6)])
def test_the_results_com_and_momenta_are_each_states_own(scene, dt):
    """The recorder keeps each 2D state's momentum sums and gives the run's COM, velocities
    and momenta at its end, in one pass: the very values of ``Momenta.bodies`` of each
    state (a few bodies on floats, ten in arrays, an axisymmetric body)."""
    states = []
    res = sc.simulate(scene(), dt=dt, t_end=25 * dt,
                      callback=lambda state, report: states.append(state))
    stepper, first, _ = prepare(scene(), dt=dt)
    mom = Momenta(stepper.system)
    for k, state in enumerate([first] + states):
        com, vcom, p, L = mom.bodies(state)
        assert np.array_equal(res.com_position[k], com)
        assert np.array_equal(res.com_velocity[k], vcom)
        assert np.array_equal(res.momentum[k], p) and np.array_equal(res.angular_momentum[k], L)
    assert res.final_state is states[-1]


def test_every_row_open_needs_no_mask():
    """The paper's bars: every target open (both passes), so ``_in_front`` reads no per-row
    mask; the table says so only where ``System.open_rows`` is True on every row."""
    for scene, dt, everywhere in ((paper.bar_scene(10), paper.cfl_dt(10), True),
                                  (_mixed(), 2e-3, False)):
        stepper, state, geom = prepare(scene, dt=dt)
        assert driver._table(stepper.system).all_open == everywhere
        rows = [g for _, _, g in _take(evolve(stepper, state, geom), 30) if g.size]
        assert rows
        if everywhere:
            assert all(stepper.system.open_rows(g).all() for g in rows)


def _take(gen, n):
    out = []
    for x in gen:
        out.append(x)
        if len(out) == n:
            return out


def test_make_solution_on_floats_is_the_array_path(monkeypatch):
    """The residual, slack and active set of ``make_solution`` on floats (up to ``FEW_ROWS``
    rows) are the array path's exactly: scales from 1e-150 to 1e150 (products that overflow,
    underflow), zero and negative diagonals, NaN and inf entries."""
    from skfem_contact.lcp import core
    rng = np.random.default_rng(11)
    cases = []
    for k in range(400):
        n = int(rng.integers(1, core.FEW_ROWS + 1))
        B = rng.standard_normal((n, n))
        M = B @ B.T * 10.0 ** rng.integers(-150, 150)
        if k % 5 == 0:
            M[0, :] = M[:, 0] = 0.0
        if k % 13 == 0:
            M[-1, -1] = -abs(M[-1, -1]) - 1.0
        q = rng.standard_normal(n) * 10.0 ** rng.integers(-150, 150)
        z = np.maximum(rng.standard_normal(n), 0.0) * 10.0 ** rng.integers(-150, 150)
        if k % 7 == 0:
            z[0] = -z[0] - 1.0
        if k % 11 == 0:
            z[-1] = (np.nan, np.inf, -np.inf)[k % 3]
        if k % 17 == 0:
            q[0] = np.inf
        cases.append((M, q, z))
    with np.errstate(all="ignore"):
        few = [core.make_solution(M, q, z, 1e-8, "x") for M, q, z in cases]
        monkeypatch.setattr(core, "FEW_ROWS", 0)
        arrays = [core.make_solution(M, q, z, 1e-8, "x") for M, q, z in cases]
    for a, b in zip(few, arrays):
        assert np.array_equal(a.w, b.w, equal_nan=True) and a.residual == b.residual
        assert a.active.dtype == b.active.dtype and np.array_equal(a.active, b.active)
        assert a.found == b.found
