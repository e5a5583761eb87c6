"""Coulomb frictional contact problems, ``u = W r + q`` with Coulomb's law per contact.

This is the discrete problem of one step with friction, in the form Siconos
calls *FrictionContact* (Acary & Brogliato 2008, ch. 13): contact ``i`` has a
local frame, normal first, then one tangent (2D) or two (3D), and

* ``r_i = (r_n, r_t)``: the force (or impulse) the contact carries, N (N s);
* ``u_i = (u_n, u_t)``: the normal gap (``u_n >= 0`` open) and the slip over the
  step, m (or the velocities, m/s, for impulses);
* ``W`` (``n d`` x ``n d``, symmetric PSD): the Delassus operator, ``u`` per ``r``;
  ``q``: ``u`` without contact forces.

Coulomb's law with friction coefficient ``mu_i``:

* ``r_n >= 0``, ``u_n >= 0``, ``r_n u_n = 0`` (Signorini, the frictionless LCP);
* ``|r_t| <= mu r_n``; stick (``u_t = 0``) where ``|r_t| < mu r_n``; slip where
  ``|r_t| = mu r_n``, with ``r_t = -mu r_n u_t / |u_t|`` (friction opposes slip).

Equivalently (De Saxce): ``K_mu ∋ r ⊥ u + mu |u_t| e_n ∈ K_mu*``, ``K_mu`` the cone
``|r_t| <= mu r_n``. :func:`coulomb_residual` measures this, unit-free. With every
``mu = 0`` the problem is the LCP ``(W_nn, q_n)`` on the normal rows.

Three methods, each checked by the same residual:

``"lemke"`` (2D)
    The exact 2D cone as an LCP (Stewart & Trinkle 1996): ``r_t = a - b`` with
    ``a, b >= 0`` and a slip multiplier ``beta``; the matrix is not symmetric, so
    our Lemke solves it (the QP backends cannot).
``"nsgs"`` (2D, 3D)
    Non-smooth block Gauss-Seidel (Jean & Moreau; Siconos' NSGS): each contact's
    local problem solved exactly in 2D (stick, open or slip, by enumeration), by
    a projected fixed point in 3D, sweeping until the residual meets ``tol``.
``"tresca"`` (2D)
    A fixed point on the Tresca threshold: with the normal forces ``s`` of the
    last pass, the box-constrained convex QP ``min 1/2 r^T W r + q^T r``,
    ``r_n >= 0``, ``|r_t| <= mu s``, through a qpsolvers backend; ``s <- r_n``
    until the residual meets ``tol``.

Where none meets ``tol`` (a rigid face on a stiff body: ``W`` singular and nearly
so), the best answer's slip directions are held and the normals' LCP is solved
(:func:`fixed_slip`, solver ``"sliding"``); then the problem without its dependent
contacts; then the round-off floor. Every answer passes the same residual.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import LCPError
from .lemke import lemke

#: The methods :func:`solve_friction` knows, by dimension, in the order it tries them.
METHODS = {2: ("lemke", "nsgs", "tresca"), 3: ("nsgs",)}
_TINY = 1e-300
#: NSGS gives up when its residual has not halved in this many sweeps.
STALL_SWEEPS = 200


@dataclass
class FrictionSolution:
    """The answer to a frictional contact problem.

    Attributes
    ----------
    r, u : (n, d) ndarray
        Forces (normal, tangents) and gaps / slips of each contact.
    status : (n,) ndarray of str
        ``"open"``, ``"stick"`` or ``"slip"`` (judged at ``tol``).
    residual : float
        :func:`coulomb_residual` of ``r``.
    found : bool
        ``residual <= tol``.
    solver : str
        The method that answered.
    iterations : int
        Pivots (Lemke), sweeps (NSGS) or QPs (Tresca).
    relaxed : bool
        No method met ``tol``, and this answer was accepted at the problem's own
        round-off floor (:func:`round_off_floor`) instead.
    """

    r: np.ndarray
    u: np.ndarray
    status: np.ndarray
    residual: float
    found: bool
    solver: str
    iterations: int = 0
    time: float = 0.0
    relaxed: bool = False


def _check(W, q, mu, dim):
    """``(W, q, mu, n)`` as float arrays, or a ValueError naming the argument."""
    if dim not in METHODS:
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    q = np.asarray(q, dtype=float)
    W = np.asarray(W, dtype=float)
    if q.ndim != 1 or q.size % dim:
        raise ValueError(f"q must be 1-D with a multiple of dim={dim} entries, got shape {q.shape}")
    if W.shape != (q.size, q.size):
        raise ValueError(f"W must have shape {(q.size, q.size)}, got {W.shape}")
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(q))):
        raise ValueError("W and q must be finite")
    scale = max(float(np.abs(W).max(initial=0.0)), _TINY)
    if np.abs(W - W.T).max(initial=0.0) > 1e-10 * scale:
        raise ValueError("W must be symmetric (a Delassus operator)")
    n = q.size // dim
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (n,)).copy() if np.ndim(mu) == 0 \
        else np.asarray(mu, dtype=float)
    if mu.shape != (n,) or not np.all(np.isfinite(mu)) or np.any(mu < 0):
        raise ValueError(f"mu must be one number >= 0 or {n} of them, got {mu!r}")
    return W, q, mu, n


def _mean_diagonal(W):
    d = float(np.trace(W)) / W.shape[0] if W.size else 1.0
    return d if d > 0 else max(float(np.abs(W).max(initial=0.0)), 1.0)


def project_cone(y, mu):
    """Project ``y`` (n, d) onto the Coulomb cones ``|r_t| <= mu r_n``, row by row."""
    y = np.atleast_2d(np.asarray(y, dtype=float))
    yn, yt = y[:, 0], y[:, 1:]
    nt = np.linalg.norm(yt, axis=1)
    out = np.zeros_like(y)
    inside = nt <= mu * yn
    out[inside] = y[inside]
    polar = mu * nt <= -yn                            # in the polar cone: projects to 0
    side = ~inside & ~polar
    a = (yn[side] + mu[side] * nt[side]) / (1.0 + mu[side] ** 2)
    out[side, 0] = a
    with np.errstate(invalid="ignore", divide="ignore"):
        direction = np.where(nt[side, None] > 0, yt[side] / nt[side, None], 0.0)
    out[side, 1:] = (mu[side] * a)[:, None] * direction
    return out


def coulomb_residual(W, q, mu, r, dim=2, data_scale=True):
    """Relative residual of Coulomb's law at ``r``: zero iff ``r`` solves the problem.

    Per contact, the largest of

    * Signorini: ``|min(r_n / zs, u_n / ws)|``;
    * the cone: ``max(0, |r_t| - mu r_n) / zs``;
    * the friction law: ``min(|u_t| / ws, |r_t + mu r_n u_t / |u_t|| / zs)``, either
      it sticks or it slips with the force at the cone, against the slip,

    with the force scale ``zs``, the larger of the largest force and the force
    the deepest penetration calls for (``max(-q_n) rho``), and ``ws``, the larger
    of ``zs / rho``, the gap or speed that force makes (``rho`` one over the mean
    diagonal of ``W``), and the largest entry of ``q`` (``data_scale=False``: ``zs /
    rho`` alone, the iterative methods' stopping test, which keeps them as close to
    the exact answer as before where the data's scale is far above the forces'), as :func:`~.core.lcp_residual` is for the frictionless LCP. It does
    not change when ``W`` and ``q`` are rescaled. The De Saxce natural map
    ``r - P_K(r - rho (u + mu |u_t| e_n))`` vanishes on the same set, but it
    subtracts ``rho |u_t|`` from itself, and a point sliding fast under a small
    impulse then shows ``1e-16 |u_t| / |r|`` of round-off (1e-7 in a sliding block).

    Examples
    --------
    >>> import numpy as np
    >>> W, q = np.eye(2), np.array([-1.0, 0.5])     # pressed, pushed sideways
    >>> coulomb_residual(W, q, 0.2, np.array([1.0, -0.2]))   # slips at mu r_n
    0.0
    """
    W, q, mu, n = _check(W, q, mu, dim)
    r = np.asarray(r, dtype=float).reshape(n, dim)
    u = (W @ r.ravel() + q).reshape(n, dim)
    rho = 1.0 / _mean_diagonal(W)
    zs = max(float(np.linalg.norm(r, axis=1).max(initial=0.0)),
             rho * float(np.max(-q.reshape(n, dim)[:, 0], initial=0.0)), _TINY)
    # gaps and slips are judged against the data's own, the largest of q too: an impulse
    # on a block sliding at 1 m/s that only stops a 1e-6 m/s approach is solved to
    # round-off of the 1 m/s, not of the 1e-6 (the pivots see both)
    ws = max(zs / rho, float(np.abs(q).max(initial=0.0))) if data_scale else zs / rho
    rn, rt, un, ut = r[:, 0], r[:, 1:], u[:, 0], u[:, 1:]
    nut = np.linalg.norm(ut, axis=1)
    signorini = np.abs(np.minimum(rn / zs, un / ws))
    cone = np.maximum(np.linalg.norm(rt, axis=1) - mu * np.maximum(rn, 0.0), 0.0) / zs
    with np.errstate(invalid="ignore", divide="ignore"):
        along = np.where(nut[:, None] > 0, ut / nut[:, None], 0.0)
    slip = np.linalg.norm(rt + (mu * np.maximum(rn, 0.0))[:, None] * along, axis=1) / zs
    law = np.minimum(nut / ws, slip)
    err = np.maximum(np.maximum(signorini, cone), law)
    if not np.all(np.isfinite(err)):
        return float("inf")
    return float(err.max(initial=0.0))


def _status(r, u, rho, tol):
    """Open where the normal force is round-off, else slip where the slip moves by more
    than ``tol`` of the forces' scale (``rho |u_t|`` in force units), else stick."""
    scale = max(float(np.abs(r).max(initial=0.0)), _TINY)
    out = np.full(r.shape[0], "stick", dtype=object)
    out[rho * np.linalg.norm(u[:, 1:], axis=1) > 10 * tol * scale] = "slip"
    out[r[:, 0] <= 10 * tol * scale] = "open"
    return out.astype(str)


