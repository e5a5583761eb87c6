"""Coulomb friction on every kind of contact, against exact references (issue 13).

References: two-body sliding (a block on a free slab that rests on a frictionless
floor: the horizontal momentum is conserved, the relative slip stops after
``v0 / (mu g (1 + m_b / m_s))``), a block dropped on a conveyor plane moving at
``U`` (it reaches ``U`` after ``U / (mu g)``, the belt does ``m U^2`` of work and
friction dissipates half of it), a spinning disk on a floor (``omega`` falls at
``mu m g R / I`` and ``v`` at ``mu g`` until it rolls). Every run is solved by
both frictional methods on every step (``crosscheck=True``: Lemke on the
Stewart-Trinkle LCP against NSGS). And the bookkeeping: ``scene.effects()``,
``mu = 0`` on the frictionless path, ``friction_force`` saved, a checkpoint
resumed only with the same ``mu``.
"""
import pathlib
import warnings

import numpy as np
import pytest
from skfem import MeshQuad, MeshTri

import skfem_contact as sc
from skfem_contact.errors import CourantWarning

G = 9.81
STEEL = sc.Material(E=2e9, nu=0.3, rho=7850.0)
#: the largest relative difference of the two frictional methods' outcomes on a step
CROSS = 1e-6


def rect(x0, x1, y0, y1, nx, ny):
    m = MeshQuad.init_tensor(np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1))
    return m.with_boundaries({"bottom": lambda x: np.isclose(x[1], y0),
                              "top": lambda x: np.isclose(x[1], y1)})


def block(rigid, mesh, velocity=(0.0, 0.0)):
    if rigid:
        return sc.RigidBody(mesh, density=STEEL.rho, model="plane_strain", velocity=velocity)
    return sc.ElasticBody(mesh, STEEL, model="plane_strain", velocity=velocity)


def run(scene, dt, n, **kw):
    with warnings.catch_warnings():      # slow sliding: waves need not be resolved
        warnings.simplefilter("ignore", CourantWarning)
        return sc.simulate(scene, dt=dt, t_end=n * dt, crosscheck=True, **kw)


def first(t, where):
    """The first time where ``where`` holds."""
    assert where.any()
    return t[np.argmax(where)]


# ------------------------------------------------------------ two elastic bodies
def slide_on_slab(rigid, mu=0.3, v0=1.0):
    """A block (elastic or ``RigidBody``) at ``v0`` on a steel slab held in y only, for 26
    steps of T/20, T the two-body stopping time. Returns ``(v0, m_b, m_s, T, dt, res)``."""
    blk = block(rigid, rect(0.1, 0.2, 0.0, 0.05, 4, 2), velocity=(v0, 0.0))
    slab = sc.ElasticBody(rect(0.0, 0.5, -0.05, 0.0, 10, 1), STEEL, model="plane_strain",
                          supports={"bottom": "y"})
    scene = sc.Scene([blk, slab], [sc.Contact(blk, slab, surface_a="bottom", surface_b="top",
                                              friction=mu)], gravity=(0.0, -G))
    mb, ms = 0.1 * 0.05 * STEEL.rho, 0.5 * 0.05 * STEEL.rho
    T = v0 / (mu * G * (1 + mb / ms))
    dt = T / 20
    return v0, mb, ms, T, dt, run(scene, dt, 26)


def test_a_block_slides_on_a_free_slab_until_they_move_together():
    """An elastic block at v0 on an elastic slab free to slide (its bottom held in y
    only, so no force acts along x). Friction pulls them together: the relative speed
    falls at mu g (1 + m_b / m_s) and the slip stops at T = v0 / (mu g (1 + m_b / m_s)),
    both then moving at m_b v0 / (m_b + m_s); the x momentum is conserved throughout and
    friction dissipates the relative kinetic energy m_b m_s v0^2 / (2 (m_b + m_s))."""
    v0, mb, ms, T, dt, res = slide_on_slab(False)
    vb, vs = res.com_velocity[:, 0, 0], res.com_velocity[:, 1, 0]
    assert first(res.t, vb - vs <= 1e-6 * v0) == pytest.approx(T, abs=1e-6 * dt)
    common = mb * v0 / (mb + ms)
    # both ring elastically once stuck: their COM speeds swing about the common one
    assert vb[-1] == pytest.approx(common, rel=1e-3) and vs[-1] == pytest.approx(common, rel=1e-3)
    p = res.momentum[:, :, 0].sum(axis=1)
    assert np.abs(p - p[0]).max() <= 1e-9 * mb * v0            # measured 1.9e-10
    E = res.energy
    assert E["friction"][-1] == pytest.approx(0.5 * mb * ms / (mb + ms) * v0**2, rel=1e-4)
    assert E["friction"][-1] == pytest.approx(E["total"][0] - E["total"][-1], rel=1e-4)
    assert res.crosscheck.max() <= CROSS


