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

Duplicate rows: axisymmetric cylinder stacks (the linear-momentum property)
in which two-way contact meeting node on node gave pairs of rows that are one
constraint (``M``'s rows equal to 3e-12): daqp stopped at a residual of 8e-6 and
Lemke at 0.43. ``solve_lcp`` now merges such rows where the solvers fail
(:func:`skfem_contact.lcp.dispatch.duplicate_groups`) and accepts the merged answer
only if it passes the whole problem's check. Both scenes failed before.
"""
import pytest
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


#: elastic cylinders on the axis, two-way contact, no loads; the last two have rows that
#: are nearly one constraint (equal to 2e-5, M's condition 1e16): answered by the
#: regularised LCP (``M + eps I``, checked on ``M``)
CYLINDER_STACKS = [
    SceneSpec(bodies=(BodySpec(shape='cylinder', rigid=False, size=0.9647670216649921, aspect=1.0, refine=3, corners=(), angle=0.0, E=2819966.439286255, nu=0.25, rho=321.8901984174337, lumped=False, gap=1.8134630851587565, lateral=0.0, velocity=(0.43333333333333335, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto'), BodySpec(shape='cylinder', rigid=False, size=0.862192792945714, aspect=1.0, refine=2, corners=(), angle=0.0, E=10000000.0, nu=0.25, rho=1000.0, lumped=True, gap=4.104478458919752e-85, lateral=0.0, velocity=(-4.573464881811042e-289, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto'), BodySpec(shape='cylinder', rigid=False, size=0.7023182691999303, aspect=0.5, refine=3, corners=(), angle=0.0, E=10000000.0, nu=0.45, rho=678.1856199478326, lumped=False, gap=1.0, lateral=0.0, velocity=(-0.8194738789802386, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto')), obstacles=(), model='axisymmetric', direction=1.5707963267948966, length=0.04999999999988487, mach=0.00047343199152040236, cfl=0.25, steps=32, gravity=None, two_way=True, whole=True, passes=1),
    SceneSpec(bodies=(BodySpec(shape='cylinder', rigid=False, size=0.9056139571377334, aspect=1.0, refine=2, corners=(), angle=0.0, E=8976140.275737885, nu=0.25, rho=518.8938659639223, lumped=False, gap=0.0, lateral=0.0, velocity=(0.43333333333333335, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto'), BodySpec(shape='cylinder', rigid=False, size=1.304042902003746, aspect=0.5, refine=3, corners=(), angle=0.0, E=1000000.0, nu=0.3, rho=1000.0, lumped=False, gap=0.0, lateral=0.0, velocity=(5.007486383279717e-08, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto'), BodySpec(shape='cylinder', rigid=False, size=1.304042902003746, aspect=0.5, refine=3, corners=(), angle=0.0, E=1000000.0, nu=0.3, rho=1000.0, lumped=False, gap=0.0, lateral=0.0, velocity=(-0.10000005007486384, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto')), obstacles=(), model='axisymmetric', direction=1.5707963267948966, length=0.005110921614219747, mach=0.0005967143998830348, cfl=0.5, steps=23, gravity=None, two_way=True, whole=True, passes=1),
    SceneSpec(bodies=(BodySpec(shape='cylinder', rigid=False, size=1.1570975075905174, aspect=1.0, refine=3, corners=(), angle=0.0, E=10000000.0, nu=0.45, rho=810.6857887290693, lumped=False, gap=2.2573738295381545, lateral=0.0, velocity=(0.8989055213378417, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto'), BodySpec(shape='cylinder', rigid=False, size=1.1570975075905174, aspect=1.0, refine=3, corners=(), angle=0.0, E=10000000.0, nu=0.45, rho=810.6857887290693, lumped=True, gap=2.2573738295381545, lateral=0.0, velocity=(-0.7989055213378418, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto'), BodySpec(shape='cylinder', rigid=False, size=1.1570975075905174, aspect=1.0, refine=3, corners=(), angle=0.0, E=10000000.0, nu=0.25, rho=810.6857887290693, lumped=False, gap=2.2573738295381545, lateral=0.0, velocity=(-0.8989055213378417, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto')), obstacles=(), model='axisymmetric', direction=1.5707963267948966, length=0.05, mach=0.009999769744141627, cfl=0.25, steps=30, gravity=None, two_way=True, whole=True, passes=1),
    SceneSpec(bodies=(BodySpec(shape='cylinder', rigid=False, size=1.4279757119669112, aspect=0.5, refine=3, corners=(), angle=0.0, E=10000000.0, nu=0.3, rho=2520.657881228779, lumped=True, gap=0.0, lateral=0.0, velocity=(0.10000005960464478, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto'), BodySpec(shape='cylinder', rigid=False, size=1.4279757119669112, aspect=0.5, refine=3, corners=(), angle=0.0, E=10000000.0, nu=0.25, rho=2520.657881228779, lumped=True, gap=0.0, lateral=0.0, velocity=(-0.10000005960464478, 0.0), spin=0.0, body_force=None, traction=None, support=None, rotation='auto')), obstacles=(), model='axisymmetric', direction=1.5707963267948966, length=0.4371696491588904, mach=0.0005884969444272329, cfl=1.0, steps=23, gravity=None, two_way=True, whole=False, passes=1),
]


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
    # answered relaxed, or (since the regularised solve) by the regularised LCP
    assert res.stats["relaxed_lcps"] + res.stats["fallbacks"] >= 1
    assert res.penetration.max() <= 1e-9 * built.h
    assert res.energy_drift.max() <= 1e-3
    assert _momentum_kept(built, res) <= 1e-10       # no obstacles, no loads


def _momentum_kept(built, res):
    m = np.array([b.mass_total for b in built.scene.bodies])
    p = (m[None, :, None] * res.com_velocity).sum(axis=1)
    scale = (m * np.abs(res.com_velocity).max(axis=(0, 2))).sum()
    return float(np.abs(p - p[0]).max() / scale)


@pytest.mark.parametrize("spec", CYLINDER_STACKS, ids=["three", "stack", "near-1", "near-2"])
def test_cylinder_stacks_with_duplicate_rows_keep_momentum_and_energy(spec):
    """The raw explicit pair (``passes=1`` both ways) poses each node-on-node row twice;
    the LCP layer's merged solve must answer it. (The default drops those rows.)"""
    built, res = _run(spec)
    assert res.stats["fallbacks"] >= 1             # the merged solve answered a step
    assert _momentum_kept(built, res) <= 1e-10
    assert res.energy_drift.max() <= 1e-3
    assert res.stats["max_residual"] <= 1e-8


def test_duplicate_rows_are_grouped_and_distinct_rows_are_not():
    from skfem_contact.lcp.dispatch import duplicate_groups
    rng = np.random.default_rng(0)
    D = rng.standard_normal((4, 6))
    D = np.vstack([D, D[1] * (1 + 1e-13)])          # row 4 repeats row 1 to round-off
    M = D @ D.T
    q = rng.standard_normal(4)
    q = np.append(q, q[1])
    assert list(duplicate_groups(M, q)) == [0, 1, 2, 3, 1]
    q[4] += 1e-6 * np.abs(q).max()                  # the same row with another gap: distinct
    assert list(duplicate_groups(M, q)) == [0, 1, 2, 3, 4]


def test_a_rigid_body_crushed_between_closing_planes_still_stops_with_a_clear_error():
    """Real infeasibility, far beyond the round-off, is not relaxed away."""
    from skfem_contact.model.meshes import bar
    block = sc.RigidBody(bar(0.1, 0.05, 4), density=1000.0)
    wall = sc.RigidPlane(point=(0.1 + 1e-4, 0.0), normal=(-1.0, 0.0))
    piston = sc.RigidPlane(point=(-1e-4, 0.0), normal=(1.0, 0.0), velocity=(1.0, 0.0))
    scene = sc.Scene([block], [sc.Contact(block, wall), sc.Contact(block, piston)])
    with pytest.raises(sc.SimulationError, match="infeasible") as err:
        sc.simulate(scene, dt=1e-5, t_end=1e-3)
    assert err.value.result is not None and err.value.result.penetration.max() <= 1e-12


@pytest.mark.parametrize("rtol", [-1.0, 0.0, 1.0, float("nan"), "1e-10"])
def test_duplicate_groups_refuses_a_bad_rtol(rtol):
    from skfem_contact.lcp.dispatch import duplicate_groups
    with pytest.raises(ValueError, match="rtol"):
        duplicate_groups(np.eye(2), np.zeros(2), rtol=rtol)
