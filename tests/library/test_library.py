"""An asset library in one command: every asset as its own job would render it, broken ones as error cards,
reruns that render only what changed, and a gallery that works in Chromium."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh

from assets import textured_plane_glb, textured_plane_obj, two_tone_sphere, write_figure
from conftest import chromium_page, require_module, run_module
from shakehead.library import asset_names, find_assets
from shakehead.output import frames

FLAGS = ("--turntable", "--frames", "3", "--size", "48x36", "--spp", "4", "--no-progress")
GOOD = ("figure-ply", "figure-stl", "plane-glb", "plane-obj", "sphere", "box")  # good assets


def _library(root: Path) -> Path:
    """A folder of real, different assets: PLY and STL figures of one stem, a textured glTF and a textured
    OBJ+MTL (in a subfolder), a vertex-coloured PLY sphere, an OFF box, and two broken files."""
    lib = root / "lib"
    lib.mkdir()
    write_figure(lib / "figure.ply")
    write_figure(lib / "figure.stl", up="+z", front="-y")
    textured_plane_glb(lib / "plane.glb")
    textured_plane_obj(lib / "objs")  # objs/plane.obj, its .mtl and texture
    two_tone_sphere(lib / "sphere.ply")
    trimesh.creation.box().export(lib / "box.off")
    (lib / "broken.obj").write_text("v 1 2\nf 9 9 9\ngarbage\n")
    (lib / "empty.stl").write_bytes(b"")
    (lib / "notes.txt").write_text("not a mesh: a folder's other files are left alone\n")
    return lib


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    root = tmp_path_factory.mktemp("library")
    lib = _library(root)
    out = root / "out"
    r = run_module("shakehead.render", "--mesh", str(lib), "--out", str(out), *FLAGS, timeout=900)
    return lib, out, r


def _exrs(folder: Path) -> list[np.ndarray]:
    files = sorted((folder / "frames").glob("*.exr"))
    assert files, folder
    return [frames.read_exr(f)[0] for f in files]


def test_names_are_stems_and_equal_stems_get_distinct_folders(tmp_path):
    files = [Path("a/duck.glb"), Path("b/duck.glb"), Path("duck.obj"), Path("truck.glb")]
    assert asset_names(files) == ["duck-glb", "duck-glb-2", "duck-obj", "truck"]
    lib = _library(tmp_path)
    found = find_assets([lib, lib / "sphere.ply"])  # a file also inside a folder given is one asset
    assert [f.name for f in found] == ["box.off", "broken.obj", "empty.stl", "figure.ply", "figure.stl",
                                       "plane.obj", "plane.glb", "sphere.ply"]


def test_a_library_renders_every_asset_and_gives_a_broken_one_an_error_card(rendered):
    lib, out, r = rendered
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("shakehead: 2 of 8 assets failed: ") and "broken.obj" in last and "empty.stl" in last
    assert f"library of 8 assets: 6 rendered, 2 with errors -> {out / 'index.html'}" in r.stdout
    entries = {e["name"]: e for e in json.loads((out / "library.json").read_text())["assets"]}
    assert set(entries) == {*GOOD, "broken", "empty"}
    assert entries["empty"]["status"] == "error" and "mesh file is empty" in entries["empty"]["error"]
    assert entries["broken"]["status"] == "error" and "broken.obj" in entries["broken"]["error"]
    for name in GOOD:  # each asset's folder as a single job writes it
        folder = out / name
        assert entries[name]["status"] == "rendered", entries[name]
        assert len(list((folder / "frames").glob("*.png"))) == 3
        assert (folder / "review.html").is_file()
        video = json.loads((folder / "report.json").read_text())["outputs"]["video"]
        assert video and (folder / Path(video).name).is_file()
    assert not (out / "broken").exists() or not list((out / "broken").glob("frames/*.png"))
    page = (out / "index.html").read_text()
    assert "mesh file is empty" in page and "figure-stl" in page


def test_each_assets_frames_equal_a_single_asset_render_bit_for_bit(rendered, tmp_path):
    lib, out, _ = rendered
    for name, file in (("figure-stl", lib / "figure.stl"), ("plane-obj", lib / "objs" / "plane.obj"),
                       ("sphere", lib / "sphere.ply")):
        single = tmp_path / name
        r = run_module("shakehead.render", "--mesh", str(file), "--out", str(single), *FLAGS)
        assert r.returncode == 0, r.stderr
        a, b = _exrs(out / name), _exrs(single)
        assert len(a) == len(b) == 3 and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)), name


def test_a_rerun_renders_again_only_the_asset_whose_file_changed(rendered, tmp_path):
    lib, out, _ = rendered
    lib2, out2 = tmp_path / "lib", tmp_path / "out"
    shutil.copytree(lib, lib2)
    shutil.copytree(out, out2)
    for f in ("broken.obj", "empty.stl"):
        (lib2 / f).unlink()
    r = run_module("shakehead.render", "--mesh", str(lib2), "--out", str(out2), *FLAGS)
    assert r.returncode == 0, r.stderr
    # the folders were copied: the mesh paths differ, the files' digests do not (nothing to render)
    assert r.stderr.count("3 frames already rendered with these settings, 0 to go") == len(GOOD), r.stderr
    box = trimesh.creation.box(extents=[1.0, 2.0, 1.0])
    box.export(lib2 / "box.off")  # one asset changes
    before = {n: _exrs(out2 / n) for n in GOOD}
    r = run_module("shakehead.render", "--mesh", str(lib2), "--out", str(out2), *FLAGS)
    assert r.returncode == 0, r.stderr
    after = {n: _exrs(out2 / n) for n in GOOD}
    assert not any(np.array_equal(x, y) for x, y in zip(before["box"], after["box"], strict=True))
    report = {n: json.loads((out2 / n / "report.json").read_text()) for n in GOOD}
    assert [n for n in GOOD if report[n]["frames_reused"] != 3] == ["box"], {n: report[n]["frames_reused"]
                                                                             for n in GOOD}
    assert report["box"]["frames_reused"] == 0


@pytest.mark.parametrize("args, message", [
    (["--mesh", "{tmp}/a.ply", "{tmp}/nothing-here"], "--mesh {tmp}/nothing-here: no such file or folder"),
    (["--mesh", "{tmp}/empty-folder"], "--mesh {tmp}/empty-folder: the folder holds no mesh file"),
    (["--mesh", "{tmp}/a.ply", "{tmp}/notes.txt"], "--mesh {tmp}/notes.txt: not a mesh format shakehead reads"),
    (["--mesh", "{tmp}/a.ply", "{tmp}/b.ply", "--fps", "1e9"], "--fps 1000000000 (animation.fps): must be"),
    (["--mesh", "{tmp}/a.ply", "{tmp}/b.ply", "--export-mitsuba", "{tmp}/out/x.xml"],
     "--export-mitsuba: one mesh at a time"),
], ids=["missing", "no-meshes", "not-a-mesh", "bad-flag", "export"])
def test_bad_input_to_a_library_command_is_one_line_and_exit_2(tmp_path, args, message):
    (tmp_path / "empty-folder").mkdir()
    write_figure(tmp_path / "a.ply")
    write_figure(tmp_path / "b.ply")
    (tmp_path / "notes.txt").write_text("x")
    out = tmp_path / "out"
    r = run_module("shakehead.render", *[a.format(tmp=tmp_path) for a in args], "--out", str(out), *FLAGS[:-1])
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message.format(tmp=tmp_path) in lines[0], r.stderr
    assert not out.exists()  # nothing half-written


def test_the_gallery_works_in_chromium(rendered):
    """From file://: a card per asset (posters loaded), a turntable that plays on hover, search, the filter
    for assets with problems, sorting, links to each asset's review page, and no console errors."""
    _, out, _ = rendered
    visible = ("() => [...document.querySelectorAll('.card')].filter(c => !c.hidden)"
               ".map(c => c.querySelector('h2').textContent)")
    with chromium_page((out / "index.html").as_uri(), width=1200) as (page, errors):
        assert sorted(page.evaluate(visible)) == sorted([*GOOD, "broken", "empty"])
        page.wait_for_function("[...document.images].every(i => i.complete && i.naturalWidth > 0)",
                               timeout=20000)
        assert page.evaluate("document.images.length") == len(GOOD)
        assert page.evaluate("document.querySelectorAll('video').length") == 0  # none before a hover
        page.hover("text=sphere >> xpath=ancestor::div[contains(@class,'card')]//div[@class='media']")
        page.wait_for_function("document.querySelector('video') && "
                               "document.querySelector('video').currentTime > 0.01", timeout=20000)
        page.fill("#search", "figure")
        assert sorted(page.evaluate(visible)) == ["figure-ply", "figure-stl"]
        page.fill("#search", "")
        page.select_option("#filter", "errors")
        assert sorted(page.evaluate(visible)) == ["broken", "empty"]
        card = "text=empty >> xpath=ancestor::div[contains(@class,'card')]"
        assert "mesh file is empty" in page.text_content(card)
        page.select_option("#filter", "all")
        page.select_option("#sort", "faces")
        names = page.evaluate(visible)
        faces = page.evaluate("() => [...document.querySelectorAll('.card')].map(c => c.textContent)")
        assert len(names) == 8 and len(faces) == 8
        with page.expect_navigation():
            page.click("a:text-is('sphere')")
        assert page.url.endswith("/sphere/review.html")
    assert errors == []