def _solution(W, q, mu, r, dim, tol, solver, iterations, t0):
    n = q.size // dim
    r = np.asarray(r, dtype=float).reshape(n, dim)
    u = (W @ r.ravel() + q).reshape(n, dim)
    res = coulomb_residual(W, q, mu, r, dim)
    return FrictionSolution(r=r, u=u, status=_status(r, u, 1.0 / _mean_diagonal(W), tol), residual=res,
                            found=bool(res <= tol), solver=solver, iterations=iterations,
                            time=time.perf_counter() - t0)


def _square(W):
    W = np.asarray(W, dtype=float)
    if W.ndim != 2 or W.shape[0] != W.shape[1] or not np.all(np.isfinite(W)):
        raise ValueError(f"W must be a finite square matrix, got shape {W.shape}")
    return W


def round_off_floor(W):
    """The smallest :func:`coulomb_residual` that double precision can promise on ``W``.

    ``n eps cond(W)``, with the condition number taken over the eigenvalues above
    ``eps`` of the largest: exactly dependent rows (a rigid face's mid-segment
    point is the mean of its neighbours) only make the forces non-unique, not the
    motion, but nearly dependent ones (a rigid block on a steel slab: its mobility
    1e-5, the slab's compliance 1e-13 in the same units) leave every method an error
    of that size in the gaps. Dimensionless.

    Examples
    --------
    >>> import numpy as np
    >>> bool(round_off_floor(np.eye(4)) < 1e-14), bool(round_off_floor(np.diag([1.0, 1e-10])) > 1e-7)
    (True, True)
    """
    W = _square(W)
    ev = np.linalg.eigvalsh(0.5 * (W + W.T))
    eps = np.finfo(float).eps
    top = ev.max(initial=0.0)
    kept = ev[ev > eps * top]
    if top <= 0.0 or kept.size == 0:
        return 0.0
    return float(W.shape[0] * eps * top / kept.min())


