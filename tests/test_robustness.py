"""The solver layer says when it fails; long runs checkpoint and resume exactly."""
import pickle
import re

import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.dynamics import checkpoint
from skfem_contact.apps import paper
from skfem_contact.model.meshes import bar


def test_inaccurate_backend_answers_fall_back_to_lemke_and_are_recorded():
    """OSQP crippled to one iteration: its answer is detected as inaccurate, Lemke answers."""
    res = sc.simulate(paper.bar_scene(8), dt=paper.cfl_dt(8), t_end=paper.whole_steps(1e-4, paper.cfl_dt(8)), crosscheck=True,
                      solver="osqp", solver_options={"max_iter": 1, "eps_abs": 1.0, "eps_rel": 1.0})
    ref = sc.simulate(paper.bar_scene(8), dt=paper.cfl_dt(8), t_end=paper.whole_steps(1e-4, paper.cfl_dt(8)), solver="lemke")
    assert res.residual.max() <= 1e-8
    assert np.abs(res.contact_force - ref.contact_force).max() <= 1e-8 * ref.contact_force.max()
    # every answer either came from the polished QP or from the recorded fallback
    answered = {name for s in res.solver for name in s.split("+") if name}
    assert answered <= {"osqp", "lemke", "warm"}
    assert res.stats["fallbacks"] == sum("lemke" in s.split("+") for s in res.solver)


def test_a_backend_that_fails_falls_back_and_the_result_says_so():
    """Duplicated constraints make -Q11 singular: quadprog refuses it, Lemke answers."""
    pytest.importorskip("quadprog")
    from skfem_contact.model.meshes import bar
    blk = sc.ElasticBody(bar(1.0, 0.5, 8, 4), sc.Material(E=1000.0, nu=0.3, rho=1.0),
                         velocity=(0.0, -1.0))
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    scene = sc.Scene([blk], contacts=[sc.Contact(blk, floor, "bottom"), sc.Contact(blk, floor, "bottom")])
    res = sc.simulate(scene, dt=2e-3, t_end=0.1, solver="quadprog", crosscheck=True)
    ref = sc.simulate(scene, dt=2e-3, t_end=0.1, solver="osqp")
    assert res.stats["fallbacks"] > 0
    # every step that reached the backend fell back to Lemke (the others reused
    # the last active set, "warm")
    assert res.stats["fallbacks"] == sum("lemke" in s.split("+") for s in res.solver)
    assert {name for s in res.solver for name in s.split("+") if name} <= {"lemke", "warm"}
    # the split between duplicates is not unique, the motion is
    assert np.allclose(res.com_position, ref.com_position, rtol=0, atol=1e-12)
    assert res.crosscheck.max() <= 1e-10


def test_both_solvers_failing_stops_with_a_clear_error_and_keeps_the_history():
    with pytest.raises(sc.SimulationError) as err:
        sc.simulate(paper.bar_scene(4), dt=2e-6, t_end=1e-4, tol=1e-300, solver="osqp")
    msg = str(err.value)
    # the first steps' LCPs are within the accepted overlap of z = 0 and pass relaxed
    # (Stepper._lcp); the first that is not stops the run
    k = int(re.match(r"step (\d+) \(t = ", msg).group(1))
    assert "residual" in msg and "lemke" in msg
    res = err.value.result
    assert res is not None and res.t.size == k                     # the states before step k
    assert res.t[-1] == pytest.approx((k - 1) * 2e-6, rel=1e-12)


def _bars(**kw):
    return sc.simulate(paper.bar_scene(8), dt=paper.cfl_dt(8), t_end=paper.whole_steps(1e-4, paper.cfl_dt(8)), **kw)


def test_resumed_run_equals_uninterrupted_run(tmp_path):
    path = tmp_path / "run.ckpt"
    full = _bars()
    stop_at = 37

    def interrupt(state, report):
        if state.step == stop_at:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _bars(checkpoint=path, every=10, callback=interrupt)
    with open(path, "rb") as fh:
        assert pickle.load(fh)["state"].step == 30
    resumed = _bars(checkpoint=path, every=10, resume=True)
    assert resumed.t.size == full.t.size
    for a, b in ((resumed.contact_force, full.contact_force), (resumed.com_position, full.com_position),
                 (resumed.energy["total"], full.energy["total"])):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-14 * np.abs(b).max())


