"""The state a run starts from: the bodies' initial fields split by the mean-axis conditions.

A body's initial displacement ``u`` and velocity ``udot`` (nodal, global frame,
:class:`~skfem_contact.model.bodies.ElasticBody`) are split into the floating
frame's pose and velocity and a deformation that satisfies the mean-axis
conditions ``Phi^T M v = 0`` and ``Phi^T M vdot = 0`` (eqs 62-63), exactly and
not only to first order:

- translation: ``x_G = com + <u>`` and ``xdot_G = <udot>``, the mass-weighted
  means (``M`` the dynamics' own mass, that of the impact law);
- rotation (a body whose frame turns): with ``q = r0 + u - <u>`` the displaced
  nodes about the new centre of mass, the frame angle ``theta = atan2(B, A)``,
  ``A = sum_M r0 . q`` and ``B = sum_M r0 x q``, makes ``v = R(theta)^T q - r0``
  satisfy the rotational condition; the spin ``omega = sum_M r0 x R^T w /
  sum_M r0 . (r0 + v)`` (``w = udot - xdot_G``) makes ``vdot = R^T w - omega
  e_z x (r0 + v)`` satisfy it;
- a body without a frame (supported) keeps the fields as its deformation.

So ``x_G + R (r0 + v)`` and ``xdot_G + omega e_z x R (r0 + v) + R vdot``, the
nodal positions and velocities a run reports (``Result.fields``), are the given
fields to round-off. The uniform ``velocity`` and ``angular_velocity`` of a body
are added to the frame's velocities afterwards (:meth:`System.initial_velocities`).
"""
import numpy as np

from ..model.contact import rotation_matrix
from .checkpoint import _Hasher
from .step import State


def _dofs(body, nodal):
    """(2, n_nodes) nodal values as a vector on the body's free DOFs."""
    full = np.zeros(body.basis.N)
    full[body.node_dofs] = nodal
    return full[body.free_dofs]


def _nodal(body, free):
    """A vector on the free DOFs as (2, n_nodes) nodal values (zero at fixed DOFs)."""
    full = np.zeros(body.basis.N)
    full[body.free_dofs] = free
    return full[body.node_dofs]


def _turn(a):
    """``e_z x a`` for (2, n) vectors."""
    return np.array([-a[1], a[0]])


def split_fields(body, labels, M):
    """The initial fields of ``body`` as ``(x_G, theta, v, udot_G, vdot)``.

    Parameters
    ----------
    body : ElasticBody
    labels : tuple of str
        The body's rigid DOFs (``System.labels``).
    M : sparse matrix
        The mass on the free DOFs the dynamics uses (``System.body_M``), kg.

    Returns
    -------
    x_G : (2,) m, frame origin; theta : float, rad; v, vdot : (n_free,) m, m/s,
    deformation in the body frame; udot_G : (len(labels),) the frame's velocities
    (m/s, rad/s) from the field alone.
    """
    zero = np.zeros(body.node_dofs.shape)
    u = zero if body.initial_displacement is None else body.initial_displacement
    ud = zero if body.initial_velocity is None else body.initial_velocity
    trans = [k for k in labels if k in body.kinematics.translations]
    Pt = body.rigid_modes(trans)
    m0 = Pt.T @ (M @ Pt)

    def mean(field):
        """Mass-weighted translation of ``field`` along ``trans`` and the nodal field it is."""
        if not trans:
            return np.zeros(0), np.zeros(body.node_dofs.shape)
        c = np.linalg.solve(m0, Pt.T @ (M @ _dofs(body, field)))
        return c, _nodal(body, Pt @ c)

    r0 = body.r0
    c_u, shift = mean(u)
    c_d, moving = mean(ud)
    x_G = body.com.copy()
    for k, c in zip(trans, c_u):
        x_G[body.kinematics.axes[k]] += c
    q, w = r0 + u - shift, ud - moving
    theta, omega = 0.0, []
    if "theta" in labels:
        Mr = M @ _dofs(body, r0)                        # sum_M r0 . (), sum_M r0 x () below
        Mt = M @ _dofs(body, _turn(r0))
        theta = float(np.arctan2(Mt @ _dofs(body, q), Mr @ _dofs(body, q)))
    if body.kinematics.dim == 3:
        R, v, omega, wb = _split_3d(body, labels, M, q, w)
        return x_G, R, _dofs(body, v), np.concatenate([c_d, omega]), _dofs(body, wb)
    R = rotation_matrix(theta)
    v = R.T @ q - r0
    wb = R.T @ w
    if "theta" in labels:
        rel = r0 + v
        omega = [float(Mt @ _dofs(body, wb)) / float(Mr @ _dofs(body, rel))]
        wb = wb - omega[0] * _turn(rel)
    udot = {**dict(zip(trans, c_d)), **({"theta": omega[0]} if omega else {})}
    return x_G, theta, _dofs(body, v), np.array([udot[k] for k in labels]), _dofs(body, wb)


