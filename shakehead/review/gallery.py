"""The library's gallery, ``OUT/index.html``: a card per asset, in one self-contained page.

Built from ``OUT/library.json`` (:mod:`shakehead.library`) and each asset's own
``report.json``. A card shows the asset's poster (its first frame), plays its
turntable on hover or click, and lists faces, materials, textures, bounds,
the up axis and how it was chosen, the render seconds and the warnings (the
mesh's own, such as a missing texture, and non-manifold edges); a broken
asset's card shows its one-line error. Search, sort and a filter for assets
with warnings or errors; each card links to the asset's review.html. The page
links the frames and videos in the asset folders by relative paths, so it
works from ``file://``; the posters load lazily and a video only on hover, so
that a thousand cards stay responsive.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from ..files import write_text


def _poster(folder: Path) -> str | None:
    """The asset's first frame's PNG, relative to its folder (frames/NNNN.png), or None."""
    pngs = sorted(p.name for p in (folder / "frames").glob("*.png") if not p.name.startswith("."))
    return f"frames/{pngs[0]}" if pngs else None


def card(out_dir: Path, entry: dict[str, Any]) -> dict[str, Any]:
    """What one asset's card shows, from library.json's ``entry`` and the asset's report.json."""
    name = entry["name"]
    folder = Path(out_dir) / name
    c: dict[str, Any] = {"name": name, "file": Path(entry["file"]).name, "status": entry["status"],
                         "error": entry.get("error"), "warnings": [], "folder": name}
    try:
        report = json.loads((folder / "report.json").read_text())
    except (OSError, ValueError):
        report = None
    if report is not None and not c["error"]:
        mesh = report.get("mesh") or {}
        stats = mesh.get("stats") or {}
        orient = mesh.get("orientation") or {}
        c.update(faces=stats.get("faces"), materials=stats.get("materials"), textures=stats.get("textures"),
                 extent=stats.get("extent"), up=orient.get("up"), up_reason=orient.get("reason"),
                 seconds=report.get("render_seconds"), frames=report.get("frame_count"))
        c["warnings"] = list(mesh.get("warnings") or [])
        if stats.get("non_manifold_edges"):
            c["warnings"].append(f"{stats['non_manifold_edges']} non-manifold edges")
        if "is taken as" in (orient.get("reason") or ""):
            c["warnings"].append(f"up axis guessed: {orient['reason']}")
        video = Path((report.get("outputs") or {}).get("video") or "").name  # beside report.json
        c["video"] = video if video and (folder / video).is_file() else None
        c["review"] = "review.html" if (folder / "review.html").is_file() else None
        c["poster"] = _poster(folder)
    return c


def build_gallery(out_dir: str | Path) -> str:
    """The gallery page of the library folder ``out_dir`` (its library.json), as one HTML string."""
    out_dir = Path(out_dir)
    lib = json.loads((out_dir / "library.json").read_text())
    cards = [card(out_dir, e) for e in lib["assets"]]
    errors = sum(1 for c in cards if c["error"])
    warned = sum(1 for c in cards if c["warnings"] and not c["error"])
    title = f"{out_dir.resolve().name}: {len(cards)} assets"
    summary = f"{len(cards)} assets, {warned} with warnings, {errors} with errors"
    if lib.get("interrupted"):
        summary += " (interrupted: not every asset rendered)"
    data = json.dumps(cards).replace("</", "<\\/")  # no "</script>" inside the script
    return _PAGE.replace("@TITLE@", html.escape(title)).replace("@SUMMARY@", html.escape(summary)) \
        .replace("@DATA@", data)


def write_gallery(out_dir: str | Path) -> Path:
    path = Path(out_dir) / "index.html"
    write_text(path, build_gallery(out_dir))
    return path


