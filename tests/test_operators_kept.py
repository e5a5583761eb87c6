"""What the contact operators keep between rebuilds gives what building them afresh gives.

Rows on a curved obstacle keep their sparsity while their values move every step:
:class:`~skfem_contact.dynamics.mobility.Mobility` then keeps what depends on the
sparsity alone (``_Pattern``). These tests check that kept part against a rebuild
from nothing (bit for bit, on the same stored responses) and against dense
constrained solves (an independent reference), in runs whose sparsity changes.
"""
import itertools

import numpy as np
import pytest
import scipy.sparse as sp

import skfem_contact as sc
from skfem_contact.apps import bench
from skfem_contact.dynamics import mobility
from skfem_contact.dynamics.mobility import Mobility


def _rows_pair(stepper, geom, seed):
    """``geom.D`` with each row's values rotated by a random angle: the same sparsity."""
    D = geom.D.tocsr().copy()
    rng = np.random.default_rng(seed)
    for i in range(D.shape[0]):
        a, b = D.indptr[i], D.indptr[i + 1]
        if b - a == 2:                       # (x, y) of one node: turn the normal
            t = rng.uniform(-0.4, 0.4)
            x, y = D.data[a:b]
            D.data[a:b] = np.cos(t) * x - np.sin(t) * y, np.sin(t) * x + np.cos(t) * y
    return D


def _fresh(mob, D):
    """The response of ``D`` on ``mob``'s stored responses, its pattern set up anew."""
    mob._pattern, mob._last = None, None
    return mob.apply(D)


def _held_block():
    """The bench block held along its top: no floating frame, no mean-axis rows."""
    scene = bench.block_scene(8)
    b = scene.bodies[0]
    body = sc.ElasticBody(b.mesh, b.material, model=b.model, supports={"top": "xy"})
    return sc.Scene([body], contacts=[sc.Contact(body, scene.contacts[0].b, "bottom")],
                    gravity=scene.gravity)


@pytest.mark.parametrize("which", ["kss", "mss"])
@pytest.mark.parametrize("held", [False, True])
def test_kept_pattern_equals_a_rebuild_and_the_dense_solve(which, held):
    """Values that move on a kept sparsity, then another sparsity, then the first again:
    each response and its ``D W`` equal those set up from nothing, bit for bit, and
    the dense constrained solve to round-off; only a new sparsity sets one up. A free
    block (mean-axis correction ``Z c``) and a held one (none)."""
    scene = _held_block() if held else bench.block_scene(8)
    stepper, state, geom = sc.prepare(scene, bench.block_dt())
    assert (stepper.kss.S is None) is held
    solver = getattr(stepper, which)
    mob = Mobility(solver, stepper.system.n_dofs)
    D1, D2 = _rows_pair(stepper, geom, 1), _rows_pair(stepper, geom, 2)
    half = sp.csr_matrix(D1[::2])            # other rows: another sparsity
    for k, D in enumerate([D1, D2, half, D1, _rows_pair(stepper, geom, 3)]):
        builds = mob.pattern_builds
        W = mob.apply(D)
        assert mob.pattern_builds == builds + (k in (0, 2, 3))
        G = W.gram().copy()
        ref = solver.solve(D.T.toarray())
        scale = np.abs(ref).max()
        assert np.abs(W.toarray() - ref).max() <= 1e-13 * scale
        DW = D @ ref
        assert np.abs(G - DW).max() <= 1e-13 * np.abs(DW).max()
        again = _fresh(mob, D)
        assert again is not W
        assert np.array_equal(again.T, W.T) and np.array_equal(again.c, W.c)
        assert np.array_equal(again.gram(), G)


def test_rolling_disk_runs_the_same_with_and_without_kept_patterns(monkeypatch):
    """A spinning, sliding disk: its rows turn every step and new check points close,
    so the sparsity is kept for some steps and changes on others. The run equals,
    bit for bit, the run that sets every pattern up anew."""
    def run():
        scene = bench.disk_scene(3)
        stepper, state, geom = sc.prepare(scene, bench.cfl_dt(scene, 1.0))
        out = [s.V.copy() for s, _, _ in itertools.islice(sc.evolve(stepper, state, geom), 30)]
        return out, stepper

    kept, stepper = run()
    builds, patterns = stepper.operator_builds, stepper.kmob.pattern_builds
    assert builds >= 20 and 1 < patterns < builds     # values moved on kept patterns, and not only
    monkeypatch.setattr(mobility._Pattern, "matches", lambda self, D: False)
    fresh, stepper = run()
    assert stepper.kmob.pattern_builds == stepper.kmob.builds
    assert all(np.array_equal(a, b) for a, b in zip(kept, fresh))


def test_bench_shapes_names_a_bad_shape_and_tables_the_patterns():
    """``bench --shapes`` refuses a shape it does not know, naming the argument; its table
    shows the bare K* solve and the patterns set up next to the operator builds."""
    with pytest.raises(ValueError, match="shapes"):
        bench.bench_shapes(shapes=("flat", "round"), sizes=(300,))
    with pytest.raises(SystemExit, match="--shape-names"):
        bench._shape_names("flat,round")
    r = bench.bench_shape("rolling", 300, steps=2, warmup=1)
    assert 1 <= r["pattern_builds"] <= r["contact"]["operator_builds"]
    table = bench.shapes_table([r])
    assert "bare K* solve" in table and f"({r['pattern_builds']})" in table
