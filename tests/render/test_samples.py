"""Samples per pixel: shakehead's rounding rules are Mitsuba's, and it says so in its own words."""

import pytest

from conftest import run_module
from shakehead.render.samples import spp_note, taken_spp
from shakehead.scene.model import SAMPLERS

COUNTS = (1, 2, 3, 4, 5, 8, 9, 16, 17, 24, 32, 49, 50, 64, 100, 121, 200, 256, 1000, 1025)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_rules_match_mitsuba(sampler):
    from shakehead.render import variant

    mi = variant.activate(variant.choose("auto"))
    for n in COUNTS:
        assert taken_spp(sampler, n) == mi.load_dict({"type": sampler, "sample_count": n}).sample_count(), n


def test_note():
    assert spp_note("ldsampler", 32) == ("shakehead: ldsampler takes 64 samples per pixel for spp 32 (powers of 4); "
                                         "use --sampler independent for exactly 32")
    assert spp_note("ldsampler", 64) is None and spp_note("independent", 33) is None


def test_rounding_said_once_and_no_raw_mitsuba_line(tiny_scene, tmp_path):
    r = run_module("shakehead.render", str(tiny_scene(fpk=1)), "--spp", "32", "--sampler", "ldsampler", "--frames",
                   "1", "--no-video", "--no-progress", "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("ldsampler takes 64 samples per pixel for spp 32") == 1
    for line in (r.stdout + r.stderr).splitlines():
        assert line.startswith("shakehead") or not line.strip(), line
    assert "WARN" not in r.stderr and "\\x1b[" not in r.stderr
    r = run_module("shakehead.render", str(tiny_scene(fpk=1)), "--spp", "32", "--sampler", "independent",
                   "--frames", "1", "--no-video", "--no-progress", "--out", str(tmp_path / "exact"))
    assert r.returncode == 0 and "samples per pixel" not in r.stderr
