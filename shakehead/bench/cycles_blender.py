"""The Blender side of ``python -m shakehead.bench --cycles PYTHON`` (see :mod:`.cycles`).

Run by a Python that has Blender's ``bpy`` module (PyPI ``bpy``, the wheel of Blender 5.0.1)::

    PYTHON cycles_blender.py JOB.json

JOB.json names the dumped scene (``npz``, in Blender's frame: the mesh in
world space, the camera's matrix_world, the field of view and size; the map
or the point light)
and the renders to make: ``[{"spec": "fixed:32" | "adaptive:512:0.02",
"seeds": [1, 2, 3], "out": DIR, "warm": true}]``. Each is rendered by Cycles
on the CPU with 2 threads, without denoising, at one indirect bounce, with
a box pixel filter and a transparent film (persistent data on, so that a
render after the first is a frame of an animation: the BVH and the world's
importance map are kept); an untimed render first (``warm``), then one
timed render per seed, written to ``DIR/SPEC-SEED.exr``. The seconds are
written to ``DIR/times.json``. Nothing here imports shakehead.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import bpy  # Blender's, in the interpreter that runs this file
import mathutils
import numpy as np


def build(d) -> None:
    """The scene of the dump ``d`` in an empty Blender file."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    me = bpy.data.meshes.new("object")
    me.from_pydata(d["v"].tolist(), [], d["f"].tolist())
    me.update()
    me.shade_smooth()
    me.normals_split_custom_set_from_vertices(d["n"].tolist())
    ob = bpy.data.objects.new("object", me)
    sc.collection.objects.link(ob)
    mat = bpy.data.materials.new("diffuse")
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    a = float(d["albedo"])
    bsdf.inputs["Color"].default_value = (a, a, a, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0
    nt.links.new(bsdf.outputs[0], nt.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    me.materials.append(mat)

    cam = bpy.data.cameras.new("camera")
    cam.sensor_fit = "HORIZONTAL"
    cam.angle = math.radians(float(d["fov"]))
    cam.clip_start, cam.clip_end = 0.01, 1000.0
    co = bpy.data.objects.new("camera", cam)
    sc.collection.objects.link(co)
    co.matrix_world = mathutils.Matrix(d["cam"].tolist())
    sc.camera = co

    world = bpy.data.worlds.new("world")
    sc.world = world
    world.use_nodes = True
    wn = world.node_tree
    wn.nodes.clear()
    bg = wn.nodes.new("ShaderNodeBackground")
    wn.links.new(bg.outputs[0], wn.nodes.new("ShaderNodeOutputWorld").inputs["Surface"])
    bg.inputs["Strength"].default_value = float(d["env_scale"])
    if str(d["env"]):
        tex = wn.nodes.new("ShaderNodeTexEnvironment")
        tex.image = bpy.data.images.load(str(d["env"]))
        tex.image.colorspace_settings.name = "Linear Rec.709"
        tex.interpolation = "Closest"  # the function Cycles' importance map is built from (Linear leaves fireflies)
        wn.links.new(tex.outputs["Color"], bg.inputs["Color"])
        world.cycles.sampling_method = "MANUAL"
        world.cycles.sample_map_resolution = max(tex.image.size)
    else:
        bg.inputs["Color"].default_value = (*[float(x) for x in d["env_color"]], 1.0)
    if d["point"].size:
        light = bpy.data.lights.new("point", "POINT")
        light.energy = 4.0 * math.pi ** 2 * float(d["point_intensity"])  # Blender's P W: intensity P / (4 pi^2)
        light.shadow_soft_size = 0.0
        lo = bpy.data.objects.new("point", light)
        lo.location = tuple(float(x) for x in d["point"])
        sc.collection.objects.link(lo)

    sc.render.engine = "CYCLES"
    cy = sc.cycles
    cy.device = "CPU"
    cy.use_denoising = False
    cy.max_bounces = cy.diffuse_bounces = cy.glossy_bounces = cy.transmission_bounces = 1
    cy.volume_bounces = cy.transparent_max_bounces = 0
    cy.sample_clamp_direct = cy.sample_clamp_indirect = 0.0
    cy.caustics_reflective = cy.caustics_refractive = False
    cy.pixel_filter_type = "BOX"
    cy.filter_width = 1.0
    sc.render.film_transparent = True
    sc.render.resolution_x, sc.render.resolution_y = (int(x) for x in d["size"])
    sc.render.resolution_percentage = 100
    sc.render.threads_mode = "FIXED"
    sc.render.threads = int(d["threads"])
    sc.render.use_persistent_data = True
    sc.view_settings.view_transform = "Standard"
    sc.render.image_settings.file_format = "OPEN_EXR"
    sc.render.image_settings.color_depth = "32"
    sc.render.image_settings.color_mode = "RGBA"


def render(runs: list[dict]) -> None:
    sc = bpy.context.scene
    cy = sc.cycles
    for run in runs:
        kind, *rest = run["spec"].split(":")
        cy.samples = int(rest[0])
        cy.use_adaptive_sampling = kind == "adaptive"
        if kind == "adaptive":
            cy.adaptive_threshold = float(rest[1])
            cy.adaptive_min_samples = 0  # Cycles' automatic minimum
        os.makedirs(run["out"], exist_ok=True)
        if run.get("warm", True):
            cy.seed = 0
            sc.render.filepath = os.path.join(run["out"], "warm.exr")
            bpy.ops.render.render(write_still=True)
        times = []
        for seed in run["seeds"]:
            cy.seed = int(seed)
            sc.render.filepath = os.path.join(run["out"], f"{run['spec'].replace(':', '_')}-{seed}.exr")
            t0 = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            times.append(time.perf_counter() - t0)
        path = os.path.join(run["out"], "times.json")
        old = json.load(open(path)) if os.path.isfile(path) else {}
        old.setdefault(run["spec"], []).extend(times)
        with open(path, "w") as f:
            json.dump(old, f)


if __name__ == "__main__":
    job = json.load(open(sys.argv[1]))
    build(np.load(job["scene"]))
    render(job["runs"])
