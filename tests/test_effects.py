"""Only the effects a scene calls for are built and stepped, on one code path."""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.model import meshes
from skfem_contact.apps import paper
from skfem_contact.model.meshes import bar
from skfem_contact.dynamics.system import System

from conftest import UNIT

H = 0.05


def test_free_flight_far_from_an_obstacle_solves_no_lcp_and_matches_full_search():
    mat = sc.Material(E=1000.0, nu=0.3, rho=1.0)
    body = sc.ElasticBody(bar(1.0, 0.2, 8, 2), mat, velocity=(1.0, 0.5), angular_velocity=3.0)
    wall = sc.RigidPlane(point=(50.0, 0.0), normal=(-1.0, 0.0))
    scene = sc.Scene([body], contacts=[sc.Contact(body, wall)])
    broad = sc.simulate(scene, dt=1e-3, t_end=1.0)
    full = sc.simulate(scene, dt=1e-3, t_end=1.0, search="all")
    assert broad.stats["lcp_solves"] == 0 and full.stats["lcp_solves"] == 0
    assert np.abs(broad.com_position - full.com_position).max() <= 1e-10
    assert np.abs(broad.rotation - full.rotation).max() <= 1e-10


def test_broad_search_changes_nothing_when_contact_happens():
    a = sc.simulate(paper.bar_scene(8), dt=paper.cfl_dt(8), t_end=paper.whole_steps(1e-4, paper.cfl_dt(8)))
    b = sc.simulate(paper.bar_scene(8), dt=paper.cfl_dt(8), t_end=paper.whole_steps(1e-4, paper.cfl_dt(8)), search="all")
    assert a.stats["lcp_solves"] > 0
    assert np.abs(a.contact_force - b.contact_force).max() <= 1e-10 * b.contact_force.max()


def test_the_papers_bars_run_without_rotation_and_the_sphere_with_one_rigid_dof():
    assert System(paper.bar_scene(4)).labels == [("x", "y"), ("x", "y")]
    sphere = paper.sphere_scene(meshes.half_disk_paper(), 0.1)
    assert System(sphere).labels == [("y",)]
    eff = sphere.effects()["bodies"][0]
    assert eff["rigid"] == ["y"] and not eff["rotation"] and "axisymmetric" in eff["rotation_why"]


def test_effects_report_says_why():
    eff = paper.bar_scene(4).effects()
    assert eff["contact"] and all(not b["rotation"] for b in eff["bodies"])
    assert all("collinear" in b["rotation_why"] for b in eff["bodies"])
    fixed = sc.ElasticBody(bar(1.0, 0.2, 4), UNIT, supports={"left": "xy"})
    e = sc.Scene([fixed]).effects()["bodies"][0]
    assert e["rigid"] == [] and not e["mean_axis"] and "supported" in e["rotation_why"]


def test_jumps_switch_and_impulse_statistics():
    on = sc.simulate(paper.bar_scene(8), dt=paper.cfl_dt(8), t_end=paper.whole_steps(1e-4, paper.cfl_dt(8)))
    off = sc.simulate(paper.bar_scene(8), dt=paper.cfl_dt(8), t_end=paper.whole_steps(1e-4, paper.cfl_dt(8)), jumps=False)
    assert on.stats["impulses"] > 0 and off.stats["impulses"] == 0
    assert off.impulse.max() == 0.0
    # without jumps the force chatters step to step (the formulation note's finding)
    w = slice(3, 14)
    assert np.std(off.contact_force[w, 0]) > 3 * np.std(on.contact_force[w, 0])


def _hammer(m, n=128):
    rod = sc.ElasticBody(bar(1.0, H, n), UNIT, model="plane_stress", thickness=1 / H)
    hammer = sc.RigidBody(bar(0.1, H, 1, 1, origin=(-0.1, 0.0)), mass=m, model="plane_stress",
                          thickness=1 / H, velocity=(1.0, 0.0))
    scene = sc.Scene([hammer, rod], contacts=[sc.Contact(hammer, rod, "right", "left")])
    return scene, sc.simulate(scene, dt=1.0 / n, t_end=2.5, crosscheck=True)


@pytest.mark.parametrize("m", [1.0, 0.5])
def test_rigid_mass_striking_a_bar_matches_the_wave_solution(m):
    """F(t) = Z v0 exp(-Z t / m), Z = rho c A = 1, until the reflection returns at 2L/c = 2."""
    scene, res = _hammer(m)
    assert System(scene).labels[0] == ("x", "y") and scene.bodies[0].free_dofs.size == 0
    tf, F = res.force_time, res.contact_force[:, 0]
    w = (tf > 0.05) & (tf < 1.95)
    assert np.sqrt(np.mean((F[w] - np.exp(-tf[w] / m)) ** 2)) <= 0.01
    assert res.crosscheck.max() <= 1e-6
    p = sum(b.mass_total * res.com_velocity[:, i, 0] for i, b in enumerate(scene.bodies))
    assert np.abs(p - m).max() <= 1e-10 * m


def test_rigid_body_arguments():
    with pytest.raises(ValueError, match="density"):
        sc.RigidBody(bar(1.0, 1.0, 1, 1))
    with pytest.raises(ValueError, match="mass"):
        sc.RigidBody(bar(1.0, 1.0, 1, 1), mass=-1.0)


def test_rigid_body_from_a_polygon_has_exact_mass_properties_and_lands_plastically():
    square = [(0.0, 0.0), (0.2, 0.0), (0.2, 0.2), (0.0, 0.2)]
    box = sc.RigidBody(square, density=5.0, velocity=(0.0, -1.0), angular_velocity=0.5)
    m = 5.0 * 0.2 * 0.2
    J = System(sc.Scene([box])).M0[2, 2]
    assert box.mass_total == pytest.approx(m, rel=1e-12)
    assert J == pytest.approx(m * 0.2**2 / 6.0, rel=1e-12)               # square plate about its COM
    floor = sc.RigidPlane(point=(0.0, -0.05), normal=(0.0, 1.0))
    res = sc.simulate(sc.Scene([box], contacts=[sc.Contact(box, floor, "surface")]),
                      dt=1e-3, t_end=0.2, crosscheck=True)
    # rigid on rigid: the velocity jump stops the contact point's approach (eq. 69) and no
    # elasticity gives it back, so the box lands plastically and stays down
    assert res.stats["lcp_solves"] > 0 and abs(res.com_velocity[-1, 0, 1]) <= 1e-9
    assert res.penetration.max() <= 1e-12
    E = res.energy["total"]
    assert E[-1] < E[0] and E.max() <= E[0] * (1 + 1e-12) and res.crosscheck.max() <= 1e-6
    with pytest.raises(ValueError, match="convex"):
        sc.RigidBody([(0, 0), (1, 0), (0.2, 0.2), (0, 1)], density=1.0)
