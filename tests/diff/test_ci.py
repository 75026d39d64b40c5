"""The diff as a CI citizen, on tiny renders: JUnit, the job summary, annotations, masks and rules, --update."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from conftest import ROOT, require_module, run_module, tiny_text
from shakehead.output import frames

RENDER = ["--no-video", "--no-progress"]


def render(out, scene, *args):
    r = run_module("shakehead.render", str(scene), *RENDER, "--out", str(out), *args)
    assert r.returncode == 0, r.stderr
    return out


def touch_region(folder, index, y0=4, y1=10, x0=4, x1=12):
    """Brighten a block of frame ``index`` in place (a change confined to that region)."""
    p = folder / "frames" / f"{index:04d}.exr"
    rgb, attrs = frames.read_exr(p)
    rgb[y0:y1, x0:x1] += 0.25
    frames.write_exr(p, rgb, attrs)


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("diffci")
    scene = tmp / "tiny.toml"
    scene.write_text(tiny_text("tiny", 1, 32, 24))
    golden = render(tmp / "golden", scene, "--golden", "--golden-batches", "4")
    again = render(tmp / "again", scene, "--golden", "--golden-batches", "4")  # the same settings, rendered again
    art = tmp / "artifact"
    shutil.copytree(golden, art)
    touch_region(art, 2)
    return {"golden": golden, "again": again, "artifact": art, "tmp": tmp}


def diff(a, b, *args):
    return run_module("shakehead.diff", str(a), str(b), *args)


def test_junit_one_testcase_per_frame(sets, tmp_path):
    junitparser = require_module("junitparser")
    r = diff(sets["golden"], sets["artifact"], "--junit", str(tmp_path / "j" / "junit.xml"),
             "--report", str(tmp_path / "rep"))
    assert r.returncode == 1, r.stdout + r.stderr
    xml = junitparser.JUnitXml.fromfile(str(tmp_path / "j" / "junit.xml"))
    suites = list(xml)
    assert len(suites) == 1 and suites[0].tests == 4 and suites[0].failures == 1
    cases = list(suites[0])
    assert [c.name for c in cases] == [f"frame {i:04d}" for i in range(4)]
    assert {c.classname for c in cases} == {"tiny"} and all(c.time >= 0 for c in cases)
    assert cases[2]._elem.get("file") == (sets["artifact"] / "frames" / "0002.exr").as_posix()
    failing = [c for c in cases if not c.is_passed]
    assert [c.name for c in failing] == ["frame 0002"]
    assert "bit for bit" in failing[0].result[0].message
    out = cases[2].system_out
    assert out.startswith("[[ATTACHMENT|") and (tmp_path / "rep" / "frames" / "0002.png").exists()
    assert out[len("[[ATTACHMENT|"):-2] == (tmp_path / "rep" / "frames" / "0002.png").as_posix()


def test_summary_annotations_and_json_schema(sets, tmp_path, monkeypatch):
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(tmp_path / "step.md"))
    monkeypatch.setenv("GITHUB_ACTIONS", "true")
    (tmp_path / "step.md").write_text("earlier step\n")
    r = diff(sets["golden"], sets["artifact"], "--json", str(tmp_path / "s.json"))
    assert r.returncode == 1
    md = (tmp_path / "step.md").read_text()
    assert md.startswith("earlier step\n") and "## shakehead diff: FAIL" in md and "3 of 4 frames pass" in md
    assert f"python -m shakehead.diff {sets['golden']} {sets['artifact']} --update --only 2" in md
    assert "data:" not in md and len(md.encode()) < 1 << 20
    errors = [line for line in r.stdout.splitlines() if line.startswith("::error")]
    assert len(errors) == 1 and "frame 0002" in errors[0] and "bit for bit" in errors[0]
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["schema"] == 2 and s["failed_frames"] == [2] and {"passed", "frames", "results"} <= set(s)
    assert {"rule", "seconds", "masked_fraction", "pixel_fail_fraction"} <= set(s["results"][0])
    monkeypatch.delenv("GITHUB_ACTIONS")
    r = diff(sets["golden"], sets["again"], "--summary", str(tmp_path / "pass.md"))
    assert r.returncode == 0 and "::error" not in r.stdout
    assert "## shakehead diff: PASS" in (tmp_path / "pass.md").read_text()


def statistical_copy(src, dst):
    """``src``'s frames as a TEST the z-test judges (no frame hash): an unchanged re-render with no noise at all."""
    shutil.copytree(src, dst)
    for p in sorted((dst / "frames").glob("*.exr")):
        rgb, attrs = frames.read_exr(p)
        attrs.pop("frame_hash", None)
        frames.write_exr(p, rgb, attrs)
    return dst


