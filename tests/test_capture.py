"""Captures: cameras from projections, the IDR and COLMAP readers, a COLMAP point list as a cloud, bad captures."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pointstyle.capture import Camera, read_capture, read_colmap_points
from pointstyle.errors import FileFormatError, InputError, InputFileNotFoundError
from pointstyle.reconstruct.synthetic import WORLD, arc_cameras, make_scene, render_scene, write_capture
from pointstyle.reconstruct.views import MeshScene


def _rotation(seed: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.mark.parametrize("scale", [1.0, -3.5])
def test_camera_from_projection_recovers_k_r_t(scale):
    K = np.array([[800.0, 0.5, 310.0], [0.0, 790.0, 250.0], [0.0, 0.0, 1.0]])
    R, t = _rotation(1), np.array([0.3, -0.2, 4.0])
    P = scale * K @ np.concatenate([R, t[:, None]], axis=1)
    cam = Camera.from_projection(P, 640, 480)
    np.testing.assert_allclose(cam.K, K, atol=1e-9)
    np.testing.assert_allclose(cam.R, R, atol=1e-12)
    np.testing.assert_allclose(cam.t, t, atol=1e-12)
    X = np.random.default_rng(2).normal(size=(10, 3))
    uv, z = cam.project(X)
    h = (P @ np.concatenate([X, np.ones((10, 1))], axis=1).T).T
    np.testing.assert_allclose(uv, h[:, :2] / h[:, 2:], atol=1e-9)
    assert (z > 0).sum() == ((X @ R.T + t)[:, 2] > 0).sum()


def test_scaled_camera_keeps_pixel_centres():
    """Pixel (i, j) is centred at (i, j): halving an image maps centre u to (u + 1/2) / 2 - 1/2."""
    cam = Camera(K=np.array([[100.0, 0, 63.5], [0, 100.0, 47.5], [0, 0, 1.0]]), R=np.eye(3), t=np.array([0, 0, 2.0]),
                 width=128, height=96)
    X = np.array([[0.1, -0.2, 0.3]])
    uv, _ = cam.project(X)
    uv2, _ = cam.scaled(0.5).project(X)
    np.testing.assert_allclose(uv2, (uv + 0.5) * 0.5 - 0.5)
    assert (cam.scaled(0.5).width, cam.scaled(0.5).height) == (64, 48)
    # the principal point of a centred camera stays centred
    np.testing.assert_allclose(cam.scaled(0.5).K[:2, 2], [31.5, 23.5])


@pytest.fixture(scope="module")
def facade_capture(tmp_path_factory):
    """Six views of the synthetic facade, 96 x 64: the truth written in IDR's layout."""
    root = tmp_path_factory.mktemp("cap") / "facade"
    sc = make_scene("facade", resolution=0.05)
    cams = arc_cameras(6, width=96, height=64)
    ms = MeshScene(sc.vertices, sc.faces)
    shots = [render_scene(sc, c, samples=1, blur=0, ray_scene=ms) for c in cams]
    write_capture(root, [s[0] for s in shots], [s[1] for s in shots], cams)
    return root, cams


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_idr_capture_reads_the_cameras_it_was_written_with(facade_capture):
    root, cams = facade_capture
    cap = read_capture(root)
    assert len(cap) == 6 and cap.layout == "idr" and cap.size == (96, 64)
    np.testing.assert_allclose(cap.to_world, WORLD)
    for got, want in zip(cap.unit_cameras(), cams):
        np.testing.assert_allclose(got.K, want.K, atol=1e-6)
        np.testing.assert_allclose(got.R, want.R, atol=1e-9)
        np.testing.assert_allclose(got.t, want.t, atol=1e-9)
    # a world point projects where its unit-frame point does in the unit-frame camera
    X = np.array([[0.1, 0.05, -0.2]])
    np.testing.assert_allclose(cap.cameras[2].project(cap.from_unit(X))[0], cams[2].project(X)[0], atol=1e-6)
    m = cap.mask(0)
    assert m.dtype == bool and 0.1 < m.mean() < 0.9
    assert cap.image(0).shape == (64, 96, 3)
    train, test = cap.split(3)
    assert test == [0, 3] and train == [1, 2, 4, 5]


