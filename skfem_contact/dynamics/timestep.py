"""The paper's quadratic time element (eqs 70-75, 95-104) and its stability.

Over a step ``tau in [0, dt]`` the displacement is quadratic through ``V1, V2, V3``
at ``tau = 0, dt/2, dt``; the initial velocity eliminates ``V2`` and a weight
``W(eta)`` gives two moments, ``beta = <eta (1+eta)/2>`` and
``gamma = <eta + 1/2>``. Expanding the weighted residual (our derivation, checked
by the tests) gives a constant acceleration ``a`` over the step with

    M a + K (V1 + theta1 dt Vdot1 + theta2 dt^2/2 a) = F*,
    theta1 = (gamma + 1/2)/2,   theta2 = (beta + gamma/2 + 1/4)/2,

which is the single-step scheme SS22, spectrally Newmark with
``beta_N = theta2/2`` and ``gamma_N = theta1``. In the paper's notation

    K* = 1/2 [(2/dt)^2 M + (beta + gamma/2 + 1/4) K] = (2/dt^2) M + theta2 K   (95)
    K* V3 = F* + (K* - K) V1 + dt [K* - (2 gamma + 1)/4 K] Vdot1           (102)
    Vdot3 = 2 (V3 - V1)/dt - Vdot1                                           (end slope)

``beta = gamma = 1/2`` is the trapezoidal rule (average acceleration):
unconditionally stable and energy conserving, the default here. The paper's
``beta = 1/4, gamma = 1/2`` is ``beta_N = 3/16``: stable only for
``omega_max dt <= 4``.
"""
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..model import forms
from ..errors import StabilityError

#: The default (trapezoidal, unconditionally stable) time parameters.
DEFAULT_BETA, DEFAULT_GAMMA = 0.5, 0.5
#: The paper's pair, conditionally stable.
PAPER_BETA, PAPER_GAMMA = 0.25, 0.5


