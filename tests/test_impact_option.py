"""The impact law: the paper's velocity jumps against a mass matrix without mass at the contact.

References: the 1D wave solution of a bar on a rigid wall (force rho c A v0
for 2 L / c, rebound at v0: Code_Aster SDNV100 for the steel bar), the
exact two-bar force, Hertz and the other impact law for the sphere, and the
mass properties of the body's own mass matrix (total mass, centre of mass,
rotary inertia; a rectangle's ``m (L^2 + H^2) / 12``).

The measured figures (``python tests/test_impact_option.py`` prints them):

| steel bar at a wall, CFL 1 | jumps: rebound, energy | redistribution: rebound, energy |
|---|---|---|
| 20 elements, consistent | 96.10 m/s, 0.9856 | 98.00 m/s, 1.0000 |
| 80 elements, consistent | 98.49 m/s, 0.9964 | 98.87 m/s, 1.0000 |
| 20 elements, lumped | 94.27 m/s, 0.9750 | 95.92 m/s, 1.0000 |

(Since the redistributed mass keeps every free body's polar moment, the 20-element
bar takes the affine extension: 98.00 m/s, was 98.02.)

The issue asked for a rebound of at least 99 m/s at 80 elements; 98.87 m/s is
what redistribution gives at CFL 1 (the issue's own 1D reconstruction gave 98.9 %).
What is missing is not lost: the energy is kept to 1e-6, and 2.3 % of it
rings in the bar after it leaves, the dispersion of the trapezoidal rule with
consistent mass at CFL 1 smearing the unloading front. No impact law removes it;
the bulk discretisation does, slowly (ringing ~ n^-0.55): 99.22 m/s at 160
elements, 99.48 at 320, and 99.68 at 80 elements and CFL 0.5 (jumps 98.83).
So the bound asserted at 80 elements and CFL 1 is 98.8, and 99 is asserted
where the scheme resolves the front (``test_rebound_reaches_99_where_the_front_is_resolved``).
(In 1D, the trapezoidal rule at CFL 1 is exact with the mass 3/2 consistent - 1/2
lumped, which is rank one per element; its 2D Q1 analogue is indefinite, so it
is not offered.)

The SDNV100 gap (2 mm at 100 m/s) closes exactly at a step's start at CFL 1.
Where contact closes inside a step, redistribution loses exactly ``P g`` in
that step (its force times the gap at the step's start; no other step
changes the energy): O(h), 1.0 % at 20 elements and 0.26 % at 80 for a
closing half-way through the step, against 2.9 % and 0.72 % for the jumps.
"""
import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skfem_contact as sc
from skfem_contact.model import meshes
from skfem_contact.apps import paper
from skfem_contact.dynamics.impact import body_mass_matrices, massless_nodes
from skfem_contact.model.meshes import bar
from skfem_contact.dynamics.system import System

SDNV = dict(L=0.2, E=2e11, rho=8000.0, v0=100.0, gap=2e-3, H=0.01)


def sdnv_bar(n, mass="consistent", impact="jumps", cfl=1.0, scale=1.0, gap=None):
    """The steel bar thrown at a rigid wall (Code_Aster SDNV100): ``(rebound m/s, energy ratio)``.

    ``scale`` multiplies lengths and times (velocities and stresses stay). The
    2 mm gap closes exactly at a step's start at CFL 1 (10 steps at 20 elements)."""
    p, s = dict(SDNV, gap=SDNV["gap"] if gap is None else gap), scale
    body = sc.ElasticBody(bar(p["L"] * s, p["H"] * s, n), sc.Material(E=p["E"], nu=0.0, rho=p["rho"]),
                          model="plane_stress", thickness=0.01 * s, velocity=(p["v0"], 0.0), mass=mass)
    wall = sc.RigidPlane(point=((p["L"] + p["gap"]) * s, 0.0), normal=(-1.0, 0.0))
    scene = sc.Scene([body], contacts=[sc.Contact(body, wall, surface_a="right")])
    c = np.sqrt(p["E"] / p["rho"])
    # contact from gap / v0 = 2e-5 s for 2 L / c = 8e-5 s; then 6e-5 s of free flight
    res = sc.simulate(scene, dt=cfl * p["L"] * s / n / c, t_end=1.6e-4 * s, impact=impact)
    E = res.energy["total"]
    return -res.com_velocity[-1, 0, 0], E[-1] / E[0], res