MASK = '[[mask]]\nrect = [4, 4, 8, 6]\n'  # x, y, width, height: the region touch_region changes


def test_mask_over_a_changed_region(sets, tmp_path):
    stat = statistical_copy(sets["golden"], tmp_path / "stat")
    assert diff(sets["golden"], stat).returncode == 0
    touch_region(stat, 2)
    cfg = tmp_path / "diff.toml"
    for test in (sets["artifact"], stat):
        r = diff(sets["golden"], test)
        assert r.returncode == 1 and "[rule: default]" in r.stdout, r.stdout
        cfg.write_text(MASK)
        r = diff(sets["golden"], test, "--config", str(cfg), "--json", str(tmp_path / "m.json"))
        assert r.returncode == 0, r.stdout + r.stderr
        res = {f["index"]: f for f in json.loads((tmp_path / "m.json").read_text())["results"]}
        assert res[2]["masked_fraction"] == pytest.approx(48 / (32 * 24))
        cfg.write_text(MASK + 'frames = "0-1,3"\n')  # the mask on other frames only
        assert diff(sets["golden"], test, "--config", str(cfg)).returncode == 1
        cfg.write_text(MASK + 'channels = ["Z"]\n')  # on another channel only
        assert diff(sets["golden"], test, "--config", str(cfg)).returncode == 1
    gold = tmp_path / "gold"
    shutil.copytree(sets["golden"], gold)
    (gold / "diff.toml").write_text(MASK)  # found in GOLDEN
    assert diff(gold, stat).returncode == 0
    assert diff(gold, sets["again"]).returncode == 0  # an unchanged re-render (the same settings) passes


@pytest.mark.parametrize("rect, needle", [([30, 4, 8, 6], "reaches outside the frames (32x24 pixels)"),
                                          ([-1, 0, 4, 4], "reaches outside the frames"),
                                          ([0, 0, 32, 24], "the masks cover every pixel of frame 0")])
def test_a_mask_off_the_frames_or_over_all_of_them_is_refused_in_one_line(sets, tmp_path, rect, needle):
    cfg = tmp_path / "diff.toml"
    cfg.write_text(f"[[mask]]\nrect = {rect}\n")
    r = diff(sets["golden"], sets["artifact"], "--config", str(cfg))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "Warning" not in r.stderr, r.stderr
    assert needle in r.stderr.strip().splitlines()[-1], r.stderr


def test_rules_name_themselves_in_failures(sets, tmp_path):
    cfg = tmp_path / "rules.toml"
    cfg.write_text('[[rule]]\nname = "close-up"\nframes = "2-3"\nflip_mean = 0.5\n'
                   '[[rule]]\nframes = "0"\npixel_fail_fraction = 0.5\n')
    r = diff(sets["golden"], sets["artifact"], "--config", str(cfg), "--json", str(tmp_path / "r.json"))
    assert r.returncode == 1 and "bit for bit) [rule: close-up]" in r.stdout, r.stdout
    res = {f["index"]: f for f in json.loads((tmp_path / "r.json").read_text())["results"]}
    assert res[2]["rule"] == "close-up" and res[0]["rule"] == "rules.toml rule 2" and res[1]["rule"] == "default"
    cfg.write_text('[[rule]]\nframes = "2"\nflip_mean = 0.001\n')  # tightened: FLIP now fails frame 2
    stat = statistical_copy(sets["golden"], tmp_path / "stat")
    rgb, attrs = frames.read_exr(stat / "frames" / "0002.exr")
    frames.write_exr(stat / "frames" / "0002.exr", rgb * 1.02, attrs)
    r = diff(sets["golden"], stat, "--config", str(cfg))
    assert r.returncode == 1 and "FLIP mean" in r.stdout and "rules.toml rule 1" in r.stdout, r.stdout


