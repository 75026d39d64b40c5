"""shakehead against Blender Cycles (``python -m shakehead.bench --cycles PYTHON``).

PYTHON is an interpreter with Blender's ``bpy`` module (there is none in
CI; on a machine with the package registry, for instance)::

    python3.11 -m venv /tmp/bpy && /tmp/bpy/bin/pip install bpy==5.0.1
    python -m shakehead.bench --cycles /tmp/bpy/bin/python

Two matched scenes of :mod:`.adaptive`, at 256x256 on 2 threads with one
indirect bounce, no denoiser on either side:

- ``hdri``: the head in diffuse 0.7 lit only by the bundled ``city`` map;
- ``point``: the head in diffuse 0.5, one point light, a constant grey
  environment.

Each scene is dumped at frame 0 as Cycles is to see it (the mesh in world
space with its shading normals, the camera, the map or the light: what
:mod:`.cycles_blender` builds in Blender), then both renderers make a
converged reference of their own (``--reference-spp``) and, in
``--rounds`` passes that alternate between them, a family of fixed sample
counts and of adaptive thresholds, three seeds each. Each picture's error
is its relRMSE against its own renderer's reference over the pixels the
object covers whole (the background is laid in by shakehead and left
transparent by Cycles: either is exact); a family's seconds are the
fastest render of a spec. The figure: at each error from Cycles' fixed
32 spp to its 128 spp, Cycles' seconds at its best family over
shakehead's at its best (log-log between the measured specs).
"""

from __future__ import annotations

import gc
import json
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RenderError
from ..scene.parse import derive
from .adaptive import hdri_scene, matched_scene
from .quality import _reference, at_error, relrmse

SCENES = {"hdri": hdri_scene, "point": matched_scene}
SIZE = [256, 256]
SEEDS = (1, 2, 3)
CYCLES_SPECS = ["fixed:8", "fixed:16", "fixed:32", "fixed:64", "fixed:128", "fixed:256", "adaptive:512:0.1",
                "adaptive:512:0.05", "adaptive:512:0.03", "adaptive:512:0.02", "adaptive:512:0.01"]
#: shakehead's counts are those its default sampler (multijitter, w x h with w = floor(sqrt(spp))) takes exactly
#: (fixed:N; adaptive:MAX_SPP:THRESHOLD, as Cycles' specs): a cap of 1024 that never binds (a pixel takes at most
#: its passes' 228 spp, render.adaptive.PASS_SIZES), and thresholds down to 0.0035, where 0.005 ended short of the
#: point scene's Cycles 128-spp error
SHAKEHEAD_SPECS = ["fixed:4", "fixed:8", "fixed:16", "fixed:36", "fixed:64", "fixed:144", "fixed:256",
                   "adaptive:1024:0.04", "adaptive:1024:0.03", "adaptive:1024:0.02", "adaptive:1024:0.015",
                   "adaptive:1024:0.01", "adaptive:1024:0.007", "adaptive:1024:0.005", "adaptive:1024:0.0035"]
#: Cycles' fixed sample counts whose errors bound the comparison
CYCLES_RANGE = (32, 128)
BLENDER_SCRIPT = Path(__file__).with_name("cycles_blender.py")
#: Mitsuba's Y-up frame to Blender's Z-up one, chosen so that Mitsuba's envmap lookup (u = atan2(x, -z) / 2pi,
#: v = acos(y) / pi from the top) is Cycles' equirectangular lookup of the same image in Blender's frame:
#: Blender's (x, y, z) = Mitsuba's (z, x, y)
TO_BLENDER = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
#: Mitsuba's camera looks down its +z with +x to the image's left; Blender's down its -z, +x to the right
CAMERA_AXES = np.diag([-1.0, 1.0, -1.0, 1.0])


def blender_camera(to_world: np.ndarray) -> np.ndarray:
    """Blender's camera matrix_world for a Mitsuba sensor's ``to_world`` (4x4)."""
    r4 = np.eye(4)
    r4[:3, :3] = TO_BLENDER
    return r4 @ np.asarray(to_world, np.float64) @ CAMERA_AXES


def matched(base, name: str):
    """The matched scene ``name`` from the default scene ``base``, at :data:`SIZE`."""
    return SCENES[name](derive(base, {"render.size": SIZE}))


