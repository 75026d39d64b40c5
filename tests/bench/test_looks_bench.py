"""``bench --quality --looks ... --assets FILES``: each asset under each look, against its own rig."""

import json

from assets import write_figure
from conftest import run_module


def test_looks_bench_on_an_asset_gives_each_looks_default_against_the_rig(tmp_path):
    figure = write_figure(tmp_path / "figure.glb")
    out = tmp_path / "q.json"
    r = run_module("shakehead.bench", "--quality", "--looks", "rig,studio", "--assets", str(figure),
                   "--size", "32x24", "--rounds", "1", "--reference-spp", "32", "--json", str(out))
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())["figure.glb"]
    assert res["frame"] == 5 and res["scene"] == "figure" and res["target"]["look"] == "rig"
    defaults = {"rig": "default: lights 16", "studio": "default: lights 16 indirect fast"}
    for look in ("rig", "studio"):
        e = res["looks"][look]
        rows = {x["label"]: x for x in e["rows"]}
        assert e["default"] == defaults[look]
        assert {"lights 4", "lights 32", "lights 64", "lights 16 oidn fast", defaults[look]} <= set(rows)
        assert rows[defaults[look]]["spp"] == 16 and e["settings"]["frame"] == 5
        assert rows["lights 64"]["relrmse"] < rows["lights 4"]["relrmse"]
    # the rig renders raw by default, the studio look denoises what the BSDF samples gathered: each beside the other
    assert rows["lights 16"]["denoise"] == "none" and rows[defaults["studio"]]["denoise"] == "indirect"
    assert "lights 16 indirect fast" in {x["label"] for x in res["looks"]["rig"]["rows"]}
    # studio's map keeps MIS compensation by default ("auto": no sun of its own): the row turns it off, at the
    # look's default otherwise
    assert "lights 16 indirect mis_compensation off" in {x["label"] for x in res["looks"]["studio"]["rows"]}
    rig = res["looks"]["rig"]["default_over_rig"]
    assert {k: v for k, v in rig.items() if k != "flip67_blurred"} == {
        "relrmse": 1.0, "flip67": 1.0, "flip67_shown": 1.0, "flicker": 1.0, "seconds": 1.0}
    # the rig's own frame with its error blurred: a perfect denoiser leaves less than the raw frame's FLIP
    assert 0 < rig["flip67_blurred"] < 1.0
    studio = res["looks"]["studio"]["default_over_rig"]
    assert studio["seconds"] > 0 and studio["relrmse"] > 0 and studio["flip67_shown"] > 0
    assert all(0 < x["flip67_shown"] < 1 for e in res["looks"].values() for x in e["rows"])
    assert all(0 < x["flip67_blurred"] < x["flip67"] for e in res["looks"].values() for x in e["rows"])
    # for scale, the reference 0.1% brighter: a small FLIP, but not none
    assert all(0 < e["brighter"]["flip67"] < 0.05 and e["brighter"]["factor"] == 1.001 for e in res["looks"].values())
    assert "figure (frame 5)" in r.stdout and "0.1% brighter everywhere" in r.stdout
    assert "each look's default over rig's default" in r.stdout


def test_a_missing_bench_asset_is_a_one_line_error(tmp_path):
    r = run_module("shakehead.bench", "--quality", "--looks", "rig", "--assets", str(tmp_path / "nope.glb"))
    assert r.returncode == 2 and "nope.glb: no such file" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_the_shown_flip_sees_the_picture_through_its_view():
    """FLIP of the frame as its PNG shows it: what the view transform clips or keeps dark weighs as shown."""
    import numpy as np

    from shakehead.bench.quality import flip, flip_shown

    rng = np.random.default_rng(3)
    ref = np.full((48, 64, 3), 0.03, np.float32)
    ref[:, 32:] = 3.0  # over white: the standard view clips it
    noisy = ref * (1.0 + 0.2 * rng.standard_normal(ref.shape)).astype(np.float32)
    bright, dark = (slice(None), slice(32, None)), (slice(None), slice(None, 32))
    clipped = ref.copy()
    clipped[bright] = noisy[bright]
    assert flip(clipped, ref, 67) > 0.01  # HDR FLIP looks at it darker than it is shown, and sees the noise
    assert flip_shown(clipped, ref, 67, "standard", 0.0) == 0.0  # shown, both sides are white
    assert flip_shown(clipped, ref, 67, "standard", -3.0) > 0.01  # three stops down the noise is shown
    darks = ref.copy()
    darks[dark] = noisy[dark]
    assert 0.0 < flip_shown(darks, ref, 67, "standard", 0.0) < flip_shown(darks, ref, 67, "standard", 2.0)
    assert flip_shown(ref, ref, 67, "agx", 0.0) == 0.0


def test_the_blurred_error_flip_is_what_a_perfect_denoiser_leaves():
    """Blurring the frame's own error takes its grain away and keeps its coarse part: fine grain goes, a
    smooth error of the same size stays."""
    import numpy as np
    from scipy.ndimage import gaussian_filter

    from shakehead.bench.quality import flip, flip_error_blurred

    rng = np.random.default_rng(5)
    ref = np.full((96, 128, 3), 0.4, np.float32)
    ref[:, 64:] = 0.1
    grain = ref * (1.0 + 0.3 * rng.standard_normal(ref.shape)).astype(np.float32)
    assert flip_error_blurred(grain, ref, 67) < 0.5 * flip(grain, ref, 67)
    assert flip_error_blurred(grain, ref, 67, sigma=1.0) > flip_error_blurred(grain, ref, 67, sigma=5.0)
    blotch = gaussian_filter(rng.standard_normal(ref.shape[:2]), 12)[..., None]  # an error 12 pixels wide
    coarse = (ref * (1.0 + 0.1 * blotch / blotch.std())).astype(np.float32)
    assert flip(coarse, ref, 67) > 0.01
    assert flip_error_blurred(coarse, ref, 67) > 0.8 * flip(coarse, ref, 67)
    assert flip_error_blurred(ref, ref, 67) == 0.0
