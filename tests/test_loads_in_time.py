"""Loads and motions that vary in time (issue 16, item 2).

References, each independent of the code under test:

* a clamped one-element body (a 4-DOF spring-mass) under a traction ``p sin(W t)``:
  the textbook Newmark average-acceleration recurrence on its own K, M and load
  (the discrete scheme's exact answer, to round-off), and the modal solution of
  ``M u'' + K u = f sin(W t)`` (the continuous one, whose error must fall as
  ``dt^2``);
* the weighted residual of the time element written out with an explicit weight
  ``W(xi) = 1 + 5 xi^2`` (the paper's ``beta = 1/4, gamma = 1/2``) and integrated
  numerically: one step under a load quadratic in time;
* the energy balance ``kinetic + strain = initial + external work``, the work summed
  by the trapezoidal rule from the recorded nodal fields and the load (a force
  pulse) or the contact force and the plane's exact velocity (a pushing plane);
* momentum: the impulse of the load or of the plane against ``m dv``.
"""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import eigh

import skfem_contact as sc
from skfem_contact.dynamics.timestep import TimeElement
from skfem_contact.model.meshes import bar

MAT = sc.Material(E=1e6, nu=0.3, rho=1000.0)
P, OMEGA = 1e3, 2.0 * np.pi * 5.0        # traction amplitude (Pa), load frequency (rad/s)


def _spring_mass(load=None, **kw):
    """A unit square of one Q1 element, clamped on the left, pulled on the right."""
    load = load or (lambda t: (P * np.sin(OMEGA * t), 0.0))
    return sc.ElasticBody(bar(1.0, 1.0, 1, 1), MAT, model="plane_stress", supports={"left": "xy"},
                          tractions={"right": load}, **kw)


def _unit_load(body):
    """The free-DOF load vector of a unit traction along x on the right face (assembled
    here, not taken from the body's time loads)."""
    from skfem import FacetBasis, asm
    from skfem_contact.model.bodies import boundary_facets
    fb = FacetBasis(body.mesh, body.basis.elem, facets=boundary_facets(body.mesh, "right"))
    return asm(body.kinematics.load(np.array([1.0, 0.0])), fb)[body.free_dofs]


def _run(body, dt, t_end, **kw):
    V = [np.zeros(body.free_dofs.size)]
    sc.simulate(sc.Scene([body]), dt=dt, t_end=t_end,
                callback=lambda s, r: V.append(s.V.copy()), **kw)
    return np.array(V)


def _newmark(K, M, f, dt, n):
    """Average-acceleration Newmark from rest, equilibrium at every step's end."""
    u, v = np.zeros(K.shape[0]), np.zeros(K.shape[0])
    a = np.linalg.solve(M, f(0.0) - K @ u)
    out = [u]
    A = M + 0.25 * dt**2 * K
    for k in range(1, n + 1):
        a_new = np.linalg.solve(A, f(k * dt) - K @ (u + dt * v + 0.25 * dt**2 * a))
        u, v, a = u + dt * v + 0.25 * dt**2 * (a + a_new), v + 0.5 * dt * (a + a_new), a_new
        out.append(u)
    return np.array(out)


def _modal(K, M, b, t):
    """Exact ``u(t)`` of ``M u'' + K u = b P sin(W t)`` from rest (no resonance)."""
    lam, Phi = eigh(K, M)
    w = np.sqrt(lam)
    fk = Phi.T @ (P * b)
    q = fk[:, None] / (lam[:, None] - OMEGA**2) * (np.sin(OMEGA * t)[None]
                                                   - (OMEGA / w)[:, None] * np.sin(np.outer(w, t)))
    return (Phi @ q).T


def test_forced_vibration_is_the_newmark_recurrence_to_round_off():
    body = _spring_mass()
    K, M, b = body.K.toarray(), body.M.toarray(), _unit_load(body)
    dt, n = 2e-3, 150
    V = _run(body, dt, n * dt)
    ref = _newmark(K, M, lambda t: P * np.sin(OMEGA * t) * b, dt, n)
    assert np.abs(V - ref).max() <= 1e-10 * np.abs(ref).max()


@pytest.mark.parametrize("beta, gamma", [(0.5, 0.5), (0.25, 0.5)])
def test_forced_vibration_converges_at_second_order_to_the_exact_solution(beta, gamma):
    body = _spring_mass()
    K, M, b = body.K.toarray(), body.M.toarray(), _unit_load(body)
    w_max = np.sqrt(eigh(K, M, eigvals_only=True)[-1])
    T = 0.2
    errors = []
    for dt in (T / 100, T / 200, T / 400):
        assert w_max * dt < 2.0                   # the paper's pair: stable below 4
        V = _run(body, dt, T, beta=beta, gamma=gamma)
        t = np.arange(V.shape[0]) * dt
        exact = _modal(K, M, b, t)
        errors.append(np.abs(V - exact).max() / np.abs(exact).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert errors[0] < 0.05
    assert np.all((ratios > 3.6) & (ratios < 4.4)), (errors, ratios)


def test_the_load_rule_is_the_weighted_residual_of_the_paper_time_element():
    """One step of ``beta = 1/4, gamma = 1/2`` under ``F(t) = f (1 + 3 t/dt - 2 (t/dt)^2)``
    against ``int W (M u'' + K u - F) = 0`` with ``W = 1 + 5 xi^2`` (its moments are
    ``<xi> = 0 = gamma - 1/2`` and ``<xi^2> = 1/2 = 2 beta - gamma + 1/2``), integrated
    numerically: exact for a load quadratic over the step."""
    dt = 1e-3
    shape = lambda t: 1.0 + 3.0 * t / dt - 2.0 * (t / dt) ** 2
    body = _spring_mass(lambda t: (P * shape(t), 0.0))
    K, M, b = body.K.toarray(), body.M.toarray(), _unit_load(body)
    V = _run(body, dt, dt, beta=0.25, gamma=0.5)[-1]
    W = lambda xi: 1.0 + 5.0 * xi**2
    tau = lambda xi: 0.5 * dt * (1.0 + xi)
    mean = lambda g: quad(lambda xi: W(xi) * g(xi), -1.0, 1.0)[0] / quad(W, -1.0, 1.0)[0]
    assert mean(lambda xi: xi) == pytest.approx(0.0, abs=1e-14)
    assert mean(lambda xi: xi**2) == pytest.approx(0.5, rel=1e-12)
    # u = a tau^2 / 2 from rest: <M a + K u> = <F> gives a
    Fm = P * mean(lambda xi: shape(tau(xi))) * b
    tau2 = mean(lambda xi: tau(xi) ** 2)
    a = np.linalg.solve(M + 0.5 * tau2 * K, Fm)
    assert np.abs(V - 0.5 * a * dt**2).max() <= 1e-10 * np.abs(V).max()
    # the rule itself, for the record: the shape functions' W-moments
    assert TimeElement(dt=dt, beta=0.25, gamma=0.5).load_weights == ((0.25, 0.0), (0.5, 0.5), (0.25, 1.0))


def test_a_constant_load_given_as_a_function_gives_the_constant_answer():
    const = _run(_spring_mass(lambda t: (P, 0.0)), 1e-3, 0.05)
    body = sc.ElasticBody(bar(1.0, 1.0, 1, 1), MAT, model="plane_stress", supports={"left": "xy"},
                          tractions={"right": (P, 0.0)})
    assert np.abs(const - _run(body, 1e-3, 0.05)).max() <= 1e-12 * np.abs(const).max()
