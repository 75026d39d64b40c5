"""Bad input: exit code 2, one line on stderr, no traceback, no frame files.

The commands' ``main(argv)`` runs in this process (the same code a child process would run,
without starting ~30 interpreters); a few tests start real ones, so that the true exit path
(``python -m ...``, sys.exit, the interpreter's own stderr) stays covered.
"""

import json

import pytest

from conftest import run_module
from shakehead import spline
from shakehead.diff import __main__ as diff_cli
from shakehead.render import __main__ as render_cli


def check_lines(code, err, *needles):
    assert code == 2, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def check_no_output(out):
    assert not (out / "frames").exists() or not any((out / "frames").iterdir())
    assert not (out / "transforms.json").exists()


def rejected(capsys, main, argv, out, *needles):
    """Run ``main(argv)`` here; check the exit code, the one line, and that nothing was written."""
    code = main(argv)
    captured = capsys.readouterr()
    line = check_lines(code, captured.err, *needles)
    if out is not None:
        check_no_output(out)
    return line


def scene_with(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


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
    ('[render]\nview = "agxx"\n', ("[render] view = 'agxx'", "standard, agx, filmic, neutral", "did you mean 'agx'")),
    ('[render]\nexposure = 11\n', ("[render] exposure = 11", "<= 10")),
    ('[render]\nexposure = nan\n', ("[render] exposure = nan", "finite")),
])
def test_bad_scene_files(tmp_path, capsys, text, needles):
    scene = scene_with(tmp_path, text)
    out = tmp_path / "out"
    rejected(capsys, render_cli.main, [str(scene), "--out", str(out)], out, str(scene), *needles)


def test_bad_scene_file_in_a_real_process(tmp_path):
    """The same contract through ``python -m shakehead.render``: exit status 2, one line, nothing written."""
    scene = scene_with(tmp_path, '[animation]\nframs_per_key = 3\n')
    out = tmp_path / "out"
    r = run_module("shakehead.render", str(scene), "--out", str(out))
    check_lines(r.returncode, r.stderr, str(scene), "unknown key 'frams_per_key'")
    check_no_output(out)
    assert not out.exists()


def test_missing_scene_file(tmp_path, capsys):
    out = tmp_path / "out"
    rejected(capsys, render_cli.main, [str(tmp_path / "nope.toml"), "--out", str(out)], out, "nope.toml", "not found")


@pytest.mark.parametrize("flag, value, needle", [
    ("--frames", "0", "--frames"), ("--frames", "-3", "--frames"), ("--frames", "2.5", "--frames"),
    ("--frames", "abc", "--frames"), ("--size", "32", "WxH"), ("--size", "0x10", "WxH"),
    ("--size", "axb", "WxH"), ("--spp", "0", "--spp"), ("--variant", "gpu", "--variant"),
    ("--view", "agxx", "standard', 'agx', 'filmic', 'neutral"), ("--exposure", "11", "--exposure"),
    ("--exposure", "nan", "--exposure"), ("--exposure", "bright", "--exposure"),
])
def test_bad_flags(tmp_path, capsys, flag, value, needle):
    out = tmp_path / "out"
    rejected(capsys, render_cli.main, ["--out", str(out), flag, value], out, needle)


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
def test_bad_meshes(tmp_path, capsys, kind, needle):
    mesh = _mesh_file(tmp_path, kind)
    scene = scene_with(tmp_path, f'[mesh]\npath = "{mesh.as_posix()}"\n')
    out = tmp_path / "out"
    rejected(capsys, render_cli.main, [str(scene), "--out", str(out)], out, mesh.name, needle)


def test_output_folder_that_cannot_be_created(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    rejected(capsys, render_cli.main, ["--out", str(blocker / "out")], None, "cannot create output folder")
    assert blocker.read_text() == "not a folder"


def test_help():
    r = run_module("shakehead.render", "--help")
    assert r.returncode == 0
    for flag in ("--frames", "--out", "--spp", "--size", "--seed", "--fps", "--loops", "--variant", "--threads",
                 "--view", "--exposure", "--no-video"):
        assert flag in r.stdout


def test_spline_cli(tmp_path, capsys):
    assert spline.main(["--frames", "80", "--stdout"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["frames"]) == 320 and doc["timing"]["frames_per_key"] == 80
    out = tmp_path / "sp"
    assert spline.main(["--frames", "5", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"transforms.json", "euler.csv", "euler.png", "motion.png"}
    capsys.readouterr()
    rejected(capsys, spline.main, ["--frames", "0"], None, "--frames")


def test_default_scene_found_from_another_folder(tmp_path):
    r = run_module("shakehead.spline", "--frames", "3", "--stdout", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["scene"] == "shakehead"


@pytest.mark.parametrize("text, needle", [
    ("render = 5\n", "[render]"),  # a key that should be a table, with --spp given too
    ("[camera]\nfov = 1" + "0" * 400 + "\n", "fov"),  # a huge TOML integer
])
def test_odd_values_still_get_one_line(tmp_path, capsys, text, needle):
    scene = scene_with(tmp_path, text)
    out = tmp_path / "out"
    rejected(capsys, render_cli.main, [str(scene), "--out", str(out), "--spp", "8"], out, needle)


def test_diff_of_folders_that_are_not_outputs(tmp_path, capsys):
    (tmp_path / "golden").mkdir()
    (tmp_path / "test" / "frames").mkdir(parents=True)
    golden, test = str(tmp_path / "golden"), str(tmp_path / "test")
    rejected(capsys, diff_cli.main, [golden, test], None, "GOLDEN", "not a render output folder")
    (tmp_path / "golden" / "frames").mkdir()
    rejected(capsys, diff_cli.main, [golden, test], None, "frames/ holds no .exr frame")
    rejected(capsys, diff_cli.main, [golden, test, "--only", "3-1"], None, "--only")
    rejected(capsys, diff_cli.main, [golden], None, "TEST")