def test_config_errors_exit_2(sets, tmp_path):
    cfg = tmp_path / "bad.toml"
    for text, expect in (('[[mask]]\nrects = [0, 0, 1, 1]\n', "unknown key 'rects'; did you mean 'rect'?"),
                         ('[[rule]]\nflip_man = 0.1\n', "did you mean 'flip_mean'?"),
                         ('[[masks]]\nrect = [0, 0, 1, 1]\n', "did you mean 'mask'?"),
                         ('[[mask]]\nrect = [0, 0, 0, 1]\n', "rect = [0, 0, 0, 1]"),
                         ('[[mask]]\nrect = [0, 0, 1, 1]\nframes = "3-1"\n', "frames = '3-1'"),
                         ('[[rule]]\npixel_fail_fraction = 2\n', "from 0 to 1"),
                         ('[[mask]]\nimage = "none.png"\n', "no such file"),
                         ("[[mask]\n", "not valid TOML")):
        cfg.write_text(text)
        r = diff(sets["golden"], sets["again"], "--config", str(cfg))
        assert r.returncode == 2 and expect in r.stderr, (text, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("shakehead: error:"), r.stderr


def test_mask_image(sets, tmp_path):
    import numpy as np

    m = np.zeros((24, 32, 3), np.uint8)
    m[4:10, 4:12] = 255  # white = ignored
    frames.write_png(tmp_path / "mask.png", m)
    (tmp_path / "diff.toml").write_text('[[mask]]\nimage = "mask.png"\n')
    assert diff(sets["golden"], sets["artifact"], "--config", str(tmp_path / "diff.toml")).returncode == 0
    m[4:10, 4:12] = 0
    m[4:10, 4:11] = 255  # one column short
    frames.write_png(tmp_path / "mask.png", m)
    assert diff(sets["golden"], sets["artifact"], "--config", str(tmp_path / "diff.toml")).returncode == 1


def test_stats_masks_and_limits():
    """Masked pixel channels count for nothing; a rule's limits replace the defaults."""
    import numpy as np

    from shakehead.diff import stats

    rng = np.random.default_rng(3)
    mu = rng.uniform(0.1, 1.0, size=(48, 64, 3))
    var = np.full_like(mu, 0.001)
    x = mu + rng.normal(scale=np.sqrt(var * (1 + 1 / 16)))
    x[10:20, 10:30] += 1.0
    mask = np.zeros(mu.shape, bool)
    assert stats.frame_stats(x, mu, var, 16, 64, 64, mask=mask).failures
    mask[10:20, 10:30] = True
    st = stats.frame_stats(x, mu, var, 16, 64, 64, mask=mask)
    assert not st.failures and not st.pixel_fail_mask[10:20, 10:30].any()
    shifted = mu * 1.01 + rng.normal(scale=np.sqrt(var))
    assert any("mean shifted" in f for f in stats.frame_stats(shifted, mu, var, 16, 64, 64).failures)
    assert not any("mean shifted" in f for f in stats.frame_stats(shifted, mu, var, 16, 64, 64, mean_z=1e3).failures)
    assert "at most 50.00% allowed" not in " ".join(stats.frame_stats(x, mu, var, 16, 64, 64,
                                                                       allowed_fraction=0.5).failures)


def _aged_copy(src, dst):
    shutil.copytree(src, dst)
    for p in (dst / "frames").iterdir():
        os.utime(p, (1e9, 1e9))  # 2001: any rewrite is seen in the mtime
    return dst


def _rewritten(folder):
    return sorted(p.name for p in (folder / "frames").iterdir() if p.stat().st_mtime > 1e9 + 1)


def test_update_rewrites_only_what_failed(sets, tmp_path):
    gold = _aged_copy(sets["golden"], tmp_path / "gold")
    before = {p.name: p.read_bytes() for p in (gold / "frames").iterdir()}
    r = diff(gold, sets["artifact"], "--update")
    assert r.returncode == 0, r.stdout + r.stderr
    assert _rewritten(gold) == ["0002.exr", "0002.png"], r.stderr
    assert "1 golden frames (2); failing: 2; new: none" in r.stderr
    assert all((gold / "frames" / n).read_bytes() == b for n, b in before.items() if not n.startswith("0002"))
    _, var, attrs = frames.read_exr(gold / "frames" / "0002.exr", variance=True)
    assert var is not None and attrs["golden_batches"] == 4  # still a reference frame, of GOLDEN's batches
    assert not list(gold.glob(".update-*")) and not list(tmp_path.glob(".gold.update-*"))  # staged in GOLDEN, gone
    gold = _aged_copy(sets["golden"], tmp_path / "gold2")
    assert diff(gold, sets["artifact"], "--update", "--only", "1,3").returncode == 0
    assert _rewritten(gold) == ["0001.exr", "0001.png", "0003.exr", "0003.png"]
    gold = _aged_copy(sets["golden"], tmp_path / "gold3")
    assert diff(gold, sets["again"], "--update", "all").returncode == 0
    assert len(_rewritten(gold)) == 8


@pytest.fixture
def plain_and_more(sets, tmp_path):
    """An ordinary render (no variance) and a TEST of it with a fifth frame."""
    plain = render(tmp_path / "plain", sets["tmp"] / "tiny.toml")
    test = tmp_path / "test"
    shutil.copytree(plain, test)
    for ext in ("exr", "png"):
        shutil.copyfile(test / "frames" / f"0000.{ext}", test / "frames" / f"0004.{ext}")
    return plain, test


def test_update_adds_new_frames(plain_and_more, tmp_path):
    plain, test = plain_and_more
    gold = _aged_copy(plain, tmp_path / "gold")
    r = diff(gold, test, "--update")
    assert r.returncode == 0, r.stdout + r.stderr
    assert _rewritten(gold) == ["0004.exr", "0004.png"] and "new: 4" in r.stderr


def test_update_never_half_writes(plain_and_more, tmp_path, monkeypatch):
    from shakehead.diff import update as upd
    from shakehead.diff.compare import diff_folders

    plain, test = plain_and_more

    def half(golden, test, todo, staging, log):  # makes one frame of two, then fails
        (staging / "frames").mkdir(parents=True, exist_ok=True)
        shutil.copyfile(test.frames[todo[0]], staging / "frames" / f"{todo[0]:04d}.exr")
        raise KeyboardInterrupt

    gold = _aged_copy(plain, tmp_path / "gold2")
    res = diff_folders(gold, test, allow_new=True)
    monkeypatch.setattr(upd, "_stage", half)
    with pytest.raises(KeyboardInterrupt):
        upd.update(res.golden, res.test, [1, 4], log=print)
    assert _rewritten(gold) == [] and not (gold / "frames" / "0004.exr").exists()
    assert not list(gold.glob(".update-*"))


def test_different_sequences_exit_2_naming_both(sets, tmp_path):
    def edited(name, change):
        dst = tmp_path / name
        shutil.copytree(sets["again"], dst)
        tr = json.loads((dst / "transforms.json").read_text())
        change(tr)
        (dst / "transforms.json").write_text(json.dumps(tr))
        return dst

    for name, change, expect in (
            ("count", lambda tr: tr["timing"].update(frame_count=5),
             "different frame counts: GOLDEN {g} has 4, TEST {t} has 5"),
            ("fps", lambda tr: tr["timing"].update(fps=24.0),
             "different frame rates (fps): GOLDEN {g} has 30, TEST {t} has 24"),
            ("size", lambda tr: tr["camera"].update(width=64),
             "different sizes: GOLDEN {g} is 32x24, TEST {t} is 64x24")):
        t = edited(name, change)
        r = diff(sets["golden"], t)
        assert r.returncode == 2 and expect.format(g=sets["golden"], t=t) in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    passes = tmp_path / "passes"
    shutil.copytree(sets["again"], passes)
    for p in sorted((passes / "frames").glob("*.exr")):
        rgb, attrs = frames.read_exr(p)
        frames.write_exr(p, rgb, attrs, extra={"Z": rgb[..., 0].copy()})
    r = diff(sets["golden"], passes)
    assert r.returncode == 2 and "different channel sets" in r.stderr and r.stderr.strip().endswith(": Z")
    gone = tmp_path / "gone"
    shutil.copytree(sets["again"], gone)
    (gone / "frames" / "0001.exr").unlink()
    r = diff(sets["golden"], gone, "--junit", str(tmp_path / "j.xml"))
    assert r.returncode == 1 and "missing in TEST" in r.stdout and r.stderr == ""
    assert (tmp_path / "j.xml").read_text().count("<failure") == 1


def test_a_rules_huge_frame_range_is_never_expanded(sets, tmp_path):
    """diff.toml's frames = "0-99999999999": ranges kept as ranges (once a MemoryError)."""
    cfg = tmp_path / "diff.toml"
    cfg.write_text('[[rule]]\nname = "all"\nframes = "0-99999999999"\npixel_fail_fraction = 0.5\n')
    r = diff(sets["golden"], sets["again"], "--config", str(cfg))
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr


def test_update_of_a_golden_folder_that_is_a_mount_point(sets, tmp_path):
    """GOLDEN a file system of its own (a tmpfs in a mount namespace: root): the new frames are staged inside
    GOLDEN and renamed in, never moved across file systems ("Invalid cross-device link")."""
    from conftest import require

    require(shutil.which("unshare") is not None and os.geteuid() == 0, "needs root and unshare (util-linux)")
    gold = tmp_path / "gold"
    gold.mkdir()
    script = ('mount -t tmpfs tmpfs "$0" || exit 99; cp -r "$1"/. "$0"/; "$2" -m shakehead.diff "$0" "$3" --update; '
              'code=$?; ls -a "$0"; exit $code')
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run(["unshare", "-m", "sh", "-c", script, str(gold), str(sets["golden"]), sys.executable,
                        str(sets["artifact"])], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and "cross-device" not in r.stderr, r.stderr
    assert "1 golden frames (2)" in r.stderr and ".update-" not in r.stdout, r.stdout + r.stderr
