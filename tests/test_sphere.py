"""The paper's second example against Hertz, and axisymmetric bodies."""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.model import meshes
from skfem_contact.apps import paper
from skfem_contact.dynamics.system import System


@pytest.fixture(scope="module")
def graded():
    return meshes.half_disk(paper.SPHERE["R"], h_contact=0.03)


@pytest.fixture(scope="module")
def runs(graded):
    return {v0: paper.run_sphere(graded, v0, "graded") for v0 in (0.1, 0.3)}


def test_mesh_resolves_the_contact_radius(graded):
    _, _, delta = paper.hertz(0.1)
    a = np.sqrt(paper.SPHERE["R"] * delta)
    assert a == pytest.approx(0.26, abs=0.01)
    assert meshes.node_count_within(graded, "surface", (0.0, -paper.SPHERE["R"]), a) >= 8


def test_hertz_closed_form_matches_the_papers_table():
    for v0, (hF, _, hT, _) in paper.TABLE1.items():
        F, T, _ = paper.hertz(v0)
        assert F == pytest.approx(hF, rel=0.005)
        assert T == pytest.approx(hT, rel=0.005)
    t = np.linspace(0, 0.5, 5001)
    F = paper.hertz_history(0.1, t)
    assert F.max() == pytest.approx(paper.hertz(0.1)[0], rel=1e-4)


@pytest.mark.parametrize("v0,tol_F,tol_T", [(0.1, 0.025, 0.03), (0.3, 0.04, 0.04)])
def test_converged_mesh_agrees_with_hertz(runs, v0, tol_F, tol_T):
    res, row = runs[v0]
    assert row["complete"]
    assert row["max_force"] == pytest.approx(row["hertz_max_force"], rel=tol_F)
    assert row["duration"] == pytest.approx(row["hertz_duration"], rel=tol_T)
    # FE sits above Hertz (Hertz neglects the finite radius), as a careful prototype found
    assert row["max_force"] > row["hertz_max_force"]


@pytest.mark.parametrize("v0", [0.1, 0.3])
def test_qp_and_lemke_agree_and_steps_are_clean(runs, v0):
    res, row = runs[v0]
    assert res.stats["lcp_solves"] > 100
    assert row["qp_lemke_max_diff"] <= 1e-6
    assert res.residual.max() <= 1e-8
    assert res.penetration.max() <= 1e-9 * paper.SPHERE["R"]


def test_axisymmetric_sphere_has_one_rigid_dof(graded):
    scene = paper.sphere_scene(graded, 0.1)
    assert System(scene).labels == [("y",)]
    ball = scene.bodies[0]
    axis_nodes = np.nonzero(graded.p[0] == 0.0)[0]
    assert np.all(np.isin(ball.node_dofs[0, axis_nodes], ball.fixed_dofs))   # u_r = 0 on the axis
    exact = paper.SPHERE["rho"] * 4 / 3 * np.pi * paper.SPHERE["R"] ** 3
    assert ball.mass_total == pytest.approx(exact, rel=0.005)               # total over 2 pi


def test_high_speed_converges_under_refinement():
    """v0 = 3 (a/R ~ 0.2): Hertz is no sharp reference; the FE values converge."""
    rows = [paper.run_sphere(meshes.half_disk(5.0, h_contact=h), 3.0, f"h={h}", crosscheck=False)[1]
            for h in (0.06, 0.03, 0.015)]
    F = np.array([r["max_force"] for r in rows])
    T = np.array([r["duration"] for r in rows])
    assert abs(F[2] / F[1] - 1) <= 0.01 and abs(T[2] / T[1] - 1) <= 0.01
    assert 1.05 < F[2] / rows[2]["hertz_max_force"] < 1.12          # the +8-10% of the prototype


def test_axisymmetric_stiffness_is_exact_for_linear_fields():
    """u = (a r, b z): e_rr = e_tt = a, e_zz = b; energy density is uniform."""
    mat = sc.Material(E=7.0, nu=0.3, rho=1.0)
    mesh = meshes.half_disk_paper(2.0)
    body = sc.ElasticBody(mesh, mat, model="axisymmetric")
    a, b = 0.01, -0.02
    x = body.basis.doflocs
    u = np.zeros(body.basis.N)
    u[0::2], u[1::2] = a * x[0, 0::2], b * x[1, 1::2]
    lam, mu = mat.lame("axisymmetric")
    density = 0.5 * lam * (2 * a + b) ** 2 + mu * (2 * a**2 + b**2)
    volume = body.mass_total / mat.rho
    assert 0.5 * u @ (body.K_full @ u) == pytest.approx(density * volume, rel=1e-12)


def test_ball_dropped_under_gravity_bounces_without_gaining_energy():
    R, drop = 1.0, 0.05
    ball = sc.ElasticBody(meshes.half_disk_paper(R), sc.Material(E=1e5, nu=0.3, rho=1.0),
                          model="axisymmetric")
    floor = sc.RigidPlane(point=(0.0, -R - drop), normal=(0.0, 1.0))
    scene = sc.Scene([ball], contacts=[sc.Contact(ball, floor, surface_a="surface")],
                     gravity=(0.0, -9.81))
    res = sc.simulate(scene, dt=1e-3, t_end=1.5, crosscheck=True)
    on = res.contact_force[:, 0] > 0
    assert np.sum(on[1:] & ~on[:-1]) >= 5
    assert res.penetration.max() <= 1e-6 * R
    scale = ball.mass_total * 9.81 * drop
    E = res.energy["total"]
    assert E.max() - E[0] <= 1e-3 * scale
    assert res.crosscheck.max() <= 1e-6
