"""Rigid obstacles as implicit surfaces ``g(x)`` with their gradient.

The paper's sign: ``g <= 0`` is admissible and ``g > 0`` penetrates the
obstacle. A check point ``a_j`` placed rigidly at ``t_i`` gives the row

    G_j = g(a_j)/|grad g| + grad g/|grad g| . du_j + (rate of the obstacle) tau,

so gaps stay in length units. An obstacle translates with a constant
``velocity`` or along a prescribed ``position(t)``; its motion enters as a
known gap rate. Points, normals and velocities have two components in 2D and
three in 3D: a plane's ``point``, a sphere's ``center`` or a velocity fixes the
obstacle's dimension, and a contact with a body of the other one is refused. Obstacles are immutable: a run reads them at every step, and
an attribute changed mid-run (a plane's ``velocity``) moved it to
``point + v t`` at once, a jump in position with no warning.
"""
import numpy as np

from .contact import Rows, _norms, _placed, rotation_of
from .frozen import Frozen
from .models import finite_vector


class _FrozenAfterInit(type):
    """Freezes an obstacle once its (outermost) ``__init__`` has returned."""

    def __call__(cls, *args, **kwargs):
        obj = super().__call__(*args, **kwargs)
        obj._freeze()
        return obj


#: The sub-steps over which a prescribed motion's speed is sampled (:meth:`ImplicitSurface.speed_bound`).
SPEED_SAMPLES = 8


def _point(name, value, dim=None):
    """``value`` as a finite point or vector of two (2D) or three (3D) numbers; ``dim``
    (2 or 3), when known, is the only length accepted."""
    if dim is None:
        dim = 3 if np.size(value) == 3 else 2
    return finite_vector(name, value, dim)


def _motion(velocity, position, dim=None):
    """``(velocity, position, dim)`` checked: a constant velocity of ``dim`` components
    (None: 2 or 3, as given), or a callable ``position(t)``; ``dim`` as fixed by them
    (None if nothing does: an obstacle at rest whose ``g`` takes either)."""
    if position is None:
        if velocity is None:
            return np.zeros(2 if dim is None else dim), None, dim
        v = _point("velocity", velocity, dim)
        return v, None, v.size
    if not callable(position):
        raise ValueError(f"position must be a callable of t (s) returning the obstacle's "
                         f"translation (2,) or (3,) m, got {position!r}")
    if velocity is not None and np.any(_point("velocity", velocity, dim)):
        raise ValueError("velocity: give either a constant velocity or position=callable(t), "
                         "not both (the velocity of a prescribed motion is its derivative)")
    p0 = _point("position(0.0)", position(0.0), dim)
    return np.zeros(p0.size), position, p0.size


