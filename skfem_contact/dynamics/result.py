"""The histories of a run (:class:`Result`) and their file on disk (NPZ, with a CSV beside it).

Functions
---------
save, load
    A :class:`Result` as NPZ (exact round trip) with a CSV of the scalar series
    beside it, and back. ``skfem_contact.load`` and ``skfem_contact.apps.io.load``
    are :func:`load`.
csv_columns
    The scalar series of a result, named after its contacts and bodies.

This module imports nothing else of the package: the driver (``simulate``)
and the exporters (``io``) both build on it.
"""
import json
from dataclasses import dataclass, field
import os
from pathlib import Path

import numpy as np

__all__ = ["Result", "save", "load", "csv_columns"]


@dataclass
class Result:
    """Histories of a run; index 0 is t = 0 and index ``i`` is after step ``i``.

    Attributes
    ----------
    t : (n+1,) s
    contact_force : (n+1, n_contacts) N, total normal force ``sum P`` of each contact
        over the step ending at ``t[i]``: the W-weighted force of the time element
    force_time : (n+1,) s, where each ``contact_force`` sample sits in time: the
        centroid of W, ``t[i] - (1 - theta1) dt`` (the step midpoint for gamma = 1/2)
    impulse : (n+1, n_contacts) N s, velocity-jump impulses ``sum S`` at the step's start
    energy : dict of (n+1,) J: ``kinetic``, ``strain``, ``potential`` (minus the work
        done on the bodies by the external loads, loads in time included, by moving
        obstacles and by moving supports) and ``total`` (their sum, conserved but for
        the losses of impacts and damping); the cumulative losses, J, with which
        ``total + impact + closing (+ friction) = total[0]`` to round-off (for the
        default beta = gamma = 1/2, without damping):
        ``impact``, what the normal impulses removed, ``S . (g- + g+)/2`` with ``g``
        the gap rates before and after each jump (>= 0); ``closing``, the normal
        force's ``P . (G3 - G(0))``, a loss on rows that close within a step (and a
        gain, at most ``P`` times the accepted overlap, on rows that start one
        inside it); ``friction`` (frictional scenes), the tangential forces'
        ``Pt . slip`` and impulses' ``St . (s- + s+)/2``
    energy_drift : (n+1,) the change of ``energy["total"]`` relative to the run's
        energy scale (see :attr:`energy_drift`)
    com_position, com_velocity : (n+1, n_bodies, 2) m, m/s; (n+1, n_bodies, 3) in 3D
    rotation : (n+1, n_bodies) rad; in 3D (n+1, n_bodies, 3, 3), each frame's rotation
        matrix (body frame to global, ``x = x_G + R (r0 + v)``)
    angular_velocity : (n+1, n_bodies) rad/s, spin of each floating frame; in 3D
        (n+1, n_bodies, 3), the spin vectors in the global frame
    penetration : (n+1,) m, the largest gap ``G > 0`` over the check points
    unseen_penetration : (n+1,) m, how far the nodes of ``b`` that the second pass leaves
        to the first (where the surfaces conform as meshed) stand inside ``a``'s deformed
        surface: rows do not hold them, and the strain can bend them in between ``a``'s
        check points (:func:`~skfem_contact.dynamics.system.unseen_penetration`); None in
        results saved before it was recorded
    residual : (n+1,) relative complementarity residual of each step (0 without LCP)
    crosscheck : (n+1,) with ``crosscheck=True``: the relative difference between the
        answer used (the warm start's or the backend's) and the reference solver's,
        per step (0 without LCP); the reference is Lemke, or for a Lemke run a QP
        backend (``info["crosscheck_reference"]``)
    crosscheck_backend : (n+1,) the same for the backend's own answer: where the warm
        start answered, the step is solved again with the backend alone
    solver : list of str, every solver that answered each step, in order, joined by
        "+" (e.g. "warm+daqp"; "" without LCP)
    stats : dict with ``lcp_solves``, ``impulses``, ``fallbacks``, ``steps``, ``jumps_dropped``,
        ``late_rows`` (rows that joined the LCP after its first answer), ``relaxed_lcps``
        (LCPs met only to the accepted round-off overlap, a jam, and frictional
        problems met only to their round-off floor, ``lcp.friction.round_off_floor``), and where a contact has
        friction ``stick`` and ``slip`` (check points that stuck or slipped, summed over
        the steps' force problems), ...
    friction_force : (n+1, n_contacts) N or None, the tangential force ``sum P_t`` of each
        contact over the step, along ``t = (-n_y, n_x)`` of body ``a``'s check points
        (None where no contact has friction); ``energy["friction"]`` is the work friction
        has dissipated since t = 0 (J; zeros without friction; it may dip by round-off
        of the impulses within a step, but never with ``impact``: see ``energy``)
    fields : list of snapshots (only with ``fields_every``): dicts with ``t``,
        ``step``, ``displacement`` and ``velocity`` (per body, (2, n_vertices) in m and
        m/s, global frame, rigid motion included) and ``contact`` (per contact, a
        dict of ``vertices`` of body ``a`` and their forces ``P``, N)
    body_names, contact_names : list of str, the scene's names (``info``)
    reactions : (n+1, n_bodies, 2) N ((n+1, n_bodies, 3) in 3D), the force the supports
        exert on each body over the step ending at ``t[i]`` (zero for a free body, and
        in row 0): the time element's W-weighted balance at the fixed DOFs, at
        ``force_time`` like ``contact_force`` (see :mod:`skfem_contact.dynamics.reactions`)
    momentum : (n+1, n_bodies, 2) N s, each body's linear momentum ``sum M xdot``
        over all its DOFs (``mass_total * com_velocity``); (n+1, n_bodies, 3) in 3D
    angular_momentum : (n+1, n_bodies) kg m^2/s, each body's angular momentum
        about the origin in the small-deformation kinematics: ``m x_G x xdot_G
        + J_G omega`` for a free body, ``sum_ab M_ab x_a x udot_b`` about the
        reference nodes for a supported one (see
        :mod:`skfem_contact.dynamics.reactions`; 0 for axisymmetric bodies); in 3D
        (n+1, n_bodies, 3), the vector ``m x_G x xdot_G + R J Omega`` of a free body
    final_state : State, the state at ``t[-1]``: ``simulate(..., initial_state=res.final_state)``
        continues the run (in memory only: None after :func:`load`)

    For a supported body (no floating frame) ``com_position`` and
    ``com_velocity`` are those of its displacement field, ``com + sum_ab M_ab
    u_b / m`` and ``sum_ab M_ab udot_b / m`` with the dynamics' mass on all
    DOFs, the supports' rows included (which couple to the moving nodes with a
    consistent mass); for a free body they are the frame's, the centre of mass
    by the mean-axis conditions.
    """

    t: np.ndarray
    force_time: np.ndarray
    contact_force: np.ndarray
    impulse: np.ndarray
    energy: dict
    com_position: np.ndarray
    com_velocity: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    penetration: np.ndarray
    residual: np.ndarray
    crosscheck: np.ndarray
    solver: list
    crosscheck_backend: np.ndarray = None
    unseen_penetration: np.ndarray = None
    #: (n+1, n_contacts) N: the tangential force ``sum P_t`` of each contact, along
    #: ``t = (-n_y, n_x)`` on body ``a``'s check points; None without friction
    friction_force: np.ndarray = None
    stats: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    fields: list = field(default_factory=list)
    scene: object = None
    reactions: np.ndarray = None
    momentum: np.ndarray = None
    angular_momentum: np.ndarray = None
    #: The :class:`~skfem_contact.dynamics.step.State` at ``t[-1]``: not a history, so not
    #: a field, and not written by :func:`save` (None after :func:`load`).
    final_state = None

    @property
    def energy_drift(self):
        """``(E(t) - E(0)) / E_scale`` over time, dimensionless, (n+1,).

        ``E`` is ``energy["total"]`` (J: kinetic + strain + potential, the
        potential being minus the work of the loads and gravity, so ``E`` is
        conserved without contact and damping). ``E_scale`` (J) is the largest
        energy the run held in motion or exchanged with its loads: the larger
        of the largest ``kinetic + strain`` energy reached and the largest
        ``|potential(t) - potential(0)|``. The initial energy alone is no
        scale: a drop from rest starts at ``E(0) = 0`` (``E[-1] / E[0]`` is
        then -inf), and a potential has an arbitrary zero. A run in which
        nothing moves and no load acts has ``E_scale = 0`` and a drift of 0.
        The work of moving obstacles (their force's ``P dt . rate``, an
        impulse's ``S . rate``) and of moving supports (their reaction's) is in
        the potential, so it is not part of the drift.

        Examples
        --------
        A ball dropped from rest on a rigid floor whose impact is plastic
        (a rigid body: the velocity jump stops it) ends with the fall's whole
        work lost, ``m g h``, which is also the largest kinetic energy: -1.

        >>> import skfem_contact as sc
        >>> ball = sc.RigidBody([(-1, 0), (1, 0), (1, 1), (-1, 1)], mass=2.0)
        >>> floor = sc.RigidPlane(point=(0.0, -0.05), normal=(0.0, 1.0))
        >>> scene = sc.Scene([ball], [sc.Contact(ball, floor)], gravity=(0.0, -10.0))
        >>> res = sc.simulate(scene, dt=0.01, t_end=0.2)
        >>> float(res.energy["total"][0]), round(float(res.energy_drift[-1]), 2)
        (0.0, -1.0)
        """
        E = self.energy["total"]
        moving = self.energy["kinetic"] + self.energy["strain"]
        loads = np.abs(self.energy["potential"] - self.energy["potential"][0])
        scale = max(float(moving.max(initial=0.0)), float(loads.max(initial=0.0)))
        if scale == 0.0:
            return np.zeros_like(E)
        return (E - E[0]) / scale

    @property
    def body_names(self):
        """Each body's name (``Scene.body_names``); indices for a file of an older version."""
        return list(self.info.get("body_names") or map(str, range(self.com_position.shape[1])))

    @property
    def contact_names(self):
        """Each contact's name (``Scene.contact_names``); indices for a file of an older version."""
        return list(self.info.get("contact_names") or map(str, range(self.contact_force.shape[1])))

    def save(self, path):
        """Write the histories to ``path`` (``.npz`` is added if missing); see :func:`save`."""
        return save(self, path)


