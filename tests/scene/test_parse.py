import math
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from shakehead.errors import SceneError
from shakehead.scene import ORIGINAL_KEYFRAMES, load_scene, parse_scene
from shakehead.scene.model import DEFAULT_MESH


def test_defaults_hold_the_original_keyframes():
    s = parse_scene({})
    np.testing.assert_array_equal(s.animation.keyframes, np.array(ORIGINAL_KEYFRAMES))
    assert s.animation.frames_per_key == 50 and s.animation.loop and s.animation.boundary == "periodic"
    assert s.animation.fps == 30 and s.animation.euler_order == "xyz"
    assert s.mesh.path == DEFAULT_MESH
    with pytest.raises(ValueError):
        s.animation.keyframes[0, 0] = 1.0  # frozen


def test_default_scene_file():
    s = load_scene(ROOT / "scenes" / "shakehead.toml")
    assert s.name == "shakehead"
    np.testing.assert_array_equal(s.animation.keyframes, np.array(ORIGINAL_KEYFRAMES))
    assert s.mesh.path.resolve() == (ROOT / "scenes" / "head.ply").resolve()
    np.testing.assert_allclose(s.mesh.orientation, [math.pi, 0, 0])


def test_open_track_defaults_to_natural():
    assert parse_scene({"animation": {"loop": False}}).animation.boundary == "natural"


def test_overrides_replace_file_values():
    s = parse_scene({"animation": {"frames_per_key": 10}}, overrides={"animation.frames_per_key": 80,
                                                                     "render.size": [64, 48]})
    assert s.animation.frames_per_key == 80 and (s.render.width, s.render.height) == (64, 48)


@pytest.mark.parametrize("raw, pattern", [
    ({"animation": {"frams_per_key": 3}},
     r"unknown key 'frams_per_key' in \[animation\]; did you mean 'frames_per_key'\?"),
    ({"rendr": {}}, r"unknown key 'rendr' at the top level; did you mean 'render'\?"),
    ({"animation": {"keyframes": [[0, 0, 0]]}}, r"keyframes .*at least 2 keyframes"),
    ({"animation": {"keyframes": [[0, 0, 0], [1, 2]]}},
     r"keyframes\[1\] = \[1, 2\]: each keyframe must be 3 finite numbers"),
    ({"animation": {"keyframes": [[0, 0, 0], [1, 2, "a"]]}}, r"keyframes\[1\]"),
    ({"animation": {"keyframes": [[0, 0, 0], [1, 2, float("nan")]]}}, r"keyframes\[1\]"),
    ({"animation": {"boundary": "natrual"}},
     r"boundary = 'natrual': must be one of natural, periodic, clamped; did you mean 'natural'\?"),
    ({"animation": {"euler_order": "xxz"}}, r"euler_order = 'xxz': must be one of"),
    ({"animation": {"frames_per_key": 0}}, r"frames_per_key = 0: must be an integer >= 1"),
    ({"animation": {"frames_per_key": 2.5}}, r"frames_per_key = 2.5"),
    ({"animation": {"loop": False, "boundary": "periodic", "keyframes": [[0, 0, 0], [1, 0, 0]]}},
     r"periodic open track"),
    ({"render": {"spp": 0}}, r"\[render\] spp = 0: must be an integer >= 1"),
    ({"render": {"size": [0, 10]}}, r"\[render\] size = \[0, 10\]"),
    ({"render": {"variant": "gpu"}}, r"variant = 'gpu'"),
    ({"render": {"integrator": "pth"}}, r"integrator = 'pth': must be one of lights, path; did you mean 'path'\?"),
    ({"render": {"denoise": "optix"}}, r"denoise = 'optix': must be one of none, oidn, indirect"),
    ({"render": {"denoise": "indirect", "integrator": "path"}},
     r"\[render\] denoise = 'indirect': needs integrator = \"lights\" \(integrator \"path\" does not split"),
    ({"render": {"denoise_quality": "hgh"}}, r"denoise_quality = 'hgh': must be one of fast, balanced, high"),
    ({"video": {"preset": "veryfst"}}, r"preset = 'veryfst': must be one of ultrafast, .*; did you mean 'veryfast'\?"),
    ({"lights": [{"type": "spot"}]}, r"\[lights\[0\]\] type = 'spot'"),
    ({"animation": {"fps": -1}}, r"fps = -1"),
])
def test_errors_name_key_and_valid_values(raw, pattern):
    with pytest.raises(SceneError, match=pattern):
        parse_scene(raw, source=Path("s.toml"))


