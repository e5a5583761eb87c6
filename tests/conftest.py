"""Helpers and bounds shared by the test files: ``from conftest import ...``.

pytest puts this folder on ``sys.path`` (as for ``scene_strategies``), so
the names below are plain imports, one definition for every file that uses
them. What a single file needs stays in that file.

Bounds (each relative, so that a scene rescaled by 1e6 is held to the same)
---------------------------------------------------------------------------
PEN_EXACT
    Penetration over the element size ``h`` at the contact where the
    linearised gap is exact (translation only, straight targets): round-off.
ROT
    Penetration over ``v_max dt`` (:func:`motion_dt`) added where rotation,
    sliding over the target's nodes or convex corners make the linearised gap
    of a step legitimately miss O(dt) of the motion (observed <= 5e-3).
ENERGY_RISE
    Rise of the total energy over the scene's energy scale (its initial or
    natural energy; each file says which).
TOL
    Relative complementarity residual every LCP solve must reach, the
    default ``tol`` of ``simulate`` and ``solve_lcp``.
"""
import dataclasses

import numpy as np

import skfem_contact as sc

PEN_EXACT = 1e-9          # x h (observed <= 2e-14 h)
ROT = 2e-2                # x v_max dt
ENERGY_RISE = 1e-3        # x the scene's energy scale
TOL = 1e-8

#: the rigid floor ``y <= 0``
FLOOR = sc.RigidPlane(point=(0.0, 0.0), normal=(0.0, 1.0))
#: a material whose wave speed, mass density and stiffness are all 1
UNIT = sc.Material(E=1.0, nu=0.0, rho=1.0)


def planted(M, rng, frac_active=0.5, frac_degenerate=0.0):
    """An LCP right-hand side with a known solution: ``q, z*, w*`` with ``w* = M z* + q``.

    Parameters
    ----------
    M : (n, n) ndarray
    rng : numpy.random.Generator
    frac_active : float
        Probability that an index is active (``z*_i > 0 = w*_i``); one index,
        drawn at random, is always active, so that ``q`` has a negative entry
        when ``M`` moves it.
    frac_degenerate : float
        Probability that an index other than that one has ``z*_i = w*_i = 0``
        (a degenerate basis).

    Returns
    -------
    q, z, w : (n,) ndarrays
    """
    n = M.shape[0]
    act = rng.random(n) < frac_active
    first = rng.integers(n)
    act[first] = True
    z = np.where(act, rng.random(n) + 0.1, 0.0)
    w = np.where(act, 0.0, rng.random(n) + 0.1)
    deg = rng.random(n) < frac_degenerate
    deg[first] = False
    z[deg], w[deg] = 0.0, 0.0
    return w - M @ z, z, w


def rotated(mesh, angle, about=(0.0, 0.0)):
    """The mesh turned by ``angle`` (rad) about the point ``about``, its boundaries kept."""
    c, s = np.cos(angle), np.sin(angle)
    about = np.asarray(about, float)[:, None]
    return dataclasses.replace(mesh, doflocs=about + np.array([[c, -s], [s, c]]) @ (mesh.doflocs - about))


def motion_dt(res):
    """``v_max dt``, m: the largest distance a point travels in one step of the run
    ``res`` (the fastest COM speed plus the largest spin x body size)."""
    sizes = np.array([b.size for b in res.scene.bodies])
    w = res.angular_velocity          # (n+1, n_bodies) in 2D, spin vectors (n+1, n_bodies, 3) in 3D
    spin = np.abs(w) if w.ndim == 2 else np.linalg.norm(w, axis=2)
    v = np.linalg.norm(res.com_velocity, axis=2).max() + (spin * sizes).max()
    return v * res.info["dt"]
