"""The rotation of a 3D floating frame: a step on SO(3) that keeps energy and momentum.

A free body's frame turns by ``R_{n+1} = R_n Q(Theta)``, ``Theta`` the step's
rotation vector in the body frame at ``t_n`` and ``Q`` Cayley's map
(:data:`INCREMENT`, chosen over the exponential map by measurement). Euler's
equations with the body-frame inertia tensor ``J``
(constant: the body frame is the one the mean-axis rows fix) are stepped as

    Pi_n = J Omega_n,    Pi_{n+1} = Q^T (Pi_n + dt N),
    Theta = dt/2 (Omega_n + Omega_{n+1}),

with ``N`` the step's mean torque about the centre of mass in the body frame
at ``t_n``, N m. It is the trapezoidal rule of the translations and of the 2D
frame (``Theta = dt Omega_n + dt^2/2 J^{-1} N`` where ``Q`` commutes, as in
the plane), and:

- the spatial angular momentum ``R J Omega`` changes by exactly ``dt R_n N``;
- the kinetic energy ``Omega . J Omega / 2`` changes by exactly ``N . Theta``,
  the work the step counts (``FG @ U3``): since ``Q Theta = Theta``,
  ``Theta . Q^T x = Theta . x`` for any ``x``, so ``(Pi_{n+1} - Pi_n) . Theta
  = dt N . Theta``, and ``(Pi_{n+1} - Pi_n) . (Omega_n + Omega_{n+1}) / 2`` is
  the change of the energy.

Both hold for any ``Q`` that keeps its own axis (the exponential map or
Cayley's); they only need the implicit equation for ``Theta`` solved to
round-off, which :func:`rotation_increment` does. Euler angles are never used:
the frame is a rotation matrix, brought back onto SO(3) each step.
"""
import numpy as np

#: Iterations of :func:`rotation_increment` before it gives up.
MAX_ITERATIONS = 50


def hat(w):
    """The (3, 3) cross-product matrix of ``w``: ``hat(w) @ x = w x x``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def expm_so3(theta):
    """The rotation matrix of rotation vector ``theta`` (rad), Rodrigues' formula.

    Near zero the coefficients are their Taylor series, so that a tiny
    rotation keeps full relative accuracy.
    """
    theta = np.asarray(theta, dtype=float)
    a2 = float(theta @ theta)
    W = hat(theta)
    if a2 < 1e-8:
        s = 1.0 - a2 / 6.0 + a2 * a2 / 120.0           # sin a / a
        c = 0.5 - a2 / 24.0 + a2 * a2 / 720.0          # (1 - cos a) / a^2
    else:
        a = np.sqrt(a2)
        s, c = np.sin(a) / a, (1.0 - np.cos(a)) / a2
    return np.eye(3) + s * W + c * (W @ W)


def cayley_so3(theta):
    """Cayley's rotation of ``theta``: angle ``2 atan(|theta| / 2)`` about ``theta``'s axis."""
    W = hat(np.asarray(theta, dtype=float))
    return np.eye(3) + 4.0 / (4.0 + float(theta @ theta)) * (W + 0.5 * (W @ W))


#: The map from a step's rotation vector to its rotation, chosen by measurement: both
#: keep energy and angular momentum to round-off, but the flip period of a box spun near
#: its intermediate axis (tests/test_solid3d.py, |Omega| dt = 0.04, ten flips) came out
#: 1.7e-5 short with Cayley's map and 1.5e-4 short with the exponential map, both
#: second order in dt (4x less at dt / 2). Cayley's angle, 2 atan(|Theta| / 2), takes
#: back part of the trapezoidal rule's phase lag; and it needs no trigonometry.
INCREMENT = cayley_so3


def project(R):
    """``R`` brought back onto SO(3): one Newton step of the polar decomposition.

    A product of rotations drifts off SO(3) by round-off, ``|R^T R - I| ~ 1e-16``
    per step; one step ``R (3 I - R^T R) / 2`` takes it back to round-off.
    """
    return 0.5 * R @ (3.0 * np.eye(3) - R.T @ R)


def turned(R, theta):
    """The frame ``R`` turned by the step's body-frame rotation vector ``theta``: ``R Q(theta)``."""
    return project(R @ INCREMENT(theta))


def rotation_increment(J, Jinv, omega, torque, dt, increment=None):
    """``Theta``, the step's rotation vector in the body frame at ``t_n``, rad.

    Solves ``Theta = dt/2 J^{-1} (Pi + Q(Theta)^T (Pi + dt N))``, ``Pi = J omega``,
    by Newton's method on the linearised ``Q^T a ~ a + a x Theta`` (its error is
    second order in ``Theta``: each iteration gains that factor), to round-off.

    Parameters
    ----------
    J, Jinv : (3, 3) kg m^2 and its inverse, the body-frame inertia tensor.
    omega : (3,) rad/s, the body-frame angular velocity at ``t_n`` (after any jump).
    torque : (3,) N m, the step's mean torque about the COM, body frame at ``t_n``.
    dt : float, s.
    increment : callable, optional
        ``Q(Theta)``; default :data:`INCREMENT`.

    Raises
    ------
    ValueError
        If the iteration does not converge (a step far too long for the spin,
        ``|Theta|`` of order one or more).
    """
    Q = INCREMENT if increment is None else increment
    Pi = J @ omega
    a = Pi + dt * torque
    theta = dt * omega + 0.5 * dt**2 * (Jinv @ torque)     # the commuting (plane) answer
    step_matrix = np.eye(3) - 0.5 * dt * (Jinv @ hat(a))
    last = np.inf
    for _ in range(MAX_ITERATIONS):
        residual = theta - 0.5 * dt * (Jinv @ (Pi + Q(theta).T @ a))
        theta = theta - np.linalg.solve(step_matrix, residual)
        change, size = np.abs(residual).max(), np.abs(theta).max()
        # converged, or stalled at round-off (a change that no longer shrinks)
        if change <= 1e-15 * size or (change >= last and change <= 1e-12 * size):
            return theta
        last = change
    raise ValueError(f"dt: the rotation step did not converge (|Theta| = "
                     f"{np.linalg.norm(theta):.3g} rad per step): take a shorter step")
