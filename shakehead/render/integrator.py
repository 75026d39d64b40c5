"""``lights``: a path tracer that samples every light at each shading vertex.

Mitsuba's ``path`` integrator picks one emitter per vertex uniformly
(``Scene::sample_emitter``); with a key/fill/rim rig most of its noise is
that one choice. ``lights`` instead draws one direction from every emitter
at every vertex (next-event estimation over all K emitters, K shadow rays)
and combines each with BSDF sampling by the power heuristic. For a
BSDF-sampled ray that hits emitter j, the light strategy it competes with
is emitter j's own direct pdf, with no 1/K selection factor, since every
emitter is sampled. Otherwise it follows ``path`` exactly: the same
``max_depth`` (a vertex at depth d samples lights only if d + 1 <
``max_depth``), the same Russian roulette from ``rr_depth``, delta BSDF
lobes take no light samples. Unbiased: it converges to ``path``'s picture.
A look's soft boxes (large rectangles) add, at the camera ray's vertex, their diffuse light unshadowed in
closed form, a control variate whose samples are taken away again (:func:`_box_control`).

The loop is a Dr.Jit symbolic loop over the path's vertices, with the
emitters unrolled inside it (the emitter list is fixed when the scene
loads): one kernel per render, the same for every frame of a job.
"""

from __future__ import annotations

import math

import numpy as np

NAME = "lights"
#: light samples per emitter at a camera ray's hit on the shadow catcher (the shadow is a ratio of their means);
#: measured on the studio look at 160x160, 16 spp: 1 sample leaves the ground's relRMSE at 0.015, 4 at 0.008 for
#: 40% more time a frame; 2 is the middle. They lie in strips of the sample square (a stratified set): on the
#: product look's duck (256x192, frame 5, 4 seeds) the shadow S/U's RMS error against 1024 spp went from 0.0119
#: to 0.0103, the frame's relRMSE from 0.0184 to 0.0177 and FLIP67 from 0.0120 to 0.0117, in the same time
CATCHER_SAMPLES = 2
#: whether the catcher's samples of an emitter lie in strips (False: each over the whole square, as before)
CATCHER_STRIPS = True
#: light samples of a photographic map at every vertex (see the NEE loop): measured against 1 and 4 (256 px,
#: 16 and 32 spp, interleaved), 2 gave the least error x sqrt(time): relRMSE^2 x seconds 5.03 against 6.17 at 4 on
#: the head lit by the city map alone (bench --quality --scenes hdri), 7.44 against 8.21 on the duck under city
#: with its shadow catcher; FLIP^2 x seconds 0.325 against 0.424, and 1.72 against 1.95
ENV_SAMPLES = 2
#: the same, for a procedural map that keeps its soft boxes or its sun (one that follows the object): on the
#: studio look, 4 brought the object's relRMSE from 0.085 to 0.061 for 35% more time a frame (error x
#: sqrt(time) 0.022 against 0.025), when its boxes were in the map
LIGHTS_IN_MAP_SAMPLES = 4
#: light samples of a sky whose sun is a light of its own (the outdoor look) at every vertex
SKY_SAMPLES = 1
#: light samples of a photograph's sky whose sun is a light of its own, at every vertex: on the head under the
#: city map (bench --scenes hdri: 256x256, 16 spp, 8 seeds, no MIS compensation), 2 gave relRMSE^2 x seconds
#: 0.63, 3 gave 0.54 and 4 gave 0.55 (the whole map with its sun, 2 samples: 1.01)
PHOTO_SKY_SAMPLES = 3
#: light samples of each of a look's soft boxes (ids LOOK_BOX*) at the camera ray's vertex, one at later
#: vertices: measured on the studio look, 256x192, 16 spp, 2 take the milk truck's relRMSE from 0.0246 to
#: 0.0206 in the same time, the duck's from 0.0374 to 0.0341 in 15% more. A sun (LOOK_SUN) takes one: its
#: samples differ only in its penumbra (on the head under the city map, 2 cost 7% more time for no less error)
BOX_SAMPLES = 2
#: whether the soft boxes' light samples at the camera ray's vertex carry a control variate (False: plain, as
#: before): the diffuse part of their light unshadowed, rho / pi cos theta L over the box, is known in closed form
#: (Lambert's formula for a polygon, clipped to the surface's horizon); the vertex adds it and its samples
#: estimate only what differs from it (the shadows, the BSDF's departure from rho / pi), see _box_control
BOX_CONTROL = True
LOOK_LIGHT = "look_"
LOOK_BOX = "look_box"
#: extra BSDF samples at the camera ray's vertex that look only for a constant environment (found by BSDF samples
#: alone), where it is the scene's one light but for point and directional lights (:func:`sky_split`): each a
#: shadow ray, no path, and the path's own escape then weighs 1/(1 + SKY_SPLIT). On the point-light scene (256x256,
#: 16 spp, 12 seeds) 1 took relRMSE 0.0118 -> 0.0097 for 1.23x the time (relRMSE^2 x seconds 0.108 -> 0.089), 2
#: gave 0.086; under the rig (a dim backdrop beside three area lights) it bought nothing for 1.15x the time
SKY_SPLIT = 1
#: the channels the shadow catcher adds (its AOVs): its coverage, and the shadowed and unshadowed light samples'
#: means. Defined here, with nothing imported: the bench's clean process loads this file on its own.
CATCHER_CHANNELS = ("catcher.cov", "catcher.S.R", "catcher.S.G", "catcher.S.B", "catcher.U.R", "catcher.U.G",
                    "catcher.U.B")
