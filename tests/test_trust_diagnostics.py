"""Issue 17, items 2, 9, 10 and 11: the rotation switch, refused or warned inputs, diagnostics
that say what they measure, and cross-checks of what they claim to check.

Each test failed on the main of 16 Dec 2026 (5e95501) and passes with the fix.
"""
import re
import types
import warnings

import numpy as np
import pytest
import scipy.linalg as sla
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.apps import paper, plots
from skfem_contact.dynamics import step as step_module
from skfem_contact.lcp.core import lcp_residual
from skfem_contact.model.meshes import bar

from conftest import FLOOR

SOFT = sc.Material(E=1e4, nu=0.3, rho=1.0)


def _same(a, b, rtol=1e-9):
    """Two runs of one scene agree on the rigid motion and the forces to ``rtol``."""
    for name in ("com_position", "com_velocity", "rotation", "contact_force"):
        x, y = getattr(a, name), getattr(b, name)
        if x.size == 0:
            continue
        # rotations in rad: those that should vanish are compared with 1 rad
        scale = max(np.abs(x).max(), np.abs(y).max(), 1.0 if name == "rotation" else 1e-300)
        assert np.abs(x - y).max() <= rtol * scale, name
    # the total is conserved near 0 under loads: compare with the energies that make it up
    scale = max(np.abs(b.energy[k]).max() for k in ("kinetic", "strain", "potential"))
    assert np.abs(a.energy["total"] - b.energy["total"]).max() <= rtol * scale


# ------------------------------------------------------------------ item 2
def _plank(rotation, tractions):
    plank = sc.ElasticBody(bar(1.0, 0.1, 10, 2), sc.Material(E=1e5, nu=0.3, rho=100.0),
                           tractions=tractions, rotation=rotation)
    return plank, sc.Scene([plank])


def test_rotation_switch_turns_a_plank_sheared_on_one_face():
    """Shear on the top face only: a moment about the COM, so the plank turns."""
    kw = dict(dt=1e-3, t_end=0.2)
    auto = sc.simulate(_plank("auto", {"top": (100.0, 0.0)})[1], **kw)
    on = sc.simulate(_plank(True, {"top": (100.0, 0.0)})[1], **kw)
    assert auto.info["labels"] == [("x", "y", "theta")]
    assert abs(on.rotation[-1, 0]) > 0.05                    # it turns (0.12 rad here)
    _same(auto, on)


def test_rotation_switch_drops_rotation_only_where_nothing_turns():
    """Where the switch drops rotation, forcing it on gives the same run to 1e-9."""
    cases = {
        # the same shear on the top and the bottom face: the moments cancel
        "balanced shear": lambda rot: _plank(rot, {"top": (100.0, 0.0), "bottom": (100.0, 0.0)}),
        # a pull on the end face, through the COM
        "end pull": lambda rot: _plank(rot, {"right": (100.0, 0.0)}),
    }

    def landing(rot):
        blk = sc.ElasticBody(bar(0.2, 0.1, 4, 2, origin=(0.0, 1e-3)), SOFT, velocity=(0.0, -1.0),
                             rotation=rot)
        return blk, sc.Scene([blk], [sc.Contact(blk, FLOOR, "bottom")], gravity=(0.0, -9.81))

    cases["flat landing"] = landing
    for name, make in cases.items():
        body, scene = make("auto")
        assert not scene.rotation_reason(body)[0], name
        off = sc.simulate(scene, dt=1e-3, t_end=0.1)
        on = sc.simulate(make(True)[1], dt=1e-3, t_end=0.1)
        assert on.info["labels"][0] == ("x", "y", "theta")
        _same(off, on)
        assert np.abs(on.rotation).max() <= 1e-12, name


def test_rotation_switch_sees_an_asymmetric_triangulation():
    """Vertices mirror-symmetric, elements not (all diagonals lean one way): the landing
    is not symmetric and the block turns; main judged it by its vertices and dropped rotation."""
    mesh = MeshTri.init_tensor(np.linspace(0.0, 0.2, 5), np.linspace(1e-3, 0.101, 3))
    mesh = mesh.with_boundaries({"bottom": lambda x: x[1] < 1.1e-3})

    def make(rot):
        blk = sc.ElasticBody(mesh, SOFT, velocity=(0.0, -1.0), rotation=rot)
        return blk, sc.Scene([blk], [sc.Contact(blk, FLOOR, "bottom")])

    blk, scene = make("auto")
    assert scene.rotation_reason(blk)[0]
    auto = sc.simulate(scene, dt=1e-3, t_end=0.1)
    on = sc.simulate(make(True)[1], dt=1e-3, t_end=0.1)
    assert np.abs(on.rotation).max() > 1e-4                  # 4.2e-4 rad
    _same(auto, on)


