"""The benchmark script runs and writes its JSON (structure only, not timings)."""
import json
import math

import pytest

from skfem_contact.apps import bench


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    from skfem_contact.__main__ import main
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    main(["bench", "--sizes", "1e3", "--steps", "3", "--json", str(path)])
    with open(path) as fh:
        return json.load(fh)


def test_json_structure(result):
    assert set(result) >= {"meta", "sizes", "exponents", "lcp"}
    assert result["meta"]["steps"] == 3
    (size,) = result["sizes"]
    assert 800 <= size["dofs"] <= 1200 and size["contact_rows"] == size["nx"] + 1
    for part in ("contact", "plain"):
        p = size[part]
        for key in ("prepare_s", "first_step_s", "setup_s", "median_step_s", "mean_step_s",
                    "min_step_s", "median_step_cpu_s"):
            assert math.isfinite(p[key]) and p[key] > 0, (part, key)
        assert len(p["step_s"]) == 3
    assert 0 <= size["contact"]["impulse_steps"] <= 3 and size["plain"]["impulse_steps"] == 0
    assert size["ratio"] == pytest.approx(size["contact"]["median_step_s"] / size["plain"]["median_step_s"])
    for key in ("kstar_solve_s", "constrained_solve_s"):
        assert size[key] > 0
    assert set(result["exponents"]) == {"contact", "plain", "kstar_solve"}
    assert result["lcp"] == []


def test_contact_is_active_every_step_and_plain_has_none(result):
    size = result["sizes"][0]
    c, p = size["contact"], size["plain"]
    assert c["lcp_steps"] == 3 and c["active_rows_min"] == size["contact_rows"]
    assert c["operator_builds"] == 1
    assert p["lcp_steps"] == 0


def test_exponent_fit():
    assert bench.fit_exponent([1e3, 1e4, 1e5], [1.0, 10 ** 1.5, 1e3]) == pytest.approx(1.5)
    assert math.isnan(bench.fit_exponent([1e3], [1.0]))


def test_lcp_part_structure():
    rows = bench.bench_lcp(sizes=(10,), repeats=1)
    solvers = {r["solver"] for r in rows}
    assert {"lemke", "osqp"} <= solvers
    assert {r["problem"] for r in rows} == {"as captured", "planted half-active"}
    for r in rows:
        assert r["n"] == 10 and r["status"] == "ok"
        assert r["residual"] <= 1e-8 and r["median_s"] > 0
    assert all(r["source"].startswith("block step") for r in rows)


def test_sizes_are_checked():
    with pytest.raises(SystemExit):
        bench._sizes("1e3,abc")
    assert bench._sizes("1e3, 1e4") == [1e3, 1e4]


def test_turning_model_rebuilds_operators_without_new_solves():
    r = bench.bench_turning(nrefs=3, steps=6, warmup=2)
    c = r["contact"]
    assert r["check_points"] == 32 and c["lcp_steps"] == 6
    # the rows turn every step, so the operators are rebuilt, but from kept responses:
    # far fewer solves than rebuilds times the DOFs the rows touch
    assert c["operator_builds"] >= 6 and r["solves"] <= 12
    assert r["ratio"] > 0 and "turning contact" in bench.turning_line(r)


@pytest.mark.parametrize("call, name", [
    (lambda: bench.time_pair([], 1e-3, 5), "scenes"),
    (lambda: bench.time_pair([bench.block_scene(2)], 1e-3, 0), "steps"),
    (lambda: bench.time_pair([bench.block_scene(2)], 1e-3, 5, warmup=0), "warmup"),
    (lambda: bench.time_pair([bench.block_scene(2)], 1e-3, 5, block=2.5), "block"),
    (lambda: bench.time_pair([bench.block_scene(2)], -1e-3, 5), "dt"),
    (lambda: bench.time_pair(["not a scene"], 1e-3, 5), "scene"),
    (lambda: bench.disk_scene(0), "nrefs"),
    (lambda: bench.bench_turning(nrefs=3, steps=True), "steps"),
])
def test_bad_bench_arguments_are_named(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_many_bodies_case_structure_and_pairing():
    """``bench --many``: every pair and wall contact exists, few are linearised, times finite."""
    r = bench.bench_many(counts=(2, 5), steps=2, warmup=1)
    assert [c["bodies"] for c in r["counts"]] == [2, 5]
    for c in r["counts"]:
        n = c["bodies"]
        assert c["contacts"] == n * (n - 1) // 2 + 3 * n
        assert 0 < c["contacts_linearised_mean"] < c["contacts"]
        assert math.isfinite(c["median_step_s"]) and c["median_step_s"] > 0
    assert math.isfinite(r["exponent"]) and "bodies^p" in bench.many_table(r)
    hand = bench.disk_box_scene(3, contacts="hand")
    auto = bench.disk_box_scene(3)
    assert hand.contact_names == auto.contact_names


@pytest.mark.parametrize("call, name", [
    (lambda: bench.bench_many(counts=()), "counts"),
    (lambda: bench.bench_many(counts=(0,)), "counts"),
    (lambda: bench.disk_box_scene(2, contacts="some"), "contacts"),
    (lambda: bench.disk_box_scene(0), "n"),
])
def test_bad_many_arguments_are_named(call, name):
    with pytest.raises(ValueError, match=name):
        call()
