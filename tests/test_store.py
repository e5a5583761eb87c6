"""Stored and derived results: the nodal stress through skfem's projection, appended checkpoints."""
import dataclasses
import pickle

import numpy as np
import pytest
import skfem

import skfem_contact as sc
from skfem_contact.dynamics import checkpoint as ckpt_module
from skfem_contact.apps import io, paper
from skfem_contact.model.meshes import bar

MAT = sc.Material(E=1000.0, nu=0.3, rho=1.0)


# ------------------------------------------------------- stress projection
def _rectangle(kind, r0=0.0):
    """A 2 x 1 rectangle of quadratic elements (straight edges: an affine map per cell)."""
    xs, ys = np.linspace(r0, r0 + 2.0, 5), np.linspace(0.0, 1.0, 3)
    lin = skfem.MeshTri1.init_tensor(xs, ys) if kind == "T2" else bar(2.0, 1.0, 4, 2, origin=(r0, 0.0))
    return (skfem.MeshTri2 if kind == "T2" else skfem.MeshQuad2).from_mesh(lin)


def _at_rest_with(body, u):
    """A result of ``body`` at rest whose last snapshot has the displacement ``u`` (2, n)."""
    res = sc.simulate(sc.Scene([body]), dt=1e-2, t_end=2e-2, fields_every=1)
    snap = dict(res.fields[-1], displacement=[u])
    return dataclasses.replace(res, fields=res.fields[:-1] + [snap])


# (u_x, u_y) and its strain (e_xx, e_yy, e_xy) at (x, y): a displacement in the element
# space whose stress lies in it too, not affine (a row-sum lumped projection fails on each)
FIELDS = {
    "T2": (lambda x, y: (x**2, 2 * x * y), lambda x, y: (2 * x, 2 * x, y)),
    "Q2": (lambda x, y: (x**2 * y, 2 * x * y**2), lambda x, y: (2 * x * y, 4 * x * y, 0.5 * x**2 + y**2)),
    "axi": (lambda r, z: (r**2, 0.0 * r), lambda r, z: (2 * r, 0.0 * r, 0.0 * r)),
}


@pytest.mark.parametrize("kind,model", [("T2", "plane_strain"), ("Q2", "plane_stress"),
                                        ("T2", "axisymmetric")])
def test_a_stress_in_the_element_space_is_reproduced_at_every_node(kind, model):
    """The L2 projection of a field of the space is that field: the nodal stress must
    equal the exact stress at every node (axisymmetric: the hoop strain is ``u_r / r``)."""
    axi = model == "axisymmetric"
    mesh = _rectangle(kind, r0=0.5 if axi else 0.0)
    body = sc.ElasticBody(mesh, MAT, model=model, thickness=None if axi else 1.0)
    field, strain = FIELDS["axi" if axi else kind]
    x, y = mesh.p
    a = 1e-3
    s = io.nodal_stress(_at_rest_with(body, a * np.vstack(field(x, y))), -1, 0)
    exx, eyy, exy = (a * e for e in strain(x, y))
    ezz = a * field(x, y)[0] / x if axi else 0.0 * x
    lam, mu = MAT.lame(model)
    tr = exx + eyy + ezz
    exact = dict(xx=lam * tr + 2 * mu * exx, yy=lam * tr + 2 * mu * eyy, xy=2 * mu * exy,
                 zz=0.0 * x if model == "plane_stress" else lam * tr + 2 * mu * ezz)
    scale = np.abs(exact["xx"]).max()
    assert scale > 0.0 and np.ptp(exact["xx"]) > 0.5 * scale      # really not constant
    for key, ref in exact.items():
        assert np.abs(s[key] - ref).max() <= 1e-10 * scale, key


# ------------------------------------------------------------- checkpoints
def _bars(**kw):
    """The paper's bars (4 elements in bar 1) for 200 steps, a snapshot every 5."""
    dt = paper.cfl_dt(4)
    return sc.simulate(paper.bar_scene(4), dt=dt, t_end=200 * dt, fields_every=5, **kw)


def _written():
    """Bytes this process has passed to write(2) so far (Linux), or None."""
    try:
        with open("/proc/self/io") as fh:
            return int(next(line for line in fh if line.startswith("wchar:")).split()[1])
    except (OSError, StopIteration):
        return None


