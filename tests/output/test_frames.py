import numpy as np
import pytest

from shakehead.files import atomic_path
from shakehead.output import frames
from shakehead.output.video import VideoWriter, count_frames


def test_exr_roundtrip_with_header(tmp_path):
    rgb = np.random.default_rng(0).uniform(0, 4, size=(5, 7, 3)).astype(np.float32)
    m = np.arange(16.0).reshape(4, 4)
    frames.write_exr(tmp_path / "0001.exr", rgb, {"frame": 1, "time": 1 / 30, "euler": [1.0, 2.0, 3.0],
                                                    "matrix": m, "seed": 3_000_000_000, "variant": "llvm_ad_rgb"})
    back, attrs = frames.read_exr(tmp_path / "0001.exr")
    np.testing.assert_array_equal(back, rgb)  # lossless float
    assert attrs["frame"] == 1 and attrs["seed"] == 3_000_000_000 and attrs["variant"] == "llvm_ad_rgb"
    np.testing.assert_allclose(attrs["time"], 1 / 30)
    np.testing.assert_allclose(attrs["euler"], [1, 2, 3])
    np.testing.assert_allclose(np.reshape(attrs["matrix"], (4, 4)), m)
    assert [p.name for p in tmp_path.iterdir()] == ["0001.exr"]  # no temporary left


def test_srgb_transfer():
    lin = np.array([[[0.0, 0.0031308, 1.0], [0.5, 2.0, -1.0]]], dtype=np.float32)
    s = frames.to_srgb8(lin)
    assert s.dtype == np.uint8
    assert s[0, 0].tolist() == [0, 10, 255] and s[0, 1].tolist() == [188, 255, 0]


def test_png_is_8bit_srgb(tmp_path):
    import OpenImageIO as oiio

    img = np.full((3, 5, 3), 128, dtype=np.uint8)
    frames.write_png(tmp_path / "a.png", img)
    buf = oiio.ImageBuf(str(tmp_path / "a.png"))
    assert buf.spec().format == oiio.UINT8 and buf.spec().width == 5
    np.testing.assert_array_equal(buf.get_pixels(oiio.UINT8), img)


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_path(tmp_path / "x.exr") as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("crash")
    assert list(tmp_path.iterdir()) == []


def test_frame_digits_and_stems():
    from shakehead.ranges import frame_digits, frame_stem, stem_index

    assert frame_digits(320) == 4 and frame_digits(10000) == 4 and frame_digits(10001) == 5
    assert frame_stem(7, 4) == "0007" and stem_index("0007.exr") == 7 and stem_index("12345.png") == 12345
    assert stem_index(".0007.exr.partial-x") is None and stem_index("007.exr") is None


@pytest.mark.parametrize("w, h", [(32, 24), (33, 25)])
def test_video_decodes_with_every_frame(tmp_path, w, h):
    path = tmp_path / "v.mp4"
    with VideoWriter(path, w, h, fps=30, crf=18) as v:
        for i in range(12):
            v.write(np.full((h, w, 3), i * 20, dtype=np.uint8))
    n, vw, vh, pix, fps = count_frames(path)
    assert (n, vw, vh, pix) == (12, w + w % 2, h + h % 2, "yuv420p") and fps == 30
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]


@pytest.mark.parametrize("preset, subme", [("veryfast", b"subme=2"), ("medium", b"subme=7")])
def test_video_preset_reaches_the_encoder(tmp_path, preset, subme):
    """x264 writes its settings into the stream; each preset has its own subpixel-search level."""
    path = tmp_path / "v.mp4"
    with VideoWriter(path, 32, 24, fps=30, crf=18, preset=preset) as v:
        for i in range(4):
            v.write(np.full((24, 32, 3), i * 40, dtype=np.uint8))
    assert subme in path.read_bytes()


def test_straight_alpha_png_colour():
    """Premultiplied linear colour 0.25 at alpha 0.5 is straight colour 0.5: sRGB 188, alpha 128."""
    rgb = np.array([[[0.25, 0.25, 0.25], [0.0, 0.0, 0.0], [0.8, 0.4, 0.2]]], dtype=np.float32)
    alpha = np.array([[0.5, 0.0, 1.0]], dtype=np.float32)
    px = frames.straight_srgb8(rgb, alpha)
    assert px.shape == (1, 3, 4) and px.dtype == np.uint8
    assert px[0, 0].tolist() == [188, 188, 188, 128]
    assert px[0, 1].tolist() == [0, 0, 0, 0]
    assert px[0, 2].tolist() == [*frames.to_srgb8(rgb[:, 2:]).ravel().tolist(), 255]


def test_rgba_png_keeps_straight_colour(tmp_path):
    """What write_png is given is what the file holds (OpenImageIO must not un-premultiply it again)."""
    import OpenImageIO as oiio

    px = np.array([[[188, 188, 188, 128], [100, 50, 20, 255], [30, 200, 90, 10]]], dtype=np.uint8)
    frames.write_png(tmp_path / "a.png", px)
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    np.testing.assert_array_equal(oiio.ImageBuf(str(tmp_path / "a.png"), 0, 0, config).get_pixels(oiio.UINT8), px)