def dump(job, path: Path) -> Path:
    """Write ``job``'s frame 0 as :mod:`.cycles_blender` reads it: an ``npz`` in Blender's frame
    (:data:`TO_BLENDER`), and the map as an EXR beside it."""
    import mitsuba as mi
    import OpenImageIO as oiio

    from ..render.mitsuba_scene import load
    from ..render.renderer import Renderer

    s = job.scene
    r = Renderer(job)
    r.set_pose(job.track.matrix[0])
    p = mi.traverse(r.mi_scene)
    t = np.array(p["object.to_world"].matrix, dtype=np.float64).reshape(4, 4)
    v = np.array(p["object_group.mesh.vertex_positions"], dtype=np.float64).reshape(-1, 3)
    n = np.array(p["object_group.mesh.vertex_normals"], dtype=np.float64).reshape(-1, 3)
    n = n @ np.linalg.inv(t[:3, :3])
    env, env_scale, env_color, point, intensity = "", 1.0, [0.0, 0.0, 0.0], np.zeros(0), 0.0
    if s.environment is not None:
        env = str(path.with_suffix(".exr"))
        oiio.ImageBuf(np.ascontiguousarray(load(s.environment.preset, None), dtype=np.float32)).write(env, "float")
        env_scale = s.environment.strength
    for light in s.lights:
        if light.type == "constant":
            env_color = list(light.radiance)
        elif light.type == "point":
            point, intensity = TO_BLENDER @ np.asarray(light.position, np.float64), float(light.radiance[0])
        else:
            raise ValueError(f"a matched scene has a point light and a constant one, not {light.type}")
    b = TO_BLENDER
    np.savez(path, v=(v @ t[:3, :3].T + t[:3, 3]) @ b.T, n=(n / np.linalg.norm(n, axis=1, keepdims=True)) @ b.T,
             f=np.array(p["object_group.mesh.faces"]).reshape(-1, 3),
             cam=blender_camera(np.array(r.mi_scene.sensors()[0].world_transform().matrix).reshape(4, 4)),
             fov=s.camera.fov, size=[s.render.width, s.render.height], albedo=s.material.color[0],
             env=env, env_scale=env_scale, env_color=env_color, point=point, point_intensity=intensity,
             threads=s.render.threads)
    return path


def render_cycles(python: str, scene_npz: Path, runs: list[dict[str, Any]], work: Path) -> None:
    """Render ``runs`` (see :mod:`.cycles_blender`) of the dumped scene with Blender's Python ``python``."""
    spec = work / f"job-{time.monotonic_ns()}.json"
    spec.write_text(json.dumps({"scene": str(scene_npz), "runs": runs}))
    # -P: the script's folder (this package, whose cycles.py would shadow Blender's cycles add-on) not on sys.path
    r = subprocess.run([python, "-P", str(BLENDER_SCRIPT), str(spec)], capture_output=True, text=True)
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or ["no output"]
        raise RenderError(f"--cycles {python}: {BLENDER_SCRIPT.name} exited {r.returncode}: {tail[0]}")


def spec_settings(spec: str) -> dict[str, Any]:
    """The render settings of one of shakehead's specs: ``fixed:N`` or ``adaptive:MAX_SPP:THRESHOLD``."""
    kind, *value = spec.split(":")
    if kind == "fixed":
        return {"render.spp": int(value[0])}
    return {"render.adaptive": True, "render.max_spp": int(value[0]), "render.noise_threshold": float(value[1])}


def render_shakehead(job, specs: list[str], out: Path) -> None:
    """Render ``specs`` (``fixed:N``, ``adaptive:MAX_SPP:THRESHOLD``) of ``job``'s frame 0, a picture per seed in
    :data:`SEEDS` to ``out/SPEC-SEED.npy`` after an untimed one; seconds and spp to ``out/times.json``."""
    from ..render.pipeline import FramePipeline
    from ..render.renderer import Renderer

    m = job.track.matrix[0]
    path = out / "times.json"
    times = json.loads(path.read_text()) if path.is_file() else {}
    for spec in specs:
        r = FramePipeline(Renderer(job.derive(spec_settings(spec))))
        r.picture(m, 0)
        entry = times.setdefault(spec, {"seconds": [], "spp": []})
        for seed in SEEDS:
            t0 = time.perf_counter()
            img = r.picture(m, seed)
            entry["seconds"].append(time.perf_counter() - t0)
            np.save(out / f"{spec.replace(':', '_')}-{seed}.npy", img)
            sm = r.renderer.spp_map
            entry["spp"].append(float(r.renderer.spp if sm is None else sm.mean()))
        del r
        gc.collect()
    path.write_text(json.dumps(times))


