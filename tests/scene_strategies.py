"""Random small scenes for ``tests/test_random_scenes.py``: specs, strategies, builder.

A scene is drawn as a :class:`SceneSpec`, a frozen dataclass of plain numbers
whose ``repr`` is valid Python: a falsifying example that hypothesis prints
can be pasted into a script and rebuilt with :func:`build` (see
``repro/`` in the worktree). Every quantity of a spec is dimensionless except
the materials and the length scale, so that a scene is scale-free:

* lengths of bodies in units of ``SceneSpec.length`` (m);
* speeds in units of ``v_ref = mach * c`` (``c`` the fastest P-wave speed of
  the deformable bodies, m/s);
* gaps in units of ``v_ref * dt``; ``dt = cfl * h / c`` (``h`` the shortest
  facet of a deformable body);
* accelerations (gravity, body force per mass, traction per mass and length)
  in units of ``v_ref / (steps * dt)``: each load changes a velocity by about
  ``v_ref`` over the run.

The impact law (``impact``) is drawn too: redistribution where the scene admits
it (:attr:`Built.impact`), so every property holds for both laws.

Bodies are placed one after the other along the scene's direction ``d``,
each beyond a line normal to ``d`` that bounds the bodies before it, so that
nothing overlaps at t = 0 (the library refuses overlap). Obstacles are placed
beyond the bodies the same way.
"""
from dataclasses import dataclass, replace

import numpy as np
from hypothesis import strategies as st
from scipy.spatial import Delaunay
from skfem import MeshTri

import skfem_contact as sc
from skfem_contact.dynamics.impact import IMPACT_LAWS, check_impact
from skfem_contact.dynamics.system import System
from skfem_contact.model.bodies import polygon_mesh
from skfem_contact.model.meshes import bar

from conftest import rotated

PLANE_MODELS = ("plane_stress", "plane_strain")


@dataclass(frozen=True)
class BodySpec:
    shape: str                  # "disk", "block", "polygon" (plane); "ball", "cylinder" (axisymmetric)
    rigid: bool = False
    size: float = 1.0           # radius or half-length, in units of SceneSpec.length
    aspect: float = 1.0         # block: height / length
    refine: int = 1             # disk: init_circle level; block: elements along x; ball: rings
    corners: tuple = ()         # polygon: corner angles (rad) on the circle of radius size
    angle: float = 0.0          # mesh orientation relative to d (rad)
    E: float = 1e7              # Pa
    nu: float = 0.3
    rho: float = 1000.0         # kg/m^3
    lumped: bool = False
    gap: float = 0.0            # surface gap to the bodies before it along d, units v_ref dt
    lateral: float = 0.0        # offset across d, units of SceneSpec.length
    velocity: tuple = (0.0, 0.0)    # along d and across d, units v_ref
    spin: float = 0.0           # units v_ref / (size * length)
    body_force: tuple = None    # per mass, along and across d, units a_ref
    traction: tuple = None      # (boundary, (along, across)), per mass and length, units a_ref
    support: tuple = None       # (boundary, components)
    rotation: object = "auto"


@dataclass(frozen=True)
class ObstacleSpec:
    kind: str                   # "plane", "disk", "curved", "container"
    normal: float = 0.0         # angle of the obstacle's outward normal relative to d (rad)
    gap: float = 0.0            # units v_ref dt
    radius: float = 1.0         # disk radius or curvature radius, units of SceneSpec.length
    velocity: tuple = (0.0, 0.0)    # along and across d, units v_ref


@dataclass(frozen=True)
class SceneSpec:
    bodies: tuple
    obstacles: tuple = ()
    model: str = "plane_strain"
    direction: float = 0.0      # angle of d (rad); axisymmetric: pi/2 (along z)
    length: float = 0.05        # m
    mach: float = 1e-3          # v_ref / c
    cfl: float = 1.0
    steps: int = 30
    gravity: tuple = None       # along and across d, units a_ref
    two_way: bool = True
    whole: bool = True          # contact surfaces: whole boundaries, or the facets facing the target
    impact: str = "jumps"       # the impact law asked for (Built.impact: the one that applies)
    passes: int = 1             # Contact(passes=) of the elastic-elastic contacts (with two_way,
                                # 1 is the explicit pair: each node-on-node row twice)