def independent_contacts(W, dim=2):
    """The contacts that remain when those in ``W``'s null space are left out, in order.

    A null vector of ``W`` (an eigenvalue within ``n eps`` of the largest) is a
    combination of contacts that moves nothing; the contact with the largest
    share in it goes, and the rest are looked at again.
    """
    W = _square(W)
    if dim not in (2, 3) or W.shape[0] % dim:
        raise ValueError(f"dim must be 2 or 3 and divide W's size {W.shape[0]}, got {dim!r}")
    n = W.shape[0] // dim
    keep = np.arange(n)
    while keep.size:
        rows = (keep[:, None] * dim + np.arange(dim)).ravel()
        ev, V = np.linalg.eigh(W[np.ix_(rows, rows)])
        if ev[0] > W.shape[0] * np.finfo(float).eps * max(ev[-1], _TINY):
            break
        share = np.linalg.norm(V[:, 0].reshape(keep.size, dim), axis=1)
        keep = np.delete(keep, int(np.argmax(share)))
    return keep


# --------------------------------------------------------------------- Lemke (2D)
def stewart_trinkle(W, q, mu):
    """The 2D frictional problem as an LCP ``(M, b)`` in ``z = (r_n, a, b, beta)``.

    ``r_t = a - b``; ``beta`` is the slip multiplier: ``w_a = beta + u_t``,
    ``w_b = beta - u_t`` and ``w_beta = mu r_n - a - b``. Where the contact
    slips, ``beta = |u_t|`` and ``a + b = mu r_n``; where it sticks, ``u_t = 0``.
    """
    n = q.size // 2
    N, T = np.arange(n) * 2, np.arange(n) * 2 + 1
    Wnn, Wnt = W[np.ix_(N, N)], W[np.ix_(N, T)]
    Wtn, Wtt = W[np.ix_(T, N)], W[np.ix_(T, T)]
    I, Z = np.eye(n), np.zeros((n, n))
    M = np.block([[Wnn, Wnt, -Wnt, Z],
                  [Wtn, Wtt, -Wtt, I],
                  [-Wtn, -Wtt, Wtt, I],
                  [np.diag(mu), -I, -I, Z]])
    b = np.concatenate([q[N], q[T], -q[T], np.zeros(n)])
    return M, b


