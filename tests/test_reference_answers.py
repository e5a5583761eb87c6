"""Today's answers, stored: a change that is meant to be exact (performance work,
refactoring) must leave them alone to 1e-12.

The references are not a correctness check (the other tests compare with exact
solutions, Hertz and conservation laws); they pin the numbers those tests
accepted, so that "no change in any answer" is tested rather than claimed. Each
array is compared relative to its own largest value.

``tests/data/reference_answers.json`` records the commit and package versions it
was written with. Write it again only for a change that is meant to move the
answers, and say so in the commit::

    OMP_NUM_THREADS=1 python tests/test_reference_answers.py
"""
import json
import pathlib
import subprocess
import sys
import warnings

import numpy as np
import pytest

from skfem_contact.apps import paper, study
from skfem_contact.model import meshes

DATA = pathlib.Path(__file__).with_name("data") / "reference_answers.json"
RTOL = 1e-12
# The sphere's contact-force history is sensitive to round-off beyond 1e-12: its gap rows
# open and close on one step or the next at the edge of the contact patch, and a 1-ulp
# change of the impact velocity moves the history by several 1e-12 of its peak on code that
# is otherwise the same. Such an array is held to its own measured twin spread (the run
# with v0 one ulp up), times TWIN_FACTOR, instead of 1e-12 (a finding, reported in the
# CHANGELOG: 1e-12 there would test the summation order, not the answer).
TWIN_SENSITIVE = ("sphere paper 0.1: contact_force",)
TWIN_FACTOR = 10.0


def _study_specs():
    """One row of every kind the study sweeps (the quick study's cases and switches)."""
    s = study._spec
    specs = [s("bars", "CFL 1, refine", "n1=8", n=8, cfl=1.0),
             s("bars", "CFL 1, refine", "n1=32", n=32, cfl=1.0),
             s("bars", "fixed dt (CFL 1 at n1=8), refine", "n1=32", n=32, dt=paper.cfl_dt(8)),
             s("bars", "lumped mass, CFL 1", "n1=16", n=16, cfl=1.0, mass="lumped"),
             s("bars", "LCP solver", "lemke", n=16, cfl=1.0, solver="lemke"),
             s("bars", "paper beta=0.25", "n1=16 CFL 2", n=16, cfl=2.0, beta=0.25),
             s("bars", "CFL 1, refine", "n1=32", n=32, cfl=1.0, impact="redistribution"),
             s("wall", "CFL 1, refine", "n=16", n=16, cfl=1.0),
             s("wall", "jumps off", "n=16", n=16, cfl=1.0, jumps=False),
             s("wall", "CFL 1, refine", "n=16", n=16, cfl=1.0, impact="redistribution"),
             s("sphere", "mesh", "paper mesh", h="paper", dt=2e-3)]
    for k, x in enumerate(specs):
        x["id"] = k
    return specs


ERRORS = ("force_rms", "peak_error", "duration_error", "energy_drift", "max_penetration")


def _histories(res):
    return dict(contact_force=res.contact_force, energy=res.energy["total"],
                com_velocity=res.com_velocity)


def _sphere(v0=0.1):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res, _ = paper.run_sphere(meshes.half_disk_paper(paper.SPHERE["R"]), v0, "paper mesh",
                                  crosscheck=False)
    return {f"sphere paper 0.1: {k}": np.asarray(v, dtype=float) for k, v in _histories(res).items()}


def compute():
    """``{name: array}``: the paper's bars (Fig. 4 meshes, both impact laws), the
    sphere on the paper mesh (Table 1, v0 = 0.1), and the study's error columns."""
    out = {}
    for n1, impact in ((10, "jumps"), (40, "jumps"), (40, "redistribution")):
        res, _ = paper.run_bars(n1, crosscheck=False, impact=impact)
        out.update({f"bars {n1} {impact}: {k}": v for k, v in _histories(res).items()})
    out.update(_sphere())
    rows = study.run_study(_study_specs(), workers=1, progress=None)
    for r in sorted(rows, key=lambda r: r["id"]):
        out[f"study {r['id']} {r['case']} {r['family']} {r['point']} {r.get('impact', '')}"] = \
            [r[k] for k in ERRORS]
    return {k: np.asarray(v, dtype=float) for k, v in out.items()}


def _provenance():
    root = pathlib.Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                                text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    import numpy, scipy, skfem, qpsolvers
    return dict(commit=commit, numpy=numpy.__version__, scipy=scipy.__version__,
                skfem=skfem.__version__, qpsolvers=qpsolvers.__version__)


def write(path=DATA):
    ref = compute()
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(dict(provenance=_provenance(),
                                    answers={k: v.tolist() for k, v in ref.items()}), separators=(",", ":")))
    return ref


def _relative(a, b):
    scale = max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0))
    return 0.0 if scale == 0.0 else float(np.abs(a - b).max(initial=0.0) / scale)


@pytest.fixture(scope="module")
def stored():
    return {k: np.asarray(v, dtype=float) for k, v in json.loads(DATA.read_text())["answers"].items()}


@pytest.fixture(scope="module")
def today():
    return compute()


@pytest.fixture(scope="module")
def twin_spread(today):
    """The relative change of each twin-sensitive array when v0 moves by one ulp."""
    twin = _sphere(np.nextafter(0.1, 1.0))
    return {k: _relative(twin[k], today[k]) for k in TWIN_SENSITIVE}


def test_the_twin_sensitive_arrays_are_and_the_others_are_not(today, twin_spread):
    """The loosened bound is earned: a one-ulp twin moves the sensitive array beyond 1e-12
    (else it would be held to 1e-12 like the rest), while the sphere's energy and velocity
    histories from the same twin move by round-off only."""
    assert all(v > RTOL for v in twin_spread.values()), twin_spread
    twin = _sphere(np.nextafter(0.1, 1.0))
    calm = [k for k in twin if k not in TWIN_SENSITIVE]
    assert calm and all(_relative(twin[k], today[k]) < RTOL for k in calm)


def test_same_runs_as_stored(stored, today):
    assert sorted(today) == sorted(stored)


def test_answers_agree_with_stored_to_1e12(stored, today, twin_spread):
    # NaN columns (a row without a duration, say) must stay NaN
    worst = {k: _relative(np.nan_to_num(today[k], nan=0.0), np.nan_to_num(stored[k], nan=0.0))
             for k in stored if today[k].shape == stored[k].shape}
    assert all(today[k].shape == stored[k].shape for k in stored)
    assert all(np.array_equal(np.isnan(today[k]), np.isnan(stored[k])) for k in stored)
    bound = {k: max(RTOL, TWIN_FACTOR * twin_spread.get(k, 0.0)) for k in worst}
    bad = {k: (v, bound[k]) for k, v in worst.items() if v > bound[k]}
    assert not bad, bad


if __name__ == "__main__":
    ref = write(pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else DATA)
    print(f"wrote {len(ref)} reference arrays")
