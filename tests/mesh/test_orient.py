"""Right side up: up and front by format or by the scene, baked into the normalized mesh."""

import numpy as np
import pytest

from assets import AXES, write_figure
from shakehead.errors import MeshError
from shakehead.mesh.load import load_mesh
from shakehead.mesh.orient import resolve


@pytest.mark.parametrize("ext, up, front", [("glb", "+y", "+z"), ("gltf", "+y", "+z"), ("obj", "+y", "+z"),
                                            ("ply", "+y", "+z"), ("off", "+y", "+z"), ("stl", "+z", "-y"),
                                            ("3mf", "+z", "-y")])
def test_auto_up_and_front_by_format(ext, up, front):
    u = resolve(f"m.{ext}")
    assert (u.up, u.front) == (up, front) and u.reason
    np.testing.assert_allclose(u.matrix @ AXES[up], [0, 1, 0])
    np.testing.assert_allclose(u.matrix @ AXES[front], [0, 0, 1])
    assert np.isclose(np.linalg.det(u.matrix), 1.0)


def test_y_up_assets_are_not_touched_and_orientation_means_as_stored():
    assert resolve("m.ply").is_identity
    u = resolve("m.stl", as_stored=True)
    assert u.is_identity and "orientation" in u.reason


def test_front_as_yaw_turns_about_up():
    u = resolve("m.glb", front=90.0)  # the front is at +x (+z turned 90 deg counter-clockwise seen from above)
    np.testing.assert_allclose(u.matrix @ [1, 0, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(u.matrix @ [0, 1, 0], [0, 1, 0], atol=1e-12)


def test_front_along_up_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="lies along"):
        resolve("m.glb", up="+z", front="-z")
    path = write_figure(tmp_path / "f.glb")
    with pytest.raises(MeshError, match="f.glb"):
        load_mesh(path, up="+y", front="+y")


@pytest.mark.parametrize("ext, up, front, over", [("stl", "+z", "-y", {}), ("glb", "+y", "+z", {}),
                                                  ("ply", "-x", "+y", {"up": "-x", "front": "+y"})])
def test_the_figure_stands_up_facing_the_camera(tmp_path, ext, up, front, over):
    m = load_mesh(write_figure(tmp_path / f"f.{ext}", up, front), **over)
    v = m.vertices
    assert np.argmax(np.ptp(v, axis=0)) == 1  # tallest along +y
    nose = v[np.argmax(v[:, 2])]
    assert nose[1] > 0.2 and abs(nose[0]) < 0.2  # the nose is in front (+z), high up, on the mid-line
