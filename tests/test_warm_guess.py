"""The force LCP's guessed active sets (``Stepper._warm_start``) against the backend.

A guess is solved exactly on its active set and kept only if it passes the check every
backend answer passes; the next guess is the set that check found active. These tests
run the same scenes with the guesses and with the backend answering every LCP
(``warm_tries = 0``): the motion must agree to the backend's round-off, and the
guesses must have answered most of the problems (a count that fails if they stop
working, say when a guess is refused for the wrong reason).
"""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.apps import bench, paper
from skfem_contact.dynamics import step as step_module


def _run(scene, dt, steps, tries, monkeypatch):
    backend = []
    lcp = step_module.Stepper._lcp

    def counted(self, *args, **kw):
        backend.append(1)
        return lcp(self, *args, **kw)

    monkeypatch.setattr(step_module.Stepper, "_lcp", counted)
    stepper, state, geom = sc.prepare(scene, dt)
    stepper.warm_tries = tries
    out = []
    for state, report, geom in sc.evolve(stepper, state, geom):
        out.append((state, report))
        if state.step == steps:
            break
    monkeypatch.setattr(step_module.Stepper, "_lcp", lcp)
    return out, len(backend)


@pytest.mark.parametrize("name", ["turning disk", "paper's bars"])
def test_guessed_active_sets_move_the_bodies_as_the_backend_does(monkeypatch, name):
    if name == "turning disk":          # rows turn and points close every few steps
        scene, dt, steps = bench.disk_scene(3), 2e-3, 60
    else:                               # an elastic-elastic impact and release
        scene, dt, steps = paper.bar_scene(8), paper.cfl_dt(8), 60
    guessed, n_guessed = _run(scene, dt, steps, 3, monkeypatch)
    backend, n_backend = _run(scene, dt, steps, 0, monkeypatch)
    forces = [r for _, r in backend if r.lcp_solved]
    assert len(forces) >= 10 and n_backend >= len(forces)
    assert n_guessed <= n_backend // 4           # main: the backend on 23 of 60 disk steps
    scale_P = max(np.abs(r.P).max(initial=0.0) for _, r in backend)
    scale_V = max(np.abs(s.V).max() for s, _ in backend)
    scale_v = max(np.abs(s.Udot).max() for s, _ in backend)
    for (s, r), (s0, r0) in zip(guessed, backend):
        assert np.abs(r.P - r0.P).max(initial=0.0) <= 1e-9 * scale_P
        assert np.abs(r.S - r0.S).max(initial=0.0) <= 1e-9 * scale_P * dt
        assert np.abs(s.V - s0.V).max() <= 1e-9 * scale_V
        assert np.abs(s.Udot - s0.Udot).max() <= 1e-9 * scale_v


def test_a_second_guess_follows_the_check_and_a_refused_one_falls_back(monkeypatch):
    """Two rows, the first penetrating: the guess ``q < 0`` is refused when the second row
    is pulled into penetration by the first's force, and the next guess (both) is exact;
    with one try only, the backend answers, and gives the same ``z``."""
    stepper, _, _ = sc.prepare(paper.bar_scene(4), dt=2e-6)
    M = np.array([[2.0, -1.5], [-1.5, 2.0]])
    q = np.array([-1.0, 0.2])        # z1 = 0.5 alone makes w2 = -0.55: row 2 closes too
    exact = np.linalg.solve(M, -q)
    assert (exact > 0).all()

    class Ops:
        force_matrix, _last_active, asked = M, None, []

        def warm_guess(self, A=None):
            if A is None:
                return None
            self.asked.append(A.copy())
            return A, (np.linalg.cholesky(M[np.ix_(A, A)]).T, False)

        def remember_active(self, A):
            self._last_active = A

    ops = Ops()
    report = step_module.StepReport()
    sol = stepper._warm_start(ops, q, report)
    assert [a.tolist() for a in ops.asked] == [[True, False], [True, True]]
    assert sol is not None and report.solver == "warm" and ops._last_active.all()
    assert np.allclose(sol.z, exact, rtol=1e-14)
    stepper.warm_tries = 1
    ops = Ops()
    assert stepper._warm_start(ops, q, step_module.StepReport()) is None
    assert np.allclose(sc.lcp.solve_lcp(M, q).z, exact, rtol=1e-8)   # what the backend says


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3", None])
def test_warm_tries_refuses_what_is_not_a_count(bad):
    stepper, _, _ = sc.prepare(paper.bar_scene(4), dt=2e-6)
    with pytest.raises(ValueError, match="warm_tries"):
        stepper.warm_tries = bad
    stepper.warm_tries = 0
    assert stepper.warm_tries == 0