def test_jpeg_masks_are_thresholded(facade_capture, tmp_path):
    root = _copy(facade_capture[0], tmp_path / "jpeg")
    for p in sorted((root / "mask").glob("*.png")):
        m = np.asarray(Image.open(p))
        Image.fromarray(m).save(p.with_name(p.stem + "_masked.jpg"), quality=70)  # ringing around the edges
        p.unlink()
    cap = read_capture(root)
    want = np.asarray(Image.open(facade_capture[0] / "mask" / "000.png")) > 127
    assert (cap.mask(0) == want).mean() > 0.99


def _colmap_model(root: Path, cams, names, points=None) -> None:
    """A COLMAP text model of the given (pinhole) cameras, written by hand as COLMAP does."""
    from scipy.spatial.transform import Rotation

    (root / "sparse").mkdir(parents=True)
    lines = ["# Camera list", *[f"{i + 1} PINHOLE {c.width} {c.height} {c.K[0, 0]} {c.K[1, 1]} {c.K[0, 2]} {c.K[1, 2]}"
                                 for i, c in enumerate(cams)]]
    (root / "sparse" / "cameras.txt").write_text("\n".join(lines) + "\n")
    img = ["# Image list"]
    for i, (c, n) in enumerate(zip(cams, names)):
        x, y, z, w = Rotation.from_matrix(c.R).as_quat()
        img += [f"{i + 1} {w} {x} {y} {z} {c.t[0]} {c.t[1]} {c.t[2]} {i + 1} {n}", ""]
    (root / "sparse" / "images.txt").write_text("\n".join(img) + "\n")
    pts = ["# 3D point list"]
    for k, (p, col) in enumerate(points or []):
        pts.append(f"{k + 1} {p[0]} {p[1]} {p[2]} {col[0]} {col[1]} {col[2]} 0.5")
    (root / "sparse" / "points3D.txt").write_text("\n".join(pts) + "\n")


def test_colmap_model_reads_as_a_capture(facade_capture, tmp_path):
    src, cams = facade_capture
    root = tmp_path / "colmap"
    (root / "images").mkdir(parents=True)
    (root / "masks").mkdir()
    names = []
    for i in range(6):
        shutil.copy(src / "images" / f"{i:03d}.png", root / "images" / f"v{i}.png")
        shutil.copy(src / "mask" / f"{i:03d}.png", root / "masks" / f"v{i}.png.png")
        names.append(f"v{i}.png")
    rng = np.random.default_rng(0)
    points = [(rng.normal(size=3) * 0.2, (10 * k % 255, 20, 30)) for k in range(40)]
    _colmap_model(root, cams, names, points)
    cap = read_capture(root)
    assert cap.layout == "colmap" and len(cap) == 6 and cap.names[0] == "v0"
    for got, want in zip(cap.cameras, cams):
        np.testing.assert_allclose(got.P / np.linalg.norm(got.P), want.P / np.linalg.norm(want.P), atol=1e-9)
    assert cap.points is not None and cap.points.xyz.shape == (40, 3)
    assert (cap.mask(0) == read_capture(src).mask(0)).all()


