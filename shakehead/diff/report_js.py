"""The style sheet and script of the diff report (see :mod:`shakehead.diff.html`)."""

CSS = """
body{font:14px system-ui,sans-serif;margin:0;background:#f6f6f6;color:#222}
header{position:sticky;top:0;z-index:5;background:#fff;padding:.6em 1.5em;box-shadow:0 1px 4px #0003}
h1{font-size:18px;margin:.2em 0}.verdict-fail{color:#b00}.verdict-pass{color:#070}
main{padding:1em 1.5em}code,pre{font:12px ui-monospace,monospace}
pre.accept{background:#fff4e0;border:1px solid #e8c27a;padding:.4em .6em;margin:.4em 0;white-space:pre-wrap}
#strip{display:flex;gap:2px;align-items:flex-end;height:54px;margin:.4em 0;overflow-x:auto}
#strip a{flex:0 0 14px;height:100%;display:flex;flex-direction:column;justify-content:flex-end;
 text-decoration:none;background:#eee}
#strip a span{display:block;background:#4a4}#strip a.fail span{background:#d22}
#strip a.current{outline:2px solid #06c}
.filter label{margin-right:1em}
.frame{background:#fff;border-radius:6px;padding:.8em 1em;margin:0 0 1em;box-shadow:0 1px 3px #0002}
.frame.current{box-shadow:0 0 0 3px #06c}
.fail h2{color:#b00}.pass h2{color:#070}h2{font-size:15px;margin:.2em 0 .5em}
table.figs{border-collapse:collapse;font-size:12px;margin:.4em 0}
table.figs td,table.figs th{padding:1px .8em 1px 0;text-align:left}table.figs tr.bad td{color:#b00;font-weight:600}
.tabs button{font:12px system-ui;padding:3px 9px;margin:0 2px 4px 0;border:1px solid #aaa;background:#f4f4f4;
 border-radius:3px;cursor:pointer}.tabs button.on{background:#06c;color:#fff;border-color:#06c}
.view{display:none}.view.on{display:block}.row{display:flex;gap:.8em;flex-wrap:wrap}
figure{margin:0;text-align:center}figcaption{font-size:12px;color:#555}
.pic{position:relative;display:inline-block;line-height:0}
.pic img,.pic canvas{image-rendering:pixelated;width:var(--w);border:1px solid #ccc}
.pic img.mask{position:absolute;left:0;top:0;pointer-events:none}.nomask img.mask{display:none}
.pic img.top{position:absolute;left:0;top:0}
.wipe .bar{position:absolute;top:0;bottom:0;width:2px;background:#ff0;pointer-events:none}
input.wiper{width:var(--w)}
"""

JS = """
'use strict';
const DATA = JSON.parse(document.getElementById('shakehead-data').textContent);
const BY = new Map(DATA.frames.map(f => [String(f.index), f]));
const [LOG_MIN, LOG_SPAN] = DATA.log;
const srgb = v => { v = Math.min(Math.max(v, 0), 1);
  return 255 * (v <= 0.0031308 ? 12.92 * v : 1.055 * Math.pow(v, 1 / 2.4) - 0.055) + 0.5 | 0; };

for (const card of document.querySelectorAll('.frame')) {
  const f = BY.get(card.dataset.frame);
  for (const img of card.querySelectorAll('img[data-img]')) {
    if (f.images[img.dataset.img]) img.src = f.images[img.dataset.img]; else img.remove();
  }
  for (const b of card.querySelectorAll('.tabs button')) b.addEventListener('click', () => show(card, b.dataset.view));
  const wiper = card.querySelector('input.wiper');
  if (wiper) wiper.addEventListener('input', () => wipe(card, wiper.value));
  const ev = card.querySelector('input.ev');
  if (ev) { ev.addEventListener('input', () => expose(card, f, +ev.value)); expose(card, f, +ev.value); }
  const mk = card.querySelector('input.showmask');
  if (mk) mk.addEventListener('change', () => card.classList.toggle('nomask', !mk.checked));
  for (const img of card.querySelectorAll('.view[data-view=side] img[data-img]')) {  // hover: see the other one
    const other = img.dataset.img === 'golden' ? 'test' : 'golden';
    img.addEventListener('mouseenter', () => { img.src = f.images[other]; });
    img.addEventListener('mouseleave', () => { img.src = f.images[img.dataset.img]; });
  }
}

function show(card, view) {
  for (const b of card.querySelectorAll('.tabs button')) b.classList.toggle('on', b.dataset.view === view);
  for (const v of card.querySelectorAll('.view')) v.classList.toggle('on', v.dataset.view === view);
}

function wipe(card, pct) {  // left of the split: golden; right: test
  card.querySelector('.wipe img.top').style.clipPath = `inset(0 0 0 ${pct}%)`;
  card.querySelector('.wipe .bar').style.left = `${pct}%`;
}

function expose(card, f, ev) {  // |test - golden| * 2^EV from the log-encoded PNG
  card.querySelector('.evlabel').textContent = `${ev >= 0 ? '+' : ''}${ev} EV`;
  const canvas = card.querySelector('canvas.diff');
  if (!canvas || !f.images.diff) return;
  const img = new Image();
  img.onload = () => {
    canvas.width = img.width; canvas.height = img.height;
    const ctx = canvas.getContext('2d', { willReadFrequently: true });
    ctx.drawImage(img, 0, 0);
    const px = ctx.getImageData(0, 0, img.width, img.height);
    const lut = new Uint8ClampedArray(256), k = Math.pow(2, ev);
    for (let b = 1; b < 256; b++) lut[b] = srgb(Math.pow(2, LOG_MIN + LOG_SPAN * (b - 1) / 254) * k);
    const d = px.data;
    for (let i = 0; i < d.length; i += 4) { d[i] = lut[d[i]]; d[i + 1] = lut[d[i + 1]]; d[i + 2] = lut[d[i + 2]]; }
    ctx.putImageData(px, 0, 0);
  };
  img.src = f.images.diff;
}

let blinkOn = false;
setInterval(() => {
  blinkOn = !blinkOn;
  for (const v of document.querySelectorAll('.view.on[data-view=blink]')) {
    v.querySelector('img.top').style.visibility = blinkOn ? 'visible' : 'hidden';
    v.querySelector('.blinklabel').textContent = blinkOn ? 'test' : 'golden';
  }
}, 600);

function filter(which) {
  for (const card of document.querySelectorAll('.frame')) {
    const passed = card.classList.contains('pass');
    card.hidden = which === 'failing' ? passed : which === 'passing' ? !passed : false;
  }
}
for (const r of document.querySelectorAll('input[name=filter]')) r.addEventListener('change', () => filter(r.value));

function jump(index) {
  const card = document.getElementById('f' + index);
  if (card.hidden) { document.getElementById('filter-all').checked = true; filter('all'); }
  for (const c of document.querySelectorAll('.current')) c.classList.remove('current');
  card.classList.add('current');
  document.querySelector(`#strip a[data-frame="${index}"]`).classList.add('current');
  const top = card.getBoundingClientRect().top + window.scrollY - document.querySelector('header').offsetHeight - 8;
  window.scrollTo(0, top);
  history.replaceState(null, '', '#f' + index);
}
for (const a of document.querySelectorAll('#strip a')) {
  a.addEventListener('click', e => { e.preventDefault(); jump(a.dataset.frame); });
}
"""