#: with ``split_indirect`` (render.denoise = "indirect"): the part of the picture that the camera ray's vertex
#: gathered by its BSDF sample (every later vertex's light, and what the sample met of a light or the map, MIS
#: weighted), the rest being its light samples; the denoiser takes this part alone (see render/denoise.py)
#: and beside it the denoiser's guides at that vertex, its albedo and shading normal, from the picture's own samples
INDIRECT_CHANNELS = ("indirect.R", "indirect.G", "indirect.B", "guide.albedo.R", "guide.albedo.G", "guide.albedo.B",
                     "guide.N.X", "guide.N.Y", "guide.N.Z")
_REGISTERED: set[str] = set()
mi = dr = None  # set by register(): importing Mitsuba here would come before the variant's LLVM is chosen


def _mis(a, b):
    """Power-heuristic weight of strategy a against b (0 where undefined)."""
    a2, b2 = dr.square(a), dr.square(b)
    w = a2 / (a2 + b2)
    return dr.select(dr.isfinite(w), w, 0.0)


def sky_split(scene) -> int:
    """The camera ray's vertex's extra samples of a constant environment (:data:`SKY_SPLIT`) for ``scene`` (a
    :class:`shakehead.scene.model.Scene`), 0 for none: a constant light (or the ``flat`` look's environment) that
    is all of the scene's light but for point and directional lights (whose samples are exact), rendered by
    ``lights``. Where area lights or a map light the scene, the sky is not the noise."""
    env = scene.environment
    flat = env is not None and env.preset == "flat"
    constant = sum(x.type == "constant" for x in scene.lights) + int(flat)
    others = any(x.type not in ("constant", "point", "directional") for x in scene.lights)
    mapped = env is not None and not flat
    return SKY_SPLIT if scene.render.integrator == NAME and constant == 1 and not others and not mapped else 0


def _light_samples(emitter, env_samples: int, box_ids: set[str]) -> tuple[int, int]:
    """An emitter's light samples at a vertex: (at every vertex, at the camera ray's vertex). (0, 0) for an
    environment found by BSDF sampling alone: a constant one (infinite, not a delta, as a directional light is,
    not textured), or any map where ``env_samples`` is 0 (a smooth gradient)."""
    if emitter.is_environment():
        flat = not mi.has_flag(emitter.flags(), mi.EmitterFlags.SpatiallyVarying)
        return (0, 0) if flat or env_samples == 0 else (env_samples, env_samples)
    shape = emitter.get_shape()
    return (1, BOX_SAMPLES) if shape is not None and shape.id() in box_ids else (1, 1)