@dataclass(frozen=True)
class TimeElement:
    """The W-moment parameters of the time element for one step size.

    Parameters
    ----------
    dt : float
        Step size, s.
    beta, gamma : float
        The paper's W-moments (eqs 96-97). ``gamma >= 1/2`` is required.

    Examples
    --------
    >>> te = TimeElement(dt=2e-6, beta=0.25, gamma=0.5)
    >>> te.theta1, te.theta2, te.omega_dt_limit
    (0.5, 0.375, 4.0)
    """

    dt: float
    beta: float = DEFAULT_BETA
    gamma: float = DEFAULT_GAMMA

    def __post_init__(self):
        for name in ("dt", "beta", "gamma"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        if self.dt <= 0.0:
            raise ValueError(f"dt must be > 0, got {self.dt!r}")
        if self.gamma < 0.5:
            raise ValueError(f"gamma must be >= 0.5 (gamma < 0.5 gives negative numerical "
                             f"damping, unstable for any dt), got {self.gamma!r}")
        if self.theta2 < 0.0:
            raise ValueError(f"beta must satisfy beta + gamma/2 + 1/4 >= 0, got beta={self.beta!r}")

    @property
    def theta1(self):
        """SS22 ``theta1 = (gamma + 1/2)/2`` (Newmark's gamma)."""
        return (self.gamma + 0.5) / 2.0

    @property
    def theta2(self):
        """SS22 ``theta2 = (beta + gamma/2 + 1/4)/2`` (twice Newmark's beta)."""
        return (self.beta + self.gamma / 2.0 + 0.25) / 2.0

    @property
    def load_weights(self):
        """``((w, c), ...)``: the load over a step is ``F* = sum w F(t_i + c dt)``.

        The weighted residual gives ``F* = <F> = int W F / int W``. With the
        W-moments ``<xi> = gamma - 1/2`` and ``<xi^2> = 2 beta - gamma + 1/2``
        (``xi = 2 tau/dt - 1``) it is exact for a load quadratic over the step,
        interpolated at ``tau = 0, dt/2, dt``: ``w = (beta - gamma + 1/2,
        1/2 - 2 beta + gamma, beta)``, the moments of the shape functions.
        Higher powers would need moments of W that ``beta``, ``gamma`` do not
        fix. The trapezoidal pair gives ``(F(t_i) + F(t_i + dt))/2``; the
        paper's ``(1/4, 1/2, 1/4)``. Zero weights are left out.

        >>> TimeElement(dt=1e-3).load_weights
        ((0.5, 0.0), (0.5, 1.0))
        """
        w = (self.beta - self.gamma + 0.5, 0.5 - 2.0 * self.beta + self.gamma, self.beta)
        return tuple((wk, c) for wk, c in zip(w, (0.0, 0.5, 1.0)) if wk != 0.0)

    @property
    def mass_coef(self):
        """Coefficient of M in K*: ``2/dt^2``."""
        return 2.0 / self.dt**2

    @property
    def velocity_coef(self):
        """``(2 gamma + 1)/4`` in eq. (102)."""
        return (2.0 * self.gamma + 1.0) / 4.0

    @property
    def unconditionally_stable(self):
        return self.theta2 >= self.theta1

    @property
    def omega_dt_limit(self):
        """Largest stable ``omega dt``: ``sqrt(2/(theta1 - theta2))``, inf if unconditional."""
        if self.unconditionally_stable:
            return np.inf
        return float(np.sqrt(2.0 / (self.theta1 - self.theta2)))

    def kstar(self, K, M):
        """The effective matrix ``K* = (2/dt^2) M + theta2 K`` (eq. 95)."""
        return (self.mass_coef * M + self.theta2 * K).tocsc()

    def rhs(self, K, Kstar_times, V1, Vdot1, F, C=None):
        """Right-hand side of eq. (102) given ``Kstar_times(x) = K* x``.

        A damping matrix ``C`` (not in the paper) enters as ``C <Vdot>`` with
        ``<Vdot> = Vdot1 + theta1 dt a``: it adds ``(2 theta1/dt) C`` to the
        effective matrix (:meth:`damping_coef`) and the terms returned here.
        """
        dt = self.dt
        f = F + Kstar_times(V1 + dt * Vdot1) - K @ (V1 + dt * self.velocity_coef * Vdot1)
        if C is not None:
            f += C @ (self.damping_coef * V1 - (1.0 - 2.0 * self.theta1) * Vdot1)
        return f

    @property
    def damping_coef(self):
        """Coefficient of a damping matrix in the effective matrix: ``2 theta1 / dt``."""
        return 2.0 * self.theta1 / self.dt

    def end_velocity(self, V3, V1, Vdot1):
        """Slope of the quadratic at ``tau = dt``: ``2 (V3 - V1)/dt - Vdot1``, m/s (the same
        operations in place, one temporary instead of four)."""
        out = np.subtract(V3, V1, dtype=float)
        out *= 2.0
        out /= self.dt
        out -= Vdot1
        return out

    def amplification(self, omega_dt):
        """2x2 amplification matrix of a single mode, state ``(u, dt*v)``."""
        w2 = omega_dt**2
        den = 1.0 + self.theta2 * w2 / 2.0
        a_u, a_v = -w2 / den, -self.theta1 * w2 / den   # dt^2 a = a_u u + a_v (dt v)
        return np.array([[1.0 + a_u / 2.0, 1.0 + a_v / 2.0], [a_u, 1.0 + a_v]])

    def check_stable(self, omega_max):
        """Raise :class:`StabilityError` if ``omega_max dt`` exceeds the limit."""
        limit = self.omega_dt_limit
        wdt = omega_max * self.dt
        # On the limit itself the amplification matrix is defective (a double
        # eigenvalue -1), so the response grows linearly: the limit is excluded.
        # Seen: lumped mass, beta = 0.25 at CFL 2 (omega dt = 4) gained 0.12 % energy.
        if wdt >= limit * (1.0 - 1e-9):
            raise StabilityError(
                f"(beta, gamma) = ({self.beta}, {self.gamma}) is only conditionally stable: "
                f"omega_max*dt = {wdt:.6g} reaches or exceeds its limit {limit:.6g}. Use "
                f"dt < {limit / omega_max:.6g} s, or the unconditionally stable "
                f"beta=0.5, gamma=0.5 (the default).")
        return wdt


#: Up to this many DOFs the pencil is solved densely (exact to round-off).
DENSE_DOFS = 400


def omega_max(K, M, cap=np.inf):
    """An upper bound on the largest natural frequency of ``(K, M)``, rad/s.

    ``M`` must be symmetric positive definite, ``K`` symmetric PSD. Small
    pencils are solved densely. Larger ones by symmetric Lanczos on the
    generalised problem (``eigsh`` with ``M``), whose largest Ritz value
    ``theta`` is a Rayleigh quotient, hence never above ``lambda_max``; the
    residual ``r = K x - theta M x`` of its ``M``-normalised vector bounds the
    distance to an eigenvalue, ``|lambda - theta| <= ||r||_{M^-1}``, and
    ``theta + ||r||_{M^-1}`` is returned (squared frequencies). Lanczos from a
    random start finds the top eigenvalue unless the start is orthogonal to it
    to round-off: that is the one assumption. ``cap``, a bound known to hold
    (e.g. :func:`element_bound`), is used where it is lower, or if Lanczos
    does not converge.

    Measured against dense ``eigh`` on bars of 1206 to 3010 DOFs (consistent
    and lumped mass): the bound exceeds the true ``omega_max`` by 6e-12 to
    3e-11 relative; the former ``eigs`` (non-symmetric Arnoldi, tol 1e-4)
    fell up to 1.6e-7 below it.
    """
    if K.shape[0] == 0:
        return 0.0
    if K.shape[0] <= DENSE_DOFS:
        from scipy.linalg import eigh
        lam = eigh(K.toarray(), M.toarray(), eigvals_only=True)[-1]
        # LAPACK's error on the top eigenvalue: ~ eps kappa(M) lambda; kappa(M) is an
        # element property (tens), so 1e-12 covers it
        return min(float(np.sqrt(max(lam, 0.0) * (1.0 + 1e-12))), cap)
    lu = spla.splu(M.tocsc())
    Minv = spla.LinearOperator(M.shape, matvec=lu.solve, dtype=float)
    try:
        _, X = spla.eigsh(K, k=1, M=M, Minv=Minv, which="LA", tol=1e-10)
    except spla.ArpackNoConvergence:
        if np.isfinite(cap):
            return float(cap)
        raise
    x = X[:, 0] / np.sqrt(X[:, 0] @ (M @ X[:, 0]))
    theta = x @ (K @ x)
    r = K @ x - theta * (M @ x)
    # the residual bound, and round-off in forming theta and r
    lam = theta + np.sqrt(max(r @ lu.solve(r), 0.0)) + 1e-13 * abs(theta)
    return min(float(np.sqrt(max(lam, 0.0))), cap)


def element_bound(body):
    """``max_e omega_e``, rad/s: an upper bound on ``omega_max`` of ``body``.

    With ``K = sum K_e`` and ``M = sum M_e`` (all PSD), ``x'Kx <= max_e
    lambda_e x'Mx`` for every ``x``; fixing DOFs only restricts ``x``. The
    lumped mass is split the same way, each element keeping its share
    ``c_i (M_e)_ii`` of the lumped diagonal ``c_i M_ii``. The element matrices
    are assembled from the body's forms and checked to sum to its matrices;
    where they do not (a mass this function does not know), inf is returned.
    """
    if body.K.shape[0] == 0:
        return 0.0
    if body.stiffness_form is None:          # matrices assembled elsewhere: no elements
        return np.inf
    basis = body.basis
    Ke = _element_matrices(body.stiffness_form, basis)
    Me = _element_matrices(body.mass_form, basis)
    dofs = basis.element_dofs.T                           # (n_elements, n_local)
    if not _sums_to(Ke, dofs, body.K_full):
        return np.inf
    if body.mass_kind == "lumped":
        Mc = _assembled_diagonal(Me, dofs, body.M_full.shape[0])
        c = body.M_full.diagonal() / Mc
        Me = np.einsum("eij,ej->eij", np.eye(Me.shape[1])[None] * Me, c[dofs])
        if abs(body.M_full - sp.diags(body.M_full.diagonal())).max() != 0.0:
            return np.inf
    elif not _sums_to(Me, dofs, body.M_full):
        return np.inf
    try:
        L = np.linalg.cholesky(Me)
    except np.linalg.LinAlgError:            # a user's mass form with a singular element
        return np.inf
    A = np.linalg.solve(L, np.swapaxes(np.linalg.solve(L, Ke), 1, 2))
    top = np.linalg.eigvalsh(0.5 * (A + np.swapaxes(A, 1, 2)))[:, -1]
    return float(np.sqrt(max(top.max(), 0.0) * (1.0 + 1e-12)))


def _element_matrices(form, basis):
    """(n_elements, n_local, n_local) element matrices of ``form`` on ``basis``."""
    coo = form.elemental(basis)
    local = coo.local_shape
    return np.transpose(coo.data.reshape(local[1], local[0], -1), (2, 1, 0))


def _sums_to(Ae, dofs, A):
    """Do the element matrices ``Ae`` assemble to ``A`` (to round-off)?"""
    n = A.shape[0]
    rows = np.repeat(dofs, dofs.shape[1], axis=1).ravel()
    cols = np.tile(dofs, (1, dofs.shape[1])).ravel()
    S = sp.coo_matrix((Ae.ravel(), (rows, cols)), shape=(n, n)).tocsr()
    scale = abs(A).max()
    return bool(abs(S - A).max() <= 1e-12 * scale)


def _assembled_diagonal(Ae, dofs, n):
    d = np.zeros(n)
    np.add.at(d, dofs, np.einsum("eii->ei", Ae))
    return d