# ---------------------------------------------------------------- meshes
def _half_ball(radius, rings):
    """A MeshTri1 of the half disk ``r >= 0, r^2 + z^2 <= radius^2``; boundaries axis, surface."""
    pts = [(0.0, 0.0)]
    for k in range(1, rings + 1):
        a = np.linspace(-np.pi / 2, np.pi / 2, 2 * k + 1)
        rk = radius * k / rings
        pts += list(zip(rk * np.cos(a), rk * np.sin(a)))
    p = np.array(pts)
    p[np.abs(p[:, 0]) < 1e-12 * radius, 0] = 0.0
    tri = Delaunay(p).simplices
    u, w = p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]
    area = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    tri = tri[np.abs(area) > 1e-9 * radius**2]
    mesh = MeshTri(p.T, tri.T)
    return mesh.with_boundaries({"axis": lambda x: x[0] < 1e-9 * radius,
                                 "surface": lambda x: x[0] >= 1e-9 * radius})


def _mesh(b, L):
    """The body's mesh, centred near the origin, oriented by ``b.angle``; boundaries named."""
    R = b.size * L
    if b.shape == "disk":
        m = MeshTri.init_circle(b.refine).scaled(R)
        m = m.with_boundaries({"half": lambda x: x[1] > 0.0})
    elif b.shape == "block":
        ny = max(1, int(round(b.refine * b.aspect)))
        m = bar(2 * R, 2 * R * b.aspect, b.refine, ny, origin=(-R, -R * b.aspect))
    elif b.shape == "polygon":
        v = R * np.column_stack([np.cos(b.corners), np.sin(b.corners)])
        m = polygon_mesh(v)
    elif b.shape == "ball":
        return _half_ball(R, b.refine)
    elif b.shape == "cylinder":
        ny = max(1, int(round(b.refine * b.aspect)))
        return bar(R, 2 * R * b.aspect, b.refine, ny, origin=(0.0, -R * b.aspect))
    else:
        raise ValueError(b.shape)
    return rotated(m, b.angle)


# ---------------------------------------------------------------- builder
@dataclass
class Built:
    scene: sc.Scene
    dt: float
    steps: int
    h: float                    # shortest facet of all bodies, m
    v_ref: float                # m/s
    obstacles: list             # (obstacle, description dict) for the penetration check
    spec: SceneSpec
    impact: str = "jumps"       # spec.impact where the scene admits it, else "jumps"


def _p_wave(b, model):
    lam, mu = sc.Material(E=b.E, nu=b.nu, rho=b.rho).lame(model)
    return float(np.sqrt((lam + 2 * mu) / b.rho))


def _frame(spec):
    d = np.array([np.cos(spec.direction), np.sin(spec.direction)])
    return d, np.array([-d[1], d[0]])


