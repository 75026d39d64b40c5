"""python -m shakehead.bench --library N: a library job's overhead per asset against a process per asset."""

import json

from conftest import run_module


def test_the_library_bench_measures_both_ways_on_the_same_assets(tmp_path):
    out = tmp_path / "bench.json"
    r = run_module("shakehead.bench", "--library", "2", "--rounds", "1", "--json", str(out), timeout=900)
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert res["assets"] == 2 and set(res["best"]) == {"library", "processes"}
    for how in ("library", "processes"):
        b = res["best"][how]
        assert b["wall"] > b["render"] > 0 and b["overhead_per_asset"] == (b["wall"] - b["render"]) / 2
    assert res["overhead_ratio"] == res["best"]["processes"]["overhead_per_asset"] / \
        res["best"]["library"]["overhead_per_asset"]
    assert "overhead per asset:" in r.stdout and "one library job" in r.stdout
