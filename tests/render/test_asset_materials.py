"""An asset's own look through the real Mitsuba: textures the right way round, vertex and face colours
right under rotation, several geometries with their node transforms, bad textures a warning."""

import numpy as np
import pytest

from assets import (
    face_colored_box,
    textured_plane_glb,
    textured_plane_obj,
    two_boxes_glb,
    two_tone_sphere,
    write_figure,
)
from conftest import ROOT, run_module
from shakehead.mesh.load import load_mesh


def render(path, matrix=None, size=48, **mesh):
    from conftest import job_of
    from shakehead.render.renderer import Renderer
    from shakehead.scene import parse_scene

    scene = parse_scene({"mesh": {"path": str(path), **mesh}, "render": {"size": [size, size], "spp": 16}})
    p = job_of(scene, out_dir=ROOT)
    m = p.track.matrix[0] if matrix is None else matrix
    return Renderer(p).render(m, 0), p.mesh


def dominant(img, rows, cols):
    """Which of r, g, b is strongest in img[rows, cols] (or 'white' when balanced and bright)."""
    c = img[rows, cols].reshape(-1, 3).mean(axis=0)
    if c.min() > 0.5 * c.max():
        return "white"
    return "rgb"[int(np.argmax(c))]


def quadrants(img):
    h = img.shape[0]
    a, b = slice(int(0.25 * h), int(0.4 * h)), slice(int(0.6 * h), int(0.75 * h))
    return {"top-left": dominant(img, a, a), "top-right": dominant(img, a, b),
            "bottom-left": dominant(img, b, a), "bottom-right": dominant(img, b, b)}


EXPECTED = {"top-left": "r", "top-right": "g", "bottom-left": "b", "bottom-right": "white"}


def test_gltf_texture_is_the_right_way_round(tmp_path):
    img, mesh = render(textured_plane_glb(tmp_path / "plane.glb"))
    assert len(mesh.parts) == 1 and mesh.parts[0].material.base_texture is not None
    assert quadrants(img) == EXPECTED


def test_obj_mtl_texture_is_the_right_way_round(tmp_path):
    img, mesh = render(textured_plane_obj(tmp_path / "obj"))
    assert quadrants(img) == EXPECTED


def _turn(yaw_deg, roll_deg=0.0, pitch_deg=0.0):
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xzy", [pitch_deg, roll_deg, yaw_deg], degrees=True).as_matrix()
    return m


def red_share(img, rows, cols):
    c = img[rows, cols].reshape(-1, 3).mean(axis=0)
    return c[0] / (c[0] + c[2])


def test_vertex_colours_stay_right_when_the_instance_turns(tmp_path):
    """Mitsuba 3.9 shades a vertex mesh_attribute inside a moved instance with wrong colours (on its
    side this sphere's top came out [1.0, 0.07, -0.24], negative blue); the colour atlas must not."""
    path = two_tone_sphere(tmp_path / "sphere.ply")
    still, mesh = render(path)
    assert mesh.parts[0].material.base_texture.linear is not None  # baked into a texture, not an attribute
    h = still.shape[0]
    top, bottom = slice(int(0.15 * h), int(0.3 * h)), slice(int(0.7 * h), int(0.85 * h))
    left, right, middle = top, bottom, slice(int(0.4 * h), int(0.6 * h))
    assert red_share(still, top, middle) > 0.85 and red_share(still, bottom, middle) < 0.15
    side, _ = render(path, matrix=_turn(0, roll_deg=90))  # on its side: red on the left, the blend on top
    assert side.min() >= 0.0
    assert red_share(side, middle, left) > 0.85 and red_share(side, middle, right) < 0.15
    assert 0.2 < red_share(side, top, middle) < 0.8
    flipped, _ = render(path, matrix=_turn(30, pitch_deg=180))  # upside down: blue on top
    assert red_share(flipped, top, middle) < 0.15 and red_share(flipped, bottom, middle) > 0.85
    turned, _ = render(path, matrix=_turn(90))  # about its axis of colour: looks the same
    np.testing.assert_allclose(turned.mean(axis=(0, 1)), still.mean(axis=(0, 1)), rtol=0.15)


def test_face_colours_under_rotation(tmp_path):
    path = face_colored_box(tmp_path / "box.ply")
    img, _ = render(path, matrix=_turn(60, 0))  # -x (green) turns towards the camera
    h = img.shape[0]
    assert dominant(img, slice(int(0.4 * h), int(0.6 * h)), slice(int(0.25 * h), int(0.45 * h))) == "g"
    img, _ = render(path, matrix=_turn(-60, 0))  # +x (red), now on the right
    assert dominant(img, slice(int(0.4 * h), int(0.6 * h)), slice(int(0.55 * h), int(0.75 * h))) == "r"


