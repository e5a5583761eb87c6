"""Rigid obstacles as implicit surfaces ``g(x)`` with their gradient.

The paper's sign: ``g <= 0`` is admissible and ``g > 0`` penetrates the
obstacle. A check point ``a_j`` placed rigidly at ``t_i`` gives the row

    G_j = g(a_j)/|grad g| + grad g/|grad g| . du_j + (rate of the obstacle) tau,

so gaps stay in length units. An obstacle translates with a constant
``velocity`` or along a prescribed ``position(t)``; its motion enters as a
known gap rate. Obstacles are immutable: a run reads them at every step, and
an attribute changed mid-run (a plane's ``velocity``) moved it to
``point + v t`` at once, a jump in position with no warning.
"""
import numpy as np

from .bodies import _vector2
from .contact import Rows, _norms, _placed, rotation_of
from .frozen import Frozen


class _FrozenAfterInit(type):
    """Freezes an obstacle once its (outermost) ``__init__`` has returned."""

    def __call__(cls, *args, **kwargs):
        obj = super().__call__(*args, **kwargs)
        obj._freeze()
        return obj


#: The sub-steps over which a prescribed motion's speed is sampled (:meth:`ImplicitSurface.speed_bound`).
SPEED_SAMPLES = 8


def _motion(velocity, position):
    """``(velocity, position)`` checked: a constant (2,) velocity, or a callable ``position(t)``."""
    if position is None:
        return _vector2("velocity", velocity), None
    if not callable(position):
        raise ValueError(f"position must be a callable of t (s) returning the obstacle's "
                         f"translation (2,) m, got {position!r}")
    if np.any(_vector2("velocity", velocity)):
        raise ValueError("velocity: give either a constant velocity or position=callable(t), "
                         "not both (the velocity of a prescribed motion is its derivative)")
    _vector2("position(0.0)", position(0.0))
    return np.zeros(2), position


class ImplicitSurface(Frozen, metaclass=_FrozenAfterInit):
    """A rigid obstacle ``{x : g(x) > 0}`` given by ``g`` and ``grad g``.

    Parameters
    ----------
    g : callable
        ``g(x)`` for points ``x`` of shape (2, n), returning (n,); positive inside
        the obstacle (penetration), m.
    grad : callable
        ``grad(x)`` returning (2, n).
    velocity : (2,) float
        Constant translation velocity of the obstacle, m/s: at time t the
        obstacle is moved by ``velocity * t``.
    name : str, optional
        What contact names and CSV columns call it (default "plane", "disk", "surface").
    position : callable, optional
        A prescribed translation instead: ``position(t)`` (t in s) returns the
        obstacle's displacement (2,), m, from where ``g`` puts it. Its velocity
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

    def __init__(self, g, grad, velocity=(0.0, 0.0), name=None, position=None):
        if not (callable(g) and callable(grad)):
            raise ValueError("g and grad must be callables of x with shape (2, n)")
        self.g, self.grad, self.name = g, grad, name
        self.velocity, self.position = _motion(velocity, position)

    def _frozen_message(self, name):
        return (f"{type(self).__name__} is immutable: {name} cannot change after construction "
                f"(a run reads the obstacle at every step, and a plane whose velocity changed "
                f"mid-run jumped to point + v t). Build a new obstacle, or prescribe its motion "
                f"with position=callable(t)")

    def offset(self, t):
        """The obstacle's translation at time ``t`` (s), (2,) m."""
        if self.position is None:
            return self.velocity * t
        return _vector2(f"position({t!r})", self.position(t))

    def step_velocity(self, t, dt=None):
        """The translation velocity over the step ``[t, t + dt]``, (2,) m/s.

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
        xs = x - self.offset(t)[:, None]
        grad = np.asarray(self.grad(xs), dtype=float)
        g = np.asarray(self.g(xs), dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            norm = np.linalg.norm(grad, axis=0)
            norm = np.where(norm > 0.0, norm, np.nan)
            return g / norm, -(grad / norm)

    def check_grad(self, x, length, rtol=1e-3):
        """Refuse a ``grad`` that is not the gradient of ``g`` at the points ``x`` (2, n).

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
        grad = np.asarray(self.grad(x), dtype=float).reshape(2, -1)
        with np.errstate(all="ignore"):
            g0 = np.asarray(self.g(x), dtype=float)
            diffs = np.zeros((3, 2, x.shape[1]))
            for k in range(2):
                e = np.zeros((2, 1))
                e[k] = h
                gp, gm = np.asarray(self.g(x + e), float), np.asarray(self.g(x - e), float)
                diffs[:, k] = [(gp - gm) / (2.0 * h), (gp - g0) / h, (g0 - gm) / h]
            scale = np.maximum(np.linalg.norm(diffs, axis=1), np.linalg.norm(grad, axis=0))
            err = np.linalg.norm(diffs - grad, axis=1) / scale
        checked = np.isfinite(err).any(axis=0)
        bad = np.flatnonzero(checked & ~(np.nan_to_num(err, nan=np.inf) <= rtol).any(axis=0))
        if bad.size:
            j = bad[0]
            raise ValueError(
                f"grad: it is not the gradient of g at check point {j}, x = "
                f"({x[0, j]:.6g}, {x[1, j]:.6g}) m: grad = ({grad[0, j]:.6g}, {grad[1, j]:.6g}), "
                f"central difference of g = ({diffs[0, 0, j]:.6g}, {diffs[0, 1, j]:.6g}) "
                f"(at {bad.size} of {x.shape[1]} check points). grad must be d g / d x, "
                f"pointing into the obstacle (where g > 0)")

    def rows(self, contact, pose_a, t=0.0, v=None, dt=None):
        """Gap rows of the check points of ``contact`` against this obstacle.

        ``v`` (2, n_vertices), the body-frame deformation, places the deformed
        check points; ``G0`` is then their gap. ``dt`` (s), the step the rows
        are for, gives a prescribed motion's rate (:meth:`step_velocity`).
        """
        body = contact.a
        x, lever = _placed(body, pose_a, contact.check_vertices, v)
        G0, n = self._at(x, t)
        m = G0.size
        n_body = n.T @ rotation_of(pose_a[1])
        entries = [(body, contact.check_vertices, -np.ones(m), n_body, lever.T)]
        v_obs = self.step_velocity(t, dt)
        return Rows(G0=G0, normal=n.T, entries=entries, check=np.arange(m),
                    rate=n.T @ v_obs, tangent_rate=np.column_stack([-n[1], n[0]]) @ v_obs)

    def __repr__(self):
        return f"{type(self).__name__}()"


