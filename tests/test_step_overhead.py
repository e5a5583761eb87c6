"""The per-step shortcuts of issue 11's second pass (task stepfix): each gives the numbers of
the computation it replaces, bit for bit, checked against that computation done apart.

- ``step.matvec``: scipy's CSR kernel without its dispatch, against ``A @ x``;
- ``Momenta`` body by body on floats (a few bodies), against its array expressions;
- ``make_solution`` reading the diagonal once, against the residual and active set written
  out from their definitions (``trace``, ``np.diag``, ``isfinite``);
- the open-surface test skipped where no target is open, against ``System.open_rows``.

``tests/test_reference_answers.py`` pins whole runs; ``tests/test_step_cost.py`` the first pass.
"""
import sys

import numpy as np
import pytest
import scipy.sparse as sp
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.apps import paper
from skfem_contact.dynamics import reactions
from skfem_contact.dynamics.reactions import Momenta
from skfem_contact.dynamics.simulate import evolve, prepare
from skfem_contact.dynamics.step import Operators, matvec
from skfem_contact.lcp.core import make_solution
from skfem_contact.model import meshes

MAT = sc.Material(E=1e3, nu=0.3, rho=1.0)


def _three_bodies():
    """Two turning disks and a sliding block over a floor: rotated frames, three masses."""
    a = sc.ElasticBody(MeshTri.init_circle(2).scaled(0.5).translated((0.0, 0.6)), MAT,
                       model="plane_strain", velocity=(1.0, -0.5), angular_velocity=3.0, name="A")
    b = sc.ElasticBody(MeshTri.init_circle(2).scaled(0.3).translated((1.5, 0.4)), MAT,
                       model="plane_stress", thickness=0.1, angular_velocity=-5.0, name="B")
    block = MeshTri.init_sqsymmetric().refined(1).scaled((0.6, 0.2)).translated((-1.5, 0.1))
    c = sc.ElasticBody(block, MAT, model="plane_strain", velocity=(0.7, 0.2), angular_velocity=1.0,
                       name="C")
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    return sc.Scene([a, b, c], contacts=[sc.Contact(x, floor) for x in (a, b, c)],
                    gravity=(0.0, -10.0))


def _states(scene, dt, n):
    stepper, state, geom = prepare(scene, dt=dt)
    out = [(state, None, geom)]
    for x in evolve(stepper, state, geom):
        out.append(x)
        if len(out) == n:
            return stepper, out


def test_matvec_is_scipys_product_bit_for_bit():
    """CSR of doubles (unsorted rows, empty rows, entries over 12 decades): the same bits as
    ``A @ x``; any other operand (CSC, float32 or int vectors, a matrix, a wrong length)
    goes to ``A @ x`` itself, its answer or its error."""
    rng = np.random.default_rng(3)
    A = sp.random(40, 60, 0.15, format="csr", random_state=4)
    A = sp.csr_matrix(sp.diags((np.arange(40) % 9 != 3).astype(float)) @ A)    # empty rows
    A.eliminate_zeros()
    order = np.concatenate([rng.permutation(np.arange(a, b))
                            for a, b in zip(A.indptr[:-1], A.indptr[1:])])
    scale = 10.0 ** rng.integers(-6, 6, A.nnz)
    A = sp.csr_matrix((A.data[order] * scale, A.indices[order], A.indptr), shape=A.shape)
    assert not A.has_sorted_indices and (np.diff(A.indptr) == 0).any()
    for _ in range(20):
        x = rng.standard_normal(60) * 10.0 ** rng.integers(-6, 6, 60)
        y = matvec(A, x)
        assert y.dtype == np.float64 and np.array_equal(y, A @ x)
        assert np.array_equal(matvec(A, x[::-1]), A @ x[::-1])          # a strided view
    x = rng.standard_normal(60)
    for B, v in ((A.tocsc(), x), (A, x.astype(np.float32)), (A, np.arange(60)),
                 (A, np.ones((60, 2))), (A.astype(np.float32), x)):
        got, want = matvec(B, v), B @ v
        assert got.dtype == want.dtype and np.array_equal(got, want)
    with pytest.raises(ValueError):
        matvec(A, np.ones(59))                  # scipy's own refusal, not a read out of bounds


@pytest.mark.parametrize("scene, dt, kind", [
    (_three_bodies, 2e-3, "turned"), (lambda: paper.bar_scene(10), paper.cfl_dt(10), "bars"),
    (lambda: paper.sphere_scene(meshes.half_disk_paper(), 0.1), 1e-6, "axisymmetric")])
