"""The per-step shortcuts of issue 11 (the fixed cost of a step on the paper's bar) give the
very numbers of the plain computations they replace, bit for bit.

Each shortcut is compared with the plain computation done separately: scipy's own products
of each block, ``TimeElement.rhs``, the moved rows built with ``Stepper.shifted``, a fresh
``D V + G0``, the loads assembled. ``tests/test_reference_answers.py`` pins whole runs.
"""
import numpy as np
import pytest
import scipy.sparse as sp
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.apps import paper
from skfem_contact.dynamics.reactions import Momenta
from skfem_contact.dynamics.simulate import _largest_gap, prepare, evolve
from skfem_contact.dynamics.step import State, StepReport, stacked_blocks
from skfem_contact.dynamics.system import linearize
from skfem_contact.model.meshes import bar

MAT = sc.Material(E=1e3, nu=0.3, rho=1.0)


def _disks_on_a_floor(gravity=(0.0, -10.0)):
    """Two elastic disks over a floor, the upper one turning: three contacts, two kinds."""
    a = sc.ElasticBody(MeshTri.init_circle(2).scaled(0.5).translated((0.0, 0.505)), MAT,
                       model="plane_strain", velocity=(1.0, 0.0), name="A")
    b = sc.ElasticBody(MeshTri.init_circle(2).scaled(0.5).translated((1.2, 0.505)), MAT,
                       model="plane_strain", angular_velocity=2.0, name="B")
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    return sc.Scene([a, b], contacts=[sc.Contact(a, b), sc.Contact(a, floor), sc.Contact(b, floor)],
                    gravity=gravity)


def _states(scene, dt, n):
    """``(stepper, [(state, report, geom)])`` of the first ``n`` steps of ``scene``."""
    stepper, state, geom = prepare(scene, dt=dt)
    out = []
    for k, x in enumerate(evolve(stepper, state, geom)):
        out.append(x)
        if k + 1 == n:
            return stepper, out


def test_stacked_blocks_products_are_each_blocks_own():
    """One product with the stacked blocks gives every block's own product, bit for bit:
    a CSR block with its entries out of order, a CSC block (added by column), a wide one."""
    rng = np.random.default_rng(0)
    A = sp.random(30, 40, 0.2, format="csr", random_state=1)
    perm = [np.concatenate([rng.permutation(np.arange(a, b))]) for a, b in zip(A.indptr[:-1], A.indptr[1:])]
    order = np.concatenate(perm).astype(int)
    A = sp.csr_matrix((A.data[order], A.indices[order], A.indptr), shape=A.shape)   # unsorted rows
    assert not A.has_sorted_indices
    B = sp.random(40, 40, 0.3, format="csc", random_state=2)
    C = sp.random(5, 80, 0.5, format="csr", random_state=3)
    S = stacked_blocks([(A, 0), (B, 40), (C, 0)], 80)
    for _ in range(20):
        x = rng.standard_normal(80) * 10.0 ** rng.integers(-6, 6, 80)
        y = S @ x
        assert np.array_equal(y[:30], A @ x[:40])
        assert np.array_equal(y[30:70], B @ x[40:])
        assert np.array_equal(y[70:], C @ x)


def test_fused_momenta_and_energies_are_the_separate_products():
    """The recorder's one product gives the sums of V and Vdot, M Vdot and K V that the four
    separate products give: the same COM, momenta and energies, bit for bit."""
    stepper, steps = _states(_disks_on_a_floor(), 2e-3, 6)
    system, mom = stepper.system, Momenta(stepper.system)
    for state, _, _ in steps:
        com, vcom, kinetic, strain, p, L = mom.diagnostics(state)
        ref = mom.bodies(state)                       # the two stacked products, apart
        for got, want in zip((com, vcom, p, L), ref):
            assert np.array_equal(got, want)
        Ud, Vd, V = state.Udot, state.Vdot, state.V
        assert kinetic == float(0.5 * (Vd @ (system.M @ Vd)) + 0.5 * (Ud @ (system.M0 @ Ud)))
        assert strain == float(0.5 * (V @ (system.K @ V))) and strain > 0.0


def test_predictor_rhs_is_the_time_elements():
    """The predictor's two products in one give ``TimeElement.rhs`` bit for bit; a damped
    body takes ``rhs`` itself (its ``C`` term)."""
    stepper, steps = _states(_disks_on_a_floor(), 2e-3, 4)
    te, system = stepper.te, stepper.system
    for state, _, _ in steps:
        FV, _ = stepper.step_loads(state)
        ref = te.rhs(system.K, lambda x: stepper.Kstar @ x, state.V, state.Vdot, FV, system.C)
        assert np.array_equal(stepper._rhs(state, FV), ref)
    damped = sc.ElasticBody(bar(0.1, 0.02, 6, 1), MAT, velocity=(1.0, 0.0), damping=(0.5, 1e-4))
    st, state, _ = prepare(sc.Scene([damped]), dt=1e-4)
    assert st._rhs_pair is None and st.system.C is not None
    FV, _ = st.step_loads(state)
    assert np.array_equal(st._rhs(state, FV), st.te.rhs(st.system.K, lambda x: st.Kstar @ x, state.V,
                                                        state.Vdot, FV, st.system.C))


