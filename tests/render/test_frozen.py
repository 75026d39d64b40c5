"""The frozen render call: recorded once, replayed with the moved object and each frame's seed."""

import json
import os

import numpy as np
import pytest

from conftest import run_module
from shakehead.output import frames
from shakehead.render import frozen


def test_long_jobs_freeze_short_ones_and_scalar_do_not(monkeypatch):
    monkeypatch.delenv(frozen.ENV, raising=False)
    assert frozen.enabled("llvm_ad_rgb", frozen.MIN_FRAMES) and not frozen.enabled("llvm_ad_rgb", 8)
    assert not frozen.enabled("scalar_rgb", 10_000)
    monkeypatch.setenv(frozen.ENV, "1")
    assert frozen.enabled("llvm_ad_rgb", 8) and not frozen.enabled("scalar_rgb", 8)
    monkeypatch.setenv(frozen.ENV, "0")
    assert not frozen.enabled("llvm_ad_rgb", 10_000)


@pytest.mark.parametrize("integrator, extra", [("lights", []), ("path", ["--alpha", "--passes", "albedo,normal"])])
def test_a_frozen_job_is_the_traced_job_bit_for_bit(tmp_path, tiny_scene, integrator, extra):
    """Every frame (every channel) of a frozen job equals the job traced frame by frame; nothing compiles
    after frame 0."""
    scene = tiny_scene(w=40, h=30)
    out = {}
    for mode in ("1", "0"):
        out[mode] = tmp_path / f"freeze-{mode}"
        r = run_module("shakehead.render", str(scene), "--integrator", integrator, *extra, "--out", str(out[mode]),
                       "--no-progress", "--no-video", env={frozen.ENV: mode})
        assert r.returncode == 0, r.stderr
    report = json.loads((out["1"] / "report.json").read_text())
    assert [f["kernels_compiled"] for f in report["frames"]][1:] == [0] * 7
    for i in range(8):
        a, _ = frames.read_channels(out["1"] / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_channels(out["0"] / "frames" / f"{i:04d}.exr")
        assert sorted(a) == sorted(b) and all(np.array_equal(a[c], b[c]) for c in a), i
    first, second = (frames.read_exr(out["1"] / "frames" / f"{i:04d}.exr")[0] for i in (0, 1))
    assert not np.array_equal(first, second)  # each frame its own pose and seed, not a replay of frame 0


#: run in a process of its own: Dr.Jit records a virtual call only where every instance of its kind that is alive
#: in the process is in the recording's inputs, so another test's scenes still alive would make it fall back
ADAPTIVE_CHECK = """
import json, os, sys
import numpy as np
from shakehead.render import frozen
from shakehead.render.renderer import Renderer
from shakehead.job.plan import plan
from shakehead.scene.parse import load_scene

scene = load_scene(sys.argv[1], {"render.size": [48, 36], "look": sys.argv[2], "render.adaptive": True,
                                 "render.min_spp": 4, "render.noise_threshold": 0.03})
renderers = {}
for mode in ("1", "0"):
    os.environ[frozen.ENV] = mode
    renderers[mode] = Renderer(plan(scene, ".", make_output=False))
recorded = renderers["1"].adaptive._frozen
out = {"traced": renderers["0"].adaptive._frozen is None, "recorded": recorded is not None, "same": [], "spp": []}
track = renderers["1"].job.track
for i in (0, 3, 9, 3):
    a, b = (r.render(track.matrix[i], int(track.seed[i])) for r in renderers.values())
    maps = [r.spp_map for r in renderers.values()]
    out["same"].append(bool(np.array_equal(a, b)) and bool(np.array_equal(*maps)))
    out["spp"].append(float(renderers["1"].spp_map.mean()))
ad = renderers["1"].adaptive
out["kept"] = ad._frozen is recorded and recorded is not None and sorted(recorded) == ad.sizes()
print(json.dumps(out))
"""


@pytest.mark.parametrize("look", ["rig", "studio"])
def test_a_frozen_adaptive_job_is_the_traced_one_bit_for_bit(look):
    """Adaptive sampling's passes recorded once per pass size and replayed (the pixels and counts change
    from frame to frame, the kernels do not) give the traced passes' frames and samples, bit for bit, on the
    rig and under a look's shadow catcher (its S and U summed with the colour)."""
    import subprocess
    import sys

    from conftest import ROOT

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-c", ADAPTIVE_CHECK, str(ROOT / "scenes" / "shakehead.toml"), look],
                       capture_output=True, text=True, timeout=600, env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["traced"] and out["recorded"], out
    assert all(out["same"]), out
    assert out["kept"] and len(set(out["spp"])) > 1, out  # every pass recorded, none fell back to tracing


GARBAGE_CHECK = """
import gc, json, sys
import drjit as dr
from shakehead.job.plan import plan
from shakehead.render import integrator
from shakehead.render.renderer import Renderer
from shakehead.scene.parse import load_scene

base = load_scene(sys.argv[1], {"render.size": [32, 24]})
old = Renderer(plan(load_scene(sys.argv[1], {"render.size": [32, 24], "render.seed": 3}), ".", make_output=False))
old.render(old.job.track.matrix[0], 0)
held = [[old]]
held[0].append(held[0])  # another renderer's scene, left in a reference cycle: the collector's to free
del old
seen = {"recording": 0, "collector_on": 0}
plan_lights = integrator._plan


def traced(scene, env_samples):  # the integrator's trace, where Python allocates and the collector may run
    if dr.flag(dr.JitFlag.FreezingScope):
        seen["recording"] += 1
        if gc.isenabled():  # an automatic collection could come here: make it come
            seen["collector_on"] += 1
            if held:
                held.clear()
                gc.collect()
    return plan_lights(scene, env_samples)


integrator._plan = traced
r = Renderer(plan(load_scene(sys.argv[1], {"render.size": [32, 24], **json.loads(sys.argv[2])}), ".",
                  make_output=False))
for i in (1, 2):
    r.render(r.job.track.matrix[i], i)
print(json.dumps(seen))
"""


@pytest.mark.parametrize("settings", [{}, {"render.adaptive": True, "render.noise_threshold": 0.05}],
                         ids=["fixed", "adaptive"])
def test_a_recording_survives_the_garbage_collector(settings):
    """A frozen call records with Python's collector paused: another renderer's Mitsuba scene, left in a
    reference cycle (a test suite's, a library job's) and collected during a recording, aborted the process
    (Dr.Jit's ``RecordThreadState::enqueue_host_func(): this function cannot be recorded!``, exit 134). Here a
    collection is forced wherever the collector is on inside a recording: there must be none, and the frames
    render (a 200-frame job: frozen)."""
    import subprocess
    import sys

    from conftest import ROOT

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop(frozen.ENV, None)
    r = subprocess.run([sys.executable, "-c", GARBAGE_CHECK, str(ROOT / "scenes" / "shakehead.toml"),
                        json.dumps(settings)], capture_output=True, text=True, timeout=600, env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["recording"] > 0 and out["collector_on"] == 0, out


#: run in a process of its own, as ADAPTIVE_CHECK: a textured glTF asset (a principled BSDF with a bitmap), whose
#: fast path's self-check scene (a diffuse BSDF) is freed before its first frame records
TEXTURED_CHECK = """
import json, os, sys
import numpy as np
from shakehead.render import frozen
from shakehead.render.renderer import Renderer
from shakehead.api import load_scene
from shakehead.job.plan import plan
from shakehead.scene.parse import under_look

def pair(look, keys, frames):  # the frozen renderer under look; each of frames checked against a traced one
    scene = under_look(load_scene(mesh=sys.argv[1], turntable=True, frames=12, size=[32, 24]), look)
    job = plan(scene, ".", make_output=False).derive({"render.denoise": "none", **keys})
    renderers = []
    for mode in ("1", "0"):
        os.environ[frozen.ENV] = mode
        renderers.append(Renderer(job))
    for i in frames:
        a, b = (r.render(job.track.matrix[i], int(job.track.seed[i])) for r in renderers)
        maps = [r.spp_map for r in renderers]
        out["same"].append(bool(np.array_equal(a, b)) and (maps[0] is None or bool(np.array_equal(*maps))))
    return renderers[0]


out = {"same": [], "failed": {}}
for look in ("rig", "studio"):
    call = pair(look, {}, (0, 5, 9))._frozen
    out["failed"][look] = None if call is None else list(call.failed)
# adaptive sampling's passes, each pass size recorded, under the look's shadow catcher
adaptive = {"render.adaptive": True, "render.min_spp": 4, "render.noise_threshold": 0.03}
passes = pair("studio", adaptive, (0, 5)).adaptive._frozen
out["passes_recorded"] = passes is not None and len(passes) > 1
print(json.dumps(out))
"""


def test_a_textured_asset_records_and_replays_bit_for_bit(tmp_path):
    """A glTF asset's textured material is among the recording's inputs (its BSDFs by the registry): the frames
    and adaptive sampling's passes are recorded, not traced after a failed recording, and equal the traced ones, on
    the rig and under a look."""
    import subprocess
    import sys

    from assets import textured_plane_glb
    from conftest import ROOT

    asset = textured_plane_glb(tmp_path / "plane.glb")
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{ROOT / 'tests'}")
    r = subprocess.run([sys.executable, "-c", TEXTURED_CHECK, str(asset)], capture_output=True, text=True,
                       timeout=600, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["failed"] == {"rig": [], "studio": []} and out["passes_recorded"], out
    assert all(out["same"]) and len(out["same"]) == 8, out
