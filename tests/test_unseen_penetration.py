"""The nodes the second pass leaves to the first are measured, not assumed out.

Two flat blocks of unequal meshes pressed face to face: the second pass drops
``b``'s nodes as conforming (the first pass holds ``a``'s), and the strain bends
``b``'s face between ``a``'s check points into ``a``. Neither the rows nor
``Result.penetration`` see it; ``Result.unseen_penetration`` must, and equal an
independent brute-force measure: every node of ``b``'s face against ``a``'s
deformed face polyline, from the nodal displacements alone.
"""
import warnings

import numpy as np
import pytest
import skfem as fem

import skfem_contact as sc
from skfem_contact.dynamics.system import body_fields
from skfem_contact.errors import SurfaceWarning
from skfem_contact.model import meshes

MAT = sc.Material(E=1e6, nu=0.25, rho=500.0)
DT, STEPS = 5e-4, 12


def _blocks(ny_b, quadratic):
    def blk(x0, y0, w, h, nx, ny):
        m = fem.MeshQuad.init_tensor(np.linspace(x0, x0 + w, nx + 1), np.linspace(y0, y0 + h, ny + 1))
        return meshes.quadratic(m) if quadratic else m
    A = sc.ElasticBody(blk(0.0, 0.0, 0.4, 0.2, 6, 3), MAT, velocity=(1.0, 0.0), name="A")
    B = sc.ElasticBody(blk(0.4005, 0.1, 0.3, 0.3, 4, ny_b), MAT, velocity=(-0.5, 0.0), name="B")
    return A, B


def _face(body, x0):
    """Nodes of ``body`` on the line x = x0 as meshed, ordered along y."""
    p = body.mesh.p
    idx = np.flatnonzero(np.abs(p[0] - x0) < 1e-12)
    return idx[np.argsort(p[1, idx])]


def _brute_depth(system, state, A, B):
    """Deepest node of A's right face inside B's deformed left face (m): each node against
    the segment of B's face polyline whose span in y holds it, along that segment's normal
    out of B; nodes beyond B's face are not inside it."""
    xa = A.mesh.p + body_fields(system, 0, state)[0]
    xb = B.mesh.p + body_fields(system, 1, state)[0]
    fa, fb = xa[:, _face(A, 0.4)], xb[:, _face(B, 0.4005)]
    worst = 0.0
    for q in fa.T:
        for s0, s1 in zip(fb.T[:-1], fb.T[1:]):
            t = s1 - s0
            xi = (q - s0) @ t / (t @ t)
            if 0.0 <= xi <= 1.0:
                n = np.array([-t[1], t[0]]) / np.linalg.norm(t)     # B's face runs up: -x
                worst = max(worst, float((q - s0) @ -n) if n[0] < 0 else float((q - s0) @ n))
    return worst


def _run(ny_b, quadratic, swap=True, steps=STEPS):
    A, B = _blocks(ny_b, quadratic)
    contact = sc.Contact(B, A) if swap else sc.Contact(A, B)
    scene = sc.Scene([A, B], contacts=[contact])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = sc.simulate(scene, dt=DT, t_end=steps * DT)
    return A, B, scene, res, [w for w in caught if issubclass(w.category, SurfaceWarning)]


@pytest.mark.parametrize("ny_b, quadratic", [(2, True), (4, False)])
def test_the_unseen_depth_is_the_brute_force_depth(ny_b, quadratic):
    deepest = int(np.argmax(_run(ny_b, quadratic)[3].unseen_penetration))
    A, B, scene, res, warned = _run(ny_b, quadratic, steps=deepest)   # ends at the deepest
    st, _, _ = sc.prepare(scene, DT)
    state = res.final_state
    depth = _brute_depth(st.system, state, A, B)
    h = 0.1 if not quadratic else 0.075     # B's face segments (its mesh's node spacing)
    assert depth > 1e-3 * h                 # the scene does bend A's face into B
    assert res.unseen_penetration[-1] == pytest.approx(depth, rel=1e-9)
    assert res.penetration.max() < 1e-3 * depth      # the rows never saw it
    assert warned and "unseen_penetration" in str(warned[0].message)


def test_coarser_b_leaves_nothing_unseen():
    # B's first two face nodes (y = 0.1, 0.25) on A's face (y <= 0.2): A's nodes at 0.133
    # and 0.2 keep rows of the second pass (not conforming), so nothing is left unseen,
    # at any step
    for steps in range(2, STEPS + 1, 2):
        A, B, scene, res, warned = _run(2, False, steps=steps)
        st, _, _ = sc.prepare(scene, DT)
        assert _brute_depth(st.system, res.final_state, A, B) <= 1e-9 * 0.1
    assert res.unseen_penetration.max() <= 1e-9 * 0.1
    assert not warned
