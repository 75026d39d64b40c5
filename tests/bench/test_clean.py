"""The whole job against a clean Mitsuba process: real child processes, tiny frames."""

import pytest

from conftest import ROOT
from shakehead.bench.clean import bench_clean, clean_renders, format_clean


def test_the_clean_process_renders_the_exported_scene_without_shakehead(tmp_path):
    """Both integrators: the job's per-frame time from two jobs' difference, the clean process's from its
    renders (which import no module of shakehead's, lights registered from its file), the costs beside."""
    rows = [bench_clean(ROOT / "scenes" / "shakehead.toml", ROOT / "scenes" / "head.ply", "small", integ,
                        (24, 24), 2, "auto", 1, tmp_path, short=1, long=2) for integ in ("path", "lights")]
    for r in rows:
        # at 24x24 the two jobs' difference is mostly start-up noise: its sign is not checked, its arithmetic is
        assert r["frames"] == [4, 8] and r["clean_seconds_per_frame"] > 0 and r["job_render_seconds"] > 0
        assert r["job_seconds_per_frame"] == min(r["rounds_job"])
        clean = r["clean_seconds_per_frame"]
        assert r["job_over_clean"] == pytest.approx(r["job_seconds_per_frame"] / clean, rel=1e-3, abs=1e-4)
        assert r["unfrozen_over_clean"] == pytest.approx(r["unfrozen_seconds_per_frame"] / clean, rel=1e-3, abs=1e-4)
        assert r["job_write_cpu_seconds"] >= 0 and r["trace_ms"] > 0 and r["update_ms"]["standard"] > 0
    xml = tmp_path / "clean-small-lights.xml"
    assert '<integrator type="lights"' in xml.read_text()
    assert '<integrator type="path"' in (tmp_path / "clean-small-path.xml").read_text()
    out = clean_renders(xml, rows[1]["variant"], 0, None, True, 2)
    assert len(out["seconds"]) == 2 and out["modules"] == []
    table = format_clean(rows)
    assert "job/clean" in table and table.count("small") == 2
