"""The fast instance update: bit-identical to the standard update, or not used at all."""

import json

import numpy as np
import pytest

from conftest import ROOT, job_of, require, run_module, tiny_text
from shakehead.output import frames

DIRECTIONAL = """
[[lights]]
type = "directional"
direction = [-0.3, -1.0, -0.5]
radiance = [2.0, 2.0, 2.0]
[[lights]]
type = "constant"
radiance = [0.1, 0.1, 0.1]
"""


def _setup(path=None, size=(32, 24)):
    from shakehead.scene import load_scene

    scene = load_scene(path or ROOT / "scenes" / "shakehead.toml", {"render.size": list(size), "render.spp": 4})
    job = job_of(scene)
    track, mesh, choice = job.track, job.mesh, job.choice
    require(choice.variant.startswith("llvm_"), f"the fast path needs an llvm variant, not {choice.variant}")
    return scene, track, mesh, choice


def _renders(renderer, track, poses):
    return [renderer.render(track.matrix[i], int(track.seed[i])) for i in poses]


def test_fast_path_is_bit_identical_to_the_standard_path():
    from shakehead.render.renderer import Renderer

    scene, track, mesh, choice = _setup()
    fast, std = Renderer(job_of(scene, mesh, choice), "auto"), Renderer(job_of(scene, mesh, choice), "standard")
    assert fast.instance_update.path == "fast" and "self-check passed" in fast.instance_update.reason
    assert std.instance_update.path == "standard"
    poses = (0, 13, 50, 77, 120, 199, 0)
    for i, a, b in zip(poses, _renders(fast, track, poses), _renders(std, track, poses), strict=True):
        assert np.array_equal(a, b), f"frame {i}"
    again = Renderer(job_of(scene, mesh, choice), "auto")  # reruns: bit-identical too
    for a, b in zip(_renders(fast, track, poses), _renders(again, track, poses), strict=True):
        assert np.array_equal(a, b)


def test_directional_light_and_moving_bounds_match_the_standard_path(tiny_scene):
    """No area lights: the mesh alone sets the scene bounds, which change with every pose."""
    from shakehead.render.renderer import Renderer

    scene, track, mesh, choice = _setup(tiny_scene(extra=DIRECTIONAL))
    assert [light.type for light in scene.lights][-2:] == ["directional", "constant"]
    fast, std = Renderer(job_of(scene, mesh, choice), "auto"), Renderer(job_of(scene, mesh, choice), "standard")
    assert fast.instance_update.path == "fast", fast.instance_update.reason
    boxes = set()
    for i in list(range(len(track))) + [0]:
        a, b = _renders(fast, track, [i])[0], _renders(std, track, [i])[0]
        assert np.array_equal(a, b), f"frame {i}"
        true = fast.fast_update.true_bbox()
        assert fast.fast_update._told == fast.fast_update._box(true)  # the environment has the true bounds
        assert fast.fast_update._box(true) == fast.fast_update._box(std.mi_scene.bbox())
        boxes.add(fast.fast_update._box(true))
    assert len(boxes) >= 3  # the bounds did move


def test_no_kernel_compiled_after_frame_zero_on_the_fast_path():
    from shakehead.render import kernel_cache
    from shakehead.render.fastpath import _rotation
    from shakehead.render.renderer import Renderer

    scene, track, mesh, choice = _setup(size=(16, 16))
    r = Renderer(job_of(scene, mesh, choice), "auto")
    assert r.instance_update.path == "fast"
    r.render(track.matrix[0], 1)
    rng = np.random.default_rng()  # poses never seen: Dr.Jit's kernel cache cannot hide a literal
    with kernel_cache.watch() as compiled:
        for _ in range(4):
            r.render(_rotation(rng.normal(size=3), rng.uniform(0.0, 3.0)), int(rng.integers(1 << 30)))
    assert compiled.count == 0


def test_unchecked_version_and_other_variants_fall_back(monkeypatch):
    from shakehead.errors import RenderError
    from shakehead.render import fastpath, variant
    from shakehead.render.renderer import Renderer

    scene, _, mesh, choice = _setup(size=(8, 8))
    monkeypatch.setattr(fastpath, "CHECKED_VERSIONS", ("0.0.1",))
    r = Renderer(job_of(scene, mesh, choice))
    assert r.instance_update.path == "standard" and "not one the fast path was checked on" in r.instance_update.reason
    assert Renderer(job_of(scene, mesh, choice), "fast").instance_update.path == "fast"  # the self-check decides
    monkeypatch.setenv(fastpath.MODE_ENV, "standard")
    assert Renderer(job_of(scene, mesh, choice)).instance_update.reason == "SHAKEHEAD_INSTANCE_UPDATE=standard"
    monkeypatch.setenv(fastpath.MODE_ENV, "quick")
    with pytest.raises(RenderError, match="SHAKEHEAD_INSTANCE_UPDATE"):
        Renderer(job_of(scene, mesh, choice))
    monkeypatch.delenv(fastpath.MODE_ENV)
    scalar = Renderer(job_of(scene, mesh, variant.Choice("scalar_rgb", "test")))
    assert scalar.instance_update.path == "standard"
    assert scalar.instance_update.reason == "scalar_rgb has no Embree handle reachable from Python"
    assert scalar.render(np.eye(4), 1).shape == (8, 8, 3)


