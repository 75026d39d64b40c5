"""The diff's self-contained HTML report: one file, every image inlined as a PNG data URI.

It opens on a strip of every frame's score (click: jump to the frame), a
filter (all / failing / passing) and the command that accepts every failing
frame; then per frame, failures first: the reasons, the command that
accepts it, the calibrated figures (:mod:`shakehead.diff.report`) and the
views: side by side (hover to swap), a slider wipe, blink, |test - golden|
with an exposure control, the FLIP map and the z-test map, with the mask
drawn over each when the frame has one.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

from ..files import write_text
from .report import page_data
from .report_js import CSS, JS

_VIEWS = (("side", "side by side"), ("wipe", "wipe"), ("blink", "blink"), ("diff", "difference"),
          ("flip", "FLIP"), ("z", "z-test"))
_e = html.escape


def _pic(key: str, f: dict[str, Any], cls: str = "", extra: str = "") -> str:
    mask = "<img class='mask' data-img='mask' alt='mask'>" if "mask" in f["images"] else ""
    return f"<div class='pic {cls}'><img data-img='{key}' alt='{key}'>{extra}{mask}</div>"


def _fig(inner: str, caption: str) -> str:
    return f"<figure>{inner}<figcaption>{_e(caption)}</figcaption></figure>"


def _views(f: dict[str, Any]) -> str:
    has = f["images"]
    tabs = "".join(f"<button data-view='{v}' class='{'on' if v == 'side' else ''}'>{name}</button>"
                   for v, name in _VIEWS if v != "z" or "z" in has or "fail" in has)
    side = _fig(_pic("golden", f), "golden") + _fig(_pic("test", f), "test (hover: golden)")
    wipe = ("<div class='pic wipe'><img data-img='golden' alt='golden'><img class='top' data-img='test' alt='test' "
            "style='clip-path:inset(0 0 0 50%)'><div class='bar' style='left:50%'></div>"
            + ("<img class='mask' data-img='mask' alt='mask'>" if "mask" in has else "") + "</div>")
    wipe = _fig(wipe + "<br><input class='wiper' type='range' min='0' max='100' value='50' step='0.5'>",
                "left of the split: golden, right: test")
    top = "<img class='top' data-img='test' alt='test'>"
    blink = f"<figure>{_pic('golden', f, extra=top)}<figcaption class='blinklabel'>golden</figcaption></figure>"
    ev = f.get("ev", 0)
    diff = _fig("<div class='pic'><canvas class='diff'></canvas>"
                + ("<img class='mask' data-img='mask' alt='mask'>" if "mask" in has else "") + "</div>",
                "|test - golden| x 2^EV") + (
        f"<div><label>exposure <input class='ev' type='range' min='-8' max='20' step='0.5' value='{ev}'></label> "
        f"<span class='evlabel'></span></div>")
    flip = _fig(_pic("flip", f), "FLIP (black: none, white: 1)")
    z = (_fig(_pic("z", f), "per-pixel |z| (log; white: 4x the limit)") if "z" in has else "") + (
        _fig(_pic("fail", f), "pixels outside the noise (red)") if "fail" in has else "")
    body = {"side": side, "wipe": wipe, "blink": blink, "diff": diff, "flip": flip, "z": z}
    views = "".join(f"<div class='view{' on' if v == 'side' else ''}' data-view='{v}'><div class='row'>{body[v]}"
                    f"</div></div>" for v, _ in _VIEWS)
    mask = ("<label><input class='showmask' type='checkbox' checked> mask "
            f"({100 * f['masked_fraction']:.1f}% of the frame ignored)</label>" if "mask" in has else "")
    return f"<div class='tabs'>{tabs} {mask}</div>{views}"


def _figures(f: dict[str, Any]) -> str:
    if not f["figures"]:
        return ""
    rows = "".join(f"<tr class='{'bad' if x['bad'] else ''}'><td>{_e(x['name'])}</td><td>{_e(x['value'])}</td>"
                   f"<td>{_e(x['chance'])}</td><td>{_e(x['limit'])}</td></tr>" for x in f["figures"])
    return ("<table class='figs'><tr><th>test</th><th>observed</th><th>expected by chance</th><th>allowed</th></tr>"
            f"{rows}</table>")


def _card(f: dict[str, Any]) -> str:
    cls = "pass" if f["passed"] else "fail"
    w = f.get("size", [1, 1])[0]
    scale = max(1, min(8, 520 // max(w, 1)))
    parts = [f"<div class='frame {cls}' id='f{f['index']}' data-frame='{f['index']}' style='--w:{w * scale}px'>",
             f"<h2>frame {f['index']}: {'pass' if f['passed'] else 'FAIL'} ({f['mode']})</h2>"]
    if f["failures"]:
        parts.append("<ul>" + "".join(f"<li>{_e(x)}</li>" for x in f["failures"]) + "</ul>")
    if f["accept"]:
        parts.append(f"<div>accept this frame as the new golden:</div><pre class='accept'><code>{_e(f['accept'])}"
                     "</code></pre>")
    parts.append(_figures(f))
    if f["images"]:
        parts.append(_views(f))
    parts.append("</div>")
    return "\n".join(parts)


def _strip(frames: list[dict[str, Any]]) -> str:
    cells = []
    for f in sorted(frames, key=lambda f: f["index"]):
        h = 8 + 92 * min(1.0, math.log2(1 + f["score"]) / math.log2(101))  # log scale, 1 (the limit) at 23%
        cells.append(f"<a href='#f{f['index']}' data-frame='{f['index']}' class='{'pass' if f['passed'] else 'fail'}'"
                     f" title='frame {f['index']} ({'pass' if f['passed'] else 'FAIL'}), score {f['score']:.3g}'>"
                     f"<span style='height:{h:.0f}%'></span></a>")
    return "<div id='strip'>" + "".join(cells) + "</div>"


def write_report(path: Path, summ: dict[str, Any], results: list) -> None:
    """Write the HTML report of a diff (``summ`` from :func:`shakehead.diff.compare.summary`)."""
    data = page_data(summ, results)
    n_fail, n = len(data["failed"]), len(data["frames"])
    verdict = "PASS" if data["passed"] else f"FAIL: {n_fail} of {n} frames"
    filt = "".join(f"<label><input type='radio' name='filter' id='filter-{v}' value='{v}'"
                   f"{' checked' if v == 'all' else ''}> {v}</label>" for v in ("all", "failing", "passing"))
    accept = (f"<div>accept every failing frame:</div><pre class='accept'><code>{_e(data['accept_all'])}</code></pre>"
              if data["accept_all"] else "")
    head = (f"<header><h1 class='verdict-{'pass' if data['passed'] else 'fail'}'>shakehead diff: {_e(verdict)}</h1>"
            f"<div>GOLDEN <code>{_e(data['golden'])}</code> vs TEST <code>{_e(data['test'])}</code>. Score per frame "
            "(the worst test's observed / allowed, log scale; red: failed), click to jump:</div>"
            f"{_strip(data['frames'])}<div class='filter'>show: {filt}</div>{accept}</header>")
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>shakehead diff: {_e(verdict)}</title>"
            f"<style>{CSS}</style></head><body>{head}<main>\n"
            + "\n".join(_card(f) for f in data["frames"])
            + f"\n</main><script id='shakehead-data' type='application/json'>{payload}</script>"
            f"<script>{JS}</script></body></html>\n")
    write_text(path, page)