class ImplicitSurface(Frozen, metaclass=_FrozenAfterInit):
    """A rigid obstacle ``{x : g(x) > 0}`` given by ``g`` and ``grad g``.

    Parameters
    ----------
    g : callable
        ``g(x)`` for points ``x`` of shape (d, n), d = 2 or 3, returning (n,);
        positive inside the obstacle (penetration), m.
    grad : callable
        ``grad(x)`` returning (d, n).
    velocity : (d,) float, optional
        Constant translation velocity of the obstacle, m/s: at time t the
        obstacle is moved by ``velocity * t``. Default: at rest.
    name : str, optional
        What contact names and CSV columns call it (default "plane", "disk", "surface").
    position : callable, optional
        A prescribed translation instead: ``position(t)`` (t in s) returns the
        obstacle's displacement (d,), m, from where ``g`` puts it. Its velocity
        is not asked for: over a step ``[t, t + dt]`` the gap rate is the
        central difference about the step's midpoint,
        ``(position(t + dt) - position(t)) / dt``, which puts the obstacle
        exactly at ``position(t + dt)`` at the step's end, where the force LCP
        closes the gaps.

    Notes
    -----
    An obstacle is immutable: setting an attribute after construction raises
    ``AttributeError`` (build a new one, or prescribe the motion).

    Examples
    --------
    >>> import numpy as np
    >>> wall = ImplicitSurface(lambda x: x[0] - 1.0, lambda x: np.vstack([np.ones(x.shape[1]),
    ...                        np.zeros(x.shape[1])]))
    >>> float(wall.g(np.array([[0.5], [0.0]]))[0])
    -0.5

    A wall that oscillates by 1 mm at 50 Hz:

    >>> shaker = ImplicitSurface(wall.g, wall.grad,
    ...                          position=lambda t: (1e-3 * np.sin(2 * np.pi * 50 * t), 0.0))
    >>> float(shaker.g(np.array([[0.5], [0.0]]) - shaker.offset(0.005)[:, None])[0])
    -0.501
    """

    def __init__(self, g, grad, velocity=None, name=None, position=None, dim=None):
        if not (callable(g) and callable(grad)):
            raise ValueError("g and grad must be callables of x with shape (d, n), d = 2 or 3")
        self.g, self.grad, self.name = g, grad, name
        #: 2 or 3 where a velocity, a motion or the shape fixes it; None: at rest, any
        self.velocity, self.position, self.dim = _motion(velocity, position, dim)

    def _frozen_message(self, name):
        return (f"{type(self).__name__} is immutable: {name} cannot change after construction "
                f"(a run reads the obstacle at every step, and a plane whose velocity changed "
                f"mid-run jumped to point + v t). Build a new obstacle, or prescribe its motion "
                f"with position=callable(t)")

    def offset(self, t):
        """The obstacle's translation at time ``t`` (s), (d,) m."""
        if self.position is None:
            return self.velocity * t
        return _point(f"position({t!r})", self.position(t), self.dim)

    def _shifted(self, x, t):
        """Points ``x`` (d, n) in the obstacle's own coordinates at time ``t``."""
        if self.dim is None:        # at rest, of either dimension: no translation
            return x
        return x - self.offset(t)[:, None]

    def step_velocity(self, t, dt=None):
        """The translation velocity over the step ``[t, t + dt]``, (d,) m/s.

        The constant ``velocity``, or the central difference of ``position``
        about the step's midpoint (exact for the gap at the step's end).
        """
        if self.position is None:
            return self.velocity
        if dt is None:
            raise ValueError("dt: a prescribed position needs the step size for its rate")
        return (self.offset(t + dt) - self.offset(t)) / dt

    def speed_bound(self, t, dt):
        """A bound on the obstacle's speed over ``[t, t + dt]``, m/s, for the broad phase.

        Exact for a constant velocity. For a prescribed position, the largest
        secant speed over :data:`SPEED_SAMPLES` sub-steps, doubled: it bounds
        the speed of a motion whose speed changes by less than itself within
        ``dt / 8``; whatever it misses, the driver's end-of-step check finds
        (a contact skipped that the step's end state violates is added and the
        step done again).
        """
        if self.position is None:
            return float(np.linalg.norm(self.velocity))
        d = np.array([self.offset(t + k * dt / SPEED_SAMPLES) for k in range(SPEED_SAMPLES + 1)])
        return 2.0 * float(np.linalg.norm(np.diff(d, axis=0), axis=1).max()) * SPEED_SAMPLES / dt

    def _at(self, x, t):
        """``(G0, n)``: normalised gap and outward unit normal at points ``x``, time ``t``.

        Non-finite values (a NaN ``g``, a zero or NaN ``grad``) are passed on:
        the stepper stops on them, naming the contact and the check point.
        """
        xs = self._shifted(x, t)
        grad = np.asarray(self.grad(xs), dtype=float)
        g = np.asarray(self.g(xs), dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            norm = np.linalg.norm(grad, axis=0)
            norm = np.where(norm > 0.0, norm, np.nan)
            return g / norm, -(grad / norm)

    def check_grad(self, x, length, rtol=1e-3):
        """Refuse a ``grad`` that is not the gradient of ``g`` at the points ``x`` (d, n).

        ``grad`` gives every normal and scales every gap (``g / |grad g|``): one
        of the wrong sign pulls bodies into the obstacle and the run blows up
        while every value stays finite. It is compared with differences of
        ``g`` over ``1e-6 length`` (``length``: the body's size, m): a point
        passes if the central, forward or backward difference (the last two
        for a kink of ``g``) agrees to ``rtol`` relative; a point where ``g``
        is not finite is left to the stepper's NaN check.

        Raises
        ------
        ValueError
            Naming ``grad``, the point and both values.
        """
        x = np.asarray(x, dtype=float)
        h = 1e-6 * length
        d = x.shape[0]
        grad = np.asarray(self.grad(x), dtype=float).reshape(d, -1)
        with np.errstate(all="ignore"):
            g0 = np.asarray(self.g(x), dtype=float)
            diffs = np.zeros((3, d, x.shape[1]))
            for k in range(d):
                e = np.zeros((d, 1))
                e[k] = h
                gp, gm = np.asarray(self.g(x + e), float), np.asarray(self.g(x - e), float)
                diffs[:, k] = [(gp - gm) / (2.0 * h), (gp - g0) / h, (g0 - gm) / h]
            scale = np.maximum(np.linalg.norm(diffs, axis=1), np.linalg.norm(grad, axis=0))
            err = np.linalg.norm(diffs - grad, axis=1) / scale
        checked = np.isfinite(err).any(axis=0)
        bad = np.flatnonzero(checked & ~(np.nan_to_num(err, nan=np.inf) <= rtol).any(axis=0))
        if bad.size:
            j = bad[0]
            def fmt(v):
                return "(" + ", ".join(f"{c:.6g}" for c in v) + ")"
            raise ValueError(
                f"grad: it is not the gradient of g at check point {j}, x = "
                f"{fmt(x[:, j])} m: grad = {fmt(grad[:, j])}, "
                f"central difference of g = {fmt(diffs[0, :, j])} "
                f"(at {bad.size} of {x.shape[1]} check points). grad must be d g / d x, "
                f"pointing into the obstacle (where g > 0)")

    def rows(self, contact, pose_a, t=0.0, v=None, dt=None):
        """Gap rows of the check points of ``contact`` against this obstacle.

        ``v`` (d, n_vertices), the body-frame deformation, places the deformed
        check points; ``G0`` is then their gap. ``dt`` (s), the step the rows
        are for, gives a prescribed motion's rate (:meth:`step_velocity`).
        """
        x, lever = _placed(contact.a, pose_a, contact.check_vertices, v)
        G0, n = self._at(x, t)
        return self._rows(contact, pose_a, lever, G0, n, t, dt)

    def _rows(self, contact, pose_a, lever, G0, n, t, dt, tangents=True):
        """:meth:`rows` from the placed check points' ``lever`` arms and their gaps ``G0`` and
        normals ``n`` (d, m) (:meth:`_at`, or :func:`disk_rows` for several disks at once);
        ``tangents`` False leaves the tangents' rate out (None: only friction reads it)."""
        m = G0.size
        n_body = n.T @ rotation_of(pose_a[1])
        entries = [(contact.a, contact.check_vertices, np.full(m, -1.0), n_body, lever.T)]
        if self.dim is None:        # at rest
            return Rows(G0=G0, normal=n.T, entries=entries, check=np.arange(m))
        v_obs = self.step_velocity(t, dt)
        # the tangent's rate is the 2D friction's (3D contact is frictionless)
        slide = None
        if n.shape[0] == 2 and tangents:
            # the tangents (-n_y, n_x) as np.column_stack lays them out, without its cost
            along = np.empty((m, 2))
            along[:, 0], along[:, 1] = -n[1], n[0]
            slide = along @ v_obs
        rows = Rows(G0=G0, normal=n.T, entries=entries, check=np.arange(m),
                    rate=n.T @ v_obs, tangent_rate=slide)
        if not tangents:
            rows.tangent_rate = None        # not computed: a read fails, it does not see zeros
        return rows

    def __repr__(self):
        return f"{type(self).__name__}()"


class RigidPlane(ImplicitSurface):
    """A rigid half-plane (2D) or half-space (3D); ``normal`` points out of the obstacle.

    ``point`` and ``normal`` have two components in 2D, three in 3D.
    ``velocity``, ``position`` and ``name`` are those of :class:`ImplicitSurface`:
    a constant velocity, m/s, or a prescribed translation ``position(t)``, m.

    Examples
    --------
    >>> plane = RigidPlane(point=(0.0, -5.0), normal=(0.0, 1.0))
    >>> float(plane.g(np.array([[0.0], [-5.5]]))[0])
    0.5
    >>> floor = RigidPlane(point=(0.0, 0.0, -1.0), normal=(0.0, 0.0, 1.0))
    >>> float(floor.g(np.array([[3.0], [2.0], [-1.25]]))[0])
    0.25
    """

    def __init__(self, point=(0.0, 0.0), normal=(0.0, 1.0), velocity=None, name=None,
                 position=None):
        self.point = _point("point", point)
        n = _point("normal", normal, self.point.size)
        if np.linalg.norm(n) == 0.0:
            raise ValueError("normal must be nonzero")
        self.normal = n / np.linalg.norm(n)
        super().__init__(lambda x: self.normal @ (self.point[:, None] - x),
                         lambda x: -np.repeat(self.normal[:, None], x.shape[1], axis=1),
                         velocity, name, position, dim=self.point.size)

    def _at(self, x, t):
        # closed form: the generic path evaluates g and grad through lambdas
        xs = x - self.offset(t)[:, None]
        n = np.repeat(self.normal[:, None], x.shape[1], axis=1)
        return self.normal @ (self.point[:, None] - xs), n

    def __repr__(self):
        return f"RigidPlane(point={tuple(self.point)}, normal={tuple(self.normal)})"


class RigidDisk(ImplicitSurface):
    """A rigid disk; the body stays outside it, or inside it with ``inside=True``.

    ``center`` has two components: the 3D ball is :class:`RigidSphere`.
    ``velocity``, ``position`` and ``name`` are those of :class:`ImplicitSurface`.

    Examples
    --------
    >>> disk = RigidDisk(center=(0.0, 0.0), radius=1.0)
    >>> float(disk.g(np.array([[0.5], [0.0]]))[0])
    0.5
    """

    #: the number of components of ``center``
    dims = 2

    def __init__(self, center=None, radius=1.0, inside=False, velocity=None, name=None,
                 position=None):
        d = self.dims
        center = np.zeros(d) if center is None else center
        if np.size(center) != d:
            other = {2: "RigidDisk", 3: "RigidSphere"}.get(np.size(center))
            hint = f"; a ball of {np.size(center)} components is a {other}" if other else ""
            raise ValueError(f"center must be {d} finite numbers for a {type(self).__name__}, "
                             f"got {center!r}{hint}")
        self.center = finite_vector("center", center, d)
        self.radius = float(radius)
        if not np.isfinite(self.radius) or self.radius <= 0.0:
            raise ValueError(f"radius must be a finite number > 0, got {radius!r}")
        self.inside = bool(inside)
        sign = -1.0 if inside else 1.0
        #: where the direction to the centre is undefined (a point on it): the first axis
        self._axis = np.eye(d)[:, :1]

        def g(x):
            return sign * (self.radius - np.linalg.norm(x - self.center[:, None], axis=0))

        def grad(x):
            d = x - self.center[:, None]
            r = np.linalg.norm(d, axis=0)
            # at the centre the gap is the radius in every direction: take x, not 0/0
            # (a check point there gave NaN rows; property suite)
            d = np.where(r > 0.0, d, self._axis)
            return -sign * d / np.where(r > 0.0, r, 1.0)

        super().__init__(g, grad, velocity, name, position, dim=d)
        self._sign = sign

    def _at(self, x, t):
        # g and grad in one pass (the generic path placed the points and took their
        # distance to the centre twice, through the lambdas); the same operations
        return _disk_at(x - self.offset(t)[:, None], self.center[:, None], self.radius,
                        self._sign, self._axis)

    def __repr__(self):
        return (f"{type(self).__name__}(center={tuple(self.center)}, radius={self.radius}, "
                f"inside={self.inside})")


class RigidSphere(RigidDisk):
    """A rigid ball in 3D; the body stays outside it, or inside it with ``inside=True``.

    :class:`RigidDisk` with a centre of three components: the same signed
    distance ``g = radius - |x - center|`` (``inside``: its negative).
    ``velocity``, ``position`` and ``name`` are those of :class:`ImplicitSurface`.

    Examples
    --------
    >>> ball = RigidSphere(center=(0.0, 0.0, 0.0), radius=1.0)
    >>> float(ball.g(np.array([[0.0], [0.6], [0.0]]))[0])
    0.4
    >>> bowl = RigidSphere(center=(0.0, 0.0, 0.0), radius=1.0, inside=True)
    >>> float(bowl.g(np.array([[0.0], [0.0], [-1.25]]))[0])
    0.25
    """

    dims = 3


class RigidCylinder(ImplicitSurface):
    """A rigid circular cylinder of infinite length in 3D; the body stays outside it, or
    inside it (a pipe) with ``inside=True``.

    Parameters
    ----------
    point : (3,) float
        A point on the cylinder's axis, m.
    axis : (3,) float
        The axis direction (any nonzero length; it is normalised).
    radius : float
        The radius, m, > 0.
    inside : bool
        True: the body is inside the cylinder and its wall holds it in.
    velocity, position, name
        Those of :class:`ImplicitSurface`: a constant velocity, m/s, or a
        prescribed translation ``position(t)``, m (the cylinder does not turn).

    Notes
    -----
    The gap is the signed distance to the curved wall,
    ``g = radius - |P (x - point)|`` with ``P = I - a a^T`` the projection across the
    axis ``a`` (``inside``: its negative), so every row is in length units. The
    cylinder has no ends: a body beyond where a real one would stop still meets
    the wall (cap it with a :class:`RigidPlane` if the ends matter). A cylinder is
    a 3D obstacle; in 2D its section is a :class:`RigidDisk`.

    Examples
    --------
    >>> roller = RigidCylinder(point=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0), radius=0.5)
    >>> float(roller.g(np.array([[0.3], [7.0], [0.0]]))[0])       # 0.2 into it, anywhere along y
    0.2
    >>> pipe = RigidCylinder(point=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 2.0), radius=1.0, inside=True)
    >>> float(pipe.g(np.array([[0.0], [1.25], [-3.0]]))[0])
    0.25
    """

    def __init__(self, point=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), radius=1.0, inside=False,
                 velocity=None, name=None, position=None):
        if np.size(point) != 3:
            hint = "; a 2D cylinder's section is a RigidDisk" if np.size(point) == 2 else ""
            raise ValueError(f"point must be three finite numbers for a RigidCylinder (a 3D "
                             f"obstacle), got {point!r}{hint}")
        self.point = finite_vector("point", point, 3)
        a = finite_vector("axis", axis, 3)
        length = np.linalg.norm(a)
        if not length > 0.0 or not np.all(np.isfinite(a / length)):
            raise ValueError(f"axis must be a nonzero direction, got {axis!r}")
        self.axis = a / length
        self.radius = float(radius)
        if not np.isfinite(self.radius) or self.radius <= 0.0:
            raise ValueError(f"radius must be a finite number > 0, got {radius!r}")
        self.inside = bool(inside)
        self._sign = -1.0 if inside else 1.0
        #: where the direction across the axis is undefined (a point on the axis): a fixed
        #: unit vector normal to the axis, as RigidDisk takes x at its centre
        e = np.eye(3)[np.argmin(np.abs(self.axis))]
        e = e - (e @ self.axis) * self.axis
        self._across = (e / np.linalg.norm(e))[:, None]
        super().__init__(lambda x: self._gap_grad(x)[0], lambda x: self._gap_grad(x)[1],
                         velocity, name, position, dim=3)

    def _gap_grad(self, x):
        """``(g, grad g)`` at points ``x`` (3, n) in the cylinder's own coordinates."""
        d = x - self.point[:, None]
        d = d - self.axis[:, None] * (self.axis @ d)          # the part across the axis
        r = _norms(d)
        g = self._sign * (self.radius - r)
        # on the axis the gap is the radius in every direction across it: pick one, not 0/0
        d = np.where(r > 0.0, d, self._across)
        return g, -self._sign * d / np.where(r > 0.0, r, 1.0)

    def _at(self, x, t):
        # g is a signed distance and |grad g| = 1: no normalisation (the generic path
        # would evaluate the projection twice through g and grad)
        g, grad = self._gap_grad(x - self.offset(t)[:, None])
        return g, -grad

    def __repr__(self):
        return (f"RigidCylinder(point={tuple(self.point)}, axis={tuple(self.axis)}, "
                f"radius={self.radius}, inside={self.inside})")


