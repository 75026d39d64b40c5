"""The regression diff on tiny real renders: noise passes, real changes fail."""

import json
import shutil

import numpy as np
import pytest

from conftest import ROOT, run_module
from shakehead.diff import stats
from shakehead.errors import UsageError
from shakehead.output import frames
from shakehead.ranges import parse_frames

SIZE = ["--frames", "1", "--size", "64x48", "--spp", "64", "--no-video", "--no-progress"]
HEAD = (ROOT / "scenes" / "head.ply").as_posix()


def render(out, *args, scene=None):
    r = run_module("shakehead.render", *([str(scene)] if scene else []), *SIZE, "--out", str(out), *args)
    assert r.returncode == 0, r.stderr
    return out


def variant_scene(tmp, name, old, new):
    text = (ROOT / "scenes" / "shakehead.toml").read_text().replace('path = "head.ply"', f'path = "{HEAD}"')
    assert old in text
    p = tmp / f"{name}.toml"
    p.write_text(text.replace(old, new))
    return p


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("diff")
    out = {"golden": render(tmp / "golden", "--golden"), "seed": render(tmp / "seed", "--seed", "7"),
           "plain": render(tmp / "plain"), "plain2": render(tmp / "plain2")}
    bright = variant_scene(tmp, "bright", "radiance = 9.0", "radiance = 9.45")  # the key light, 5% brighter
    out["bright"] = render(tmp / "bright", "--seed", "7", scene=bright)
    turned = variant_scene(tmp, "turned", "orientation = [3.141592653589793, 0, 0]",
                           "orientation = [3.141592653589793, 0.017453292519943295, 0]")  # 1 degree about y
    out["turned"] = render(tmp / "turned", "--seed", "7", scene=turned)
    art = tmp / "artifact"
    shutil.copytree(out["seed"], art)
    rgb, attrs = frames.read_exr(art / "frames" / "0002.exr")
    rgb[20:24, 30:34] += 0.25  # a 4x4-pixel artifact in one frame
    frames.write_exr(art / "frames" / "0002.exr", rgb, attrs)
    out["artifact"] = art
    return out


def diff(a, b, *args):
    return run_module("shakehead.diff", str(a), str(b), *args)


def test_another_seed_passes(sets, tmp_path):
    r = diff(sets["golden"], sets["seed"], "--json", str(tmp_path / "s.json"))
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["passed"] and s["frames"] == 4 and all(f["mode"] == "statistical" for f in s["results"])
    assert "4 of 4 frames pass" in r.stdout


def test_brighter_light_fails(sets):
    r = diff(sets["golden"], sets["bright"])
    assert r.returncode == 1, r.stdout
    assert "image mean shifted" in r.stdout


def test_one_degree_turn_fails(sets):
    r = diff(sets["golden"], sets["turned"])
    assert r.returncode == 1, r.stdout
    assert "outside the noise" in r.stdout


def test_artifact_in_one_frame_fails_that_frame_only(sets, tmp_path):
    r = diff(sets["golden"], sets["artifact"], "--json", str(tmp_path / "a.json"))
    assert r.returncode == 1, r.stdout
    s = json.loads((tmp_path / "a.json").read_text())
    assert s["failed_frames"] == [2]
    assert s["results"][0]["index"] == 2  # worst first


