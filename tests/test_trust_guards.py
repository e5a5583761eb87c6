"""No silent wrong answers (issue 17, items 3, 4, 5, 6, 8, 12): every skip is safe,
bad values and bad inputs stop the run by name, stability and resumption are guarded."""
import numpy as np
import pytest
import scipy.linalg as sla

import skfem_contact as sc
from skfem_contact.apps import paper
from skfem_contact.model.meshes import bar

SOFT = sc.Material(E=1e4, nu=0.0, rho=1.0)
STEEL = sc.Material(E=0.206e12, nu=0.0, rho=0.785e4)


def _ones(x):
    return np.ones(x.shape[1])


# -- item 3: a contact the broad phase skipped joins the step its end state violates --

def _knock_scene(wall_kind):
    """A 100 kg block, 1.1 mm away, knocks a light body into a wall 0.2 mm behind it.

    Before the impact the light body is at rest, so the broad phase (its reach is
    three speed bounds times dt) skips the wall; the impact step throws it 0.5 mm.
    """
    block = sc.RigidBody(bar(0.1, 0.1, 1, 1), mass=100.0, model="plane_stress", thickness=0.1,
                         velocity=(1.0, 0.0))
    if wall_kind == "plane":
        light = sc.RigidBody(bar(0.02, 0.02, 1, 1, origin=(0.1011, 0.04)), mass=0.01,
                             model="plane_stress", thickness=0.1)
        wall = sc.RigidPlane(point=(0.1213, 0.0), normal=(-1.0, 0.0))
        to_wall = sc.Contact(light, wall, "right")
    else:                   # an elastic light body against a clamped elastic wall
        mat = sc.Material(E=1e7, nu=0.3, rho=1000.0)
        light = sc.ElasticBody(bar(0.02, 0.02, 2, 2, origin=(0.1011, 0.04)), mat,
                               model="plane_stress", thickness=0.1)
        wall = sc.ElasticBody(bar(0.05, 0.1, 4, 8, origin=(0.1213, 0.0)), mat, model="plane_stress",
                              thickness=0.1, supports={"right": "xy"})
        to_wall = sc.Contact(light, wall, "right", "left")
    bodies = [block, light] + ([wall] if wall_kind == "elastic" else [])
    return sc.Scene(bodies, contacts=[sc.Contact(light, block, "left", "right"), to_wall])


@pytest.mark.parametrize("wall_kind", ["plane", "elastic"])
def test_a_contact_an_impact_makes_possible_joins_the_step(wall_kind):
    runs = {s: sc.simulate(_knock_scene(wall_kind), dt=5e-4, t_end=5e-3, search=s)
            for s in ("broad", "all")}
    broad, full = runs["broad"], runs["all"]
    assert broad.info["redone_steps"] >= 1 and full.info["redone_steps"] == 0
    for name in ("com_position", "com_velocity", "contact_force", "impulse"):
        a, b = getattr(broad, name), getattr(full, name)
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), name
    # on main the light body entered the wall by 0.2 mm and bounced. Now: round-off against the
    # plane; against the elastic wall, on the default deformed rows, the end-state re-solve's
    # residual, 1.7e-10 m = 1.7e-8 h (h = 0.01 m; the undeformed rows give 1.7e-17 m)
    assert broad.penetration.max() <= (1e-12 * 0.1 if wall_kind == "plane" else 1e-7 * 0.01)
    if wall_kind == "plane":       # the rigid wall stops both: no rebound at 0.8 m/s
        assert np.abs(broad.com_velocity[-1]).max() <= 1e-9


# -- item 4: a NaN gap stops the run, naming the contact and the check point --

class _FloorGoingNaN:
    """A floor (a user obstacle with ``rows``) whose gap at one check point turns NaN."""

    velocity = np.zeros(2)

    def __init__(self, t_bad):
        self.plane, self.t_bad = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0)), t_bad

    def rows(self, contact, pose_a, t=0.0, v=None):
        rows = self.plane.rows(contact, pose_a, t, v)
        if t > self.t_bad:
            rows.G0[0] = np.nan
        return rows


def _block_on(obstacle, **kw):
    blk = sc.ElasticBody(bar(1.0, 0.2, 4, 1, origin=(0.0, 0.001)), SOFT, model="plane_stress",
                         velocity=(0.0, -0.1), **kw)
    return sc.Scene([blk], contacts=[sc.Contact(blk, obstacle, "bottom", name="floor")],
                    gravity=(0.0, -10.0))