def _disk_at(xs, center, radius, sign, axis):
    """``(G0, n)`` of disks or balls at points ``xs`` (d, n) in the obstacles' frame (their
    translation taken off): :meth:`ImplicitSurface._at`'s operations on ``g = sign (radius
    - |x - center|)``, element by element, so that one disk or several at once (``center``
    (d, n), ``radius`` and ``sign`` (n,): a disk's per point) give the same bits."""
    d = xs - center
    r = _norms(d)
    g = sign * (radius - r)
    d = np.where(r > 0.0, d, axis)
    grad = -sign * d / np.where(r > 0.0, r, 1.0)
    # |grad| is 1 or NaN here: no division by zero to silence
    norm = _norms(grad)
    norm = np.where(norm > 0.0, norm, np.nan)
    return g / norm, -(grad / norm)


#: The obstacle classes whose gaps :func:`disk_rows` evaluates several at once (their own
#: subclasses may redefine ``_at``: they take the one-by-one path).
DISKS = (RigidDisk, RigidSphere)


def disk_shapes(obstacles):
    """``(center (d, n), radius (n,), sign (n,), velocity)`` of ``obstacles`` (of :data:`DISKS`
    types): what :func:`disk_gaps` reads of them, constant (obstacles are immutable);
    ``velocity`` (d, n) their constant velocities, None where one has a prescribed motion."""
    moving = all(o.position is None for o in obstacles)
    return (np.array([o.center for o in obstacles]).T, np.array([o.radius for o in obstacles]),
            np.array([o._sign for o in obstacles]),
            np.array([o.velocity for o in obstacles]).T if moving else None)


