"""The render key: every field of the Scene either changes it or is excluded by name, and a rerun after a
look, environment, ground or background change re-renders or refuses, never keeps the old frames."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import shakehead
from conftest import ROOT, require_module, run_module
from shakehead.errors import ShakeheadError
from shakehead.files import json_digest
from shakehead.job.key import DENOISER, KEY_EXCLUDED, LOOK_LIGHTING, render_settings
from shakehead.output import frames as frames_io
from shakehead.scene import look as looks, model

#: the valid values of each field that takes one of a set (dotted paths of the walk below)
CHOICES = {
    "look": tuple(looks.LOOKS), "mesh.up": model.UP_AXES, "mesh.front": ("+x", "-z", 30.0),
    "animation.boundary": model.BOUNDARIES, "animation.euler_order": ("zyx", "XYZ"),
    "animation.rotation": model.ROTATIONS, "animation.ease": model.EASES, "lights.type": model.LIGHT_TYPES,
    "material.type": model.MATERIALS, "material.source": model.MATERIAL_SOURCES,
    "render.sampler": model.SAMPLERS, "render.variant": model.VARIANTS, "render.integrator": model.INTEGRATORS,
    "render.denoise": model.DENOISERS, "render.denoise_quality": model.DENOISE_QUALITIES,
    "render.view": model.VIEWS, "video.preset": model.X264_PRESETS,
    "environment.preset": looks.ENVIRONMENT_PRESETS, "environment.follow": looks.ENV_FOLLOW,
    "environment.background": looks.BACKGROUNDS, "ground.mode": looks.GROUND_MODES,
}


def _other(path: str, value, owner):
    """A valid value of field ``path`` other than ``value`` (``owner``: the dataclass that holds it)."""
    if path in CHOICES:
        return next(c for c in CHOICES[path] if c != value)
    if path == "animation.key_times":  # None: evenly spaced; uneven times are kept
        return owner.times() * np.linspace(1.0, 1.5, len(owner.times()))
    if path == "animation.interpolation":
        return ("linear",) * len(value)
    if path == "render.passes":
        return ("depth",) if value != ("depth",) else ()
    if path == "source":
        return Path("elsewhere.toml")
    if path == "environment.file":
        return value  # not walked: the file's content is in the key, its path is not (a test below)
    if path == "environment":  # none: the lights alone
        return looks.Environment()
    if path == "lights":  # none: a look's map alone
        return (model.Light(type="point"),)
    if path == "library.assets":  # a library scene's list
        return (Path("models"),)
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value + 0.5
    if isinstance(value, str):
        return value + "x"
    if isinstance(value, Path):
        return value.with_name("x" + value.name)
    if isinstance(value, np.ndarray):
        return value + 0.1
    if isinstance(value, tuple) and value and all(isinstance(x, (int, float)) for x in value):
        return (value[0] + 0.25, *value[1:])
    raise AssertionError(f"the key test has no other value for {path} = {value!r}: add one to _other")


def _changed(obj, name: str, make):
    """A function: ``obj`` with field ``name`` set to ``make()``."""
    return lambda: dataclasses.replace(obj, **{name: make()})


def _walk(obj, prefix=""):
    """(dotted path, a function making ``obj`` with that field changed) for every leaf field, nested
    dataclasses (and the first of a tuple of them) walked into."""
    for f in dataclasses.fields(obj):
        path, value = f"{prefix}{f.name}", getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            for sub, change in _walk(value, path + "."):
                yield sub, _changed(obj, f.name, change)
        elif isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            for sub, change in _walk(value[0], path + "."):
                yield sub, _changed(obj, f.name, (lambda c, rest: lambda: (c(), *rest))(change, value[1:]))
        else:
            new = _other(path, value, obj)
            yield path, _changed(obj, f.name, lambda new=new: new)


def _key(scene):
    return json_digest(render_settings(scene, "mesh-digest", "llvm_ad_rgb"))


def _excluded(path: str) -> bool:
    return any(path == e or path.startswith(e + ".") for e in KEY_EXCLUDED)


# the default scene (the rig), and a bare mesh's (the studio look: an environment, a shadow catcher)
SCENES = {"rig": lambda: shakehead.load_scene(None),
          "look": lambda: shakehead.load_scene(None, mesh=ROOT / "scenes" / "head.ply")}


@pytest.mark.parametrize("which", list(SCENES))
def test_every_field_changes_the_key_or_is_excluded_by_name(which):
    scene = SCENES[which]()
    base = _key(scene)
    walked, missed, leaky = set(), [], []
    for path, change in _walk(scene):
        walked.add(path)
        if path == "environment.file":
            continue  # excluded as a path: its content is in the key (test_the_environment_files_content_...)
        changed = _key(change()) != base
        if _excluded(path) and changed:
            leaky.append(path)
        elif not _excluded(path) and not changed:
            missed.append(path)
    assert missed == [], f"fields that change no key and are not in KEY_EXCLUDED: {missed}"
    assert leaky == [], f"fields in KEY_EXCLUDED that change the key: {leaky}"
    assert {"render.spp", "ground.mode", "mesh.orientation", "video.crf", "animation.fps"} <= walked
    if which == "rig":
        assert {"lights.radiance", "lights.size", "environment"} <= walked
    else:
        assert {"environment.rotation", "environment.strength", "environment.mis_compensation"} <= walked
    # every exclusion names a real field (or a whole section)
    sections = {p.split(".")[0] for p in walked}
    assert all(e in walked or e in sections for e in KEY_EXCLUDED if e != "environment.file" or which == "look")


def test_the_environment_files_content_is_in_the_key(tmp_path):
    img = np.full((8, 16, 3), 0.5, np.float32)
    path = tmp_path / "sky.exr"
    frames_io.write_exr(path, img, {})
    scene = shakehead.load_scene(None, mesh=ROOT / "scenes" / "head.ply", env=str(path))
    first = _key(scene)
    frames_io.write_exr(path, img * 2, {})  # the same path, another map
    assert _key(scene) != first


def _job(out, **extra):
    return shakehead.render_job(None, mesh=ROOT / "scenes" / "head.ply", turntable=True, frames=4, size=[24, 24],
                                spp=2, out=out, video=False, review=False, **extra)


CHANGES = [{"env_rotation": 180.0}, {"env": "forest"}, {"env_strength": 3.0}, {"ground": "none"},
           {"ground": "visible"}, {"background": "environment"}, {"look": "product"}, {"view": "agx"}]


@pytest.mark.parametrize("change", CHANGES, ids=[next(iter(c)) + "=" + str(next(iter(c.values()))) for c in CHANGES])
def test_a_rerun_after_a_look_change_never_keeps_the_old_frames(tmp_path, change):
    out = tmp_path / "o"
    first = _job(out)
    assert first.frame_count == 4 and first.frames_reused == 0
    before = {p.name: p.read_bytes() for p in (out / "frames").glob("*.exr")}
    with pytest.raises(ShakeheadError, match="rendered with other settings"):
        _job(out, **change)
    # refused, nothing touched; with --force, every frame rendered again
    assert {p.name: p.read_bytes() for p in (out / "frames").glob("*.exr")} == before
    again = _job(out, force=True, **change)
    assert again.frames_reused == 0 and len(again.frames) == 4
    assert all((out / "frames" / n).read_bytes() != b for n, b in before.items())


def test_the_command_line_refuses_a_look_change_in_one_line(tmp_path):
    mesh = str(ROOT / "scenes" / "head.ply")
    args = ["--mesh", mesh, "--turntable", "--frames", "4", "--size", "24x24", "--spp", "2", "--out",
            str(tmp_path / "o"), "--no-video", "--no-progress"]
    assert run_module("shakehead.render", *args).returncode == 0
    r = run_module("shakehead.render", *args, "--env-rotation", "180")
    assert r.returncode == 2, r.stdout + r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert "environment.rotation: 180.0 here, 0.0 there" in last and "Traceback" not in r.stderr


def test_frames_of_an_older_key_layout_are_rendered_again_not_refused(tmp_path):
    out = tmp_path / "o"
    _job(out)
    exr = out / "frames" / "0001.exr"
    channels, attrs = frames_io.read_channels(exr)
    # an older shakehead's record: its settings an allow-list without the key's layout, another key
    attrs["settings"] = {k: v for k, v in attrs["settings"].items() if k != "key_schema"}
    attrs["render_key"], attrs["frame_hash"] = "0" * 64, "0" * 64
    frames_io.write_exr(exr, np.stack([channels[c] for c in "RGB"], axis=2), attrs)
    again = _job(out)  # no refusal: that frame alone is rendered again
    assert again.frames_reused == 3 and [f.index for f in again.frames if not f.reused] == [1]
    assert frames_io.read_attrs(exr)["settings"]["key_schema"] == 2


def test_frames_of_the_looks_older_lighting_are_rendered_again_not_refused(tmp_path):
    out = tmp_path / "o"
    _job(out)  # a bare mesh: the studio look
    exr = out / "frames" / "0002.exr"
    channels, attrs = frames_io.read_channels(exr)
    assert attrs["settings"]["look_lighting"] == LOOK_LIGHTING
    attrs["settings"]["look_lighting"] = LOOK_LIGHTING - 1  # rendered by the looks' previous build
    attrs["render_key"], attrs["frame_hash"] = "0" * 64, "0" * 64
    frames_io.write_exr(exr, np.stack([channels[c] for c in "RGB"], axis=2), attrs)
    again = _job(out)
    assert again.frames_reused == 3 and [f.index for f in again.frames if not f.reused] == [2]
    assert frames_io.read_attrs(exr)["settings"]["look_lighting"] == LOOK_LIGHTING


def test_a_shadow_catcher_under_the_rig_keys_on_the_looks_lighting():
    scene = shakehead.load_scene(mesh=str(ROOT / "scenes" / "head.ply"), look="rig")
    caught = dataclasses.replace(scene, ground=dataclasses.replace(scene.ground, mode="shadow"))
    assert scene.environment is None and "look_lighting" not in render_settings(scene, "d", "llvm_ad_rgb", 1)
    assert render_settings(caught, "d", "llvm_ad_rgb", 1)["look_lighting"] == LOOK_LIGHTING


def test_frames_of_an_older_denoiser_are_rendered_again_not_refused(tmp_path):
    require_module("pyoidn")
    out = tmp_path / "o"
    _job(out, denoise="oidn")
    exr = out / "frames" / "0001.exr"
    channels, attrs = frames_io.read_channels(exr)
    assert attrs["settings"]["denoiser"] == DENOISER
    attrs["settings"]["denoiser"] = DENOISER - 1  # denoised by the previous build
    attrs["render_key"], attrs["frame_hash"] = "0" * 64, "0" * 64
    frames_io.write_exr(exr, np.stack([channels[c] for c in "RGB"], axis=2), attrs)
    again = _job(out, denoise="oidn")
    assert again.frames_reused == 3 and [f.index for f in again.frames if not f.reused] == [1]
    assert frames_io.read_attrs(exr)["settings"]["denoiser"] == DENOISER
    plain = render_settings(shakehead.load_scene(), "d", "llvm_ad_rgb", 1)
    assert "denoiser" not in plain  # frames without the denoiser keep their keys


#: build entries of the key (job.key.BUILD_ENTRIES) that change a frame's random numbers, not its picture, and
#: a job that records each: the flat look's constant sky split at the camera ray's vertex
#: (render.integrator.sky_split); adaptive sampling's passes under lights one progressive sequence a pixel
#: (render.sobol)
OLDER_BUILDS = [("sky_split", {"look": "flat"}), ("adaptive_sequence", {"look": "rig", "adaptive": True})]


@pytest.mark.parametrize("entry,options", OLDER_BUILDS, ids=[e for e, _ in OLDER_BUILDS])
def test_frames_of_the_build_before_a_new_sampling_are_rendered_again_not_refused(tmp_path, entry, options):
    """Frames an older build rendered (no such entry in their record) are rendered again once, never refused
    as other settings; the default scene, which has neither, keeps its key."""
    out = tmp_path / "o"
    _job(out, **options)
    exr = out / "frames" / "0001.exr"
    channels, attrs = frames_io.read_channels(exr)
    value = attrs["settings"][entry]
    assert value > 0
    del attrs["settings"][entry]  # as the build before it recorded the frame
    attrs["render_key"], attrs["frame_hash"] = "0" * 64, "0" * 64
    frames_io.write_exr(exr, np.stack([channels[c] for c in "RGBA" if c in channels], axis=2), attrs)
    again = _job(out, **options)
    assert again.frames_reused == 3 and [f.index for f in again.frames if not f.reused] == [1]
    assert frames_io.read_attrs(exr)["settings"][entry] == value
    assert entry not in render_settings(shakehead.load_scene(), "d", "llvm_ad_rgb", 1)


def test_the_build_entries_name_what_each_frame_was_built_with():
    """The flat look's sky split is SKY_SPLIT; adaptive jobs under lights record ADAPTIVE_SEQUENCE, those
    inside Mitsuba's aov integrator (an AOV pass: Mitsuba's samplers) and fixed-spp ones do not."""
    from shakehead.job.key import ADAPTIVE_SEQUENCE
    from shakehead.render.integrator import SKY_SPLIT

    flat = render_settings(shakehead.load_scene(mesh=ROOT / "scenes" / "head.ply", look="flat"), "d", "llvm_ad_rgb", 1)
    assert flat["sky_split"] == SKY_SPLIT
    adaptive = render_settings(shakehead.load_scene(overrides={"render.adaptive": True}), "d", "llvm_ad_rgb", 1)
    assert adaptive["adaptive_sequence"] == ADAPTIVE_SEQUENCE
    aov = shakehead.load_scene(overrides={"render.adaptive": True, "render.passes": ["normal"]})
    assert "adaptive_sequence" not in render_settings(aov, "d", "llvm_ad_rgb", 1)


def test_frames_of_the_studio_look_before_it_denoised_are_rendered_again_not_refused(tmp_path):
    """The map-lit looks denoise by default (render.denoise = "indirect"): frames a bare mesh got before
    (raw, no denoiser in their record) are rendered again, once, never refused as other settings."""
    require_module("pyoidn")
    out = tmp_path / "o"
    _job(out, denoise="none")  # what the studio look rendered before it denoised by default
    assert "denoiser" not in frames_io.read_attrs(out / "frames" / "0001.exr")["settings"]
    again = _job(out)
    assert again.frames_reused == 0 and len(again.frames) == 4
    settings = frames_io.read_attrs(out / "frames" / "0001.exr")["settings"]
    assert settings["render"]["denoise"] == "indirect" and settings["denoiser"] == DENOISER