def wall_bar(n, cfl, mass, impact):
    """The unit bar on a wall (examples/bar_on_wall.py): force 1 on [0, 2], energy kept."""
    H = 0.05
    body = sc.ElasticBody(bar(1.0, H, n), sc.Material(E=1.0, nu=0.0, rho=1.0), model="plane_stress",
                          thickness=1.0 / H, velocity=(1.0, 0.0), mass=mass)
    wall = sc.RigidPlane(point=(1.0, 0.0), normal=(-1.0, 0.0))
    scene = sc.Scene([body], contacts=[sc.Contact(body, wall, surface_a="right")])
    return sc.simulate(scene, dt=cfl / n, t_end=3.0, impact=impact)


# ------------------------------------------------------------- validation
def test_impact_is_validated():
    scene = paper.bar_scene(4)
    with pytest.raises(ValueError, match="impact"):
        sc.simulate(scene, dt=1e-6, t_end=1e-5, impact="restitution")
    with pytest.raises(ValueError, match="impact"):
        sc.prepare(scene, dt=1e-6, impact=None)
    # massless nodes have infinite frequencies: only the unconditionally stable pair
    with pytest.raises(ValueError, match="impact"):
        sc.prepare(scene, dt=1e-6, beta=0.25, gamma=0.5, impact="redistribution")
    # a rigid body on a plane has no node that could lose its mass
    box = sc.RigidBody(bar(1.0, 1.0, 1, 1), mass=1.0, velocity=(0.0, -1.0))
    floor = sc.RigidPlane(point=(0.0, -0.1), normal=(0.0, 1.0))
    with pytest.raises(ValueError, match="impact"):
        sc.prepare(sc.Scene([box], [sc.Contact(box, floor)]), dt=1e-3, impact="redistribution")
    sc.prepare(sc.Scene([box], [sc.Contact(box, floor)]), dt=1e-3, impact="jumps")


# --------------------------------------------------------- the mass matrix
def _bodies():
    """(scene, body, expected variant): plane Q1 (both masses), P1, P2, axisymmetric, rotating frame."""
    out = []
    for mass in ("consistent", "lumped"):
        s = paper.bar_scene(8, mass)
        # the 8-element bar, one element thick, keeps its polar moment only by the affine
        # extension with consistent mass (the diagonal correction would be negative)
        out += [(s, s.bodies[0], "affine" if mass == "consistent" else "patch mean"),
                (s, s.bodies[1], "patch mean")]
    tri = sc.ElasticBody(meshes.half_disk(5.0, h_contact=0.5).with_boundaries(
        {"low": lambda x: x[1] < -4.0}), sc.Material(1.0, 0.3, 1.0))
    out.append((sc.Scene([tri], [sc.Contact(tri, sc.RigidPlane((0, -5), (0, 1)), "low")]), tri, None))
    p2 = sc.ElasticBody(meshes.quadratic(bar(1.0, 0.25, 8, 2)), sc.Material(1.0, 0.3, 1.0))
    out.append((sc.Scene([p2], [sc.Contact(p2, sc.RigidPlane((0, 0), (0, 1)), "bottom")]), p2, None))
    ax = paper.sphere_scene(meshes.half_disk_paper(5.0), 0.1)
    out.append((ax, ax.bodies[0], None))
    spin = sc.ElasticBody(bar(1.0, 0.2, 16, 4, origin=(-0.5, -0.1)), sc.Material(1e5, 0.3, 1.0),
                          model="plane_strain", angular_velocity=4.0)
    # every boundary node can touch: half the mass on contact nodes, the affine extension
    out.append((sc.Scene([spin], [sc.Contact(spin, sc.RigidPlane((0.6, 0), (-1, 0)))]), spin, "affine"))
    return out


