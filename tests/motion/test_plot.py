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