def _offsets(obstacles, velocity, t):
    """(d, n) the translations of ``obstacles`` at ``t``: each one's ``offset(t)``, from their
    constant velocities (d, n) at once where given (the same product, element by element)."""
    if velocity is not None:
        return velocity * t
    return np.array([o.offset(t) for o in obstacles]).T


def disk_gaps(obstacles, x, t, shapes=None):
    """``(G0, n)`` of each of ``obstacles`` (all of a :data:`DISKS` type and one dimension) at
    its own point ``x[:, j]`` (d, n), time ``t``: what ``obstacles[j]._at`` gives, in one pass.
    ``shapes``: :func:`disk_shapes` of ``obstacles``, if kept."""
    center, radius, sign, velocity = disk_shapes(obstacles) if shapes is None else shapes
    return _disk_at(x - _offsets(obstacles, velocity, t), center, radius, sign,
                    obstacles[0]._axis)


def disk_rows(items, t, dt=None, tangents=True, kept=None):
    """The rows of several contacts against disks (or balls) at once: ``items`` is a list of
    ``(contact, pose_a, v)`` whose ``contact.b`` are of a :data:`DISKS` type and one dimension.

    What ``contact.b.rows(contact, pose_a, t, v, dt)`` gives each, to the bit: the check
    points placed per contact, their gaps and normals in one pass (:func:`_disk_at` element
    by element), the rows per contact. A block on eight disks spent a third of its step
    in eight evaluations of a few points each. ``tangents`` False leaves the tangents'
    rate out (``tangent_rate`` None; a scene without friction never reads it). ``kept``, a
    dict the caller owns, keeps the disks' centres, radii and signs per check point for
    the next call on the same contacts (obstacles are immutable).
    """
    return [rows for rows, _ in disk_runs([[item] for item in items], t, dt, tangents, kept)]


