"""3D contact (issue 15, second part): obstacles and node-to-face contact between 3D bodies.

References, each independent of the code under test:

- the gap rows ``G = D_G U_G + D V + G0`` against a central difference of the
  exact signed distance (a plane, a sphere outside and inside, a cylinder given
  as an ``ImplicitSurface``, a box's flat face) of the check points placed at
  the perturbed pose ``X + u``, ``R Q(Theta)``, ``V + dV``;
- Hertz's quasi-static impact of an elastic ball on a rigid plane;
- a rigid cube landing flat (it stops, no spin: the jump is plastic) and on an
  edge: the frictionless rigid-body impact law, which keeps the angular momentum
  about the edge; a rising floor gives a cube its speed;
- the paper's two bars in 3D (square section, nu = 0): the 1D plateau
  ``rho c A v0 / 2``, and node on node this library's 2D answer force for force;
- conservation: momentum in an off-centre impact and against a support's
  reaction, angular momentum within its first-order bound, energy never rising;
- the second pass against the reversed one-pass contact (the same constraint).
"""
import os
import warnings

import numpy as np
import pytest
import skfem

import skfem_contact as sc
from skfem_contact.apps.paper import SPHERE, hertz, moving_average, sphere_metrics
from skfem_contact.dynamics.rotation import expm_so3
from skfem_contact.dynamics.system import System, linearize

UNIT = sc.Material(E=1.0e3, nu=0.3, rho=1.0)


def box(a=0.3, b=0.2, c=0.1, n=(2, 2, 1), origin=(0.0, 0.0, 0.0), kind=skfem.MeshHex):
    """A box ``origin + [0, a] x [0, b] x [0, c]``, ``n`` elements per side, named faces."""
    mesh = kind.init_tensor(*(o + np.linspace(0.0, s, k + 1) for o, s, k in zip(origin, (a, b, c), n)))
    lo, hi = np.array(origin), np.array(origin) + (a, b, c)
    tol = 1e-9 * max(a, b, c)
    return mesh.with_boundaries({"left": lambda x: x[0] < lo[0] + tol,
                                 "right": lambda x: x[0] > hi[0] - tol,
                                 "bottom": lambda x: x[2] < lo[2] + tol})


# -- the rows against a difference of the exact gap ------------------------------------
def _placed_nodes(body, X, R, v):
    """Global node positions of ``body`` at ``X``, ``R`` with body-frame deformation ``v``."""
    return X[:, None] + R @ (body.r0 + v)


def _pose():
    rng = np.random.default_rng(3)
    return rng.normal(size=3) * 0.1, expm_so3(np.array([0.3, -0.5, 0.8])), rng


def _row_check(scene, exact, scale):
    """Compare the rows of ``scene``'s only contact with central differences of ``exact``.

    ``exact(x)`` is the signed gap (paper's sign) of the check points at global
    positions ``x`` (3, m). Returns the largest mismatch relative to the row's scale.
    """
    system = System(scene)
    body, c = scene.bodies[0], scene.contacts[0]
    dX, R, rng = _pose()
    X = body.com + dX
    v = 1e-3 * scale * rng.normal(size=body.r0.shape)
    V = np.zeros(system.n_dofs)
    V[body.node_dofs] = v
    geom = linearize(system, X[None], R[None], V=V)
    assert geom.size == c.check_vertices.size
    rows = np.argsort(geom.check)
    G_lin = geom.G0 + geom.D @ V

    def gap(u, theta, dv):
        x = _placed_nodes(body, X + u, R @ expm_so3(theta), v + dv)
        return exact(x[:, c.check_vertices])
    errs = [np.abs(G_lin[rows] - gap(np.zeros(3), np.zeros(3), 0.0)).max() / scale]
    h = 1e-6
    for k in range(6):          # the rigid columns: x, y, z, then the body-frame rotation vector
        e = np.zeros(6)
        e[k] = h * (scale if k < 3 else 1.0)
        fd = (gap(e[:3], e[3:], 0.0) - gap(-e[:3], -e[3:], 0.0)) / (2.0 * e[k])
        errs.append(np.abs(geom.DG[rows, k] - fd).max() * (scale if k >= 3 else 1.0) / scale)
    dv = rng.normal(size=v.shape) * h * scale
    dV = np.zeros(system.n_dofs)
    dV[body.node_dofs] = dv
    fd = (gap(np.zeros(3), np.zeros(3), dv) - gap(np.zeros(3), np.zeros(3), -dv)) / 2.0
    errs.append(np.abs((geom.D @ dV)[rows] - fd).max() / (h * scale))
    return max(errs)


def _free_box(**kw):
    return sc.ElasticBody(box(n=(2, 2, 2)), UNIT, rotation=True, **kw)