def build(spec, rotation=None):
    """The :class:`Built` scene of ``spec``; ``rotation`` overrides every body's switch."""
    L, model = spec.length, spec.model
    d, e = _frame(spec)
    axi = model == "axisymmetric"
    meshes = [_mesh(b, L) for b in spec.bodies]
    if not axi:     # orient every mesh in the scene's frame
        meshes = [rotated(m, spec.direction) for m in meshes]
    deform = [b for b in spec.bodies if not b.rigid]
    h_el = [_h(m) for m, b in zip(meshes, spec.bodies) if not b.rigid]
    c = max((_p_wave(b, model) for b in deform), default=None)
    if c is None:                # rigid bodies only: a nominal speed and step
        c, h_dt = 100.0, 0.2 * L * min(b.size for b in spec.bodies)
    else:
        h_dt = min(h_el)
    dt = spec.cfl * h_dt / c
    v_ref = spec.mach * c
    a_ref = v_ref / (spec.steps * dt)
    vec = (lambda u: (0.0, float(u[0]))) if axi else (lambda u: tuple(u[0] * d + u[1] * e))
    # placement: each body beyond the line normal to d that bounds those before it
    front = None
    placed = []
    for m, b in zip(meshes, spec.bodies):
        proj = d @ m.p
        shift = 0.0 if front is None else front + b.gap * v_ref * dt - proj.min()
        offset = shift * d + (0.0 if axi else b.lateral * L) * e
        if axi:
            offset = np.array([0.0, shift])
        m = m.translated(tuple(offset))
        front = max(front if front is not None else -np.inf, float((d @ m.p).max()))
        placed.append(m)
    bodies = []
    for m, b in zip(placed, spec.bodies):
        kw = dict(model=model, velocity=vec(np.asarray(b.velocity) * v_ref),
                  angular_velocity=0.0 if axi else b.spin * v_ref / (b.size * L),
                  rotation=b.rotation if rotation is None else rotation)
        if not axi:
            kw["thickness"] = L
        if b.rigid:
            body = sc.RigidBody(m, density=b.rho, **kw)
        else:
            loads = {}
            if b.body_force is not None:
                loads["body_force"] = vec(np.asarray(b.body_force) * b.rho * a_ref)
            if b.traction is not None:
                name, t = b.traction
                loads["tractions"] = {name: vec(np.asarray(t) * b.rho * a_ref * b.size * L)}
            if b.support is not None:
                loads["supports"] = {b.support[0]: b.support[1]}
                kw["velocity"], kw["angular_velocity"] = (0.0, 0.0), 0.0
            body = sc.ElasticBody(m, sc.Material(E=b.E, nu=b.nu, rho=b.rho),
                                  mass="lumped" if b.lumped else "consistent", **kw, **loads)
        bodies.append(body)
    contacts = []
    for i in range(len(bodies)):
        for j in range(i + 1, len(bodies)):
            contacts.append(_contact(bodies[i], bodies[j], spec.whole, spec.passes))
            if spec.two_way:
                contacts.append(_contact(bodies[j], bodies[i], spec.whole, spec.passes))
    allp = np.hstack([m.p for m in placed])
    obstacles = []
    cap = _closing_cap(spec, placed, v_ref * spec.steps * dt)
    for o in spec.obstacles:
        obs, desc = _obstacle(o, spec, allp, v_ref, dt, vec, cap)
        obstacles.append((obs, desc))
        contacts += [sc.Contact(b, obs, surface_a=None if spec.whole or o.kind == "container"
                                else _facing(b, -desc_normal(desc, b))) for b in bodies]
    gravity = None if spec.gravity is None else vec(np.asarray(spec.gravity) * a_ref)
    scene = sc.Scene(bodies, contacts, gravity=gravity)
    return Built(scene, dt, spec.steps, min(_h(m) for m in placed), v_ref, obstacles, spec,
                 impact=_impact_law(spec.impact, scene))


#: How far moving obstacles may close in on the bodies between them over a run, as a
#: fraction of the smallest body's extent: the method is linear elasticity.
CLOSING = 0.1


def _closing_cap(spec, placed, reach):
    """The factor on the obstacles' speeds that keeps a body squeezed between two
    obstacles within small strain: their travel over the run (``reach`` per unit
    speed, m) at most :data:`CLOSING` of the smallest body's extent.

    Beyond it the scene leaves the method's premise, as a rigid body crushed between
    closing obstacles does (made stationary in :func:`scenes`): a container carried
    0.126 m in 15 steps squeezed a 0.075 m triangle against a fixed plane, and once
    the travel passed the triangle's size (strain near 1, penetration 2.8 h) the
    energy rose 1.3 times its scale in one step (10^4 profile; the energy guard
    stopped the run, as it should).
    """
    speeds = [float(np.hypot(*o.velocity)) for o in spec.obstacles]
    if len(spec.obstacles) < 2 or not any(speeds):
        return 1.0
    extent = min(float(np.ptp(m.p, axis=1).min()) for m in placed)
    travel = max(speeds) * reach
    return min(1.0, CLOSING * extent / travel)


def _impact_law(impact, scene):
    """``impact`` if the scene admits it (the library refuses redistribution up front
    where no node can be massless, or where too few nodes are left to carry the mass)."""
    if impact == "redistribution":
        try:
            check_impact(impact, scene)
            System(scene, impact=impact)
        except ValueError:
            return "jumps"
    return impact


def _facing(body, direction):
    """Boundary facets of ``body`` whose outward normal has a positive component along ``direction``."""
    from skfem_contact.model.contact import outward_normals
    f = body.mesh.boundary_facets()
    # strictly facing: a side facet whose normal is round-off along direction does not count
    return f[direction @ outward_normals(body.mesh, f) > 1e-6 * np.linalg.norm(direction)]


def _contact(a, b, whole, passes=1):
    if whole:
        return sc.Contact(a, b, passes=passes)
    d = b.com - a.com
    return sc.Contact(a, b, surface_a=_facing(a, d), surface_b=_facing(b, -d), passes=passes)


