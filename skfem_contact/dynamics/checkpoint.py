"""Checkpoints of long runs: the histories appended, the state replaced atomically.

A checkpoint is two files. The *head* at ``path`` holds the step state, the
energy guard, the fingerprint and how many bytes of the history file are
valid; it is rewritten whole at every write (its size does not depend on the
run length) to a temporary file that is flushed, synced and renamed over the
old one. The *history* beside it, ``<path>.<run>.hist``, holds the recorded
rows and field snapshots: each write appends one pickled chunk with the steps
since the previous write, so a write costs the same at step 100 and at step
10^6. A write appends first and replaces the head second, so a run killed
mid-write leaves the previous head, which ignores what was appended after the
length it records. Checkpoints are pickles: load only files you wrote yourself.

A run resumes only with the inputs it was written with: the checkpoint keeps
a fingerprint (:func:`fingerprint`) of everything that changes the answer,
and a mismatch is refused.
"""
import dataclasses
import functools
import hashlib
import inspect
import os
import pickle
import secrets
import types

import numpy as np
import scipy.sparse as sp

#: 4: the energy guard in the payload keeps the push-out work (older guards lack it);
#: 5: a 2D row keeps its state's momentum sums, COM and rigid velocities, from which the
#: run's result gives its COM and momenta (older rows hold those themselves)
VERSION = 5


def fingerprint(scene, info, settings=None, geom=None):
    """A hash of everything that determines a run.

    What enters:

    - the whole scene, walked attribute by attribute: every body (mesh nodes,
      elements and named boundaries, material, model, thickness, velocities,
      mass kind, supports with their components, body force, traction
      values, rotation, damping, name), every contact (its surfaces, check
      points, name and target) and every obstacle (position, normal, radius,
      velocity, ...); cached derived matrices are left out, they follow;
    - user callables (an ``ImplicitSurface``'s ``g`` and ``grad``, a custom
      obstacle's methods): their byte code and constants, default arguments,
      closure values and the module globals they name (values, or the name of
      a module or class), recursively;
    - a probe: the contact rows at t = 0 (``geom``), the values the callables
      give at the check points, and every body's assembled ``K`` and ``M`` (a
      user's stiffness or mass form is hashed through what it assembles);
    - the time step, ``beta``, ``gamma`` (``info``) and the solver settings
      (``settings``: solver, tol, its options, crosscheck, jumps, search, ...).

    What cannot be seen: a callable that reads state it is not given and that
    is not a module global it names (a file, a random generator, an attribute
    of an object that is itself only reachable through a C extension). Such a
    run should not be resumed. An object this walk does not know is hashed by
    its ``repr``; where that holds an address (``<... at 0x...>``) the
    fingerprint differs from run to run and resuming is refused: the safe side.
    """
    h = _Hasher()
    h.feed(scene)
    h.feed([(b.K_full, b.M_full) for b in scene.bodies])
    h.feed((info["dt"], info["beta"], info["gamma"], settings))
    if geom is not None:
        h.feed((geom.G0, geom.D, geom.DG, geom.rate, geom.contact_of_row, geom.check))
    return h.hexdigest()