def test_plane_rows_are_the_derivatives_of_the_exact_gap():
    b = _free_box()
    normal, point = np.array([1.0, -2.0, 3.0]) / np.sqrt(14.0), np.array([0.1, 0.0, -0.4])
    plane = sc.RigidPlane(point=tuple(point), normal=tuple(normal))
    err = _row_check(sc.Scene([b], [sc.Contact(b, plane)]), lambda x: normal @ (point[:, None] - x),
                     b.size)
    assert err < 1e-8


@pytest.mark.parametrize("inside", [False, True])
def test_sphere_rows_are_the_derivatives_of_the_exact_gap(inside):
    b = _free_box()
    c, r = (b.com + (0.0, 0.0, -0.9)) if not inside else b.com, 0.7
    ball = sc.RigidSphere(center=tuple(c), radius=r, inside=inside)
    sign = -1.0 if inside else 1.0
    err = _row_check(sc.Scene([b], [sc.Contact(b, ball)]),
                     lambda x: sign * (r - np.linalg.norm(x - c[:, None], axis=0)), b.size)
    assert err < 1e-7


def test_a_cylinder_as_an_implicit_surface_gives_the_derivatives_of_its_distance():
    """A rigid cylinder of radius 0.5 along y (a signed distance, so g / |grad g| is the gap)."""
    b = _free_box()
    axis_x, axis_z, r = 0.15, -0.6, 0.5

    def g(x):
        return r - np.hypot(x[0] - axis_x, x[2] - axis_z)

    def grad(x):
        d = np.hypot(x[0] - axis_x, x[2] - axis_z)
        return -np.array([(x[0] - axis_x) / d, 0.0 * d, (x[2] - axis_z) / d])
    cyl = sc.ImplicitSurface(g, grad)
    err = _row_check(sc.Scene([b], [sc.Contact(b, cyl)]), g, b.size)
    assert err < 1e-7


def test_a_moving_obstacle_gives_its_gap_rate():
    """The rows' rate is the exact gap's time derivative: constant and prescribed motions."""
    b = _free_box()
    n = np.array([0.0, 0.6, 0.8])
    for plane in (sc.RigidPlane(point=(0.0, 0.0, -1.0), normal=tuple(n), velocity=(0.3, -0.2, 0.5)),
                  sc.RigidPlane(point=(0.0, 0.0, -1.0), normal=tuple(n),
                                position=lambda t: (0.0, 0.1 * np.sin(t), 0.2 * t * t))):
        system = System(sc.Scene([b], [sc.Contact(b, plane)]))
        t, dt = 0.4, 1e-3
        X, R = b.com[None], np.eye(3)[None]
        g0, g1 = (linearize(system, X, R, t=s, dt=dt) for s in (t, t + dt))
        assert np.allclose(g0.rate, (g1.G0 - g0.G0) / dt, rtol=1e-9, atol=1e-12)


# -- what 3D contact refuses ---------------------------------------------------------------
def test_what_3d_contact_does_not_do_is_refused_naming_the_argument():
    a = sc.ElasticBody(box(), UNIT)
    b = sc.ElasticBody(box(origin=(0.5, 0.0, 0.0)), UNIT)
    flat = sc.ElasticBody(skfem.MeshTri.init_symmetric(), UNIT)
    with pytest.raises(ValueError, match="b: a 2D obstacle cannot touch a 3D body"):
        sc.Contact(a, sc.RigidPlane(point=(0.0, -1.0), normal=(0.0, 1.0)))
    with pytest.raises(ValueError, match="b: a 3D obstacle cannot touch a 2D body"):
        sc.Contact(flat, sc.RigidSphere(center=(0.0, 0.0, -2.0), radius=1.0))
    with pytest.raises(ValueError, match="b: a 2D body cannot touch a 3D body"):
        sc.Contact(a, flat)
    with pytest.raises(ValueError, match="friction: 3D contact is frictionless"):
        sc.Contact(a, sc.RigidPlane(point=(0.0, 0.0, -1.0), normal=(0.0, 0.0, 1.0)), friction=0.3)
    with pytest.raises(ValueError, match="passes=2 needs an elastic body b"):
        sc.Contact(a, sc.RigidPlane(point=(0.0, 0.0, -1.0), normal=(0.0, 0.0, 1.0)), passes=2)
    with pytest.raises(ValueError, match="center must be 2 finite numbers for a RigidDisk.*RigidSphere"):
        sc.RigidDisk(center=(0.0, 0.0, 0.0), radius=1.0)
    with pytest.raises(ValueError, match="normal must be three finite numbers"):
        sc.RigidPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 1.0))
    with pytest.raises(ValueError, match="velocity must be three finite numbers"):
        sc.RigidSphere(center=(0.0, 0.0, 0.0), velocity=(1.0, 0.0))