def _lemke(W, q, mu, tol, options):
    n = q.size // 2
    M, b = stewart_trinkle(W, q, mu)
    sol = lemke(M, b, tol=min(tol, 1e-10), **options)
    z = sol.z
    return np.column_stack([z[:n], z[n:2 * n] - z[2 * n:3 * n]]), sol.iterations


# --------------------------------------------------------------------- NSGS
def _local_2d(Wii, qi, mu):
    """The one-contact 2D problem ``u = Wii r + qi``, solved exactly by enumeration."""
    if qi[0] >= 0.0:                                     # open: no force needed
        return np.zeros(2)
    try:
        r = np.linalg.solve(Wii, -qi)                    # stick
        if r[0] >= 0.0 and abs(r[1]) <= mu * r[0]:
            return r
    except np.linalg.LinAlgError:
        pass
    best = None
    for s in (1.0, -1.0):                                # slip with u_t of sign s
        den = Wii[0, 0] - s * mu * Wii[0, 1]
        if den <= 0.0:
            continue
        rn = -qi[0] / den
        r = np.array([rn, -s * mu * rn])
        ut = Wii[1] @ r + qi[1]
        if s * ut >= 0.0 and (best is None or abs(ut) < abs(best[1])):
            best = (r, ut)
    if best is not None:
        return best[0]
    return np.array([-qi[0] / Wii[0, 0], 0.0]) if Wii[0, 0] > 0 else np.zeros(2)


def _local_3d(Wii, qi, mu, r0, sweeps=200):
    """The one-contact 3D problem by the projected fixed point ``r <- P_K(r - rho y)``."""
    rho = 1.0 / max(np.linalg.eigvalsh(Wii).max(), _TINY)
    r = r0.copy()
    for _ in range(sweeps):
        u = Wii @ r + qi
        y = u.copy()
        y[0] += mu * np.linalg.norm(u[1:])
        new = project_cone((r - rho * y)[None, :], np.array([mu]))[0]
        if np.linalg.norm(new - r) <= 1e-15 * max(np.linalg.norm(new), _TINY):
            return new
        r = new
    return r