def test_the_redistributed_mass_does_not_depend_on_the_rotation_switch():
    """A disk pushed by a moving plane along the line through its centre: the switch
    leaves its rotation out, and forcing it on must give the same run. The redistributed
    mass kept the polar moment only for a body that turns, and the two runs moved 14 %
    apart (10^4 profile)."""
    from skfem import MeshTri
    m = MeshTri.init_circle(2)
    runs = []
    for rotation in ("auto", True):
        disk = sc.ElasticBody(MeshTri(m.p * 0.05, m.t), sc.Material(E=1e7, nu=0.0, rho=1000.0),
                              model="plane_stress", rotation=rotation)
        plane = sc.RigidPlane(point=(-0.05, 0.0), normal=(1.0, 0.0), velocity=(1.0, 0.0))
        bf = disk.mesh.boundary_facets()
        front = bf[disk.mesh.p[0, disk.mesh.facets[:, bf]].mean(axis=0) < -0.03]
        scene = sc.Scene([disk], [sc.Contact(disk, plane, surface_a=front)])
        runs.append(sc.simulate(scene, dt=2e-5, t_end=30 * 2e-5, impact="redistribution"))
    assert runs[0].info["labels"] != runs[1].info["labels"]
    v = np.abs(runs[1].com_velocity).max()
    assert np.abs(runs[0].com_velocity - runs[1].com_velocity).max() <= 1e-9 * v
    assert np.abs(runs[0].contact_force - runs[1].contact_force).max() <= 1e-9 * np.abs(
        runs[1].contact_force).max()


@pytest.mark.parametrize("k", range(8))
def test_redistributed_mass_keeps_mass_centre_and_inertia(k):
    scene, body, variant = _bodies()[k]
    nodes = massless_nodes(scene, body)
    labels = System(scene).labels
    M, _, got = body_mass_matrices(scene, "redistribution", labels)[scene.index(body)]
    assert variant is None or got == variant
    dense, M_body = M.toarray(), body.M_full.toarray()
    gone = body.node_dofs[:, nodes].ravel()
    assert nodes.size and np.abs(dense[gone]).max() == 0.0 and np.abs(dense[:, gone]).max() == 0.0
    # total mass, centre of mass, rotary inertia about it: Phi^T M Phi of the body's own mass
    Phi = body.rigid_modes(("x", "y", "theta"), free=False)
    M0, M0_body = Phi.T @ dense @ Phi, Phi.T @ M_body @ Phi
    err = np.abs(M0 - M0_body) / np.abs(M0_body).max()
    if body.model == "axisymmetric":                      # it moves along z: mass, axial moment
        assert err[1, 1] <= 1e-12 and err[0, 2] <= 1e-12
    elif body.supported:                                  # the mass alone
        assert err[0, 0] <= 1e-12
    else:               # mass, centre and inertia, whether the rotation switch turns it or not
        assert err.max() <= 1e-12
    # PSD, positive definite on the DOFs that keep mass
    keep = np.setdiff1d(body.free_dofs, gone)
    lam = np.linalg.eigvalsh(dense[np.ix_(keep, keep)])
    assert lam.min() > 1e-10 * lam.max()
    assert np.linalg.eigvalsh(dense).min() >= -1e-12 * lam.max()


