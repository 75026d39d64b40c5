"""review.html: one self-contained page per render folder, built from what is on disk.

Everything but the MP4 beside it is inside the page (images as data: URIs,
the per-frame readout as JSON): the video (looping; ``,`` ``.`` or the arrow
keys step one frame, seeking to (n + 0.5) / fps, the middle of frame n), a
contact sheet of evenly spaced frames, the orientation sheet (frame 0's pose
from the six axes), the Euler and motion plots, the mesh statistics, and the
resolved settings and timings of report.json. A folder rendered with --only
shows which frames exist.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from urllib.parse import quote

import numpy as np

from ..errors import UsageError
from ..files import write_text
from ..output.frames import png_data_uri, png_thumbnail
from ..ranges import format_ranges
from ..scene.look import LOOKS
from .looks import look_path
from .previews import previews
from .views import ORIENTATIONS, view_path

SHEET = 12  # contact sheet frames (a turntable: 12 angles, 30 degrees apart)
THUMB = 160  # pixels, the larger side of a contact-sheet image


def _data_uri(path: Path, max_side: int | None = None) -> str:
    data = path.read_bytes() if max_side is None else png_thumbnail(path, max_side)
    return png_data_uri(data)


def _frames_on_disk(out_dir: Path) -> dict[int, Path]:
    found = {}
    for p in sorted((out_dir / "frames").glob("*.png")):
        if p.stem.isdigit():
            found[int(p.stem)] = p
    return found


def sheet_frames(on_disk: list[int], total: int, period: int, n: int = SHEET) -> list[int]:
    """Up to ``n`` frames evenly spaced over one period (a turn, a loop), each snapped to one on disk."""
    if not on_disk:
        return []
    span = max(1, min(period or total, total))
    targets = np.round(np.arange(min(n, span)) * span / min(n, span)).astype(int)
    have = np.asarray(on_disk)
    picked = []
    for t in targets:
        f = int(have[np.argmin(np.abs(have - t))])
        if f not in picked:
            picked.append(f)
    return picked


def _readout(transforms: dict) -> list[list[float]]:
    """Per frame [time s, alpha, beta, gamma (degrees), angle from frame 0 (degrees)]."""
    frames = transforms.get("frames", [])
    if not frames:
        return []
    q0 = np.asarray(frames[0]["quaternion"], dtype=np.float64)
    out = []
    for f in frames:
        q = np.asarray(f["quaternion"], dtype=np.float64)
        angle = float(np.degrees(2.0 * np.arccos(np.clip(abs(float(q @ q0)), 0.0, 1.0))))
        out.append([round(float(f["time"]), 6), *[round(float(np.degrees(e)), 3) for e in f["euler"]],
                    round(angle, 3)])
    return out


def _table(rows: list[tuple[str, object]]) -> str:
    return "<table>" + "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>"
                               for k, v in rows) + "</table>"


def _stats_rows(mesh: dict) -> list[tuple[str, object]]:
    s = mesh.get("stats") or {}
    fmt = lambda xs: "[" + ", ".join(f"{x:.6g}" for x in xs) + "]"  # noqa: E731
    rows = [("file", mesh.get("path", "?"))]
    if s:
        rows += [("vertices", f"{s['vertices']:,} ({s['welded_vertices']:,} welded)"), ("faces", f"{s['faces']:,}"),
                 ("geometries", s["geometries"]), ("materials", s["materials"]), ("textures", s["textures"]),
                 ("bounds (file units)", f"{fmt(s['bounds'][0])} to {fmt(s['bounds'][1])}"),
                 ("extent (file units)", fmt(s["extent"])), ("watertight", "yes" if s["watertight"] else "no"),
                 ("boundary edges", s["boundary_edges"]), ("non-manifold edges", s["non_manifold_edges"]),
                 ("degenerate faces", s["degenerate_faces"])]
    o = mesh.get("orientation") or {}
    if o:
        rows.append(("up, front", f"{o['up'].upper()}, {o['front'].upper()}: {o['reason']}"))
    for w in mesh.get("warnings") or []:
        rows.append(("warning", w))
    return rows


def _timing_rows(r: dict) -> list[tuple[str, object]]:
    def sec(k):
        v = r.get(k)
        return "-" if v is None else f"{v:.3f} s"

    return [("variant", f"{r.get('variant')} ({r.get('variant_reason')})"), ("spp taken", r.get("spp")),
            ("frames rendered now", r.get("frame_count")), ("frames reused", r.get("frames_reused")),
            ("start-up", sec("startup_seconds")), ("first frame", sec("first_frame_seconds")),
            ("render loop", sec("loop_seconds")), ("rendering (sum)", sec("render_seconds")),
            ("total", sec("total_seconds")), ("frames per second", r.get("fps")),
            ("JIT kernels after frame 0", r.get("kernels_compiled_after_first_frame"))]


def _look(render: dict) -> str:
    """The line naming the pictures' view transform and exposure (EXR frames are linear whatever it is)."""
    view, ev = render.get("view", "standard"), float(render.get("exposure", 0.0))
    return (f"<p id='look'>view transform <b>{html.escape(str(view))}</b>, exposure {ev:+g} EV "
            "(PNG frames, video and sheets; the EXR frames are scene-linear)</p>")