def _nsgs(W, q, mu, dim, tol, options):
    n = q.size // dim
    max_sweeps = int(options.get("max_sweeps", 1000 + 50 * n))
    r = np.zeros((n, dim))
    blocks = [slice(i * dim, (i + 1) * dim) for i in range(n)]
    best, best_at = np.inf, 0
    for sweep in range(1, max_sweeps + 1):
        for i, b in enumerate(blocks):
            Wii = W[b, b]
            qi = q[b] + W[b] @ r.ravel() - Wii @ r[i]
            r[i] = _local_2d(Wii, qi, mu[i]) if dim == 2 else _local_3d(Wii, qi, mu[i], r[i])
        res = coulomb_residual(W, q, mu, r, dim, data_scale=False)
        if res <= tol:
            return r, sweep
        if res < 0.5 * best:
            best, best_at = res, sweep
        elif sweep - best_at >= STALL_SWEEPS:
            # not halved in that many sweeps: on a nearly singular W (a rigid face on a
            # stiff body) Gauss-Seidel creeps and would spend every sweep left for nothing
            return r, sweep
    return r, max_sweeps


# --------------------------------------------------------------------- Tresca QPs (2D)
def _tresca(W, q, mu, tol, options):
    from qpsolvers import solve_qp

    backend = options.get("backend", "daqp")
    max_qps = int(options.get("max_qps", 100))
    n = q.size // 2
    N, T = np.arange(n) * 2, np.arange(n) * 2 + 1
    s = np.zeros(n)
    r = np.zeros((n, 2))
    for k in range(1, max_qps + 1):
        lb, ub = np.empty(2 * n), np.empty(2 * n)
        lb[N], ub[N] = 0.0, np.inf
        lb[T], ub[T] = -mu * s, mu * s
        x = solve_qp(W, q, lb=lb, ub=ub, solver=backend)
        if x is None:
            raise LCPError(f"tresca: the {backend} QP of pass {k} found no answer")
        r = x.reshape(n, 2)
        # the QP's own answer is exact only to the backend's tolerance: polish the normal
        # forces on the threshold the pass used before judging Coulomb
        if coulomb_residual(W, q, mu, r, 2, data_scale=False) <= tol:
            return r, k
        s = np.maximum(r[:, 0], 0.0)
    return r, max_qps


# --------------------------------------------------------------------- known slip directions
#: A contact counts as sliding, for :func:`fixed_slip`, where its slip is this many times
#: the answer's residual of the gap scale: a direction that far from zero is not turned
#: by the answer's error (and a wrong one is caught by the check, never accepted).
SLIDING = 100.0


def fixed_slip(W, q, mu, r, dim=2, tol=1e-8, passes=20):
    """Re-solve with the slip directions of an approximate answer ``r`` held fixed.

    Where a contact slides clearly (``|u_t|`` above :data:`SLIDING` times the
    answer's residual of the gap scale), friction is ``r_t = -mu r_n t``, ``t`` the
    slip's direction, and only ``r_n`` is unknown: the problem becomes, on those
    contacts, the normal LCP ``u_n = (W_nn - mu W_nt t) r_n + ...`` (the sliding
    LCP of Baraff and of Siconos' 2D reformulations), the other contacts keeping
    their Stewart-Trinkle rows (2D; in 3D every contact must slide). Lemke
    solves it. Why: many points of a rigid face on a stiff body make ``W``
    singular (a mid-facet point's force can move to the facet's nodes) and nearly
    so (the facets' normals differ by the body's strain, 1e-6): the Stewart-Trinkle
    tableau then degenerates (a secondary ray), NSGS creeps, the Tresca fixed point
    cycles, while the sliding LCP, of the normals alone, stays solvable to
    round-off. In 2D a direction is a sign, exact once known: one pass. In 3D it is
    a unit vector, updated from each pass's answer for up to ``passes`` passes (a
    fixed point: from an answer 1e-4 off, 16 passes to 5e-9 on a two-contact problem).
    Returns the forces (n, dim) of the first answer :func:`coulomb_residual` accepts
    at ``tol``, or None.
    """
    W, q, mu, n = _check(W, q, mu, dim)
    r = np.asarray(r, dtype=float)
    if r.size != n * dim or not np.all(np.isfinite(r)):
        raise ValueError(f"r must hold {n} x {dim} finite forces, got shape {r.shape}")
    r = r.reshape(n, dim)
    for _ in range(int(passes)):
        u = (W @ r.ravel() + q).reshape(n, dim)
        gap_scale = max(np.linalg.norm(r, axis=1).max(initial=0.0) * _mean_diagonal(W),
                        float(np.abs(q).max(initial=0.0)), _TINY)
        ut = u[:, 1:]
        nut = np.linalg.norm(ut, axis=1)
        res = coulomb_residual(W, q, mu, r, dim)
        sliding = nut > SLIDING * max(res, tol) * gap_scale
        if not sliding.any() or (dim == 3 and not sliding.all()):
            return None
        t = np.where(sliding[:, None], ut / np.maximum(nut, _TINY)[:, None], 0.0)
        M, b, unpack = _sliding_lcp(W, q, mu, t, sliding, dim)
        try:
            z = lemke(M, b, tol=min(tol, 1e-10)).z
        except LCPError:
            return None
        new = unpack(z)
        if coulomb_residual(W, q, mu, new, dim) <= tol:
            return new
        if dim == 2:                    # 2D directions are signs: the next pass is the same
            return None
        r = new
    return None