# ------------------------------------------------------------------ item 9
def test_interior_facets_are_refused_as_contact_surface_traction_or_support():
    mesh = bar(1.0, 0.2, 4, 2)
    inner = np.setdiff1d(np.arange(mesh.facets.shape[1]), mesh.boundary_facets())[:3]
    body = sc.ElasticBody(mesh, SOFT)
    other = sc.ElasticBody(bar(1.0, 0.2, 4, 2, origin=(1.0, 0.0)), SOFT)
    with pytest.raises(ValueError, match="surface_a.*interior"):
        sc.Scene([body], [sc.Contact(body, FLOOR, surface_a=inner)])
    with pytest.raises(ValueError, match="surface_b.*interior"):
        sc.Scene([other, body], [sc.Contact(other, body, "left", inner)])
    # a named boundary that selects an inner line (scikit-fem allows it)
    marked = mesh.with_boundaries({"mid": lambda x: np.abs(x[0] - 0.5) < 1e-9}, boundaries_only=False)
    assert marked.boundaries["mid"].size == 2
    with pytest.raises(ValueError, match="tractions.*interior"):
        sc.ElasticBody(marked, SOFT, tractions={"mid": (1.0, 0.0)})
    with pytest.raises(ValueError, match="supports.*interior"):
        sc.ElasticBody(marked, SOFT, supports={"mid": "xy"})
    # boundary facets given by index still work
    sc.Scene([body], [sc.Contact(body, FLOOR, surface_a=mesh.boundaries["bottom"])])


def test_axisymmetric_body_refuses_thickness_radial_gravity_and_a_tilted_plane():
    from skfem_contact.model import meshes
    half = meshes.half_disk_paper(1.0)
    with pytest.raises(ValueError, match="thickness"):
        sc.ElasticBody(half, SOFT, model="axisymmetric", thickness=0.1)
    ball = sc.ElasticBody(half, SOFT, model="axisymmetric")
    with pytest.raises(ValueError, match="gravity"):
        sc.Scene([ball], gravity=(1.0, -9.81))
    tilted = sc.RigidPlane(point=(0.0, -1.0), normal=(0.1, 1.0))
    with pytest.raises(ValueError, match="plane.*axisymmetric"):
        sc.Scene([ball], [sc.Contact(ball, tilted, "surface")])
    sideways = sc.RigidPlane(point=(0.0, -1.0), normal=(0.0, 1.0), velocity=(0.5, 0.0))
    with pytest.raises(ValueError, match="along the axis"):
        sc.Scene([ball], [sc.Contact(ball, sideways, "surface")])
    # along the axis they are fine
    sc.Scene([ball], [sc.Contact(ball, FLOOR, "surface")], gravity=(0.0, -9.81))


def _bars():
    return paper.bar_scene(4)


def test_t_end_off_the_step_grid_warns_and_says_where_the_run_ends():
    dt = 2e-6
    with pytest.warns(sc.TimeGridWarning, match=r"ends at 6 dt = 1\.2e-05 s"):
        res = sc.simulate(_bars(), dt=dt, t_end=1.1e-5)
    assert res.t[-1] == pytest.approx(6 * dt, rel=1e-12) and res.info["t_end_requested"] == 1.1e-5
    with warnings.catch_warnings():
        warnings.simplefilter("error", sc.TimeGridWarning)
        res = sc.simulate(_bars(), dt=dt, t_end=1e-5)     # 5 dt, to round-off: no warning
    assert res.stats["steps"] == 5
    assert issubclass(sc.TimeGridWarning, sc.SkfemContactWarning)


def test_t_end_below_one_step_is_refused():
    with pytest.raises(ValueError, match="shorter than one step"):
        sc.simulate(_bars(), dt=2e-6, t_end=1e-6)