def _assert_same_result(a, b):
    for name in ("t", "contact_force", "impulse", "com_position", "com_velocity", "rotation",
                 "angular_velocity", "penetration", "residual"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for key in b.energy:
        assert np.array_equal(a.energy[key], b.energy[key]), key
    assert a.solver == b.solver and len(a.fields) == len(b.fields)
    for fa, fb in zip(a.fields, b.fields):
        assert fa["step"] == fb["step"]
        assert all(np.array_equal(x, y) for x, y in zip(fa["displacement"], fb["displacement"]))
        assert all(np.array_equal(x["P"], y["P"]) for x, y in zip(fa["contact"], fb["contact"]))


def test_the_bytes_written_per_checkpoint_do_not_grow_with_the_run(tmp_path):
    """Each write appends the steps since the last one: the 20th costs what the 2nd does.

    On main every write re-pickled the whole history: the k-th wrote k times as much.
    Measured as all bytes this process writes between two checkpoint steps (the
    run writes nothing else), so no file the checkpoint might rewrite is missed.
    """
    if _written() is None:
        pytest.skip("needs /proc/self/io (Linux) to count the bytes written")
    every, marks = 10, []

    def mark(state, report):
        if state.step % every == 0:          # just after that step's checkpoint write
            marks.append(_written())

    _bars(checkpoint=tmp_path / "run.ckpt", every=every, callback=mark)
    per_write = np.diff(marks)               # the writes at steps 20, 30, ..., 200
    assert per_write.size == 19 and per_write.min() > 0
    assert per_write.max() <= 1.2 * per_write.min(), per_write


def test_a_killed_write_then_resume_gives_exactly_the_uninterrupted_run(tmp_path, monkeypatch):
    """Interrupted at step 37 (head at 30); the resumed run's write at 40 dies after
    appending garbage to the history; the next resume cuts it off and ends bit for bit
    where the uninterrupted run does, field snapshots included, in memory and on disk."""
    full, path = _bars(), tmp_path / "run.ckpt"

    def interrupt(state, report):
        if state.step == 37:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _bars(checkpoint=path, every=10, callback=interrupt)
    with monkeypatch.context() as m:
        def dying_dump(obj, fh, protocol=None):
            fh.write(b"partial garbage")
            raise OSError("killed")
        m.setattr(ckpt_module.pickle, "dump", dying_dump)
        with pytest.raises(OSError):
            _bars(checkpoint=path, every=10, resume=True)
    resumed = _bars(checkpoint=path, every=10, resume=True)
    _assert_same_result(resumed, full)
    # the history on disk too: a resume at the end step takes every row and snapshot from it
    _assert_same_result(_bars(checkpoint=path, every=10, resume=True), full)


def test_a_fresh_run_killed_before_its_first_write_keeps_the_old_checkpoint(tmp_path, monkeypatch):
    """A fresh run over an old checkpoint writes its own history: until its first head
    replaces the old one, the old checkpoint stays whole and resumable; after it,
    the old history is deleted."""
    dt, path = paper.cfl_dt(4), tmp_path / "run.ckpt"
    short = dict(dt=dt, t_end=40 * dt, fields_every=5, checkpoint=path, every=10)
    sc.simulate(paper.bar_scene(4), **short)
    old = sorted(p.name for p in tmp_path.glob("run.ckpt.*.hist"))
    with monkeypatch.context() as m:
        m.setattr(ckpt_module.pickle, "dump", lambda *a, **k: (_ for _ in ()).throw(OSError("killed")))
        with pytest.raises(OSError):
            sc.simulate(paper.bar_scene(4), **short)
    resumed = _bars(checkpoint=path, every=10, resume=True)
    _assert_same_result(resumed, _bars())
    assert len(old) == 1 and sorted(p.name for p in tmp_path.glob("run.ckpt.*.hist")) == old
    sc.simulate(paper.bar_scene(4), **short)                 # fresh: its own history only
    new = sorted(p.name for p in tmp_path.glob("run.ckpt.*.hist"))
    assert len(new) == 1 and new != old


def test_a_checkpoint_of_the_old_format_is_refused(tmp_path):
    path = tmp_path / "run.ckpt"
    from skfem_contact.dynamics.checkpoint import VERSION
    for old in (2, VERSION - 1):        # the one before: its energy guard lacks the push-out work
        with open(path, "wb") as fh:
            pickle.dump(dict(version=old, fingerprint="", state=None, rows=[], fields=[]), fh)
        with pytest.raises(ValueError, match=f"checkpoint: .* format version {old}, expected {VERSION}"):
            _bars(checkpoint=path, resume=True)


def test_a_damaged_history_is_refused(tmp_path):
    path = tmp_path / "run.ckpt"
    _bars(checkpoint=path, every=50)
    (hist,) = tmp_path.glob("run.ckpt.*.hist")
    data = bytearray(hist.read_bytes())
    data[len(data) // 2:] = b"\0" * (len(data) - len(data) // 2)
    hist.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="checkpoint: its history .* is damaged"):
        _bars(checkpoint=path, resume=True)
    hist.unlink()
    with pytest.raises(ValueError, match="checkpoint: its history .* is missing"):
        _bars(checkpoint=path, resume=True)