def rel_error(x: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> float:
    """:func:`.quality.relrmse` of ``x`` against ``ref`` over the pixels of ``mask`` (colour channels)."""
    return relrmse(np.asarray(x)[mask][:, :3], np.asarray(ref)[mask][:, :3])


def rows_of(who: str, out: Path, ref: np.ndarray, mask: np.ndarray) -> list[dict[str, Any]]:
    """Each spec's fastest seconds and mean error (and spp), from what :func:`render_cycles` or
    :func:`render_shakehead` wrote."""
    import OpenImageIO as oiio

    rows = []
    for spec, t in json.loads((out / "times.json").read_text()).items():
        seconds, spp = (t, None) if who == "cycles" else (t["seconds"], float(np.mean(t["spp"])))
        tag = spec.replace(":", "_")
        errs = [rel_error(oiio.ImageBuf(str(out / f"{tag}-{s}.exr")).get_pixels(oiio.FLOAT) if who == "cycles"
                          else np.load(out / f"{tag}-{s}.npy"), ref, mask) for s in SEEDS]
        if spp is None and spec.startswith("fixed"):
            spp = float(spec.split(":")[1])
        rows.append({"renderer": who, "family": f"{who} {spec.split(':')[0]}", "spec": spec,
                     "seconds": round(min(seconds), 4), "median_seconds": round(float(np.median(seconds)), 4),
                     "timed": len(seconds), "relrmse": round(float(np.mean(errs)), 5), "spp": spp})
    return rows


def compare(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """At five errors from Cycles' fixed :data:`CYCLES_RANGE` spp errors (geometric steps): each renderer's
    seconds at its best family there (the fastest of those whose measured errors span it, log-log between
    them; extrapolated only where none does), and Cycles' over shakehead's."""
    fixed = {int(r["spec"].split(":")[1]): r["relrmse"] for r in rows if r["family"] == "cycles fixed"}
    families: dict[str, list[tuple[float, float]]] = {}
    for r in rows:
        families.setdefault(r["family"], []).append((r["seconds"], r["relrmse"]))
    out = []
    for e in np.geomspace(fixed[CYCLES_RANGE[0]], fixed[CYCLES_RANGE[1]], 5):
        entry: dict[str, Any] = {"relrmse": round(float(e), 5)}
        sec = {}
        for who in ("cycles", "shakehead"):
            # the fastest family that reaches the error within what it measured; extrapolated only if none does
            cand = sorted(((extra, t), f) for f, pts in families.items() if f.startswith(who) and len(pts) > 1
                          for t, extra in [at_error(pts, float(e))])
            (extra, sec[who]), fam = cand[0]
            entry[who] = {"seconds": round(sec[who], 4), "family": fam, "extrapolated": extra}
        entry["speedup"] = round(sec["cycles"] / sec["shakehead"], 3)
        out.append(entry)
    return out


def bench_cycles(base, python: str, names: list[str], passes: int, ref_spp: int, work: Path, log=print
                 ) -> dict[str, Any]:
    """The figures of every matched scene in ``names`` (see the module doc), files under ``work``."""
    import OpenImageIO as oiio

    from ..job.plan import plan

    res: dict[str, Any] = {"scenes": {}, "size": SIZE, "passes": passes, "reference_spp": ref_spp}
    for name in names:
        job = plan(matched(base, name), ".", make_output=False)
        d = work / name
        for sub in ("cycles", "shakehead", "ref"):
            (d / sub).mkdir(parents=True, exist_ok=True)
        npz = dump(job, d / f"{name}.npz")
        log(f"shakehead.bench: {name}: the references ({ref_spp} spp each)")
        sref, _ = _reference(job, job.track.matrix[0], 0, ref_spp, log)
        ref_run = {"spec": f"fixed:{ref_spp}", "seeds": [0], "out": str(d / "ref"), "warm": False}
        render_cycles(python, npz, [ref_run], work)
        cref = oiio.ImageBuf(str(d / "ref" / f"fixed_{ref_spp}-0.exr")).get_pixels(oiio.FLOAT)
        mask = cref[..., 3] >= 0.999
        for k in range(passes):
            log(f"shakehead.bench: {name}: pass {k + 1} of {passes}")
            runs = [{"spec": s, "seeds": list(SEEDS), "out": str(d / "cycles")} for s in CYCLES_SPECS]
            render_cycles(python, npz, runs, work)
            render_shakehead(job, SHAKEHEAD_SPECS, d / "shakehead")
        rows = rows_of("cycles", d / "cycles", cref, mask) + rows_of("shakehead", d / "shakehead", sref, mask)
        res["scenes"][name] = {"rows": rows, "at_cycles_error": compare(rows), "covered": round(float(mask.mean()), 4),
                               "references_relrmse": round(rel_error(cref, sref, mask), 5)}
    return res


def format_cycles(res: dict[str, Any]) -> str:
    lines = []
    for name, s in res["scenes"].items():
        lines.append(f"{name}: {res['size'][0]}x{res['size'][1]}, {s['covered']:.0%} of the pixels the object's; "
                     f"the two references differ by relRMSE {s['references_relrmse']:.4f}")
        lines.append(f"  {'spec':<26}{'spp':>8}{'s/frame':>9}{'median':>8}{'relRMSE':>9}")
        for r in s["rows"]:
            spp = "" if r["spp"] is None else f"{r['spp']:.1f}"
            lines.append(f"  {r['renderer'] + ' ' + r['spec']:<26}{spp:>8}{r['seconds']:>9.3f}"
                         f"{r['median_seconds']:>8.3f}{r['relrmse']:>9.4f}")
        for e in s["at_cycles_error"]:
            c, h = e["cycles"], e["shakehead"]
            lines.append(f"  at relRMSE {e['relrmse']:.4f}: Cycles {c['seconds']:.3f} s ({c['family']}"
                         f"{', extrapolated' if c['extrapolated'] else ''}), shakehead {h['seconds']:.3f} s "
                         f"({h['family']}{', extrapolated' if h['extrapolated'] else ''}): {e['speedup']:.2f}x")
    return "\n".join(lines)