def test_a_write_killed_midway_leaves_the_old_checkpoint(tmp_path, monkeypatch):
    path = tmp_path / "run.ckpt"
    sc.simulate(paper.bar_scene(8), dt=paper.cfl_dt(8), t_end=paper.whole_steps(2e-5, paper.cfl_dt(8)), checkpoint=path, every=10)
    before = path.read_bytes()

    def dying_dump(obj, fh, protocol=None):
        fh.write(b"partial garbage")
        raise OSError("killed")

    monkeypatch.setattr(checkpoint.pickle, "dump", dying_dump)
    with pytest.raises(OSError):
        sc.simulate(paper.bar_scene(8), dt=paper.cfl_dt(8), t_end=paper.whole_steps(4e-5, paper.cfl_dt(8)), checkpoint=path, every=10)
    assert path.read_bytes() == before


def test_checkpoint_of_another_scene_is_refused(tmp_path):
    path = tmp_path / "run.ckpt"
    sc.simulate(paper.bar_scene(4), dt=2e-6, t_end=1e-5, checkpoint=path)
    with pytest.raises(ValueError, match="checkpoint"):
        sc.simulate(paper.bar_scene(8), dt=2e-6, t_end=1e-5, checkpoint=path, resume=True)


@pytest.mark.parametrize("name,value", [("every", 0), ("fields_every", 1.5)])
def test_counts_are_checked(name, value):
    with pytest.raises(ValueError, match=name):
        sc.simulate(paper.bar_scene(4), dt=2e-6, t_end=1e-5, **{name: value})


def test_a_non_finite_state_stops_the_run_with_a_clear_error():
    """NaN that reaches the state is never stepped on silently."""
    from dataclasses import replace

    stepper, state, geom = sc.prepare(paper.bar_scene(4), dt=2e-6)
    bad = state.Vdot.copy()
    bad[3] = np.nan
    with pytest.raises(sc.SimulationError, match="step 1 .*NaN or inf") as err:
        next(sc.evolve(stepper, replace(state, Vdot=bad), geom))
    assert isinstance(err.value.__cause__, sc.NonFiniteStep)


def test_a_gap_function_that_goes_non_finite_mid_run_is_a_failed_step():
    """A user surface defined only for x < 1.05: once a check point passes it, g is NaN."""
    body = sc.ElasticBody(bar(1.0, 0.1, 4), sc.Material(E=1.0, nu=0.0, rho=1.0),
                          model="plane_stress", velocity=(1.0, 0.0))
    wall = sc.ImplicitSurface(lambda x: -np.sqrt(1.05 - x[0]) - 2.0,
                              lambda x: np.vstack([0.5 / np.sqrt(1.05 - x[0]), np.zeros(x.shape[1])]))
    scene = sc.Scene([body], contacts=[sc.Contact(body, wall, surface_a="right")])
    with pytest.raises(sc.SimulationError, match="NaN or inf in the contact rows .*contact 0") as err:
        with np.errstate(invalid="ignore", divide="ignore"):
            sc.simulate(scene, dt=0.01, t_end=1.0, search="all")
    res = err.value.result
    assert res.t[-1] < 0.06 and np.all(np.isfinite(res.com_position))


def test_a_far_row_that_the_answer_pushes_down_joins_the_lcp():
    """A tilted plank on its left corner: free fall alone would not close the right
    corner within the step (it is left out of the LCP), but the pivoting the left
    force causes does; the end state is checked on every row and the corner joins."""
    g, dt, L, H = 9.81, 1e-2, 1.0, 0.05
    a = np.arcsin(1.2 * 0.5 * g * dt**2 / L)     # right corner 1.2 free-fall drops up
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    plank = sc.RigidBody([tuple(R @ p) for p in np.array([(0, 0), (L, 0), (L, H), (0, H)], float)],
                         density=1.0)
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    scene = sc.Scene([plank], contacts=[sc.Contact(plank, floor, "surface")], gravity=(0.0, -g))
    stepper, state, geom = sc.prepare(scene, dt, crosscheck=True)
    rows = sc.evolve(stepper, state, geom)
    state, report, geom = next(rows)
    assert report.late_rows == 1 and np.count_nonzero(report.P > 0) == 2
    assert geom.G0.max() <= 1e-12 * L and report.crosscheck <= 1e-12
    for _ in range(5):                             # and it rests on both corners
        state, report, geom = next(rows)
        assert report.late_rows == 0 and np.count_nonzero(report.P > 0) == 2
        assert geom.G0.max() <= 1e-12 * L


def test_evolve_names_a_bad_search():
    stepper, state, geom = sc.prepare(paper.bar_scene(4), dt=2e-6)
    with pytest.raises(ValueError, match="search"):
        next(sc.evolve(stepper, state, geom, search="narrow"))