def test_an_interrupt_stops_the_library_and_a_rerun_resumes_exactly(tmp_path):
    """SIGINT while the second asset renders: exit 130, the first asset whole, the second's finished frames
    kept, the gallery written; the rerun keeps the first, resumes the second, renders the third, and every
    frame equals an uninterrupted library's."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import ROOT

    lib = tmp_path / "lib"
    lib.mkdir()
    for k, name in enumerate(("a", "b", "c")):
        write_figure(lib / f"{name}.ply", front=("+z", "+x", "-z")[k])
    flags = ("--turntable", "--frames", "12", "--size", "64x48", "--spp", "16", "--no-progress")
    ref = tmp_path / "ref"
    r = run_module("shakehead.render", "--mesh", str(lib), "--out", str(ref), *flags)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "shakehead.render", "--mesh", str(lib), "--out", str(out),
                             *flags], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and len(list((out / "b" / "frames").glob("*.png"))) < 3:
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("shakehead: interrupted")
    kept = len(list((out / "b" / "frames").glob("*.exr")))
    assert 3 <= kept < 12 and not (out / "c").exists()
    status = {e["name"]: e["status"] for e in json.loads((out / "library.json").read_text())["assets"]}
    assert status == {"a": "rendered", "b": "interrupted", "c": "not rendered"}
    assert (out / "index.html").is_file()
    r = run_module("shakehead.render", "--mesh", str(lib), "--out", str(out), *flags)
    assert r.returncode == 0, r.stderr
    assert "12 frames already rendered with these settings, 0 to go" in r.stderr
    assert f"{kept} frames already rendered with these settings, {12 - kept} to go" in r.stderr
    for name in "abc":
        a, b = _exrs(out / name), _exrs(ref / name)
        assert len(a) == 12 and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)), name


def test_workers_give_the_same_frames(tmp_path):
    """--workers 2: each asset's frames rendered by a local Dask cluster, the same as in this process."""
    require_module("dask.distributed")
    lib = tmp_path / "lib"
    lib.mkdir()
    write_figure(lib / "a.ply")
    two_tone_sphere(lib / "b.ply")
    flags = ("--turntable", "--frames", "4", "--size", "32x24", "--spp", "4", "--no-progress")
    outs = {}
    for how, extra in (("here", ()), ("dask", ("--workers", "2"))):
        outs[how] = tmp_path / how
        r = run_module("shakehead.render", "--mesh", str(lib), "--out", str(outs[how]), *flags, *extra, timeout=900)
        assert r.returncode == 0, r.stderr
        if how == "dask":  # one cluster for the whole library: its workers start (and compile) once
            where = re.findall(r"on 2 Dask workers at (\S+)", r.stderr)
            assert len(where) == 2 and len(set(where)) == 1, r.stderr
    for name in "ab":  # rendered by the cluster: each asset's report says so
        assert json.loads((outs["dask"] / name / "report.json").read_text())["scheduler"] == "LocalCluster(2 workers)"
    for name in "ab":
        a, b = _exrs(outs["here"] / name), _exrs(outs["dask"] / name)
        assert len(a) == 4 and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)), name


