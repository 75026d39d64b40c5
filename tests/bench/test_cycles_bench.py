"""``bench --cycles PYTHON``: the matched scenes as Blender is given them, and the figure made of both families.

There is no Blender in CI: what runs here is shakehead's side (the dump checked against what Mitsuba
renders, the frame change checked against both renderers' map lookups, the comparison); the Blender side
(shakehead/bench/cycles_blender.py) is run by hand, as docs/pages/quality.md says.
"""

import math

import numpy as np
import pytest

import shakehead
from conftest import run_module
from shakehead import api
from shakehead.bench import cycles
from shakehead.job.plan import plan
from shakehead.scene.parse import derive


def _mitsuba_uv(d):
    """Mitsuba's envmap lookup of world directions d (Y up): u = atan2(x, -z) / 2pi, v = acos(y) / pi from the top."""
    u = np.arctan2(d[:, 0], -d[:, 2]) / (2 * math.pi)
    return np.stack([u - np.floor(u), np.arccos(d[:, 1]) / math.pi], axis=1)


def _cycles_uv(d):
    """Cycles' equirectangular lookup (direction_to_equirectangular, Z up), v from the top."""
    u = (np.arctan2(d[:, 1], d[:, 0]) - math.pi) / (-2 * math.pi)
    return np.stack([u - np.floor(u), np.arccos(d[:, 2]) / math.pi], axis=1)


def test_the_frame_change_makes_the_map_lookups_the_same():
    d = np.random.default_rng(3).normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    a, b = _mitsuba_uv(d), _cycles_uv(d @ cycles.TO_BLENDER.T)
    du = np.abs(a[:, 0] - b[:, 0])
    assert np.all(np.minimum(du, 1 - du) < 1e-9) and np.allclose(a[:, 1], b[:, 1])
    assert np.isclose(np.linalg.det(cycles.TO_BLENDER), 1.0)  # a rotation: the mesh keeps its handedness


@pytest.mark.parametrize("name", ["hdri", "point"])
def test_the_dump_is_the_picture_mitsuba_renders(tmp_path, name):
    """The dumped mesh seen by the dumped camera, as Blender's camera projects, covers the object's pixels of
    shakehead's own exact mask pass, and no others."""
    from scipy import ndimage

    from conftest import pipeline_of
    from shakehead.job.plan import plan

    w, h = 64, 64
    scene = derive(cycles.matched(shakehead.load_scene(), name), {"render.size": [w, h], "render.passes": ["mask"]})
    job = plan(scene, ".", make_output=False)
    d = np.load(cycles.dump(job, tmp_path / f"{name}.npz"))
    assert d["v"].shape[1] == 3 and d["f"].max() < len(d["v"]) and tuple(d["size"]) == (w, h)
    # Blender's camera: looks down its -z, +x to the right, +y up; the field of view across the width
    local = (np.linalg.inv(d["cam"]) @ np.c_[d["v"], np.ones(len(d["v"]))].T).T[:, :3]
    assert np.all(local[:, 2] < 0)
    t = math.tan(math.radians(float(d["fov"])) / 2)
    col = (local[:, 0] / -local[:, 2] / t + 1) / 2 * w
    row = (1 - local[:, 1] / -local[:, 2] / (t * h / w)) / 2 * h
    mask = pipeline_of(scene).geometry_passes(0)["mask"] > 0
    hit = np.zeros((h, w), bool)
    hit[np.clip(row.astype(int), 0, h - 1), np.clip(col.astype(int), 0, w - 1)] = True
    assert np.all(hit <= ndimage.binary_dilation(mask))  # every vertex on the object's pixels
    assert hit.sum() > 0.5 * mask.sum()  # and the vertices spread over them
    rows, cols = np.nonzero(mask)
    assert abs(row.min() - rows.min()) < 1.5 and abs(row.max() - rows.max() - 1) < 1.5
    assert abs(col.min() - cols.min()) < 1.5 and abs(col.max() - cols.max() - 1) < 1.5
    if name == "hdri":
        assert str(d["env"]).endswith(".exr") and float(d["env_scale"]) == 1.0 and d["point"].size == 0
        assert float(d["albedo"]) == 0.7
    else:
        assert str(d["env"]) == "" and list(d["env_color"]) == [1.0, 1.0, 1.0] and float(d["point_intensity"]) == 3.0
        assert np.allclose(d["point"], cycles.TO_BLENDER @ np.array([-2.5, 2.0, 4.0])) and float(d["albedo"]) == 0.5


