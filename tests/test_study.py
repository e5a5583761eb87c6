"""The work-precision study: specs, the process-pool and Dask executors, the outputs."""
import csv
import math
import os
import pickle
import sys

import pytest

from skfem_contact.apps import paper, study


def _specs():
    s = study._spec
    specs = [s("bars", "CFL 1, refine", "n1=8", n=8, cfl=1.0),
             s("bars", "CFL 1, refine", "n1=32", n=32, cfl=1.0),
             s("bars", "fixed dt (CFL 1 at n1=8), refine", "n1=32", n=32, dt=paper.cfl_dt(8)),
             s("bars", "LCP solver", "osqp", n=16, cfl=1.0, solver="osqp"),
             s("bars", "LCP solver", "lemke", n=16, cfl=1.0, solver="lemke"),
             s("bars", "paper beta=0.25", "n1=16 CFL 2", n=16, cfl=2.0, beta=0.25),
             s("wall", "CFL 1, refine", "n=16", n=16, cfl=1.0),
             s("wall", "jumps off", "n=16", n=16, cfl=1.0, jumps=False),
             s("sphere", "mesh", "paper mesh", h="paper", dt=2e-3)]
    for k, x in enumerate(specs):
        x["id"] = k
    return specs


@pytest.fixture(scope="module")
def pool_rows():
    return study.run_study(_specs(), workers=2, progress=None)


def _by(rows, case, point, family=None):
    return next(r for r in rows if r["case"] == case and r["point"] == point
                and (family is None or r["family"].startswith(family)))


ERRORS = ("force_rms", "peak_error", "duration_error", "energy_drift", "max_penetration")


def test_specs_are_plain_picklable_dicts():
    for quick in (True, False):
        specs = study.build_specs(quick=quick)
        assert len(specs) >= 8
        assert pickle.loads(pickle.dumps(specs)) == specs
        assert all(type(v) in (str, int, float, bool, type(None)) for s in specs for v in s.values())
        assert {s["case"] for s in specs} == set(study.CASES)
        assert [s["id"] for s in specs] == list(range(len(specs)))


def test_quick_study_covers_every_sweep():
    specs = study.build_specs(quick=True)
    fams = {(s["case"], s["family"].split(",")[0]) for s in specs}
    for case in ("bars", "wall"):
        for fam in ("CFL 1", "paper beta=0.25", "lumped mass", "jumps off"):
            assert (case, fam) in fams
        assert any(f.startswith("fixed dt") for c, f in fams if c == case)
    assert {s["solver"] for s in specs} >= {"osqp", "lemke"}
    assert {s["eps"] for s in specs if s["solver"] == "osqp"} >= set(study.OSQP_EPS)


def test_pool_rows_are_sane(pool_rows):
    assert [r["id"] for r in pool_rows] == list(range(len(_specs())))
    for r in pool_rows:
        if r["status"] != "ok":
            continue
        for key in ERRORS + ("wall_time",):
            assert math.isfinite(r[key]), (r["point"], key)
        assert r["wall_time"] > 0 and r["steps"] > 0 and r["lcp_solves"] > 0
        assert r["max_residual"] <= 1e-8
        assert r["fallbacks"] == 0
        assert r["max_penetration"] < 1e-6
        assert r["worker"] and r["worker"].split(":")[-1] != str(os.getpid())   # ran in a worker


def test_refining_at_cfl1_beats_the_coarse_bar_and_fixed_dt_does_not(pool_rows):
    coarse = _by(pool_rows, "bars", "n1=8", "CFL 1")
    fine = _by(pool_rows, "bars", "n1=32", "CFL 1")
    fixed = _by(pool_rows, "bars", "n1=32", "fixed dt")
    assert fixed["cfl"] == pytest.approx(4.0)
    assert fine["plateau_rms"] < 0.5 * coarse["plateau_rms"]
    assert abs(fine["duration_error"]) < abs(coarse["duration_error"])
    assert fine["force_rms"] < coarse["force_rms"]
    # the same mesh at a 4x larger dt: worse than CFL 1, and not better than the coarse mesh
    assert fixed["plateau_rms"] > 2 * fine["plateau_rms"]
    assert fixed["plateau_rms"] >= coarse["plateau_rms"]
    assert abs(fixed["duration_error"]) >= abs(coarse["duration_error"])


def test_lemke_and_osqp_give_the_same_errors(pool_rows):
    a, b = _by(pool_rows, "bars", "osqp"), _by(pool_rows, "bars", "lemke")
    assert a["solver"] == "osqp" and b["solver"] == "lemke"
    for key in ("force_rms", "plateau_rms", "peak_error", "duration_error", "energy_drift"):
        assert abs(a[key] - b[key]) <= 1e-6 * max(1.0, abs(a[key])), key


def test_unstable_pair_is_recorded_not_raised(pool_rows):
    r = _by(pool_rows, "bars", "n1=16 CFL 2")
    assert r["status"].startswith("refused: StabilityError")
    assert math.isnan(r["force_rms"])


def test_wall_keeps_its_energy_only_with_the_exact_force(pool_rows):
    on, off = _by(pool_rows, "wall", "n=16", "CFL 1"), _by(pool_rows, "wall", "n=16", "jumps off")
    assert abs(on["energy_drift"]) < 0.05 and on["plateau_rms"] < 0.02
    assert off["plateau_rms"] > 10 * on["plateau_rms"]     # without jumps the force chatters


def test_sphere_row_is_near_hertz(pool_rows):
    r = _by(pool_rows, "sphere", "paper mesh")
    assert r["status"] == "ok" and abs(r["peak_error"]) < 0.1
    assert math.isnan(r["cfl"]) and r["dofs"] > 100


# in threads, the backend's warnings escape qp.py's (thread-unsafe) catch_warnings
@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::PendingDeprecationWarning")
def test_dask_cluster_gives_the_pool_results(pool_rows, monkeypatch):
    distributed = pytest.importorskip("dask.distributed")
    monkeypatch.setenv("OMP_NUM_THREADS", "1")     # the workers' initializer sets it in-process
    specs = [s for s in _specs() if s["case"] == "bars" and s["n"] in (8, 16)]
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=2,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        rows = study.run_study(specs, client=client, progress=None)
    assert [r["id"] for r in rows] == [s["id"] for s in specs]
    assert sum(r["status"] == "ok" for r in rows) >= 3
    for r in rows:
        ref = pool_rows[r["id"]]
        assert r["status"] == ref["status"]
        if r["status"] != "ok":
            continue
        for key in ERRORS:
            assert r[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-15), key


def test_missing_dask_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(ImportError, match=r"pip install skfem-contact\[distributed\]"):
        study.dask_client("tcp://127.0.0.1:1")


def test_outputs(pool_rows, tmp_path):
    meta = dict(command="test", runtime=1.0, workers="2 local", machine="test")
    paths = study.write_outputs(pool_rows, str(tmp_path), meta)
    names = {os.path.basename(p) for p in paths}
    assert names == {"study.csv", "study.md", "wp_bars.png", "wp_sphere.png", "wp_wall.png"}
    with open(tmp_path / "study.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(pool_rows) and list(rows[0]) == study.COLUMNS
    md = (tmp_path / "study.md").read_text()
    assert "| family |" in md and "refused" in md and "wp_bars.png" in md
    for name in ("wp_bars.png", "wp_sphere.png", "wp_wall.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_registers_study(capsys):
    from skfem_contact.__main__ import main
    with pytest.raises(SystemExit) as exc:
        main(["study", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for opt in ("--quick", "--out", "--scheduler", "--workers"):
        assert opt in out