def _sliding_lcp(W, q, mu, t, sliding, dim):
    """The LCP ``(M, b)`` of :func:`fixed_slip` and the map from its ``z`` to ``r`` (n, dim).

    ``z = (r_n, a, b, beta)``: every contact's normal force, and for the contacts
    that are not sliding (2D only) the Stewart-Trinkle variables of
    :func:`stewart_trinkle`. ``r = E r_n + T (a - b)``, ``E`` the normals with the
    sliding contacts' friction ``-mu r_n t`` attached, ``T`` the free tangents.
    """
    n = q.size // dim
    E = np.zeros((n * dim, n))
    E[np.arange(n) * dim, np.arange(n)] = 1.0
    for k in range(1, dim):
        E[np.arange(n) * dim + k, np.arange(n)] = -mu * t[:, k - 1]
    free = np.flatnonzero(~sliding)
    m = free.size
    T = np.zeros((n * dim, m))
    T[free * dim + 1, np.arange(m)] = 1.0
    Nrows, Trows = np.arange(n) * dim, free * dim + 1
    WE, WT = W @ E, W @ T
    Im, Z = np.eye(m), np.zeros((m, m))
    sel = np.zeros((m, n))
    sel[np.arange(m), free] = mu[free]
    M = np.block([[WE[Nrows], WT[Nrows], -WT[Nrows], np.zeros((n, m))],
                  [WE[Trows], WT[Trows], -WT[Trows], Im],
                  [-WE[Trows], -WT[Trows], WT[Trows], Im],
                  [sel, -Im, -Im, Z]])
    b = np.concatenate([q[Nrows], q[Trows], -q[Trows], np.zeros(m)])

    def unpack(z):
        return (E @ z[:n] + T @ (z[n:n + m] - z[n + m:n + 2 * m])).reshape(n, dim)
    return M, b, unpack


def polish(W, q, mu, r, dim):
    """Re-solve the equations of ``r``'s contact states exactly (least squares).

    Sticking contacts: ``u = 0`` for ``(r_n, r_t)``; slipping ones: ``u_n = 0``
    for ``r_n``, with ``r_t = -mu r_n`` along the slip; open ones carry nothing.
    Methods stop within their tolerance, and on rank-deficient ``W`` (points on
    one rigid face) far from round-off; the states, once found, fix the answer.
    """
    n = q.size // dim
    r = np.asarray(r, dtype=float).reshape(n, dim)
    u = (W @ r.ravel() + q).reshape(n, dim)
    st = _status(r, u, 1.0 / _mean_diagonal(W), 1e-9)
    return solve_on_states(W, q, mu, st, u[:, 1:], dim)