def _plan(scene, env_samples: int):
    """(a look's own lights, its soft boxes among them, every emitter's light samples, the emitters sampled
    with theirs).

    A look's own lights are its soft boxes and its sun (shapes with ids look_*; the camera sees the background
    there). A constant environment is found by BSDF sampling alone: cosine-weighted BSDF samples beat its
    uniform sphere samples, and it saves a shadow ray per vertex. An environment map (a look) is sampled several
    times a vertex: with one sample, which of its soft boxes or its sun the sample lands on is most of the
    noise, as picking one light of a rig is. A soft box takes BOX_SAMPLES light samples at the camera ray's
    vertex (the picture's direct light), a sun one. See :func:`_light_samples`."""
    boxes = [x for x in scene.shapes() if x.id().startswith(LOOK_LIGHT)]
    soft = [b for b in boxes if b.id().startswith(LOOK_BOX)]
    counts = [_light_samples(e, env_samples, {b.id() for b in soft}) for e in scene.emitters()]
    sampled = [(e, n, first) for e, (n, first) in zip(scene.emitters(), counts, strict=True) if n > 0]
    return boxes, soft, counts, sampled


def _controls(sampled, soft, known: dict) -> list:
    """Per sampled emitter (:func:`_plan`), its :func:`_rectangle` where it is a soft box whose samples at the
    camera ray's vertex carry a control variate (:data:`BOX_CONTROL`), None elsewhere. ``known`` holds each
    box's rectangle once read (by shape id): reading it evaluates the scene's arrays, six small kernels a
    render otherwise; a look's boxes never move (they are built only where the map is fixed to the camera)."""
    ids = {b.id() for b in soft} if BOX_CONTROL else set()
    shapes = [emitter.get_shape() for emitter, _, _ in sampled]
    for x in shapes:
        if x is not None and x.id() in ids and x.id() not in known:
            known[x.id()] = _rectangle(x)
    return [known[x.id()] if x is not None and x.id() in ids else None for x in shapes]


def _hits_any(si, shapes):
    """Whether the interaction ``si`` (or a preliminary one) is on one of ``shapes``."""
    on = mi.Bool(False)
    for shape in shapes:
        on |= si.shape == mi.ShapePtr(shape)
    return on


def _meets_sphere(p, d, radius: float):
    """Whether the ray p + t d (t > 0, d a unit vector) meets the sphere of ``radius`` about the origin;
    everywhere True for a radius of 0 (not known)."""
    if radius <= 0.0:
        return mi.Bool(True)
    r = dr.opaque(mi.Float, radius)  # not a literal: every asset's radius runs the same kernel
    b = dr.dot(p, d)
    c = dr.squared_norm(p) - r * r
    disc = b * b - c
    return (c <= 0.0) | ((disc >= 0.0) & (b < 0.0))