class RigidPlane(ImplicitSurface):
    """A rigid half-plane; ``normal`` points out of the obstacle.

    ``velocity``, ``position`` and ``name`` are those of :class:`ImplicitSurface`:
    a constant velocity, m/s, or a prescribed translation ``position(t)``, m.

    Examples
    --------
    >>> plane = RigidPlane(point=(0.0, -5.0), normal=(0.0, 1.0))
    >>> float(plane.g(np.array([[0.0], [-5.5]]))[0])
    0.5
    """

    def __init__(self, point=(0.0, 0.0), normal=(0.0, 1.0), velocity=(0.0, 0.0), name=None,
                 position=None):
        self.point = _vector2("point", point)
        n = _vector2("normal", normal)
        if np.linalg.norm(n) == 0.0:
            raise ValueError("normal must be nonzero")
        self.normal = n / np.linalg.norm(n)
        super().__init__(lambda x: self.normal @ (self.point[:, None] - x),
                         lambda x: -np.repeat(self.normal[:, None], x.shape[1], axis=1),
                         velocity, name, position)

    def _at(self, x, t):
        # closed form: the generic path evaluates g and grad through lambdas
        xs = x - self.offset(t)[:, None]
        n = np.repeat(self.normal[:, None], x.shape[1], axis=1)
        return self.normal @ (self.point[:, None] - xs), n

    def __repr__(self):
        return f"RigidPlane(point={tuple(self.point)}, normal={tuple(self.normal)})"


class RigidDisk(ImplicitSurface):
    """A rigid disk; the body stays outside it, or inside it with ``inside=True``.

    ``velocity``, ``position`` and ``name`` are those of :class:`ImplicitSurface`.

    Examples
    --------
    >>> disk = RigidDisk(center=(0.0, 0.0), radius=1.0)
    >>> float(disk.g(np.array([[0.5], [0.0]]))[0])
    0.5
    """

    def __init__(self, center=(0.0, 0.0), radius=1.0, inside=False, velocity=(0.0, 0.0), name=None,
                 position=None):
        self.center = _vector2("center", center)
        self.radius = float(radius)
        if not np.isfinite(self.radius) or self.radius <= 0.0:
            raise ValueError(f"radius must be a finite number > 0, got {radius!r}")
        self.inside = bool(inside)
        sign = -1.0 if inside else 1.0

        def g(x):
            return sign * (self.radius - np.linalg.norm(x - self.center[:, None], axis=0))

        def grad(x):
            d = x - self.center[:, None]
            r = np.linalg.norm(d, axis=0)
            # at the centre the gap is the radius in every direction: take x, not 0/0
            # (a check point there gave NaN rows; property suite)
            d = np.where(r > 0.0, d, np.array([[1.0], [0.0]]))
            return -sign * d / np.where(r > 0.0, r, 1.0)

        super().__init__(g, grad, velocity, name, position)
        self._sign = sign

    def _at(self, x, t):
        # g and grad in one pass (the generic path placed the points and took their
        # distance to the centre twice, through the lambdas); the same operations
        xs = x - self.offset(t)[:, None]
        d = xs - self.center[:, None]
        r = _norms(d)
        g = self._sign * (self.radius - r)
        d = np.where(r > 0.0, d, np.array([[1.0], [0.0]]))
        grad = -self._sign * d / np.where(r > 0.0, r, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            norm = _norms(grad)
            norm = np.where(norm > 0.0, norm, np.nan)
            return g / norm, -(grad / norm)

    def __repr__(self):
        return f"RigidDisk(center={tuple(self.center)}, radius={self.radius}, inside={self.inside})"