# ------------------------------------------------------------ moving obstacle
def conveyor(rigid, mu=0.3, U=0.5):
    blk = block(rigid, rect(0.0, 0.1, 0.0, 0.05, 10, 5) if rigid else rect(0.0, 0.1, 0.0, 0.05, 4, 2))
    belt = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0), velocity=(U, 0.0))
    return sc.Scene([blk], [sc.Contact(blk, belt, surface_a="bottom", friction=mu)],
                    gravity=(0.0, -G))


@pytest.mark.parametrize("rigid", [True, False], ids=["rigid", "elastic"])
def test_a_block_on_a_conveyor_reaches_the_belt_speed(rigid):
    """Placed at rest on a belt at U: pulled at mu g until it moves with the belt at
    T = U / (mu g). The belt's work m U^2 (``-potential``) is half kinetic energy, half
    dissipated by friction (``energy["friction"]``). The elastic block rings in shear
    once it sticks (its COM speed swings by 2e-3 U about U): its figures are means."""
    mu, U = 0.3, 0.5
    T = U / (mu * G)
    n = 100 if rigid else 30
    dt = T / n
    res = run(conveyor(rigid, mu, U), dt, n + 12)
    m = 0.1 * 0.05 * STEEL.rho
    vx = res.com_velocity[:, 0, 0]
    reach = first(res.t, vx >= U * (1 - 1e-6))
    assert reach == pytest.approx(T, abs=1e-6 * dt if rigid else 1.01 * dt)
    assert vx[res.t >= reach].mean() == pytest.approx(U, rel=1e-12 if rigid else 1e-4)
    E = res.energy
    assert -E["potential"][-1] == pytest.approx(m * U**2, rel=1e-9 if rigid else 2e-3)
    assert E["friction"][-1] == pytest.approx(0.5 * m * U**2, rel=1e-9 if rigid else 1e-3)
    # the balance closes: what the belt did is the kinetic (and strain) energy plus friction
    work = -E["potential"][-1]
    assert E["kinetic"][-1] + E["strain"][-1] + E["friction"][-1] == pytest.approx(work, rel=1e-8)
    assert res.crosscheck.max() <= CROSS
    assert np.all(np.diff(E["friction"]) >= -1e-12 * E["friction"][-1])   # never negative


# ------------------------------------------------------------------ bookkeeping
def test_effects_say_where_friction_is_active():
    blk = block(True, rect(0.0, 0.1, 0.0, 0.05, 2, 1))
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    wall = sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0))
    eff = sc.Scene([blk], [sc.Contact(blk, floor, surface_a="bottom", friction=0.2, name="floor"),
                           sc.Contact(blk, wall, name="wall")]).effects()
    assert eff["friction"] is True and eff["friction_contacts"] == ["floor"]
    eff = sc.Scene([blk], [sc.Contact(blk, floor, surface_a="bottom", friction=0.0)]).effects()
    assert eff["friction"] is False and eff["friction_contacts"] == []