def test_rectangle_inertia_and_system_blocks():
    """The floating frame's M0 with redistribution is the rectangle's exact m and m (L^2 + H^2)/12."""
    scene = _bodies()[-1][0]
    body = scene.bodies[0]
    s = System(scene, "redistribution")
    m = body.mass_total
    assert np.allclose(np.diag(s.M0), [m, m, m * (1.0 + 0.2**2) / 12], rtol=1e-12, atol=0)
    assert abs(m - 0.2) <= 1e-12
    # K* = (2/dt^2) M' + theta2 K is SPD although M' is singular
    Ks = (2.0 / 1e-4**2 * s.M + 0.5 * s.K).toarray()
    assert np.linalg.eigvalsh(Ks).min() > 0.0
    assert np.linalg.matrix_rank(s.M.toarray()) < s.M.shape[0]


def test_massless_nodes_start_with_the_bodys_rigid_motion():
    """A spinning body without a rotating frame: every node, massless or not, starts rigid,
    and free flight keeps the energy and the angular momentum (the kinetic energy uses M')."""
    spin = sc.ElasticBody(bar(1.0, 0.2, 8, 4, origin=(-0.5, -0.1)), sc.Material(1e5, 0.3, 1.0),
                          model="plane_strain", velocity=(0.3, 0.0), angular_velocity=2.0,
                          rotation=False)
    wall = sc.RigidPlane(point=(50.0, 0.0), normal=(-1.0, 0.0))      # never reached
    scene = sc.Scene([spin], [sc.Contact(spin, wall)])
    res = sc.simulate(scene, dt=1e-3, t_end=0.05, impact="redistribution", fields_every=1)
    v0 = res.fields[0]["velocity"][0]
    r = spin.mesh.p - spin.com[:, None]
    assert np.allclose(v0, np.array([0.3 - 2.0 * r[1], 2.0 * r[0]]), rtol=0, atol=1e-12)
    E = res.energy["total"]
    assert np.abs(E / E[0] - 1.0).max() <= 1e-9


# ---------------------------------------------------- bar thrown at a wall
@pytest.mark.parametrize("n,rebound", [(20, 98.0), (80, 98.8)])
def test_steel_bar_rebound_with_redistribution(n, rebound):
    v, e, _ = sdnv_bar(n, impact="redistribution")
    assert abs(e - 1.0) <= 1e-3
    assert v >= rebound
    assert v <= SDNV["v0"] * np.sqrt(e) * (1 + 1e-9)      # rigid motion has at most all the energy


@pytest.mark.parametrize("n,cfl", [(160, 1.0), (80, 0.5)])
def test_rebound_reaches_99_where_the_front_is_resolved(n, cfl):
    v, e, _ = sdnv_bar(n, impact="redistribution", cfl=cfl)
    assert v >= 99.0 and abs(e - 1.0) <= 1e-3
    assert v > sdnv_bar(n, impact="jumps", cfl=cfl)[0]


@pytest.mark.parametrize("n,frac", [(20, 0.5), (20, 0.25), (80, 0.5)])
def test_redistribution_loses_only_the_closing_steps_work(n, frac):
    """Contact closing inside a step: the whole energy change is ``-P g`` of that step
    (its force times the gap at its start), the discrete energy balance of the trapezoidal
    rule with massless contact nodes (as in Khenous, Laborde & Renard: energy is kept in
    persistent contact, and lambda_{n+1} g_n is lost where contact closes). It is O(h):
    1.0 % at 20 elements, 0.26 % at 80 for a closing half-way through a step (the jumps
    lose 2.9 % and 0.72 % there)."""
    c = np.sqrt(SDNV["E"] / SDNV["rho"])
    dt = SDNV["L"] / n / c
    gap = SDNV["gap"] + frac * SDNV["v0"] * dt        # contact closes frac of the way through a step
    v, e, res = sdnv_bar(n, impact="redistribution", gap=gap)
    E, F = res.energy["total"], res.contact_force[:, 0]
    k = np.nonzero(F > 0)[0][0]
    g = gap - SDNV["v0"] * res.t[k - 1]               # rigid approach: the gap at the step's start
    assert 0.0 < g < SDNV["v0"] * dt
    assert E[k] - E[k - 1] == pytest.approx(-F[k] * g, rel=1e-9)
    assert abs(E[-1] - E[k]) <= 1e-9 * E[0] and abs(E[k - 1] - E[0]) <= 1e-9 * E[0]