# ----------------------------------------------------------------- NPZ / CSV
FORMAT = 1
_ARRAYS = ("t", "force_time", "contact_force", "impulse", "com_position", "com_velocity",
           "rotation", "angular_velocity", "penetration", "residual", "crosscheck",
           "crosscheck_backend", "reactions", "momentum", "angular_momentum", "friction_force",
           "unseen_penetration")


def _npz_path(path, must_exist=False):
    """``path`` with ``.npz`` added unless it ends in it (as ``numpy.savez`` does)."""
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a str or os.PathLike, got {path!r}")
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    if must_exist and not path.is_file():
        raise ValueError(f"path: no such file {str(path)!r}")
    if not must_exist and not path.parent.is_dir():
        raise ValueError(f"path: the folder {str(path.parent)!r} does not exist")
    return path


def _json_default(obj):
    # numpy scalars and arrays sneak into stats and info; JSON wants plain Python
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def _field_arrays(fields):
    """Snapshots as flat arrays; ragged per-contact rows are concatenated with offsets."""
    if not fields:
        return {}
    out = {"fields_t": np.array([f["t"] for f in fields], dtype=float),
           "fields_step": np.array([f["step"] for f in fields], dtype=np.int64)}
    for i in range(len(fields[0]["displacement"])):
        out[f"fields_displacement_{i}"] = np.array([f["displacement"][i] for f in fields])
        out[f"fields_velocity_{i}"] = np.array([f["velocity"][i] for f in fields])
    for k in range(len(fields[0]["contact"])):
        rows = [f["contact"][k] for f in fields]
        sizes = [len(r["vertices"]) for r in rows]
        out[f"fields_contact_{k}_offsets"] = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        out[f"fields_contact_{k}_vertices"] = np.concatenate(
            [np.asarray(r["vertices"], dtype=np.int64) for r in rows])
        out[f"fields_contact_{k}_P"] = np.concatenate([np.asarray(r["P"], dtype=float) for r in rows])
    return out


