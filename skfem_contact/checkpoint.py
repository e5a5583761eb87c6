"""Checkpoints of long runs: written atomically, read back to resume.

A checkpoint holds the step state and the histories recorded so far. It is
written to a temporary file that is flushed, synced and then renamed over the
old one, so a run killed mid-write leaves the previous checkpoint intact.
Checkpoints are pickles: load only files you wrote yourself.
"""
import hashlib
import os
import pickle

import numpy as np

VERSION = 1


def fingerprint(scene, info, extra=()):
    """A hash of everything that determines a run: meshes, bodies, contacts, settings."""
    h = hashlib.sha256()
    for b in scene.bodies:
        for arr in (b.mesh.p, b.mesh.t, b.velocity):
            h.update(np.ascontiguousarray(arr).tobytes())
        h.update(repr((b.material, b.model, b.thickness, b.angular_velocity, b.mass_kind,
                       sorted(b.supports), b.rotation, b.damping)).encode())
    for c in scene.contacts:
        h.update(np.ascontiguousarray(c.check_vertices).tobytes())
        h.update(repr((scene.index(c.a), repr(c.b))).encode())
    h.update(repr((scene.gravity is None or tuple(scene.gravity), info["dt"], info["beta"],
                   info["gamma"], tuple(extra))).encode())
    return h.hexdigest()


def write(path, payload):
    """Write ``payload`` to ``path`` atomically."""
    path = os.fspath(path)
    tmp = f"{path}.tmp.{os.getpid()}"
    with open(tmp, "wb") as fh:
        pickle.dump(dict(payload, version=VERSION), fh, protocol=pickle.HIGHEST_PROTOCOL)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def read(path, expected_fingerprint):
    """Read a checkpoint, refusing one written for another scene or setting."""
    with open(path, "rb") as fh:
        payload = pickle.load(fh)
    if payload.get("version") != VERSION:
        raise ValueError(f"checkpoint: {path} has format version {payload.get('version')}, "
                         f"expected {VERSION}")
    if payload["fingerprint"] != expected_fingerprint:
        raise ValueError(f"checkpoint: {path} was written for a different scene or settings")
    return payload