def disk_runs(runs, t, dt=None, tangents=True, kept=None, key=None):
    """:func:`disk_rows` of ``runs``, lists of ``(contact, pose_a, v)`` of one body each (one
    pose, one ``v``): per run ``(rows, sizes)``, the rows of its contacts end to end as one
    :class:`Rows` of one entry, and each contact's number of rows.

    Each row is the bits its contact's own ``rows`` gives: the lever arms are turned
    contact by contact (a product's bits follow its length, through the BLAS kernel that
    takes it), the rest element by element or row by row. One :class:`Rows` per body, not
    per disk: the stacked ``D`` then costs one entry's layout and values, not eight.
    ``key``, with ``kept``: a value equal between two calls only on the same contacts in the
    same runs (their numbers in the scene, say); without, the contacts themselves name them.
    """
    if kept is not None and key is None:
        # the contacts and their disks (equal only to themselves) and the runs' lengths
        key = (tuple((c, c.b) for run in runs for c, _, _ in run), tuple(len(run) for run in runs))
    last = None if kept is None else kept.get("disks")
    if last is not None and last[0] == key:
        plan = last[1]
    else:
        plan = _disk_plan(runs)
        if kept is not None:
            kept["disks"] = (key, plan)
    levers, xs = [], []
    for run, (verts, bounds, _) in zip(runs, plan["runs"]):
        c, (X, theta), v = run[0]
        r = c.a.r0[:, verts] if v is None else c.a.r0[:, verts] + v[:, verts]
        R = rotation_of(theta)
        lever = R @ r if len(bounds) == 1 else \
            np.concatenate([R @ r[:, a:b] for a, b in bounds], axis=1)
        levers.append(lever)
        xs.append(X[:, None] + lever)
    obs = plan["obstacles"]
    center, radius, sign, velocity = plan["shapes"]
    off = velocity * t if velocity is not None else \
        np.repeat(np.array([o.offset(t) for o in obs]).T, plan["sizes"], axis=1)
    x = xs[0] if len(xs) == 1 else np.concatenate(xs, axis=1)
    G0, n = _disk_at(x - off, center, radius, sign, obs[0]._axis)
    out, j, c0 = [], 0, 0
    for run, lever, (verts, bounds, check) in zip(runs, levers, plan["runs"]):
        m = lever.shape[1]
        out.append((_run_rows(run, verts, bounds, lever, G0[j:j + m],
                              np.ascontiguousarray(n[:, j:j + m]), check, t, dt, tangents,
                              plan["still"][c0:c0 + len(run)]), [b - a for a, b in bounds]))
        j += m
        c0 += len(run)
    return out