def desc_normal(desc, body):
    """The outward normal of an obstacle near ``body`` (for the facing facets)."""
    if desc["kind"] == "plane":
        return desc["normal"]
    if desc["kind"] == "disk":
        d = body.com - desc["center"]
        return d / np.linalg.norm(d)
    x = body.com[:, None]
    g = -desc["grad"](x)[:, 0]
    return g / np.linalg.norm(g)


def _h(mesh):
    e = mesh.p[:, mesh.facets[0]] - mesh.p[:, mesh.facets[1]]
    return float(np.sqrt((e**2).sum(axis=0)).min())


def _obstacle(o, spec, allp, v_ref, dt, vec, cap=1.0):
    L = spec.length
    d, e = _frame(spec)
    if spec.model == "axisymmetric":
        n = np.array([0.0, 1.0 if np.cos(o.normal) >= 0 else -1.0])
    else:
        n = np.cos(o.normal) * d + np.sin(o.normal) * e
    gap = o.gap * v_ref * dt
    vel = vec(np.asarray(o.velocity) * v_ref * cap)
    # the obstacle lies on the side -n of every node: n . x >= n . point + gap
    point = n * (float((n @ allp).min()) - gap)
    if o.kind == "plane":
        return sc.RigidPlane(point=tuple(point), normal=tuple(n), velocity=vel), \
            dict(kind="plane", point=point, normal=n, velocity=np.array(vel))
    if o.kind == "disk":
        R = o.radius * L
        center = point - R * n
        return sc.RigidDisk(center=tuple(center), radius=R, velocity=vel), \
            dict(kind="disk", center=center, radius=R, velocity=np.array(vel))
    if o.kind == "container":
        center = allp.mean(axis=1)
        R = float(np.linalg.norm(allp - center[:, None], axis=0).max()) + gap
        return sc.RigidDisk(center=tuple(center), radius=R, inside=True, velocity=vel), \
            dict(kind="container", center=center, radius=R, velocity=np.array(vel))
    if o.kind == "curved":
        # a hill below the plane: g = n.(point - x) - k/2 (t.(x - point))^2, k = 1/radius
        k, t = 1.0 / (o.radius * L), np.array([-n[1], n[0]])

        def g(x):
            r = x - point[:, None]
            return -(n @ r) - 0.5 * k * (t @ r) ** 2

        def grad(x):
            r = x - point[:, None]
            return -n[:, None] - k * (t @ r)[None, :] * t[:, None]
        return sc.ImplicitSurface(g, grad, velocity=vel), dict(kind="curved", g=g, grad=grad,
                                                              velocity=np.array(vel))
    raise ValueError(o.kind)


# ---------------------------------------------------------------- strategies
def _unit(draw, lo=-1.0, hi=1.0):
    # No subnormals: a speed of 1e-309 of the reference (an approach the LCP sees at
    # 2e-309) is below what relative tolerances can judge; the library's relative
    # design holds down to the smallest normal double, not past it.
    return draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False))


def _material(draw, rigid):
    E = 1e7 * 10.0 ** _unit(draw, -1.0, 1.0)
    rho = 1000.0 * 10.0 ** (_unit(draw, -2.0, 1.0) if rigid else _unit(draw, -0.5, 0.5))
    return dict(E=E, nu=draw(st.sampled_from([0.0, 0.25, 0.3, 0.45])), rho=rho)