def test_a_courant_number_far_above_one_warns_with_the_step_for_cfl_one():
    scene = _bars()
    b = scene.bodies[0]
    lam, mu = b.material.lame(b.model)
    dt1 = b.h_min / np.sqrt((lam + 2 * mu) / b.material.rho)    # 1.95e-6 s: h = 0.01 (height)
    with pytest.warns(sc.CourantWarning) as rec:
        sc.simulate(scene, dt=20 * dt1, t_end=40 * dt1)
    msg = str(rec[0].message)
    assert float(re.search(r"dt = ([0-9.e+-]+) s gives 1", msg).group(1)) == pytest.approx(dt1, rel=1e-3)
    assert "Courant number c_d dt / h_min = 20" in msg
    with warnings.catch_warnings():
        warnings.simplefilter("error", sc.CourantWarning)
        sc.simulate(_bars(), dt=2 * dt1, t_end=4 * dt1)


def test_nearly_incompressible_linear_elements_warn_of_locking():
    rubber = sc.Material(E=1e6, nu=0.49, rho=1000.0)
    with pytest.warns(sc.LockingWarning, match="locks"):
        sc.ElasticBody(bar(1.0, 0.2, 4, 2), rubber, model="plane_strain")
    with pytest.warns(sc.LockingWarning):
        sc.ElasticBody(MeshTri.init_tensor([0.0, 0.5, 1.0], [0.0, 0.5]), rubber, model="axisymmetric")
    with warnings.catch_warnings():
        warnings.simplefilter("error", sc.LockingWarning)
        sc.ElasticBody(bar(1.0, 0.2, 4, 2), rubber, model="plane_stress", thickness=0.1)  # no constraint
        sc.ElasticBody(bar(1.0, 0.2, 4, 2), SOFT, model="plane_strain")                  # nu = 0.3


# ----------------------------------------------------------------- item 10
def _disks(t_end=1e-3):
    """Two plane-stress disks head on, touching at t = 0; the whole boundary checks."""
    mat = sc.Material(E=1e7, nu=0.3, rho=1000.0)
    m = MeshTri.init_circle(4).scaled(0.05)
    A = sc.ElasticBody(m, mat, model="plane_stress", velocity=(0.5, 0.0))
    B = sc.ElasticBody(m.translated((0.1, 0.0)), mat, model="plane_stress", velocity=(-0.5, 0.0))
    scene = sc.Scene([A, B], [sc.Contact(A, B)])
    return scene, sc.simulate(scene, dt=2e-5, t_end=t_end, fields_every=10)


def test_gaps_of_a_whole_boundary_contact_are_not_penetrations_on_the_far_side():
    """Main reported +0.199 m at A's far side: the half-plane of a segment on B's far side."""
    scene, res = _disks()
    A = scene.bodies[0]
    t, verts, G = plots.check_point_gaps(res)
    R, n = 0.05, scene.bodies[1].mesh.boundary_facets().size      # init_circle(4): 64
    h = 2 * R * np.sin(np.pi / n)
    assert np.nanmax(G) <= 0.05 * h                    # penetration, nonlinear: 4.5e-7 m = 1e-4 h
    # at t = 0 each gap is minus the distance to B's polygon: |x - c_B| - R within the chord sag
    x = A.mesh.p[:, verts]
    exact = -(np.hypot(x[0] - 0.1, x[1]) - R)
    assert np.abs(G[0] - exact).max() <= R * (1 - np.cos(np.pi / n)) * (1 + 1e-9)
    far = x[0] < 0.0
    assert np.all(G[:, far] < -0.05)                   # the far side is ~0.1 m open at every snapshot


def test_effects_report_a_rigid_body_as_rigid():
    hammer = sc.RigidBody(bar(0.1, 0.1, 1, 1), mass=2.0, velocity=(1.0, 0.0))
    eff = sc.Scene([hammer]).effects()["bodies"][0]
    assert eff["deformation"] is False and eff["mean_axis"] is False
    elastic = sc.Scene([sc.ElasticBody(bar(0.1, 0.1, 1, 1), SOFT)]).effects()["bodies"][0]
    assert elastic["deformation"] and elastic["mean_axis"]


