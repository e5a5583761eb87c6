"""Coulomb friction in the step, against exact references (work in progress on branch friction).

References: a block sliding to rest on a plane (stops after v0^2 / (2 mu g) in time
v0 / (mu g)), a block on an incline (sticks for tan theta < mu, else accelerates at
g (sin theta - mu cos theta)), the energy dissipated by friction computed from the
forces against the drop of the total energy, and mu = 0 against frictionless contact.
"""
import numpy as np
import pytest
from skfem import MeshQuad

import skfem_contact as sc

G = 9.81


def _block(rigid, velocity=(0.0, 0.0)):
    m = MeshQuad.init_tensor(np.linspace(0, 0.1, 11), np.linspace(0, 0.05, 6)).with_boundaries(
        {"bottom": lambda x: np.isclose(x[1], 0.0)})
    if rigid:
        return sc.RigidBody(m, density=7850.0, model="plane_strain", velocity=velocity)
    return sc.ElasticBody(m, sc.Material(E=2e9, nu=0.3, rho=7850.0), model="plane_strain",
                          velocity=velocity)


@pytest.mark.parametrize("rigid", [True, False], ids=["rigid", "elastic"])
def test_a_block_slides_to_rest(rigid):
    mu, v0 = 0.3, 1.0
    blk = _block(rigid, (v0, 0.0))
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    scene = sc.Scene([blk], [sc.Contact(blk, floor, surface_a="bottom", friction=mu)],
                     gravity=(0.0, -G))
    T = v0 / (mu * G)
    dt = T / 200
    res = sc.simulate(scene, dt=dt, t_end=250 * dt)
    vx, x = res.com_velocity[:, 0, 0], res.com_position[:, 0, 0]
    stop = res.t[np.argmax(vx <= 1e-6 * v0)]
    assert stop == pytest.approx(T, abs=dt)
    assert x[-1] - x[0] == pytest.approx(v0**2 / (2 * mu * G), rel=1e-3 if not rigid else 1e-9)
    E = res.energy
    drop = E["total"][0] - E["total"][-1]
    assert E["friction"][-1] == pytest.approx(drop, rel=1e-4 if not rigid else 1e-9)


@pytest.mark.parametrize("theta, mu", [(0.2, 0.3), (0.4, 0.3)])
def test_a_rigid_block_on_an_incline_sticks_or_slides(theta, mu):
    """In the incline's frame: the floor flat, gravity tilted by theta."""
    blk = _block(True)
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    g = (G * np.sin(theta), -G * np.cos(theta))
    scene = sc.Scene([blk], [sc.Contact(blk, floor, surface_a="bottom", friction=mu)], gravity=g)
    dt = 1e-3
    res = sc.simulate(scene, dt=dt, t_end=100 * dt)
    a = res.com_velocity[-1, 0, 0] / res.t[-1]
    expected = max(G * (np.sin(theta) - mu * np.cos(theta)), 0.0)
    assert a == pytest.approx(expected, rel=1e-6, abs=1e-9 * G)


def test_frictionless_rows_on_the_frictional_path_give_the_frictionless_answer():
    """A frictional contact that never closes puts the scene on the frictional path, where
    the floor's contact (mu = 0) is a Coulomb problem with a zero cone: the answer is
    the frictionless LCP's, to the solvers' tolerance."""
    def run(mu_wall):
        blk = _block(False, (1.0, -0.1))
        floor = sc.RigidPlane(point=(0.0, -1e-4), normal=(0.0, 1.0))
        wall = sc.RigidPlane(point=(10.0, 0.0), normal=(-1.0, 0.0))
        scene = sc.Scene([blk], [sc.Contact(blk, floor, surface_a="bottom"),
                                 sc.Contact(blk, wall, friction=mu_wall)], gravity=(0.0, -G))
        return sc.simulate(scene, dt=1e-5, t_end=2e-3)
    plain, frictional = run(0.0), run(0.5)
    assert plain.friction_force is None and frictional.friction_force is not None
    scale = np.abs(plain.contact_force).max()
    assert np.abs(frictional.friction_force).max() <= 1e-8 * scale        # a zero cone
    assert np.abs(frictional.contact_force - plain.contact_force).max() <= 1e-7 * scale
    v = np.abs(plain.com_velocity).max()
    assert np.abs(frictional.com_velocity - plain.com_velocity).max() <= 1e-9 * v


@pytest.mark.parametrize("vt", [0.3, 0.6, 1.2])
def test_oblique_impact_of_a_rigid_disk_follows_rigid_body_theory(vt):
    """A rigid disk (J = m R^2 / 2) hits a floor at (vt, -vn); the rigid body's impact
    is plastic. Coulomb's law on the impulse: the contact point stops sliding if that
    needs a tangential impulse m u_t / 3 <= mu m vn (vt <= 3 mu vn), and then v_t =
    2 vt / 3; otherwise it slides throughout, v_t = vt - mu vn, omega = -2 mu vn / R.
    (The 64-gon's inertia is the polygon's: 1e-3 bounds.)"""
    from skfem import MeshTri
    R, mu, vn = 0.05, 0.2, 1.0
    m0 = MeshTri.init_circle(4)
    disk = sc.RigidBody(MeshTri(m0.p * R + np.array([[0.0], [R + 1e-4]]), m0.t), density=1000.0,
                        model="plane_strain", velocity=(vt, -vn))
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    res = sc.simulate(sc.Scene([disk], [sc.Contact(disk, floor, friction=mu)]), dt=1e-5, t_end=4e-4)
    v, w = res.com_velocity[-1, 0], res.angular_velocity[-1, 0]
    assert abs(v[1]) <= 1e-9 * vn                                   # plastic: no rebound
    if vt <= 3 * mu * vn:
        assert abs(v[0] + w * R) <= 1e-9 * vt                        # the contact point sticks
        assert v[0] == pytest.approx(2 * vt / 3, rel=1e-3)
    else:
        assert v[0] == pytest.approx(vt - mu * vn, rel=1e-9)         # slides: mu times Pn
        assert w == pytest.approx(-2 * mu * vn / R, rel=2e-3)