_SCRIPT = """
const D = JSON.parse(document.getElementById('data').textContent);
const v = document.getElementById('video'), out = document.getElementById('readout');
let current = 0;
function show(n) {
  current = n;
  const r = D.readout[n] || [n / D.fps, 0, 0, 0, 0];
  out.dataset.frame = n;
  out.textContent = `frame ${n} / ${D.frames - 1}   t = ${r[0].toFixed(3)} s   ` +
    `alpha ${r[1].toFixed(1)}\\u00b0  beta ${r[2].toFixed(1)}\\u00b0  gamma ${r[3].toFixed(1)}\\u00b0   ` +
    `turned ${r[4].toFixed(1)}\\u00b0 from frame 0`;
}
function frameAt(t) { return Math.min(D.frames - 1, Math.max(0, Math.floor(t * D.fps + 1e-6))); }
function step(d) {
  if (!v) return;
  v.pause();
  const n = (current + d + D.frames) % D.frames;
  v.currentTime = (n + 0.5) / D.fps;
  show(n);
}
if (v) {
  const tick = () => { if (!v.paused) show(frameAt(v.currentTime)); };
  v.addEventListener('timeupdate', tick);
  v.addEventListener('seeked', () => show(frameAt(v.currentTime)));
  if ('requestVideoFrameCallback' in v) {
    const cb = (now, meta) => { if (!v.paused) show(frameAt(meta.mediaTime)); v.requestVideoFrameCallback(cb); };
    v.requestVideoFrameCallback(cb);
  }
}
document.addEventListener('keydown', e => {
  if (e.key === ',' || e.key === 'ArrowLeft') { step(-1); e.preventDefault(); }
  if (e.key === '.' || e.key === 'ArrowRight') { step(1); e.preventDefault(); }
});
show(0);
"""

