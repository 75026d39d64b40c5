"""The diff as a CI citizen, on tiny renders: JUnit, the job summary, annotations, masks and rules, --update."""

import json
import shutil

import pytest

from conftest import ROOT, TINY, require_module, run_module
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
    scene.write_text(TINY.format(name="tiny", mesh=(ROOT / "scenes" / "head.ply").as_posix(), fpk=1, w=32, h=24))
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