def test_a_nan_gap_stops_the_run_naming_the_contact_and_check_point():
    with pytest.raises(sc.SimulationError, match=r"step 11 .*NaN or inf .*contact 0 \('floor'\), "
                                                 r"check point 0 \(vertex 0") as err:
        sc.simulate(_block_on(_FloorGoingNaN(0.05)), dt=5e-3, t_end=0.3)
    res = err.value.result       # on main the block fell through the floor to y = -0.2 m
    assert res.t.size == 11 and np.all(np.isfinite(res.penetration))
    assert res.com_position[:, 0, 1].min() > 0.09
    # at t = 0 it is an input error, named the same way
    with pytest.raises(ValueError, match=r"contact 0 \('floor'\), check point 0"):
        sc.simulate(_block_on(_FloorGoingNaN(-1.0)), dt=5e-3, t_end=0.3)
    # a NaN row handed to the stepper directly: not a silent "no contact"
    stepper, state, geom = sc.prepare(_block_on(_FloorGoingNaN(1.0)), dt=5e-3)
    geom.G0[2] = np.nan
    with pytest.raises(sc.NonFiniteStep, match=r"contact 0 \('floor'\), check point 2"):
        stepper.step(state, geom)


# -- item 5: unknown solver options are refused up front; programming errors are raised --

@pytest.mark.parametrize("solver", ["osqp", "daqp", "piqp", "clarabel", "quadprog", "lemke"])
def test_a_misspelled_solver_option_is_refused_before_the_first_step(solver):
    if solver not in sc.lcp.available_solvers():
        pytest.skip(f"{solver} not installed")
    steps = []
    with pytest.raises(ValueError, match="solver_options.*eps_abz"):
        sc.simulate(paper.bar_scene(4), dt=2e-6, t_end=2e-5, solver=solver,
                    solver_options={"eps_abz": 1e-9}, callback=lambda s, r: steps.append(s.step))
    assert steps == []


def test_a_default_setting_the_backend_does_not_know_is_an_error(monkeypatch):
    """Our own defaults are checked too (a backend release may rename a setting)."""
    from skfem_contact.lcp import qp
    monkeypatch.setattr(qp, "_DEFAULTS", {**qp._DEFAULTS, "osqp": {"polishing_x": False}})
    monkeypatch.setattr(qp, "_CHECKED", set())
    with pytest.raises(RuntimeError, match="osqp refuses skfem_contact's default settings"):
        sc.prepare(paper.bar_scene(4), dt=2e-6, solver="osqp")


def test_a_backend_bug_is_raised_not_absorbed_by_the_fallback(monkeypatch):
    import qpsolvers
    stepper, state, geom = sc.prepare(paper.bar_scene(4), dt=2e-6, solver="osqp",
                                      solver_options={"eps_abs": 1e-10})

    def broken(*args, **kwargs):
        raise TypeError("backend bug")

    monkeypatch.setattr(qpsolvers, "solve_problem", broken)
    stepper.warm_tries = 0              # no guessed active set: the backend answers every LCP
    with pytest.raises(TypeError, match="backend bug"):
        next(sc.evolve(stepper, state, geom))


# -- item 6: the stability guard refuses a dt at the limit --

def test_the_stability_bound_is_never_below_omega_max_and_refuses_the_limit():
    from skfem_contact.dynamics.timestep import omega_max
    body = sc.ElasticBody(bar(0.5, 0.01, 200, 2), STEEL, model="plane_stress", thickness=0.02)
    assert body.K.shape[0] == 1206          # the iterative path, the bar
    exact = np.sqrt(sla.eigh(body.K.toarray(), body.M.toarray(), eigvals_only=True,
                             subset_by_index=[1205, 1205])[0])
    bound = omega_max(body.K, body.M)
    assert exact <= bound <= exact * (1.0 + 1e-8)   # main: 1.6e-7 below
    scene = sc.Scene([body])
    limit = 4.0                                     # the paper's beta = 1/4, gamma = 1/2
    with pytest.raises(sc.StabilityError):
        sc.prepare(scene, dt=limit / exact, beta=0.25, gamma=0.5)
    _, _, _ = sc.prepare(scene, dt=limit / exact * (1.0 - 1e-7), beta=0.25, gamma=0.5)


