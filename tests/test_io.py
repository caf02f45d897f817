"""io: every supported format written and read back, atomic save, bad input named."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

import pointstyle
from pointstyle import PointCloud, load, save
from pointstyle.errors import FileFormatError, InputError, InputFileNotFoundError, InputTypeError, NonFiniteError, OutputError, OutputExistsError, OutputFolderNotFoundError, OutputFormatError
from pointstyle.io import CLOUD_EXTS, IMAGE_EXTS, MESH_EXTS, as_cloud, image_to_cloud

QUANT = 0.5 / 255 + 1e-6  # 8-bit colour quantisation


def _o3d_write(cloud: PointCloud, path: Path) -> None:
    import open3d as o3d

    assert o3d.io.write_point_cloud(str(path), cloud.to_open3d()), f"open3d could not write {path.name}"


def _coloured_mesh():
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=2)
    vc = np.zeros((len(mesh.vertices), 4), dtype=np.uint8)
    vc[:] = (200, 30, 60, 255)
    mesh.visual.vertex_colors = vc
    return mesh


# ---------------------------------------------------------------------------- point clouds
def test_save_load_ply_round_trip(tmp_path, sphere64):
    p = save(sphere64, tmp_path / "c.ply")
    assert p == tmp_path / "c.ply" and p.is_file()
    back = load(p)
    assert back.xyz.dtype == torch.float32  # load documents float32
    np.testing.assert_allclose(back.xyz.numpy(), sphere64.xyz.numpy(), atol=1e-6)
    np.testing.assert_allclose(back.normals.numpy(), sphere64.normals.numpy(), atol=1e-6)
    np.testing.assert_allclose(back.rgb.numpy(), sphere64.rgb.numpy(), atol=QUANT)
    assert sorted(os.listdir(tmp_path)) == ["c.ply"]


def test_save_load_pcd_round_trip(tmp_path, sphere):
    save(sphere, tmp_path / "c.pcd")
    back = load(tmp_path / "c.pcd")
    np.testing.assert_allclose(back.xyz.numpy(), sphere.xyz.numpy(), atol=1e-6)
    np.testing.assert_allclose(back.normals.numpy(), sphere.normals.numpy(), atol=1e-5)
    np.testing.assert_allclose(back.rgb.numpy(), sphere.rgb.numpy(), atol=QUANT)


@pytest.mark.parametrize("ext, has_normals, has_colours", [
    (".xyz", False, False),
    (".xyzn", True, False),
    (".xyzrgb", False, True),
    (".pts", False, True),
    (".ply", True, True),
    (".pcd", True, True),
])
def test_every_cloud_format_reads_back(tmp_path, sphere, ext, has_normals, has_colours):
    assert ext in CLOUD_EXTS + (".ply",)
    path = tmp_path / f"cloud{ext}"
    _o3d_write(sphere, path)
    back = load(path)
    assert len(back) == len(sphere)
    np.testing.assert_allclose(back.xyz.numpy(), sphere.xyz.numpy(), atol=1e-5)
    cos = (back.normals * sphere.normals).sum(1)
    if has_normals:
        np.testing.assert_allclose(cos.numpy(), 1.0, atol=1e-5)
    else:  # estimated: unit and outward on the sphere
        np.testing.assert_allclose(back.normals.norm(dim=1).numpy(), 1.0, atol=1e-5)
        assert float(cos.min()) > 0.8
    if has_colours:
        np.testing.assert_allclose(back.rgb.numpy(), sphere.rgb.numpy(), atol=QUANT)
    else:
        assert torch.all(back.rgb == 0.5)


def test_points_subsamples_a_cloud(tmp_path, sphere):
    save(sphere, tmp_path / "c.ply")
    sub = load(tmp_path / "c.ply", points=100, seed=3)
    assert len(sub) == 100
    assert torch.equal(sub.xyz, load(tmp_path / "c.ply", points=100, seed=3).xyz)
    assert len(load(tmp_path / "c.ply", points=10_000)) == len(sphere)


# ---------------------------------------------------------------------------- meshes
@pytest.mark.parametrize("ext, keeps_colour", [(".obj", True), (".off", False), (".stl", False), (".glb", True),
                                               (".ply", True)])
def test_every_mesh_format_reads_back_sampled(tmp_path, ext, keeps_colour):
    assert ext in MESH_EXTS + (".ply",)
    mesh = _coloured_mesh()
    path = tmp_path / f"mesh{ext}"
    mesh.export(str(path))
    c = load(path, points=321)
    assert len(c) == 321
    x, n, rgb = c.numpy()
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 1.0, atol=0.05)  # on the surface
    assert np.sum(n * x, axis=1).min() > 0.9  # face normals, outward
    if keeps_colour:
        np.testing.assert_allclose(rgb, np.broadcast_to(np.array([200, 30, 60]) / 255, rgb.shape), atol=QUANT)
    else:
        assert np.all(rgb == 0.5)
    assert torch.equal(load(path, points=321).xyz, c.xyz)  # fixed by seed
    assert not torch.equal(load(path, points=321, seed=1).xyz, c.xyz)


def test_mesh_default_sample_count(tmp_path):
    path = tmp_path / "m.obj"
    _coloured_mesh().export(str(path))
    assert len(load(path)) == 10_000


@pytest.mark.parametrize("ext", [".glb", ".obj"])
def test_textured_mesh_file_keeps_its_texture(tmp_path, ext):
    import trimesh

    tex = np.zeros((32, 32, 3), dtype=np.uint8)
    tex[:, :16] = (255, 0, 0)  # left half of the image: red
    tex[:, 16:] = (0, 0, 255)  # right half: blue
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    mesh = trimesh.Trimesh(v, f, visual=trimesh.visual.TextureVisuals(uv=v[:, :2].copy(),
                                                                      image=Image.fromarray(tex)), process=False)
    mesh.export(str(tmp_path / f"tex{ext}"))
    c = load(tmp_path / f"tex{ext}", points=800)
    x, _, rgb = c.numpy()
    left, right = x[:, 0] < 0.4, x[:, 0] > 0.6
    np.testing.assert_allclose(rgb[left], np.broadcast_to([1.0, 0, 0], rgb[left].shape), atol=1e-6)
    np.testing.assert_allclose(rgb[right], np.broadcast_to([0, 0, 1.0], rgb[right].shape), atol=1e-6)


# ---------------------------------------------------------------------------- images
@pytest.mark.parametrize("ext", [".png", ".jpg", ".bmp", ".tif"])
def test_images_read_as_flat_clouds(tmp_path, ext):
    assert ext in IMAGE_EXTS
    h, w = 12, 20
    img = np.zeros((h, w, 3), dtype=np.uint8)
    img[: h // 2] = (250, 10, 10)  # top half red
    img[h // 2:] = (10, 10, 250)  # bottom half blue
    Image.fromarray(img).save(tmp_path / f"im{ext}")
    c = load(tmp_path / f"im{ext}")
    assert len(c) == h * w
    x, n, rgb = c.numpy()
    assert np.all(x[:, 2] == 0) and np.all(n == np.array([0, 0, 1], dtype=np.float32))
    pitch = 1.0 / max(h, w)
    np.testing.assert_allclose(x[:, 0].max(), (w - 1) * pitch, rtol=1e-6)
    np.testing.assert_allclose(x[:, 1].max(), (h - 1) * pitch, rtol=1e-6)
    tol = 0.02 if ext != ".jpg" else 0.12
    upper = x[:, 1] > (h / 2 + 1) * pitch  # y up: the image's top rows
    lower = x[:, 1] < (h / 2 - 2) * pitch
    np.testing.assert_allclose(rgb[upper], np.broadcast_to([250 / 255, 10 / 255, 10 / 255], rgb[upper].shape),
                               atol=tol)
    np.testing.assert_allclose(rgb[lower], np.broadcast_to([10 / 255, 10 / 255, 250 / 255], rgb[lower].shape),
                               atol=tol)


def test_image_points_resizes(tmp_path):
    img = (np.random.default_rng(0).random((40, 60, 3)) * 255).astype(np.uint8)
    Image.fromarray(img).save(tmp_path / "im.png")
    c = load(tmp_path / "im.png", points=600)
    assert 500 <= len(c) <= 700
    c2 = image_to_cloud(img, points=600)
    assert len(c2) == len(c)
    with pytest.raises(InputError, match="points"):
        image_to_cloud(img, points=2)


def test_image_to_cloud_layout_and_input_kinds():
    img = np.zeros((2, 3, 3), dtype=np.uint8)
    img[0, 0] = (255, 0, 0)  # top-left pixel
    c = image_to_cloud(img)
    x, _, rgb = c.numpy()
    i = int(np.argmax(rgb[:, 0]))
    np.testing.assert_allclose(x[i], [0.0, 1.0 / 3, 0.0], atol=1e-7)  # x right, y up: top-left is (0, max y)
    grey = image_to_cloud(np.full((4, 4), 0.25))  # 2-D float image in [0, 1], kept at full precision
    np.testing.assert_allclose(grey.rgb.numpy(), 0.25, atol=1e-7)
    rgba = image_to_cloud(np.full((3, 3, 4), 255, dtype=np.uint8))
    assert torch.all(rgba.rgb == 1.0)
    with pytest.raises(InputError, match=r"image must have shape \(H, W, 3\)"):
        image_to_cloud(np.zeros((3, 3, 5)))


def test_as_cloud_accepts_cloud_path_and_array(tmp_path, sphere, style_image):
    assert as_cloud(sphere, "content") is sphere
    save(sphere, tmp_path / "c.ply")
    assert len(as_cloud(str(tmp_path / "c.ply"), "content")) == len(sphere)
    assert len(as_cloud(style_image, "style")) == style_image.shape[0] * style_image.shape[1]
    assert len(as_cloud(torch.from_numpy(style_image), "style")) == style_image.shape[0] * style_image.shape[1]
    with pytest.raises(InputTypeError, match="style must be"):
        as_cloud(np.zeros((5, 3, 2)), "style")
    with pytest.raises(InputError, match="style: all 5 points coincide"):  # (N, 3) arrays are clouds now
        as_cloud(np.zeros((5, 3)), "style")


# ---------------------------------------------------------------------------- atomic save
def test_save_refuses_to_overwrite_without_force(tmp_path, sphere, plane):
    p = tmp_path / "c.ply"
    save(sphere, p)
    before = p.read_bytes()
    with pytest.raises(OutputExistsError, match="c.ply"):
        save(plane, p)
    assert p.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["c.ply"]
    save(plane, p, force=True)
    assert len(load(p)) == len(plane)
    assert sorted(os.listdir(tmp_path)) == ["c.ply"]


def test_save_failure_leaves_nothing_behind(tmp_path, sphere, monkeypatch):
    import open3d as o3d

    p = tmp_path / "c.ply"
    save(sphere, p)
    before = p.read_bytes()

    def broken_writer(path, *args, **kwargs):
        Path(path).write_bytes(b"ply\npartial")  # half a file, then failure
        return False

    monkeypatch.setattr(o3d.io, "write_point_cloud", broken_writer)
    with pytest.raises(OutputError, match="c.ply"):
        save(sphere, p, force=True)
    assert p.read_bytes() == before, "a failed save must not touch the existing file"
    with pytest.raises(OutputError, match="new.ply"):
        save(sphere, tmp_path / "new.ply")
    assert sorted(os.listdir(tmp_path)) == ["c.ply"], "no temporary or partial file may be left"


def test_save_bad_arguments(tmp_path, sphere):
    with pytest.raises(OutputFormatError, match=r"c\.xyz.*'\.xyz'"):
        save(sphere, tmp_path / "c.xyz")
    with pytest.raises(InputTypeError, match="cloud must be a PointCloud"):
        save(np.zeros((3, 3)), tmp_path / "c.ply")
    with pytest.raises(OutputFolderNotFoundError, match="nowhere"):
        save(sphere, tmp_path / "nowhere" / "c.ply")
    assert os.listdir(tmp_path) == []


def test_saved_file_has_ordinary_permissions(tmp_path, sphere):
    p = save(sphere, tmp_path / "c.ply")
    umask = os.umask(0)
    os.umask(umask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~umask)


# ---------------------------------------------------------------------------- bad input
def test_missing_file(tmp_path):
    with pytest.raises(InputFileNotFoundError, match="nothere.ply"):
        load(tmp_path / "nothere.ply")


def test_unknown_extension(tmp_path):
    p = tmp_path / "cloud.foo"
    p.write_text("1 2 3\n")
    with pytest.raises(FileFormatError, match=r"cloud\.foo.*unknown extension"):
        load(p)


def test_directory(tmp_path):
    d = tmp_path / "folder.ply"
    d.mkdir()
    with pytest.raises(FileFormatError, match=r"folder\.ply.*directory"):
        load(d)


@pytest.mark.parametrize("name", ["empty.ply", "empty.pcd", "empty.xyz", "empty.pts", "empty.obj", "empty.stl",
                                  "empty.off", "empty.glb", "empty.png", "empty.jpg"])
def test_empty_file(tmp_path, name):
    p = tmp_path / name
    p.write_bytes(b"")
    with pytest.raises(FileFormatError, match=name.replace(".", r"\.")):
        load(p)


@pytest.mark.parametrize("name, data", [
    ("garbage.ply", b"hello world\x00\x01\x02 this is not a ply"),
    ("header_only.ply", b"ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
                        b"property float z\nend_header\n"),
    ("short_ascii.ply", b"ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
                        b"property float z\nend_header\n0 0 0\n1 0 0\n"),
    ("words.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                  b"property float z\nend_header\n0 0 0\n1 zero 0\n0 1 0\n"),
    ("int_colour.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                       b"property float z\nproperty uchar red\nend_header\n0 0 0 0.5\n"),
    ("garbage.pcd", b"\x00\x01\x02 not a pcd"),
    ("garbage.obj", b"\x00\x01\x02 not an obj"),
    ("garbage.stl", b"\x00\x01\x02 not an stl"),
    ("garbage.png", b"\x00\x01\x02 not a png"),
])
def test_garbage_file(tmp_path, name, data):
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(FileFormatError, match=name.replace(".", r"\.")):
        load(p)


def test_truncated_binary_ply(tmp_path, sphere):
    """open3d reads a truncated PLY without an error (garbage in the missing points); load must not."""
    full = save(sphere, tmp_path / "full.ply").read_bytes()
    p = tmp_path / "cut.ply"
    p.write_bytes(full[: len(full) // 2])
    with pytest.raises(FileFormatError, match=r"cut\.ply.*truncated"):
        load(p)


def test_truncated_ascii_ply(tmp_path, sphere):
    import open3d as o3d

    p = tmp_path / "a.ply"
    o3d.io.write_point_cloud(str(p), sphere.to_open3d(), write_ascii=True)
    assert len(load(p)) == len(sphere)  # the full ascii file is fine
    data = p.read_bytes()
    cut = tmp_path / "cut.ply"
    cut.write_bytes(data[: len(data) - 300])
    with pytest.raises(FileFormatError, match=r"cut\.ply"):
        load(cut)


def test_bad_points_argument(tmp_path, sphere):
    save(sphere, tmp_path / "c.ply")
    with pytest.raises(InputError, match="points"):
        load(tmp_path / "c.ply", points=0)


def test_shipped_demo_data_loads():
    from importlib import resources

    data = resources.files("pointstyle") / "data"
    with resources.as_file(data / "demo_content.ply") as p:
        c = load(p)
    assert len(c) == 8000
    assert float(c.rgb.std()) > 0.01  # coloured, not grey
    with resources.as_file(data / "demo_style.png") as p:
        s = load(p)
    assert len(s) == 256 * 256
    assert pointstyle.load is load


# ---------------------------------------------------------------------------- colours read by their declared type
def _ply_with_colours(path: Path, xyz: np.ndarray, rgb: np.ndarray, colour_type: str, binary: bool = False) -> Path:
    """A PLY with x y z (float) and red green blue of ``colour_type``, ascii or binary."""
    n = len(xyz)
    fmt = "binary_little_endian" if binary else "ascii"
    head = (f"ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
            f"property {colour_type} red\nproperty {colour_type} green\nproperty {colour_type} blue\nend_header\n")
    ctype = {"float": "<f4", "double": "<f8", "uchar": "u1", "ushort": "<u2"}[colour_type]
    if binary:
        rec = np.zeros(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("r", ctype), ("g", ctype), ("b", ctype)])
        rec["x"], rec["y"], rec["z"] = xyz.T
        rec["r"], rec["g"], rec["b"] = rgb.T
        path.write_bytes(head.encode() + rec.tobytes())
    else:
        rows = "".join(" ".join(f"{v:.9g}" for v in (*p, *c)) + "\n" for p, c in zip(xyz, rgb))
        path.write_text(head + rows)
    return path


@pytest.mark.parametrize("binary", [False, True])
@pytest.mark.parametrize("colour_type", ["float", "double"])
def test_ply_float_colours_in_0_1_are_read_right(tmp_path, binary, colour_type):
    """open3d divides every colour property by 255, so 0-1 float colours came back almost black."""
    from pointsets import sphere_points

    xyz = sphere_points(60)
    rgb = np.random.default_rng(1).random((60, 3))
    p = _ply_with_colours(tmp_path / "c.ply", xyz, rgb, colour_type, binary)
    c = load(p)
    np.testing.assert_allclose(c.rgb.numpy(), rgb, atol=1e-6)


@pytest.mark.parametrize("colour_type, scale", [("float", 255.0), ("uchar", 255.0), ("ushort", 65535.0)])
def test_ply_colours_in_0_255_and_16_bit(tmp_path, colour_type, scale):
    from pointsets import sphere_points

    xyz = sphere_points(60)
    rgb = np.random.default_rng(2).random((60, 3))
    raw = np.round(rgb * scale)
    c = load(_ply_with_colours(tmp_path / "c.ply", xyz, raw, colour_type, binary=True))
    np.testing.assert_allclose(c.rgb.numpy(), raw / scale, atol=1e-6)


def test_float_colour_ply_as_a_style_is_not_black(tmp_path):
    from pointsets import sphere_points

    xyz = sphere_points(80)
    p = _ply_with_colours(tmp_path / "s.ply", xyz, np.tile([0.9, 0.6, 0.3], (80, 1)), "float")
    assert float(as_cloud(str(p), "style").rgb.mean()) == pytest.approx(0.6, abs=1e-6)


# ---------------------------------------------------------------------------- image depths and alpha
def _png16_rgb(path: Path, img16: np.ndarray) -> Path:
    """A 16-bit RGB PNG (pillow cannot write one)."""
    import struct
    import zlib

    h, w, _ = img16.shape

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    raw = b"".join(b"\x00" + img16[y].astype(">u2").tobytes() for y in range(h))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    return path


@pytest.mark.parametrize("ext", [".png", ".tif"])
def test_16_bit_greyscale_image_is_read_right(tmp_path, ext):
    """pillow gives mode I;16; converting it to RGB clips at 255, so it read almost white."""
    grey = (np.linspace(0, 1, 12 * 16).reshape(12, 16) * 65535).round().astype(np.uint16)
    Image.fromarray(grey).save(tmp_path / f"g{ext}")
    assert Image.open(tmp_path / f"g{ext}").mode.startswith("I")
    c = load(tmp_path / f"g{ext}")
    rgb = c.rgb.numpy().reshape(12, 16, 3)  # points in row order, top row first
    np.testing.assert_allclose(rgb[..., 0], grey / 65535.0, atol=1e-6)
    np.testing.assert_array_equal(rgb[..., 0], rgb[..., 2])


def test_16_bit_rgb_png_is_read_right(tmp_path):
    img = (np.random.default_rng(0).random((10, 14, 3)) * 65535).round().astype(np.uint16)
    c = load(_png16_rgb(tmp_path / "rgb16.png", img))
    rgb = c.rgb.numpy().reshape(10, 14, 3)
    np.testing.assert_allclose(rgb, img / 65535.0, atol=1.0 / 255)  # pillow keeps the high byte


def test_uint16_and_float_arrays(tmp_path):
    img = np.full((4, 5, 3), 30000, dtype=np.uint16)
    np.testing.assert_allclose(image_to_cloud(img).rgb.numpy(), 30000 / 65535, atol=1e-7)
    f = np.random.default_rng(0).random((6, 6)).astype(np.float32)
    Image.fromarray(f, mode="F").save(tmp_path / "f.tif")
    np.testing.assert_allclose(load(tmp_path / "f.tif").rgb.numpy()[:, 0], f.reshape(-1), atol=1e-6)
    with pytest.raises(NonFiniteError, match="NaN"):
        image_to_cloud(np.full((4, 4, 3), np.nan))


@pytest.mark.parametrize("mode", ["RGBA", "LA", "P"])
def test_alpha_is_composited_over_white(tmp_path, mode):
    rgba = np.zeros((8, 8, 4), dtype=np.uint8)
    rgba[..., :3] = (200, 20, 20)
    rgba[:4, :, 3] = 255  # top half opaque red
    rgba[4:, :, 3] = 0  # bottom half transparent (stored colour: red too)
    im = Image.fromarray(rgba, "RGBA")
    if mode == "LA":
        im = im.convert("LA")
    elif mode == "P":  # palette: index 0 opaque red, index 3 red but transparent
        im = Image.fromarray(np.where(np.arange(8)[:, None] >= 4, 3, 0).repeat(8, 1).astype(np.uint8), "P")
        im.putpalette([200, 20, 20, 0, 0, 0, 0, 0, 0, 200, 20, 20])
    im.save(tmp_path / "a.png", transparency=3) if mode == "P" else im.save(tmp_path / "a.png")
    rgb = load(tmp_path / "a.png").rgb.numpy().reshape(8, 8, 3)
    np.testing.assert_allclose(rgb[4:], 1.0, atol=1e-6)  # transparent: white, not the stored red
    top = np.array([200, 20, 20]) / 255 if mode != "LA" else np.asarray(Image.new("RGB", (1, 1), (200, 20, 20))
                                                                         .convert("L"), dtype=float) / 255
    np.testing.assert_allclose(rgb[:4], np.broadcast_to(top, rgb[:4].shape), atol=1.5 / 255)
    # an RGBA array through the API: the same rule
    arr = image_to_cloud(rgba).rgb.numpy().reshape(8, 8, 3)
    np.testing.assert_allclose(arr[4:], 1.0, atol=1e-6)


# ---------------------------------------------------------------------------- huge images
def test_huge_image_is_area_averaged_before_it_becomes_points(tmp_path):
    img = np.zeros((300, 200, 3), dtype=np.uint8)
    img[::2, ::2] = 255  # 1-pixel checker: the area average is a quarter grey
    img[1::2, 1::2] = 255
    Image.fromarray(img).save(tmp_path / "big.png")
    with pytest.warns(UserWarning, match=r"big\.png.*60000 pixels.*max_pixels=6000.*area averaging"):
        c = load(tmp_path / "big.png", max_pixels=6000)
    assert 5000 <= len(c) <= 6000
    np.testing.assert_allclose(c.rgb.numpy().mean(), 0.5, atol=0.01)
    x = c.xyz.numpy()
    assert (np.ptp(x[:, 0]) / np.ptp(x[:, 1])) == pytest.approx(200 / 300, rel=0.02)  # aspect kept
    with pytest.warns(UserWarning, match="max_pixels=6000"):
        assert len(image_to_cloud(img, max_pixels=6000)) <= 6000
    import warnings as _w

    with _w.catch_warnings():
        _w.simplefilter("error")
        assert len(load(tmp_path / "big.png", max_pixels=None)) == 60000  # no limit: every pixel
        assert len(load(tmp_path / "big.png", points=500)) <= 600  # points= is the request, no warning
    with pytest.raises(InputError, match="max_pixels"):
        load(tmp_path / "big.png", max_pixels=0)


def test_default_pixel_limit(tmp_path):
    from pointstyle.io import MAX_IMAGE_PIXELS

    img = np.full((1100, 1000, 3), 90, dtype=np.uint8)
    Image.fromarray(img).save(tmp_path / "big.png")
    with pytest.warns(UserWarning, match="reduced"):
        c = load(tmp_path / "big.png")
    assert MAX_IMAGE_PIXELS * 0.99 <= len(c) <= MAX_IMAGE_PIXELS
    np.testing.assert_allclose(c.rgb.numpy(), 90 / 255, atol=1e-6)


# ---------------------------------------------------------------------------- clear messages, error classes
def test_empty_file_says_empty(tmp_path):
    from pointstyle.errors import FileFormatError

    for name in ("e.ply", "e.png", "e.obj"):
        (tmp_path / name).write_bytes(b"")
        with pytest.raises(FileFormatError, match=rf"{name.replace('.', '[.]')}: the file is empty"):
            load(tmp_path / name)


def test_error_classes(tmp_path, sphere):
    from pointstyle import errors

    with pytest.raises(errors.InputFileNotFoundError):
        load(tmp_path / "nope.ply")
    (tmp_path / "g.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex x\nend_header\n")
    with pytest.raises(errors.FileFormatError, match=r"g\.ply.*element vertex x"):
        load(tmp_path / "g.ply")
    with pytest.raises(errors.OutputFormatError):
        save(sphere, tmp_path / "c.txt")
    with pytest.raises(errors.OutputFolderNotFoundError):
        save(sphere, tmp_path / "nowhere" / "c.ply")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(errors.OutputError, match=r"afile is a file, not a folder"):
        save(sphere, tmp_path / "afile" / "c.ply")
    (tmp_path / "d.ply").mkdir()
    with pytest.raises(errors.OutputError, match=r"d\.ply: is a folder"):
        save(sphere, tmp_path / "d.ply", force=True)
    with pytest.raises(errors.InputTypeError):
        save("not a cloud", tmp_path / "c.ply")
    assert sorted(os.listdir(tmp_path)) == ["afile", "d.ply", "g.ply"]


def test_coincident_points_are_refused_naming_the_file(tmp_path):
    from pointstyle.errors import InputError

    xyz = np.ones((20, 3))
    save(PointCloud.create(xyz, np.tile([0, 0, 1.0], (20, 1))), tmp_path / "same.ply")
    with pytest.raises(InputError, match=r"same\.ply: all 20 points coincide"):
        load(tmp_path / "same.ply")
    with pytest.raises(InputError, match=r"^content: all 20 points coincide"):
        as_cloud(PointCloud.create(xyz, np.tile([0, 0, 1.0], (20, 1))), "content")


# ---------------------------------------------------------------------------- far from the origin
@pytest.mark.parametrize("offset", [1e6, 1e9])
def test_far_coordinates_round_trip_exactly(tmp_path, offset):
    """A unit sphere offset by 1e6 / 1e9 is kept in float64: not moved, not collapsed to one point."""
    from pointsets import sphere_points

    from pointstyle.ops import geometry

    xyz = sphere_points(300) + offset
    c = PointCloud.create(xyz)  # normals estimated on a centred copy
    assert c.xyz.dtype == torch.float64
    radial = (xyz - offset) / np.linalg.norm(xyz - offset, axis=1, keepdims=True)
    assert np.abs(np.einsum("nd,nd->n", c.normals.numpy(), radial)).min() > 0.95
    back = load(save(c, tmp_path / "far.ply"))
    assert back.xyz.dtype == torch.float64
    np.testing.assert_array_equal(back.xyz.numpy(), xyz)  # bit-identical
    assert geometry.point_spacing(back.xyz) == pytest.approx(geometry.point_spacing(xyz - offset), rel=1e-6)
    near = load(save(PointCloud.create(xyz - offset), tmp_path / "near.ply"))
    assert near.xyz.dtype == torch.float32  # ordinary clouds stay float32