def test_the_figure_is_cycles_seconds_over_shakeheads_at_cycles_errors():
    """shakehead reaching each of Cycles' errors in a quarter of its time is 4x, at every error of the range."""
    rows = []
    for n in (16, 32, 64, 128, 256):
        e, s = 0.1 / math.sqrt(n), 0.01 * n
        rows.append({"family": "cycles fixed", "spec": f"fixed:{n}", "seconds": s, "relrmse": e})
        rows.append({"family": "cycles adaptive", "spec": f"adaptive:{n}:0.1", "seconds": 2 * s, "relrmse": e})
        rows.append({"family": "shakehead fixed", "spec": f"fixed:{n}", "seconds": s / 4, "relrmse": e})
    out = cycles.compare(rows)
    assert len(out) == 5 and out[0]["relrmse"] == round(0.1 / math.sqrt(32), 5)
    assert out[-1]["relrmse"] == round(0.1 / math.sqrt(128), 5)
    assert all(e["speedup"] == 4.0 and e["cycles"]["family"] == "cycles fixed" for e in out)
    assert not any(e["shakehead"]["extrapolated"] for e in out)
    # a family that would be faster only by extrapolating past what it measured is not taken
    rows = [r for r in rows if r["family"] != "cycles adaptive"]
    rows += [{"family": "cycles adaptive", "spec": f"adaptive:512:{t}", "seconds": 0.3 * k, "relrmse": 0.003 / k}
             for k, t in ((1, 0.1), (2, 0.05))]
    assert [e["speedup"] for e in cycles.compare(rows)] == [4.0] * 5


def test_a_missing_blender_python_is_a_usage_error(tmp_path):
    r = run_module("shakehead.bench", "--cycles", str(tmp_path / "nope" / "python"))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    last = r.stderr.strip().splitlines()
    assert len(last) == 1 and "--cycles" in last[0] and "pip install bpy==5.0.1" in last[0]
    r = run_module("shakehead.bench", "--cycles", "/bin/true", "--scenes", "studio")
    assert r.returncode == 2 and "'studio' is not a scene matched with Cycles; valid: hdri, point" in r.stderr


def test_a_python_without_bpy_is_one_line_naming_it():
    """Blender's side fails in an interpreter without bpy (this one): one line, exit 2, the import named."""
    import sys

    r = run_module("shakehead.bench", "--cycles", sys.executable, "--scenes", "point", "--rounds", "1",
                   "--reference-spp", "4")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert f"--cycles {sys.executable}: cycles_blender.py exited 1" in last and "bpy" in last, last


def test_every_adaptive_spec_names_its_cap_and_the_job_takes_it():
    """shakehead's adaptive specs carry their max_spp (as Cycles' do), and the job takes it."""
    assert cycles.spec_settings("fixed:36") == {"render.spp": 36}
    assert cycles.spec_settings("adaptive:1024:0.005") == {"render.adaptive": True, "render.max_spp": 1024,
                                                             "render.noise_threshold": 0.005}
    job0 = plan(cycles.matched(api.load_scene(), "hdri"), ".", make_output=False)
    for spec in cycles.SHAKEHEAD_SPECS:
        job = job0.derive(cycles.spec_settings(spec))
        if spec.startswith("adaptive"):
            assert job.scene.render.adaptive and job.scene.render.max_spp == int(spec.split(":")[1]) > 256
        else:
            assert job.scene.render.spp == int(spec.split(":")[1]) and not job.scene.render.adaptive
