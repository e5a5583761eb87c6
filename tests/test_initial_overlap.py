"""The t = 0 checks judge the bodies as given, initial fields included (a new user's trial).

The overlap check read the rows' ``G0`` alone, which is the gap less ``D V``: a bar
pre-compressed towards a wall it just touches was refused, one pre-stretched 2e-6 m into
it was accepted (and blew up at step 1). The reference is the node positions ``x + u0``.
"""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.model.meshes import bar

MAT = sc.Material(E=0.206e12, nu=0.0, rho=0.785e4)
L, H, EPS = 0.1, 0.01, 1e-4


def _bar(sign, origin=(0.0, 0.0)):
    return sc.ElasticBody(bar(L, H, 20, origin=origin), MAT, model="plane_stress", thickness=0.02,
                          initial_displacement=lambda x: np.vstack([sign * EPS * x[0], 0 * x[1]]))


def _left_end(body):
    return float((body.mesh.p[0] + body.initial_displacement[0]).min())


def test_a_bar_pressed_against_a_wall_it_touches_is_accepted():
    body = _bar(-1.0)                               # compressed towards x = 0, its end stays there
    assert abs(_left_end(body)) <= 1e-15
    scene = sc.Scene([body], [sc.Contact(body, sc.RigidPlane((0.0, 0.0), (1.0, 0.0)), surface_a="left")])
    stepper, state, geom = sc.prepare(scene, 1e-8)
    assert geom.gap(state.V).max() <= 1e-9 * body.h_min


@pytest.mark.parametrize("wall", [2e-6, 5e-5])
def test_a_bar_stretched_into_a_wall_is_refused_with_its_depth(wall):
    body = _bar(+1.0)                               # its end at x = 0, the wall further in
    depth = wall - _left_end(body)
    scene = sc.Scene([body], [sc.Contact(body, sc.RigidPlane((wall, 0.0), (1.0, 0.0)), surface_a="left")])
    with pytest.raises(ValueError, match="scene: bodies overlap at t = 0 by") as err:
        sc.prepare(scene, 1e-8)
    said = float(str(err.value).split(" by ")[1].split(" m")[0])
    assert said == pytest.approx(depth, rel=1e-2)


def test_two_bars_overlapping_through_a_prestrain_are_refused_with_the_true_depth():
    a = _bar(+1.0)                                  # stretched: its right end at L (1 + EPS)
    b = sc.ElasticBody(bar(L, H, 20, origin=(L, 0.0)), MAT, model="plane_stress", thickness=0.02)
    depth = float((a.mesh.p[0] + a.initial_displacement[0]).max()) - L
    scene = sc.Scene([a, b], [sc.Contact(a, b, surface_a="right", surface_b="left")])
    with pytest.raises(ValueError, match="overlap at t = 0") as err:
        sc.prepare(scene, 1e-8)
    assert float(str(err.value).split(" by ")[1].split(" m")[0]) == pytest.approx(depth, rel=1e-2)


def test_redistribution_is_refused_in_3d():
    from skfem import MeshHex
    mesh = MeshHex.init_tensor(*[np.linspace(0.0, 0.1, 3)] * 3)
    body = sc.ElasticBody(mesh, sc.Material(E=1e6, nu=0.3, rho=1e3), velocity=(0.0, 0.0, -1.0))
    scene = sc.Scene([body], [sc.Contact(body, sc.RigidPlane((0.0, 0.0, -1e-3), (0.0, 0.0, 1.0)))])
    with pytest.raises(ValueError, match="impact='redistribution' is plane and axisymmetric only"):
        sc.simulate(scene, dt=1e-4, t_end=1e-3, impact="redistribution")
    sc.simulate(scene, dt=1e-4, t_end=1e-3)          # the default law runs