def test_several_geometries_keep_their_node_transforms_and_materials(tmp_path):
    img, mesh = render(two_boxes_glb(tmp_path / "boxes.glb"), size=64)
    assert mesh.geometries == 2 and len(mesh.parts) == 2 and len(mesh.materials) == 2
    xs = {p.material.name: p.vertices[:, 0].mean() for p in mesh.parts}
    assert xs["red"] < 0 < xs["green"]
    ext = {p.material.name: np.ptp(p.vertices[:, 0]) for p in mesh.parts}
    np.testing.assert_allclose(ext["green"] / ext["red"], 0.5, rtol=1e-5)  # the node's scale
    h = img.shape[0]
    assert dominant(img, slice(int(0.4 * h), int(0.6 * h)), slice(0, int(0.3 * h))) == "r"
    assert dominant(img, slice(int(0.45 * h), int(0.55 * h)), slice(int(0.8 * h), h)) == "g"


def test_no_material_no_parts_and_clay_drops_the_asset_look(tmp_path):
    head = load_mesh(ROOT / "scenes" / "head.ply", materials=True)
    assert head.parts == () and head.digest == load_mesh(ROOT / "scenes" / "head.ply").digest
    plane = textured_plane_glb(tmp_path / "plane.glb")
    assert load_mesh(plane, materials=False).parts == ()


def test_the_digest_holds_the_textures(tmp_path):
    a = load_mesh(textured_plane_obj(tmp_path / "obj"), materials=True).digest
    from PIL import Image

    png = next((tmp_path / "obj").glob("*.png"))
    Image.fromarray(np.asarray(Image.open(png))[::-1].copy()).save(png)  # same size, flipped
    assert load_mesh(tmp_path / "obj" / "plane.obj", materials=True).digest != a


@pytest.mark.parametrize("damage", ["missing", "garbage"])
def test_a_bad_texture_is_one_warning_and_the_scene_material(tmp_path, damage):
    obj = textured_plane_obj(tmp_path / "obj")
    png = next((tmp_path / "obj").glob("*.png"))
    if damage == "missing":
        png.unlink()
    else:
        png.write_bytes(b"\x89PNG\r\n\x1a\n not really")
    m = load_mesh(obj, materials=True)
    assert m.parts == () and len(m.warnings) == 1 and png.name in m.warnings[0]
    r = run_module("shakehead.render", "--mesh", str(obj), "--frames", "1", "--only", "0", "--size", "16x16",
                   "--spp", "1", "--no-progress", "--no-video", "--out", str(tmp_path / "o"))
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    lines = [x for x in r.stderr.splitlines() if "warning" in x]
    assert len(lines) == 1 and png.name in lines[0] and "scene's material" in lines[0]


def test_a_textured_figure_in_a_z_up_stl_has_no_material(tmp_path):
    m = load_mesh(write_figure(tmp_path / "f.stl", "+z", "-y"), materials=True)
    assert m.parts == () and m.upright.up == "+z"


