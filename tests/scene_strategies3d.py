"""Random small 3D scenes for ``tests/test_random_scenes3d.py``: specs, strategies, builder.

The 3D counterpart of ``scene_strategies`` (same conventions, same
:class:`~scene_strategies.Built`): a scene is drawn as a frozen dataclass of plain
numbers whose ``repr`` is valid Python, so a falsifying example can be pasted into
:func:`build`. Every quantity is dimensionless but the materials and the length:

* lengths in units of ``SceneSpec3.length`` (m);
* speeds in units of ``v_ref = mach * c`` (``c`` the fastest P-wave speed of the
  deformable bodies, m/s), spins in units of ``v_ref / (size * length)``;
* gaps in units of ``v_ref * dt``; ``dt = cfl * h / c`` (``h`` the shortest element
  edge of a deformable body);
* accelerations (gravity, body force per mass) in units of ``v_ref / (steps * dt)``.

Bodies: boxes (``MeshHex`` or ``MeshTet`` on a tensor grid, 1-3 elements per side,
coarse on purpose) and balls (``MeshTet.init_ball(1)``, 25 nodes), elastic or
:class:`~skfem_contact.RigidBody`, turned at random, with random velocities and spin
vectors. Obstacles: ``RigidPlane``, ``RigidSphere`` outside, or inside as a container,
some moving. The scene's frame is turned at random too (``SceneSpec3.turn``): the
bodies are placed one after the other along its third axis ``d``, each beyond a plane
normal to ``d`` that bounds the bodies before it (no overlap at t = 0), obstacles
beyond them the same way.
"""
import warnings
from dataclasses import dataclass, replace

import numpy as np
import skfem
from hypothesis import strategies as st

import skfem_contact as sc
from skfem_contact.dynamics.impact import IMPACT_LAWS
from skfem_contact.dynamics.rotation import expm_so3

from scene_strategies import Built, _impact_law, _material, _unit


@dataclass(frozen=True)
class BodySpec3:
    shape: str                  # "box" or "ball"
    kind: str = "hex"           # box: "hex" or "tet"
    rigid: bool = False
    size: float = 1.0           # half the box's x side, or the ball's radius, units of length
    aspect: tuple = (1.0, 1.0)  # box: y and z sides over the x side
    n: int = 2                  # box: elements along x (y, z in proportion, at least 1)
    turn: tuple = (0.0, 0.0, 0.0)   # rotation vector of the mesh in the scene frame, rad
    E: float = 1e7              # Pa
    nu: float = 0.3
    rho: float = 1000.0         # kg/m^3
    lumped: bool = False
    gap: float = 0.0            # to the bodies before it along d, units v_ref dt
    lateral: tuple = (0.0, 0.0)     # offset across d, units of length, of its lowest point
                                    # along d from the highest point of the bodies before it
    velocity: tuple = (0.0, 0.0, 0.0)   # along e1, e2, d (the scene frame), units v_ref
    spin: tuple = (0.0, 0.0, 0.0)       # scene frame, units v_ref / (size * length)
    body_force: tuple = None    # per mass, scene frame, units a_ref
    rotation: object = "auto"


@dataclass(frozen=True)
class ObstacleSpec3:
    kind: str                   # "plane", "sphere", "container"
    ahead: bool = True          # ahead of the bodies along d (normal -d), or behind (+d)
    tilt: tuple = (0.0, 0.0)    # the normal turned about e1 and e2, rad
    gap: float = 0.0            # units v_ref dt
    radius: float = 1.0         # sphere radius, units of length
    velocity: tuple = (0.0, 0.0, 0.0)   # scene frame, units v_ref


@dataclass(frozen=True)
class SceneSpec3:
    bodies: tuple
    obstacles: tuple = ()
    turn: tuple = (0.0, 0.0, 0.0)   # rotation vector of the scene frame (e1, e2, d), rad
    length: float = 0.05        # m
    mach: float = 1e-3          # v_ref / c
    cfl: float = 1.0
    steps: int = 20
    gravity: tuple = None       # scene frame, units a_ref
    pairing: str = "default"    # elastic pairs: "default" Contact(a, b) (two passes onto an
                                # elastic b), "one" (passes=1), "pair" (passes=1 both ways)
    impact: str = "jumps"
    isolated: bool = False      # the last body has no contact (the one body whose rotation
                                # the switch leaves out in 3D: there is no 3D mirror argument)


