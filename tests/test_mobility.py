"""The condensed responses ``W = M* D^T`` (kept as ``R - Z c``) against dense constrained solves."""
import numpy as np
import pytest
import scipy.sparse as sp

import skfem_contact as sc
from skfem_contact.apps.bench import block_dt, block_scene
from skfem_contact.model.meshes import bar
from skfem_contact.dynamics.mobility import Mobility
from skfem_contact.dynamics.system import linearize, vertex_deformation


def _block(nx, dt_factor, mass="consistent"):
    scene = block_scene(nx)
    if mass != "consistent":
        b = scene.bodies[0]
        body = sc.ElasticBody(b.mesh, b.material, model=b.model, mass=mass)
        scene = sc.Scene([body], contacts=[sc.Contact(body, scene.contacts[0].b, "bottom")],
                         gravity=scene.gravity)
    return sc.prepare(scene, block_dt() * dt_factor)


def _check(W, D, ref):
    rng = np.random.default_rng(1)
    scale = np.abs(ref).max()
    assert np.abs(W.toarray() - ref).max() <= 1e-13 * scale
    x, y = rng.standard_normal(ref.shape[1]), rng.standard_normal(ref.shape[0])
    assert np.abs(W @ x - ref @ x).max() <= 1e-12 * np.abs(ref @ x).max()
    assert np.abs(W.rmatvec(y) - ref.T @ y).max() <= 1e-12 * np.abs(ref.T @ y).max()
    some = np.arange(0, ref.shape[1], 3)           # only some rows: only their responses read
    assert np.abs(W.rmatvec(y, some) - (ref.T @ y)[some]).max() <= 1e-12 * np.abs(ref.T @ y).max()
    DW = D @ ref
    assert np.abs(W.gram() - DW).max() <= 1e-13 * np.abs(DW).max()    # from the kept block


@pytest.mark.parametrize("nx, dt_factor, sparse", [(64, 1.0, True), (16, 300.0, False)])
def test_response_equals_the_constrained_solve(nx, dt_factor, sparse):
    """The unconstrained response to a unit load decays away from it (to 1e-16 within
    some 30 elements at CFL < 1): kept sparse on a large mesh; on a small mesh or at
    a large dt it fills the body and is kept dense. Both equal M* D^T to round-off."""
    stepper, state, geom = _block(nx, dt_factor)
    mob = Mobility(stepper.kss, stepper.system.n_dofs)
    W = mob.apply(geom.D)
    assert sp.issparse(mob.R) is sparse
    if sparse:
        assert mob.R.nnz < 0.3 * np.prod(mob.R.shape)
    _check(W, geom.D, stepper.kss.solve(geom.D.T.toarray()))


def test_new_rows_on_the_same_dofs_need_no_new_solve():
    """A rotated normal changes D, not the DOFs it touches: products, no solves."""
    stepper, state, geom = _block(8, 1.0)
    mob = Mobility(stepper.kss, stepper.system.n_dofs)
    mob.apply(geom.D)
    solves = mob.solves
    assert solves == np.unique(geom.D.indices).size
    # the plane's normal tilted by 0.3 rad: the y rows gain x parts at the same nodes
    c, s = np.cos(0.3), np.sin(0.3)
    sysm = stepper.system
    tilted = sc.RigidPlane(point=(0.0, 0.0), normal=(s, c))
    body = sysm.bodies[0]
    rows = tilted.rows(sysm.scene.contacts[0], (state.X[0], state.theta[0]))
    D2, _ = sysm.gap_matrices(rows)
    W2 = mob.apply(D2)
    new_dofs = np.setdiff1d(np.unique(D2.indices), np.unique(geom.D.indices)).size
    assert mob.solves == solves + new_dofs
    # the kept block of R at the touched DOFs equals R's rows there
    touched = np.flatnonzero(mob.slot >= 0)
    R = mob.R.toarray() if sp.issparse(mob.R) else mob.R
    kept = mob.slot[touched]
    assert np.array_equal(mob.block(kept), R[touched][:, kept])
    W3 = mob.apply(D2)                       # the same rows again: nothing solved
    assert mob.solves == solves + new_dofs
    ref = stepper.kss.solve(D2.T.toarray())
    _check(W2, D2, ref)
    _check(W3, D2, ref)
    assert body is sysm.bodies[0]