def _catcher_light(scene, sampler, si, bsdf, on_catcher, counts, boxes, reach: float):
    """The shadow catcher's light at the camera ray's hit ``si``: (U, S), the sums of its unshadowed and
    shadowed light samples of every emitter."""
    ctx = mi.BSDFContext()
    S = mi.Spectrum(0.0)
    U = mi.Spectrum(0.0)
    # plain light sampling (the ratio needs no MIS), several samples: its noise is a fraction's. Sample j of an
    # emitter draws from strip j of its sample square, so that the CATCHER_SAMPLES are a stratified set (as the
    # vertices' light samples are, see _light_samples_at)
    for j in range(CATCHER_SAMPLES):
        for emitter, (n, _) in zip(scene.emitters(), counts, strict=True):
            sq = sampler.next_2d(on_catcher)
            if dr.hint(CATCHER_STRIPS and CATCHER_SAMPLES > 1, mode="scalar"):
                sq = mi.Point2f(dr.minimum((sq.x + j) / CATCHER_SAMPLES, 0.99999994), sq.y)  # below 1: the warps'
            if n == 0:
                # an environment found by BSDF samples in the loop: cosine samples here (they beat its
                # own, and cost a lookup, not a warp); the ground is diffuse, so these weigh its albedo
                wo = mi.warp.square_to_cosine_hemisphere(sq)
                d = si.to_world(wo)
                seen = dr.zeros(mi.SurfaceInteraction3f)
                seen.wi = -d
                pdf = mi.warp.square_to_cosine_hemisphere_pdf(wo)
                u = bsdf.eval(ctx, si, wo, on_catcher) * emitter.eval(seen, on_catcher) / pdf
                lit = on_catcher & (pdf > 0.0) & (dr.max(u) > 0.0)
            else:
                d_s, em_w = emitter.sample_direction(si, sq, on_catcher)
                d = d_s.d
                u = bsdf.eval(ctx, si, si.to_local(d), on_catcher) * em_w
                lit = on_catcher & (d_s.pdf != 0.0) & (dr.max(u) > 0.0)
            U = dr.select(lit, U + u, U)
            # only the object shadows the catcher: a sample whose ray misses its sphere needs no ray
            near = lit & _meets_sphere(si.p, d, reach)
            if emitter.is_environment() and not mi.has_flag(emitter.flags(), mi.EmitterFlags.Delta):
                hit = scene.ray_intersect_preliminary(si.spawn_ray(d), active=near)
                if len(boxes) > 0:
                    # the map behind a soft box is the box's light (its radiance holds it): a sample
                    # that meets a box counts in neither mean; one that meets anything else is shadowed
                    U = dr.select(near & hit.is_valid() & _hits_any(hit, boxes), U - u, U)
                lit &= ~hit.is_valid()
            else:
                lit &= ~scene.ray_test(si.spawn_ray_to(d_s.p), near)
            S = dr.select(lit, S + u, S)
    return U, S