# ---------------------------------------------------------------- meshes
def _mesh(b, L):
    """The body's mesh centred at the origin of the scene frame, turned by ``b.turn``."""
    R = b.size * L
    if b.shape == "ball":
        m = skfem.MeshTet.init_ball(b.n)
        p, t = R * m.p, m.t
        cls = skfem.MeshTet
    else:
        sides = 2.0 * R * np.array([1.0, *b.aspect])
        counts = [max(1, int(round(b.n * s / sides[0]))) for s in sides]
        cls = skfem.MeshHex if b.kind == "hex" else skfem.MeshTet
        m = cls.init_tensor(*(np.linspace(-0.5 * s, 0.5 * s, k + 1) for s, k in zip(sides, counts)))
        p, t = m.p, m.t
    return cls(expm_so3(np.asarray(b.turn, float)) @ p, t)


def _p_wave(b):
    lam, mu = sc.Material(E=b.E, nu=b.nu, rho=b.rho).lame_3d
    return float(np.sqrt((lam + 2 * mu) / b.rho))


def _h(mesh):
    """Shortest element edge of a 3D mesh, m."""
    t = mesh.t
    k = t.shape[0]
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
    e = np.hstack([mesh.p[:, t[i]] - mesh.p[:, t[j]] for i, j in pairs])
    return float(np.sqrt((e**2).sum(axis=0)).min())


def frame(spec):
    """(3, 3): the scene frame's axes ``e1, e2, d`` as columns (global components)."""
    return expm_so3(np.asarray(spec.turn, float))


# ---------------------------------------------------------------- builder
def build(spec, rotation=None, closing=True):
    """The :class:`~scene_strategies.Built` scene of ``spec``; ``rotation`` overrides every
    body's switch; ``closing=False`` leaves the obstacles' speeds uncapped."""
    L, F = spec.length, frame(spec)
    d = F[:, 2]
    meshes = [_mesh(b, L) for b in spec.bodies]
    meshes = [type(m)(F @ m.p, m.t) for m in meshes]
    deform = [b for b in spec.bodies if not b.rigid]
    if deform:
        c = max(_p_wave(b) for b in deform)
        h_dt = min(_h(m) for m, b in zip(meshes, spec.bodies) if not b.rigid)
    else:                        # rigid bodies only: a nominal speed and step
        c, h_dt = 100.0, 0.2 * L * min(b.size for b in spec.bodies)
    dt = spec.cfl * h_dt / c
    v_ref = spec.mach * c
    a_ref = v_ref / (spec.steps * dt)

    def vec(u, unit=1.0):
        return tuple(float(x) for x in F @ (np.asarray(u, float) * unit))
    front, top, placed = None, None, []
    for m, b in zip(meshes, spec.bodies):
        proj = d @ m.p
        offset = np.zeros(3)
        if front is not None:
            # lowest point under the top one (lateral 0: their extreme points meet)
            low = m.p[:, np.argmin(proj)]
            across = (top - low) - d * (d @ (top - low))
            offset = (front + b.gap * v_ref * dt - proj.min()) * d + across \
                + L * (b.lateral[0] * F[:, 0] + b.lateral[1] * F[:, 1])
        m = type(m)(m.p + offset[:, None], m.t)
        proj = d @ m.p
        if front is None or proj.max() > front:
            front, top = float(proj.max()), m.p[:, np.argmax(proj)]
        placed.append(m)
    bodies = []
    for m, b in zip(placed, spec.bodies):
        kw = dict(velocity=vec(b.velocity, v_ref), angular_velocity=vec(b.spin, v_ref / (b.size * L)),
                  rotation=b.rotation if rotation is None else rotation)
        if b.rigid:
            bodies.append(sc.RigidBody(m, density=b.rho, **kw))
            continue
        if b.body_force is not None:
            kw["body_force"] = vec(b.body_force, b.rho * a_ref)
        with warnings.catch_warnings():
            # nu = 0.45 on linear elements locks (too stiff): still a valid scene here
            warnings.simplefilter("ignore", sc.LockingWarning)
            bodies.append(sc.ElasticBody(m, sc.Material(E=b.E, nu=b.nu, rho=b.rho),
                                         mass="lumped" if b.lumped else "consistent", **kw))
    contacts = []
    reach = bodies[:-1] if spec.isolated else bodies
    for i in range(len(reach)):
        for j in range(i + 1, len(reach)):
            a, t = bodies[i], bodies[j]
            if spec.pairing == "default":
                contacts.append(sc.Contact(a, t))
            else:
                contacts.append(sc.Contact(a, t, passes=1))
                if spec.pairing == "pair":
                    contacts.append(sc.Contact(t, a, passes=1))
    allp = np.hstack([m.p for m in placed])
    cap = _closing_cap(spec, placed, v_ref * spec.steps * dt) if closing else 1.0
    obstacles = []
    for o in spec.obstacles:
        obs, desc = _obstacle(o, spec, allp, v_ref * dt, vec(o.velocity, v_ref * cap))
        obstacles.append((obs, desc))
        contacts += [sc.Contact(b, obs) for b in reach]
    gravity = None if spec.gravity is None else vec(spec.gravity, a_ref)
    scene = sc.Scene(bodies, contacts, gravity=gravity)
    h = min(_h(m) for m in placed)
    return Built(scene, dt, spec.steps, h, v_ref, obstacles, spec, impact=_impact_law(spec.impact, scene))


