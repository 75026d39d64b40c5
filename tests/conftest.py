"""Shared helpers: run a shakehead command in a child process, write small scenes."""

from __future__ import annotations

import contextlib
import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def require(condition: bool, reason: str) -> None:
    """Skip the test when a prerequisite is missing, but fail it under CI (``CI=true``), where every
    prerequisite is installed (.ci/setup): a CI run must not pass without the feature it tests."""
    if condition:
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"prerequisite missing under CI=true: {reason}", pytrace=False)
    pytest.skip(reason)


def require_module(name: str):
    """Import and return module ``name``, or :func:`require` it (a skip locally, a failure under CI)."""
    try:
        return importlib.import_module(name)
    except ImportError as err:
        require(False, f"needs the Python module {name} ({err})")


CHROMIUM = Path("/usr/bin/chromium")  # Debian's (apt-get install chromium): Playwright's download cannot work here


@contextlib.contextmanager
def chromium_page(url: str, width: int = 1100, height: int = 900, kinds: tuple[str, ...] = ("error",)):
    """(page, errors): ``url`` open in Debian's Chromium through Playwright, and the list that the page's
    console messages of ``kinds`` and its uncaught exceptions go to; the browser closes on the way out."""
    require(CHROMIUM.exists(), "needs Debian's chromium (apt-get install chromium)")
    sync_playwright = require_module("playwright.sync_api").sync_playwright
    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM),
                                    args=["--no-sandbox", "--autoplay-policy=no-user-gesture-required"])
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            page.on("console", lambda m: errors.append(m.text) if m.type in kinds else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            yield page, errors
        finally:
            browser.close()


DOCS = ROOT / "docs" / "pages"


def docs_example(name: str) -> str:
    """The Python example of the docs marked ``<!-- NAME example -->`` (exactly one, in docs/pages/)."""
    import re

    found = [m.group(1) for page in sorted(DOCS.glob("*.md"))
             for m in re.finditer(rf"<!-- {name} example -->\n```python\n(.*?)```", page.read_text(), re.S)]
    assert len(found) == 1, f"{len(found)} docs examples marked <!-- {name} example --> in {DOCS}"
    return found[0]


def run_module(module: str, *args: str, cwd: Path | None = None, timeout: float = 600,
               env: dict[str, str] | None = None):
    """Run ``python -m module args`` (``env`` added to the environment) and return the CompletedProcess (text)."""
    env = dict(os.environ, **(env or {}))
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd or ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


TINY = """
name = "{name}"
[mesh]
path = "{mesh}"
orientation = [3.141592653589793, 0, 0]
[animation]
frames_per_key = {fpk}
[render]
size = [{w}, {h}]
spp = 4
max_depth = 3
"""


def tiny_text(name: str = "tiny", fpk: int = 2, w: int = 32, h: int = 24) -> str:
    """The TOML of a tiny scene of the default head (4 keys looping, ``fpk`` frames a key, w x h pixels)."""
    return TINY.format(name=name, mesh=(ROOT / "scenes" / "head.ply").as_posix(), fpk=fpk, w=w, h=h)


@pytest.fixture
def tiny_scene(tmp_path):
    """Write a tiny scene of the default head (4 keys looping) and return its path."""

    def make(name: str = "tiny", fpk: int = 2, w: int = 32, h: int = 24, extra: str = "") -> Path:
        p = tmp_path / f"{name}.toml"
        p.write_text(tiny_text(name, fpk, w, h) + extra)
        return p

    return make


def job_of(scene, mesh=None, choice=None, out_dir="."):
    """The job value (:class:`shakehead.job.plan.Plan`) of ``scene``: its mesh and variant loaded, or the
    ``mesh`` and ``choice`` given (a test's own)."""
    from shakehead.job.plan import job, plan
    from shakehead.render import variant

    if mesh is None:
        return plan(scene, out_dir, make_output=False)
    return job(scene, mesh, choice or variant.choose(scene.render.variant), out_dir)


def pipeline_of(scene, mesh=None, choice=None, instance_update=None):
    """A :class:`shakehead.render.pipeline.FramePipeline` (its ``renderer`` beside it) of ``scene``'s job."""
    from shakehead.render.pipeline import FramePipeline
    from shakehead.render.renderer import Renderer

    return FramePipeline(Renderer(job_of(scene, mesh, choice), instance_update))