def test_mu_zero_takes_the_frictionless_path_exactly():
    """``friction=0`` everywhere: no slip rows, no tangential unknowns, and the run is
    the frictionless one bit for bit (a frictional step would differ at round-off)."""
    def scene(**kw):
        blk = block(False, rect(0.0, 0.1, 0.0, 0.05, 4, 2), velocity=(1.0, -0.2))
        floor = sc.RigidPlane(point=(0.0, -1e-4), normal=(0.0, 1.0))
        return sc.Scene([blk], [sc.Contact(blk, floor, surface_a="bottom", **kw)], gravity=(0.0, -G))

    zero, plain = scene(friction=0.0), scene()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CourantWarning)
        assert sc.prepare(zero, dt=1e-5)[2].tangent is None            # no slip rows
    a, b = run(zero, 1e-5, 80), run(plain, 1e-5, 80)
    assert a.stats["lcp_solves"] > 0 and a.stats["impulses"] > 0       # it did touch
    assert a.friction_force is None and not a.energy["friction"].any() and "stick" not in a.stats
    for name in ("contact_force", "impulse", "com_velocity", "com_position", "rotation", "crosscheck"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.solver == b.solver and not any("nsgs" in s or "lemke" == s for s in a.solver)


def test_friction_force_is_saved_and_loaded(tmp_path):
    res = run(conveyor(True), 0.5 / (0.3 * G) / 20, 25)
    npz, csv = res.save(tmp_path / "belt")
    back = sc.load(npz)
    assert np.array_equal(back.friction_force, res.friction_force)
    assert back.stats["stick"] == res.stats["stick"] > 0 and back.stats["slip"] == res.stats["slip"] > 0
    assert np.array_equal(back.energy["friction"], res.energy["friction"])
    header = csv.read_text().splitlines()[0].split(",")
    col = np.loadtxt(csv, delimiter=",", skiprows=1)[:, header.index(f"friction_{res.contact_names[0]}")]
    assert np.array_equal(col, res.friction_force[:, 0])


def test_a_checkpoint_refuses_another_mu(tmp_path):
    path = tmp_path / "belt.ckpt"
    dt = 0.5 / (0.3 * G) / 20
    run(conveyor(True, mu=0.3), dt, 6, checkpoint=path, every=2)
    same = run(conveyor(True, mu=0.3), dt, 8, checkpoint=path, resume=True)
    assert same.t.size == 9
    with pytest.raises(ValueError, match="checkpoint"):
        run(conveyor(True, mu=0.31), dt, 10, checkpoint=path, resume=True)


# ------------------------------------------------------ floating frame with rotation
def test_a_spinning_disk_is_braked_then_rolls():
    """A rigid disk set down spinning (omega0, no speed) on a floor: the contact point
    slides, friction mu m g decelerates the spin at mu m g R / I and pushes the centre
    at mu g, until the point stops sliding, v = -omega R, at t = omega0 R / (mu g (1 + m R^2 / I)).
    The spin is slow (0.1 rad/s): the polygon turns by theta = 3e-5 rad before it rolls,
    a point contact on one vertex (with the polygon's own inertia), whose normal force
    gains the lever R theta: a torque m g R theta against mu m g R, 1e-4 of it (at
    0.5 rad/s it is 2e-3)."""
    R, mu, w0 = 0.05, 0.3, 0.1
    m0 = MeshTri.init_circle(3)
    disk = sc.RigidBody(MeshTri(m0.p * R + np.array([[0.0], [R]]), m0.t), density=1000.0,
                        model="plane_strain", angular_velocity=w0)
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    scene = sc.Scene([disk], [sc.Contact(disk, floor, friction=mu)], gravity=(0.0, -G))
    assert scene.effects()["bodies"][0]["rotation"] is True
    k = float(np.ravel(disk.inertia)[0]) / disk.mass_total / R**2   # I / (m R^2): 0.497, the 32-gon
    T = w0 * R / (mu * G * (1 + 1 / k))
    dt = T / 50
    res = run(scene, dt, 70)
    w, v, t = res.angular_velocity[:, 0], res.com_velocity[:, 0, 0], res.t
    sliding = t <= T * (1 - 1e-9)
    alpha = np.polyfit(t[sliding], w[sliding], 1)[0]
    assert alpha == pytest.approx(-mu * G / (k * R), rel=3e-4)
    assert np.polyfit(t[sliding], v[sliding], 1)[0] == pytest.approx(-mu * G, rel=3e-4)
    # stuck, the contact point's slip over each step is zero; its speed at the step ends
    # alternates +-6e-5 w0 R (the trapezoidal velocity update after a mid-step stop)
    c = (v + w * R) / (w0 * R)
    roll = first(t, np.abs(c) <= 1e-3)
    assert roll == pytest.approx(T, abs=0.51 * dt)
    assert np.abs(c[t > roll]).max() <= 1e-4 and np.abs(c[t > roll][1:] + c[t > roll][:-1]).max() <= 1e-8
    assert v[-2:].mean() == pytest.approx(-w0 * R / (1 + 1 / k), rel=1e-4)   # rolls on at that speed
    assert res.crosscheck.max() <= CROSS
    # the rest of the drop (3e-6 of it) is the plastic jumps that keep the turning vertex down
    E = res.energy
    assert E["friction"][-1] == pytest.approx(E["total"][0] - E["total"][-1], rel=1e-5)
    assert np.diff(E["total"]).max() <= 1e-12 * E["total"][0]


# ---------------------------------------------------------------- the study's case
def test_the_studys_friction_case_converges():
    """The study's sliding-to-rest rows: the stop distance error falls as dt^2, the stop
    time is read at most a step late, the friction work is the energy drop."""
    from skfem_contact.apps import study
    rows = [study.run_spec(s) for s in study.build_specs(quick=True, cases=("friction",))
            if s["family"].startswith("rigid") and s["point"] in ("T/12.5", "T/50.5")]
    coarse, fine = rows
    assert coarse["status"] == fine["status"] == "ok"
    order = np.log(coarse["stop_distance_error"] / fine["stop_distance_error"]) / np.log(50.5 / 12.5)
    assert order == pytest.approx(2.0, abs=0.05)
    for r, k in ((coarse, 12.5), (fine, 50.5)):
        assert 0.0 < r["stop_time_error"] <= 1.0 / k
        assert abs(r["dissipation_error"]) <= 1e-12


# ------------------------------------------------------------ degenerate problems
def test_an_impulse_on_a_fast_sliding_block_is_solved():
    """The impulse problem of a real step (a rigid block sliding at 1 m/s lands on an
    elastic slab that rests on a floor, tests/data/friction_sliding_impulse.npz): the
    block's rows approach at 3e-6 m/s and slide at 0.98 m/s, the slab's floor rows
    (mu = 0) approach at +-1e-12 m/s, and W is rank deficient (a rigid face). The
    residual used to judge the gaps against the 3e-6 alone, which no method's round-off
    on the 0.98 could meet (main: "no method solved", 1.4e-6). Checked here by
    Coulomb's law itself, against the problem's speed scale max |q| and the step's
    tol = 1e-8 (NSGS leaves 1e-9 m/s of approach on a pressed row, 3e-4 of the block's
    own 3e-6: what this scale admits; Lemke 4e-21)."""
    from pathlib import Path
    from skfem_contact.lcp.friction import METHODS, solve_friction
    data = np.load(Path(__file__).parent / "data" / "friction_sliding_impulse.npz")
    W, q, mu = data["W"], data["q"], data["mu"]
    for method in METHODS[2][:2]:                      # Lemke and NSGS
        sol = solve_friction(W, q, mu, solver=method, fallback=False)
        r, u, scale = sol.r, sol.u, np.abs(q).max()
        zs = np.abs(r).max()
        assert np.all(r[:, 0] >= -1e-12 * zs) and np.all(u[:, 0] >= -1e-8 * scale), method
        assert np.all(np.abs(r[:, 1]) <= mu * r[:, 0] + 1e-10 * zs), method
        pressed = r[:, 0] > 1e-8 * zs
        assert np.abs(u[pressed, 0]).max() <= 1e-8 * scale, method
        slips = pressed & (np.abs(u[:, 1]) > 1e-6 * scale)
        assert slips.sum() >= 4                         # the block's rows slide on
        assert np.allclose(r[slips, 1], -mu[slips] * r[slips, 0] * np.sign(u[slips, 1]),
                           rtol=1e-8, atol=1e-10 * zs), method
        assert np.abs(r[mu == 0, 1]).max(initial=0.0) <= 1e-12 * zs


@pytest.mark.parametrize("method", ["lemke", "nsgs", "tresca"])
def test_degenerate_problems_mixed_mu_grazing_and_open(method):
    """Rows with mu = 0 among frictional ones, a grazing contact (q_n = 0: zero normal
    force and zero gap) and a problem with every contact open, each against its exact
    answer (the planted one, or zero)."""
    from skfem_contact.lcp.friction import solve_friction
    rng = np.random.default_rng(5)
    Q, _ = np.linalg.qr(rng.standard_normal((8, 8)))
    W = (Q * np.geomspace(1.0, 0.1, 8)) @ Q.T
    mu = np.array([0.3, 0.0, 0.5, 0.0])
    # planted: 0 sticks, 1 (mu = 0) pressed and sliding freely, 2 slips, 3 open
    r = np.array([[1.0, 0.1], [0.8, 0.0], [1.2, -0.6], [0.0, 0.0]])
    u = np.array([[0.0, 0.0], [0.0, 0.7], [0.0, 0.4], [0.5, -0.3]])
    q = u.ravel() - W @ r.ravel()
    sol = solve_friction(W, q, mu, solver=method, tol=1e-10, fallback=False)
    assert np.abs(sol.r - r).max() <= 1e-7 and list(sol.status) == ["stick", "slip", "slip", "open"]
    # grazing: a contact that just touches with nothing pressing it carries nothing
    g = np.array([0.0, 0.4, -1.0, 0.2])
    sol = solve_friction(np.eye(4), g, 0.3, solver=method, tol=1e-10, fallback=False)
    assert np.abs(sol.r[0]).max() <= 1e-12 and sol.r[1, 0] == pytest.approx(1.0, rel=1e-9)
    assert sol.r[1, 1] == pytest.approx(-0.2, rel=1e-9)              # sticks: -q_t inside the cone
    # every contact open: no force at all, whatever mu and the slips
    sol = solve_friction(W, np.abs(q) + 0.1, mu, solver=method, fallback=False)
    assert not sol.r.any() and set(sol.status) == {"open"}


# ----------------------------------------------------------------------- bench
def test_bench_times_a_frictional_step_against_a_frictionless_one(capsys):
    from skfem_contact.__main__ import main
    from skfem_contact.apps.bench import bench_friction, friction_line
    r = bench_friction(nx=4, steps=2, warmup=1)
    assert r["friction"]["lcp_steps"] == r["frictionless"]["lcp_steps"] == 2   # both in contact
    assert r["ratio"] > 0 and r["dofs"] == 2 * 5 * 5 and r["contact_rows"] == 5
    assert "ratio" in friction_line(r)
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    assert "--friction" in capsys.readouterr().out


# ------------------------------------------------------------ a rigid body on an elastic one
def test_a_rigid_block_slides_on_a_free_elastic_slab_until_they_move_together():
    """The two-body law of the test above with the block a ``RigidBody``. Its five
    bottom points press a steel slab whose compliance is 1e-8 of the block's mobility,
    and the mid-segment points are (nearly) the mean of their neighbours. Lemke meets
    tol; the cross-check's NSGS creeps there, and the reference is accepted at the
    problem's round-off floor. Failed on main ("no method solved" at step 5, in the
    cross-check)."""
    v0, mb, ms, T, dt, res = slide_on_slab(True)
    assert res.crosscheck.max() <= 1e-4 and res.stats["max_residual"] <= 1e-8
    # the steps another method than Lemke answered are the fallbacks the stats count
    # (they counted none of the frictional ones)
    other = sum(any(n not in ("warm", "lemke") for n in s.split("+")) for s in res.solver if s)
    assert other > 0 and res.stats["fallbacks"] == other
    vb, vs = res.com_velocity[:, 0, 0], res.com_velocity[:, 1, 0]
    assert first(res.t, vb - vs <= 1e-6 * v0) == pytest.approx(T, abs=1e-6 * dt)
    p = res.momentum[:, :, 0].sum(axis=1)
    assert np.abs(p - p[0]).max() <= 1e-9 * mb * v0
    E = res.energy
    assert E["friction"][-1] == pytest.approx(0.5 * mb * ms / (mb + ms) * v0**2, rel=1e-5)
    assert E["friction"][-1] == pytest.approx(E["total"][0] - E["total"][-1], rel=1e-5)


def test_a_problem_below_its_round_off_floor_is_solved_exactly_on_its_slip_directions():
    """The frictional problem of that scene's fifth step (stored): no method meets
    tol = 1e-8 alone (its round-off floor, 6e-7, is far above it). The block slides, and
    with its slip directions held the problem is the sliding LCP of the normals, solved
    to round-off ("sliding"; before it, the Tresca answer was accepted relaxed at 2.4e-8).
    That answer moves the contacts as the problem with the dependent mid-segment points
    left out does (which every method solves to 1e-11). A method alone (no fallback) is
    still accepted at the floor, and an answer above the floor still fails."""
    from skfem_contact.lcp import friction as fr
    from skfem_contact.errors import LCPError
    d = np.load(pathlib.Path(__file__).parent / "data" / "friction_rigid_on_slab.npz")
    W, q, mu = d["W"], d["q"], d["mu"]
    floor = fr.round_off_floor(W)
    assert 1e-8 < floor < 1e-6
    sol = fr.solve_friction(W, q, mu, tol=1e-8)
    assert sol.solver == "sliding" and not sol.relaxed
    assert fr.coulomb_residual(W, q, mu, sol.r) <= 1e-14          # measured 5.7e-17
    alone = fr.solve_friction(W, q, mu, tol=1e-8, solver="tresca", fallback=False)
    assert alone.relaxed and 1e-8 < alone.residual <= floor        # measured 2.4e-8
    with pytest.raises(LCPError, match="round-off floor"):     # an answer above the floor
        fr.solve_friction(W, q, mu, tol=1e-8, solver="nsgs", fallback=False,
                          options={"max_sweeps": 3})
    keep = np.array([0, 2, 4])                     # the points on the slab's vertices
    rows = np.ravel(np.column_stack([2 * keep, 2 * keep + 1]))
    ref = fr.solve_friction(W[np.ix_(rows, rows)], q[rows], mu[keep], tol=1e-10)
    assert not ref.relaxed
    r = np.zeros((mu.size, 2))
    r[keep] = ref.r
    u_ref = W @ r.ravel() + q
    for ans in (sol, alone):
        u = W @ ans.r.ravel() + q
        assert np.abs(u - u_ref).max() <= 1e-6 * np.abs(q).max()


def test_a_degenerate_problem_is_solved_without_its_dependent_contacts():
    """A later step of that scene (stored): W has a null space (points that are, to
    round-off, combinations of the others). Lemke ends on a
    secondary ray and NSGS creeps on the whole problem; without the dependent point
    it is well posed, and its answer, with zero force on it, meets tol on the
    whole problem, exactly and not at a relaxed floor (the path of a method alone:
    with the fallbacks, the sliding LCP answers first, with the same motion)."""
    from skfem_contact.errors import LCPError
    from skfem_contact.lcp import friction as fr
    d = np.load(pathlib.Path(__file__).parent / "data" / "friction_rigid_on_slab_degenerate.npz")
    W, q, mu = d["W"], d["q"], d["mu"]
    with pytest.raises(LCPError, match="secondary ray"):       # Lemke on the whole problem
        fr.lemke(*fr.stewart_trinkle(W / np.abs(np.diag(W)).mean(), q / np.abs(q).max(), mu))
    keep = fr.independent_contacts(W)
    assert 0 < keep.size < mu.size
    dropped = np.setdiff1d(np.arange(5), keep)
    for c in dropped:           # a dropped contact's rows are combinations of the kept ones
        rows = np.ravel(np.column_stack([2 * keep, 2 * keep + 1]))
        for k in (2 * c, 2 * c + 1):
            x = np.linalg.lstsq(W[:, rows], W[:, k], rcond=None)[0]
            assert np.abs(W[:, rows] @ x - W[:, k]).max() <= 1e-9 * np.abs(W).max()
    # Lemke alone: on the whole problem a secondary ray, without the dependent point an answer
    sol = fr.solve_friction(W, q, mu, tol=1e-8, solver="lemke", fallback=False)
    assert sol.found and not sol.relaxed and sol.residual <= 1e-8
    assert np.all(sol.r[dropped] == 0.0)
    # with the fallbacks, the sliding LCP answers first: the same motion
    slid = fr.solve_friction(W, q, mu, tol=1e-8)
    assert slid.solver == "sliding" and fr.coulomb_residual(W, q, mu, slid.r) <= 1e-14
    u, u_slid = W @ sol.r.ravel() + q, W @ slid.r.ravel() + q
    assert np.abs(u - u_slid).max() <= 1e-8 * np.abs(q).max()


def test_auto_pairing_takes_one_friction_for_every_contact():
    """``Scene(..., contacts="auto", friction=mu)`` is the hand-written pairs with
    ``friction=mu`` (the same contacts, the same run); with explicit contacts the
    argument is refused, as it would be ignored."""
    a = block(True, rect(0.0, 0.1, 0.0, 0.05, 2, 1), velocity=(1.0, 0.0))
    b = block(False, rect(0.3, 0.4, 0.0, 0.05, 2, 1))
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    auto = sc.Scene([a, b], contacts="auto", obstacles=[floor], friction=0.4, gravity=(0.0, -G))
    assert [c.friction for c in auto.contacts] == [0.4, 0.4, 0.4]
    hand = sc.Scene([a, b], [sc.Contact(a, b, friction=0.4), sc.Contact(a, floor, friction=0.4),
                             sc.Contact(b, floor, friction=0.4)], gravity=(0.0, -G))
    ra, rh = run(auto, 1e-3, 20), run(hand, 1e-3, 20)
    assert np.array_equal(ra.com_velocity, rh.com_velocity)
    assert ra.energy["friction"][-1] > 0.0
    with pytest.raises(ValueError, match="friction: only with contacts='auto'"):
        sc.Scene([a], [sc.Contact(a, floor)], friction=0.4)
    plain = run(sc.Scene([a], [sc.Contact(a, floor, surface_a="bottom")], gravity=(0.0, -G)), 1e-3, 3)
    assert np.array_equal(plain.energy["friction"], np.zeros(4))    # there, and zero