def test_lumped_mass_jump_response_is_exactly_local():
    """With a lumped mass the unconstrained M^{-1} D^T has one entry per DOF touched."""
    stepper, state, geom = _block(8, 1.0, mass="lumped")
    mob = Mobility(stepper.mss, stepper.system.n_dofs)
    Y = mob.apply(geom.D)
    assert sp.issparse(mob.R) and mob.R.nnz == np.unique(geom.D.indices).size
    _check(Y, geom.D, stepper.mss.solve(geom.D.T.toarray()))


def test_vertex_deformation_reads_the_check_points_only():
    """Against the full scatter of V over the mesh, with a supported (fixed) edge."""
    mat = sc.Material(E=100.0, nu=0.3, rho=1.0)
    body = sc.ElasticBody(bar(1.0, 0.5, 6, 3), mat, supports={"left": "xy"})
    plane = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    contact = sc.Contact(body, plane, surface_a="bottom")
    stepper, state, geom = sc.prepare(sc.Scene([body], contacts=[contact]), 1e-3)
    sysm = stepper.system
    V = np.random.default_rng(0).standard_normal(sysm.n_dofs)
    full = np.zeros(body.basis.N)
    full[body.free_dofs] = V
    ref = full[body.node_dofs]
    verts = contact.check_vertices
    v = vertex_deformation(sysm, V, 0, verts)
    assert np.array_equal(v[:, verts], ref[:, verts])
    assert not v[:, np.setdiff1d(np.arange(v.shape[1]), verts)].any()
    left = body.mesh.p[0, verts] == 0.0      # the supported corner reads zero
    assert left.any() and not v[:, verts[left]].any()
    # and the gaps built from it are the deformed gaps
    g = linearize(sysm, state.X, state.theta, V=V)
    np.testing.assert_allclose(g.D @ V + g.G0, -(body.mesh.p[1, verts] + ref[1, verts]),
                               rtol=0, atol=1e-14)


def test_plane_closed_form_equals_the_generic_surface():
    plane = sc.RigidPlane(point=(0.3, -0.2), normal=(1.0, 2.0), velocity=(0.1, -0.4))
    generic = sc.ImplicitSurface(plane.g, plane.grad, velocity=plane.velocity)
    x = np.random.default_rng(2).standard_normal((2, 7))
    for a, b in zip(plane._at(x, 0.7), generic._at(x, 0.7)):
        np.testing.assert_allclose(a, b, rtol=1e-15, atol=1e-15)


def test_far_open_rows_cost_no_solves():
    """A whole-boundary contact of a spinning disk on a plane: only the rows that can
    close get responses (a solve per DOF they touch), not the 64 far-open check points."""
    from skfem import MeshTri
    disk = sc.ElasticBody(MeshTri.init_circle(4).translated((0.0, 1.0)),
                          sc.Material(E=1e4, nu=0.3, rho=1.0), velocity=(0.5, 0.0),
                          angular_velocity=-2.0)
    scene = sc.Scene([disk], contacts=[sc.Contact(disk, sc.RigidPlane())], gravity=(0.0, -9.81))
    stepper, state, geom = sc.prepare(scene, 2e-3, crosscheck=True)
    assert geom.size == 64
    for state, report, geom in sc.evolve(stepper, state, geom):
        gap = geom.D @ state.V + geom.G0              # the true gaps at the new pose
        assert report.crosscheck <= 1e-8 and gap.max() <= 1e-12
        if state.step == 40:
            break
    assert 0 < stepper.kmob.solves <= 16