@st.composite
def plane_body(draw, collinear=False, free=False):
    """A body of a plane scene. ``collinear``: symmetric about d, moving along d.
    ``free``: no loads and no supports."""
    shape = draw(st.sampled_from(["disk", "block", "polygon"]))
    rigid = draw(st.booleans()) if draw(st.integers(0, 2)) == 0 else False
    size = _unit(draw, 0.5, 1.5)
    kw = dict(shape=shape, rigid=rigid, size=size, **_material(draw, rigid),
              lumped=draw(st.booleans()))
    if shape == "disk":
        kw["refine"] = draw(st.integers(1, 2))
    elif shape == "block":
        kw.update(refine=draw(st.integers(1, 4)), aspect=draw(st.sampled_from([0.25, 0.5, 1.0])))
    else:
        n = draw(st.integers(3, 7))
        if collinear or draw(st.booleans()):
            kw["corners"] = tuple(float(x) for x in 2 * np.pi * np.arange(n) / n)
        else:
            a = sorted(draw(st.lists(st.floats(0.0, 2 * np.pi, exclude_max=True, allow_subnormal=False), min_size=n,
                                     max_size=n, unique=True)))
            a = np.array(a)
            gaps = np.diff(np.r_[a, a[0] + 2 * np.pi])
            if gaps.min() < 0.3 or gaps.max() > np.pi - 0.1:     # well-shaped, convex, not thin
                a = 2 * np.pi * np.arange(n) / n + 0.1 * np.sin(a)
            kw["corners"] = tuple(float(x) for x in a)
    if collinear:
        # a symmetry axis of the mesh along d
        kw["angle"] = draw(st.sampled_from([0.0, np.pi])) if shape != "polygon" else 0.0
        kw["velocity"] = (_unit(draw), 0.0)
        kw["lateral"] = 0.0
    else:
        kw["angle"] = _unit(draw, 0.0, np.pi)
        kw["velocity"] = (_unit(draw), _unit(draw, -0.5, 0.5))
        kw["lateral"] = draw(st.sampled_from([0.0, _unit(draw, -0.8, 0.8)]))
        kw["spin"] = draw(st.sampled_from([0.0, _unit(draw)]))
    kw["gap"] = _unit(draw, 0.0, 4.0) * draw(st.sampled_from([0.0, 1.0, 1.0, 1.0]))
    if not free and not rigid:
        if draw(st.integers(0, 3)) == 0:
            kw["body_force"] = (_unit(draw), 0.0 if collinear else _unit(draw))
        if draw(st.integers(0, 2)) == 0:
            name = {"disk": "half", "block": draw(st.sampled_from(["top", "right"])),
                    "polygon": "surface"}[shape]
            kw["traction"] = (name, (_unit(draw), 0.0 if collinear else _unit(draw)))
        if shape == "block" and draw(st.integers(0, 4)) == 0:
            kw["support"] = (draw(st.sampled_from(["left", "bottom"])),
                             draw(st.sampled_from(["xy", "y"])))
    return BodySpec(**kw)


@st.composite
def axi_body(draw, free=False):
    """A body of an axisymmetric scene: on the axis, moving along z."""
    shape = draw(st.sampled_from(["ball", "cylinder"]))
    rigid = draw(st.integers(0, 3)) == 0
    kw = dict(shape=shape, rigid=rigid, size=_unit(draw, 0.5, 1.5), **_material(draw, rigid),
              lumped=draw(st.booleans()), velocity=(_unit(draw), 0.0),
              gap=_unit(draw, 0.0, 4.0) * draw(st.sampled_from([0.0, 1.0, 1.0])))
    if shape == "ball":
        kw["refine"] = draw(st.integers(2, 3))
    else:
        kw.update(refine=draw(st.integers(1, 3)), aspect=draw(st.sampled_from([0.5, 1.0])))
    if not free and not rigid:
        if draw(st.integers(0, 3)) == 0:
            kw["body_force"] = (_unit(draw), 0.0)
        if shape == "cylinder" and draw(st.integers(0, 2)) == 0:
            name = draw(st.sampled_from(["top", "bottom"]))
            kw["traction"] = (name, (_unit(draw), 0.0))
        if shape == "cylinder" and draw(st.integers(0, 4)) == 0:
            kw["support"] = ("bottom", "z")
    return BodySpec(**kw)


@st.composite
def obstacle(draw, collinear=False, axi=False):
    kind = "plane" if (collinear or axi) else draw(st.sampled_from(["plane", "plane", "disk",
                                                                    "curved", "container"]))
    # the obstacle ahead of the bodies (normal -d) or behind them (normal +d)
    side = draw(st.sampled_from([0.0, np.pi]))
    tilt = 0.0 if (collinear or axi) else _unit(draw, -0.6, 0.6)
    moving = draw(st.integers(0, 3)) == 0
    vel = (_unit(draw), 0.0 if (collinear or axi) else _unit(draw)) if moving else (0.0, 0.0)
    return ObstacleSpec(kind=kind, normal=side + np.pi + tilt if side == 0.0 else tilt,
                        gap=_unit(draw, 0.0, 4.0), radius=_unit(draw, 0.5, 3.0), velocity=vel)