@pytest.mark.parametrize("shortcut", [True, False])
def test_report_solver_names_every_solver_that_answered(monkeypatch, shortcut):
    """Spy on the solvers: each step's record holds exactly those that returned an answer.

    With the impulse LCP's shortcut the bars' steps set up no QP at all (the first
    force problem too is answered by a guess, its penetrating rows); without it each
    impulse step is "warm+daqp"."""
    answered = []
    solve_lcp, warm = step_module.solve_lcp, step_module.Stepper._warm_start

    def spy_solve(*args, **kw):
        sol = solve_lcp(*args, **kw)
        answered.append(sol.solver)
        return sol

    def spy(method):
        def spied(self, *args):
            sol = method(self, *args)
            if sol is not None:
                answered.append("warm")
            return sol
        return spied

    monkeypatch.setattr(step_module, "solve_lcp", spy_solve)
    monkeypatch.setattr(step_module.Stepper, "_warm_start", spy(warm))
    # the impulse LCP's shortcut answers as "warm" too (every approaching row active)
    monkeypatch.setattr(step_module.Stepper, "_approaching_impulses",
                        spy(step_module.Stepper._approaching_impulses) if shortcut
                        else lambda self, *args: None)
    stepper, state, geom = sc.prepare(paper.bar_scene(8), dt=paper.cfl_dt(8))
    several = 0
    for state, report, geom in sc.evolve(stepper, state, geom):
        assert set(filter(None, report.solver.split("+"))) == set(answered), state.step
        several += len(set(answered)) > 1
        answered.clear()
        if state.step == 40:
            break
    assert several >= (0 if shortcut else 3)    # "warm+daqp" steps: main recorded "warm"


def test_residual_scale_exposes_a_small_force_error_behind_far_open_rows():
    """One touching row (force 1e-6) and one row open by 1: a 1e-4 force error on main hid
    behind a 1e-10 residual scaled by max|q| = 1."""
    M = np.array([[2.0, 0.5], [0.5, 1.0]])
    q = np.array([-2e-6, 1.0])
    exact = np.array([1e-6, 0.0])
    assert lcp_residual(M, q, exact) <= 1e-15
    wrong = exact * (1 + 1e-4)
    assert lcp_residual(M, q, wrong) >= 1e-5
    # unit-free: the same for M, q in other units
    assert lcp_residual(1e6 * M, 1e-3 * q, 1e-9 * wrong) == pytest.approx(lcp_residual(M, q, wrong))
    sol = sc.lcp.solve_lcp(M, q, solver="lemke")
    assert np.allclose(sol.z, exact, rtol=1e-12, atol=0)


def test_warm_start_answers_pass_the_same_check(monkeypatch):
    """A kept factor 1e-4 off gives a 1e-4 error in a small force: main accepted it."""
    stepper, _, _ = sc.prepare(paper.bar_scene(4), dt=2e-6)
    M = np.array([[2.0, 0.5], [0.5, 1.0]])
    q = np.array([-2e-6, 1.0])
    A = np.array([True, False])
    off = sla.cho_factor(M[:1, :1] * (1 + 1e-4))
    # the remembered set's factor, and no second guess (the check refused the first)
    ops = types.SimpleNamespace(force_matrix=M, _last_active=A,
                                warm_guess=lambda B=None: (A, off) if B is None else None)
    assert stepper._warm_start(ops, q, step_module.StepReport()) is None
    right = sla.cho_factor(M[:1, :1])                          # the right factor is accepted
    ops.warm_guess = lambda B=None: (A, right) if B is None else None
    report = step_module.StepReport()
    sol = stepper._warm_start(ops, q, report)
    assert sol is not None and report.solver == "warm" and sol.z[0] == pytest.approx(1e-6, rel=1e-14)


# ----------------------------------------------------------------- item 11
def _flat():
    """A block resting on a plane under gravity: a warm start nearly every step."""
    blk = sc.ElasticBody(bar(0.2, 0.1, 4, 2), SOFT)
    return sc.Scene([blk], [sc.Contact(blk, FLOOR, surface_a="bottom")], gravity=(0.0, -9.81))


