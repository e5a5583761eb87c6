"""Property tests (hypothesis): random symmetric PSD LCPs and random block-on-plane scenes.

LCPs: ``solve_lcp`` with "lemke" and with "osqp" must both reach the residual
tolerance and agree on what is unique for a symmetric PSD LCP: the slack ``w``
and ``M z`` (``z`` itself is not unique when ``M`` is singular, e.g. for
duplicated constraints).  Each problem has a planted solution, so ``w`` is also
checked against the exact answer.

Scenes: a block of random size, material, mesh, orientation, velocity and spin
hits a rigid plane with a random step; every run must keep the invariants of
``test_hard_cases``: finite, bounded penetration, no energy gain, QP = Lemke on
every step, residual <= 1e-8.

Examples are derandomized so the suite is reproducible; drop ``derandomize``
locally to explore new examples.
"""
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skfem_contact as sc
from skfem_contact.lcp import lcp_residual, solve_lcp
from skfem_contact.lcp.core import lcp_scales
from skfem_contact.model.meshes import bar

from conftest import FLOOR, PEN_EXACT, ROT, TOL, motion_dt, planted, rotated


# ------------------------------------------------------------------- LCPs
@st.composite
def psd_lcps(draw):
    """``(M, q, w*)``: a symmetric PSD LCP of size 1..12 and its unique slack."""
    kind = draw(st.sampled_from(["full", "rank_deficient", "duplicated", "scaled_duplicates",
                                 "zero_rows", "integer"]))
    n = draw(st.integers(1, 12))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    frac_active = draw(st.sampled_from([0.2, 0.5, 1.0]))
    frac_deg = draw(st.sampled_from([0.0, 0.3]))
    if kind == "integer":          # small integers: exact ties everywhere
        r = draw(st.integers(1, n))
        B = np.array(draw(st.lists(st.integers(-2, 2), min_size=n * r, max_size=n * r)),
                     float).reshape(n, r)
        M = B @ B.T
        z = np.array(draw(st.lists(st.integers(0, 2), min_size=n, max_size=n)), float)
        w = np.array(draw(st.lists(st.integers(0, 2), min_size=n, max_size=n)), float)
        w[z > 0] = 0.0
        q = w - M @ z
    elif kind in ("full", "rank_deficient"):
        r = n if kind == "full" else draw(st.integers(1, max(n - 1, 1)))
        B = rng.standard_normal((n, r))
        M = B @ B.T + (1e-3 * np.eye(n) if kind == "full" else 0.0)
        q, _, w = planted(M, rng, frac_active, frac_deg)
    else:                          # a smaller problem whose rows are repeated (and scaled)
        m = draw(st.integers(1, n))
        B = rng.standard_normal((m, draw(st.integers(1, m))))
        M0 = B @ B.T
        if kind == "zero_rows":    # constraints that nothing moves: w_i = q_i >= 0
            M0[:, 0] = M0[0, :] = 0.0
        q0, _, w0 = planted(M0, rng, frac_active, frac_deg)
        if kind == "zero_rows":
            q0[0] = w0[0] = abs(q0[0])
        idx = np.r_[np.arange(m), rng.integers(0, m, n - m)]
        d = rng.uniform(0.1, 10.0, n) if kind == "scaled_duplicates" else np.ones(n)
        M = d[:, None] * M0[np.ix_(idx, idx)] * d[None, :]
        q, w = d * q0[idx], d * w0[idx]
    a = 10.0 ** draw(st.integers(-8, 8))     # units of M
    b = 10.0 ** draw(st.integers(-8, 8))     # units of q (z scales by b / a)
    return a * M, b * q, b * w


@settings(max_examples=500, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(psd_lcps())
def test_lemke_and_osqp_agree_on_random_psd_lcps(problem):
    M, q, w_ref = problem
    if np.all(q >= 0.0):
        return                     # trivial: z = 0 (covered by the shortcut)
    scale = np.abs(q).max()
    sols = {s: solve_lcp(M, q, solver=s) for s in ("lemke", "osqp")}
    for name, sol in sols.items():
        assert sol.found and sol.residual <= TOL, (name, sol.residual)
        assert lcp_residual(M, q, sol.z) <= TOL
        # z >= 0 holds only to the residual (z / zs >= -tol): OSQP's raw answer returns
        # z_i = -4e-12 (of max z ~ 1) and the unclipped polish z_i = -2e-14 (of 274)
        assert sol.z.min() >= -TOL * lcp_scales(M, q)[1]
        np.testing.assert_allclose(sol.w, M @ sol.z + q, rtol=0, atol=1e-12 * scale)
        assert np.abs(sol.w - w_ref).max() <= 1e-6 * scale, (name, np.abs(sol.w - w_ref).max() / scale)
    lk, qp = sols["lemke"], sols["osqp"]
    assert np.abs(lk.w - qp.w).max() <= 1e-6 * scale
    assert np.abs(M @ lk.z - M @ qp.z).max() <= 1e-6 * scale


# ------------------------------------------------------------------ scenes


@st.composite
def block_scenes(draw):
    L = 10.0 ** draw(st.floats(-3.0, 1.0))
    H = L * draw(st.floats(0.5, 2.0))
    mat = sc.Material(E=10.0 ** draw(st.floats(3.0, 11.0)), nu=draw(st.floats(0.0, 0.45)),
                      rho=10.0 ** draw(st.floats(0.0, 4.0)))
    c = mat.wave_speed
    nx, ny = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    angle = draw(st.floats(0.0, np.pi / 2))
    speed = c * 10.0 ** draw(st.floats(-5.0, -2.0))          # small strains
    inc = draw(st.floats(-1.0, 1.0))                         # impact direction vs the normal
    spin = draw(st.sampled_from([0.0, 1.0])) * draw(st.floats(-1.0, 1.0)) * speed / L
    dt = L / c * 10.0 ** draw(st.floats(-1.3, 0.3))         # 0.05 to 2 transits of L
    gap = draw(st.floats(0.0, 20.0)) * speed * np.cos(inc) * dt
    mesh = rotated(bar(L, H, nx, ny), angle)
    mesh = mesh.translated((0.0, gap - mesh.p[1].min()))
    body = sc.ElasticBody(mesh, mat, model=draw(st.sampled_from(["plane_strain", "plane_stress"])),
                          thickness=L, velocity=(speed * np.sin(inc), -speed * np.cos(inc)),
                          angular_velocity=spin, mass=draw(st.sampled_from(["consistent", "lumped"])))
    scene = sc.Scene([body], [sc.Contact(body, FLOOR)])
    return scene, body, dt, min(L / nx, H / ny)


@settings(max_examples=100, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(block_scenes())
def test_random_block_hitting_a_plane_keeps_the_invariants(case):
    scene, body, dt, h = case
    res = sc.simulate(scene, dt=dt, t_end=120 * dt, crosscheck=True)
    arrays = [res.contact_force, res.impulse, res.com_position, res.com_velocity, res.rotation,
              res.angular_velocity, res.penetration, res.residual, res.crosscheck,
              *res.energy.values()]
    assert all(np.all(np.isfinite(a)) for a in arrays)
    # linearised gaps of t_i: exact up to round-off without rotation; with rotation (the
    # impact of a tilted block spins it) they miss O(dt) of the motion (seen <= 3e-3 v dt)
    assert res.penetration.max() <= PEN_EXACT * h + ROT * motion_dt(res)
    E = res.energy["total"]
    assert E.max() - E[0] <= 1e-3 * E[0]
    assert res.crosscheck.max() <= 1e-6
    assert res.residual.max() <= TOL
