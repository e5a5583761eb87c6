"""Rigid obstacles: planes, disks (outside and inside), user surfaces, moving obstacles."""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.model.meshes import bar

from conftest import UNIT

H = 0.05


def _wall_bar(n, mass="consistent", v=1.0):
    return sc.ElasticBody(bar(1.0, H, n), UNIT, model="plane_stress", thickness=1 / H,
                          velocity=(v, 0.0), mass=mass)


def _wall_run(n, cfl, mass="consistent", wall=None, v=1.0):
    body = _wall_bar(n, mass, v)
    wall = wall or sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0))
    scene = sc.Scene([body], contacts=[sc.Contact(body, wall, surface_a="right")])
    return sc.simulate(scene, dt=cfl / n, t_end=3.0, crosscheck=True)


def _rms(res, shift=0.0):
    tf, F = res.force_time, res.contact_force[:, 0]
    w = (tf >= 0.05 + shift) & (tf <= 1.95 + shift)
    return float(np.sqrt(np.mean((F[w] - 1.0) ** 2)))


def test_bar_on_a_rigid_wall_at_cfl_1():
    """L = E = rho = A = 1 at v0 = 1: the exact force is 1 for t in [0, 2]."""
    res = _wall_run(128, 1.0)
    E = res.energy["total"]
    assert 0.995 <= E[-1] / E[0] <= 1.001
    assert _rms(res) <= 0.01
    assert res.contact_force[res.force_time > 2.1, 0].max() == 0.0    # it left the wall
    assert res.com_velocity[-1, 0, 0] < -0.98                          # and bounced back
    assert res.crosscheck.max() <= 1e-6


def test_moving_wall_equals_moving_bar():
    """Galilean invariance: a wall approaching a resting bar at 1 gives the same force."""
    still = _wall_run(32, 1.0)
    moving = _wall_run(32, 1.0, v=0.0,
                       wall=sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0), velocity=(-1.0, 0.0)))
    assert np.abs(moving.contact_force - still.contact_force).max() <= 1e-9


def test_user_surface_equals_plane():
    plane = sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0))
    user = sc.ImplicitSurface(lambda x: x[0] - 1.0,
                              lambda x: np.vstack([np.ones(x.shape[1]), np.zeros(x.shape[1])]))
    a, b = _wall_run(16, 1.0, wall=plane), _wall_run(16, 1.0, wall=user)
    assert np.abs(a.contact_force - b.contact_force).max() <= 1e-12


@pytest.mark.parametrize("inside", [False, True])
def test_disk_obstacle_bounces_a_block_back(inside):
    mat = sc.Material(E=1000.0, nu=0.3, rho=1.0)
    if inside:   # a block inside a ring, moving out to the ring's wall at x = 2
        block = sc.ElasticBody(bar(0.4, 0.4, 4, 4, origin=(1.0, -0.2)), mat, velocity=(1.0, 0.0))
        disk = sc.RigidDisk(center=(0.0, 0.0), radius=1.6 + 1e-3, inside=True)
    else:        # a block moving toward a disk centred at x = 2
        block = sc.ElasticBody(bar(0.4, 0.4, 4, 4, origin=(0.9, -0.2)), mat, velocity=(1.0, 0.0))
        disk = sc.RigidDisk(center=(2.0, 0.0), radius=0.7)
    scene = sc.Scene([block], contacts=[sc.Contact(block, disk)])
    res = sc.simulate(scene, dt=2e-3, t_end=0.6, crosscheck=True)
    assert res.stats["lcp_solves"] > 0
    assert res.com_velocity[-1, 0, 0] < -0.8                    # bounced back
    assert abs(res.com_velocity[-1, 0, 1]) <= 1e-9              # symmetric: no sideways motion
    p = res.penetration.max()
    assert p <= 1e-3 * 0.1
    E = res.energy["total"]
    assert E.max() <= 1.001 * E[0]


def test_obstacle_arguments_are_checked():
    with pytest.raises(ValueError, match="radius"):
        sc.RigidDisk(radius=0.0)
    with pytest.raises(ValueError, match="normal"):
        sc.RigidPlane(normal=(0.0, 0.0))
    with pytest.raises(ValueError, match="g and grad"):
        sc.ImplicitSurface(1.0, None)


def test_a_check_point_at_a_containers_centre_runs():
    """At a disk's centre ``g`` is a cone: the library's own grad was refused by the
    finite-difference check, and a point exactly there gave NaN rows (0/0). The gap
    there is the radius in every direction, so the point is far open and the run must
    be the free flight."""
    import skfem
    import skfem_contact as sc
    mesh = skfem.MeshTri.init_symmetric().scaled(0.02)
    body = sc.RigidBody(mesh, density=1000.0, velocity=(0.1, 0.0))
    centre = mesh.p[:, 0]                        # a corner: a check point of the surface
    assert np.array_equal(centre, [0.0, 0.0])
    box = sc.RigidDisk(center=tuple(centre), radius=0.1, inside=True)
    assert np.all(np.isfinite(box.grad(centre[:, None])))
    res = sc.simulate(sc.Scene([body], [sc.Contact(body, box)]), dt=1e-3, t_end=0.1)
    assert np.allclose(res.com_velocity[:, 0], [0.1, 0.0], rtol=0, atol=1e-15)
    assert res.contact_force.max() == 0.0
