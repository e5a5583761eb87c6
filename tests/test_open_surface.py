"""A check point behind a partial contact surface, deeper than it can have come through it.

Given as a partial boundary (``surface_b="left"``, or the facets facing the other
body), a target surface is open: a point can come behind it through the target's
facets that are not in it. Such a point gets no row (``linearize``'s ``depth``,
``Geometry.behind``, :class:`~skfem_contact.SurfaceWarning`); before, it was
pushed out through the target the wrong way, by work no force did.
"""
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import skfem_contact as sc
from skfem_contact.dynamics.simulate import _in_front
from skfem_contact.dynamics.system import System, linearize
from skfem_contact.meshes import bar

sys.path.insert(0, str(Path(__file__).parent))
from conftest import ENERGY_RISE                       # noqa: E402
from scene_strategies import BodySpec, ObstacleSpec, SceneSpec, build   # noqa: E402

STEEL = sc.Material(E=2e11, nu=0.0, rho=7850.0)


def two_blocks(surface_b="left"):
    a = sc.ElasticBody(bar(0.1, 0.05, 2, origin=(0.0, 0.025)), STEEL, model="plane_stress")
    b = sc.ElasticBody(bar(0.2, 0.1, 2, origin=(0.2, 0.0)), STEEL, model="plane_stress")
    c = sc.Contact(a, b, surface_a="right", surface_b=surface_b, passes=1)
    return sc.Scene([a, b], contacts=[c])


def rows_with_a_inside(scene, depth):
    """The rows with ``a`` moved 0.2 m along x: its right face 0.1 m behind ``b``'s left
    face, 0.025 m inside its top and bottom faces; then those the driver keeps at the
    step's start with ``depth`` (m; None: all, as at t = 0)."""
    system = System(scene)
    X = np.array([body.com for body in scene.bodies])
    X[0, 0] += 0.2
    V = np.zeros(system.n_dofs)
    geom = linearize(system, X, np.zeros(2), V=V)
    if depth is None:
        return geom
    limit = np.array([depth])
    stepper = SimpleNamespace(system=system, open_targets=True)      # Stepper's two fields used
    return _in_front(stepper, geom, lambda: geom.gap(V),
                     _Fixed(limit))


class _Fixed:
    """A :class:`_Depth` of a given value (floor and value alike)."""

    def __init__(self, value):
        self.floor = value

    def __call__(self):
        return self.floor


def test_a_point_deeper_than_it_can_have_come_gets_no_row():
    scene = two_blocks()
    assert scene.contacts[0].open_target
    with pytest.warns(sc.SurfaceWarning, match="whole boundary"):
        geom = rows_with_a_inside(scene, depth=0.05)
    assert geom.size == 0 and geom.behind == scene.contacts[0].check_vertices.size


