import numpy as np
import pytest
import trimesh

from conftest import ROOT
from shakehead.errors import MeshError
from shakehead.mesh.head import make_head
from shakehead.mesh.load import load_mesh


@pytest.mark.parametrize("ext", ["obj", "ply", "stl", "glb", "off"])
def test_any_format_units_and_origin_is_normalized(tmp_path, ext):
    box = trimesh.creation.box(extents=[300.0, 100.0, 50.0])  # millimetres, far from the origin
    box.apply_translation([1000.0, -250.0, 42.0])
    path = tmp_path / f"m.{ext}"
    box.export(path)
    m = load_mesh(path)
    assert len(m.faces) == 12
    r = np.linalg.norm(m.vertices, axis=1)
    np.testing.assert_allclose(r.max(), 1.0, atol=1e-6)  # fits the unit sphere in every pose
    np.testing.assert_allclose((m.vertices.min(0) + m.vertices.max(0)) / 2, 0.0, atol=1e-6)
    np.testing.assert_allclose(m.center, [1000.0, -250.0, 42.0], atol=1e-4)
    assert m.vertices.dtype == np.float32 and m.faces.dtype == np.uint32


def test_orientation_is_baked_in(tmp_path):
    mesh = trimesh.Trimesh(vertices=[[0, 0, 0], [0, 2, 0], [1, 0, 0]], faces=[[0, 1, 2]])
    path = tmp_path / "t.ply"
    mesh.export(path)
    up = load_mesh(path).vertices
    flipped = load_mesh(path, orientation=np.array([np.pi, 0, 0])).vertices  # Rx(pi): y -> -y
    np.testing.assert_allclose(flipped[:, 1], -up[:, 1], atol=1e-6)


def test_head_has_about_5k_faces_and_unit_normals(tmp_path):
    head = make_head()
    assert 5000 <= len(head.faces) <= 5200
    head.export(tmp_path / "h.ply")
    m = load_mesh(tmp_path / "h.ply")
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)


def test_head_is_upright_facing_plus_z(tmp_path):
    m = make_head()
    v = np.asarray(m.vertices)
    nose = v[np.argmax(v[:, 2])]
    assert abs(nose[0]) < 0.01  # the nose is on the mid-line, at the front
    assert np.ptp(v[:, 1]) > np.ptp(v[:, 0])  # taller than wide


def _write(tmp_path, name, data: bytes):
    p = tmp_path / name
    p.write_bytes(data)
    return p


@pytest.mark.parametrize("name, data, pattern", [
    ("empty.obj", b"", "mesh file is empty"),
    ("garbage.ply", b"this is not a ply file at all\n" * 4, "cannot read mesh|no faces"),
    ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces|holds no triangle mesh"),
    ("nan.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "not finite"),
    ("m.xyz123", b"abc", "unknown mesh format"),
])
def test_bad_meshes(tmp_path, name, data, pattern):
    with pytest.raises(MeshError, match=pattern):
        load_mesh(_write(tmp_path, name, data))


def test_missing_mesh(tmp_path):
    with pytest.raises(MeshError, match="mesh file not found"):
        load_mesh(tmp_path / "none.obj")


def test_default_head_file_is_what_the_generator_makes():
    stored = trimesh.load(ROOT / "scenes" / "head.ply", process=False)
    made = make_head()
    np.testing.assert_array_equal(np.asarray(stored.faces), np.asarray(made.faces))
    np.testing.assert_allclose(np.asarray(stored.vertices), np.asarray(made.vertices), atol=1e-7)


def test_mesh_statistics_are_trimeshs_numbers(tmp_path):
    """The review page's numbers on known meshes, from trimesh's own properties and the shapes' geometry."""
    box = trimesh.creation.box(extents=(2.0, 1.0, 0.5))
    box.apply_translation((1.0, 2.0, 3.0))
    box.export(tmp_path / "box.ply")
    s = load_mesh(tmp_path / "box.ply").stats
    assert (s["faces"], s["vertices"], s["welded_vertices"], s["geometries"]) == (12, 8, 8, 1)
    np.testing.assert_allclose(s["bounds"], [[0.0, 1.5, 2.75], [2.0, 2.5, 3.25]])
    np.testing.assert_allclose(s["extent"], [2.0, 1.0, 0.5])
    assert s["area"] == pytest.approx(2 * (2 * 1 + 2 * 0.5 + 1 * 0.5))
    assert s["watertight"] and s["boundary_edges"] == s["non_manifold_edges"] == s["degenerate_faces"] == 0

    ico = trimesh.creation.icosphere(subdivisions=2, radius=1.5)
    open_ = trimesh.Trimesh(ico.vertices, ico.faces[:-2], process=False)  # two faces off: a hole of 4 edges
    open_.export(tmp_path / "open.ply")
    s = load_mesh(tmp_path / "open.ply").stats
    assert (s["faces"], s["vertices"]) == (len(ico.faces) - 2, len(ico.vertices)) == (318, 162)
    assert s["area"] == pytest.approx(open_.area) and s["area"] < 4 * np.pi * 1.5**2
    np.testing.assert_allclose(s["bounds"], open_.bounds)
    holes = len(trimesh.grouping.group_rows(open_.edges_sorted, require_count=1))
    assert holes in (4, 6)  # two faces removed: with or without a shared edge
    assert not s["watertight"] and s["boundary_edges"] == holes and s["non_manifold_edges"] == 0
