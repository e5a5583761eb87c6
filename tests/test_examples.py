"""Every example runs and reproduces one number of an independent reference."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from skfem_contact.apps import paper

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _example(name):
    spec = importlib.util.spec_from_file_location(f"examples_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_example_is_tested():
    tested = {"bars", "sphere", "bar_on_wall", "three_bars", "bouncing_ball", "spinning_bar",
              "disks", "skfem_user", "anisotropic_block", "hammer", "pile", "friction_spinning_bar",
              "tumbling_cube", "ball_on_plate"}          # the 3D two: tests/test_output3d.py
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_bars_match_the_exact_wave_solution():
    p = paper.BARS
    c = np.sqrt(p["E"] / p["rho"])
    exact_force = p["rho"] * c * p["height"] * p["thickness"] * p["v0"] / 2    # 40.2 N
    _, row = _example("bars").run()
    assert row["plateau_force"] == pytest.approx(exact_force, rel=0.005)
    assert row["duration"] == pytest.approx(2 * p["L1"] / c, rel=0.02)


def test_sphere_sits_in_the_hertz_band():
    _, row = _example("sphere").run()
    F, T, _ = paper.hertz(0.1)
    assert 1.0 < row["max_force"] / F < 1.04            # FE a little above Hertz (Table 1)
    assert row["duration"] == pytest.approx(T, rel=0.05)


def test_bar_on_wall_force_is_one_for_two_seconds():
    res, s = _example("bar_on_wall").run()
    assert s["plateau_force"] == pytest.approx(1.0, rel=0.005)
    assert s["duration"] == pytest.approx(2.0, abs=0.05)
    assert s["final_velocity"] == pytest.approx(-1.0, abs=0.03)
    assert s["energy_ratio"] <= 1.0 + 1e-9


def test_three_bars_pass_the_momentum_to_the_last():
    res, s = _example("three_bars").run()
    before, after = s["momentum"]
    assert after == pytest.approx(before, rel=1e-12)                    # exact
    assert np.abs(s["final_velocities"] - [0.0, 0.0, 1.0]).max() < 0.05   # 1D wave theory


def test_bouncing_ball_never_gains_energy_and_matches_hertz_contact_time():
    ex = _example("bouncing_ball")
    res, s = ex.run()
    assert s["bounces"] == 4 and res.t[-1] < 2.0            # the callback ended the run
    m = res.scene.bodies[0].mass_total
    E = res.energy["total"]
    assert E.max() - E[0] <= 1e-3 * m * ex.G * ex.DROP
    assert np.all(np.diff(s["rebound_heights"]) < 0) and s["rebound_heights"][0] < ex.DROP
    Es = ex.MATERIAL.E / (1 - ex.MATERIAL.nu ** 2)
    v = np.sqrt(2 * ex.G * ex.DROP)
    d = (15 * m * v ** 2 / (16 * Es * np.sqrt(ex.R))) ** 0.4
    assert s["contact_time"] == pytest.approx(2.94 * d / v, rel=0.05)


def test_damped_ball_comes_to_rest_on_its_weight():
    res, s = _example("bouncing_ball").come_to_rest()
    assert s["bounces"] >= 3
    assert s["final_speed"] <= 1e-3                          # it lies still...
    assert s["force_over_weight"] == pytest.approx(1.0, rel=1e-3)   # ...on its weight: statics
    E = res.energy["total"]
    assert np.all(np.diff(E) <= 1e-12 * abs(E).max())        # damping only ever removes energy


def test_spinning_bar_spins_up_as_rigid_impact_theory_bounds():
    res, s = _example("spinning_bar").run()
    vy = res.com_velocity[:, 0, 1]
    assert np.abs(vy).max() <= 1e-12                 # frictionless wall: no y impulse
    gain = (s["spin_after"] - s["spin_before"]) / (s["rigid_spin_after"] - s["spin_before"])
    assert 0.9 < gain <= 1.0                         # below the rigid e = 1 spin-up
    # the wall does no work: the obstacle rows use the deformed levers
    assert s["max_energy_ratio"] <= 1.001


def test_disks_keep_momentum_and_part_along_the_line_of_centres():
    res, s = _example("disks").run()
    before, after = s["momentum"]
    assert np.abs(after - before).max() <= 1e-12 * np.abs(before).max()
    # the patch rolls while in contact: B turns past the rigid line of centres (23.58 deg) by
    # 1.2 deg, 24.81 / 24.78 deg (deformed / undeformed rows) on disks refined 5 times; the 23.64
    # deg of the undeformed rows refined 4 times (24.88 now) was that coarse mesh's error
    rigid = np.degrees(np.arcsin(0.4))
    assert 0.5 < s["angle_b"] - rigid <= 2.0
    assert s["max_energy_ratio"] <= 1.0 + 1e-9


def test_skfem_user_static_and_impact_match_simple_theory():
    ex = _example("skfem_user")
    _, s = ex.run()
    Ep = ex.E / (1 - ex.NU ** 2)
    beam = -1e6 * ex.HEIGHT * ex.LENGTH ** 3 / (3 * Ep * ex.HEIGHT ** 3 / 12)
    assert s["tip"] == pytest.approx(beam, rel=0.05)
    c = np.sqrt(Ep / ex.RHO)
    assert s["plateau_force"] == pytest.approx(ex.RHO * c * ex.HEIGHT * 1.0, rel=0.02)
    assert s["duration"] == pytest.approx(2 * ex.LENGTH / c, rel=0.03)


def test_hammer_gets_the_pulse_impulse_and_never_gains_energy():
    ex = _example("hammer")
    res, s = ex.run()
    # impulse-momentum over the pulse, to the trapezoidal rule's O(dt^2) (40 steps: 5e-4)
    assert s["v_pulse"] == pytest.approx(s["v_exact"], rel=1e-3)
    assert s["first_contact"] > ex.T_PULSE and s["peak_force"] > 0.0
    assert s["momentum_error"] <= 1e-3
    # the pulse's work is counted: the total never rises above round-off
    assert s["work"] == pytest.approx(0.5 * ex.MASS * s["v_exact"] ** 2, rel=2e-3)
    assert s["max_gain"] <= 1e-9


def test_anisotropic_block_lands_with_rho_c_a_v0_whichever_way_it_is_given():
    ex = _example("anisotropic_block")
    runs = {how: ex.land(how) for how in ("form", "material", "matrices")}
    _, s = runs["form"]
    assert s["plateau_force"] == pytest.approx(s["exact_force"], rel=2e-3)     # 1D wave theory
    F = runs["form"][0].contact_force
    for how in ("material", "matrices"):
        assert np.abs(runs[how][0].contact_force - F).max() <= 1e-12 * F.max()


def test_pile_keeps_newtons_law_for_the_whole_pile_and_gains_no_energy():
    ex = _example("pile")
    res, s = ex.run(steps=40)
    assert s["contacts"] == 30 * 29 // 2 + 3 * 30
    assert s["pairs_touching"] >= 3 and res.stats["lcp_solves"] == 40
    assert s["momentum_misfit"] <= 1e-12              # exact: floor, walls and gravity only
    assert s["energy_rise"] <= 1e-3


def test_friction_spinning_bar_follows_rigid_impact_theory_with_coulomb():
    """A rigid bar's plastic corner impact on a frictional wall: the velocities after it are
    the theory's (the corner slides: the tangential impulse is mu times the normal one)."""
    res, s = _example("friction_spinning_bar").run()
    assert s["state"] == "slip"
    assert np.abs(s["velocity"] - s["theory_velocity"]).max() <= 1e-9
    assert s["spin"] == pytest.approx(s["theory_spin"], rel=1e-9)
    assert s["crosscheck"] <= 1e-9 and s["energy_rises"] <= 1e-12 * res.energy["total"][0]
