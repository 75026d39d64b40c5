"""Bad input: exit code 2, one line on stderr, no traceback, no frame files."""

import json

import pytest

from conftest import ROOT, run_module


def check_rejected(r, out, *needles):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    assert not (out / "frames").exists() or not any((out / "frames").iterdir())
    assert not (out / "transforms.json").exists()


def scene_with(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


HEAD = (ROOT / "scenes" / "head.ply").as_posix()


@pytest.mark.parametrize("text, needles", [
    ('name = "x"\n[animation]\nframes_per_key = = 3\n', ("TOML syntax error", "line 3")),
    ('[animation]\nframs_per_key = 3\n',
     ("unknown key 'frams_per_key' in [animation]", "did you mean 'frames_per_key'")),
    ('[animation]\nkeyframes = [[0, 0, 0]]\n', ("keyframes", "at least 2")),
    ('[animation]\nkeyframes = [[0, 0, 0], [1, 2, nan]]\n', ("keyframes[1]", "3 finite numbers")),
    ('[animation]\nkeyframes = [[0, 0, 0], [1, 2]]\n', ("keyframes[1]",)),
    ('[animation]\nboundary = "cubic"\n', ("boundary = 'cubic'", "natural, periodic, clamped")),
    ('[animation]\neuler_order = "xyzz"\n', ("euler_order = 'xyzz'",)),
    ('[render]\nspp = 0\n', ("spp = 0", ">= 1")),
])
def test_bad_scene_files(tmp_path, text, needles):
    scene = scene_with(tmp_path, text)
    out = tmp_path / "out"
    check_rejected(run_module("shakehead.render", str(scene), "--out", str(out)), out, str(scene), *needles)


def test_missing_scene_file(tmp_path):
    out = tmp_path / "out"
    check_rejected(run_module("shakehead.render", str(tmp_path / "nope.toml"), "--out", str(out)), out,
                   "nope.toml", "not found")


@pytest.mark.parametrize("flag, value, needle", [
    ("--frames", "0", "--frames"), ("--frames", "-3", "--frames"), ("--frames", "2.5", "--frames"),
    ("--frames", "abc", "--frames"), ("--size", "32", "WxH"), ("--size", "0x10", "WxH"),
    ("--size", "axb", "WxH"), ("--spp", "0", "--spp"), ("--variant", "gpu", "--variant"),
])
def test_bad_flags(tmp_path, flag, value, needle):
    out = tmp_path / "out"
    check_rejected(run_module("shakehead.render", "--out", str(out), flag, value), out, needle)


def _mesh_file(tmp_path, kind):
    if kind == "missing":
        return tmp_path / "none.obj"
    p = tmp_path / {"empty": "e.obj", "unreadable": "u.ply", "faceless": "f.obj", "nan": "n.obj"}[kind]
    p.write_bytes({"empty": b"", "unreadable": b"ply\nformat nonsense\n\x00\x01garbage",
                   "faceless": b"v 0 0 0\nv 1 0 0\nv 0 1 0\n",
                   "nan": b"v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n"}[kind])
    return p


@pytest.mark.parametrize("kind, needle", [("missing", "not found"), ("empty", "empty"), ("unreadable", "cannot read"),
                                          ("faceless", "face"), ("nan", "not finite")])
def test_bad_meshes(tmp_path, kind, needle):
    mesh = _mesh_file(tmp_path, kind)
    scene = scene_with(tmp_path, f'[mesh]\npath = "{mesh.as_posix()}"\n')
    out = tmp_path / "out"
    r = run_module("shakehead.render", str(scene), "--out", str(out))
    check_rejected(r, out, mesh.name, needle)


def test_output_folder_that_cannot_be_created(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    out = blocker / "out"
    r = run_module("shakehead.render", "--out", str(out))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "cannot create output folder" in r.stderr
    assert "Traceback" not in r.stderr


def test_help():
    r = run_module("shakehead.render", "--help")
    assert r.returncode == 0
    for flag in ("--frames", "--out", "--spp", "--size", "--seed", "--fps", "--loops", "--variant", "--threads",
                 "--no-video"):
        assert flag in r.stdout


def test_spline_cli(tmp_path):
    r = run_module("shakehead.spline", "--frames", "80", "--stdout")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert len(doc["frames"]) == 320 and doc["timing"]["frames_per_key"] == 80
    out = tmp_path / "sp"
    r = run_module("shakehead.spline", "--frames", "5", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert {p.name for p in out.iterdir()} == {"transforms.json", "euler.csv", "euler.png", "motion.png"}
    bad = run_module("shakehead.spline", "--frames", "0")
    assert bad.returncode == 2 and "--frames" in bad.stderr and "Traceback" not in bad.stderr


def test_default_scene_found_from_another_folder(tmp_path):
    r = run_module("shakehead.spline", "--frames", "3", "--stdout", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["scene"] == "shakehead"


@pytest.mark.parametrize("text, needle", [
    ("render = 5\n", "[render]"),  # a key that should be a table, with --spp given too
    ("[camera]\nfov = 1" + "0" * 400 + "\n", "fov"),  # a huge TOML integer
])
def test_odd_values_still_get_one_line(tmp_path, text, needle):
    scene = scene_with(tmp_path, text)
    out = tmp_path / "out"
    check_rejected(run_module("shakehead.render", str(scene), "--out", str(out), "--spp", "8"), out, needle)