def solve_on_states(W, q, mu, status, slip, dim=2):
    """The forces of given contact states, from their equations (least squares).

    ``status`` (n,) of "open" / "stick" / "slip"; ``slip`` (n, dim - 1), the
    direction each slipping contact slides in (any length). Sticking contacts:
    ``u = 0`` for ``(r_n, r_t)``; slipping ones: ``u_n = 0`` for ``r_n``, with
    ``r_t = -mu r_n`` along the slip; open ones carry nothing. Whether the states
    were right is for :func:`coulomb_residual` to say.
    """
    n = q.size // dim
    cols, rows = [], []
    for i in range(n):
        if status[i] == "stick":
            for k in range(dim):
                e = np.zeros(q.size)
                e[i * dim + k] = 1.0
                cols.append(e)
            rows.extend(range(i * dim, (i + 1) * dim))
        elif status[i] == "slip":
            ut = np.asarray(slip[i], dtype=float)
            e = np.zeros(q.size)
            e[i * dim] = 1.0
            e[i * dim + 1:(i + 1) * dim] = -mu[i] * ut / max(np.linalg.norm(ut), _TINY)
            cols.append(e)
            rows.append(i * dim)
    if not cols:
        return np.zeros((n, dim))
    B = np.array(cols).T                                   # r = B x
    x = np.linalg.lstsq(W[rows] @ B, -q[rows], rcond=None)[0]
    return (B @ x).reshape(n, dim)


def warm_start(W, q, mu, guess, dim=2, tol=1e-8):
    """Persistent contact: the answer on ``guess``'s contact states, if it is one.

    ``guess`` is a :class:`FrictionSolution` of an earlier problem on the same
    contacts. Its states (and slip directions) give the forces from their
    equations; the answer is accepted only if it passes the check every method's
    answer passes (:func:`coulomb_residual` at most ``tol``) with the same states,
    and is then reported as solver "warm". Otherwise None: the methods run.
    """
    W, q, mu, n = _check(W, q, mu, dim)
    if guess is not None and not isinstance(guess, FrictionSolution):
        raise ValueError(f"guess must be a FrictionSolution or None, got {type(guess).__name__}")
    if guess is None or guess.status.shape != (n,) or not np.any(guess.status != "open"):
        return None
    t0 = time.perf_counter()
    r = solve_on_states(W, q, mu, guess.status, guess.u[:, 1:], dim)
    sol = _solution(W, q, mu, r, dim, tol, "warm", 0, t0)
    if not sol.found or not np.array_equal(sol.status, guess.status):
        return None
    return sol


_SOLVERS = {"lemke": lambda W, q, mu, dim, tol, o: _lemke(W, q, mu, tol, o),
            "nsgs": _nsgs,
            "tresca": lambda W, q, mu, dim, tol, o: _tresca(W, q, mu, tol, o)}