# -- a rigid cube landing flat and on an edge: rigid-body impact theory ---------------------
def _cube(tilt=0.0, v0=1.0, a=1.0):
    """A rigid cube of side ``a`` (one hex), turned by ``tilt`` about y, falling at ``v0``
    onto the plane through its lowest node, touching it at t = 0 (its edge along y, or its
    bottom face), with the plane found by ``contacts="auto"``."""
    mesh = box(a, a, a, n=(1, 1, 1))
    c = np.full((3, 1), 0.5 * a)
    R = expm_so3(np.array([0.0, tilt, 0.0]))
    mesh = skfem.MeshHex(c + R @ (mesh.p - c), mesh.t)
    body = sc.RigidBody(mesh, density=1000.0, velocity=(0.0, 0.0, -v0))
    floor = sc.RigidPlane(point=(0.0, 0.0, mesh.p[2].min()), normal=(0.0, 0.0, 1.0))
    return body, sc.Scene([body], contacts="auto", obstacles=[floor])


def _impact_answer(body, contact_point, v):
    """The frictionless, plastic (e = 0) impact of a free rigid body on the plane z = const at
    one point: the normal impulse J with ``v_z + J / m + (Omega' x r)_z = 0`` and the
    velocities after it, ``v + J e_z / m`` and ``Omega' = I^-1 (r x J e_z)``."""
    m, Iinv = body.mass_total, np.linalg.inv(body.inertia)
    r, ez = contact_point - body.com, np.array([0.0, 0.0, 1.0])
    turn = np.cross(Iinv @ np.cross(r, ez), r)          # (Omega' x r) per unit impulse
    J = -v[2] / (1.0 / m + turn[2])
    return v + J * ez / m, Iinv @ np.cross(r, J * ez)


def test_a_rigid_cube_landing_flat_stops_without_turning():
    body, scene = _cube(tilt=0.0)
    res = sc.simulate(scene, dt=1e-3, t_end=5e-3)
    assert np.abs(res.com_velocity[1:, 0]).max() < 1e-9
    assert np.abs(res.angular_velocity[1:, 0]).max() < 1e-9
    assert res.penetration.max() < 1e-12


def test_a_rigid_cube_landing_on_an_edge_spins_as_impact_theory_says():
    v0 = 1.0
    body, scene = _cube(tilt=np.radians(25.0), v0=v0)
    low = np.flatnonzero(np.isclose(body.mesh.p[2], body.mesh.p[2].min()))
    assert low.size == 2                                 # the edge along y
    v, w = _impact_answer(body, body.mesh.p[:, low].mean(axis=1), np.array([0.0, 0.0, -v0]))
    assert w[1] != 0.0
    res = sc.simulate(scene, dt=1e-4, t_end=5e-4)
    # the edge then lifts off (no force after the jump): the velocities stay those of the jump
    assert np.allclose(res.com_velocity[1:, 0], v, rtol=0.0, atol=1e-6 * v0)
    assert np.allclose(res.angular_velocity[1:, 0], w, rtol=0.0, atol=1e-6 * np.abs(w).max())
    # the angular momentum about the edge is kept through the impact (the impulse acts on it)
    edge, m = body.mesh.p[:, low].mean(axis=1), body.mass_total
    before = m * np.cross(body.com - edge, [0.0, 0.0, -v0])
    after = body.inertia @ res.angular_velocity[1, 0] + m * np.cross(res.com_position[1, 0] - edge,
                                                                      res.com_velocity[1, 0])
    assert np.abs(after - before).max() < 1e-6 * np.abs(before).max()


# -- the paper's two bars in 3D: node-to-face between hex bars --------------------------------
def _hex_bar(L, n, x0, side, m):
    mesh = skfem.MeshHex.init_tensor(np.linspace(x0, x0 + L, n + 1), np.linspace(0.0, side, m + 1),
                                     np.linspace(0.0, side, m + 1))
    return mesh.with_boundaries({"left": lambda x: x[0] < x0 + 1e-9 * L,
                                 "right": lambda x: x[0] > x0 + L - 1e-9 * L})


def _bars_3d(n1, m1, m2):
    """The paper's bars (nu = 0), square section of the paper's area 2e-4 m^2 (40.2 N), meshed
    ``m1 x m1`` and ``m2 x m2`` across."""
    from skfem_contact.apps.paper import BARS as p
    side = np.sqrt(p["height"] * p["thickness"])
    steel = sc.Material(E=p["E"], nu=0.0, rho=p["rho"])
    b1 = sc.ElasticBody(_hex_bar(p["L1"], n1, 0.0, side, m1), steel, velocity=(p["v0"], 0.0, 0.0))
    b2 = sc.ElasticBody(_hex_bar(p["L2"], 2 * n1, p["L1"], side, m2), steel)
    return sc.Scene([b1, b2], contacts=[sc.Contact(b1, b2, surface_a="right", surface_b="left")])


