"""python -m shakehead.bench --library N: a library job's overhead per asset against a process per asset."""

import json

import pytest

from conftest import run_module


def test_the_library_bench_measures_both_ways_on_the_same_assets(tmp_path):
    out = tmp_path / "bench.json"
    r = run_module("shakehead.bench", "--library", "2", "--rounds", "1", "--json", str(out), timeout=900)
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert res["assets"] == 2 and set(res["best"]) == {"library", "library_2n", "processes"}
    for how, n in (("library", 2), ("library_2n", 4), ("processes", 2)):
        b = res["best"][how]
        assert b["wall"] > b["render"] > 0 and b["overhead_per_asset"] == pytest.approx((b["wall"] - b["render"]) / n)
    best = {how: b["overhead_per_asset"] for how, b in res["best"].items()}
    assert res["overhead_ratio"] == best["processes"] / best["library"]
    further = (4 * best["library_2n"] - 2 * best["library"]) / 2  # what two more assets added, each
    assert res["overhead_per_further_asset"] == pytest.approx(further)
    assert res["further_ratio"] == (pytest.approx(best["processes"] / further) if further > 0 else None)
    assert "overhead per asset:" in r.stdout and "one library job of 4" in r.stdout
    assert "overhead per further asset:" in r.stdout
