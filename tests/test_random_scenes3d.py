"""Property-based suite in 3D (issue 15): random small 3D scenes keep every invariant.

Scenes (``tests/scene_strategies3d.py``): 1-3 bodies, boxes (hex or tet, 1-3
elements per side) and balls (``MeshTet.init_ball(1)``), elastic or
:class:`RigidBody`, turned at random, with random velocities and spin vectors, body
forces and gravity, against each other (the default two-pass contact, one pass, or
the explicit pair), a ``RigidPlane``, a ``RigidSphere`` outside or as a container,
some moving; 10-25 steps at CFL 0.25-1 and speeds 10^-3.5 to 10^-2 of the wave speed.

The properties and their bounds are those of ``tests/test_random_scenes.py`` (the
same helpers, imported from there), each its own test:

* **every skip is safe**: the broad phase (``search="broad"`` against ``"all"``), the
  rotation switch (``rotation="auto"`` against ``True``), the LCP skip and the impulse
  skip (against the test hooks ``NoLcpSkip``, ``NoImpulseSkip``): the same motion to
  ``SAME = 1e-9`` (:func:`test_random_scenes.skip_differences`);
* **linear momentum** without obstacles or loads to ``1e-10`` of ``sum m |v|max``;
* **angular momentum** (``Result.angular_momentum``, about the origin) without obstacles
  or loads, every body with a rotating frame: ``|L(t) - L(0)| <= dt v_max I + 1e-10
  L_scale`` (the levers of ``t_i`` held over the step);
* **energy**: ``E(t) <= E(0) + 1e-3 E_scale``;
* **penetration**, measured from the deformed node positions (a check point inside the
  deformed convex target, or the obstacle) and the library's own, ``<= 1e-9 h + 2e-2
  v_max dt``;
* **no NaN** on harsher scenes (CFL up to 4, speeds up to 5e-2 c).

Profiles, as in ``test_random_scenes`` (``SKFEM_CONTACT_PROFILE``, derandomized):
``ci`` 10 examples per test (90 in all), ``long`` 120 per test (1080);
``SKFEM_CONTACT_EXAMPLES=N`` sets N per test::

    SKFEM_CONTACT_PROFILE=long OMP_NUM_THREADS=1 python -m pytest -q tests/test_random_scenes3d.py
"""
import os

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from skfem_contact.dynamics.system import body_fields
from skfem_contact.model.facets import Surface

from scene_strategies3d import BodySpec3, ObstacleSpec3, SceneSpec3, build, scenes3
from test_random_scenes import (MOMENTUM, NoImpulseSkip, NoLcpSkip, assert_broad_phase_is_safe,
                                assert_energy_never_rises, assert_finite,
                                assert_penetration_is_bounded, assert_rotation_switch_is_safe,
                                assert_skip_is_safe, contact_impulses, pen_bound, run, v_max)

_PER_TEST = {"ci": 10, "long": 120}
_PROFILE = os.environ.get("SKFEM_CONTACT_PROFILE", "ci")
if _PROFILE not in _PER_TEST:
    raise ValueError(f"SKFEM_CONTACT_PROFILE must be one of {sorted(_PER_TEST)}, got {_PROFILE!r}")
PROFILE = settings(
    max_examples=int(os.environ.get("SKFEM_CONTACT_EXAMPLES", _PER_TEST[_PROFILE])),
    derandomize=True, database=None, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much])


# ------------------------------------------------------------------ geometry
def _faces(body, pos):
    """The deformed boundary of ``body`` as triangles: corners (3, t) and outward unit
    normals (3, t), for node positions ``pos`` (3, n) (quads as their four-triangle fan)."""
    surface = Surface(body.mesh, body.mesh.boundary_facets())
    x = surface.placed(pos)
    A, B, C = (x[:, surface.tri[k]] for k in range(3))
    n = np.cross(B - A, C - A, axis=0)
    return A, n / np.linalg.norm(n, axis=0)


def _depth_in_convex(P, A, n):
    """Depth of points ``P`` (3, m) inside the convex polyhedron of faces ``(A, n)``; <= 0 outside."""
    return np.min(np.einsum("kf,kmf->mf", n, A[:, None, :] - P[:, :, None]), axis=1)


def _depth_in_obstacle(P, desc, t):
    x = P - (desc["velocity"] * t)[:, None]
    if desc["kind"] == "plane":
        return desc["normal"] @ (desc["point"][:, None] - x)
    r = np.linalg.norm(x - desc["center"][:, None], axis=0)
    return desc["radius"] - r if desc["kind"] == "sphere" else r - desc["radius"]