def _rectangle(shape) -> tuple[list[list[float]], list[float], list[float]]:
    """A look's soft box (a rectangle area light): its four corners in world space, in order around it, the
    side it lights (its to_world's +z: its columns are orthogonal) and its emitter's radiance (RGB), as Python
    floats (the kernel's constants)."""
    m = np.asarray(mi.traverse(shape)["to_world"].matrix, np.float64).reshape(4, 4)
    corners = [(m[:3, :3] @ np.array([x, y, 0.0]) + m[:3, 3]).tolist() for x, y in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    radiance = np.asarray(mi.traverse(shape.emitter())["radiance.value"], np.float64).ravel().tolist()
    return corners, m[:3, 2].tolist(), radiance


def _edge(a, b, n):
    """An edge's share of a polygon's projected solid angle (Lambert's formula): the angle between ``a`` and ``b``
    (vectors from the surface point to the edge's ends) times n . (a x b) / |a x b|; 0 for a degenerate edge."""
    a, b = dr.normalize(a), dr.normalize(b)
    c = dr.cross(a, b)
    s = dr.norm(c)
    return dr.select(s > 1e-12, dr.atan2(s, dr.dot(a, b)) * dr.dot(n, c) / s, 0.0)


def projected_solid_angle(p, n, corners):
    """The integral of max(0, n . w) over the directions w from the points ``p`` to the convex polygon of
    ``corners`` (world-space points, in order around it): the polygon clipped to each point's horizon (the
    plane through p normal to ``n``), then Lambert's formula, half the sum of its edges' :func:`_edge`."""
    v = [mi.Vector3f(*c) - p for c in corners]
    h = [dr.dot(n, x) for x in v]
    total = mi.Float(0.0)
    leave, enter = mi.Vector3f(0.0), mi.Vector3f(0.0)  # where the polygon's boundary crosses the horizon
    clipped = mi.Bool(False)
    for i in range(len(v)):
        a, b, ha, hb = v[i], v[(i + 1) % len(v)], h[i], h[(i + 1) % len(v)]
        up_a, up_b = ha > 0.0, hb > 0.0
        q = a + (b - a) * (ha / (ha - hb))  # the crossing, where the two ends are on either side
        total += dr.select(up_a | up_b, _edge(dr.select(up_a, a, q), dr.select(up_b, b, q), n), 0.0)
        leave = dr.select(up_a & ~up_b, q, leave)
        enter = dr.select(~up_a & up_b, q, enter)
        clipped |= up_a != up_b
    total += dr.select(clipped, _edge(leave, enter, n), 0.0)  # the clipped polygon's edge along the horizon
    return 0.5 * dr.abs(total)


def _light_samples_at(scene, sampler, si, bsdf, beta, emitter, m, on, L, ks, control=None):
    """L with light samples ``ks`` (their indices among the vertex's m) of ``emitter`` at the vertex ``si``
    added where ``on`` (each weighing 1/m, MIS against BSDF sampling as m times its pdf); a shadow ray only
    where a sample carries light. Sample j of m draws from strip j of the light's sample square, so that the m
    are a stratified set (each is still uniform over the square): on the head under the city map's sky (3
    samples) relRMSE 0.0483 -> 0.0449 in the same time.

    ``control``: (c, where) for a soft box's control variate (:func:`_box_control`): each sample also takes away
    c max(0, cos theta) L / (m pdf), the control's own estimate, where ``where`` (the camera ray's vertex)."""
    ctx = mi.BSDFContext()
    for j in ks:
        u = sampler.next_2d(on)
        if dr.hint(not (isinstance(m, int) and m == 1), mode="scalar"):
            u = mi.Point2f(dr.minimum((u.x + j) / m, 0.99999994), u.y)  # below 1: the warps' domain
        d_s, em_w = emitter.sample_direction(si, u, on)
        wo = si.to_local(d_s.d)
        bsdf_val, bsdf_pdf = bsdf.eval_pdf(ctx, si, wo, on)
        contrib = beta * dr.select(d_s.delta, 1.0, _mis(m * d_s.pdf, bsdf_pdf)) * bsdf_val * em_w / m
        if control is not None:  # em_w is L / pdf: the control's sample, g / pdf, whatever the sample's light
            c, where = control
            g = c * dr.maximum(mi.Frame3f.cos_theta(wo), 0.0) * em_w / m
            L = dr.select(on & where & (d_s.pdf != 0.0), L - g, L)
        vis = on & (d_s.pdf != 0.0) & (dr.max(contrib) > 0.0)  # not behind the surface, not off the light
        vis &= ~scene.ray_test(si.spawn_ray_to(d_s.p), vis)
        L = dr.select(vis, L + contrib, L)
    return L


def _box_control(si, c, box):
    """A soft box's control variate's integral at ``si``: c L times the box's projected solid angle (see
    :func:`projected_solid_angle`), where ``si`` is in front of the box (it sends no light behind itself), 0
    elsewhere. With c the surface's diffuse albedo / pi, the control is the box's diffuse light unshadowed;
    the light samples estimate only the rest (their MIS-weighted light less the control, see
    :func:`_light_samples_at`), and where nothing shadows the surface and the BSDF is near Lambert's that
    rest is small: the estimate stays unbiased whatever the BSDF is, as E[g / pdf] is the integral."""
    corners, normal, radiance = box
    front = dr.dot(si.p - mi.Vector3f(*corners[0]), mi.Vector3f(*normal)) > 0.0
    area = projected_solid_angle(si.p, si.sh_frame.n, corners)
    return dr.select(front, c * mi.Color3f(*radiance) * area, 0.0)


def _split_envs(scene, counts, k: int):
    """The constant environment (not a map) found by BSDF samples alone, in a list, where the scene builder
    asked for ``k`` > 0 extra samples of it (:func:`sky_split`); [] otherwise."""
    if k == 0:
        return []
    return [e for e, (n, _) in zip(scene.emitters(), counts, strict=True)
            if n == 0 and e.is_environment() and not mi.has_flag(e.flags(), mi.EmitterFlags.SpatiallyVarying)]


def _split_env(scene, sampler, si, bsdf, beta, env, k: int, on, L):
    """L with ``k`` more BSDF samples at ``si`` that look for the constant environment ``env`` alone (a shadow
    ray each: where it meets nothing the environment is seen), each weighing 1/(1 + k)."""
    ctx = mi.BSDFContext()
    for _ in range(k):
        bs, w = bsdf.sample(ctx, si, sampler.next_1d(on), sampler.next_2d(on), on)
        d = si.to_world(bs.wo)
        seen = on & (dr.max(w) > 0.0)
        seen &= ~scene.ray_test(si.spawn_ray(d), seen)
        sky = dr.zeros(mi.SurfaceInteraction3f)
        sky.wi = -d
        L = dr.select(seen, L + beta * w * env.eval(sky, seen) / (1 + k), L)
    return L


def _sample(self, scene, sampler, ray, medium=None, active=True):
    """One path per lane: (radiance, valid, no AOVs). Wrapped in ``dr.syntax`` by :func:`register`."""
    ctx = mi.BSDFContext()
    boxes, soft, counts, sampled = _plan(scene, self.env_samples)  # soft: the boxes (BOX_SAMPLES), not a sun
    controls = _controls(sampled, soft, self.rectangles)  # per sampled emitter: a soft box's rectangle, or None
    env_by_bsdf_only = any(c[0] == 0 for c in counts)
    split = _split_envs(scene, counts, self.sky_split)  # the constant sky split at the camera ray's vertex
    split_taken = mi.Bool(False)
    env_sampled = any(c[0].is_environment() for c in sampled)
    ray = mi.Ray3f(ray)
    depth = mi.UInt32(0)
    L = mi.Spectrum(0.0)
    beta = mi.Spectrum(1.0)
    eta = mi.Float(1.0)
    active = mi.Bool(active)
    prev_si = dr.zeros(mi.SurfaceInteraction3f)
    prev_pdf = mi.Float(1.0)
    prev_delta = mi.Bool(True)
    valid = mi.Bool(False)
    # the shadow catcher (the ground, id "ground"), seen by the camera: its light samples from every emitter,
    # unshadowed (U) and shadowed (S); the pixel's shadow is mean(S) / mean(U), composited afterwards
    catcher = [x for x in scene.shapes() if x.id() == "ground"] if self.shadow_catcher else []
    on_catcher = mi.Bool(False)
    S = mi.Spectrum(0.0)
    U = mi.Spectrum(0.0)
    Lind = mi.Spectrum(0.0)  # split_indirect: what the camera ray's vertex gathered by its BSDF sample
    albedo = mi.Color3f(0.0)  # ... and its albedo and shading normal, the denoiser's guides
    normal = mi.Vector3f(0.0)
    if dr.hint(len(catcher) > 0, mode="scalar"):  # before the loop: in it, every vertex would pay for it
        si0 = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=True)  # the loop's first hit too
        on_catcher = active & si0.is_valid() & (si0.shape == mi.ShapePtr(catcher[0]))
        bsdf0 = si0.bsdf(ray)
        if on_catcher:  # a symbolic branch: a packet of lanes none of which sees the catcher skips its work
            U, S = _catcher_light(scene, sampler, si0, bsdf0, on_catcher, counts, boxes, self.object_reach)
        valid = mi.Bool(on_catcher)  # the camera saw something there (alpha); the catcher is not shaded
        active &= ~on_catcher
        if dr.hint(self.split_indirect, mode="scalar"):  # the denoiser's guides see the ground, as the aux pass did
            albedo = dr.select(on_catcher, bsdf0.eval_diffuse_reflectance(si0, on_catcher), albedo)
            normal = dr.select(on_catcher, si0.sh_frame.n, normal)

    while dr.hint(active, max_iterations=self.max_depth, label="shakehead lights"):
        if dr.hint(len(catcher) > 0, mode="scalar"):  # the camera ray's hit is known (si0): traced once
            si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=False, active=active & (depth > 0))
            si = dr.select(depth == 0, si0, si)
        else:
            si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=depth == 0)
        on_box = _hits_any(si, boxes)  # a look's own light (False where there are none)

        # emission reached by BSDF sampling (or the camera ray), MIS against that emitter's own pdf
        ds = mi.DirectionSample3f(scene, si=si, ref=prev_si)
        em_pdf = ds.emitter.pdf_direction(prev_si, ds, active & ~prev_delta)
        if env_sampled:  # a miss finds the map, whose light strategy took env_samples samples
            em_pdf = dr.select(si.is_valid(), em_pdf, em_pdf * self.env_samples)
        if dr.hint(len(soft) > 0 and BOX_SAMPLES > 1, mode="scalar"):  # a box seen from the first vertex
            em_pdf = dr.select(_hits_any(si, soft) & (depth == 1), em_pdf * BOX_SAMPLES, em_pdf)
        w_bsdf = dr.select(prev_delta, 1.0, _mis(prev_pdf, em_pdf))
        if env_by_bsdf_only:
            w_bsdf = dr.select(si.is_valid(), w_bsdf, 1.0)
            if dr.hint(len(split) > 0, mode="scalar"):  # the camera ray's vertex took sky_split more of these
                w_bsdf = dr.select(~si.is_valid() & split_taken & (depth == 1), 1.0 / (1 + self.sky_split), w_bsdf)
        emitted = beta * w_bsdf * ds.emitter.eval(si, active)
        if self.hide_emitters:  # render.alpha: what the camera sees directly of a light is left out
            emitted = dr.select(depth == 0, 0.0, emitted)
        L = L + emitted
        if dr.hint(self.split_indirect, mode="scalar"):
            Lind = dr.select(depth >= 1, Lind + emitted, Lind)
        # the camera ray hit a surface (alpha); one that meets a soft box missed the object
        valid = dr.select(depth == 0, si.is_valid() & ~on_box, valid)

        active_next = (depth + 1 < self.max_depth) & si.is_valid()
        bsdf = si.bsdf(ray)
        if dr.hint(self.split_indirect, mode="scalar"):
            seen = (depth == 0) & si.is_valid() & ~on_box
            albedo = dr.select(seen, bsdf.eval_diffuse_reflectance(si, seen), albedo)
            normal = dr.select(seen, si.sh_frame.n, normal)

        # next-event estimation: one sample from every emitter (unrolled: the list is fixed at load)
        smooth = active_next & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
        L_before = L
        if smooth:  # a symbolic branch: a packet of lanes that all missed (the backdrop) skips the samples' work
            if dr.hint(any(box is not None for box in controls), mode="scalar"):  # the soft boxes' control
                if dr.hint(self.split_indirect, mode="scalar"):  # the guide's albedo, the camera ray's vertex's
                    c = albedo / math.pi
                else:
                    c = bsdf.eval_diffuse_reflectance(si, smooth & (depth == 0)) / math.pi
            for (emitter, n, first), box in zip(sampled, controls, strict=True):
                # n samples (first at the camera ray's vertex): each weighs 1/n, and competes with BSDF
                # sampling as n times its pdf
                m = dr.select(depth == 0, mi.Float(first), mi.Float(n)) if first > n else n
                control = None if box is None else (c, depth == 0)
                L = _light_samples_at(scene, sampler, si, bsdf, beta, emitter, m, smooth, L, range(n), control)
                if dr.hint(first > n, mode="scalar"):
                    if depth == 0:  # a symbolic branch: the later vertices skip these samples' work
                        L = _light_samples_at(scene, sampler, si, bsdf, beta, emitter, m, smooth, L,
                                              range(n, first), control)
                        if dr.hint(box is not None, mode="scalar"):
                            L = dr.select(smooth, L + _box_control(si, c, box), L)
                elif dr.hint(box is not None, mode="scalar"):
                    L = dr.select(smooth & (depth == 0), L + _box_control(si, c, box), L)
            if dr.hint(len(split) > 0, mode="scalar"):
                if depth == 0:  # a symbolic branch, as above
                    if dr.hint(self.split_indirect, mode="scalar"):  # BSDF samples: the indirect part's
                        Lind = Lind - L
                    L = _split_env(scene, sampler, si, bsdf, beta, split[0], self.sky_split, smooth, L)
                    if dr.hint(self.split_indirect, mode="scalar"):
                        Lind = Lind + L
                    split_taken = mi.Bool(smooth)
        if dr.hint(self.split_indirect, mode="scalar"):
            Lind = dr.select(depth >= 1, Lind + (L - L_before), Lind)

        if active_next:  # a symbolic branch: what missed (or ends here) skips sampling its next direction
            # BSDF sampling: the path's next direction
            bs, bsdf_w = bsdf.sample(ctx, si, sampler.next_1d(active_next), sampler.next_2d(active_next), active_next)
            beta *= bsdf_w
            eta *= bs.eta
            prev_si = dr.detach(si, True)
            prev_pdf = bs.pdf
            prev_delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
            ray = si.spawn_ray(si.to_world(bs.wo))

            # Russian roulette, as in ``path``
            q = dr.minimum(dr.max(beta) * dr.square(eta), 0.95)
            rr = active_next & (depth + 1 >= self.rr_depth)
            survive = sampler.next_1d(rr) < q
            beta = dr.select(rr, beta * dr.rcp(q), beta)
            active_next &= ~rr | survive
            active_next &= dr.max(beta) != 0.0
        depth += 1
        active = active_next
    aovs = [dr.select(on_catcher, 1.0, 0.0), S[0], S[1], S[2], U[0], U[1], U[2]] if catcher else []
    if dr.hint(self.split_indirect, mode="scalar"):
        aovs += [Lind[0], Lind[1], Lind[2], albedo[0], albedo[1], albedo[2], normal[0], normal[1], normal[2]]
    return L, valid, aovs