def _pairs(body, M, f, g):
    """(3, 3) ``sum_M f_i g_j``: the mass-weighted products of the components of the nodal
    fields ``f`` and ``g`` (the mass couples each component with itself only)."""
    out = np.zeros((3, 3))
    for i in range(3):
        fi = np.zeros_like(f)
        fi[i] = f[i]
        Mf = M @ _dofs(body, fi)
        for j in range(3):
            gj = np.zeros_like(g)
            gj[i] = g[j]                # g's component j placed where f's i is
            out[i, j] = Mf @ _dofs(body, gj)
    return out


def _split_3d(body, labels, M, q, w):
    """The rotational split of a 3D body: ``(R, v, omega, vdot)``, nodal ``v`` and ``vdot``.

    ``R`` is the rotation of the polar decomposition ``H = R S`` of ``H = sum_M q r0^T``
    (``q`` the displaced nodes about the new centre of mass): ``R^T H`` symmetric is
    ``sum_M r0 x R^T q = 0``, the rotational mean-axis condition on ``v = R^T q - r0``.
    The body-frame spin solves ``A omega = sum_M r0 x R^T w`` with ``A = tr(G) I - G``,
    ``G = sum_M (r0 + v) r0^T``, which makes ``vdot = R^T w - omega x (r0 + v)`` meet it.
    Without rotational DOFs ``R = I`` and the field keeps its turning as deformation.
    """
    r0 = body.r0
    if "rx" not in labels:
        return np.eye(3), q - r0, np.zeros(0), w
    U, _, Vt = np.linalg.svd(_pairs(body, M, q, r0))
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    v, wb = R.T @ q - r0, R.T @ w
    rel = r0 + v
    G = _pairs(body, M, rel, r0)
    rows = body.mean_axis_rows(("rx", "ry", "rz"), M)     # sum_M (e_k x r0) . ()
    omega = np.linalg.solve(np.trace(G) * np.eye(3) - G, rows @ _dofs(body, wb))
    return R, v, omega, wb - np.cross(omega, rel, axis=0)


def initial_state(system):
    """The :class:`State` at t = 0: each body's initial fields split, plus its uniform motion."""
    Vdot, Udot = system.initial_velocities()
    V = np.zeros(system.n_dofs)
    X = np.array([b.com for b in system.bodies])
    # the frames' orientations: angles in the plane, rotation matrices in 3D
    nb = len(system.bodies)
    theta = np.zeros(nb) if system.dim == 2 else np.tile(np.eye(3), (nb, 1, 1))
    for i, (b, lab) in enumerate(zip(system.bodies, system.labels)):
        if b.initial_displacement is None and b.initial_velocity is None:
            continue
        X[i], theta[i], v, ud, vd = split_fields(b, lab, system.body_M[i])
        V[system.vslice(i)] = v
        Vdot[system.vslice(i)] += vd
        Udot[system.uslice(i)] += ud
    return State(t=0.0, V=V, Vdot=Vdot, Udot=Udot, X=X, theta=theta,
                 scene_key=scene_key(system.scene))


def scene_key(scene):
    """A hash of the scene's inputs (:func:`~skfem_contact.dynamics.checkpoint.fingerprint`
    without the time step and settings): a state continues only on the scene it was made on."""
    h = _Hasher()
    h.feed(scene)
    return h.hexdigest()


def check_initial_state(state, system):
    """Refuse a ``State`` that is not of this scene: the wrong type, shapes or scene."""
    if not isinstance(state, State):
        raise ValueError(f"initial_state must be a State (res.final_state, or prepare()'s), "
                         f"got {type(state)}")
    nb = len(system.bodies)
    want = dict(V=(system.n_dofs,), Vdot=(system.n_dofs,), Udot=(system.n_rigid,),
                X=(nb, system.dim), theta=(nb,) if system.dim == 2 else (nb, 3, 3))
    for name, shape in want.items():
        value = np.asarray(getattr(state, name))
        if value.shape != shape or not np.all(np.isfinite(value)):
            raise ValueError(f"initial_state: its {name} has shape {value.shape}, this scene's "
                             f"{shape} (or it holds NaN or inf): a state of another scene")
    if not (np.isfinite(state.t) and np.isfinite(state.work)):
        raise ValueError(f"initial_state: t = {state.t!r} s, work = {state.work!r} J must be finite")
    if state.scene_key != scene_key(system.scene):
        raise ValueError("initial_state: the state was made on another scene (or on this one "
                         "before a body, contact or obstacle changed); every input that changes "
                         "the answer is compared, as for a checkpoint")
