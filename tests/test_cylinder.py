"""The rigid cylinder obstacle (issue 15, obstacles): rows, motion, refusals and two scenes.

References, each independent of the code under test:

- the gap rows ``G = D_G U_G + D V + G0`` against a central difference of the
  exact distance to the wall, ``radius - |(I - a a^T)(x - p)|`` (its negative
  inside), on an oblique axis;
- a moving cylinder's gap rate against the difference of the exact gap in time;
- a rigid box resting across a cylinder: momentum balance, the contact's impulse
  over a time is the weight times the time;
- a rigid ball let go on the wall of a pipe (``inside=True``): frictionless, it is
  a pendulum of length ``|COM - axis|``, whose period is the elliptic integral's;
  it keeps to the wall (penetration round-off) and its energy never rises.
"""
import numpy as np
import pytest
import skfem
from scipy.optimize import brentq
from scipy.special import ellipk

import skfem_contact as sc
from skfem_contact.dynamics.system import System, linearize
from test_contact3d import UNIT, _free_box, _row_check, box

G = 9.81


def _wall_gap(point, axis, radius, inside):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    p = np.asarray(point, float)[:, None]

    def gap(x):
        d = x - p
        across = d - a[:, None] * (a @ d)
        return (-1.0 if inside else 1.0) * (radius - np.linalg.norm(across, axis=0))
    return gap


@pytest.mark.parametrize("inside", [False, True])
def test_cylinder_rows_are_the_derivatives_of_the_exact_gap(inside):
    b = _free_box()
    axis = (1.0, -2.0, 0.5)
    if inside:     # a pipe around the box, its axis through the box's centre
        point, radius = tuple(b.com + (0.01, 0.0, -0.02)), 0.6
    else:          # a roller under the box
        point, radius = tuple(b.com + (0.0, 0.1, -0.8)), 0.5
    cyl = sc.RigidCylinder(point=point, axis=axis, radius=radius, inside=inside)
    err = _row_check(sc.Scene([b], [sc.Contact(b, cyl)]), _wall_gap(point, axis, radius, inside),
                     b.size)
    assert err < 1e-7
    # it is the user's ImplicitSurface of the same distance, row for row
    gap = _wall_gap(point, axis, radius, inside)
    x = np.random.default_rng(0).normal(size=(3, 20))
    assert np.allclose(cyl.g(x), gap(x), rtol=0.0, atol=1e-15)


def test_a_moving_cylinder_gives_its_gap_rate():
    """The rows' rate is the exact gap's derivative along the cylinder's motion over the
    step (its constant velocity, or the secant of its prescribed position), and ``G0`` at
    time t is the exact gap of the cylinder moved to ``offset(t)``."""
    b = _free_box()
    for cyl in (sc.RigidCylinder(point=(0.1, 0.0, -0.6), axis=(0.0, 1.0, 0.2), radius=0.5,
                                 velocity=(0.3, -0.2, 0.5)),
                sc.RigidCylinder(point=(0.1, 0.0, -0.6), axis=(0.0, 1.0, 0.2), radius=0.5,
                                 position=lambda t: (0.1 * np.sin(t), 0.0, 0.2 * t * t))):
        system = System(sc.Scene([b], [sc.Contact(b, cyl)]))
        t, dt = 0.4, 1e-3
        geom = linearize(system, b.com[None], np.eye(3)[None], t=t, dt=dt)
        rows = np.argsort(geom.check)
        x = b.com[:, None] + b.r0[:, system.scene.contacts[0].check_vertices]
        v, h = cyl.step_velocity(t, dt), 1e-6

        def exact(s):       # the cylinder moved on by s along its step velocity
            return _wall_gap(cyl.point + cyl.offset(t) + s * v, cyl.axis, cyl.radius, False)(x)
        assert np.allclose(geom.G0[rows], exact(0.0), rtol=0.0, atol=1e-14)
        rate = (exact(h) - exact(-h)) / (2.0 * h)
        assert np.abs(geom.rate[rows] - rate).max() < 1e-8 * np.linalg.norm(v)