def test_crosscheck_reports_the_answer_used_and_the_backend_answer_apart(monkeypatch):
    """A planted 1e-3 error in the warm start shows in ``crosscheck`` (the answer used) and not
    in ``crosscheck_backend``; a planted error in the backend shows in the latter only."""
    warm = step_module.Stepper._warm_start

    def bad_warm(self, *args):
        sol = warm(self, *args)
        if sol is not None:
            sol.z = sol.z * (1 + 1e-3)
        return sol

    monkeypatch.setattr(step_module.Stepper, "_warm_start", bad_warm)
    res = sc.simulate(_flat(), dt=1e-3, t_end=0.1, crosscheck=True)
    used_warm = np.array(["warm" in s for s in res.solver])
    assert used_warm.sum() > 10 and res.info["crosscheck_reference"] == "lemke"
    assert res.crosscheck[used_warm].min() > 1e-4
    assert res.crosscheck_backend.max() <= 1e-10
    monkeypatch.setattr(step_module.Stepper, "_warm_start", warm)

    solve_lcp = step_module.solve_lcp

    def bad_backend(M, q, solver, **kw):
        sol = solve_lcp(M, q, solver=solver, **kw)
        if solver == sc.lcp.DEFAULT_SOLVER:
            sol.z = sol.z * (1 + 1e-3)
        return sol

    monkeypatch.setattr(step_module, "solve_lcp", bad_backend)
    res = sc.simulate(_flat(), dt=1e-3, t_end=0.1, crosscheck=True)
    only_warm = np.array([s == "warm" for s in res.solver])
    assert only_warm.sum() > 10
    assert res.crosscheck[only_warm].max() <= 1e-10            # the warm answers were right
    assert res.crosscheck_backend[only_warm].min() > 1e-4       # the backend's own were not


def test_a_lemke_run_is_cross_checked_against_a_qp_backend(monkeypatch):
    calls = []
    solve_lcp = step_module.solve_lcp

    def spy(M, q, solver, **kw):
        calls.append(solver)
        return solve_lcp(M, q, solver=solver, **kw)

    monkeypatch.setattr(step_module, "solve_lcp", spy)
    res = sc.simulate(_flat(), dt=1e-3, t_end=0.1, solver="lemke", crosscheck=True)
    assert res.info["crosscheck_reference"] == sc.lcp.DEFAULT_SOLVER
    assert calls.count(sc.lcp.DEFAULT_SOLVER) >= res.stats["lcp_solves"] > 0
    assert res.crosscheck.max() <= 1e-8 and res.crosscheck_backend.max() <= 1e-8


def test_paper_bar_table_reports_the_backend_against_lemke():
    _, row = paper.run_bars(4)
    res, _ = paper.run_bars(4)
    assert row["qp_lemke_max_diff"] == pytest.approx(res.crosscheck_backend.max(), abs=1e-15)
    assert row["used_lemke_max_diff"] == pytest.approx(res.crosscheck.max(), abs=1e-15)
    assert row["qp_lemke_max_diff"] <= 1e-12


def test_an_axisymmetric_body_keeps_its_centre_of_mass_on_the_axis():
    """A ball on a plane: ``com_position``/``com_velocity`` had an r component (up to
    9 % of v0, the mean radial breathing) although a body of revolution's COM is on
    the axis. The axial momentum balances the contact impulse exactly."""
    from skfem_contact.model.meshes import half_disk_paper
    mesh = half_disk_paper(radius=5.0, center=(0.0, 5.0 + 1e-3))
    ball = sc.ElasticBody(mesh, sc.Material(E=1000.0, nu=0.3, rho=0.01), model="axisymmetric",
                          velocity=(0.0, -3.0))
    scene = sc.Scene([ball], [sc.Contact(ball, sc.RigidPlane((0.0, 0.0), (0.0, 1.0)))])
    res = sc.simulate(scene, dt=5e-4, t_end=0.12)
    assert res.contact_force.max() > 0.0
    assert np.all(res.com_position[:, 0, 0] == 0.0) and np.all(res.com_velocity[:, 0, 0] == 0.0)
    # axial momentum: m (v(t) - v0) = total impulse of the plane (W-weighted forces dt + S)
    m = ball.mass_total
    pulse = np.cumsum(res.contact_force[:, 0] * 5e-4 + res.impulse[:, 0])
    dp = m * (res.com_velocity[:, 0, 1] - res.com_velocity[0, 0, 1])
    assert np.abs(dp - pulse).max() <= 1e-9 * np.abs(pulse).max()