@pytest.fixture(scope="module")
def jobs(tmp_path_factory):
    """The tiny default-head job three times: fast path, standard path forced, self-check failing."""

    base = tmp_path_factory.mktemp("fastpath")
    scene = base / "tiny.toml"
    scene.write_text(tiny_text("tiny", 2, 24, 16))
    out = {}
    for name, env in (("fast", {}), ("standard", {"SHAKEHEAD_INSTANCE_UPDATE": "standard"}),
                      ("mismatch", {"SHAKEHEAD_TEST_FAULTS": "fastpath_mismatch"})):
        with pytest.MonkeyPatch.context() as mp:  # run_module passes this process's environment on
            for k, v in env.items():
                mp.setenv(k, v)
            r = run_module("shakehead.render", str(scene), "--out", str(base / name), "--no-progress", "--no-video")
        assert r.returncode == 0, r.stderr
        out[name] = (base / name, r, json.loads((base / name / "report.json").read_text()))
    return out


def test_job_frames_are_the_same_on_both_paths_and_report_says_which(jobs):
    (fast, rf, rep_f), (std, _, rep_s) = jobs["fast"], jobs["standard"]
    require(rep_f["variant"].startswith("llvm_"), "the fast path needs an llvm variant")
    assert rep_f["instance_update"]["path"] == "fast" and "instance update" not in rf.stderr
    assert rep_s["instance_update"] == {"path": "standard", "reason": "SHAKEHEAD_INSTANCE_UPDATE=standard"}
    assert rep_f["kernels_compiled_after_first_frame"] == 0
    for i in range(8):  # frame 0 included: the self-check leaves the job's scene as it found it
        a, _ = frames.read_exr(fast / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_exr(std / "frames" / f"{i:04d}.exr")
        assert np.array_equal(a, b), f"frame {i}"


def test_a_failing_self_check_falls_back_with_one_line(jobs):
    (fast, _, rep_f), (bad, r, rep) = jobs["fast"], jobs["mismatch"]
    require(rep_f["variant"].startswith("llvm_"), "the fast path needs an llvm variant")
    lines = [s for s in r.stderr.splitlines() if "instance update" in s]
    assert len(lines) == 1 and lines[0].startswith("shakehead: standard instance update (self-check failed")
    assert rep["instance_update"]["path"] == "standard" and "self-check failed" in rep["instance_update"]["reason"]
    assert rep["frame_count"] == 8 and not rep["failed_frames"]
    for i in range(8):
        a, _ = frames.read_exr(fast / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_exr(bad / "frames" / f"{i:04d}.exr")
        assert np.array_equal(a, b), f"frame {i}"


def test_the_self_check_runs_once_per_kind_of_scene_in_a_process(monkeypatch, tiny_scene):
    """A library builds a renderer per asset, view and look: a scene of a kind checked before is decided by
    that check; another kind (other lights, no ground) is checked again; a failed check is remembered too."""
    from shakehead.render import fastpath
    from shakehead.render.renderer import Renderer

    scene, track, mesh, choice = _setup(size=(16, 16))
    monkeypatch.setattr(fastpath, "_CHECKED", {})
    calls = []
    real = fastpath.self_check
    monkeypatch.setattr(fastpath, "self_check", lambda *a, **k: calls.append(1) or real(*a, **k))
    first = Renderer(job_of(scene, mesh, choice))
    again = Renderer(job_of(scene, mesh, choice))
    assert first.instance_update.path == again.instance_update.path == "fast" and len(calls) == 1
    assert "earlier in this process" not in first.instance_update.reason
    assert again.instance_update.reason.endswith("(earlier in this process, on a scene of the same kind)")
    std = Renderer(job_of(scene, mesh, choice), "standard")
    poses = (0, 40, 120)
    for i, a, b in zip(poses, _renders(again, track, poses), _renders(std, track, poses), strict=True):
        assert np.array_equal(a, b), f"frame {i}"  # the remembered check's renderer moves right
    other, _, other_mesh, _ = _setup(tiny_scene(extra=DIRECTIONAL), size=(16, 16))
    assert Renderer(job_of(other, other_mesh, choice)).instance_update.path == "fast" and len(calls) == 2
    no_ground = Renderer(job_of(scene, mesh, choice).derive({"ground.mode": "none"}))
    assert no_ground.instance_update.path == "fast" and len(calls) == (2 if scene.ground.mode == "none" else 3)

    monkeypatch.setattr(fastpath, "_CHECKED", {})
    monkeypatch.setenv("SHAKEHEAD_TEST_FAULTS", "fastpath_mismatch")  # the fault is part of the kind
    n = len(calls)
    bad = [Renderer(job_of(scene, mesh, choice)) for _ in range(2)]
    assert [r.instance_update.path for r in bad] == ["standard", "standard"] and len(calls) == n + 1
    assert bad[0].instance_update.reason == bad[1].instance_update.reason
    assert bad[1].instance_update.reason.startswith("self-check failed")


def test_a_renderer_for_stills_gives_the_job_renderers_pictures():
    """The review's views and looks skip the warm-up render (and, for one still, the fast update):
    the pictures are the job renderer's, bit for bit."""
    from shakehead.render.renderer import Renderer

    scene, track, mesh, choice = _setup(size=(24, 16))
    job = Renderer(job_of(scene, mesh, choice))
    one, six = Renderer(job_of(scene, mesh, choice), stills=1), Renderer(job_of(scene, mesh, choice), stills=6)
    assert one.instance_update.path == "standard" and one.instance_update.reason.startswith("one still")
    assert six.instance_update.path == job.instance_update.path
    for i in (7, 100):
        a = job.render(track.matrix[i], int(track.seed[i]))
        assert np.array_equal(a, one.render(track.matrix[i], int(track.seed[i]))), f"frame {i}, one still"
        assert np.array_equal(a, six.render(track.matrix[i], int(track.seed[i]))), f"frame {i}, six stills"