@pytest.mark.parametrize("depth", [None, 0.15])
def test_a_point_it_can_have_reached_keeps_its_row(depth):
    """Shallower than ``depth`` (or without one, as at t = 0), the row stands, with the
    overlap as its gap."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", sc.SurfaceWarning)
        geom = rows_with_a_inside(two_blocks(), depth)
    assert geom.behind == 0 and geom.size > 0
    assert np.allclose(geom.G0, 0.1, rtol=1e-12)


def test_inside_a_closed_surface_is_always_a_row():
    """Behind the whole boundary a point is inside the target: never left out."""
    scene = two_blocks(surface_b=None)
    assert not scene.contacts[0].open_target
    geom = rows_with_a_inside(scene, depth=0.01)
    assert geom.behind == 0 and np.allclose(geom.G0, 0.025, rtol=1e-12)


# The 10^4 profile's no-NaN scene: a block and a triangle on their facing surfaces in a
# container at CFL 4. The triangle turned 71 degrees, and the block's corner came 0.053 m
# (1.4 h) behind the triangle's listed surface through its other facets; the re-solve
# pushed it out with 1224 N, and the energy went from 0.81 J to 65.7 J in one step
# (the energy guard stopped the run).
TUMBLING = SceneSpec(
    bodies=(BodySpec(shape="block", size=1.5, aspect=0.25, nu=0.0, traction=("top", (0.0, 0.0))),
            BodySpec(shape="polygon", corners=(0.0, 2.1423376562536154, 4.27293730326718),
                     angle=1.75, nu=0.0, velocity=(1.0, 0.0))),
    obstacles=(ObstacleSpec(kind="container", normal=np.pi, gap=0.0, radius=1.0),),
    model="plane_stress", direction=0.0, length=0.05, mach=0.03162277660168379, cfl=4.0,
    steps=21, gravity=None, two_way=False, whole=False, impact="jumps", passes=1)


def run_leaving_points_behind(spec):
    """The run of ``spec``: it must warn that points were left out behind a surface, and
    its energy must never rise (it grew by a factor of 80 or 2000 in one step before)."""
    built = build(spec)
    with pytest.warns(sc.SurfaceWarning):
        res = sc.simulate(built.scene, dt=built.dt, t_end=built.steps * built.dt,
                          impact=built.impact)
    e = res.energy["total"]
    assert np.all(e <= e[0] * (1.0 + ENERGY_RISE))
    assert res.info["behind_rows"] >= 1
    assert np.all(np.isfinite(res.com_velocity))


def test_a_tumbling_pair_on_partial_surfaces_gains_no_energy():
    run_leaving_points_behind(TUMBLING)


# A second 10^4-profile scene: a triangle slides over a block supported in y on its left
# face (free to slide along x), pushed back by a heavier triangle. A corner of the first
# triangle came 0.055 m (2.2 h) behind the block's facing surface; the depth then held
# the broad phase's deformation bound, and the block's 5 cm slide (its "deformation": a
# supported body has no floating frame) let the corner keep its row: pushed out with
# 1731 J in one step.
SLIDING = SceneSpec(
    bodies=(BodySpec(shape="polygon", corners=(0.0, 2.1785422008739848, 4.2797199474689585),
                     angle=1.0, nu=0.0, velocity=(1.0, 0.0), body_force=(0.0, 0.0)),
            BodySpec(shape="block", aspect=0.25, nu=0.0, traction=("top", (0.0, 0.0)),
                     support=("left", "y")),
            BodySpec(shape="polygon", corners=(0.0, 2.0943951023931953, 4.1887902047863905),
                     nu=0.0, rho=3162.2776601683795, traction=("surface", (-1.0, 0.0)))),
    obstacles=(), model="plane_stress", direction=0.0, length=0.05, mach=0.03162277660168379,
    cfl=1.0, steps=25, gravity=(0.0, 0.0), two_way=False, whole=False, impact="jumps", passes=1)


def test_the_depth_is_the_travel_not_the_accumulated_deformation():
    run_leaving_points_behind(SLIDING)


def _disks_on_half_surfaces():
    """Two disks meeting off-centre, one spinning, each checked on its facing half only."""
    from skfem import MeshTri
    mat = sc.Material(E=1e7, nu=0.3, rho=1000.0)
    m = MeshTri.init_circle(3).scaled(0.05)
    a = sc.ElasticBody(m.translated((-0.0505, 0.02)), mat, model="plane_stress",
                       velocity=(1.0, 0.0), angular_velocity=20.0)
    b = sc.ElasticBody(m.translated((0.0505, 0.0)), mat, model="plane_stress")

    def half(body, sign):
        f = body.mesh.boundary_facets()
        mid = body.mesh.p[:, body.mesh.facets[:, f]].mean(axis=1)
        return f[sign * (mid[0] - body.com[0]) > 0]
    c = sc.Contact(a, b, surface_a=half(a, 1), surface_b=half(b, -1))
    return sc.Scene([a, b], contacts=[c]), 2e-5, 4e-3


@pytest.mark.parametrize("scene_of", ["bars", "disks"])
def test_the_rule_changes_nothing_where_no_point_is_behind(scene_of, monkeypatch):
    """Open surfaces where no point comes from behind: the run with the rule switched off
    (every row kept) is the run with it, bit for bit."""
    from skfem_contact.apps.paper import bar_scene, cfl_dt
    from skfem_contact.dynamics import simulate as driver
    scene, dt, t_end = (bar_scene(8), cfl_dt(8), 80 * cfl_dt(8)) if scene_of == "bars" \
        else _disks_on_half_surfaces()
    assert all(c.open_target for c in scene.contacts)
    runs = []
    for rule in (True, False):
        if not rule:
            monkeypatch.setattr(driver, "_in_front", lambda stepper, rows, gap, depth, **kw: rows)
        runs.append(sc.simulate(scene, dt=dt, t_end=t_end))
    on, off = runs
    assert on.info["behind_rows"] == 0 and on.contact_force.max() > 0.0
    for name in ("contact_force", "impulse", "com_velocity", "angular_velocity"):
        assert np.array_equal(getattr(on, name), getattr(off, name)), name