class _Hasher:
    """Feeds objects into a sha256 by structure; a repeated object is a back-reference."""

    #: how deep module globals named by user code are followed
    GLOBAL_DEPTH = 3

    def __init__(self):
        self._h = hashlib.sha256()
        self._seen = {}
        self._keep = []             # what was seen stays alive: its id stays unique
        self._depth = 0

    def hexdigest(self):
        return self._h.hexdigest()

    def _tag(self, *parts):
        self._h.update(repr(parts).encode())

    def feed(self, obj):
        if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
            self._tag("v", type(obj).__name__, obj)     # repr of a float round-trips exactly
            return
        if isinstance(obj, np.generic):
            self._tag("g", obj.dtype.str, obj.item())
            return
        if isinstance(obj, np.ndarray):
            self._array(obj)
            return
        if isinstance(obj, (types.ModuleType, type)):
            self._tag("n", getattr(obj, "__module__", ""), getattr(obj, "__qualname__", obj.__name__))
            return
        key = id(obj)
        if key in self._seen:
            self._tag("ref", self._seen[key])
            return
        self._seen[key] = len(self._seen)
        self._keep.append(obj)
        if sp.issparse(obj):
            A = obj.tocsr()
            self._tag("sparse", A.shape)
            for a in (A.indptr, A.indices, A.data):
                self._array(a)
        elif isinstance(obj, (dict, types.MappingProxyType)):    # a frozen body's are proxies
            self._tag("dict", len(obj))
            for k in sorted(obj, key=repr):
                self.feed(k)
                self.feed(obj[k])
        elif isinstance(obj, (list, tuple)):
            self._tag(type(obj).__name__, len(obj))
            for x in obj:
                self.feed(x)
        elif isinstance(obj, (set, frozenset)):
            self._tag("set", len(obj))
            for x in sorted(obj, key=repr):
                self.feed(x)
        elif isinstance(obj, functools.partial):
            self._tag("partial")
            self.feed((obj.func, obj.args, obj.keywords))
        elif isinstance(obj, types.FunctionType):
            self._function(obj)
        elif isinstance(obj, types.MethodType):
            self._tag("method")
            self.feed(obj.__func__)
            self.feed(obj.__self__)
        elif isinstance(obj, types.CodeType):
            self._code(obj)
        elif isinstance(obj, (types.BuiltinFunctionType, np.ufunc)):
            self._tag("builtin", getattr(obj, "__module__", None), getattr(obj, "__qualname__", obj.__name__))
        elif _is_mesh(obj):
            self._tag("mesh", type(obj).__name__)
            self.feed((obj.p, obj.t, dict(obj.boundaries or {}), dict(obj.subdomains or {})))
        elif type(obj).__module__.split(".")[0] == "skfem":
            # a basis or an element: fixed by its type and the mesh, which is fed
            self._tag("skfem", type(obj).__module__, type(obj).__qualname__)
        elif dataclasses.is_dataclass(obj):
            self._tag("dataclass", type(obj).__module__, type(obj).__qualname__)
            for f in dataclasses.fields(obj):
                self.feed(f.name)
                self.feed(getattr(obj, f.name))
        elif hasattr(obj, "__dict__"):
            self._object(obj)
        else:
            self._tag("repr", type(obj).__qualname__, repr(obj))

    def _array(self, a):
        self._tag("array", a.dtype.str, a.shape)
        if a.dtype == object:
            for x in a.ravel():
                self.feed(x)
        else:
            self._h.update(np.ascontiguousarray(a).tobytes())

    def _object(self, obj):
        cls = type(obj)
        self._tag("object", cls.__module__, cls.__qualname__)
        if not cls.__module__.startswith("skfem_contact"):
            # a user's class: its methods are part of what it computes
            for klass in cls.__mro__:
                if klass is object or klass.__module__.startswith("skfem_contact"):
                    continue
                for name, attr in sorted(vars(klass).items()):
                    if isinstance(attr, (types.FunctionType, staticmethod, classmethod, property)):
                        self.feed(name)
                        self.feed(getattr(attr, "__func__", getattr(attr, "fget", attr)))
        for name, value in sorted(vars(obj).items()):
            if isinstance(inspect.getattr_static(cls, name, None), functools.cached_property):
                continue        # derived from the rest (matrices, bases): it follows
            if name == "_frozen":
                continue        # whether a run has taken it: not an input
            self.feed(name)
            self.feed(value)

    def _function(self, f):
        self._tag("function", f.__module__, f.__qualname__)
        self._code(f.__code__)
        self.feed((f.__defaults__, f.__kwdefaults__))
        self.feed(tuple(_cell(c) for c in (f.__closure__ or ())))
        if self._depth < self.GLOBAL_DEPTH:
            self._depth += 1
            try:
                g = f.__globals__
                for name in sorted(_global_names(f.__code__)):
                    if name in g:
                        self.feed(name)
                        self.feed(g[name])
            finally:
                self._depth -= 1

    def _code(self, co):
        self._tag("code", co.co_names, co.co_varnames, co.co_freevars)
        self._h.update(co.co_code)
        for c in co.co_consts:
            self.feed(c)


def _cell(cell):
    try:
        return cell.cell_contents
    except ValueError:              # an empty cell
        return "<empty cell>"


def _global_names(co):
    names = set(co.co_names)
    for c in co.co_consts:
        if isinstance(c, types.CodeType):
            names |= _global_names(c)
    return names


def _is_mesh(obj):
    try:
        from skfem import Mesh
    except ImportError:             # pragma: no cover
        return False
    return isinstance(obj, Mesh)


