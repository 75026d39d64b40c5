"""``python -m shakehead.render --mesh PATH``: a bare mesh, no scene file, shown upright facing the camera."""

import json

import numpy as np
import pytest

from assets import write_figure
from conftest import run_module
from shakehead.output import frames


def silhouette(path):
    img = frames.read_png(path).astype(float).mean(axis=2) / 255.0
    return np.abs(img - img[0, 0]) > 0.03  # the corner is backdrop


def symmetry(m):
    return np.sum(m & m[:, ::-1]) / np.sum(m | m[:, ::-1])


@pytest.mark.parametrize("motion", [[], ["--turntable"]])
def test_bare_z_up_stl_renders_upright_in_out_stem(tmp_path, motion):
    mesh = write_figure(tmp_path / "robot.stl", up="+z", front="-y")  # CAD: Z up, front view along +y
    r = run_module("shakehead.render", "--mesh", "robot.stl", *motion, "--frames", "4", "--size", "40x40",
                   "--spp", "4", "--ground", "none", "--no-progress", "--no-video", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out" / "robot"  # named after the mesh
    assert "mesh robot.stl: up +Z, front -Y (STL comes from CAD" in r.stderr
    rep = json.loads((out / "report.json").read_text())
    assert rep["mesh"]["path"] == str(mesh.resolve())
    assert rep["mesh"]["orientation"]["up"] == "+z" and rep["mesh"]["orientation"]["front"] == "-y"
    front = silhouette(out / "frames" / "0000.png")
    rows, cols = np.flatnonzero(front.any(axis=1)), np.flatnonzero(front.any(axis=0))
    assert len(rows) > 1.5 * len(cols)  # 2 tall, 1 wide: standing, not lying on its back
    assert symmetry(front) > 0.9
    side = silhouette(out / "frames" / "0001.png")  # a turntable quarter turn, or part way to key 1
    assert symmetry(side) < symmetry(front)


def test_up_and_front_flags_override_the_format(tmp_path):
    write_figure(tmp_path / "lying.ply", up="-x", front="+y")
    r = run_module("shakehead.render", "--mesh", str(tmp_path / "lying.ply"), "--up", "-x", "--front", "+y",
                   "--frames", "1", "--size", "40x40", "--spp", "4", "--ground", "none", "--no-progress", "--no-video",
                   "--only", "0", "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    front = silhouette(tmp_path / "o" / "frames" / "0000.png")
    assert len(np.flatnonzero(front.any(axis=1))) > 1.5 * len(np.flatnonzero(front.any(axis=0)))
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert "up set by mesh.up" in report["mesh"]["orientation"]["reason"]