def test_shifted_gap_is_the_moved_rows_gap():
    """The open-surface test's start gaps, with or without linearize's kept ``D V``, are
    those of the rows moved back with ``Stepper.shifted``, bit for bit."""
    stepper, steps = _states(paper.bar_scene(10), paper.cfl_dt(10), 12)
    for (before, _, geom), (after, report, end) in zip(steps, steps[1:]):
        if not end.size:
            continue
        ref = stepper.shifted(end, report).gap(before.V)
        assert np.array_equal(stepper.shifted_gap(end, report, before.V), ref)
        assert np.array_equal(stepper.shifted_gap(end, report, before.V, geom), ref)
        # equal values in another array: no kept product is read, the result is the same
        assert np.array_equal(stepper.shifted_gap(end, report, before.V.copy(), geom), ref)
    assert any(e.D is g.D for (_, _, g), (_, _, e) in zip(steps, steps[1:]) if e.size)


def test_kept_gap_and_largest_gap_are_fresh_ones():
    """linearize keeps ``D V + G0`` at its ``V`` (every contact's product stacked): the same
    as computed afresh, bit for bit, as is the largest gap kept beside it."""
    stepper, steps = _states(_disks_on_a_floor(), 2e-3, 40)
    system, seen = stepper.system, 0
    for state, _, _ in steps:
        geom = linearize(system, state.X, state.theta, state.t, V=state.V, dt=stepper.te.dt)
        seen += len(set(geom.contact_of_row.tolist())) > 1
        fresh = geom.D @ state.V + geom.G0
        assert np.array_equal(geom.gap(state.V), fresh)
        assert _largest_gap(geom, state.V) == float(fresh.max(initial=0.0))
        other = state.V + 1e-9
        assert np.array_equal(geom.gap(other), geom.D @ other + geom.G0)
        assert _largest_gap(geom, other) == float((geom.D @ other + geom.G0).max(initial=0.0))
    assert seen, "no step had rows of two contacts: the stacked product went untested"
    empty = system.empty_geometry()
    assert empty.gap(steps[0][0].V).size == 0 and _largest_gap(empty, steps[0][0].V) == 0.0


@pytest.mark.parametrize("gravity", [None, (0.0, -10.0)])
def test_loads_kept_only_without_loads(gravity):
    """A scene without loads keeps one pair of zero loads, read-only; with gravity they are
    ``System.loads``'s (kept per rotation, also read-only: tests/test_rows_kept.py) at the
    mid-step rotation ``theta + dt/2 omega`` (tests/test_turning_loads.py). Gravity's torque
    about the COM is zero, so its rigid loads are those of the start rotation, but disk B
    turns, and the deformation's share of gravity in B's frame turns with it (2e-3 of it)."""
    stepper, steps = _states(_disks_on_a_floor(gravity), 2e-3, 2)
    state = steps[-1][0]
    system = stepper.system
    omega = system.rigid_parts(state.Udot)[:, 2]
    start = [F.copy() for F in system.loads(state.theta)]
    FV, FG = stepper.step_loads(state)
    ref = system.loads(state.theta + 0.5 * stepper.te.dt * omega)
    assert np.array_equal(FV, ref[0]) and np.array_equal(FG, ref[1])
    if gravity is not None:
        assert np.abs(FG - start[1]).max() <= 1e-15 * np.abs(FG).max()        # measured 3.6e-18
        moved = np.abs(FV - start[0]).max() / np.abs(FV).max()
        assert moved == pytest.approx(0.5 * stepper.te.dt * omega.max(), rel=1e-3)   # 2.0e-3
    if gravity is None:
        assert not FV.any() and not FV.flags.writeable and not FG.flags.writeable
        assert stepper.step_loads(steps[0][0])[0] is FV
    else:
        assert FV.any() and FV is ref[0] and not FV.flags.writeable


def test_work_without_loads_is_unchanged_by_a_step():
    """Without loads the loads' work is not summed: it stays what it was, exactly (the
    zero products added nothing), and a step with loads still adds theirs."""
    for gravity, moves in ((None, False), ((0.0, -10.0), True)):
        stepper, steps = _states(_disks_on_a_floor(gravity), 2e-3, 3)
        works = [s.work for s, _, _ in steps]
        assert (works[-1] != 0.0) == moves
