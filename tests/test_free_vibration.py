"""Without contact, the default time element conserves energy; the stability guard works."""
import numpy as np
import pytest
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.model.meshes import bar
from skfem_contact.apps.paper import bar_scene

MAT = sc.Material(E=1000.0, nu=0.3, rho=1.0)


@pytest.mark.parametrize("mesh_kind", ["quad", "tri"])
@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_cantilever_free_vibration_conserves_energy(mesh_kind, mass):
    mesh = bar(1.0, 0.2, 10, 2)
    if mesh_kind == "tri":
        mesh = MeshTri.init_tensor(np.linspace(0, 1, 11), np.linspace(0, 0.2, 3)).with_boundaries(
            {"left": lambda x: x[0] < 1e-9})
    body = sc.ElasticBody(mesh, MAT, model="plane_strain", velocity=(0.0, 0.5), mass=mass,
                          supports={"left": "xy"})
    res = sc.simulate(sc.Scene([body]), dt=2e-3, t_end=0.4)
    E = res.energy["total"]
    assert res.energy["strain"].max() > 0.3 * E[0]       # it really vibrates
    assert np.abs(E - E[0]).max() <= 1e-10 * E[0]


def test_gravity_potential_balances_kinetic_energy():
    """A free body falling under gravity: kinetic gain equals the work of gravity exactly."""
    body = sc.ElasticBody(bar(1.0, 0.2, 4), MAT, model="plane_stress", velocity=(0.3, 0.0))
    res = sc.simulate(sc.Scene([body], gravity=(0.0, -9.81)), dt=1e-2, t_end=0.5)
    E = res.energy["total"]
    assert np.abs(E - E[0]).max() <= 1e-12 * res.energy["kinetic"].max()
    t = res.t
    y = res.com_position[:, 0, 1]
    assert np.allclose(y, y[0] - 0.5 * 9.81 * t**2, rtol=0, atol=1e-12)


def test_paper_pair_refused_beyond_its_limit_and_runs_on_the_coarse_mesh():
    with pytest.raises(sc.StabilityError) as err:
        sc.simulate(bar_scene(16), dt=2e-6, t_end=1e-4, beta=0.25, gamma=0.5)
    msg = str(err.value)
    assert "omega_max*dt" in msg and "limit 4" in msg and "beta=0.5, gamma=0.5" in msg
    wdt = float(msg.split("omega_max*dt = ")[1].split()[0])
    assert wdt > 4.0
    res = sc.simulate(bar_scene(4), dt=2e-6, t_end=1e-4, beta=0.25, gamma=0.5)
    assert res.info["omega_max_dt"] < 4.0
    assert np.all(np.isfinite(res.contact_force))


def test_traction_and_body_force_totals_and_their_energy_balance():
    """Loads integrate to their resultants; a suddenly applied traction keeps
    kinetic + strain + potential (minus the work of the load) constant."""
    mesh = bar(1.0, 0.2, 10, 2)
    body = sc.ElasticBody(mesh, MAT, model="plane_stress", thickness=0.3,
                          supports={"left": "xy"}, tractions={"right": (0.0, -2.0)},
                          body_force=(0.5, 0.0))
    F = body.F_full
    assert F[body.node_dofs[1]].sum() == pytest.approx(-2.0 * 0.2 * 0.3)     # t * length * thickness
    assert F[body.node_dofs[0]].sum() == pytest.approx(0.5 * 1.0 * 0.2 * 0.3)  # b * area * thickness
    res = sc.simulate(sc.Scene([body]), dt=2e-3, t_end=0.4)
    E = res.energy["total"]
    assert res.energy["strain"].max() > 0.0
    assert np.abs(E - E[0]).max() <= 1e-10 * res.energy["strain"].max()


def test_progress_line_and_callback():
    import io
    import contextlib
    stop_at = 7
    buf = io.StringIO()
    with contextlib.redirect_stderr(buf):
        res = sc.simulate(bar_scene(4), dt=2e-6, t_end=1e-4, progress=True,
                          callback=lambda state, report: state.step < stop_at)
    assert res.t.size == stop_at + 1                      # the callback stopped the run
    assert "steps/s" in buf.getvalue() and "active check points" in buf.getvalue()
    quiet = io.StringIO()
    with contextlib.redirect_stderr(quiet):
        sc.simulate(bar_scene(4), dt=2e-6, t_end=1e-5)    # under pytest: silent by default
    assert quiet.getvalue() == ""


def test_mass_proportional_damping_decays_energy_as_exp_minus_alpha_t():
    """C = alpha M: every mode's amplitude decays as exp(-alpha t / 2), so the energy as
    exp(-alpha t) (up to a modulation of order alpha / omega); the trapezoidal rule's
    discrete energy balance makes every step dissipative."""
    alpha = 0.5
    body = sc.ElasticBody(bar(1.0, 0.2, 10, 2), MAT, model="plane_strain", velocity=(0.0, 0.5),
                          supports={"left": "xy"}, damping=(alpha, 0.0))
    res = sc.simulate(sc.Scene([body]), dt=2e-3, t_end=2.0)
    E = res.energy["total"]
    assert np.all(np.diff(E) <= 1e-14 * E[0])
    for t in (0.5, 1.0, 2.0):
        k = np.argmin(abs(res.t - t))
        assert E[k] / E[0] == pytest.approx(np.exp(-alpha * t), rel=0.03)


def test_damping_is_an_effect_only_when_given():
    from skfem_contact.dynamics.system import System
    plain = sc.ElasticBody(bar(1.0, 0.2, 4), MAT)
    assert System(sc.Scene([plain])).C is None
    with pytest.raises(ValueError, match="damping"):
        sc.ElasticBody(bar(1.0, 0.2, 4), MAT, damping=(-1.0, 0.0))