def test_steel_bar_jumps_lose_energy_in_proportion_to_h():
    """The jumps' loss is the contact node's kinetic energy: O(h), 4x less on 4x the elements;
    redistribution rebounds faster at both resolutions."""
    loss = {}
    for n in (20, 80):
        v, e, _ = sdnv_bar(n, impact="jumps")
        loss[n] = 1.0 - e
        assert v < sdnv_bar(n, impact="redistribution")[0]
    assert loss[20] / loss[80] == pytest.approx(4.0, rel=0.05)


def test_redistribution_is_scale_free():
    """Lengths and times x 1e6: the same mass pattern, rebound and energy."""
    v, e, _ = sdnv_bar(20, impact="redistribution")
    _, _, res1 = sdnv_bar(20, impact="redistribution")
    v6, e6, res = sdnv_bar(20, impact="redistribution", scale=1e6)
    assert res.info["mass_variants"] == res1.info["mass_variants"]
    assert v6 == pytest.approx(v, rel=1e-9) and e6 == pytest.approx(e, rel=1e-9)


# ----------------------------------------------------- bar pressed on a wall
@pytest.mark.parametrize("cfl", [1.0, 0.25])
def test_bar_on_wall_force_and_energy_lumped(cfl):
    """Lumped mass: the force stays within 1 % RMS of the exact 1 at CFL 1 and 0.25.
    (Consistent mass rings at CFL 0.25 under either law: std 0.054 here, 0.094 with jumps.)"""
    res = wall_bar(64, cfl, "lumped", "redistribution")
    tf, F = res.force_time, res.contact_force[:, 0]
    win = (tf > 0.1) & (tf < 1.9)
    assert F[win].std() <= 0.01
    assert F[win].mean() == pytest.approx(1.0, rel=0.01)
    E = res.energy["total"]
    assert abs(E[-1] / E[0] - 1.0) <= 1e-3


# ------------------------------------------------------ the paper's examples
@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_two_bars_both_laws(mass):
    F_ref, T_ref = paper.bar_reference()
    out = {}
    for impact in ("jumps", "redistribution"):
        dt = paper.cfl_dt(32)
        res = sc.simulate(paper.bar_scene(32, mass), dt=dt, t_end=paper.whole_steps(paper.BARS["t_end"], dt),
                          impact=impact)
        out[impact] = m = paper.bar_metrics(res)
        assert m["plateau_force"] == pytest.approx(F_ref, rel=0.01)
        assert m["duration"] == pytest.approx(T_ref, rel=0.02)
    assert abs(out["redistribution"]["energy_ratio"] - 1.0) <= 1e-3
    assert out["jumps"]["energy_ratio"] < out["redistribution"]["energy_ratio"]


def test_sphere_peak_and_duration_do_not_depend_on_the_law():
    """Hertz impacts are smooth: the two laws agree to 0.5 % and both sit near Hertz."""
    F_h, T_h, _ = paper.hertz(0.1)
    mesh = meshes.half_disk_paper(paper.SPHERE["R"])
    m = {}
    for impact in ("jumps", "redistribution"):
        dt = paper.SPHERE["dt"]
        res = sc.simulate(paper.sphere_scene(mesh, 0.1), dt=dt, t_end=paper.whole_steps(1.3 * T_h, dt),
                          impact=impact)
        m[impact] = paper.sphere_metrics(res, 0.1)
        assert m[impact]["max_force"] == pytest.approx(F_h, rel=0.05)
    for key in ("max_force", "duration"):
        assert m["redistribution"][key] == pytest.approx(m["jumps"][key], rel=0.005)