SHELF = """
[animation]
turntable = true
[library]
assets = {assets}
"""


def test_a_scene_file_lists_its_assets(tmp_path):
    """[library] assets: the scene file's own list (relative to it) is the library, in out/<scene name>/;
    the same frames as --mesh with those files; --mesh on the command line replaces the list."""
    (tmp_path / "models" / "more").mkdir(parents=True)
    write_figure(tmp_path / "models" / "more" / "a.ply")
    two_tone_sphere(tmp_path / "b.ply")
    (tmp_path / "shelf.toml").write_text(SHELF.format(assets='["models/", "b.ply"]'))
    flags = ("--frames", "3", "--size", "32x24", "--spp", "4", "--no-progress")
    r = run_module("shakehead.render", "shelf.toml", *flags, cwd=tmp_path, timeout=900)
    assert r.returncode == 0, r.stderr
    shelf = tmp_path / "out" / "shelf"
    assert [a["folder"] for a in json.loads((shelf / "library.json").read_text())["assets"]] == ["a/", "b/"]
    assert (shelf / "index.html").is_file()
    for name in "ab":  # each job named after its asset's folder, not after the scene file
        assert (shelf / name / f"{name}.mp4").is_file() and (shelf / name / "review.html").is_file()
        assert json.loads((shelf / name / "report.json").read_text())["settings"].get("library") is None
    ref = tmp_path / "ref"
    r = run_module("shakehead.render", "shelf.toml", "--mesh", "models/more/a.ply", "b.ply", "--out", str(ref),
                   *flags, cwd=tmp_path, timeout=900)
    assert r.returncode == 0, r.stderr
    for name in "ab":
        a, b = _exrs(shelf / name), _exrs(ref / name)
        assert len(a) == 3 and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)), name
    one = tmp_path / "one"
    r = run_module("shakehead.render", "shelf.toml", "--mesh", "b.ply", "--out", str(one), *flags, "--no-video",
                   cwd=tmp_path, timeout=900)
    assert r.returncode == 0, r.stderr
    assert (one / "frames").is_dir() and not (one / "index.html").exists()  # one --mesh FILE: a single job


