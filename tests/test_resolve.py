"""The end-state re-solve (``_safe_step``): it must not change what the skips
change, and it must not gain energy.

Two scenes issue 17 still failed on:

- a clamped plate struck by two auto-paired disks: the broad phase and
  ``search="all"`` must agree to 1e-9 (the second method is the run without
  the skip). They differed by 2e-4 of the velocity from step 117 on: a point
  that the end-state rows of a re-solve lacked was taken for a contact the
  broad phase skipped, and the re-solve was thrown away in one run only;
- an elastic disk crushed at CFL 4 between a moving plane and the container
  it fills: the total energy (the plane's work included) must never rise.
  The re-solve gained 103 J against the plane's 197 J of work: the end-state
  rows, moved back to the step's start along the end normals, started points
  inside the target by a good part of an element, and the force that pushed
  that phantom overlap out did work.
"""
import numpy as np
import pytest
from skfem import MeshQuad, MeshTri

import skfem_contact as sc
from scene_strategies import BodySpec, ObstacleSpec, SceneSpec, build

pytestmark = pytest.mark.filterwarnings("ignore")


def _plate_and_two_disks():
    mat = sc.Material(E=1e6, nu=0.3, rho=1000.0)
    plate = sc.ElasticBody(
        MeshQuad.init_tensor(np.linspace(0, 0.4, 21), np.linspace(0, 0.04, 3)).with_boundaries(
            {"left": lambda x: np.isclose(x[0], 0.0), "right": lambda x: np.isclose(x[0], 0.4)}),
        mat, model="plane_strain", supports={"left": "xy", "right": "xy"},
        tractions={"right": lambda t: (0.0, -50.0 * np.sin(200 * t))})
    m = MeshTri.init_circle(3)
    d1 = sc.ElasticBody(MeshTri(m.p * 0.03 + np.array([[0.12], [0.0705]]), m.t), mat,
                        model="plane_strain", velocity=(0.0, -0.5))
    d2 = sc.ElasticBody(MeshTri(m.p * 0.03 + np.array([[0.28], [0.0705]]), m.t), mat,
                        model="plane_strain", velocity=(0.0, -0.3),
                        initial_velocity=lambda x: 0.2 * (x - x.mean(axis=1, keepdims=True)))
    return sc.Scene([plate, d1, d2], contacts="auto")


def test_broad_phase_agrees_with_search_all_through_the_re_solves():
    dt = 0.02 / 20 / 40
    runs = {s: sc.simulate(_plate_and_two_disks(), dt=dt, t_end=130 * dt, tol=1e-12, search=s)
            for s in ("broad", "all")}
    b, a = runs["broad"], runs["all"]
    assert a.info["geometry_resolves"] > 0            # the re-solve is exercised
    assert a.contact_force.max() > 0.0
    dv = np.abs(b.com_velocity - a.com_velocity).max() / np.abs(a.com_velocity).max()
    df = np.abs(b.contact_force - a.contact_force).max() / np.abs(a.contact_force).max()
    assert dv <= 1e-9 and df <= 1e-9, (dv, df)


CRUSH = SceneSpec(
    bodies=(BodySpec(shape="disk", size=1.0, refine=1, angle=1.0, E=1e7, nu=0.0, rho=1000.0,
                     velocity=(1.0, 0.0)),),
    obstacles=(ObstacleSpec(kind="plane", normal=0.0, velocity=(1.0, 0.0)),
               ObstacleSpec(kind="container", normal=np.pi, radius=1.0)),
    model="plane_stress", length=0.05, mach=0.03162277660168379, cfl=4.0, steps=15)


def _crush(geometry_iterations, monkeypatch):
    from skfem_contact.dynamics.step import Stepper
    monkeypatch.setattr(Stepper, "geometry_iterations", geometry_iterations)
    built = build(CRUSH, closing=False)
    return built, sc.simulate(built.scene, dt=built.dt, t_end=built.steps * built.dt)


def test_a_disk_crushed_at_cfl_4_gains_no_energy_through_the_re_solve(monkeypatch):
    built, res = _crush(3, monkeypatch)
    assert res.info["geometry_resolves"] > 0
    E = res.energy
    work = -E["potential"][-1]                 # the plane's work on the disk, J
    assert work > 100.0 * E["total"][0]        # a crush: the plane does the work
    # the total counts the plane's work: it may fall (impacts, closing), never rise
    assert (E["total"] - E["total"][0]).max() <= 1e-9 * work
    # and the re-solve does its job no worse than the step without it
    _, off = _crush(0, monkeypatch)
    assert res.penetration.max() <= off.penetration.max() * (1.0 + 1e-9)