#: as in ``scene_strategies.CLOSING``: moving obstacles close in on the bodies between
#: them by at most this fraction of the smallest body's extent over a run
CLOSING = 0.1


def _closing_cap(spec, placed, reach):
    speeds = [float(np.linalg.norm(o.velocity)) for o in spec.obstacles]
    if len(spec.obstacles) < 2 or not any(speeds):
        return 1.0
    extent = min(float(np.ptp(m.p, axis=1).min()) for m in placed)
    return min(1.0, CLOSING * extent / (max(speeds) * reach))


def _obstacle(o, spec, allp, gap_unit, velocity):
    """The obstacle and its description (for the independent penetration measure)."""
    F = frame(spec)
    n = expm_so3(o.tilt[0] * F[:, 0] + o.tilt[1] * F[:, 1]) @ (-F[:, 2] if o.ahead else F[:, 2])
    vel = np.array(velocity)
    gap = o.gap * gap_unit
    # the obstacle on the side -n of every node: n . x >= n . point + gap
    point = n * (float((n @ allp).min()) - gap)
    if o.kind == "plane":
        return sc.RigidPlane(point=tuple(point), normal=tuple(n), velocity=tuple(vel)), \
            dict(kind="plane", point=point, normal=n, velocity=vel)
    if o.kind == "sphere":
        R = o.radius * spec.length
        centre = point - R * n
        return sc.RigidSphere(center=tuple(centre), radius=R, velocity=tuple(vel)), \
            dict(kind="sphere", center=centre, radius=R, velocity=vel)
    if o.kind == "container":
        centre = allp.mean(axis=1)
        R = float(np.linalg.norm(allp - centre[:, None], axis=0).max()) + gap
        return sc.RigidSphere(center=tuple(centre), radius=R, inside=True, velocity=tuple(vel)), \
            dict(kind="container", center=centre, radius=R, velocity=vel)
    raise ValueError(o.kind)


# ---------------------------------------------------------------- strategies
def _vector(draw, lo=-1.0, hi=1.0):
    return tuple(_unit(draw, lo, hi) for _ in range(3))


@st.composite
def body3(draw, collinear=False, free=False):
    """A 3D body. ``collinear``: a hex box or a ball unturned, on the line d, moving along it
    (the scene its own mirror image about d). ``free``: no loads."""
    shape = draw(st.sampled_from(["box", "box", "ball"]))
    rigid = draw(st.booleans()) if draw(st.integers(0, 2)) == 0 else False
    kw = dict(shape=shape, rigid=rigid, size=_unit(draw, 0.5, 1.5), **_material(draw, rigid),
              lumped=draw(st.booleans()))
    if shape == "box":
        kw.update(kind="hex" if collinear else draw(st.sampled_from(["hex", "tet"])),
                  n=draw(st.integers(1, 3)),
                  aspect=(1.0, 1.0) if collinear else (draw(st.sampled_from([0.5, 1.0])),
                                                      draw(st.sampled_from([0.5, 1.0]))))
    else:
        kw.update(kind="tet", n=1)
    if collinear:
        kw["velocity"] = (0.0, 0.0, _unit(draw))
    else:
        kw.update(turn=_vector(draw, -np.pi, np.pi), velocity=_vector(draw),
                  lateral=draw(st.sampled_from([(0.0, 0.0), (_unit(draw, -0.5, 0.5), _unit(draw, -0.5, 0.5))])),
                  spin=draw(st.sampled_from([(0.0, 0.0, 0.0), _vector(draw)])))
    kw["gap"] = _unit(draw, 0.0, 4.0) * draw(st.sampled_from([0.0, 1.0]))
    if not free and not rigid and draw(st.integers(0, 3)) == 0:
        kw["body_force"] = (0.0, 0.0, _unit(draw)) if collinear else _vector(draw)
    return BodySpec3(**kw)