def register(mitsuba) -> None:
    """Register ``lights`` as a Mitsuba integrator plugin for the active variant (idempotent)."""
    global mi, dr
    if mitsuba.variant() in _REGISTERED:
        return
    import drjit

    mi, dr = mitsuba, drjit
    traced = dr.syntax(_sample)

    class AllLights(mi.SamplingIntegrator):
        def __init__(self, props):
            super().__init__(props)
            depth = int(props.get("max_depth", 4))
            self.max_depth = depth if depth >= 0 else 2**31 - 1
            self.rr_depth = int(props.get("rr_depth", 5))
            self.hide_emitters = bool(props.get("hide_emitters", False))
            self.shadow_catcher = bool(props.get("shadow_catcher", False))
            self.env_samples = int(props.get("env_samples", ENV_SAMPLES))
            self.sky_split = int(props.get("sky_split", 0))  # see sky_split(): the scene builder's choice
            # the radius about the origin that the object never leaves (0: not known): what can shadow the catcher
            self.object_reach = float(props.get("object_reach", 0.0))
            self.split_indirect = bool(props.get("split_indirect", False))
            self.rectangles = {}  # the soft boxes' rectangles, by shape id, once read (see _controls)

        def aov_names(self):
            return (list(CATCHER_CHANNELS) if self.shadow_catcher else []) + \
                (list(INDIRECT_CHANNELS) if self.split_indirect else [])

        def to_string(self):
            return f"AllLights[max_depth={self.max_depth}, rr_depth={self.rr_depth}]"

        def sample(self, scene, sampler, ray, medium=None, active=True):
            return traced(self, scene, sampler, ray, medium, active)

    mi.register_integrator(NAME, lambda props: AllLights(props))
    _REGISTERED.add(mi.variant())


def warm_up(mi, mi_scene) -> None:
    """Trace and run one 1-spp render, discarded: the first trace of a Python integrator orders the
    kernel's constants differently from every later one (a second compile at frame 1); after this one,
    frame 0 compiles the kernel that every later frame finds in the cache."""
    mi.render(mi_scene, spp=1, seed=0)