def geometric_penetration(r):
    """Largest depth of a check point of any contact (both passes) inside its target over
    the run, m, from the deformed node positions; the bodies are convex as meshed."""
    scene, system = r.built.scene, r.system
    desc = {id(o): d for o, d in r.built.obstacles}
    worst = 0.0
    for s in r.states:
        pos = [b.mesh.p + body_fields(system, i, s)[0] for i, b in enumerate(scene.bodies)]
        for c in scene.contacts:
            pairs = [(c.a, c.b, c.check_vertices)]
            if c.reverse is not None:
                pairs.append((c.b, c.a, c.reverse.check_vertices))
            for a, b, verts in pairs:
                P = pos[scene.index(a)][:, verts]
                if c.elastic_target:
                    depth = _depth_in_convex(P, *_faces(b, pos[scene.index(b)]))
                else:
                    depth = _depth_in_obstacle(P, desc[id(b)], s.t)
                worst = max(worst, float(depth.max(initial=0.0)))
    return worst


def _masses(r):
    return np.array([b.mass_total for b in r.built.scene.bodies])


# ------------------------------------------------------------------ skips
@PROFILE
@given(scenes3(kind="any"))
def test_3d_broad_phase_is_safe(spec):
    assert_broad_phase_is_safe(build(spec))


@PROFILE
@given(scenes3(kind="any", isolated=True))
def test_3d_rotation_switch_is_safe(spec):
    """In 3D the switch leaves rotation out only of a body that no contact reaches, with
    no spin and no load with a moment (``Scene.rotation_reason``: no 3D mirror argument
    yet), so every scene here has such a body besides the others."""
    assert_rotation_switch_is_safe(build(spec), build(spec, rotation=True))


@pytest.mark.parametrize("hook", [NoLcpSkip, NoImpulseSkip], ids=["lcp", "impulse"])
@PROFILE
@given(spec=scenes3(kind="any"))
def test_3d_lcp_and_impulse_skips_are_safe(hook, spec):
    assert_skip_is_safe(build(spec), hook)


# ------------------------------------------------------------------ invariants
@PROFILE
@given(scenes3(kind="free"))
def test_3d_linear_momentum_is_conserved(spec):
    r = run(build(spec))
    m, v = _masses(r), r.res.com_velocity
    p = np.einsum("b,tbk->tk", m, v)
    scale = float(m @ np.linalg.norm(v, axis=2).max(axis=0))
    assert np.abs(p - p[0]).max() <= MOMENTUM * scale, np.abs(p - p[0]).max() / scale


@PROFILE
@given(scenes3(kind="free"))
def test_3d_angular_momentum_drifts_at_most_first_order(spec):
    # every frame turns: the mean-axis deformation then carries no angular momentum
    r = run(build(spec, rotation=True))
    L = r.res.angular_momentum.sum(axis=1)
    m = _masses(r)
    scale = float((m * np.linalg.norm(r.res.com_position, axis=2).max(axis=0)
                   * np.linalg.norm(r.res.com_velocity, axis=2).max(axis=0)).sum())
    bound = r.built.dt * 2.0 * v_max(r) * contact_impulses(r).sum() + MOMENTUM * scale
    drift = np.linalg.norm(L - L[0], axis=1).max()
    assert drift <= bound, dict(drift=drift, bound=bound, ratio=drift / (bound or 1e-300))


@PROFILE
@given(scenes3(kind="any"))
def test_3d_energy_never_rises(spec):
    assert_energy_never_rises(run(build(spec)))


@PROFILE
@given(scenes3(kind="any"))
def test_3d_penetration_is_bounded(spec):
    r = run(build(spec))
    assert_penetration_is_bounded(r, geometric_penetration(r))


@PROFILE
@given(scenes3(kind="any", harsh=True))
def test_3d_no_nan(spec):
    assert_finite(run(build(spec)))


# ------------------------------------------------------------------ the measure itself
@pytest.mark.parametrize("target", ["plane", "box"])
def test_3d_the_penetration_measure_sees_a_body_pass_through(target):
    """The independent measure is not blind: a tet box falling through a plane, or into a
    turned hex box, run without its contacts, is found deep inside (and with them, not)."""
    falling = BodySpec3(shape="box", kind="tet", n=2, turn=(0.2, 0.1, 0.0), velocity=(0.0, 0.0, -1.0))
    if target == "plane":
        spec = SceneSpec3(bodies=(falling,), obstacles=(ObstacleSpec3(kind="plane", ahead=False),),
                          mach=1e-2, steps=60)
    else:
        spec = SceneSpec3(bodies=(BodySpec3(shape="box", turn=(0.0, 0.3, 0.0)), falling),
                          mach=1e-2, steps=60)
    held = run(build(spec))
    ghost = run(build(replace(spec, obstacles=()) if target == "plane" else
                      replace(spec, isolated=True)))
    ghost.built = held.built          # the ghost's motion, judged against the held scene's contacts
    assert held.res.stats["lcp_solves"] > 0
    assert geometric_penetration(held) <= pen_bound(held)
    assert geometric_penetration(ghost) > 100.0 * pen_bound(held)