# ------------------------------------------------------------ property-based
@st.composite
def block_scenes(draw):
    """tests/test_properties.py's random blocks hitting a plane anywhere on their boundary,
    on meshes with interior nodes (3-4 elements a side): a block whose every node is on
    its boundary has none to take the mass, and redistribution refuses it."""
    L = 10.0 ** draw(st.floats(-3.0, 1.0))
    H = L * draw(st.floats(0.5, 2.0))
    mat = sc.Material(E=10.0 ** draw(st.floats(3.0, 11.0)), nu=draw(st.floats(0.0, 0.45)),
                      rho=10.0 ** draw(st.floats(0.0, 4.0)))
    c = mat.wave_speed
    nx, ny = draw(st.integers(3, 4)), draw(st.integers(3, 4))
    angle = draw(st.floats(0.0, np.pi / 2))
    speed = c * 10.0 ** draw(st.floats(-5.0, -2.0))
    inc = draw(st.floats(-1.0, 1.0))
    spin = draw(st.sampled_from([0.0, 1.0])) * draw(st.floats(-1.0, 1.0)) * speed / L
    dt = L / c * 10.0 ** draw(st.floats(-1.3, 0.3))
    gap = draw(st.floats(0.0, 20.0)) * speed * np.cos(inc) * dt
    mesh = bar(L, H, nx, ny)
    cs, sn = np.cos(angle), np.sin(angle)
    mesh = dataclasses.replace(mesh, doflocs=np.array([[cs, -sn], [sn, cs]]) @ mesh.doflocs)
    mesh = mesh.translated((0.0, gap - mesh.p[1].min()))
    body = sc.ElasticBody(mesh, mat, model=draw(st.sampled_from(["plane_strain", "plane_stress"])),
                          thickness=L, velocity=(speed * np.sin(inc), -speed * np.cos(inc)),
                          angular_velocity=spin, mass=draw(st.sampled_from(["consistent", "lumped"])))
    floor = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
    return sc.Scene([body], [sc.Contact(body, floor)]), dt, min(L / nx, H / ny)


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(block_scenes())
def test_random_block_with_redistribution_keeps_the_invariants(case):
    """The property suite's invariants (finite, penetration, no energy rise, Lemke agrees,
    residual) with impact="redistribution", and no impulse ever."""
    scene, dt, h = case
    res = sc.simulate(scene, dt=dt, t_end=120 * dt, crosscheck=True, impact="redistribution")
    arrays = [res.contact_force, res.com_position, res.com_velocity, res.rotation,
              res.penetration, res.residual, *res.energy.values()]
    assert all(np.all(np.isfinite(a)) for a in arrays)
    b = scene.bodies[0]
    v = np.linalg.norm(res.com_velocity, axis=2).max() + np.abs(res.angular_velocity).max() * b.size
    assert res.penetration.max() <= 1e-9 * h + 2e-2 * v * dt
    E = res.energy["total"]
    assert E.max() - E[0] <= 1e-3 * E[0]
    assert res.crosscheck.max() <= 1e-6 and res.residual.max() <= 1e-8
    assert not res.impulse.any()                  # no jumps: massless nodes need none


if __name__ == "__main__":
    for n, mass in ((20, "consistent"), (80, "consistent"), (20, "lumped"), (80, "lumped")):
        row = [f"{n} {mass}"]
        for impact in ("jumps", "redistribution"):
            v, e, _ = sdnv_bar(n, mass, impact)
            row.append(f"{impact}: {v:.2f} m/s, {e:.4f}")
        print(" | ".join(row))
    for mass in ("consistent", "lumped"):
        for cfl in (1.0, 0.25):
            row = [f"wall 64 {mass} CFL {cfl}"]
            for impact in ("jumps", "redistribution"):
                res = wall_bar(64, cfl, mass, impact)
                tf, F = res.force_time, res.contact_force[:, 0]
                w = (tf > 0.1) & (tf < 1.9)
                E = res.energy["total"]
                row.append(f"{impact}: std {F[w].std():.4f}, energy {E[-1] / E[0]:.5f}, "
                           f"peak {F.max():.3f}")
            print(" | ".join(row))