def test_gltf_pbr_maps_alpha_mask_and_double_sided(tmp_path):
    """metallicRoughness, normal map, alpha MASK and double-sided survive the glTF round trip and become
    mask(twosided(normalmap(principled))); the masked-out half shows the backdrop."""
    from PIL import Image
    from trimesh.visual.material import PBRMaterial

    from assets import plane
    from shakehead.render import variant
    from shakehead.render.materials import asset_bsdf

    rgba = np.full((8, 8, 4), 200, dtype=np.uint8)
    rgba[:, :4, 3] = 0  # the left half is cut out
    mr = np.zeros((8, 8, 3), dtype=np.uint8)
    mr[..., 1], mr[..., 2] = 128, 255  # roughness 0.5, metallic 1
    normal = np.full((8, 8, 3), [128, 128, 255], dtype=np.uint8)
    mat = PBRMaterial(baseColorTexture=Image.fromarray(rgba), metallicRoughnessTexture=Image.fromarray(mr),
                      normalTexture=Image.fromarray(normal), alphaMode="MASK", alphaCutoff=0.5, doubleSided=True,
                      emissiveFactor=[0.5, 0.0, 0.0], metallicFactor=1.0, roughnessFactor=1.0)
    path = tmp_path / "pbr.glb"
    plane(mat).export(path)
    m = load_mesh(path, materials=True).parts[0].material
    assert (m.alpha_mode, m.double_sided) == ("MASK", True) and m.emits
    assert m.metallic_roughness_texture is not None and m.normal_texture is not None
    mi = variant.activate(variant.choose("auto"), 0)
    d = asset_bsdf(mi, m)
    assert [d["type"], d["bsdf"]["type"], d["bsdf"]["bsdf"]["type"], d["bsdf"]["bsdf"]["bsdf"]["type"]] == \
        ["mask", "twosided", "normalmap", "principled"]
    assert d["bsdf"]["bsdf"]["normalmap"]["raw"] and d["bsdf"]["bsdf"]["bsdf"]["metallic"]["raw"]
    img, _ = render(path)
    h = img.shape[0]
    back, kept = img[h // 2, int(0.3 * h)], img[h // 2, int(0.7 * h)]
    assert back.mean() < 0.1 < kept.mean()


def test_obj_kd_is_a_material_and_uvs_without_an_mtl_are_not(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 0.8 0.1 0.1\n")
    (tmp_path / "kd.obj").write_text("mtllib m.mtl\nusemtl red\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "vt.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    kd = load_mesh(tmp_path / "kd.obj", materials=True).parts[0].material
    assert kd.name == "red" and np.allclose(kd.base_color[:3], [0.8, 0.1, 0.1], atol=0.01)
    assert load_mesh(tmp_path / "vt.obj", materials=True).parts == ()  # trimesh's grey stand-in is no material


def test_an_emissive_part_glows_and_moves_with_the_object(tmp_path):
    """Mitsuba instances no emitters: the emissive panel is a world-space shape moved every frame."""
    from assets import glowing_panel_glb

    path = glowing_panel_glb(tmp_path / "glow.glb")
    still, mesh = render(path, size=64)
    assert any(m.emits for m in mesh.materials)
    rolled, _ = render(path, matrix=_turn(0, roll_deg=180), size=64)  # the panel goes from left to right

    def glow_column(img):
        orange = (img[..., 0] > 1.0) & (img[..., 0] > 2 * img[..., 2])
        assert orange.sum() > 5, "no glowing pixels"
        return np.flatnonzero(orange.any(axis=0)).mean()

    assert glow_column(still) < 20 and glow_column(rolled) > 44


@pytest.mark.parametrize("material", ["diffuse", "roughplastic"])
def test_the_scene_material_is_the_same_seen_from_behind(tmp_path, material):
    """An open sheet seen from its back (its faces wound away from the camera) shades as from its front, in
    the scene's material: Mitsuba's BSDFs are black from behind, and a scan or a ShapeNet chair (surfaces
    doubled with opposite windings) showed black patches. A closed mesh is never seen from behind and keeps
    the one-sided material, so the default head's frames are unchanged (the golden test)."""
    import trimesh

    from conftest import job_of
    from shakehead.render.renderer import Renderer
    from shakehead.scene import parse_scene

    v = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    seen = {}
    for side, faces in (("front", [[0, 1, 2], [0, 2, 3]]), ("back", [[0, 2, 1], [0, 3, 2]])):
        path = tmp_path / f"{side}.ply"
        trimesh.Trimesh(v, faces, process=False).export(path)
        scene = parse_scene({"mesh": {"path": str(path), "orientation": [0.0, 0.0, 0.0]},
                             "material": {"type": material, "color": [0.6, 0.6, 0.6]},
                             "render": {"size": [32, 32], "spp": 16}})
        img = Renderer(job_of(scene, out_dir=ROOT)).render(np.eye(4), 3)
        seen[side] = float(img[12:20, 12:20, :3].mean())
    assert seen["front"] > 0.1, seen  # the sheet faces the camera (+z) and the key light
    assert seen["back"] == pytest.approx(seen["front"], rel=0.05), seen
    from shakehead.mesh.load import closed
    from shakehead.render.mitsuba_scene import mesh_bsdf

    head = load_mesh(ROOT / "scenes" / "head.ply")
    assert head.is_closed and closed(head.faces) and not closed(np.array([[0, 1, 2], [0, 2, 3]]))
    assert mesh_bsdf(scene, head.is_closed)["type"] == material  # a closed mesh keeps the one-sided material
    sheet = job_of(scene, out_dir=ROOT)  # the back-facing sheet's job keys on the two-sided build, the head's not
    assert sheet.settings["two_sided"] == 1 and not job_of(parse_scene({})).settings.get("two_sided")