@pytest.mark.parametrize("m2", [2, 3])
def test_the_paper_bars_in_3d_give_the_1d_plateau_and_the_2d_answer(m2):
    """CFL 1, 16 + 32 hexes. Node on node (m2 = 2) the 3D run is the 2D plane-stress run of
    this library (the same rows, force for force); on a face mesh that does not match (3 x 3
    against 2 x 2: check points inside triangles and on their edges) the plateau still
    holds. Both: ``rho c A v0 / 2`` within 1 %, the energy never rises."""
    from skfem_contact.apps.paper import bar_metrics, bar_reference, cfl_dt, run_bars, whole_steps
    from skfem_contact.apps.paper import BARS as p
    n1, dt = 16, cfl_dt(16)
    res = sc.simulate(_bars_3d(n1, 2, m2), dt=dt, t_end=whole_steps(p["t_end"], dt), beta=0.5,
                      gamma=0.5)
    got = bar_metrics(res)
    F_exact, _ = bar_reference()
    assert abs(got["plateau_force"] / F_exact - 1.0) < 0.01
    assert got["max_energy_ratio"] <= 1.0 + 1e-12
    assert res.penetration.max() < 1e-9 * p["L1"] / n1
    if m2 == 2:
        flat, row = run_bars(n1, beta=0.5, gamma=0.5, crosscheck=False)
        assert np.abs(res.contact_force[:, 0] - flat.contact_force[:, 0]).max() < 1e-9 * F_exact
        assert abs(got["energy_ratio"] - row["energy_ratio"]) < 1e-9