@st.composite
def obstacle3(draw, collinear=False):
    kind = "plane" if collinear else draw(st.sampled_from(["plane", "plane", "sphere", "container"]))
    moving = draw(st.integers(0, 3)) == 0
    vel = ((0.0, 0.0, _unit(draw)) if collinear else _vector(draw)) if moving else (0.0, 0.0, 0.0)
    return ObstacleSpec3(kind=kind, ahead=draw(st.booleans()),
                         tilt=(0.0, 0.0) if collinear else (_unit(draw, -0.6, 0.6), _unit(draw, -0.6, 0.6)),
                         gap=_unit(draw, 0.0, 4.0), radius=_unit(draw, 0.5, 3.0), velocity=vel)


@st.composite
def scenes3(draw, kind="any", n_bodies=(1, 3), obstacles=(0, 2), harsh=False, isolated=False):
    """3D scene specs. ``kind``: "plane" (general), "collinear" (bodies on the line d,
    moving along it), "free" (no obstacles or loads, at least two bodies approaching: the
    momentum tests) or "any". ``harsh``: CFL up to 4, speeds up to 5e-2 of the wave
    speed. ``isolated``: one body more, after the others, with no contact."""
    if kind == "any":
        kind = draw(st.sampled_from(["plane", "plane", "collinear"]))
    free, collinear = kind == "free", kind == "collinear"
    n = draw(st.integers(max(n_bodies[0], 2 if free else 1), n_bodies[1]))
    bodies = [draw(body3(collinear=collinear, free=free)) for _ in range(n)]
    if isolated:        # a body beyond the others along d that nothing touches
        bodies.append(replace(draw(body3(collinear=collinear, free=free)), gap=10.0))
    n_obs = 0 if free else max(draw(st.integers(obstacles[0], obstacles[1])), 1 if n == 1 else 0)
    obs = tuple(draw(obstacle3(collinear=collinear)) for _ in range(n_obs))
    # the end bodies approach what is beyond them along d: an obstacle there, else
    # each other (so that most scenes touch within their short runs)
    ahead, behind = any(o.ahead for o in obs), any(not o.ahead for o in obs)
    if n == 1:
        ends = [(0, 1.0 if ahead and not behind else -1.0 if behind and not ahead else None)]
    else:
        ends = [(0, -1.0 if behind else 1.0), (n - 1, 1.0 if ahead else -1.0)]
    for k, sign in ends:
        v = bodies[k].velocity
        sign = sign if sign is not None else (1.0 if v[2] >= 0.0 else -1.0)
        bodies[k] = replace(bodies[k], velocity=(v[0], v[1], sign * (abs(v[2]) + 0.3)))
    if len(obs) > 1 and any(b.rigid for b in bodies):
        # a rigid body crushed between closing obstacles is infeasible (scene_strategies)
        obs = tuple(replace(o, velocity=(0.0, 0.0, 0.0)) for o in obs)
    gravity = None
    if not free and draw(st.integers(0, 2)) == 0:
        gravity = (0.0, 0.0, _unit(draw)) if collinear else _vector(draw)
    return SceneSpec3(
        bodies=tuple(bodies), obstacles=obs, turn=_vector(draw, -np.pi, np.pi),
        length=0.05 * 10.0 ** _unit(draw, -1.0, 1.0),
        mach=10.0 ** (_unit(draw, -2.0, np.log10(5e-2)) if harsh else _unit(draw, -3.5, -2.0)),
        cfl=draw(st.sampled_from([1.0, 2.0, 4.0] if harsh else [0.25, 0.5, 1.0])),
        steps=draw(st.integers(10, 25)), gravity=gravity,
        pairing=draw(st.sampled_from(["default", "default", "one", "pair"])),
        impact=draw(st.sampled_from(IMPACT_LAWS)), isolated=isolated)
