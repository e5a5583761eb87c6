"""The time element: our K* recurrence against the paper's weighted residual, and stability."""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.dynamics.timestep import TimeElement


def _weight(beta, gamma):
    """Point weights W at eta = -1, 0, 1 with the moments beta, gamma of eqs 96-97."""
    m1, m2 = gamma - 0.5, 2 * beta - gamma + 0.5          # <eta>, <eta^2>
    w = np.array([(m2 - m1) / 2, 1 - m2, (m2 + m1) / 2])
    eta = np.array([-1.0, 0.0, 1.0])
    assert np.sum(w * eta * (1 + eta) / 2) == pytest.approx(beta)
    assert np.sum(w * (eta + 0.5)) == pytest.approx(gamma)
    return eta, w


@pytest.mark.parametrize("beta,gamma", [(0.25, 0.5), (0.5, 0.5), (0.3, 0.6), (0.45, 0.55)])
def test_kstar_recurrence_matches_the_weighted_residual(beta, gamma):
    """Eqs 70-75 directly: V quadratic through V1, V2, V3, V2 eliminated by the initial
    velocity, int W (m Vdd + k V - f) = 0 solved for V3 by quadrature; eq. 102 must agree."""
    m, k, f, dt, V1, Vd1 = 2.0, 7.0, 0.3, 0.37, 0.11, -0.8
    eta, wq = _weight(beta, gamma)
    N = np.array([-eta * (1 - eta) / 2, (1 - eta) * (1 + eta), eta * (1 + eta) / 2])

    def residual(V3):
        V2 = dt / 4 * Vd1 + 0.75 * V1 + 0.25 * V3     # from Vdot(0) = Vd1
        V = N.T @ [V1, V2, V3]
        Vdd = (2 / dt) ** 2 * (V1 - 2 * V2 + V3)
        return np.sum(wq * (m * Vdd + k * V - f))

    V3_ref = -residual(0.0) / (residual(1.0) - residual(0.0))
    te = TimeElement(dt=dt, beta=beta, gamma=gamma)
    Ks = 2 / dt**2 * m + te.theta2 * k
    rhs = f + (Ks - k) * V1 + dt * (Ks - te.velocity_coef * k) * Vd1
    assert Ks == pytest.approx(0.5 * ((2 / dt) ** 2 * m + (beta + gamma / 2 + 0.25) * k))
    assert rhs / Ks == pytest.approx(V3_ref, rel=1e-12)


def _newmark_amplification(omega_dt, beta_n, gamma_n):
    w2 = omega_dt**2
    # Newmark: a_{n+1} from u_{n+1} = u + h v + h^2((1/2 - b) a_n + b a_{n+1}); state (u, hv, h^2 a)
    M = np.array([[1, 1, 0.5 - beta_n], [0, 1, 1 - gamma_n], [0, 0, 0]], float)
    L = np.array([[1, 0, -beta_n], [0, 1, -gamma_n], [w2, 0, 1]], float)
    return np.linalg.solve(L, M)


@pytest.mark.parametrize("beta,gamma", [(0.25, 0.5), (0.5, 0.5), (0.3, 0.7)])
def test_spectrally_newmark(beta, gamma):
    """The nonzero eigenvalues equal Newmark's with beta_N = theta2/2, gamma_N = theta1."""
    te = TimeElement(dt=1.0, beta=beta, gamma=gamma)
    for wdt in (0.1, 1.0, 2.5, 3.9):
        ours = np.sort_complex(np.linalg.eigvals(te.amplification(wdt)))
        nm = np.linalg.eigvals(_newmark_amplification(wdt, te.theta2 / 2, te.theta1))
        nm = np.sort_complex(nm[np.argsort(np.abs(nm))][1:])
        assert np.allclose(ours, nm, atol=1e-12)


def test_paper_pair_is_stable_only_to_omega_dt_4():
    te = TimeElement(dt=1.0, beta=0.25, gamma=0.5)
    rho = lambda w: max(abs(np.linalg.eigvals(te.amplification(w))))
    assert te.omega_dt_limit == pytest.approx(4.0)
    assert all(rho(w) <= 1 + 1e-12 for w in np.linspace(0.01, 3.99, 200))
    assert rho(4.1) > 1.2          # the formulation note's 1.25 at 4.1
    assert rho(3.9) == pytest.approx(1.0, abs=1e-12)


def test_default_is_unconditionally_stable():
    te = TimeElement(dt=1.0)
    assert te.unconditionally_stable and te.omega_dt_limit == np.inf
    for w in np.logspace(-2, 4, 60):
        assert max(abs(np.linalg.eigvals(te.amplification(w)))) == pytest.approx(1.0, abs=1e-10)


def test_gamma_below_half_refused():
    with pytest.raises(ValueError, match="gamma"):
        TimeElement(dt=1e-3, beta=0.25, gamma=0.4)


def test_the_limit_itself_is_unstable_and_refused():
    """At omega dt = 4 the amplification has a double eigenvalue -1: linear growth."""
    te = TimeElement(dt=1.0, beta=0.25, gamma=0.5)
    A = te.amplification(4.0)
    assert np.allclose(np.linalg.eigvals(A), [-1.0, -1.0])
    growth = np.linalg.norm(np.linalg.matrix_power(A, 1000), 2)
    assert growth > 100                     # grows linearly, not bounded
    with pytest.raises(sc.StabilityError, match="reaches or exceeds"):
        te.check_stable(4.0)
    te.check_stable(4.0 * (1 - 1e-6))