def _fields_from(data, meta):
    if not meta["n_snapshots"]:
        return []
    fields = []
    for s in range(meta["n_snapshots"]):
        contact = []
        for k in range(meta["n_contacts"]):
            a, b = data[f"fields_contact_{k}_offsets"][s:s + 2]
            contact.append(dict(vertices=data[f"fields_contact_{k}_vertices"][a:b],
                                P=data[f"fields_contact_{k}_P"][a:b]))
        fields.append(dict(
            t=float(data["fields_t"][s]), step=int(data["fields_step"][s]),
            displacement=[data[f"fields_displacement_{i}"][s] for i in range(meta["n_bodies"])],
            velocity=[data[f"fields_velocity_{i}"][s] for i in range(meta["n_bodies"])],
            contact=contact))
    return fields


def csv_columns(result):
    """``(names, columns)`` of the scalar series that :func:`save` writes to CSV.

    Per contact named ``C`` (``result.contact_names``): ``force_C`` (N),
    ``impulse_C`` (N s), with friction ``friction_C`` (N, :attr:`Result.friction_force`);
    per body named ``B`` (``result.body_names``):
    ``com_x_B``, ``com_y_B`` (m), ``vcom_x_B``, ``vcom_y_B`` (m/s),
    ``rotation_B`` (rad), ``angular_velocity_B`` (rad/s); and ``t``,
    ``force_time`` (s), ``energy_*`` (J), ``energy_drift`` (-),
    ``penetration`` (m), ``residual``.

    Examples
    --------
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> names, cols = csv_columns(sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5))
    >>> names[2:4], cols.shape
    (['force_bar 1-bar 2', 'impulse_bar 1-bar 2'], (11, 26))
    """
    cols = {"t": result.t, "force_time": result.force_time}
    for k, name in enumerate(result.contact_names):
        cols[f"force_{name}"] = result.contact_force[:, k]
        cols[f"impulse_{name}"] = result.impulse[:, k]
        if result.friction_force is not None:
            cols[f"friction_{name}"] = result.friction_force[:, k]
    for key, val in result.energy.items():
        cols[f"energy_{key}"] = val
    cols["energy_drift"] = result.energy_drift
    cols["penetration"], cols["residual"] = result.penetration, result.residual
    axes = "xyz"[:result.com_position.shape[2]]
    for i, name in enumerate(result.body_names):
        for c, ax in enumerate(axes):
            cols[f"com_{ax}_{name}"] = result.com_position[:, i, c]
        for c, ax in enumerate(axes):
            cols[f"vcom_{ax}_{name}"] = result.com_velocity[:, i, c]
        if result.rotation.ndim == 2:
            cols[f"rotation_{name}"] = result.rotation[:, i]
            cols[f"angular_velocity_{name}"] = result.angular_velocity[:, i]
            continue
        # 3D: the rotation matrix entry by entry (R_xy: row x, column y), the spin vector
        for r, ra in enumerate(axes):
            for c, ca in enumerate(axes):
                cols[f"rotation_{ra}{ca}_{name}"] = result.rotation[:, i, r, c]
        for c, ax in enumerate(axes):
            cols[f"angular_velocity_{ax}_{name}"] = result.angular_velocity[:, i, c]
    return list(cols), np.column_stack(list(cols.values()))