def test_few_bodies_momenta_are_the_array_expressions(monkeypatch, scene, dt, kind):
    """``Momenta.bodies`` on Python floats (up to ``FEW_BODIES`` bodies) gives the array
    expressions' COM, velocities and momenta bit for bit, on turned frames and on an
    axisymmetric body (its radial entries zero)."""
    stepper, steps = _states(scene(), dt, 25)
    mom = Momenta(stepper.system)
    few = [mom.bodies(state) for state, _, _ in steps]
    monkeypatch.setattr(reactions, "FEW_BODIES", 0)
    arrays = [mom.bodies(state) for state, _, _ in steps]
    for got, want in zip(few, arrays):
        for g, w in zip(got, want):
            assert g.shape == w.shape and g.dtype == w.dtype and np.array_equal(g, w)
    if kind == "turned":
        assert min(np.abs(s.theta).min() for s, _, _ in steps[1:]) > 1e-4
    assert mom._any_axisymmetric == (kind == "axisymmetric")


def _old_residual_and_active(M, q, z):
    """The residual and active set as defined (lcp/core.py before the shortcut)."""
    w = M @ z + q
    d = float(np.trace(M)) / M.shape[0]
    if not d > 0:
        d = float(np.abs(M).max()) or 1.0
    ws = max(float(np.max(-q, initial=0.0)), d * float(np.abs(z).max(initial=0.0)),
             np.finfo(float).tiny)
    zs = ws / d
    r = np.minimum(z / zs, w / ws)
    res = float("inf") if not np.isfinite(r).all() else float(np.abs(r).max())
    diag = np.diag(M)
    return w, res, z * np.where(diag > 0.0, diag, ws / zs) > w


def test_make_solution_is_the_definition():
    """Residual, slack and active set of random answers (exact, perturbed, with zero
    diagonal entries, negative or NaN entries) are those of the definitions, exactly."""
    rng = np.random.default_rng(7)
    for k in range(200):
        n = int(rng.integers(1, 12))
        B = rng.standard_normal((n, n))
        M = B @ B.T * 10.0 ** rng.integers(-8, 8)
        if k % 5 == 0:
            M[0, :] = M[:, 0] = 0.0
        if k % 17 == 0:
            M[:] = 0.0
        q = rng.standard_normal(n) * 10.0 ** rng.integers(-8, 8)
        z = np.maximum(rng.standard_normal(n), 0.0) * 10.0 ** rng.integers(-8, 8)
        if k % 7 == 0:
            z[0] = -z[0] - 1.0
        if k % 11 == 0:
            z[-1] = np.nan
        with np.errstate(over="ignore", invalid="ignore"):      # 1e-16 scales: inf is an answer
            sol = make_solution(M, q, z, 1e-8, "x")
            w, res, active = _old_residual_and_active(M, q, z)
        assert np.array_equal(sol.w, w, equal_nan=True)
        assert sol.residual == res and np.array_equal(sol.active, active)
        assert sol.found == (res <= 1e-8)


def test_in_front_is_skipped_only_without_open_targets():
    """Without an open target surface no row can be behind one: ``System.open_rows`` is
    False on every row of every step, which is what the skip assumes; the paper's bars
    (faces ``right`` and ``left``) have open targets and keep the test."""
    stepper, steps = _states(_three_bodies(), 2e-3, 30)
    assert not stepper.open_targets
    rows = [g for _, _, g in steps if g.size]
    assert rows and not any(stepper.system.open_rows(g).any() for g in rows)
    bars, _, _ = prepare(paper.bar_scene(10), dt=paper.cfl_dt(10))
    assert bars.open_targets


def test_step_products_skip_scipys_dispatch(monkeypatch):
    """The step's, the recorder's and the driver's own sparse products on a contact run of
    the paper's bars go to the kernel directly: none passes scipy's ``@`` (3-4 us each)."""
    own = ("dynamics/step.py", "dynamics/simulate.py", "dynamics/reactions.py")
    calls = []
    base = sp._base._spbase
    orig = base.__matmul__

    def counted(self, other):
        frame = sys._getframe(1)
        caller = frame.f_code.co_filename.replace("\\", "/")
        # the operators' and the impulses' own products (another part's) are not counted here
        if caller.endswith(own) and isinstance(other, np.ndarray) and other.ndim == 1 \
                and not isinstance(frame.f_locals.get("self"), Operators) \
                and frame.f_code.co_name not in ("_jump_work", "_impulse_friction_work"):
            calls.append(caller)
        return orig(self, other)
    monkeypatch.setattr(base, "__matmul__", counted)
    made = []
    for n in (1, 30):       # the setup's products (once per run) cancel
        calls.clear()
        res = sc.simulate(paper.bar_scene(10), dt=paper.cfl_dt(10), t_end=n * paper.cfl_dt(10))
        made.append(len(calls))
    assert res.stats["lcp_solves"] > 10 and res.stats["impulses"] > 0
    assert made[1] == made[0]