def test_file_errors(tmp_path):
    with pytest.raises(SceneError, match="scene file not found"):
        load_scene(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[animation]\nframes_per_key = = 3\n')
    with pytest.raises(SceneError, match=r"bad.toml: TOML syntax error: .*line 3"):
        load_scene(bad)


def test_mesh_path_relative_to_scene_file(tmp_path):
    p = tmp_path / "sub" / "s.toml"
    p.parent.mkdir()
    p.write_text('[mesh]\npath = "m.obj"\n')
    assert load_scene(p).mesh.path == p.parent.resolve() / "m.obj"


def test_a_mesh_without_keys_gets_the_default_motion_relative_to_upright():
    from shakehead.scene import RELATIVE_KEYFRAMES

    s = parse_scene({"mesh": {"path": "/x/duck.glb"}})
    assert s.name == "duck"  # no scene file: named after the mesh
    np.testing.assert_array_equal(s.animation.keyframes, np.array(RELATIVE_KEYFRAMES))
    np.testing.assert_array_equal(s.animation.keyframes[0], [0, 0, 0])
    # the same motion as the original's, less its half turn about x (scipy "xyz": R = Rz Ry Rx)
    from scipy.spatial.transform import Rotation

    orig = Rotation.from_euler("xyz", np.array(ORIGINAL_KEYFRAMES))
    rel = Rotation.from_euler("xyz", s.animation.keyframes)
    np.testing.assert_allclose((rel * Rotation.from_euler("x", math.pi)).as_matrix(), orig.as_matrix(), atol=1e-12)
    # a scene that turns the mesh itself, or gives keys, keeps what it says
    turned = parse_scene({"mesh": {"path": "h.ply", "orientation": [math.pi, 0, 0]}})
    np.testing.assert_array_equal(turned.animation.keyframes, np.array(ORIGINAL_KEYFRAMES))
    keyed = parse_scene({"mesh": {"path": "h.ply"}, "animation": {"keyframes": [[1, 0, 0], [2, 0, 0]]}})
    np.testing.assert_array_equal(keyed.animation.keyframes[:, 0], [1, 2])


def test_up_front_and_material_source_keys():
    s = parse_scene({"mesh": {"path": "a.stl", "up": "Z", "front": -30}, "material": {"source": "scene"}})
    assert (s.mesh.up, s.mesh.front, s.material.source) == ("+z", -30.0, "scene")
    assert parse_scene({}).mesh.up == "auto" and parse_scene({}).material.source == "asset"
    assert parse_scene(s.to_dict()).mesh == s.mesh
    for table, needle in [({"mesh": {"up": "up"}}, "[mesh] up = 'up': must be auto or an axis"),
                          ({"mesh": {"front": "sideways"}}, "or a yaw in degrees"),
                          ({"material": {"source": "assets"}}, "did you mean 'asset'")]:
        with pytest.raises(SceneError) as err:
            parse_scene(table)
        assert needle in str(err.value)


def test_render_quality_keys_default_and_round_trip():
    s = parse_scene({})
    assert (s.render.integrator, s.render.denoise, s.render.denoise_quality) == ("lights", "none", "fast")
    old = parse_scene({"render": {"integrator": "path", "denoise": "oidn", "denoise_quality": "high"}})
    assert parse_scene(old.to_dict()).render == old.render


def test_the_map_lit_looks_denoise_by_default_and_a_key_given_wins():
    studio = parse_scene({"look": "studio"})
    assert studio.render.denoise == "indirect" and studio.render.integrator == "lights"
    assert parse_scene({"look": "outdoor"}).render.denoise == "indirect"
    assert parse_scene({"look": "rig"}).render.denoise == "none" and parse_scene({}).render.denoise == "none"
    assert parse_scene({"look": "studio", "render": {"denoise": "none"}}).render.denoise == "none"
    assert parse_scene({"look": "studio", "render": {"denoise": "oidn"}}).render.denoise == "oidn"
    # the split is the lights integrator's: under another the look renders raw, a denoiser asked for is refused
    assert parse_scene({"look": "studio", "render": {"integrator": "path"}}).render.denoise == "none"
    with pytest.raises(SceneError, match="needs integrator"):
        parse_scene({"look": "studio", "render": {"integrator": "path", "denoise": "indirect"}})