def test_cylinder_arguments_are_checked_naming_the_argument():
    with pytest.raises(ValueError, match="axis must be a nonzero direction"):
        sc.RigidCylinder(axis=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        sc.RigidCylinder(radius=0.0)
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        sc.RigidCylinder(radius=-1.0)
    with pytest.raises(ValueError, match="point must be three finite numbers.*RigidDisk"):
        sc.RigidCylinder(point=(0.0, 0.0))
    with pytest.raises(ValueError, match="axis must be three finite numbers"):
        sc.RigidCylinder(axis=(0.0, 1.0))
    with pytest.raises(ValueError, match="velocity must be three finite numbers"):
        sc.RigidCylinder(velocity=(1.0, 0.0))
    flat = sc.ElasticBody(skfem.MeshTri.init_symmetric(), UNIT)
    with pytest.raises(ValueError, match="b: a 3D obstacle cannot touch a 2D body"):
        sc.Contact(flat, sc.RigidCylinder())
    cyl = sc.RigidCylinder(axis=(0.0, 0.0, 5.0))
    with pytest.raises(AttributeError):
        cyl.radius = 2.0
    assert np.allclose(cyl.axis, [0.0, 0.0, 1.0])
    # a point on the axis: the gap is the radius every way across it, and the normal finite
    g, n = cyl._at(np.zeros((3, 1)), 0.0)
    assert g[0] == 1.0 and np.all(np.isfinite(n)) and abs(n[2, 0]) == 0.0


def test_a_scene_rescaled_by_1e6_gives_the_same_rows():
    """Scale-free: lengths times 1e6, the gaps times 1e6, the unit normals unchanged."""
    x = np.random.default_rng(1).normal(size=(3, 30))
    for inside in (False, True):
        a = sc.RigidCylinder(point=(0.1, 0.2, -0.3), axis=(1.0, 1.0, 0.3), radius=0.7,
                             inside=inside)
        b = sc.RigidCylinder(point=(1e5, 2e5, -3e5), axis=(1.0, 1.0, 0.3), radius=7e5,
                             inside=inside)
        (ga, na), (gb, nb) = a._at(x, 0.0), b._at(1e6 * x, 0.0)
        assert np.abs(gb - 1e6 * ga).max() < 1e-14 * 1e6 * np.abs(x).max()
        assert np.allclose(nb, na, rtol=0.0, atol=1e-12)


# -- a box resting across a cylinder: it carries the weight ------------------------------------
def test_a_rigid_box_resting_across_a_cylinder_carries_its_weight():
    """A rigid box (0.3 x 0.2 x 0.1, its middle row of bottom nodes on the top line of a
    horizontal cylinder of radius 0.5 along y) under gravity: the contact's impulse over
    the run equals the weight times the time plus the momentum gained (momentum
    balance), the box stays where it is, and nothing goes through the wall."""
    mesh = box(0.3, 0.2, 0.1, n=(2, 2, 1), origin=(-0.15, -0.1, 0.0))
    body = sc.RigidBody(mesh, density=1000.0)
    cyl = sc.RigidCylinder(point=(0.0, 0.0, -0.5), axis=(0.0, 1.0, 0.0), radius=0.5)
    dt, T = 1e-3, 0.2
    res = sc.simulate(sc.Scene([body], [sc.Contact(body, cyl)], gravity=(0.0, 0.0, -G)),
                      dt=dt, t_end=T)
    m = body.mass_total
    pulse = float(res.contact_force[1:, 0].sum() * dt + res.impulse[:, 0].sum())
    gained = m * (res.com_velocity[-1, 0, 2] - res.com_velocity[0, 0, 2])
    assert pulse > 0.0
    assert abs(pulse - (m * G * res.t[-1] + gained)) < 1e-10 * m * G * res.t[-1]
    assert abs(pulse / (m * G * res.t[-1]) - 1.0) < 1e-6          # it rests: all the weight
    assert np.abs(res.com_position[:, 0] - res.com_position[0, 0]).max() < 1e-6 * 0.3
    assert res.penetration.max() < 1e-9 * 0.1


def test_a_rigid_box_dropped_on_a_cylinder_lands_on_it():
    """Dropped from 0.02 m at 1 m/s (twenty steps away; the broad phase may leave a
    cylinder out while its signed distance keeps it far): the box must land, stop (a
    rigid body's impact is plastic) and balance its momentum with the contact's impulse."""
    mesh = box(0.3, 0.2, 0.1, n=(2, 2, 1), origin=(-0.15, -0.1, 0.02))
    body = sc.RigidBody(mesh, density=1000.0, velocity=(0.0, 0.0, -1.0))
    cyl = sc.RigidCylinder(point=(0.0, 0.0, -0.5), axis=(0.0, 1.0, 0.0), radius=0.5)
    dt = 1e-3
    res = sc.simulate(sc.Scene([body], [sc.Contact(body, cyl)], gravity=(0.0, 0.0, -G)),
                      dt=dt, t_end=0.1)
    m = body.mass_total
    pulse = float(res.contact_force[1:, 0].sum() * dt + res.impulse[:, 0].sum())
    gained = m * (res.com_velocity[-1, 0, 2] - res.com_velocity[0, 0, 2])
    assert pulse > m * 1.0                                   # it landed: more than m v0
    assert abs(pulse - (m * G * res.t[-1] + gained)) < 1e-10 * m * 1.0
    assert abs(res.com_velocity[-1, 0, 2]) < 1e-9            # and rests
    assert res.penetration.max() < 1e-9 * 0.1


# -- a ball in a pipe: a pendulum ------------------------------------------------------------------
def test_a_rigid_ball_in_a_pipe_swings_as_a_pendulum_and_keeps_to_the_wall():
    """A rigid ball (radius 0.2, ``init_ball(3)``, translating only) let go on the wall of
    a horizontal pipe (radius 1, ``inside=True``) 0.3 rad from the bottom, sliding along
    the axis at 0.3 m/s. Frictionless, its centre moves on a circle of radius
    ``L = |COM - axis|``: a pendulum of period ``4 sqrt(L / g) K(sin(theta0 / 2))``, and its
    axial momentum is kept (the wall's normal has no axial part).

    The ball is a polyhedron whose nodes meet the wall, so its centre's path is a
    little bumpy (|COM - axis| between 0.8000 and 0.8008 m) and each node that arrives
    takes a plastic jump (3 % of the swing's energy lost over a period at dt = 2 ms):
    the half period was 0.8 % long (+1.2 % at dt = 4 ms, -2.3 % and +1.4 % on
    ``init_ball(2)`` without and with rotation; a rotating polyhedral ball spins up,
    its normals miss the centre). Asserted: 1.5 %.
    """
    r, Rp, theta0, v_axial = 0.2, 1.0, 0.3, 0.3
    mesh = skfem.MeshTet1.init_ball(3).scaled(r)
    ball = sc.RigidBody(mesh, density=1000.0)
    u = np.array([np.sin(theta0), 0.0, -np.cos(theta0)])       # from the axis to the COM
    nodes = (mesh.p - ball.com[:, None])[[0, 2]]

    def outermost(L):       # the largest distance of a node from the axis, COM at L u
        return np.linalg.norm(L * u[[0, 2], None] + nodes, axis=0).max() - Rp
    # the COM at the distance that puts the ball's outermost node on the wall
    L = brentq(outermost, 0.5 * Rp, Rp, xtol=1e-15 * Rp, rtol=4.0 * np.finfo(float).eps)
    mesh = mesh.translated(tuple(L * u - ball.com))
    ball = sc.RigidBody(mesh, density=1000.0, rotation=False, velocity=(0.0, v_axial, 0.0))
    pipe = sc.RigidCylinder(point=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0), radius=Rp, inside=True)
    T_exact = 4.0 * np.sqrt(L / G) * ellipk(np.sin(theta0 / 2.0) ** 2)
    dt = 2e-3
    res = sc.simulate(sc.Scene([ball], [sc.Contact(ball, pipe)], gravity=(0.0, 0.0, -G)),
                      dt=dt, t_end=round(1.1 * T_exact / dt) * dt)
    assert res.contact_force.max() > 0.0
    x = res.com_position[:, 0, 0]
    # the two crossings of the bottom, x = 0, half a period apart (linear interpolation)
    k = np.flatnonzero(np.sign(x[1:]) != np.sign(x[:-1]))
    t0 = res.t[k] - x[k] * (res.t[k + 1] - res.t[k]) / (x[k + 1] - x[k])
    assert t0.size >= 2
    assert abs((t0[1] - t0[0]) / (T_exact / 2.0) - 1.0) < 0.015
    assert np.abs(res.com_velocity[:, 0, 1] - v_axial).max() < 1e-12 * v_axial
    rho = np.hypot(res.com_position[:, 0, 0], res.com_position[:, 0, 2])
    assert rho.min() > Rp - r - 1e-9 * r               # no node through the wall
    assert res.penetration.max() < 1e-9 * r
    E = res.energy["total"]
    assert (E - E[0]).max() <= 1e-12 * ball.mass_total * G * L * (1.0 - np.cos(theta0))
