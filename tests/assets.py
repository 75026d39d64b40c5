"""Small test assets made on the fly: figures whose up and front are known, textured and coloured files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

AXES = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}


def figure(up: str = "+y", front: str = "+z") -> trimesh.Trimesh:
    """A standing figure: a body 2 tall, 1 wide, 0.5 deep, with a nose box on its front at the top.

    Built Y-up facing +Z, then turned so that its up is ``up`` and its front ``front``.
    """
    body = trimesh.creation.box(extents=[1.0, 2.0, 0.5])
    nose = trimesh.creation.box(extents=[0.3, 0.3, 0.4])
    nose.apply_translation([0.0, 0.6, 0.45])
    m = trimesh.util.concatenate([body, nose])
    u, f = np.array(AXES[up], float), np.array(AXES[front], float)
    r = np.eye(4)
    r[:3, :3] = np.stack([np.cross(u, f), u, f]).T  # columns: where x, y, z go
    m.apply_transform(r)
    return m


def write_figure(path: Path, up: str = "+y", front: str = "+z") -> Path:
    figure(up, front).export(path)
    return path


QUADRANTS = {"top-left": (230, 30, 30), "top-right": (30, 200, 30), "bottom-left": (30, 30, 230),
             "bottom-right": (230, 230, 230)}


def quadrant_image(size: int = 16):
    """A PIL image: red top-left, green top-right, blue bottom-left, white bottom-right (as displayed)."""
    from PIL import Image

    a = np.zeros((size, size, 3), dtype=np.uint8)
    h = size // 2
    a[:h, :h], a[:h, h:] = QUADRANTS["top-left"], QUADRANTS["top-right"]
    a[h:, :h], a[h:, h:] = QUADRANTS["bottom-left"], QUADRANTS["bottom-right"]
    return Image.fromarray(a)


def plane(material=None) -> trimesh.Trimesh:
    """A square facing +z (the camera), UVs the usual way: (0, 0) bottom-left, (1, 1) top-right."""
    m = trimesh.Trimesh(vertices=[[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], faces=[[0, 1, 2], [0, 2, 3]],
                        process=False)
    if material is not None:
        m.visual = trimesh.visual.TextureVisuals(uv=[[0, 0], [1, 0], [1, 1], [0, 1]], material=material)
    return m


def textured_plane_glb(path: Path) -> Path:
    from trimesh.visual.material import PBRMaterial

    plane(PBRMaterial(baseColorTexture=quadrant_image(), doubleSided=True, roughnessFactor=0.8,
                      metallicFactor=0.0)).export(path)
    return path


def textured_plane_obj(folder: Path) -> Path:
    """plane.obj + material.mtl + material_0.png in ``folder``."""
    from trimesh.visual.material import SimpleMaterial

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "plane.obj"
    plane(SimpleMaterial(image=quadrant_image(), diffuse=[255, 255, 255, 255])).export(path)
    return path


def two_tone_sphere(path: Path) -> Path:
    """A sphere with vertex colours: red on top (+y), blue below, a blend across the equator."""
    s = trimesh.creation.icosphere(subdivisions=3)
    t = np.clip(s.vertices[:, 1] * 2.0 + 0.5, 0.0, 1.0)[:, None]
    rgb = t * np.array([220, 20, 20]) + (1 - t) * np.array([20, 20, 220])
    rgba = np.column_stack([rgb, np.full(len(rgb), 255)]).astype(np.uint8)
    s.visual = trimesh.visual.ColorVisuals(s, vertex_colors=rgba)
    s.export(path)
    return path


def face_colored_box(path: Path) -> Path:
    """A cube: +x faces red, -x green, the rest grey (face colours)."""
    b = trimesh.creation.box()
    n = b.face_normals
    fc = np.tile([128, 128, 128, 255], (len(b.faces), 1))
    fc[n[:, 0] > 0.5], fc[n[:, 0] < -0.5] = [220, 20, 20, 255], [20, 220, 20, 255]
    b.visual = trimesh.visual.ColorVisuals(b, face_colors=fc.astype(np.uint8))
    b.export(path)
    return path


def two_boxes_glb(path: Path) -> Path:
    """A glTF scene: a red box on the left, a green one on the right (node transforms), one scaled."""
    from trimesh.visual.material import PBRMaterial

    sc = trimesh.Scene()
    for name, x, color, s in (("red", -1.5, [220, 20, 20, 255], 1.0), ("green", 1.5, [20, 220, 20, 255], 0.5)):
        b = trimesh.creation.box()
        b.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(baseColorFactor=color, name=name))
        t = np.diag([s, s, s, 1.0])
        t[0, 3] = x
        sc.add_geometry(b, node_name=name, geom_name=name, transform=t)
    sc.export(path)
    return path


def glowing_panel_glb(path: Path) -> Path:
    """A glTF scene: a grey box, and beside it on the left (-x) an emissive orange panel facing +z."""
    from trimesh.visual.material import PBRMaterial

    sc = trimesh.Scene()
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    box.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(baseColorFactor=[150, 150, 150, 255], name="grey"))
    sc.add_geometry(box, node_name="box", geom_name="box")
    panel = plane(PBRMaterial(baseColorFactor=[20, 20, 20, 255], emissiveFactor=[4.0, 1.5, 0.2], name="glow"))
    panel.apply_scale(0.4)
    t = np.eye(4)
    t[:3, 3] = [-1.2, 0.0, 0.5]
    sc.add_geometry(panel, node_name="panel", geom_name="panel", transform=t)
    sc.export(path)
    return path