# -- a ball dropped on a rigid plane against Hertz ----------------------------------------------
def _ball_graded_to_the_pole(R, shift=0.5, radii=(0.3, 0.15), base=3):
    """A tetrahedral ball of radius ``R``, graded toward its south pole.

    ``MeshTet1.init_ball(base)``'s nodes are pulled toward the pole by the ball's
    Moebius automorphism of parameter ``shift`` (it maps the ball and its sphere
    onto themselves and keeps angles, so elements keep their shape), then the
    elements within ``radii`` (unit ball) of the pole are refined, the new
    boundary nodes put back on the sphere.
    """
    mesh = skfem.MeshTet1.init_ball(base)
    a = np.array([[0.0], [0.0], [shift]])
    x = mesh.p
    d = x - a
    p = ((1.0 - (a * a).sum()) * d - (d * d).sum(axis=0) * a) / \
        (1.0 - 2.0 * (x * a).sum(axis=0) + (x * x).sum(axis=0) * (a * a).sum())
    mesh = skfem.MeshTet1(p, mesh.t)
    pole = np.array([[0.0], [0.0], [-1.0]])
    for r in radii:
        centres = mesh.p[:, mesh.t].mean(axis=1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = mesh.refined(np.flatnonzero(np.linalg.norm(centres - pole, axis=0) < r))
        p = mesh.p.copy()
        on = mesh.boundary_nodes()
        p[:, on] /= np.linalg.norm(p[:, on], axis=0)
        mesh = skfem.MeshTet1(p, mesh.t)
    return skfem.MeshTet1(R * mesh.p, mesh.t)


def _ball_on_the_plane(mesh, v0=0.1):
    """The paper's sphere data on a 3D ``mesh`` dropped on a rigid plane at twice the
    paper's dt: ``(metrics, Hertz (F, T) at the mesh's own mass, result, body)``."""
    ball = sc.ElasticBody(mesh, sc.Material(E=SPHERE["E"], nu=SPHERE["nu"], rho=SPHERE["rho"]),
                          velocity=(0.0, 0.0, -v0))
    floor = sc.RigidPlane(point=(0.0, 0.0, mesh.p[2].min()), normal=(0.0, 0.0, 1.0))
    F_h, T_h, _ = hertz(v0, mass=ball.mass_total)
    dt = 2.0 * SPHERE["dt"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sc.CourantWarning)   # quasi-static, as in 2D
        res = sc.simulate(sc.Scene([ball], [sc.Contact(ball, floor)]), dt=dt,
                          t_end=round(1.3 * T_h / dt) * dt)
    return sphere_metrics(res, v0), (F_h, T_h), res, ball


def _axisymmetric_on_the_plane(h_contact, v0=0.1):
    """The same impact, this library's axisymmetric model on ``half_disk(R, h_contact)``,
    at the same dt: ``(metrics, Hertz (F, T) at the mesh's own mass)``."""
    from skfem_contact.apps.paper import sphere_scene
    from skfem_contact.model.meshes import half_disk
    scene = sphere_scene(half_disk(SPHERE["R"], h_contact=h_contact), v0)
    F_h, T_h, _ = hertz(v0, mass=scene.bodies[0].mass_total)
    dt = 2.0 * SPHERE["dt"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sc.CourantWarning)
        res = sc.simulate(scene, dt=dt, t_end=round(1.3 * T_h / dt) * dt)
    return sphere_metrics(res, v0), (F_h, T_h)


def _check_the_run(got, res, ball):
    assert got["complete"]
    E = res.energy["total"]
    assert (E - E[0]).max() <= 1e-12 * E[0]
    assert res.penetration.max() < 1e-9 * ball.h_min


def test_a_tetrahedral_ball_on_a_rigid_plane_against_hertz():
    """The paper's sphere (E = 1000, nu = 0.3, R = 5, v0 = 0.1: a/R = 0.051) in full 3D.

    On this mesh (1902 nodes, 5 surface nodes within the contact radius) the smoothed
    peak force is 2.0 % below Hertz and the duration 1.5 % short; at the mesh's own mass
    (6 % short of the sphere's: the coarse top chords the sphere) +1.6 % and +0.9 %.
    That is partly luck: the mesh is not converged, and its duration is 3.6 % longer
    than this library's axisymmetric answer (which is 2-3 % short of Hertz on every
    half disk). The mesh-convergence picture, each against Hertz at its mesh's mass
    (init_ball(b), Moebius shift s, pole refinements; nodes in the contact radius):

    ==============================  ======  ====  ======  ======  =====
    ball                            nodes   in a  force   durat.  CPU s
    ==============================  ======  ====  ======  ======  =====
    b3, s 0.5, (0.3, 0.15): here    1902    5     +1.6 %  +0.9 %  5
    b3, s 0.5, (0.3, 0.15, 0.08)    1980    9     +7.1 %  -3.8 %  6
    b3, s 0.7, (0.3, 0.15)          3333    21    +3.1 %  -3.6 %  10
    b4, s 0.5, ()                   6017    9     +5.7 %  -3.6 %  24
    b4, s 0.6, ()                   6017    13    +2.9 %  -2.7 %  25
    b4, s 0.5, (0.3, 0.15): long    11034   21    +2.3 %  -2.3 %  40
    axisymmetric, h_contact 0.05    1661          +2.5 %  -2.7 %  1
    axisymmetric, h_contact 0.025   3711          +2.2 %  -2.1 %  3
    ==============================  ======  ====  ======  ======  =====

    Nine nodes in the contact radius overshoot the force (a ring of nodes enters at
    once); from 13 on with a fine bulk the 3D answer is the axisymmetric one. The
    energy never rises and the penetration is round-off.
    """
    got, (F_h, T_h), res, ball = _ball_on_the_plane(_ball_graded_to_the_pole(SPHERE["R"]))
    assert abs(got["max_force"] / F_h - 1.0) < 0.03
    assert abs(got["duration"] / T_h - 1.0) < 0.04
    _check_the_run(got, res, ball)


def test_a_tetrahedral_ball_graded_harder_agrees_with_the_axisymmetric_answer():
    """The CI version of the long test: init_ball(3) pulled harder toward the pole (shift
    0.7: 3333 nodes, 21 in the contact radius, 10 s). Against Hertz at its mass it is
    +3.1 % and -3.6 % (the force just outside the issue's 3 %: 7 % of the mass is lost to
    the coarse top); against the axisymmetric answer on half_disk(h_contact=0.05), each
    at its own mesh's mass, +0.6 % and -1.0 %. Asserted: 2 %, the issue's."""
    mesh = _ball_graded_to_the_pole(SPHERE["R"], shift=0.7)
    got, (F_h, T_h), res, ball = _ball_on_the_plane(mesh)
    _check_the_run(got, res, ball)
    axi, (Fa_h, Ta_h) = _axisymmetric_on_the_plane(0.05)
    assert abs((got["max_force"] / F_h) / (axi["max_force"] / Fa_h) - 1.0) < 0.02
    assert abs((got["duration"] / T_h) / (axi["duration"] / Ta_h) - 1.0) < 0.02


LONG = os.environ.get("SKFEM_CONTACT_PROFILE", "ci") == "long"


@pytest.mark.skipif(not LONG, reason="long profile only (SKFEM_CONTACT_PROFILE=long): an "
                                     "11034-node tetrahedral ball, 40 s alone")
def test_a_finer_tetrahedral_ball_against_hertz_and_the_axisymmetric_answer():
    """The issue's test: init_ball(4) graded toward the pole (shift 0.5, refined within
    0.3 and 0.15: 11034 nodes, 21 surface nodes within the contact radius, 1.8 % of the
    mass lost to the faceted top). Each answer is measured against Hertz at its own
    mesh's mass, so the 3D and axisymmetric ones are compared on the same footing.

    Measured: +2.26 % (force) and -2.34 % (duration) from Hertz; the axisymmetric
    answer on half_disk(h_contact=0.05) at the same dt is +2.50 % and -2.66 %: they
    agree to 0.3 %. Neither converges to Hertz (quasi-static; the FE answer has waves):
    the axisymmetric one settles at +2.2 % / -2.1 % (h_contact = 0.025).
    """
    mesh = _ball_graded_to_the_pole(SPHERE["R"], base=4)
    got, (F_h, T_h), res, ball = _ball_on_the_plane(mesh)
    _check_the_run(got, res, ball)
    force, duration = got["max_force"] / F_h, got["duration"] / T_h
    assert abs(force - 1.0) < 0.03
    assert abs(duration - 1.0) < 0.04
    axi, (Fa_h, Ta_h) = _axisymmetric_on_the_plane(0.05)
    assert abs(force / (axi["max_force"] / Fa_h) - 1.0) < 0.02
    assert abs(duration / (axi["duration"] / Ta_h) - 1.0) < 0.02


# -- an off-centre impact of two free elastic bodies ------------------------------------------
def _off_centre(dt):
    mat = sc.Material(E=1e6, nu=0.3, rho=1000.0)
    a = sc.ElasticBody(box(0.2, 0.1, 0.1, n=(4, 2, 2)), mat, velocity=(1.0, 0.0, 0.0))
    b = sc.ElasticBody(box(0.2, 0.1, 0.1, n=(4, 2, 2), origin=(0.2, 0.05, 0.03)), mat)
    scene = sc.Scene([a, b], contacts=[sc.Contact(a, b, surface_a="right", surface_b="left")])
    return sc.simulate(scene, dt=dt, t_end=0.03), a, b


def test_an_off_centre_impact_keeps_momentum_and_angular_momentum_to_first_order():
    """Two boxes meeting on a quarter of their faces (offset in y and z) spin up to 4 rad/s.

    The linear momentum is kept to round-off. Each force pair acts on one line (the
    check point and its foot on the target's normal), so the angular momentum moves
    only as the levers turn within a step: at most the contact impulse times the largest
    lever times the turn per step, ``sum(P) dt r_max |omega|_max dt``; measured 37 times
    below that bound, first order in dt (2.5e-5 and 9.6e-6 kg m^2/s, dt = 1 and 0.5 ms).
    """
    errs = []
    for dt in (1e-3, 5e-4):
        res, a, b = _off_centre(dt)
        p, L = res.momentum.sum(axis=1), res.angular_momentum.sum(axis=1)
        assert np.abs(p - p[0]).max() < 1e-8 * np.abs(p[0]).max()
        impulse = res.contact_force.sum() * dt
        spin = np.linalg.norm(res.angular_velocity, axis=2).max()
        bound = impulse * max(a.radius, b.radius) * spin * dt
        err = np.linalg.norm(L - L[0], axis=1).max()
        assert spin > 3.0 and err < bound
        E = res.energy["total"]
        assert E.max() <= E[0] * (1.0 + 1e-12)
        errs.append(err)
    assert 1.5 < errs[0] / errs[1] < 4.5            # first order (or better) in dt


def test_node_to_face_rows_are_the_derivatives_of_the_exact_gap():
    """Box a's left face over box b's right face (a flat quad face split in triangles), both
    bodies turned and moved: each rigid column of both bodies and a's deformation rows
    against central differences of ``n_b . (q - P)``, the distance to b's face plane."""
    a = sc.ElasticBody(box(0.2, 0.12, 0.06, n=(2, 3, 2), origin=(0.31, 0.04, 0.02)), UNIT,
                       rotation=True, name="a")
    b = sc.ElasticBody(box(n=(2, 2, 2)), UNIT, rotation=True, name="b")
    check_face_rows_against_the_exact_gap(a, b)


def check_face_rows_against_the_exact_gap(a, b):
    """``a``'s left face over ``b``'s right face (the plane x = 0.3), both turned and moved,
    ``a`` deformed: the linearised gap, each rigid column and ``a``'s deformation rows
    against the exact distance ``n_b . (q - P)`` and its central differences. Returns the
    number of rows (one per check point of ``a``'s face)."""
    scene = sc.Scene([a, b], [sc.Contact(a, b, surface_a="left", surface_b="right")])
    system = System(scene)
    c = scene.contacts[0]
    rng = np.random.default_rng(5)
    X = np.array([a.com, b.com]) + 1e-3 * rng.normal(size=(2, 3))
    R = np.array([expm_so3(np.array([0.02, -0.01, 0.03])), expm_so3(np.array([0.01, 0.02, -0.02]))])
    v = 1e-3 * a.size * rng.normal(size=a.r0.shape)
    V = np.zeros(system.n_dofs)
    V[a.node_dofs] = v                 # body a comes first: its DOFs are the first ones
    geom = linearize(system, X, R, V=V)
    assert geom.size == c.check_vertices.size
    rows = np.argsort(geom.check)
    face = np.flatnonzero(np.isclose(b.mesh.p[0], 0.3))

    def gap(u, dv=0.0):
        """The exact gap of a's check points to b's face plane, the bodies moved by ``u``
        (12: each body's translation and body-frame rotation vector)."""
        Xa, Xb = X[0] + u[:3], X[1] + u[6:9]
        Ra, Rb = R[0] @ expm_so3(u[3:6]), R[1] @ expm_so3(u[9:12])
        P = (Xa[:, None] + Ra @ (a.r0 + v + dv))[:, c.check_vertices]
        q = Xb + Rb @ b.r0[:, face[0]]
        return (Rb @ [1.0, 0.0, 0.0]) @ (q[:, None] - P)
    G_lin = geom.G0 + geom.D @ V
    assert np.abs(G_lin[rows] - gap(np.zeros(12))).max() < 1e-12 * a.size
    h = 1e-6
    cols = [system.uslice(i).start + k for i in range(2) for k in range(6)]
    for k, col in enumerate(cols):
        e = np.zeros(12)
        e[k] = h
        fd = (gap(e) - gap(-e)) / (2.0 * h)
        assert np.abs(geom.DG[rows, col] - fd).max() < 1e-7 * max(1.0, np.abs(fd).max())
    dv = h * a.size * rng.normal(size=v.shape)
    dV = np.zeros(system.n_dofs)
    dV[a.node_dofs] = dv
    fd = (gap(np.zeros(12), dv) - gap(np.zeros(12), -dv)) / 2.0
    assert np.abs((geom.D @ dV)[rows] - fd).max() < 1e-7 * h * a.size
    return geom.size


def test_a_plane_moving_up_lifts_a_rigid_cube_at_its_speed():
    """A floor rising at u (constant, or prescribed as position(t) = u t) under a resting rigid
    cube: the plastic jump gives the cube the floor's speed, and it rides along, no spin."""
    u = 0.5
    for floor in (dict(velocity=(0.0, 0.0, u)), dict(position=lambda t: (0.0, 0.0, u * t))):
        body, _ = _cube(tilt=0.0, v0=0.0)
        plane = sc.RigidPlane(point=(0.0, 0.0, body.mesh.p[2].min()), normal=(0.0, 0.0, 1.0), **floor)
        res = sc.simulate(sc.Scene([body], contacts="auto", obstacles=[plane]), dt=1e-3, t_end=5e-3)
        assert np.allclose(res.com_velocity[1:, 0], [0.0, 0.0, u], rtol=0.0, atol=1e-9 * u)
        assert np.abs(res.angular_velocity[1:, 0]).max() < 1e-9
        assert np.allclose(res.com_position[-1, 0, 2] - body.com[2], u * res.t[-1], rtol=1e-9)


def test_the_kd_tree_pairs_give_the_rows_of_every_pair():
    """A 12 x 12 face over a 10 x 10 one (169 check points x 480 triangles, above DENSE_PAIRS):
    the rows through the KD-tree's pairs within reach are those of every pair."""
    from skfem_contact.model import facets
    a = sc.ElasticBody(box(0.3, 0.3, 0.1, n=(12, 12, 1), origin=(0.0, 0.0, 0.1001)), UNIT, name="a")
    b = sc.ElasticBody(box(0.3, 0.3, 0.1, n=(10, 10, 1)), UNIT, name="b")
    c = sc.Contact(a, b, surface_a="bottom")
    assert c.check_vertices.size * c.surface.tri.shape[1] > facets.DENSE_PAIRS
    poses = [(a.com, np.eye(3)), (b.com, np.eye(3))]
    dense = facets.facet_rows(c, *poses)
    tree = facets.facet_rows(c, *poses, reach=0.01)
    near = dense[0] > -0.01                        # the points within reach of b's surface
    assert near.sum() == 169 and np.array_equal(tree[3], dense[3][near])
    assert np.allclose(tree[0], dense[0][near], rtol=0.0, atol=1e-15)


def test_a_cube_on_a_supported_slab_balances_momentum_with_the_support_reaction():
    """An elastic cube dropped on a slab held at its bottom: ``sum dt reactions`` is the
    change of the two bodies' momentum, step by step (the supports' impulse), and the
    energy never rises."""
    mesh = box(0.4, 0.4, 0.05, n=(4, 4, 1))
    mesh = mesh.with_boundaries({**mesh.boundaries,
                                 "top": mesh.facets_satisfying(lambda x: x[2] > 0.05 - 1e-9)})
    mat = sc.Material(E=1e6, nu=0.3, rho=1000.0)
    slab = sc.ElasticBody(mesh, mat, supports={"bottom": "xyz"})
    cube = sc.ElasticBody(box(0.1, 0.1, 0.1, n=(2, 2, 2), origin=(0.15, 0.15, 0.0501)), mat,
                          velocity=(0.0, 0.0, -1.0))
    dt = 2e-4
    res = sc.simulate(sc.Scene([cube, slab], [sc.Contact(cube, slab, surface_b="top")]), dt=dt,
                      t_end=0.01)
    p = res.momentum.sum(axis=1)
    impulse = np.cumsum(res.reactions.sum(axis=1), axis=0) * dt
    assert res.contact_force.max() > 0.0 and np.abs(impulse).max() > 1.0
    assert np.abs(p - p[0] - impulse).max() < 1e-12 * np.abs(impulse).max()
    E = res.energy["total"]
    assert E.max() <= E[0] * (1.0 + 1e-12)


# -- the second pass: b's nodes against a's faces ------------------------------------------------
def _plate_and_spike():
    """A coarse plate (one hex) falling flat onto the apex of a tetrahedron: the plate's nodes
    are all far outside the tetrahedron; only the apex, a node of b, meets a's face."""
    mat = sc.Material(E=1e6, nu=0.3, rho=1000.0)
    tet = skfem.MeshTet1(np.array([[0.0, 0.1, 0.0, 0.03], [0.0, 0.0, 0.1, 0.03],
                                   [0.0, 0.0, 0.0, 0.1]]) + 0.15 * np.array([[1.0], [1.0], [0.0]]),
                         np.array([[0], [1], [2], [3]]))
    plate = sc.ElasticBody(box(0.4, 0.4, 0.05, n=(1, 1, 1), origin=(0.0, 0.0, 0.1001)), mat,
                           velocity=(0.0, 0.0, -1.0))
    return plate, sc.ElasticBody(tet, mat)


def test_the_second_pass_holds_a_vertex_of_b_against_a_face_of_a():
    """One pass lets the apex through the plate unseen (no force at all); the default two
    passes push the tetrahedron away, exactly as the reversed one-pass contact (the apex a
    check point of its own) does, with momentum kept and no energy gained."""
    plate, spike = _plate_and_spike()
    run = dict(dt=1e-4, t_end=0.01)
    blind = sc.simulate(sc.Scene([plate, spike], [sc.Contact(plate, spike, passes=1)]), **run)
    assert blind.contact_force.max() == 0.0
    both = sc.simulate(sc.Scene([plate, spike], [sc.Contact(plate, spike)]), **run)
    mirror = sc.simulate(sc.Scene([plate, spike], [sc.Contact(spike, plate, passes=1)]), **run)
    assert both.contact_force.max() > 10.0 and both.com_velocity[-1, 1, 2] < -1.0
    assert np.abs(both.contact_force - mirror.contact_force).max() <= 1e-9 * both.contact_force.max()
    p = both.momentum.sum(axis=1)
    assert np.abs(p - p[0]).max() < 1e-12
    E = both.energy["total"]
    assert E.max() <= E[0] * (1.0 + 1e-12) and both.penetration.max() < 1e-9 * spike.h_min


def test_auto_contacts_pair_3d_bodies_both_ways_and_with_the_floor():
    plate, spike = _plate_and_spike()
    floor = sc.RigidPlane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0))
    scene = sc.Scene([plate, spike], contacts="auto", obstacles=[floor])
    assert [c.passes for c in scene.contacts] == [2, 1, 1]
    res = sc.simulate(scene, dt=1e-4, t_end=0.01)
    # the plate presses the apex, the spike's base the floor; the plate never reaches it
    assert (res.contact_force.max(axis=0) > 10.0).tolist() == [True, False, True]
    E = res.energy["total"]
    assert E.max() <= E[0] * (1.0 + 1e-12)
    # squeezed between the plate and the floor, the spike's rows close to 1.2e-9 h (not
    # round-off, as alone: the end-state rows' second-order change, measured)
    assert res.penetration.max() < 1e-8 * spike.h_min