@st.composite
def scenes(draw, kind="any", n_bodies=(1, 4), obstacles=(0, 2), harsh=False):
    """Scene specs. ``kind``: "plane", "axisymmetric", "collinear" (bodies and loads
    symmetric about d, for the rotation switch), "free" (no obstacles, loads or
    supports: the momentum tests), "free_plane", or "any". ``harsh``: CFL up to 4
    and speeds up to 5e-2 of the wave speed."""
    if kind == "any":
        kind = draw(st.sampled_from(["plane", "plane", "collinear", "axisymmetric", "chain"]))
    if kind == "chain":
        return draw(chains())
    free = kind.startswith("free")
    if kind == "free":
        kind = draw(st.sampled_from(["free_plane", "free_plane", "free_axi"]))
    axi = kind in ("axisymmetric", "free_axi")
    collinear = kind == "collinear"
    n = draw(st.integers(max(n_bodies[0], 2 if free else 1), n_bodies[1]))
    if axi:
        bodies = [draw(axi_body(free=free)) for _ in range(n)]
    else:
        bodies = [draw(plane_body(collinear=collinear, free=free)) for _ in range(n)]
    if free:
        # supports are not free; at least two bodies approach each other
        bodies[0] = replace(bodies[0], velocity=(abs(bodies[0].velocity[0]) + 0.1, bodies[0].velocity[1]))
        bodies[-1] = replace(bodies[-1], velocity=(-abs(bodies[-1].velocity[0]) - 0.1, bodies[-1].velocity[1]))
    n_obs = 0 if free else draw(st.integers(obstacles[0], obstacles[1]))
    if n == 1 and not free:
        n_obs = max(n_obs, 1)
    obs = tuple(draw(obstacle(collinear=collinear, axi=axi)) for _ in range(n_obs))
    if any(b.support is not None for b in bodies) or (len(obs) > 1 and any(b.rigid for b in bodies)):
        # a rigid obstacle driven into a supported body is an infeasible scene, and so
        # is a rigid body crushed between two obstacles that close in (the library stops
        # with an LCPError: tests/test_roundoff_jams.py)
        obs = tuple(replace(o, velocity=(0.0, 0.0)) for o in obs)
    gravity = None
    if not free and draw(st.integers(0, 2)) == 0:
        gravity = (_unit(draw), 0.0 if (collinear or axi) else _unit(draw))
    model = "axisymmetric" if axi else draw(st.sampled_from(PLANE_MODELS))
    return SceneSpec(
        bodies=tuple(bodies), obstacles=obs, model=model,
        direction=np.pi / 2 if axi else _unit(draw, -np.pi, np.pi),
        length=0.05 * 10.0 ** _unit(draw, -1.0, 1.0),
        mach=10.0 ** (_unit(draw, -2.0, np.log10(5e-2)) if harsh else _unit(draw, -3.5, -2.0)),
        cfl=draw(st.sampled_from([1.0, 2.0, 4.0] if harsh else [0.25, 0.5, 1.0])),
        steps=draw(st.integers(15, 40)), gravity=gravity, two_way=draw(st.booleans()),
        whole=draw(st.booleans()), impact=draw(st.sampled_from(IMPACT_LAWS)))


@st.composite
def chains(draw):
    """A moving body knocks a lighter one, at rest, into an obstacle close behind it
    (the scene of issue 17 item 3): bodies in a row along d, the obstacle ahead."""
    model = draw(st.sampled_from(PLANE_MODELS + ("axisymmetric",)))
    axi = model == "axisymmetric"
    hammer = draw(axi_body(free=True) if axi else plane_body(collinear=True, free=True))
    target = draw(axi_body(free=True) if axi else plane_body(collinear=True, free=True))
    hammer = replace(hammer, velocity=(_unit(draw, 0.3, 1.0), 0.0), gap=0.0)
    target = replace(target, rigid=draw(st.booleans()), rho=hammer.rho * 10.0 ** _unit(draw, -2.0, 0.0),
                     velocity=(0.0, 0.0), gap=_unit(draw, 0.0, 3.0))
    wall = ObstacleSpec(kind="plane", normal=np.pi, gap=_unit(draw, 0.0, 2.0))
    return SceneSpec(bodies=(hammer, target), obstacles=(wall,), model=model,
                     direction=np.pi / 2 if axi else _unit(draw, -np.pi, np.pi),
                     length=0.05 * 10.0 ** _unit(draw, -1.0, 1.0), mach=10.0 ** _unit(draw, -3.0, -2.0),
                     cfl=draw(st.sampled_from([0.25, 0.5, 1.0])), steps=draw(st.integers(15, 40)),
                     two_way=draw(st.booleans()), whole=draw(st.booleans()),
                     impact=draw(st.sampled_from(IMPACT_LAWS)))