def test_identical_settings_must_match_bit_for_bit(sets, tmp_path):
    r = diff(sets["plain"], sets["plain2"], "--json", str(tmp_path / "i.json"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert {f["mode"] for f in json.loads((tmp_path / "i.json").read_text())["results"]} == {"identical"}
    bad = tmp_path / "bad"
    shutil.copytree(sets["plain2"], bad)
    rgb, attrs = frames.read_exr(bad / "frames" / "0001.exr")
    rgb[0, 0, 0] = np.nextafter(rgb[0, 0, 0], np.float32(2))  # one ulp in one pixel
    frames.write_exr(bad / "frames" / "0001.exr", rgb, attrs)
    r = diff(sets["plain"], bad)
    assert r.returncode == 1 and "bit for bit" in r.stdout


def test_structure_errors_exit_2(sets, tmp_path):
    short = tmp_path / "short"
    shutil.copytree(sets["seed"], short)
    (short / "frames" / "0003.exr").unlink()
    r = diff(sets["golden"], short, "--json", str(tmp_path / "short.json"))  # a missing frame fails that frame
    assert r.returncode == 1 and "missing in TEST" in r.stdout and "Traceback" not in r.stderr
    assert json.loads((tmp_path / "short.json").read_text())["failed_frames"] == [3]
    broken = tmp_path / "broken"
    shutil.copytree(sets["seed"], broken)
    (broken / "frames" / "0001.exr").write_bytes(b"not an exr")
    r = diff(sets["golden"], broken)
    assert r.returncode == 2 and "unreadable" in r.stderr
    big = render(tmp_path / "big", "--size", "66x48")
    r = diff(sets["golden"], big)
    assert r.returncode == 2 and "66x48" in r.stderr
    r = diff(sets["plain"], sets["seed"])  # a plain render cannot judge noise
    assert r.returncode == 2 and "--golden" in r.stderr
    r = diff(tmp_path / "nowhere", sets["seed"])
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_only_and_html_report(sets, tmp_path):
    r = diff(sets["golden"], sets["artifact"], "--only", "1-2", "--report", str(tmp_path / "rep"))
    assert r.returncode == 1
    page = (tmp_path / "rep" / "index.html").read_text()
    assert page.count("<div class='frame") == 2 and page.index("frame 2: FAIL") < page.index("frame 1: pass")
    assert page.count("data:image/png;base64,") >= 10 and "mouseenter" in page
    summ = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert summ["frames"] == 2 and summ["failed_frames"] == [2]
    assert diff(sets["golden"], sets["seed"], "--only", "9").returncode == 2


def test_update_rewrites_only_failed_frames(sets, tmp_path):
    gold = tmp_path / "gold"
    shutil.copytree(sets["golden"], gold)
    before = {p.name: p.read_bytes() for p in (gold / "frames").iterdir()}
    r = diff(gold, sets["artifact"], "--update")
    assert r.returncode == 0, r.stdout + r.stderr
    after = {p.name: p.read_bytes() for p in (gold / "frames").iterdir()}
    changed = sorted(n for n in after if after[n] != before.get(n))
    assert changed == ["0002.exr", "0002.png"]
    _, var, attrs = frames.read_exr(gold / "frames" / "0002.exr", variance=True)
    assert var is not None and attrs["golden_batches"] == 16  # still a reference frame


def test_parse_only():
    assert parse_frames("0-3,7,9-10") == [0, 1, 2, 3, 7, 9, 10]
    for bad in ("3-1", "a", "1,,2"):
        with pytest.raises(UsageError, match=r"argument --only: .* is not a frame or range"):
            parse_frames(bad, what="argument --only")


def test_z_test_calibration():
    """Pure noise at the stated variance passes; a 1% shift of the mean is found."""
    rng = np.random.default_rng(1)
    mu = rng.uniform(0.1, 1.0, size=(48, 64, 3))
    var = np.full_like(mu, 0.001)
    fails = 0
    for _ in range(20):
        x = mu + rng.normal(scale=np.sqrt(var * (1 + 1 / 16)))
        fails += bool(stats.frame_stats(x, mu, var, 16, 64, 64).failures)
    assert fails <= 1
    shifted = mu * 1.01 + rng.normal(scale=np.sqrt(var))
    assert any("image mean shifted" in f for f in stats.frame_stats(shifted, mu, var, 16, 64, 64).failures)


def test_frames_out_of_order_fail(sets, tmp_path):
    swapped = tmp_path / "swapped"
    shutil.copytree(sets["seed"], swapped)
    f = swapped / "frames"
    (f / "0001.exr").rename(f / "tmp.exr")
    (f / "0003.exr").rename(f / "0001.exr")
    (f / "tmp.exr").rename(f / "0003.exr")
    r = diff(sets["golden"], swapped, "--json", str(tmp_path / "o.json"))
    assert r.returncode == 1
    assert set(json.loads((tmp_path / "o.json").read_text())["failed_frames"]) >= {1, 3}


@pytest.mark.parametrize("batches", [2, 4, 16])
def test_few_golden_batches_raise_no_false_alarm(tmp_path, batches):
    """The golden variance of K batches has K - 1 degrees of freedom: z is Student's t, whose tails at
    K = 2 or 4 are far heavier than the normal's. Correct re-renders with other seeds pass at any K; a
    real change (the material 10% darker) still fails."""
    import shakehead

    common = dict(frames=1, size=[32, 24], spp=4, video=False, review=False)
    golden = tmp_path / "golden"
    shakehead.render_job(out=golden, golden_batches=batches, **common)
    for seed in (1, 2, 3, 4):
        shakehead.render_job(out=tmp_path / f"s{seed}", seed=seed, **common)
        result = shakehead.diff_folders(golden, tmp_path / f"s{seed}")
        assert result.passed, (batches, seed, result.table())
    dark = shakehead.load_scene(overrides={"material.color": [0.72, 0.504, 0.414]}, seed=1, frames=1,
                                size=[32, 24], spp=4)
    shakehead.render_job(dark, out=tmp_path / "dark", video=False, review=False)
    if batches >= 4:  # two batches know the noise too poorly to see it
        assert not shakehead.diff_folders(golden, tmp_path / "dark").passed


def test_the_t_quantiles_are_scipys():
    from scipy import stats as sps

    for dof in (1, 3, 15, 60):
        for alpha in (0.05, 1e-4, 1e-8):
            assert stats.critical_t(alpha, dof) == pytest.approx(sps.t.isf(alpha / 2, dof), rel=1e-9)
            assert stats.t_tail(sps.t.isf(alpha / 2, dof), dof) == pytest.approx(alpha, rel=1e-8)
    assert stats.critical_t(1e-6, None) == stats.critical_z(1e-6)


def test_equal_poses_are_never_turned_apart():
    """The diff's pose check: a third of a turn (a 3-frame turntable's frame 2) against itself is 0 degrees
    (the arccos of the trace once made 1.1e-6 from rounding, over the 1e-6 limit: a motion failure between
    two renders of one scene); small and large turns are measured exactly."""
    import math

    from shakehead.diff.compare import _rotation_deg

    def turn(deg):
        a = math.radians(deg)
        return [[math.cos(a), 0, math.sin(a), 0], [0, 1, 0, 0], [-math.sin(a), 0, math.cos(a), 0], [0, 0, 0, 1]]

    third = [[-0.5000000000000002, 0.0, -0.8660254037844384, 0.0], [0.0, 1.0, 0.0, 0.0],
             [0.8660254037844384, 0.0, -0.5000000000000002, 0.0], [0.0, 0.0, 0.0, 1.0]]
    assert _rotation_deg(third, third) < 1e-9
    for deg in (1e-4, 0.5, 90.0, 179.9):
        assert abs(_rotation_deg(turn(10.0), turn(10.0 + deg)) - deg) < 1e-9 * max(1.0, deg)