_STYLE = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; background: #1e1e1e; color: #ddd; }
h1 { font-size: 1.4em; } h2 { font-size: 1.1em; margin-top: 1.6em; border-bottom: 1px solid #444; }
video { width: min(100%, 640px); background: #000; image-rendering: pixelated; }
#readout { font-family: monospace; margin: .4em 0; }
.grid { display: flex; flex-wrap: wrap; gap: 8px; } figure { margin: 0; text-align: center; }
figcaption { font-size: 12px; color: #aaa; } table { border-collapse: collapse; }
th, td { text-align: left; padding: 2px 10px 2px 0; vertical-align: top; } th { color: #aaa; font-weight: normal; }
pre { background: #111; padding: .8em; overflow: auto; max-height: 30em; } .note { color: #e0a040; }
img.plot { max-width: 100%; background: #fff; }
"""


def _look_section(out_dir: Path, settings: dict) -> list[str]:
    """The look's settings (environment, ground, background, view) and the look sheet, if the job has a look."""
    env = settings.get("environment")
    if not env:
        return []
    esc = html.escape
    render = settings.get("render", {})
    rows = [("look", settings.get("look") or "(own settings)"),
            ("environment", env.get("file") or env.get("preset")), ("rotation", f"{env.get('rotation', 0):g} deg"),
            ("strength", env.get("strength")), ("follow", env.get("follow")), ("background", env.get("background")),
            ("ground", settings.get("ground", {}).get("mode")), ("view", render.get("view", "standard")),
            ("exposure", f"{render.get('exposure', 0):+g} EV")]
    out = ["<h2>Look</h2><div id='look-settings'>" + _table(rows) + "</div>",
           "<h3>Look sheet: frame 0 under each look</h3><div class='grid' id='looks'>"]
    for name in LOOKS:
        p = look_path(out_dir, name)
        if p.is_file():
            out.append(f"<figure><img src='{_data_uri(p)}' alt='look {esc(name)}'><figcaption>--look {esc(name)}"
                       "</figcaption></figure>")
    return out + ["</div>"]


def build_page(out_dir: str | Path) -> str:
    """The review page of a render folder, as HTML text.

    Raises
    ------
    UsageError
        If the folder has no report.json (not a render folder).
    """
    out_dir = Path(out_dir)
    try:
        report = json.loads((out_dir / "report.json").read_text())
    except FileNotFoundError as err:
        raise UsageError(f"{out_dir}: no report.json; not a shakehead render folder") from err
    except (OSError, ValueError) as err:
        raise UsageError(f"{out_dir}/report.json: unreadable ({err})") from err
    try:
        transforms = json.loads((out_dir / "transforms.json").read_text())
    except (OSError, ValueError):
        transforms = {}
    settings = report.get("settings", {})
    anim = settings.get("animation", {})
    name = settings.get("name", out_dir.name)
    total = int(report.get("track_frames") or len(transforms.get("frames", [])) or 0)
    fps = float(anim.get("fps", 30.0))
    turntable = bool(anim.get("turntable"))
    fpk = int(anim.get("frames_per_key", 50))
    period = fpk if turntable else (len(anim.get("keyframes", [])) * fpk if anim.get("loop", True) else total)
    on_disk = _frames_on_disk(out_dir)
    esc = html.escape
    parts = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{esc(name)}: review</title>",
             f"<style>{_STYLE}</style></head><body><h1>{esc(name)}</h1>", _look(settings.get("render", {}))]
    video = out_dir / (report.get("outputs", {}).get("video") or f"{name}.mp4")
    parts.append("<h2>Video</h2>")
    if video.is_file() and report.get("outputs", {}).get("video"):
        parts.append(f"<video id='video' src='{esc(quote(video.name))}' loop muted autoplay playsinline controls>"
                     "</video>"
                     "<div id='readout'></div><div class='note' style='color:#aaa'>, . or the arrow keys step one "
                     "frame</div>")
    else:
        parts.append("<p class='note' id='readout'>no video yet: not every frame of the track is rendered</p>")
    have = sorted(on_disk)
    parts.append(f"<p>frames on disk: <span id='frames-on-disk'>{esc(format_ranges(have, sep=', '))}</span> "
                 f"({len(have)} of {total})</p>")
    parts.append("<h2>Contact sheet</h2><div class='grid' id='contact'>")
    readout = _readout(transforms)
    for f in sheet_frames(have, total, period):
        r = readout[f] if f < len(readout) else [f / fps, 0, 0, 0, 0]
        angle = f"{360.0 * (f % fpk) / fpk:.0f}\u00b0" if turntable else f"turned {r[4]:.0f}\u00b0"
        parts.append(f"<figure><img src='{_data_uri(on_disk[f], THUMB)}' alt='frame {f}'>"
                     f"<figcaption>frame {f}, {r[0]:.2f} s, {angle}</figcaption></figure>")
    parts.append("</div><h2>Orientation: frame 0 from the six axes</h2><div class='grid' id='orientation'>")
    for vname, label, _ in ORIENTATIONS:
        p = view_path(out_dir, vname)
        if p.is_file():
            parts.append(f"<figure><img src='{_data_uri(p)}' alt='{esc(label)}'><figcaption>{esc(label)}"
                         "</figcaption></figure>")
        else:
            parts.append(f"<p class='note'>{esc(label)}: not rendered</p>")
    parts.append("</div>")
    parts += _look_section(out_dir, settings)
    shown = have[0] if have else None
    passes = previews(on_disk[shown].with_suffix(".exr")) if shown is not None else []
    if passes:
        parts.append(f"<h2>Passes: frame {shown}</h2><div class='grid' id='passes'>")
        parts += [f"<figure><img src='{uri}' alt='{esc(label)}'><figcaption>{esc(label)}</figcaption></figure>"
                  for label, uri in passes]
        parts.append("</div>")
    parts.append("<h2>Motion</h2>")
    for plot in ("euler.png", "motion.png"):
        if (out_dir / plot).is_file():
            parts.append(f"<p><img class='plot' src='{_data_uri(out_dir / plot)}' alt='{plot}'></p>")
    parts.append("<h2>Mesh</h2><div id='stats'>" + _table(_stats_rows(report.get("mesh", {}))) + "</div>")
    parts.append("<h2>Timings</h2>" + _table(_timing_rows(report)))
    parts.append("<h2>Settings</h2><pre>" + esc(json.dumps(settings, indent=1)) + "</pre>")
    data = json.dumps({"fps": fps, "frames": max(total, 1), "readout": readout})
    parts.append(f"<script type='application/json' id='data'>{data}</script><script>{_SCRIPT}</script>")
    parts.append("</body></html>")
    return "".join(parts)


def write_page(out_dir: str | Path) -> Path:
    """Write ``review.html`` into the render folder (atomically); returns its path."""
    path = Path(out_dir) / "review.html"
    write_text(path, build_page(out_dir))
    return path