def solve_friction(W, q, mu, dim=2, solver=None, tol=1e-8, options=None, fallback=True):
    """Solve the frictional contact problem ``u = W r + q`` under Coulomb's law.

    Parameters
    ----------
    W : (n d, n d) array_like
        The Delassus operator, symmetric PSD, in contact frames (normal first).
    q : (n d,) array_like
        Gaps and slips without contact forces (``u_n >= 0`` is open).
    mu : float or (n,) array_like
        Friction coefficients, >= 0.
    dim : {2, 3}
    solver : {"lemke", "nsgs", "tresca"}, optional
        Default: the first of :data:`METHODS` for ``dim``.
    tol : float
        Acceptance threshold on :func:`coulomb_residual`.
    options : dict, optional
        ``max_sweeps`` (NSGS), ``max_qps`` and ``backend`` (Tresca), ``max_pivots`` (Lemke).
    fallback : bool
        Where the method fails or misses ``tol``, try the others of ``dim``, then the
        sliding LCP on the best answer's slip directions (:func:`fixed_slip`).

    Returns
    -------
    FrictionSolution

    Raises
    ------
    LCPError
        No method met ``tol`` (the message gives each one's residual or error).

    Examples
    --------
    >>> import numpy as np
    >>> W = np.array([[2.0, 0.0], [0.0, 1.0]])
    >>> sol = solve_friction(W, np.array([-2.0, 1.0]), mu=0.25)   # pressed, pushed: slips
    >>> sol.r.round(12).tolist(), sol.status.tolist()
    ([[1.0, -0.25]], ['slip'])
    """
    t0 = time.perf_counter()
    W, q, mu, n = _check(W, q, mu, dim)
    options = dict(options or {})
    unknown = set(options) - {k for keys in _OPTIONS.values() for k in keys}
    if unknown:
        raise ValueError(f"options: unknown keys {sorted(unknown)}; known: "
                         f"{sorted({k for keys in _OPTIONS.values() for k in keys})}")
    order = METHODS[dim]
    solver = order[0] if solver is None else solver
    if solver not in order:
        raise ValueError(f"solver must be one of {order} for dim={dim}, got {solver!r}")
    if np.all(q.reshape(n, dim)[:, 0] >= 0.0):          # nothing pressed: every contact open
        return _solution(W, q, mu, np.zeros((n, dim)), dim, tol, solver, 0, t0)
    tried = [solver] + ([m for m in order if m != solver] if fallback else [])
    # solve in units where W's mean diagonal and the deepest gap are 1: the methods'
    # own tolerances (pivots, QP backends) are absolute, and the Lemke matrix mixes W
    # with identity blocks, so only a unit problem is scale-free
    d = _mean_diagonal(W)
    ws = float(np.max(-q.reshape(n, dim)[:, 0]))
    Wu, qu = W / d, q / ws
    failures, best = [], None
    for name in tried:
        try:
            own = {k: v for k, v in options.items() if k in _OPTIONS[name]}
            r, its = _SOLVERS[name](Wu, qu, mu, dim, tol, own)
        except (LCPError, np.linalg.LinAlgError) as err:
            failures.append(f"{name}: {err}")
            continue
        sol = _solution(W, q, mu, np.asarray(r) * (ws / d), dim, tol, name, its, t0)
        if not sol.found:              # the states are right, the values within the method's tol
            better = _solution(W, q, mu, polish(Wu, qu, mu, r, dim) * (ws / d), dim, tol, name,
                               its, t0)
            sol = better if better.residual < sol.residual else sol
        if sol.found:
            return sol
        best = sol if best is None or sol.residual < best.residual else best
        failures.append(f"{name}: residual {sol.residual:.3g} > tol={tol:g}")
    # no method met tol. Where the best answer slides clearly, its slip directions are
    # right though its forces are not: the sliding LCP, of the normals alone, is solved
    # exactly where the methods' own problems degenerate (a rigid face on a stiff body)
    if fallback and best is not None:
        r = fixed_slip(Wu, qu, mu, best.r * (d / ws), dim, tol)
        if r is not None:
            sol = _solution(W, q, mu, r * (ws / d), dim, tol, "sliding", best.iterations, t0)
            if sol.found:
                return sol
            best = sol if sol.residual < best.residual else best
        failures.append("sliding: " + ("no answer at tol" if r is None else
                                       f"residual {sol.residual:.3g} > tol={tol:g}"))
    # Rows in W's null space (a rigid face's mid-segment point is the
    # mean of its neighbours) make the problem degenerate, which Lemke's pivots and
    # NSGS's sweeps suffer from; their forces can be zero: the rest decide the motion
    keep = independent_contacts(Wu, dim)
    if keep.size < n:
        rows = (keep[:, None] * dim + np.arange(dim)).ravel()
        try:
            sub = solve_friction(W[np.ix_(rows, rows)], q[rows], mu[keep], dim, solver, tol,
                                 options, fallback)
        except LCPError as err:
            failures.append(f"without the {n - keep.size} dependent contacts: {err}")
        else:
            r = np.zeros((n, dim))
            r[keep] = sub.r
            sol = _solution(W, q, mu, r, dim, tol, sub.solver, sub.iterations, t0)
            if sol.found:
                return sol
            best = sol if best is None or sol.residual < best.residual else best
    # accept the best answer only if tol is below what the problem's conditioning lets
    # any method reach (said by ``relaxed``, counted by the step)
    floor = round_off_floor(Wu) if best is not None else 0.0
    if best is not None and best.residual <= floor:
        best.found, best.relaxed = True, True
        return best
    raise LCPError("no method solved the frictional contact problem: " + "; ".join(failures)
                   + f" (its round-off floor is {floor:.3g})")


_OPTIONS = {"lemke": ("max_pivots",), "nsgs": ("max_sweeps",), "tresca": ("max_qps", "backend")}