def test_the_element_bound_holds_on_every_mesh_kind():
    from skfem import MeshQuad2, MeshTri, MeshTri2

    from skfem_contact.dynamics.timestep import element_bound, omega_max
    bodies = [sc.ElasticBody(bar(0.5, 0.01, 40, 2), STEEL, model="plane_stress", thickness=0.02),
              sc.ElasticBody(bar(0.5, 0.01, 40, 2), STEEL, model="plane_stress", mass="lumped"),
              sc.ElasticBody(MeshTri.init_circle(3), STEEL),
              sc.ElasticBody(MeshTri.init_circle(3), STEEL, mass="lumped"),
              sc.ElasticBody(bar(0.5, 0.5, 6, 6), STEEL, model="axisymmetric"),
              sc.ElasticBody(bar(0.5, 0.1, 10, 2), STEEL, supports={"left": "xy"}),
              sc.ElasticBody(MeshTri2.from_mesh(MeshTri.init_circle(2)), STEEL, mass="lumped"),
              sc.ElasticBody(MeshQuad2.from_mesh(bar(0.5, 0.1, 6, 2)), STEEL)]
    for b in bodies:
        exact = np.sqrt(sla.eigh(b.K.toarray(), b.M.toarray(), eigvals_only=True)[-1])
        assert exact <= element_bound(b) <= 2.0 * exact
        assert exact <= omega_max(b.K, b.M) <= exact * (1.0 + 1e-10)
    # uniform bars: the top mode is an element mode, the bound is exact
    b = bodies[0]
    assert element_bound(b) <= omega_max(b.K, b.M) * (1.0 + 1e-11)


# -- item 8: a checkpoint resumes only with the inputs it was written with --

def _resumable(body_force=(0.0, -10.0), traction=(0.0, 0.0), supports=None, plane_v=(0.0, 0.0),
               plane_y=0.0, wall_x=2.0, disk_r=0.5, mass="consistent"):
    blk = sc.ElasticBody(bar(1.0, 0.2, 4, 1, origin=(0.0, 0.01)), SOFT, model="plane_stress",
                         body_force=body_force, tractions={"top": traction}, mass=mass,
                         supports=supports)
    floor = sc.RigidPlane(point=(0.0, plane_y), normal=(0.0, 1.0), velocity=plane_v)
    wall = sc.ImplicitSurface(lambda x: x[0] - wall_x, lambda x: np.vstack([_ones(x), 0 * _ones(x)]))
    ball = sc.RigidDisk(center=(-1.0, 0.1), radius=disk_r)
    return sc.Scene([blk], contacts=[sc.Contact(blk, floor, "bottom"), sc.Contact(blk, wall, "right"),
                                     sc.Contact(blk, ball, "left")])


@pytest.mark.parametrize("change, settings", [
    (dict(body_force=(0.0, 500.0)), {}), (dict(traction=(0.0, 1.0)), {}),
    (dict(plane_v=(0.0, 0.1)), {}), (dict(plane_y=-0.001), {}), (dict(wall_x=2.5), {}),
    (dict(disk_r=0.4), {}), (dict(mass="lumped"), {}),
    (dict(supports={"left": "x"}), {}), ({}, dict(search="all")), ({}, dict(crosscheck=True)),
    ({}, dict(solver="osqp")), ({}, dict(energy_guard=None))])
def test_resuming_with_a_changed_input_is_refused(tmp_path, change, settings):
    path = tmp_path / "run.ckpt"
    base = dict(supports={"left": "xy"}) if "supports" in change else {}
    sc.simulate(_resumable(**base), dt=5e-3, t_end=2e-2, checkpoint=path)
    same = sc.simulate(_resumable(**base), dt=5e-3, t_end=3e-2, checkpoint=path, resume=True)
    assert same.t.size == 7
    with pytest.raises(ValueError, match="checkpoint"):
        sc.simulate(_resumable(**{**base, **change}), dt=5e-3, t_end=4e-2, checkpoint=path,
                    resume=True, **settings)


def test_the_fingerprint_is_the_same_in_a_fresh_process():
    """A run is resumed by another process: nothing in the fingerprint may be an address."""
    import subprocess
    import sys
    code = ("import sys; sys.path.insert(0, 'tests'); import test_trust_guards as T, skfem_contact as sc;"
            "from skfem_contact.dynamics import checkpoint as ck; s = T._resumable();"
            "st, _, g = sc.prepare(s, dt=5e-3); print(ck.fingerprint(s, st.info, dict(a=1), g))")
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                         check=True).stdout.split()
    from skfem_contact.dynamics import checkpoint as ck
    scene = _resumable()
    stepper, _, geom = sc.prepare(scene, dt=5e-3)
    assert out[-1] == ck.fingerprint(scene, stepper.info, dict(a=1), geom)


# -- item 12: a run that blows up stops; a wrong grad and a NaN mesh are refused --

def _disk_over(floor, velocity=(0.0, -1.0)):
    from skfem import MeshTri
    disk = sc.ElasticBody(MeshTri.init_circle(2).scaled(0.05).translated((0.0, 0.06)),
                          sc.Material(E=1e7, nu=0.3, rho=1000.0), model="plane_stress",
                          thickness=0.01, velocity=velocity)
    return sc.Scene([disk], contacts=[sc.Contact(disk, floor)], gravity=(0.0, -9.81))


