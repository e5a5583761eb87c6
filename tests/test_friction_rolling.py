"""Coulomb friction: rolling, and impacts with spin, against exact references (issue 13).

References:

* a rigid regular N-gon sliding without spin on a floor, computed exactly by an
  event-driven integration (:func:`_rigid_polygon`: one vertex in contact, sliding
  with the force at mu N; each touchdown of the next vertex a plastic impact with
  Coulomb's law on the impulse). It tends to the disk's answer (rolling starts at
  v = 2 v0 / 3 after t = v0 / (3 mu g)) at first order in 1 / N: the polygon loses
  energy at each touchdown, ~ (2 pi / N)^2 of it, and touches down ~ N times;
* rigid-body impact theory with Coulomb friction for a spinning disk dropped on a
  floor and a disk hitting it obliquely: with ``K_t = 1/m + R^2/J`` the contact point
  sticks if ``|u_t| <= mu K_t m v_n`` (the critical angle ``tan a = mu (1 + m R^2 / J)``,
  3 mu for a disk), and otherwise slides throughout with ``|S_t| = mu S_n``;
* the energy: it never rises, and the drop is the friction's dissipation (forces and
  impulses) plus the normal impact loss where that is known (``m v_n^2 / 2`` for a
  rigid disk's plastic impact);
* every step solved again by NSGS agrees with the Lemke answer used (``res.crosscheck``).
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from skfem import MeshTri

import skfem_contact as sc

G, R = 9.81, 0.05
FLOOR = dict(point=(0.0, 0.0), normal=(0.0, 1.0))


def _disk(refine, velocity):
    """A rigid disk of radius R, a 2^(refine+2)-gon with a vertex at the bottom, resting
    on the floor y = 0 (its mass and inertia are the polygon's, exactly)."""
    m0 = MeshTri.init_circle(refine)
    mesh = MeshTri(m0.p * R + np.array([[0.0], [R]]), m0.t)
    return sc.RigidBody(mesh, density=1000.0, model="plane_strain", velocity=velocity)


# ---------------------------------------------------------------- the rigid polygon, exactly
def _plastic_coulomb_impact(m, J, d, v, w, mu):
    """Plastic impact at the point ``d`` (from the COM) with Coulomb's law on the impulse
    ``L = (L_t, L_n)``; returns ``(v+, w+, L, u-, u+)``, ``u`` the point's velocity."""
    K = np.array([[1 / m + d[1]**2 / J, -d[0] * d[1] / J],
                  [-d[0] * d[1] / J, 1 / m + d[0]**2 / J]])
    u = np.array([v[0] - w * d[1], v[1] + w * d[0]])
    L = np.linalg.solve(K, -u)                           # stick: u+ = 0
    if not (L[1] >= 0.0 and abs(L[0]) <= mu * L[1]):     # slide: u_n+ = 0, L_t = -mu L_n sign
        s = np.sign(u[0])
        Ln = -u[1] / (K[1, 1] - mu * s * K[1, 0])
        L = np.array([-mu * s * Ln, Ln])
    return v + L / m, w + (d[0] * L[1] - d[1] * L[0]) / J, L, u, u + K @ L


def _rigid_polygon(verts, m, J, v0, mu, t_end=10.0):
    """A rigid polygon (vertices ``verts``, (2, n) from the COM, in order around it),
    resting on its lowest vertex and sliding at ``v0``, up to the instant its contact
    point stops sliding: ``dict(t, vx, w, friction, normal, touchdowns)``, the energy
    the friction and the normal impulses dissipated (J).

    Sliding on vertex ``k`` at offset ``d``: ``F_t = -mu N s``, and ``N`` keeps the
    vertex on the floor, ``N = (g + w^2 d_y) / (1/m + d_x (d_x + mu s d_y) / J)``.
    """
    rot = lambda phi, a: np.array([np.cos(phi) * a[0] - np.sin(phi) * a[1],
                                   np.sin(phi) * a[0] + np.cos(phi) * a[1]])
    n, k = verts.shape[1], int(np.argmin(verts[1]))
    state, t = np.array([0.0, -verts[1, k], 0.0, v0, 0.0, 0.0]), 0.0
    out = dict(friction=0.0, normal=0.0, touchdowns=0)
    while True:
        d = rot(state[2], verts[:, k])
        s = np.sign(state[3] - state[5] * d[1])

        def rhs(_, y, k=k, s=s):
            d = rot(y[2], verts[:, k])
            N = (G + y[5]**2 * d[1]) / (1 / m + d[0] * (d[0] + mu * s * d[1]) / J)
            assert N > 0.0, "the polygon lifts off: not modelled"
            Ft = -mu * s * N
            return [y[3], y[4], y[5], Ft / m, N / m - G, (d[0] * N - d[1] * Ft) / J,
                    -Ft * (y[3] - y[5] * d[1])]

        def touch(j):
            f = lambda _, y: y[1] + rot(y[2], verts[:, j])[1]
            f.terminal, f.direction = True, -1
            return f

        def stops(_, y, k=k):
            return y[3] - y[5] * rot(y[2], verts[:, k])[1]
        stops.terminal = True
        ahead = [(k + 1) % n, (k - 1) % n]
        sol = solve_ivp(rhs, (t, t_end), np.append(state, 0.0), method="DOP853", rtol=1e-12,
                        atol=1e-14, events=[touch(j) for j in ahead] + [stops])
        assert sol.status == 1, "no rolling before t_end"
        t, state = sol.t[-1], sol.y[:6, -1].copy()
        out["friction"] += sol.y[6, -1]
        if sol.t_events[2].size:
            return dict(out, t=t, vx=state[3], w=state[5])
        k = ahead[0] if sol.t_events[0].size else ahead[1]
        d = rot(state[2], verts[:, k])
        v, w, L, um, up = _plastic_coulomb_impact(m, J, d, state[3:5], state[5], mu)
        state[3:5], state[5] = v, w
        out["friction"] -= L[0] * (um[0] + up[0]) / 2      # the impulse's dissipation
        out["normal"] -= L[1] * (um[1] + up[1]) / 2
        out["touchdowns"] += 1
        if abs(up[0]) <= 1e-12 * abs(um[0]):              # it stuck at the touchdown
            return dict(out, t=t, vx=state[3], w=state[5])


def _polygon_reference(rig, mu, v0):
    mesh = rig.mesh
    b = mesh.boundary_nodes()
    verts = mesh.p[:, b] - rig.com[:, None]
    verts = verts[:, np.argsort(np.arctan2(verts[1], verts[0]))]
    return _rigid_polygon(verts, rig.mass_total, float(rig.inertia[0, 0]), v0, mu)


def test_the_rigid_polygon_tends_to_the_rolling_disk_at_first_order():
    """The reference itself: as N doubles, the polygon's speed when it starts rolling
    approaches the disk's 2 v0 / 3 at first order (each halving of the error within
    [1.8, 2.6]), its friction dissipation the disk's m v0^2 / 6, and its touchdown
    losses vanish."""
    mu, v0 = 0.2, 1.0
    errors, fric, normal = [], [], []
    for refine in (3, 4, 5):                             # 32-, 64-, 128-gons
        rig = _disk(refine, (v0, 0.0))
        ref = _polygon_reference(rig, mu, v0)
        ke0 = 0.5 * rig.mass_total * v0**2
        errors.append(2 * v0 / 3 - ref["vx"])
        fric.append(ref["friction"] / ke0 - 1 / 3)
        normal.append(ref["normal"] / ke0)
    errors, fric, normal = map(np.array, (errors, fric, normal))
    assert np.all(errors > 0) and np.all((errors[:-1] / errors[1:] > 1.8) & (errors[:-1] / errors[1:] < 2.6))
    assert errors[-1] <= 0.012 * v0                       # 128-gon: 0.0079
    assert np.all(np.diff(fric) < 0) and fric[-1] <= 0.004
    assert np.all(np.diff(normal) < 0) and np.all(normal > 0)


# ---------------------------------------------------------------- the method against it
def _rolling_run(mu, steps_per_T, refine=4, v0=1.0):
    disk = rig = _disk(refine, (v0, 0.0))
    T = v0 / (3 * mu * G)
    scene = sc.Scene([disk], [sc.Contact(disk, sc.RigidPlane(**FLOOR), friction=mu)],
                     gravity=(0.0, -G))
    res = sc.simulate(scene, dt=T / steps_per_T, t_end=round(1.2 * steps_per_T) * T / steps_per_T,
                      crosscheck=True)
    Pn, Pt = res.contact_force[:, 0], res.friction_force[:, 0]
    onset = int(np.argmax((Pn > 0) & (np.abs(Pt) < mu * Pn * (1 - 1e-6))))   # first sticking step
    assert onset > 0
    return res, rig, onset


def _check_rolling_run(res, rig, k, ref, mu, v0):
    """Energy and cross-check of a rolling run against the exact polygon ``ref``;
    returns the relative error of the speed at the onset of rolling."""
    E = res.energy
    ke0 = 0.5 * rig.mass_total * v0**2
    assert np.diff(E["total"]).max() <= 1e-12 * ke0                    # never rises
    assert E["friction"][k] == pytest.approx(ref["friction"], rel=0.03)
    drop = E["total"][0] - E["total"][k]
    assert ref["normal"] <= drop - E["friction"][k] <= ref["normal"] + 0.015 * ke0
    assert np.nanmax(res.crosscheck) <= 1e-6                            # NSGS agrees with Lemke
    return abs(res.com_velocity[k, 0, 0] / ref["vx"] - 1)


@pytest.mark.parametrize("mu", [0.2, 0.5])
def test_a_sliding_rigid_polygon_starts_rolling_as_the_exact_polygon(mu):
    """A rigid 64-gon slid at v0 without spin: at the first step its contact sticks, its
    speed is the exact polygon's (0.6495 v0 at mu = 0.2, 0.6606 at mu = 0.5; the disk's
    2/3), with a first-order error in dt: at mu = 0.2, 1.7 % at dt = T/100 and 0.59 %
    at T/300 (T = v0 / (3 mu g)); at mu = 0.5 (5 touchdowns before rolling, not 13),
    0.24 % at T/100.

    Why not 2/3: the polygon loses energy at each vertex touchdown, physically (the
    reference). The method loses more, because a rotating rigid body's gap rows are
    linear in the step's rotation: the vertex the polygon pivots on ends each step
    R dtheta^2 / 2 above the floor, and falls back with a small impact (the touchdown
    loss 0.041 m v0^2/2 at T/100, 0.033 at T/300 against the exact 0.029, mu = 0.2).
    The friction's dissipation, forces and impulses, is the exact polygon's to 3 %."""
    v0 = 1.0
    res, rig, k = _rolling_run(mu, 100)
    ref = _polygon_reference(rig, mu, v0)
    err = _check_rolling_run(res, rig, k, ref, mu, v0)
    assert err <= (0.02 if mu == 0.2 else 0.005)
    if mu == 0.2:                                        # first order: 3x smaller dt, >= 2x
        res, rig, k = _rolling_run(mu, 300)
        err3 = _check_rolling_run(res, rig, k, ref, mu, v0)
        assert err3 <= err / 2 and err3 <= 0.008


# ---------------------------------------------------------------- impacts with spin
def _rigid_theory(m, J, vt, vn, omega, mu, e=0.0):
    """Rigid-body impact theory with Coulomb friction at the point R below the COM, the
    disk arriving at ``(vt, -vn)`` with spin ``omega``: ``(vx+, vy+, omega+)``, Newton's
    restitution ``e`` on the normal (a rigid body's impact here is plastic, e = 0)."""
    Sn = (1 + e) * m * vn
    Kt = 1 / m + R**2 / J
    ut = vt + omega * R                                  # the contact point's slip speed
    St = -ut / Kt if abs(ut) / Kt <= mu * Sn else -mu * Sn * np.sign(ut)
    return vt + St / m, e * vn, omega + St * R / J


def _drop(velocity, omega, mu, rigid=True, dt=1e-5, t_end=4e-4, refine=4):
    """The disk starts 0.37 dt vn above the floor: it touches down within a step."""
    lift = 0.37 * dt * -velocity[1]
    m0 = MeshTri.init_circle(refine)
    mesh = MeshTri(m0.p * R + np.array([[0.0], [R + lift]]), m0.t)
    rig = sc.RigidBody(mesh, density=1000.0, model="plane_strain", velocity=velocity,
                       angular_velocity=omega)
    disk = rig if rigid else sc.ElasticBody(mesh, sc.Material(E=1e8, nu=0.3, rho=1000.0),
                                            model="plane_strain", velocity=velocity,
                                            angular_velocity=omega)
    scene = sc.Scene([disk], [sc.Contact(disk, sc.RigidPlane(**FLOOR), friction=mu)])
    return sc.simulate(scene, dt=dt, t_end=t_end, crosscheck=True), rig


@pytest.mark.parametrize("vt, spin", [(0.0, 0.3), (0.0, -0.45), (0.0, 0.8), (0.0, -1.5),
                                      (np.tan(np.radians(15)), 0.0), (np.tan(np.radians(45)), 0.0),
                                      (0.5, -0.2), (0.5, 0.4)],
                         ids=["spin-stick", "spin-stick-back", "spin-slide", "spin-slide-back",
                              "15deg", "45deg", "rolling-spin", "counter-spin"])
def test_a_rigid_disk_touching_down_within_a_step_leaves_as_rigid_theory(vt, spin):
    """A rigid 64-gon arriving at (vt, -1 m/s) with spin ``omega R = spin`` touches the
    floor 0.37 of a step after a step starts: it leaves as rigid-body impact theory
    with Coulomb friction says (the polygon's own m and J), sticking (contact point at
    rest) or sliding (``|S_t| = mu S_n``) to round-off; the energy drop is the plastic
    normal loss m vn^2 / 2 plus the recorded friction dissipation to 1e-9.

    On main the force over the touchdown step stuck the slip over the whole step, which
    reversed the contact point's slip (a stick case left sliding backwards), and the
    tangential impulses' dissipation was not recorded."""
    mu, vn = 0.2, 1.0
    res, rig = _drop((vt, -vn), spin / R, mu)
    m, J = rig.mass_total, float(rig.inertia[0, 0])
    vx, vy, w = _rigid_theory(m, J, vt, vn, spin / R, mu)
    v, w_end = res.com_velocity[-1, 0], res.angular_velocity[-1, 0]
    scale = abs(vt) + abs(spin) + vn
    assert abs(v[1]) <= 1e-9 * vn                                    # plastic
    assert v[0] == pytest.approx(vx, abs=1e-9 * scale)
    assert w_end * R == pytest.approx(w * R, abs=1e-9 * scale)
    E = res.energy
    ke0 = E["total"][0]
    assert np.diff(E["total"]).max() <= 1e-12 * ke0
    drop = E["total"][0] - E["total"][-1]
    assert drop - 0.5 * m * vn**2 == pytest.approx(E["friction"][-1], abs=1e-9 * ke0)
    assert np.nanmax(res.crosscheck) <= 1e-6


@pytest.mark.parametrize("angle", [15, 25, 60])
def test_oblique_impact_of_an_elastic_disk(angle):
    """An elastic 64-gon (E = 1e8 Pa, rho = 1000, the impact over ~120 steps) hits the
    floor at ``angle`` from the normal, mu = 0.2, and rebounds with e ~ 0.97.

    Rigid theory with that restitution has the contact point slide throughout above
    tan a = mu (1 + e)(1 + m R^2 / J) (a = 49.7 deg), and stick to zero tangential
    speed below. The elastic disk agrees above: at 60 deg every node slides throughout,
    and the tangential momentum change is mu times the normal one to 1e-6 (the
    Coulomb law on the forces and impulses, summed). Below, elasticity differs: the
    disk's tangential compliance stores energy that the contact gives back, and the
    contact point leaves with its slip reversed (Maw, Barber & Fawcett 1976), -0.26 vt
    at 15 deg and -0.50 vt at 25 deg here instead of 0; the impulse ratio stays
    below mu. Energy never rises by more than 2e-8 of itself in a step (1.1e-8 seen
    at 5 deg, the same on main: the force pushing out
    an accepted overlap, see tests/test_energy_balance.py)."""
    mu, vn = 0.2, 1.0
    vt = vn * np.tan(np.radians(angle))
    res, rig = _drop((vt, -vn), 0.0, mu, rigid=False, t_end=2e-3)
    v, w = res.com_velocity[-1, 0], res.angular_velocity[-1, 0]
    assert res.contact_force[-20:].max() == 0.0 and res.impulse[-20:].max() == 0.0   # it left
    dvx, dvy = v[0] - vt, v[1] + vn
    assert 0.9 * vn < v[1] < vn                                       # e ~ 0.97
    m, J = rig.mass_total, float(rig.inertia[0, 0])
    critical = np.degrees(np.arctan(mu * (1 + v[1] / vn) * (1 + m * R**2 / J)))
    if angle > critical:
        assert abs(dvx) == pytest.approx(mu * dvy, rel=1e-6)
    else:
        assert abs(dvx) < 0.9 * mu * dvy
        assert (v[0] + w * R) / vt < -0.2                             # the slip reversed
    E = res.energy
    assert np.diff(E["total"]).max() <= 2e-8 * E["total"][0]
    assert E["total"][0] - E["total"][-1] >= E["friction"][-1] > 0.0
    assert np.nanmax(res.crosscheck) <= 1e-6


def test_a_rigid_block_that_stops_within_a_step_stays_at_rest():
    """A rigid block sliding at v0 on a floor stops after T = v0 / (mu g), here within a
    step (dt = T / 200.5): then it stays at rest, and it has slid v0^2 / (2 mu g) to
    ``mu g dt^2`` (the last step decelerates linearly to rest at its end).

    On main the stopping step stuck the slip over the step, s3 = 0, which left the
    block at minus its speed at the step's start: it slid back and forth at
    +-0.0025 v0 for ever, with no energy lost."""
    from skfem import MeshQuad
    mu, v0 = 0.3, 1.0
    m = MeshQuad.init_tensor(np.linspace(0, 0.1, 11), np.linspace(0, 0.05, 6)).with_boundaries(
        {"bottom": lambda x: np.isclose(x[1], 0.0)})
    blk = sc.RigidBody(m, density=7850.0, model="plane_strain", velocity=(v0, 0.0))
    scene = sc.Scene([blk], [sc.Contact(blk, sc.RigidPlane(**FLOOR), surface_a="bottom",
                                        friction=mu)], gravity=(0.0, -G))
    T = v0 / (mu * G)
    dt = T / 200.5
    res = sc.simulate(scene, dt=dt, t_end=220 * dt, crosscheck=True)
    vx, x = res.com_velocity[:, 0, 0], res.com_position[:, 0, 0]
    after = res.t > T + dt
    assert after.sum() >= 10 and np.abs(vx[after]).max() <= 1e-9 * v0
    assert x[-1] - x[0] == pytest.approx(v0**2 / (2 * mu * G), abs=mu * G * dt**2)
    E = res.energy
    assert E["total"][0] - E["total"][-1] == pytest.approx(E["friction"][-1], rel=1e-9)
    assert np.nanmax(res.crosscheck) <= 1e-6