def test_colmap_points_file_is_a_coloured_cloud(tmp_path):
    import pointstyle as ps

    p = tmp_path / "points3D.txt"
    rng = np.random.default_rng(3)
    xyz = rng.normal(size=(50, 3))
    rows = ["# 3D point list with one line of data per point:", "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[]"]
    rows += [f"{i + 1} {x:.6f} {y:.6f} {z:.6f} {i * 5} 100 {255 - i} 0.4 1 2 3 4" for i, (x, y, z) in enumerate(xyz)]
    p.write_text("\n".join(rows) + "\n")
    c = read_colmap_points(p)
    np.testing.assert_allclose(c.xyz.double().numpy(), xyz, atol=1e-6)
    np.testing.assert_allclose(c.rgb.double().numpy()[:, 0], np.arange(50) * 5 / 255.0, atol=1e-6)
    loaded = ps.load(p)
    np.testing.assert_allclose(loaded.xyz.double().numpy(), xyz, atol=1e-6)
    bad = tmp_path / "bad" / "points3D.txt"
    bad.parent.mkdir()
    bad.write_text("1 0.0 0.0\n")
    with pytest.raises(FileFormatError, match=r"points3D.txt: line 1: expected POINT3D_ID X Y Z R G B ERROR"):
        read_colmap_points(bad)


# ----------------------------------------------------------------------------- bad captures


def _bad(root: Path, action) -> Path:
    action(root)
    return root


BAD = [
    ("one-view", lambda r: [p.unlink() for p in sorted((r / "images").glob("*"))[1:]] and None,
     InputError, r"images: a capture needs at least 2 photos, found 1"),
    ("missing-mask", lambda r: (r / "mask" / "003.png").unlink(), InputError, r"mask: 5 masks for 6 photos \(no mask for 003.png\)"),
    ("unreadable-mask", lambda r: (r / "mask" / "002.png").write_bytes(b"not a png"), FileFormatError,
     r"002.png: cannot read the mask"),
    ("too-few-cameras", lambda r: _drop_camera(r, 5), InputError, r"cameras.npz: 5 cameras \(world_mat_i\) for 6 photos"),
    ("no-world-mat-0", lambda r: _drop_camera(r, 0), FileFormatError, r"cameras.npz: no world_mat_0"),
    ("mask-size", lambda r: Image.new("L", (48, 32), 255).save(r / "mask" / "001.png"), InputError,
     r"001.png: the mask is 48 x 32 px, its photo 001.png is 96 x 64"),
    ("photo-size", lambda r: _resize_photo(r, 4), InputError, r"004.png: the photo is 192 x 128 px, the first is 96 x 64"),
    ("empty-mask", lambda r: Image.new("L", (96, 64), 0).save(r / "mask" / "002.png"), InputError,
     r"002.png: the mask is empty"),
    ("looks-away", lambda r: _turn_camera(r, 3), InputError, r"003.png: camera 3 looks away from the object"),
    ("no-folder", lambda r: shutil.rmtree(r), InputFileNotFoundError, r"capture folder not found"),
    ("not-a-capture", lambda r: (r / "cameras.npz").unlink(), FileFormatError, r"not a capture folder"),
]


def _drop_camera(root: Path, i: int) -> None:
    d = dict(np.load(root / "cameras.npz"))
    d.pop(f"world_mat_{i}")
    np.savez(root / "cameras.npz", **d)


def _turn_camera(root: Path, i: int) -> None:
    d = dict(np.load(root / "cameras.npz"))
    P = d[f"world_mat_{i}"].copy()
    c = Camera.from_projection(P, 96, 64)
    turn = np.diag([-1.0, 1.0, -1.0])  # half a turn about its own y axis, in place: the object is behind it
    P[:3] = c.K @ np.concatenate([turn @ c.R, (turn @ c.t)[:, None]], axis=1)
    d[f"world_mat_{i}"] = P
    np.savez(root / "cameras.npz", **d)


def _resize_photo(root: Path, i: int) -> None:
    p = root / "images" / f"{i:03d}.png"
    Image.open(p).resize((192, 128)).save(p)


@pytest.mark.parametrize("name,action,cls,message", BAD, ids=[b[0] for b in BAD])
def test_bad_capture_is_a_clear_error_naming_the_file(facade_capture, tmp_path, name, action, cls, message):
    root = _bad(_copy(facade_capture[0], tmp_path / name), action)
    with pytest.raises(cls, match=message):
        read_capture(root)
