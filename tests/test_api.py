"""The docs' Python API example (docs/pages/api.md) runs, and prints what its comments say."""

import os
import subprocess
import sys

from conftest import ROOT, docs_example


def _run_printing(code, cwd):
    """Run an example; (what it printed, what its print lines' comments say it prints)."""
    expected = [line.split("#", 1)[1].strip() for line in code.splitlines() if line.startswith("print(")]
    r = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 0, r.stderr
    return r.stdout.splitlines(), expected


def test_readme_python_example(tmp_path):
    """The front door's five lines run in an empty folder and print what their comments say."""
    import re

    found = re.findall(r"<!-- readme example -->\n```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(found) == 1
    printed, expected = _run_printing(found[0], tmp_path)
    assert len(expected) == 2 and printed == expected
    out = tmp_path / "out" / "readme"
    assert (out / "review.html").is_file() and len(list((out / "frames").glob("*.png"))) == 8


def test_docs_api_example(tmp_path):
    code = docs_example("api")
    expected = [line.split("#", 1)[1].strip() for line in code.splitlines() if line.startswith("print(")]
    assert len(expected) >= 5
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == expected
    assert (tmp_path / "out" / "api-demo" / "shakehead.mp4").stat().st_size > 0
    assert len(list((tmp_path / "out" / "api-demo" / "frames").glob("*.exr"))) == 8


def test_api_errors_are_shakehead_errors(tmp_path):
    import pytest

    import shakehead
    from shakehead.errors import SceneError, UsageError

    with pytest.raises(SceneError, match="frames_per_key"):
        shakehead.load_scene({"animation": {"frames_per_key": 0}})
    with pytest.raises(UsageError, match="unknown option 'frame'; did you mean 'frames'"):
        shakehead.load_scene(frame=3)
    # the API's errors name its keywords (and the scene key an option sets), not the command line's flags
    with pytest.raises(UsageError, match=r"^only: frame 9 is outside this job's frames 0-3$"):
        shakehead.render_job(frames=1, size=[8, 8], spp=1, out=tmp_path / "o", only="9-99", video=False)
    with pytest.raises(UsageError, match=r"^only: frame 7 is outside"):
        shakehead.render_job(frames=1, size=[8, 8], spp=1, out=tmp_path / "o", only=[0, 7], video=False)
    with pytest.raises(UsageError, match=r"^spp=0 \(render\.spp\): must be"):
        shakehead.load_scene(spp=0)
    with pytest.raises(UsageError, match=r"^env_rotation=1e\+300 \(environment\.rotation\)"):
        shakehead.load_scene(mesh="scenes/head.ply", env_rotation=1e300)
    with pytest.raises(UsageError, match=r"^env='bogus': neither a preset \(studio, product"):
        shakehead.load_scene(mesh="scenes/head.ply", env="bogus")
    with pytest.raises(UsageError, match=r"^scheduler= and workers=: use one or the other"):
        shakehead.render_job(frames=1, workers=2, scheduler="tcp://x:1", out=tmp_path / "o")
    # False is a value, not "not given": it turns the scene's own True off
    assert shakehead.load_scene(overrides={"animation.turntable": True}, turntable=False).animation.turntable \
        is False
    with pytest.raises(UsageError, match="outside the track"):
        shakehead.render_pose(frames=1, size=[8, 8], spp=1, frame=99)


def test_render_pose_is_rgb_with_passes_and_alpha():
    import numpy as np

    import shakehead

    common = dict(frames=1, size=[16, 12], spp=2, frame=1)
    plain = shakehead.render_pose(**common)
    assert plain.shape == (12, 16, 3) and plain.dtype == np.float32
    with_passes = shakehead.render_pose(passes="normal,albedo,depth", **common)
    np.testing.assert_array_equal(with_passes, plain)  # the passes change no pixel of the picture
    alpha = shakehead.render_pose(alpha=True, **common)
    assert alpha.shape == (12, 16, 3) and np.all(np.isfinite(alpha))
