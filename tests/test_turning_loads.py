"""A load fixed in space on a turning body: second order in time, like the rest of the step.

A free, stiff block pushed by a constant traction on one face only (off-centre, no
contact) spins up as a rigid body: ``J theta'' = (R(theta) r) x F``, integrated here by
scipy to 1e-12. The step turns such a load into the body frame at the rotation of the
load weights' centroid (``Stepper._load_rotation``); turned at the step's start, the
torque lagged by half a step and the spin's error halved with dt (first order: 4.0e-4,
2.0e-4, 1.0e-4 rad at dt = 4, 2, 1 ms in 2D; a new user's trial). Momentum is the
load's impulse exactly either way.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from skfem import MeshHex, MeshQuad

import skfem_contact as sc

RHO, T_END, LEVER = 100.0, 0.2, 0.2


def _rigid_angle(J, torque_arm_force):
    """The angle at ``T_END`` of a rigid body, lever ``LEVER`` at angle 0, pushed across it."""
    def ode(t, y):
        return [y[1], LEVER * np.cos(y[0]) * torque_arm_force / J]
    return solve_ivp(ode, (0.0, T_END), [0.0, 0.0], rtol=1e-12, atol=1e-14).y[0, -1]


def _angle_2d(dt):
    mesh = MeshQuad.init_tensor(np.linspace(-0.2, 0.2, 9), np.linspace(-0.1, 0.1, 5))
    body = sc.ElasticBody(mesh.with_boundaries({"right": lambda x: np.isclose(x[0], 0.2)}),
                          sc.Material(E=1e9, nu=0.3, rho=RHO), tractions={"right": (0.0, 100.0)})
    res = sc.simulate(sc.Scene([body]), dt=dt, t_end=T_END)
    m = RHO * 0.4 * 0.2
    assert np.allclose(res.momentum[-1], (0.0, 100.0 * 0.2 * res.t[-1]), rtol=1e-12, atol=1e-15)
    return res.rotation[-1, 0], _rigid_angle(m * (0.4**2 + 0.2**2) / 12, 100.0 * 0.2)


def _angle_3d(dt):
    mesh = MeshHex.init_tensor(np.linspace(-0.2, 0.2, 5), np.linspace(-0.05, 0.05, 2),
                               np.linspace(-0.1, 0.1, 3))
    body = sc.ElasticBody(mesh.with_boundaries({"right": lambda x: np.isclose(x[0], 0.2)}),
                          sc.Material(E=1e9, nu=0.3, rho=RHO),
                          tractions={"right": (0.0, 0.0, 100.0)})
    res = sc.simulate(sc.Scene([body]), dt=dt, t_end=T_END)
    R = res.rotation[-1, 0]
    m = RHO * 0.4 * 0.1 * 0.2
    # about -y: x turns into z
    return np.arctan2(R[2, 0], R[0, 0]), _rigid_angle(m * (0.4**2 + 0.2**2) / 12, 100.0 * 0.02)


@pytest.mark.parametrize("angle", [_angle_2d, _angle_3d], ids=["2D", "3D"])
def test_an_off_centre_load_spins_a_body_to_second_order(angle):
    errors = []
    for dt in (4e-3, 2e-3):
        got, ref = angle(dt)
        assert ref > 0.3                              # a real turn, not a small angle
        errors.append(abs(got - ref))
    assert errors[0] <= 1e-4 * ref                     # main: 4.0e-4 rad of 0.59 (2D)
    assert errors[0] / errors[1] >= 3.5                # second order (main: 1.97)



@pytest.mark.parametrize("dim", [2, 3])
def test_a_frame_that_does_not_spin_keeps_its_loads_as_turned_by_zero(dim):
    """The shortcut: where no frame's spin entry of ``Udot`` is non-zero, the loads are
    turned at ``state.theta`` itself; against the skip off (turned by the step's zero
    spin through ``advance_poses``) the rotations and the loads are the same, bit for bit,
    for a body that translates under an off-centre load (its frame can turn)."""
    if dim == 2:
        mesh = MeshQuad.init_tensor(np.linspace(-0.2, 0.2, 5), np.linspace(-0.1, 0.1, 3))
        v, f = (1.0, -0.5), (0.0, 100.0)
    else:
        mesh = MeshHex.init_tensor(np.linspace(-0.2, 0.2, 3), np.linspace(-0.05, 0.05, 2),
                                   np.linspace(-0.1, 0.1, 2))
        v, f = (1.0, -0.5, 0.25), (0.0, 0.0, 100.0)
    body = sc.ElasticBody(mesh.with_boundaries({"right": lambda x: np.isclose(x[0], 0.2)}),
                          sc.Material(E=1e9, nu=0.3, rho=RHO), velocity=v, tractions={"right": f})
    stepper, state, _ = sc.prepare(sc.Scene([body]), 1e-3)
    assert stepper._spin_dofs.size and state.Udot.any() and not state.Udot[stepper._spin_dofs].any()
    short = stepper._load_rotation(state)
    assert short is state.theta
    off = stepper.system.advance_poses(state, (stepper._load_time * stepper.te.dt) * state.Udot)[1]
    assert np.array_equal(np.asarray(off), np.asarray(short))
    for a, b in zip(stepper.system.loads(short), stepper.system.loads(off)):
        assert np.array_equal(a, b)
