"""The scene's frozen values compare and hash by content, and survive to_dict -> parse_scene."""

import dataclasses

import numpy as np
import pytest

from conftest import ROOT
from shakehead import api
from shakehead.motion.track import build_track
from shakehead.scene import ORIGINAL_KEYFRAMES, Animation, load_scene, parse_scene

SCENE = ROOT / "scenes" / "shakehead.toml"


def test_two_loads_of_a_file_are_equal_and_hash_equal():
    a, b = load_scene(SCENE), load_scene(SCENE)
    assert a is not b and a.animation.keyframes is not b.animation.keyframes
    assert a == b and hash(a) == hash(b)
    assert a.animation == b.animation and hash(a.animation) == hash(b.animation)
    assert a.mesh == b.mesh and hash(a.mesh) == hash(b.mesh)
    assert len({a, b}) == 1


@pytest.mark.parametrize("key, value", [("animation.frames_per_key", 49), ("animation.keyframes",
                                         [[3.14159, 0, 0], [3.14159, 1.0472, 0.5236]]),
                                        ("mesh.orientation", [0, 0, 0.5]), ("render.spp", 3), ("camera.fov", 31)])
def test_a_changed_key_makes_them_unequal(key, value):
    a, b = load_scene(SCENE), load_scene(SCENE, {key: value})
    assert a != b and not (a == b)
    assert hash(a) != hash(b)  # not required of a hash, but these must not collide


def test_animation_is_a_dict_key():
    a = Animation(keyframes=np.array(ORIGINAL_KEYFRAMES))
    same = Animation(keyframes=[list(k) for k in ORIGINAL_KEYFRAMES])
    other = dataclasses.replace(a, frames_per_key=7)
    cache = {a: "a", other: "other"}
    assert cache[same] == "a" and cache[dataclasses.replace(same, frames_per_key=7)] == "other"
    assert a != "not an animation" and len(cache) == 2


def test_tracks_are_equal_by_content_hash():
    anim = load_scene(SCENE, {"animation.frames_per_key": 6}).animation
    t1, t2 = build_track("s", anim, 3), build_track("s", anim, 3)
    assert t1 == t2 and hash(t1) == hash(t2) and t1.content_hash == t2.content_hash
    assert t1 != build_track("s", anim, 4)  # another seed
    assert t1 != build_track("other", anim, 3)  # another scene name (in the header)
    assert t1 != build_track("s", dataclasses.replace(anim, fps=24.0), 3)
    assert len({t1, t2}) == 1


def test_animation_without_interpolation_keeps_every_keyframe():
    """An Animation built in code (no interpolation given) writes and reads back all its keys."""
    anim = Animation(keyframes=np.array(ORIGINAL_KEYFRAMES), frames_per_key=12, loop=False, boundary="natural")
    assert anim.interpolation == ("cubic",) * 4
    scene = dataclasses.replace(parse_scene({}), animation=anim)
    d = scene.to_dict()
    keys = d["animation"]["keyframes"]
    assert len(keys) == 4 and [k["euler"] for k in keys] == [list(k) for k in ORIGINAL_KEYFRAMES]
    assert [k["interpolation"] for k in keys] == ["cubic"] * 4
    back = parse_scene(d)
    assert back == scene and hash(back) == hash(scene) and back.to_dict() == d
    np.testing.assert_array_equal(back.animation.keyframes, anim.keyframes)
    assert build_track("x", back.animation) == build_track("x", anim)


def test_loaded_scene_round_trips_through_to_dict():
    s = load_scene(SCENE)
    back = parse_scene(s.to_dict(), source=s.source)
    assert back == s and back.to_dict() == s.to_dict()


def test_uneven_key_times_survive_the_round_trip():
    keys = [{"euler": [0, 0, 0], "frame": 0}, {"euler": [0, 1, 0], "time": 0.5}, {"euler": [0, 2, 0], "frame": 40}]
    s = parse_scene({"animation": {"keyframes": keys, "loop": False}})
    np.testing.assert_allclose(s.animation.times(), [0, 0.5, 40 / 30])
    assert parse_scene(s.to_dict()) == s


def test_options_on_a_scene_value_act_as_on_its_file():
    """--frames on a Scene object respaces evenly timed keys, as it does when given with the file."""
    via_value = api.load_scene(load_scene(SCENE), frames=10)
    via_file = api.load_scene(SCENE, frames=10)
    np.testing.assert_allclose(via_value.animation.times(), np.arange(4) * 10 / 30)
    assert via_value == via_file
