"""Round-off jams: rows that cannot all be met exactly, only to the accepted overlap.

Two scenes the property suite drew (10^4-example profile, the rotation-switch
property) in which every solver failed at a step, and the run stopped with an
``LCPError``: a rigid block that fits between two parallel moving planes to
round-off (its two faces overlap the planes by 1e-17 m: the force LCP is
infeasible), and three rigid bodies resting against each other and a disk
(the deepest overlap 4e-16 m sets the residual's scale, and no solver reaches
1e-8 of it). A step now solves such an LCP again with each row relaxed by the
round-off it accepts (``Stepper.penetration_tol``, 1e-9 h, for gaps), and counts
it in ``res.stats["relaxed_lcps"]``. Both scenes failed before.
"""
import numpy as np

import skfem_contact as sc

from scene_strategies import BodySpec, ObstacleSpec, SceneSpec, build

JAMMED_BLOCK = SceneSpec(
    bodies=(BodySpec(shape="block", rigid=True, size=0.7643658453516584, aspect=1.0, refine=3,
                     angle=np.pi, E=2545216.778958471, nu=0.45, rho=1000.0, lumped=True,
                     gap=2.162933140846096, velocity=(-0.5411647843506432, 0.0)),),
    obstacles=(ObstacleSpec(kind="plane", normal=np.pi, gap=1.175494351e-38, radius=0.5,
                            velocity=(0.09680696413340573, 0.0)),
               ObstacleSpec(kind="plane", normal=0.0, gap=1.175494351e-38, radius=0.5,
                            velocity=(0.09680696413340573, 0.0))),
    model="plane_stress", direction=-2.5187282520073763e-262, length=0.049885003191127666,
    mach=0.0009871838415184036, cfl=1.0, steps=23, gravity=None, two_way=True, whole=True)

RESTING_STACK = SceneSpec(
    bodies=(BodySpec(shape="block", rigid=True, size=0.6489082569171165, aspect=1.0, refine=3,
                     angle=np.pi, E=30069194.68727323, nu=0.3, rho=2308.7521820592483,
                     lumped=True, gap=0.7264811650557413, velocity=(0.7759880926025045, 0.0)),
            BodySpec(shape="block", rigid=True, size=1.4243915008199084, aspect=0.25, refine=2,
                     angle=np.pi, E=3170456.562559037, nu=0.3, rho=498.5108820420815,
                     lumped=True, gap=1.5060533529040812, velocity=(-0.9563756068932743, 0.0)),
            BodySpec(shape="polygon", rigid=True, size=0.5, aspect=1.0, refine=1,
                     corners=(0.0, 2.0943951023931953, 4.1887902047863905), E=3535564.3422831884,
                     nu=0.25, rho=999.9999999976974, lumped=True),
            BodySpec(shape="disk", rigid=False, size=0.5, refine=1, E=1e7, nu=0.0, rho=1000.0,
                     traction=("half", (0.0, 0.0)))),
    model="plane_stress", direction=-1.0119707445785685e-42, length=0.05,
    mach=0.00031716135659656895, cfl=1.0, steps=15, gravity=None, two_way=True, whole=True)


def _run(spec):
    built = build(spec)
    return built, sc.simulate(built.scene, dt=built.dt, t_end=built.steps * built.dt)


def test_a_block_jammed_between_two_moving_planes_moves_with_them():
    built, res = _run(JAMMED_BLOCK)
    assert res.stats["relaxed_lcps"] >= 1          # the path under test was taken
    # the planes move together; a rigid block that fits between them must move with them
    v_planes = JAMMED_BLOCK.obstacles[0].velocity[0] * built.v_ref
    d = np.array([np.cos(JAMMED_BLOCK.direction), np.sin(JAMMED_BLOCK.direction)])
    assert abs(res.com_velocity[-1, 0] @ d - v_planes) <= 1e-9 * built.v_ref
    # the relaxation accepts at most the round-off overlap
    assert res.penetration.max() <= 1e-9 * built.h
    assert res.energy_drift.max() <= 1e-3


def test_a_resting_stack_of_rigid_bodies_runs_through_its_round_off_overlaps():
    built, res = _run(RESTING_STACK)
    assert res.stats["relaxed_lcps"] >= 1
    assert res.penetration.max() <= 1e-9 * built.h
    assert res.energy_drift.max() <= 1e-3
    # no obstacles, no loads: the total momentum is kept
    m = np.array([b.mass_total for b in built.scene.bodies])
    p = (m[None, :, None] * res.com_velocity).sum(axis=1)
    scale = (m * np.abs(res.com_velocity).max(axis=(0, 2))).sum()
    assert np.abs(p - p[0]).max() <= 1e-10 * scale