def save(result, path):
    """Write the histories of ``result`` to ``path`` (NPZ) and a CSV beside it.

    Parameters
    ----------
    result : Result
        From :func:`skfem_contact.simulate`.
    path : str or pathlib.Path
        File name in an existing folder; ``.npz`` is added unless it ends in
        it, as ``numpy.savez`` does (``"run"`` writes ``run.npz``). The CSV goes
        to the NPZ's name with ``.csv`` instead: one header line of
        comma-separated names (see :func:`csv_columns`), then one row per
        recorded step, SI units.

    Returns
    -------
    (pathlib.Path, pathlib.Path)
        The NPZ and CSV files written.

    Raises
    ------
    ValueError
        If the folder of ``path`` does not exist.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import skfem_contact as sc
    >>> from skfem_contact.apps.paper import bar_scene
    >>> res = sc.simulate(bar_scene(4), dt=2e-6, t_end=2e-5)
    >>> npz, csv = res.save(pathlib.Path(tempfile.mkdtemp()) / "bars")
    >>> npz.name, csv.name, bool((sc.load(npz).contact_force == res.contact_force).all())
    ('bars.npz', 'bars.csv', True)
    """
    path = _npz_path(path)
    meta = dict(format=FORMAT, energy_keys=list(result.energy),
                n_bodies=int(result.com_position.shape[1]),
                n_contacts=int(result.contact_force.shape[1]), n_snapshots=len(result.fields))
    arrays = {name: np.asarray(getattr(result, name)) for name in _ARRAYS
              if getattr(result, name) is not None}
    arrays.update({f"energy_{k}": np.asarray(v) for k, v in result.energy.items()})
    arrays["solver"] = np.array(result.solver, dtype=str)
    arrays.update(_field_arrays(result.fields))
    arrays["stats"] = np.array(json.dumps(result.stats, default=_json_default))
    arrays["info"] = np.array(json.dumps(result.info, default=_json_default))
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    names, table = csv_columns(result)
    csv = path.with_suffix(".csv")
    np.savetxt(csv, table, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    return path, csv


def load(path):
    """Read a file written by :func:`save` back into a :class:`Result`.

    Parameters
    ----------
    path : str or pathlib.Path
        An existing ``.npz`` file, with or without its ``.npz`` (as given to :func:`save`).

    Returns
    -------
    Result
        Arrays equal to the saved ones bit for bit, ``fields`` if they were
        recorded, and ``scene=None`` (a scene is code, not data): plots and
        exports that need meshes want the in-memory result of ``simulate``.

    Raises
    ------
    ValueError
        If the file is missing or was not written by :func:`save`.

    Examples
    --------
    See :func:`save`.
    """
    path = _npz_path(path, must_exist=True)
    with np.load(path, allow_pickle=False) as data:
        if "meta" not in data.files:
            raise ValueError(f"path: {str(path)!r} was not written by skfem_contact.save")
        meta = json.loads(str(data["meta"]))
        info = json.loads(str(data["info"]))
        if "labels" in info:   # JSON turned the label tuples into lists
            info["labels"] = [tuple(lab) for lab in info["labels"]]
        return Result(**{name: data[name] for name in _ARRAYS if name in data.files},
                      energy={k: data[f"energy_{k}"] for k in meta["energy_keys"]},
                      solver=[str(s) for s in data["solver"]],
                      stats=json.loads(str(data["stats"])), info=info,
                      fields=_fields_from(data, meta), scene=None)
