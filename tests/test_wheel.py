"""The install a user does: the sdist and a wheel built from it, installed into a fresh virtual environment,
run from an empty folder with no checkout in sight; and the package data that makes that work.

The fresh environment has no pip and no copies of the dependencies: a .pth file puts this interpreter's
site-packages (numpy, Mitsuba, ...) after its own, so that only shakehead comes from the wheel. The test
takes about 15 s on 2 busy cores (the sdist and the wheel 6 s, the two renders most of the rest); it runs in CI, where
``build`` comes with the test extra.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

from conftest import ROOT, require_module

PACKAGED = ROOT / "shakehead" / "data" / "scenes"
TINY = ["--frames", "2", "--size", "64x48", "--spp", "4"]


def test_packaged_default_scene_is_the_checkouts():
    """scenes/ is the user-facing copy; the package's copy is what a wheel renders: the same files."""
    for name in ("shakehead.toml", "head.ply"):
        assert (PACKAGED / name).read_bytes() == (ROOT / "scenes" / name).read_bytes(), \
            f"{name}: scenes/ and shakehead/data/scenes/ differ (copy the one you changed over the other)"


def test_default_scene_without_a_scenes_folder_is_the_packaged_one(tmp_path):
    """From a folder with no scenes/, the default scene and its mesh are package data, and render the same
    frames as the checkout's (the mesh digest is of the mesh's content, not its path)."""
    from shakehead.api import DEFAULT_SCENE, default_scene, load_scene
    from shakehead.mesh.load import load_mesh
    from shakehead.scene.model import DEFAULT_MESH

    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert default_scene() == DEFAULT_SCENE and DEFAULT_SCENE.parent == PACKAGED
        scene = load_scene()
    finally:
        os.chdir(cwd)
    assert scene.mesh.path.resolve() == DEFAULT_MESH.resolve() == (PACKAGED / "head.ply").resolve()
    assert load_mesh(DEFAULT_MESH).digest == load_mesh(ROOT / "scenes" / "head.ply").digest


def _source_copy(dst: Path) -> Path:
    """What the sdist is made of, copied: building writes build/ and *.egg-info beside pyproject.toml."""
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, dst / name)
    shutil.copytree(ROOT / "shakehead", dst / "shakehead", ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def _fresh_venv(where: Path, wheel: Path) -> Path:
    """A virtual environment holding the wheel alone, this interpreter's packages behind it; its bin/."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(where)], check=True, timeout=120)
    py = where / "bin" / "python"
    # pip of this interpreter installs into the new one (before the .pth exists: with it, pip would take
    # the shakehead installed here, editable, as already installed)
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps", str(wheel)],
                   check=True, timeout=300)
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    here = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(site) / "shakehead-test-deps.pth").write_text("\n".join(sorted(here)) + "\n")
    return where / "bin"


def test_wheel_renders_the_default_scene_from_an_empty_folder(tmp_path):
    require_module("build")
    (tmp_path / "src").mkdir()
    src = _source_copy(tmp_path / "src")
    dist = tmp_path / "dist"
    # python -m build: the sdist, then the wheel from the sdist (so the sdist must hold the package data too)
    b = subprocess.run([sys.executable, "-m", "build", "-q", "-o", str(dist), str(src)], capture_output=True,
                       text=True, timeout=600)
    assert b.returncode == 0, b.stdout[-2000:] + b.stderr[-2000:]
    (sdist,), (wheel,) = dist.glob("*.tar.gz"), dist.glob("*.whl")
    for data in ("shakehead/data/scenes/shakehead.toml", "shakehead/data/scenes/head.ply",
                 "shakehead/data/environments/city.exr"):
        assert data in zipfile.ZipFile(wheel).namelist(), f"the wheel lacks {data}"
    assert any(n.endswith("shakehead/data/scenes/head.ply") for n in tarfile.open(sdist).getnames())
    bin_ = _fresh_venv(tmp_path / "venv", wheel)
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}

    def run(*cmd: str) -> subprocess.CompletedProcess:
        r = subprocess.run(list(cmd), cwd=empty, env=env, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"{' '.join(cmd)}:\n{r.stdout[-2000:]}{r.stderr[-2000:]}"
        return r

    where = run(str(bin_ / "python"), "-c", "import shakehead; print(shakehead.__file__)").stdout.strip()
    assert Path(where).is_relative_to(tmp_path / "venv"), f"imported {where}, not the wheel's"
    assert run(str(bin_ / "shakehead"), "--version").stdout.strip() == "shakehead 0.1.0"
    run(str(bin_ / "shakehead"), "render", *TINY, "--no-progress")
    out = empty / "out" / "shakehead"
    assert len(list((out / "frames").glob("*.exr"))) == 8 and (out / "shakehead.mp4").stat().st_size > 0
    assert (out / "review.html").is_file()
    mesh = tmp_path / "box.obj"
    require_module("trimesh").creation.box(extents=[1.0, 2.0, 0.5]).export(mesh)
    run(str(bin_ / "shakehead"), "render", "--mesh", str(mesh), "--turntable", *TINY, "--no-progress")
    assert len(list((empty / "out" / "box" / "frames").glob("*.png"))) >= 2
    assert sorted(p.name for p in empty.iterdir()) == ["out"]  # nothing but the outputs written there