def _disk_plan(runs):
    """What :func:`disk_runs` reads of its contacts, constant while they repeat: per run its
    check vertices end to end, each contact's ``(start, end)`` in them and the rows'
    ``check``; the obstacles, their rows per contact, and per row the disk's centre, radius
    and sign (obstacles are immutable)."""
    out, obs, sizes = [], [], []
    for run in runs:
        verts = [c.check_vertices for c, _, _ in run]
        ends = np.cumsum([0] + [v.size for v in verts])
        out.append((np.concatenate(verts), list(zip(ends[:-1].tolist(), ends[1:].tolist())),
                    np.concatenate([np.arange(v.size) for v in verts])))
        obs.extend(c.b for c, _, _ in run)
        sizes.extend(v.size for v in verts)
    center, radius, sign, velocity = disk_shapes(obs)
    # per row its disk's: the translations at t then come from one product, not a call per disk
    shapes = (np.repeat(center, sizes, axis=1), np.repeat(radius, sizes), np.repeat(sign, sizes),
              None if velocity is None else np.repeat(velocity, sizes, axis=1))
    still = [not o.velocity.any() and o.position is None for o in obs]
    return dict(runs=out, obstacles=obs, sizes=sizes, shapes=shapes, still=still)


def _run_rows(run, verts, bounds, lever, G0, n, check, t, dt, tangents, still):
    """The :class:`Rows` of one run of :func:`disk_runs` from its lever arms, gaps and normals
    (d, m): :meth:`ImplicitSurface._rows` of its contacts end to end, one entry."""
    c0, (_, theta), _ = run[0]
    m = G0.size
    entries = [(c0.a, verts, np.full(m, -1.0), n.T @ rotation_of(theta), lever.T)]
    rate, slide = np.zeros(m), None
    along = None
    if n.shape[0] == 2 and tangents:
        along = np.empty((m, 2))
        along[:, 0], along[:, 1] = -n[1], n[0]
        slide = np.zeros(m)
    finite = not np.isnan(n).any()      # NaN . 0 is NaN: such rows take the products
    for (c, _, _), (a, b), at_rest in zip(run, bounds, still):
        if at_rest and finite:      # n . 0: +0.0, as the product gives it
            continue
        # each contact's products on its own rows: a matrix-vector product's bits follow
        # its length, and a moving disk's rate is its own
        v_obs = c.b.step_velocity(t, dt)
        rate[a:b] = n.T[a:b] @ v_obs if len(bounds) > 1 else n.T @ v_obs
        if along is not None:
            slide[a:b] = along[a:b] @ v_obs
    rows = Rows(G0=G0, normal=n.T, entries=entries, check=check.copy(), rate=rate,
                tangent_rate=slide)
    if not tangents:
        rows.tangent_rate = None        # not computed: a read fails, it does not see zeros
    return rows
