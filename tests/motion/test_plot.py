"""The plots: drawn without touching the plotting backend of the program that uses shakehead."""

import os
import subprocess
import sys

from conftest import ROOT

CHILD = """
import sys
import matplotlib
matplotlib.use("svg")
import matplotlib.pyplot as plt
from pathlib import Path

from shakehead.motion.io import write_track
from shakehead.motion.track import build_track
from shakehead.scene import parse_scene

write_track(build_track("t", parse_scene({"animation": {"frames_per_key": 3}}).animation), Path(sys.argv[1]))
print(matplotlib.get_backend(), plt.get_backend())
"""

PNG = b"\x89PNG\r\n\x1a\n"


def test_write_track_keeps_the_callers_backend(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    env["PYTHONPATH"] = str(ROOT)
    r = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path)], env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["svg", "svg"]
    import OpenImageIO as oiio

    for name in ("euler.png", "motion.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == PNG, name
        buf = oiio.ImageBuf(str(tmp_path / name))
        assert not buf.has_error and buf.spec().width == 800 and buf.spec().height > 300, name


def _pixels(path):
    import OpenImageIO as oiio

    return oiio.ImageBuf(str(path)).get_pixels(oiio.UINT8)


def test_a_plot_of_the_same_motion_is_the_fresh_drawing_whatever_came_before(tmp_path):
    """A library plots the same motion for every asset: the kept figure with another title must be the
    picture a fresh drawing gives, and show the new scene's name."""
    import numpy as np

    from shakehead.motion import plot
    from shakehead.motion.track import build_track
    from shakehead.scene import parse_scene

    animation = parse_scene({"animation": {"frames_per_key": 3}}).animation
    first, second = build_track("first asset", animation), build_track("second", animation)
    other = build_track("second", parse_scene({"animation": {"frames_per_key": 5}}).animation)
    for draw in (plot.plot_euler, plot.plot_motion):
        name = draw.__name__
        draw(first, tmp_path / f"{name}-first.png")
        draw(second, tmp_path / f"{name}-kept.png")  # the first's figure, titled again
        plot._LAST.clear()
        draw(second, tmp_path / f"{name}-fresh.png")
        draw(other, tmp_path / f"{name}-other.png")  # another motion: drawn anew
        kept, fresh = _pixels(tmp_path / f"{name}-kept.png"), _pixels(tmp_path / f"{name}-fresh.png")
        assert np.array_equal(kept, fresh), name
        assert not np.array_equal(kept, _pixels(tmp_path / f"{name}-first.png")), f"{name}: the title is the same"
        assert not np.array_equal(_pixels(tmp_path / f"{name}-other.png"), fresh), f"{name}: another motion's plot"
