"""The diff's self-contained HTML report: every image inlined as a PNG data URI.

Per frame, failures first: golden, test, |difference| x16, the FLIP map and
the z-test failure mask side by side; hovering over golden or test swaps the
two, so that a change blinks.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

import numpy as np

from ..files import write_text
from ..output.frames import png_bytes, to_srgb8


def _uri(rgb8: np.ndarray) -> str:
    return "data:image/png;base64," + base64.b64encode(png_bytes(np.ascontiguousarray(rgb8))).decode()


def _heat(v: np.ndarray) -> np.ndarray:
    """[0, 1] -> a black-red-yellow-white ramp, (H, W, 3) uint8."""
    v = np.clip(v, 0.0, 1.0)
    rgb = np.stack([np.clip(3 * v, 0, 1), np.clip(3 * v - 1, 0, 1), np.clip(3 * v - 2, 0, 1)], axis=-1)
    return (rgb * 255 + 0.5).astype(np.uint8)


def _panels(d) -> list[tuple[str, str]]:
    g, t = d.images["golden"], d.images["test"]
    mask = d.images.get("fail")
    fail = to_srgb8(g) // 3
    if mask is not None:
        fail[mask] = (255, 40, 40)
    return [("golden", _uri(to_srgb8(g))), ("test", _uri(to_srgb8(t))),
            ("|difference| x16", _uri(to_srgb8(np.abs(t - g) * 16))),
            (f"FLIP (mean {d.flip_mean:.4f})", _uri(_heat(d.images["flip"]))),
            ("z-test failures", _uri(fail))]


_CSS = """
body{font:14px system-ui,sans-serif;margin:1.5em;background:#f6f6f6;color:#222}
.frame{background:#fff;border-radius:6px;padding:.8em 1em;margin:0 0 1em;box-shadow:0 1px 3px #0002}
.fail h2{color:#b00}.pass h2{color:#070}h2{font-size:15px;margin:.2em 0 .5em}
.row{display:flex;gap:.8em;flex-wrap:wrap}figure{margin:0;text-align:center}
img{image-rendering:pixelated;width:var(--w);border:1px solid #ccc}figcaption{font-size:12px;color:#555}
table{border-collapse:collapse;font-size:12px;margin-top:.4em}td{padding:0 .8em 0 0}
"""
_JS = """
for (const img of document.querySelectorAll('img.swap')) {
  img.addEventListener('mouseenter', () => { img.dataset.own = img.src; img.src = img.dataset.other; });
  img.addEventListener('mouseleave', () => { img.src = img.dataset.own; });
}
"""


def write_report(path: Path, summ: dict[str, Any], results: list) -> None:
    """Write the HTML report of a diff (``summ`` from :func:`shakehead.diff.compare.summary`)."""
    verdict = "PASS" if summ["passed"] else f"FAIL: {len(summ['failed_frames'])} of {summ['frames']} frames"
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>shakehead diff: {verdict}</title>",
             f"<style>{_CSS}</style></head><body>",
             f"<h1>shakehead diff: {html.escape(verdict)}</h1>",
             f"<p>GOLDEN <code>{html.escape(summ['golden'])}</code> vs TEST <code>{html.escape(summ['test'])}</code>."
             " Hover over golden or test to swap them.</p>"]
    for d in sorted(results, key=lambda d: -d.severity()):
        cls = "pass" if d.passed else "fail"
        parts.append(f"<div class='frame {cls}'><h2>frame {d.index}: {'pass' if d.passed else 'FAIL'} ({d.mode})</h2>")
        if d.failures:
            parts.append("<ul>" + "".join(f"<li>{html.escape(f)}</li>" for f in d.failures) + "</ul>")
        if "golden" in d.images:
            h, w = d.images["golden"].shape[:2]
            scale = max(1, min(8, 1100 // (5 * max(w, 1))))  # five panels side by side
            panels = _panels(d)
            parts.append(f"<div class='row' style='--w:{w * scale}px'>")
            for k, (name, uri) in enumerate(panels):
                other = panels[1 - k][1] if k < 2 else ""
                swap = f" class='swap' data-other='{other}'" if k < 2 else ""
                parts.append(f"<figure><img src='{uri}'{swap} alt='{html.escape(name)}'>"
                             f"<figcaption>{html.escape(name)}</figcaption></figure>")
            parts.append("</div>")
            c = d.compare
            parts.append(f"<table><tr><td>pixels failing {100 * d.fail_fraction:.2f}%</td><td>max block z "
                         f"{d.max_block_z:.1f}</td><td>mean z {d.global_z:+.1f}</td><td>flicker z {d.temporal_z:+.1f}"
                         f"</td><td>RMS {c.get('rms', 0):.4g}</td><td>PSNR {c.get('psnr', 0):.1f} dB</td>"
                         f"<td>max {c.get('max', 0):.4g}</td></tr></table>")
        parts.append("</div>")
    parts.append(f"<script>{_JS}</script></body></html>")
    write_text(path, "\n".join(parts) + "\n")
