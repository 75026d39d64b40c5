"""The project's own picture regression test: the default scene against tests/golden.

tests/golden is a tiny reference sequence of the default scene (4 frames,
48x36, 64 spp, mean and variance of 16 renders each). The suite renders the
same frames afresh and diffs them; a change to the pictures fails it. After
an intended change, regenerate the reference with one command:

    python tests/test_golden.py --update
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from conftest import require, run_module  # noqa: E402

GOLDEN = HERE / "golden"
ARGS = ["--frames", "1", "--size", "48x36", "--spp", "64", "--no-video", "--no-progress"]


def test_default_scene_matches_golden(tmp_path):
    require((GOLDEN / "frames").is_dir(), "no tests/golden; create it with: python tests/test_golden.py --update")
    r = run_module("shakehead.render", *ARGS, "--out", str(tmp_path / "now"))
    assert r.returncode == 0, r.stderr
    d = run_module("shakehead.diff", str(GOLDEN), str(tmp_path / "now"), "--report", str(tmp_path / "report"))
    assert d.returncode == 0, f"pictures changed (report: {tmp_path / 'report' / 'index.html'}):\n{d.stdout}{d.stderr}"


if __name__ == "__main__" and "--update" in sys.argv:
    import shutil

    shutil.rmtree(GOLDEN, ignore_errors=True)
    r = run_module("shakehead.render", *ARGS, "--golden", "--out", str(GOLDEN))
    print(r.stdout + r.stderr)
    sys.exit(r.returncode)
