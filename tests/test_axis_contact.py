"""The symmetry axis of an axisymmetric body is not a contact surface (10^4 profile finding).

In the profile's scene (three balls on the axis falling together), the whole-boundary
contacts held the axis facets: a check point on the axis found a zero gap along r on
the other ball's axis facet, and two balls 2e-5 m apart pressed each other with 31 N,
which the broad phase, skipping the far pair, did not see (0.59 of the displacement
apart). The two falling balls of the first tests are guards (they do not touch on the
old code either); the profile's scene is the regression test.
"""
import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.model.meshes import half_disk

STEEL = sc.Material(E=1e7, nu=0.0, rho=1000.0)


def balls(gap=2e-5):
    R = 0.05
    lower = sc.ElasticBody(half_disk(R, R / 3, h_far=R / 3, kind="tri"), STEEL, model="axisymmetric")
    upper = sc.ElasticBody(half_disk(R, R / 4, h_far=R / 4, kind="tri",
                                     center=(0.0, 2 * R + gap)), STEEL,
                           model="axisymmetric")
    return lower, upper


def test_axis_facets_are_not_a_surface():
    lower, upper = balls()
    c = sc.Contact(lower, upper)                  # the whole boundaries
    for body, facets in ((lower, c.facets_a), (upper, c.facets_b)):
        r = body.mesh.p[0, body.mesh.facets[:, facets]]
        assert not np.any(np.all(np.abs(r) <= 1e-12, axis=0))    # no facet on r = 0
        assert facets.size > 0
    with pytest.raises(ValueError, match="surface_a: .* symmetry axis"):
        sc.Contact(lower, upper, surface_a="axis")


@pytest.mark.parametrize("search", ["broad", "all"])
def test_balls_falling_together_apart_do_not_press_each_other(search):
    lower, upper = balls()
    scene = sc.Scene([lower, upper], [sc.Contact(lower, upper)], gravity=(0.0, -9.81))
    dt = 2e-5
    res = sc.simulate(scene, dt=dt, t_end=10 * dt, search=search)
    assert np.abs(res.contact_force).max() == 0.0
    free = -9.81 * res.t[:, None]
    assert np.abs(res.com_velocity[:, :, 1] - free).max() <= 1e-12 * np.abs(free).max()


def test_the_profile_scene_broad_phase_equals_all():
    """The 10^4 profile's scene: a rigid ball, an elastic ball 2e-5 m above it and a
    small ball resting on that, falling together along the axis. The broad phase
    and ``search="all"`` differed by 0.59 of the displacement: "all" posed the axis
    facets' rows and found 31 N between the two lower balls."""
    from scene_strategies import BodySpec, SceneSpec, build
    from test_random_scenes import differences, run

    def ball(rigid, size, refine, gap):
        return BodySpec(shape="ball", rigid=rigid, size=size, aspect=1.0, refine=refine, corners=(),
                        angle=0.0, E=1e7, nu=0.0, rho=1000.0, lumped=False, gap=gap, lateral=0.0,
                        velocity=(0.0, 0.0), spin=0.0, body_force=None, traction=None, support=None,
                        rotation="auto")
    spec = SceneSpec(bodies=(ball(True, 1.0, 2, 0.0), ball(False, 1.0, 3, 1.0), ball(False, 0.5, 3, 0.0)),
                     obstacles=(), model="axisymmetric", direction=np.pi / 2, length=0.05, mach=0.01,
                     cfl=0.25, steps=15, gravity=(-1.0, 0.0), two_way=False, whole=True,
                     impact="redistribution", passes=1)
    built = build(spec)
    broad = run(built, search="broad", geometry_iterations=0, tol=1e-12)
    every = run(built, search="all", geometry_iterations=0, tol=1e-12)
    d = differences(broad, every)
    assert max(d["displacement"], d["velocity"]) <= 1e-9, d
    assert np.abs(every.res.contact_force[:, 0]).max() == 0.0      # the pair 2e-5 m apart
