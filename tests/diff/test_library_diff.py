"""The diff of two asset libraries: per-asset verdicts, JUnit with a testsuite per asset, the summary and the
annotations naming the changed asset, an index report, assets added and removed, --update of the failing only."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import trimesh

from assets import two_tone_sphere, write_figure
from conftest import require_module, run_module

FLAGS = ("--turntable", "--frames", "3", "--size", "32x24", "--spp", "4", "--no-progress", "--no-video",
         "--golden", "--golden-batches", "4")


def _blue_sphere(path):
    """The sphere of two_tone_sphere, all blue: the same geometry, another material."""
    s = trimesh.creation.icosphere(subdivisions=3)
    s.visual = trimesh.visual.ColorVisuals(s, vertex_colors=np.tile([20, 20, 220, 255], (len(s.vertices), 1)))
    s.export(path)


def _render(lib, out):
    r = run_module("shakehead.render", "--mesh", str(lib), "--out", str(out), *FLAGS, timeout=900)
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("libdiff")
    lib = tmp / "lib"
    lib.mkdir()
    write_figure(lib / "figure.ply")
    write_figure(lib / "tall.stl", up="+z", front="-y")
    two_tone_sphere(lib / "sphere.ply")
    golden = _render(lib, tmp / "golden")
    same = _render(lib, tmp / "same")
    changed_lib = tmp / "changed-lib"
    shutil.copytree(lib, changed_lib)
    _blue_sphere(changed_lib / "sphere.ply")  # one asset's material changes
    changed = _render(changed_lib, tmp / "changed")
    return {"golden": golden, "same": same, "changed": changed, "tmp": tmp}


def diff(a, b, *args, env=None):
    return run_module("shakehead.diff", str(a), str(b), *args, env=env)


def test_two_libraries_of_the_same_assets_pass(libs, tmp_path):
    r = diff(libs["golden"], libs["same"], "--json", str(tmp_path / "s.json"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "shakehead.diff: 3 of 3 assets pass" in r.stdout
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["library"] and s["passed"] and sorted(s["assets"]) == ["figure", "sphere", "tall"]


def test_a_changed_material_fails_exactly_that_asset_in_the_exit_code_junit_and_summary(libs, tmp_path):
    junitparser = require_module("junitparser")
    junit, md, rep = tmp_path / "junit.xml", tmp_path / "summary.md", tmp_path / "report"
    r = diff(libs["golden"], libs["changed"], "--junit", str(junit), "--summary", str(md), "--report", str(rep),
             env={"GITHUB_ACTIONS": "true"})
    assert r.returncode == 1, r.stdout + r.stderr
    assert "shakehead.diff: 2 of 3 assets pass; failed: sphere" in r.stdout
    rows = {line.split()[1]: line.split()[0] for line in r.stdout.splitlines()
            if line.split()[:1] and line.split()[0] in ("PASS", "FAIL")}
    assert rows == {"figure": "PASS", "tall": "PASS", "sphere": "FAIL"}
    xml = junitparser.JUnitXml.fromfile(str(junit))
    suites = {s.name: s for s in xml}
    assert sorted(suites) == ["figure", "sphere", "tall"]
    assert {n: s.tests for n, s in suites.items()} == {"figure": 3, "sphere": 3, "tall": 3}
    assert {n: s.failures for n, s in suites.items()} == {"figure": 0, "sphere": 3, "tall": 0}
    assert {c.classname for c in suites["sphere"]} == {"sphere"}
    text = md.read_text()
    assert "## shakehead diff: FAIL" in text and "**2 of 3 assets pass** (failed: sphere)" in text
    assert "| sphere | **FAIL** |" in text and "| figure | PASS |" in text
    errors = [line for line in r.stdout.splitlines() if line.startswith("::error")]
    assert len(errors) == 1 and "shakehead.diff sphere" in errors[0]
    index = (rep / "index.html").read_text()
    assert 'href="sphere/index.html"' in index and (rep / "sphere" / "index.html").is_file()
    assert (rep / "figure" / "index.html").is_file()


def test_assets_added_and_removed_are_listed_and_fail(libs, tmp_path):
    test = tmp_path / "test"
    shutil.copytree(libs["same"], test)
    lib = json.loads((test / "library.json").read_text())
    shutil.rmtree(test / "tall")  # removed
    shutil.copytree(test / "figure", test / "figure2")  # added
    lib["assets"] = [e for e in lib["assets"] if e["name"] != "tall"] + [
        dict(next(e for e in lib["assets"] if e["name"] == "figure"), name="figure2", folder="figure2/")]
    (test / "library.json").write_text(json.dumps(lib))
    r = diff(libs["golden"], test, "--json", str(tmp_path / "s.json"))
    assert r.returncode == 1, r.stdout + r.stderr
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["added"] == ["figure2"] and s["removed"] == ["tall"]
    assert s["failed_assets"] == ["figure2", "tall"]
    assert "ADDED    figure2" in r.stdout and "REMOVED  tall" in r.stdout


def test_update_rewrites_only_the_failing_asset(libs, tmp_path):
    golden = tmp_path / "golden"
    shutil.copytree(libs["golden"], golden)
    before = {n: {p.name: p.read_bytes() for p in (golden / n / "frames").glob("*.exr")}
              for n in ("figure", "sphere", "tall")}
    r = diff(golden, libs["changed"], "--update")
    assert r.returncode == 0, r.stdout + r.stderr
    after = {n: {p.name: p.read_bytes() for p in (golden / n / "frames").glob("*.exr")}
             for n in ("figure", "sphere", "tall")}
    assert after["figure"] == before["figure"] and after["tall"] == before["tall"]
    assert after["sphere"] != before["sphere"] and set(after["sphere"]) == set(before["sphere"])
    r = diff(golden, libs["changed"])
    assert r.returncode == 0, r.stdout + r.stderr


def test_a_library_against_a_single_job_is_one_line_and_exit_2(libs):
    r = diff(libs["golden"], libs["same"] / "figure")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "is an asset library (library.json)" in lines[0], r.stderr