@pytest.mark.parametrize("scale", [1.0, 1e6])
def test_a_grad_that_is_not_the_gradient_of_g_is_refused(scale):
    """``g = -y`` (a floor) with ``grad = (0, +1)`` ran to y = -3e83 m on main."""
    def floor(sign, factor=1.0):
        return sc.ImplicitSurface(lambda x: -x[1] * scale,
                                  lambda x: np.vstack([0 * _ones(x), sign * factor * scale * _ones(x)]))
    with pytest.raises(ValueError, match="grad: it is not the gradient of g"):
        sc.prepare(_disk_over(floor(+1.0)), dt=1e-4)
    with pytest.raises(ValueError, match="grad"):
        sc.prepare(_disk_over(floor(-1.0, factor=2.0)), dt=1e-4)
    sc.prepare(_disk_over(floor(-1.0)), dt=1e-4)           # the right one passes


def _bad_below(x):
    """The floor's gradient, right above y = 0 and of the wrong sign below it."""
    return np.vstack([0 * _ones(x), np.where(x[1] > 0.0, -1.0, 1.0)])


def test_a_run_that_blows_up_stops_with_its_history():
    """From rest under gravity, onto a floor whose grad is right at the first check
    points only: finite values all the way, but the energy grows without bound."""
    scene = _disk_over(sc.ImplicitSurface(lambda x: -x[1], _bad_below), velocity=(0.0, 0.0))
    with pytest.raises(sc.SimulationError, match=r"step \d+ .*energy.*energy_guard=None") as err:
        sc.simulate(scene, dt=1e-4, t_end=0.2)
    res = err.value.result
    step = res.t.size - 1
    assert 0 < step < 2000 and np.all(np.isfinite(res.energy["total"]))
    # a drop from rest: the scale is the work of gravity, and the run was sound until contact
    scale = np.maximum.accumulate(np.abs(res.energy["potential"]))     # the work so far
    gain = res.energy["total"] - res.energy["total"][0]
    assert gain[-1] > 0.5 * scale[-1] and np.all(gain[1:-1] <= 0.5 * scale[1:-1])
    # the wrong grad pushes the disk into the floor: it is in it when the guard stops the run
    assert res.penetration[-1] > 1e-3 * scene.bodies[0].h_min and res.penetration[0] == 0.0
    # switched off, the same run goes on
    off = sc.simulate(scene, dt=1e-4, t_end=res.t[-1] + 1e-3, energy_guard=None)
    assert off.t.size > res.t.size


def test_a_sound_run_is_never_stopped_by_the_energy_guard():
    """The right floor: the ball bounces and the guard stays quiet, even at a factor of 1e-3."""
    floor = sc.ImplicitSurface(lambda x: -x[1], lambda x: np.vstack([0 * _ones(x), -_ones(x)]))
    res = sc.simulate(_disk_over(floor), dt=1e-4, t_end=0.03, energy_guard=1e-3)
    assert res.contact_force.max() > 0.0


def test_a_mesh_with_a_nan_coordinate_is_refused():
    mesh = bar(1.0, 0.2, 4, 1)
    mesh.p[1, 3] = np.nan
    with pytest.raises(ValueError, match="mesh"):
        sc.ElasticBody(mesh, SOFT)


@pytest.mark.parametrize("overlap", [0.0, 1e-12, 5e-10])
def test_a_round_off_overlap_nothing_can_move_is_touching(overlap):
    """A clamped block whose clamped face lies on a plane, overlapping it by round-off
    (accepted at t = 0, below 1e-9 h): its rows have no DOF, and the force LCP was
    infeasible at step 1 (found by the property suite). It is touching: no force, and the
    free end vibrates exactly as without the plane."""
    blk = sc.ElasticBody(bar(1.0, 0.2, 4, 1), SOFT, model="plane_stress",
                         supports={"left": "xy"}, tractions={"right": (0.0, 50.0)})
    h = blk.h_min
    wall = sc.RigidPlane(point=(overlap * h, 0.0), normal=(1.0, 0.0))     # x < overlap h
    with_wall = sc.simulate(sc.Scene([blk], [sc.Contact(blk, wall, "left")]), dt=1e-3, t_end=2e-2)
    alone = sc.simulate(sc.Scene([blk]), dt=1e-3, t_end=2e-2)
    assert np.all(with_wall.contact_force == 0.0)
    assert np.abs(with_wall.energy["strain"] - alone.energy["strain"]).max() \
        <= 1e-12 * alone.energy["strain"].max()


@pytest.mark.parametrize("bad", [-1.0, 0.0, float("nan"), "x", [0.5]])
def test_energy_guard_is_checked(bad):
    with pytest.raises(ValueError, match="energy_guard"):
        sc.simulate(paper.bar_scene(4), dt=2e-6, t_end=4e-6, energy_guard=bad)
