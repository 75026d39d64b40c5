"""``bench --quality --scenes``: fixed spp against adaptive sampling, each family's seconds at relRMSE 0.0070."""

import json

from conftest import run_module


def _bench_scene(tmp_path, name):
    """(the run, its JSON result) of ``bench --quality --scenes NAME`` at 24x24, one round."""
    out = tmp_path / "q.json"
    r = run_module("shakehead.bench", "--quality", "--scenes", name, "--size", "24x24", "--rounds", "1",
                   "--reference-spp", "64", "--json", str(out))
    assert r.returncode == 0, r.stderr
    return r, json.loads(out.read_text())[name]


def test_scenes_bench_gives_both_families_and_the_time_at_the_target(tmp_path):
    r, res = _bench_scene(tmp_path, "matched")
    rows = {x["label"]: x for x in res["rows"]}
    assert {"new default: lights 16", "lights 36", "lights 64", "adaptive 0.02", "adaptive 0.01"} <= set(rows)
    fixed, adaptive = rows["new default: lights 16"], rows["adaptive 0.01"]
    assert fixed["spp"] == 16 and fixed["noise_threshold"] is None and adaptive["noise_threshold"] == 0.01
    assert 4 <= adaptive["spp"] < 256 and adaptive["spp"] != int(adaptive["spp"])  # a mean over the pixels
    assert rows["adaptive 0.01"]["relrmse"] < rows["adaptive 0.02"]["relrmse"]
    fam = {e["family"]: e for e in res["speedup_at_equal_error"]}
    assert fam["lights multijitter"]["at_target"]["ratio"] == 1.0
    at = fam["lights multijitter adaptive"]["at_target"]  # at 24x24 far from 0.0070: extrapolated
    assert at["seconds"] >= 0 and isinstance(at["extrapolated"], bool) and at["ratio"] >= 0
    assert res["settings"]["target_relrmse"] == 0.007 and res["settings"]["max_depth"] == 3
    assert "seconds per frame at relRMSE 0.007" in r.stdout


def test_an_unknown_bench_scene_is_a_one_line_error():
    r = run_module("shakehead.bench", "--quality", "--scenes", "matched,nope")
    assert r.returncode == 2 and "nope" in r.stderr and "default, matched, hdri, studio" in r.stderr, r.stderr


def test_the_hdri_scene_is_lit_by_the_city_map_alone(tmp_path):
    _, res = _bench_scene(tmp_path, "hdri")
    assert res["settings"]["lights"] == 0 and res["settings"]["max_depth"] == 3 and res["settings"]["threads"] == 2
    rows = {x["label"]: x for x in res["rows"]}
    assert rows["lights 64"]["relrmse"] < rows["new default: lights 16"]["relrmse"]