class Checkpoint:
    """The checkpoint of one run at ``path``: reads it back, appends to it.

    One object per run owns the bookkeeping of what is already on disk (the
    rows, snapshots and history bytes written so far), so that each
    :meth:`write` appends only what is new.

    Parameters
    ----------
    path : str or os.PathLike
        The head file; the history goes beside it.
    fingerprint : str
        :func:`fingerprint` of the run; :meth:`read` refuses a head written with another.
    """

    def __init__(self, path, fingerprint):
        self.path = os.fspath(path)
        self.fingerprint = fingerprint
        # a fresh run appends to a history of its own: the previous run's head and
        # history stay valid until this run's first head replaces them
        self._history = f"{self.path}.{secrets.token_hex(6)}.hist"
        self._rows = self._fields = self._bytes = 0
        self._tidy = False          # whether histories no head names were deleted

    def read(self):
        """The state and histories of the checkpoint, to continue from.

        Returns
        -------
        dict
            ``state``, ``guard``, and the lists ``rows`` and ``fields`` of the
            whole run so far.

        Raises
        ------
        ValueError
            If the head has another format version or fingerprint, or its
            history is missing, damaged or does not match it.
        """
        with open(self.path, "rb") as fh:
            head = pickle.load(fh)
        if not isinstance(head, dict) or head.get("version") != VERSION:
            version = head.get("version") if isinstance(head, dict) else None
            raise ValueError(f"checkpoint: {self.path} has format version {version}, "
                             f"expected {VERSION}")
        if head["fingerprint"] != self.fingerprint:
            raise ValueError(f"checkpoint: {self.path} was written for a different scene or settings "
                             "(every input that changes the answer is compared: bodies, loads, "
                             "supports, contacts, obstacles and their functions, dt, solver settings)")
        history = os.path.join(os.path.dirname(self.path), head["history"])
        rows, fields = _read_history(history, head["bytes"])
        if (len(rows), len(fields)) != (head["rows"], head["fields"]):
            raise ValueError(f"checkpoint: the history {history} holds {len(rows)} rows and "
                             f"{len(fields)} snapshots, its head {self.path} says "
                             f"{head['rows']} and {head['fields']}")
        self._history, self._bytes = history, head["bytes"]
        self._rows, self._fields = len(rows), len(fields)
        return dict(state=head["state"], guard=head["guard"], rows=rows, fields=fields)

    def write(self, state, rows, fields, guard):
        """Append the ``rows`` and ``fields`` not yet written, then replace the head.

        ``rows`` and ``fields`` are the run's whole lists (they only grow); the
        bytes written are those of the steps since the previous write plus the
        head, whatever the run's length.
        """
        chunk = dict(rows=rows[self._rows:], fields=fields[self._fields:])
        with open(self._history, "ab") as fh:
            fh.truncate(self._bytes)        # what a killed write appended past the head's length
            pickle.dump(chunk, fh, protocol=pickle.HIGHEST_PROTOCOL)
            fh.flush()
            os.fsync(fh.fileno())
            size = os.fstat(fh.fileno()).st_size
        _replace(self.path, dict(version=VERSION, fingerprint=self.fingerprint, state=state,
                                 guard=guard, history=os.path.basename(self._history), bytes=size,
                                 rows=len(rows), fields=len(fields)))
        self._bytes, self._rows, self._fields = size, len(rows), len(fields)
        if not self._tidy:
            self._remove_other_histories()
            self._tidy = True

    def _remove_other_histories(self):
        """Delete the other histories at this path: the head names only ours (those of
        earlier runs, and of a fresh run killed before its first head)."""
        folder, name = os.path.split(self.path)
        ours = os.path.basename(self._history)
        for entry in os.listdir(folder or "."):
            token = entry[len(name) + 1:-len(".hist")]
            if entry != ours and entry.startswith(name + ".") and entry.endswith(".hist") \
                    and len(token) == 12 and all(c in "0123456789abcdef" for c in token):
                os.remove(os.path.join(folder, entry))


def _read_history(path, length):
    """The rows and snapshots of the first ``length`` bytes of a history file."""
    rows, fields = [], []
    try:
        fh = open(path, "rb")
    except FileNotFoundError:
        raise ValueError(f"checkpoint: its history {path} is missing") from None
    with fh:
        while fh.tell() < length:
            try:
                chunk = pickle.load(fh)
            except (pickle.UnpicklingError, EOFError) as err:
                raise ValueError(f"checkpoint: its history {path} is damaged at byte "
                                 f"{fh.tell()} of {length}: {err}") from None
            rows += chunk["rows"]
            fields += chunk["fields"]
        if fh.tell() != length:
            raise ValueError(f"checkpoint: the history {path} does not end where its head says")
    return rows, fields


def _replace(path, obj):
    """Pickle ``obj`` to ``path`` atomically: a synced temporary file renamed over it."""
    tmp = f"{path}.tmp.{os.getpid()}"
    try:
        with open(tmp, "wb") as fh:
            pickle.dump(obj, fh, protocol=pickle.HIGHEST_PROTOCOL)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
