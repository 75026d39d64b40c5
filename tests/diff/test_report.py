"""The diff report on a real diff of tiny renders (frames 1 and 3 of TEST another material colour), in Chromium."""

import json
import shutil

import numpy as np
import pytest

from conftest import chromium_page, run_module, tiny_text
from shakehead.diff.compare import diff_folders
from shakehead.diff.report import LOG_MIN, LOG_SPAN, frame_mask, log_encode

ARGS = ["--no-video", "--no-progress"]


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    scene = tmp / "tiny.toml"
    scene.write_text(tiny_text("tiny", 1, 32, 24))
    blue = tmp / "blue.toml"
    blue.write_text(scene.read_text() + "[material]\ncolor = [0.3, 0.6, 0.9]\n")
    for args in ([str(scene), "--golden", "--golden-batches", "16", "--out", str(tmp / "golden")],
                 [str(scene), "--seed", "7", "--out", str(tmp / "test")],
                 [str(blue), "--seed", "7", "--out", str(tmp / "blue")]):
        r = run_module("shakehead.render", *args, *ARGS)
        assert r.returncode == 0, r.stderr
    for i in (1, 3):  # two frames change colour
        for ext in ("exr", "png"):
            shutil.copyfile(tmp / "blue" / "frames" / f"000{i}.{ext}", tmp / "test" / "frames" / f"000{i}.{ext}")
    r = run_module("shakehead.diff", str(tmp / "golden"), str(tmp / "test"), "--report", str(tmp / "rep"))
    assert r.returncode == 1, r.stdout + r.stderr
    return tmp


def _data(page: str) -> dict:
    start = page.index("<script id='shakehead-data' type='application/json'>")
    return json.loads(page[page.index(">", start) + 1: page.index("</script>", start)])


def test_page_figures_and_accept_commands(folders):
    page = (folders / "rep" / "index.html").read_text()
    data = _data(page)
    assert data["failed"] == [1, 3] and [f["passed"] for f in data["frames"]] == [False, False, True, True]
    golden, test = folders / "golden", folders / "test"
    for i in (1, 3):
        assert f"python -m shakehead.diff {golden} {test} --update --only {i}</code>" in page
    body = page.split("<script id='shakehead-data'")[0]  # the markup, without the data the script reads
    assert "--update --only 1,3</code>" in body and body.count("--update --only") == 3  # passing frames: none
    assert "max block z" not in body and body.count("expected by chance") == 4
    for f in data["frames"]:
        blocks = next(x for x in f["figures"] if x["name"].startswith("blocks"))
        assert float(blocks["chance"]) == pytest.approx(0.01, rel=0.01)  # alpha x blocks tested, Sidak per test
        assert blocks["bad"] is (not f["passed"]) and (f["score"] >= 1) is (not f["passed"])
        assert set(f["images"]) == {"golden", "test", "diff", "flip", "z", "fail"}
    assert body.count("<div class='frame") == 4 and body.count("<a href='#f") == 4


def test_log_encoding_and_mask_rects():
    d = np.array([[[0.0, 2.0**-30, 2.0**-20], [1e-3, 1.0, 2.0**8]]])
    b = log_encode(d).astype(float)
    back = np.where(b > 0, 2.0 ** (LOG_MIN + LOG_SPAN * (b - 1) / 254), 0.0)
    assert b[0, 0, 0] == 0 and b[0, 0, 1] == 0 and b[0, 1, 2] == 255
    assert np.allclose(back[0, 1], d[0, 1], rtol=0.06)  # 28 stops in 254 steps: 8% at worst

    class F:
        images = {}
        mask_rects = [[2, 1, 3, 2]]

    m = frame_mask(F(), (4, 6))
    assert m.sum() == 6 and m[1:3, 2:5].all()


def test_report_in_chromium(folders, tmp_path):
    result = diff_folders(folders / "golden", folders / "test")
    masked = next(d for d in result.frames if d.index == 3)
    masked.mask_rects = [[0, 0, 16, 12]]  # what a [[mask]] of the config would give
    page_path = result.write_report(tmp_path / "rep")
    with chromium_page(page_path.as_uri(), height=800, kinds=("error", "warning")) as (page, errors):
        page.wait_for_load_state("load")
        card = page.locator("#f1")
        # the wipe: moving the slider moves the split
        card.locator("button[data-view=wipe]").click()
        top = card.locator(".wipe img.top")
        assert top.is_visible() and "50%" in top.evaluate("e => getComputedStyle(e).clipPath")
        card.locator("input.wiper").fill("20")
        assert "20%" in top.evaluate("e => getComputedStyle(e).clipPath")
        assert card.locator(".wipe .bar").evaluate("e => e.style.left") == "20%"
        # the difference: more exposure, a brighter canvas
        card.locator("button[data-view=diff]").click()
        mean = ("e => { const c = e.getContext('2d').getImageData(0, 0, e.width, e.height).data;"
                " let s = 0; for (let i = 0; i < c.length; i += 4) s += c[i] + c[i+1] + c[i+2]; return s; }")
        page.wait_for_function("document.querySelector('#f1 canvas.diff').width > 1")
        low = card.locator("canvas.diff").evaluate(mean)
        card.locator("input.ev").fill("8")
        page.wait_for_timeout(200)
        assert card.locator("canvas.diff").evaluate(mean) > low > 0
        # blink alternates golden and test
        card.locator("button[data-view=blink]").click()
        seen = set()
        for _ in range(8):
            seen.add(card.locator(".blinklabel").text_content())
            page.wait_for_timeout(200)
        assert seen == {"golden", "test"}
        # the mask is drawn over frame 3's images, not over frame 1's
        assert page.locator("#f3 img.mask").count() >= 5 and card.locator("img.mask").count() == 0
        assert page.locator("#f3 .view.on img.mask").first.evaluate("e => e.complete && e.naturalWidth") == 32
        # the filter
        page.check("#filter-failing")
        assert page.locator(".frame.pass").count() == 2
        assert not page.locator(".frame.pass").first.is_visible() and not page.locator("#f2").is_visible()
        assert page.locator("#f1").is_visible() and page.locator("#f3").is_visible()
        page.check("#filter-passing")
        assert not page.locator("#f1").is_visible() and page.locator("#f0").is_visible()
        # the strip: every frame, in order; a click jumps to the frame (and shows it whatever the filter)
        assert page.locator("#strip a").evaluate_all("a => a.map(e => e.dataset.frame)") == ["0", "1", "2", "3"]
        page.locator("#strip a[data-frame='3']").click()
        assert page.evaluate("location.hash") == "#f3" and page.locator("#f3").is_visible()
        head = page.locator("header").evaluate("e => e.getBoundingClientRect().bottom")
        y = page.locator("#f3").evaluate("e => e.getBoundingClientRect().top")
        assert head - 1 <= y <= head + 40, (head, y)
        page.screenshot(path=str(tmp_path / "report.png"), full_page=True)
    assert errors == []