_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>@TITLE@</title>
<style>
body { font: 14px system-ui, sans-serif; margin: 0; background: #1e1e22; color: #ddd; }
header { position: sticky; top: 0; background: #2a2a30; padding: 10px 16px; display: flex; gap: 12px;
         align-items: center; flex-wrap: wrap; z-index: 1; }
header h1 { font-size: 16px; margin: 0 12px 0 0; }
input, select { background: #1e1e22; color: #ddd; border: 1px solid #555; padding: 4px 6px; }
#grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(240px, 1fr)); gap: 12px; padding: 16px; }
.card { background: #2a2a30; border-radius: 6px; overflow: hidden; }
.card .media { position: relative; aspect-ratio: 4 / 3; background: #111; cursor: pointer; }
.card img, .card video { position: absolute; inset: 0; width: 100%; height: 100%; object-fit: contain; }
.card .body { padding: 8px 10px; }
.card h2 { font-size: 14px; margin: 0 0 4px; word-break: break-all; }
.card h2 a { color: #9cf; }
.card dl { display: grid; grid-template-columns: auto 1fr; gap: 1px 8px; margin: 0; font-size: 12px; }
.card dt { color: #999; }
.card dd { margin: 0; word-break: break-word; }
.warn { color: #fc6; font-size: 12px; margin: 6px 0 0; padding-left: 16px; }
.error { color: #f77; font-size: 12px; margin: 6px 0 0; word-break: break-word; }
.card.broken .media { display: flex; align-items: center; justify-content: center; color: #f77; }
</style></head>
<body>
<header><h1>@TITLE@</h1><span id="summary">@SUMMARY@</span>
<input id="search" type="search" placeholder="search names" aria-label="search">
<select id="sort" aria-label="sort"><option value="name">name</option><option value="faces">faces</option>
<option value="seconds">render seconds</option><option value="problems">problems first</option></select>
<select id="filter" aria-label="filter"><option value="all">all assets</option>
<option value="problems">with warnings or errors</option><option value="errors">with errors</option></select>
<span id="count"></span></header>
<main id="grid"></main>
<script id="data" type="application/json">@DATA@</script>
<script>
"use strict";
const cards = JSON.parse(document.getElementById("data").textContent);
const grid = document.getElementById("grid");
const url = (c, rel) => encodeURIComponent(c.folder) + "/" + rel.split("/").map(encodeURIComponent).join("/");
function el(tag, props, ...kids) {
  const e = document.createElement(tag);
  Object.assign(e, props || {});
  for (const k of kids) e.append(k);
  return e;
}
function row(dl, term, value) {
  if (value === undefined || value === null) return;
  dl.append(el("dt", {textContent: term}), el("dd", {textContent: String(value)}));
}
function build(c) {
  const node = el("div", {className: "card" + (c.error ? " broken" : "")});
  const media = el("div", {className: "media"});
  if (c.error) media.textContent = "error";
  else if (c.poster) media.append(el("img", {src: url(c, c.poster), alt: c.name, loading: "lazy"}));
  if (c.video) {
    let video = null;
    const play = () => {
      if (!video) {
        video = el("video", {muted: true, loop: true, playsInline: true, preload: "none"});
        video.src = url(c, c.video);
        media.append(video);
      }
      video.play().catch(() => {});
    };
    media.addEventListener("mouseenter", play);
    media.addEventListener("click", play);
    media.addEventListener("mouseleave", () => { if (video) video.pause(); });
  }
  const title = el("h2");
  if (c.review) title.append(el("a", {href: url(c, c.review), textContent: c.name}));
  else title.textContent = c.name;
  const dl = el("dl");
  row(dl, "file", c.file);
  row(dl, "faces", c.faces);
  row(dl, "materials", c.materials);
  row(dl, "textures", c.textures);
  if (c.extent) row(dl, "bounds", c.extent.map(v => v.toPrecision(3)).join(" x "));
  if (c.up) row(dl, "up", c.up + " (" + c.up_reason + ")");
  if (c.seconds !== undefined && c.seconds !== null) row(dl, "render", c.seconds.toFixed(1) + " s");
  const body = el("div", {className: "body"}, title, dl);
  if (c.warnings.length) body.append(el("ul", {className: "warn"}, ...c.warnings.map(w => el("li", {textContent: w}))));
  if (c.error) body.append(el("p", {className: "error", textContent: c.error}));
  node.append(media, body);
  c.node = node;
  c.problems = (c.error ? 2 : 0) + (c.warnings.length ? 1 : 0);
  return node;
}
const frag = document.createDocumentFragment();
for (const c of cards) frag.append(build(c));
grid.append(frag);
function update() {
  const q = document.getElementById("search").value.trim().toLowerCase();
  const f = document.getElementById("filter").value;
  const s = document.getElementById("sort").value;
  const key = {name: c => c.name.toLowerCase(), faces: c => -(c.faces || 0), seconds: c => -(c.seconds || 0),
               problems: c => -c.problems}[s];
  const sorted = cards.slice().sort((a, b) => { const x = key(a), y = key(b);
    return x < y ? -1 : x > y ? 1 : a.name < b.name ? -1 : a.name > b.name ? 1 : 0; });
  let shown = 0;
  for (const c of sorted) {
    const hit = (!q || c.name.toLowerCase().includes(q) || c.file.toLowerCase().includes(q))
      && (f === "all" || (f === "errors" ? c.error : c.problems > 0));
    c.node.hidden = !hit;
    shown += hit ? 1 : 0;
    grid.append(c.node);
  }
  document.getElementById("count").textContent = shown + " shown";
}
for (const id of ["search", "sort", "filter"]) document.getElementById(id).addEventListener("input", update);
update();
</script>
</body></html>
"""
