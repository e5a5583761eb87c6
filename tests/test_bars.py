"""The paper's first example against the exact wave solution."""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.apps import paper

F_EXACT, T_EXACT = paper.bar_reference()


def test_reference_values_are_the_papers():
    assert F_EXACT == pytest.approx(40.2, abs=0.05)
    assert T_EXACT == pytest.approx(31.2e-6, abs=0.05e-6)


@pytest.fixture(scope="module")
def coarse_paper():
    return paper.run_bars(4, dt=2e-6, beta=0.25, gamma=0.5)


def test_coarse_paper_setting_follows_the_exact_force_then_separates(coarse_paper):
    res, row = coarse_paper
    assert row["plateau_force"] == pytest.approx(F_EXACT, rel=0.02)
    # 4 elements in bar 1 smear the unloading front over about one element transit h/c
    h_over_c = paper.BARS["L1"] / 4 / np.sqrt(paper.BARS["E"] / paper.BARS["rho"])
    assert abs(row["duration"] - T_EXACT) <= h_over_c
    F = res.contact_force[:, 0]
    after = (res.t > T_EXACT + 4e-6)
    assert np.any(F[after] == 0.0)                     # the bars separate
    assert res.stats["lcp_solves"] < res.stats["steps"]


def test_momentum_is_conserved_and_transferred(coarse_paper):
    res, _ = coarse_paper
    scene = paper.bar_scene(4)
    m = np.array([b.mass_total for b in scene.bodies])
    p = (m[None, :, None] * res.com_velocity).sum(axis=1)
    p0 = m[0] * paper.BARS["v0"]
    assert np.abs(p[:, 0] - p0).max() <= 1e-10 * p0
    assert np.abs(p[:, 1]).max() <= 1e-10 * p0
    # exact: bar 1 stops, bar 2 carries the momentum
    assert abs(res.com_velocity[-1, 0, 0]) <= 0.05 * paper.BARS["v0"]


@pytest.fixture(scope="module", params=[32, 64])
def refined(request):
    return paper.run_bars(request.param)


def test_refined_cfl1_matches_the_exact_solution(refined):
    res, row = refined
    assert row["cfl"] == pytest.approx(1.0)
    assert row["plateau_force"] == pytest.approx(F_EXACT, rel=0.01)
    assert row["duration"] == pytest.approx(T_EXACT, rel=0.015)
    assert 0.995 <= row["energy_ratio"] <= 1.001
    assert row["force_rms_error"] <= 0.01


def test_qp_and_lemke_agree_on_every_step(refined):
    res, row = refined
    assert res.stats["lcp_solves"] > 10
    assert row["qp_lemke_max_diff"] <= 1e-6
    assert res.residual.max() <= 1e-8


def test_whole_run_with_lemke_matches_the_qp_run():
    r_qp, _ = paper.run_bars(16, crosscheck=False)
    r_lk, _ = paper.run_bars(16, solver="lemke", crosscheck=False)
    scale = np.abs(r_qp.contact_force).max()
    assert np.abs(r_qp.contact_force - r_lk.contact_force).max() <= 1e-6 * scale
    assert {name for s in r_lk.solver for name in s.split("+")} <= {"lemke", "warm", ""}


def test_refining_at_fixed_dt_gets_worse():
    """The Courant number matters more than the mesh: finer mesh at a fixed dt is worse."""
    dt = paper.cfl_dt(16)
    _, at_cfl = paper.run_bars(16, dt=dt)
    _, fixed = paper.run_bars(128, dt=dt)                  # CFL 8
    _, converged = paper.run_bars(128)                     # CFL 1
    assert fixed["force_rms_error"] > at_cfl["force_rms_error"]
    assert fixed["force_rms_error"] > 10 * converged["force_rms_error"]


def test_penetration_and_residual_are_recorded_every_step(coarse_paper):
    res, _ = coarse_paper
    n = res.t.size
    assert res.penetration.shape == (n,) and res.residual.shape == (n,) and len(res.solver) == n
    assert res.penetration.max() <= 1e-9 * 0.01
    # "warm": a guessed active set, solved exactly and checked, no backend call; every
    # step with a contact force names who answered it
    names = [set(s.split("+")) for s in res.solver if s]
    assert set().union(*names) <= {sc.lcp.DEFAULT_SOLVER, "warm"}
    assert all(s for s, f in zip(res.solver, res.contact_force) if np.any(f != 0.0))