def test_a_listed_asset_that_is_not_there_is_one_line_and_exit_2(tmp_path):
    write_figure(tmp_path / "a.ply")
    (tmp_path / "shelf.toml").write_text(SHELF.format(assets='["a.ply", "gone/"]'))
    r = run_module("shakehead.render", "shelf.toml", "--no-progress", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shakehead: error: shelf.toml: [library] assets[1] = 'gone/'"), \
        r.stderr
    assert "must be a mesh file or a folder of them" in lines[0] and not (tmp_path / "out").exists()


def test_the_next_assets_mesh_is_read_while_one_renders(tmp_path, monkeypatch):
    """Scene loads overlap with rendering: the reader thread reads each mesh, the next asset's while this
    one renders, and a broken one's error still lands on its own card."""
    import threading

    import shakehead
    from shakehead import api
    from shakehead.job import plan

    (tmp_path / "lib").mkdir()
    write_figure(tmp_path / "lib" / "a.ply")
    (tmp_path / "lib" / "b.ply").write_text("ply\nformat ascii 1.0\nelement vertex 1\nend_header\n0 0\n")
    write_figure(tmp_path / "lib" / "c.ply")
    events, read, job = [], plan.load_mesh, api.render_job

    def reading(path, *args, **kw):  # every read of a mesh, by the job's plan too
        events.append(("read", Path(path).name, threading.current_thread().name))
        return read(path, *args, **kw)

    def rendering(scene, **kw):
        try:
            return job(scene, **kw)
        finally:
            events.append(("done", scene.mesh.path.name, threading.current_thread().name))

    monkeypatch.setattr(plan, "load_mesh", reading)
    monkeypatch.setattr(api, "render_job", rendering)
    report = shakehead.render_library(tmp_path / "lib", out=tmp_path / "out", turntable=True, frames=2,
                                      size=[16, 12], spp=1, log=lambda line: None)
    assert [a.status for a in report.assets] == ["rendered", "error", "rendered"], report.assets
    reads = [e for e in events if e[0] == "read"]
    assert [e[1] for e in reads] == ["a.ply", "b.ply", "c.ply"] and all(
        e[2].startswith("shakehead-next-mesh") for e in reads), events
    assert events.index(reads[1]) < events.index(("done", "a.ply", threading.current_thread().name)), events
