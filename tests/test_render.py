"""render: shapes and dtypes, colours that reach the pixels, the flat top view, contact sheets; which way is up
and the views chosen from the object (a facade face-on, a Y-up asset upright, strays left out of the frame)."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch
from PIL import Image

from pointstyle import PointCloud, render, sheet
from pointstyle.io import image_to_cloud
from pointstyle.grid import is_flat
from pointstyle.render import (DEFAULT_VIEWS, auto_views, parse_up, render_views, save_png, up_for_file, up_frame,
                               up_from_cameras)
from pointstyle.errors import ConfigError, OutputExistsError


def _solid(cloud: PointCloud, rgb) -> PointCloud:
    return cloud.with_rgb(torch.tensor(rgb, dtype=cloud.xyz.dtype).expand(len(cloud), 3).contiguous())


def _foreground(img: np.ndarray, background=(255, 255, 255)) -> np.ndarray:
    return np.any(img != np.asarray(background, dtype=np.uint8), axis=-1)


@pytest.mark.parametrize("size", [16, 64, 101])
def test_output_shape_and_dtype(sphere, size):
    img = render(sphere, size=size)
    assert img.shape == (size, size, 3) and img.dtype == np.uint8


def test_float64_cloud_renders(sphere64):
    img = render(sphere64, size=48)
    assert img.shape == (48, 48, 3) and _foreground(img).mean() > 0.2


def test_red_cloud_renders_red_pixels(sphere):
    img = render(_solid(sphere, (1.0, 0.0, 0.0)), size=96, shading=0.25)
    fg = _foreground(img)
    assert fg.mean() > 0.3, "the sphere should cover a good part of the image"
    px = img[fg].astype(int)
    assert np.all(px[:, 1] == 0) and np.all(px[:, 2] == 0)
    assert px[:, 0].min() >= int(0.75 * 255) - 1  # head-light shading darkens by at most `shading`
    # a surface renders closed: no background holes in the middle of the disc
    c = img.shape[0] // 2
    assert fg[c - 10:c + 10, c - 10:c + 10].all()
    # the corners are background
    for y, x in [(0, 0), (0, -1), (-1, 0), (-1, -1)]:
        assert tuple(img[y, x]) == (255, 255, 255)


def test_flat_shading_and_background(sphere):
    img = render(_solid(sphere, (0.2, 0.4, 0.6)), size=64, shading=0.0, background=(0.0, 0.0, 0.0))
    fg = _foreground(img, (0, 0, 0))
    assert fg.mean() > 0.3
    np.testing.assert_array_equal(np.unique(img[fg], axis=0), [[51, 102, 153]])
    assert tuple(img[0, 0]) == (0, 0, 0)


def test_nearest_surface_wins(sphere):
    """Top half red, bottom half blue, seen from above: only red is visible."""
    z = sphere.xyz[:, 2:3]
    rgb = torch.where(z > 0, torch.tensor([1.0, 0, 0]), torch.tensor([0, 0, 1.0]))
    img = render(sphere.with_rgb(rgb), (0.0, 90.0), size=64, shading=0.0)
    fg = _foreground(img)
    px = img[fg]
    assert (px[:, 0] == 255).mean() > 0.97
    from_below = render(sphere.with_rgb(rgb), (0.0, -90.0), size=64, shading=0.0)
    assert (from_below[_foreground(from_below)][:, 2] == 255).mean() > 0.97


def _quadrant_image(n: int = 16) -> np.ndarray:
    img = np.zeros((n, n, 3), dtype=np.uint8)
    h = n // 2
    img[:h, :h] = (255, 0, 0)  # top-left red
    img[:h, h:] = (0, 255, 0)  # top-right green
    img[h:, :h] = (0, 0, 255)  # bottom-left blue
    img[h:, h:] = (255, 255, 0)  # bottom-right yellow
    return img


@pytest.mark.parametrize("view", [DEFAULT_VIEWS[0], DEFAULT_VIEWS[1], (90.0, -30.0)])
def test_flat_cloud_is_seen_from_above(view):
    cloud = image_to_cloud(_quadrant_image())
    assert is_flat(cloud)
    img = render(cloud, view, size=64, shading=0.0)
    assert np.array_equal(img, render(cloud, (0.0, 90.0), size=64, shading=0.0)), "any view is the top view"
    q = 64 // 4
    # upright and not mirrored: the image appears as it is
    assert tuple(img[q, q]) == (255, 0, 0)
    assert tuple(img[q, 3 * q]) == (0, 255, 0)
    assert tuple(img[3 * q, q]) == (0, 0, 255)
    assert tuple(img[3 * q, 3 * q]) == (255, 255, 0)
    assert _foreground(img).mean() > 0.8


def test_is_flat():
    assert is_flat(image_to_cloud(_quadrant_image()))
    yy, xx = np.mgrid[0:5, 0:5]
    tilted = np.stack([xx, yy, xx * 0.5], -1).reshape(-1, 3).astype(np.float64)
    assert not is_flat(PointCloud.create(tilted, np.tile([0, 0, 1.0], (25, 1))))


def test_render_views(sphere):
    views = render_views(sphere, size=32)
    assert len(views) == len(DEFAULT_VIEWS)
    assert all(v.shape == (32, 32, 3) for v in views)
    assert not np.array_equal(views[0], views[1])  # opposite sides of a randomly coloured sphere


def test_tiny_clouds_render():
    one = PointCloud.create(np.zeros((1, 3)), np.array([[0.0, 0, 1]]), np.array([[1.0, 0, 0]]))
    img = render(one, size=16)
    assert img.shape == (16, 16, 3) and _foreground(img).any()
    two = PointCloud.create(np.array([[0.0, 0, 0], [1.0, 0, 0]]), np.array([[0.0, 0, 1]] * 2))
    assert render(two, size=16).shape == (16, 16, 3)


@pytest.mark.parametrize("ncols, views, caption", [(3, DEFAULT_VIEWS, "hello"), (1, ((0.0, 0.0),), None),
                                                   (2, DEFAULT_VIEWS, None)])
def test_sheet_size(sphere, plane, ncols, views, caption):
    clouds = [("a", sphere), ("b", plane), ("c", sphere)][:ncols]
    img = sheet(clouds, views=views, size=40, caption=caption)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[1] == 40 * ncols
    assert img.shape[0] == 22 + 40 * len(views) + (22 if caption else 0)
    # each tile is the render of its cloud
    tile = img[22:62, 0:40]
    np.testing.assert_array_equal(tile, render(clouds[0][1], views[0], size=40))


def test_save_png_atomic(tmp_path, sphere):
    img = render(sphere, size=24)
    p = save_png(img, tmp_path / "r.png")
    np.testing.assert_array_equal(np.asarray(Image.open(p)), img)
    before = p.read_bytes()
    with pytest.raises(OutputExistsError, match="r.png"):
        save_png(np.zeros_like(img), p, force=False)
    assert p.read_bytes() == before
    assert os.listdir(tmp_path) == ["r.png"]


def test_a_dense_random_cloud_renders_without_holes():
    """Random points several to a pixel (the 1M-point results): no background pixel inside the disc
    (a splat of one pixel left about e^-density of them empty, white specks on the sheets)."""
    g = torch.Generator().manual_seed(0)
    xyz = torch.randn(60_000, 3, generator=g, dtype=torch.float64)
    xyz = xyz / xyz.norm(dim=1, keepdim=True)
    dense = PointCloud(xyz, xyz.clone(), torch.tensor([0.2, 0.4, 0.6], dtype=xyz.dtype).expand(60_000, 3))
    img = render(dense, (0.0, 90.0), size=96, shading=0.0, background=(0.0, 0.0, 0.0))
    yy, xx = np.mgrid[:96, :96]
    inside = (xx - 47.5) ** 2 + (yy - 47.5) ** 2 < (0.9 * 48 / 1.05) ** 2
    assert not (~_foreground(img, (0, 0, 0)))[inside].any()


# ---------------------------------------------------------------------------- up and the views chosen from the object
def _facade(normal_azimuth: float, sign: float = 1.0, n: int = 6000, width: float = 4.0, height: float = 3.0,
            seed: int = 0) -> PointCloud:
    """A thin vertical slab (a facade scan): ``width`` x ``height``, 2 % of the width thick, every normal
    facing ``sign`` times the horizontal direction at ``normal_azimuth`` degrees; the half on the viewer's
    left (seen from the side the normals face) red, the right half green."""
    rng = np.random.default_rng(seed)
    a = np.radians(normal_azimuth)
    normal = sign * np.array([np.cos(a), np.sin(a), 0.0])
    across = np.cross([0.0, 0.0, 1.0], normal)  # screen right for a viewer on the normals' side
    s = rng.uniform(-width / 2, width / 2, n)
    z = rng.uniform(0.0, height, n)
    t = rng.uniform(0.0, 0.02 * width, n)
    xyz = s[:, None] * across + z[:, None] * np.array([0.0, 0.0, 1.0]) + t[:, None] * normal
    rgb = np.where(s[:, None] < 0, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    return PointCloud.create(xyz, np.tile(normal, (n, 1)), rgb, dtype=torch.float64)


def _sides(img: np.ndarray) -> tuple[float, float]:
    """Of the red and green pixels, the share of red in the left half and of green in the right half."""
    red = (img[..., 0] > 200) & (img[..., 1] < 80)
    green = (img[..., 1] > 200) & (img[..., 0] < 80)
    half = img.shape[1] // 2
    return red[:, :half].sum() / max(red.sum(), 1), green[:, half:].sum() / max(green.sum(), 1)


@pytest.mark.parametrize("azimuth", [90.0, 120.0])  # the x-z plane; a facade the fixed views see edge-on
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_facade_is_seen_face_on_from_the_side_it_faces(azimuth, sign):
    cloud = _facade(azimuth, sign)
    img = render(cloud, size=96, shading=0.0)
    old = render(cloud, DEFAULT_VIEWS[0], size=96, shading=0.0)  # the fixed view every render used to take
    cover = _foreground(img).mean()
    assert cover > 0.55, f"face-on, a 4 x 3 facade fills most of the frame, got {cover:.2f}"
    assert cover > 1.5 * _foreground(old).mean()
    if azimuth == 120.0:
        assert _foreground(old).mean() < 0.15, "the fixed view saw this facade edge-on"
    left_red, right_green = _sides(img)
    assert left_red > 0.97 and right_green > 0.97, "seen from the front, not mirrored from behind"
    second = render_views(cloud, size=96)[1]  # obliquely, from the same side
    assert min(_sides(second)) > 0.97 and _foreground(second).mean() > 0.3


def _y_up_cone(n: int = 4000, seed: int = 0) -> PointCloud:
    """A cone standing on +y (a glTF-style asset): apex at y = 2, base disc of radius 0.6 at y = 0;
    the top third red, the rest grey, one colour per side of the x = 0 plane so a mirror shows."""
    rng = np.random.default_rng(seed)
    r, hgt = 0.6, 2.0
    m = int(n * 0.8)
    u = np.sqrt(rng.uniform(0, 1, m))  # uniform over the lateral area: radius fraction from the apex
    th = rng.uniform(0, 2 * np.pi, m)
    side = np.stack([u * r * np.cos(th), hgt * (1 - u), u * r * np.sin(th)], 1)
    side_n = np.stack([hgt * np.cos(th), np.full(m, r), hgt * np.sin(th)], 1)
    rr = r * np.sqrt(rng.uniform(0, 1, n - m))
    tb = rng.uniform(0, 2 * np.pi, n - m)
    base = np.stack([rr * np.cos(tb), np.zeros(n - m), rr * np.sin(tb)], 1)
    xyz = np.concatenate([side, base])
    nrm = np.concatenate([side_n / np.linalg.norm(side_n, axis=1, keepdims=True), np.tile([0, -1.0, 0], (n - m, 1))])
    grey = np.where(xyz[:, :1] > 0, [0.5, 0.5, 0.7], [0.7, 0.7, 0.5])
    rgb = np.where(xyz[:, 1:2] > hgt * 2 / 3, [1.0, 0.0, 0.0], grey)
    return PointCloud.create(xyz, nrm, rgb, dtype=torch.float64)


def _y_up_to_z_up(cloud: PointCloud) -> PointCloud:
    """The same object turned Z-up as Blender imports a glTF: (x, y, z) -> (x, -z, y)."""
    def turn(a):
        return torch.stack([a[:, 0], -a[:, 2], a[:, 1]], 1)

    return PointCloud(turn(cloud.xyz), turn(cloud.normals), cloud.rgb)


def test_a_y_up_object_with_up_y_renders_as_the_object_turned_z_up():
    cone = _y_up_cone()
    turned = _y_up_to_z_up(cone)
    for up in ("+y", "y", (0.0, 1.0, 0.0), (0.0, 3.0, 0.0)):
        np.testing.assert_array_equal(render(cone, up=up, size=64), render(turned, size=64))
    np.testing.assert_array_equal(render(cone, (75.0, 35.0), up="+y", size=64), render(turned, (75.0, 35.0), size=64))
    assert auto_views(cone, "+y") == auto_views(turned, "+z")
    for a, b in zip(render_views(cone, up="+y", size=48), render_views(turned, up="z", size=48)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(sheet([("c", cone)], up="+y", size=40), sheet([("c", turned)], size=40))
    np.testing.assert_array_equal(sheet([("c", cone, "+y")], size=40), sheet([("c", turned)], size=40))
    # upright: the red tip at the top of the frame; with the default +z the cone lies on its side
    upright, lying = render(cone, up="+y", size=64, shading=0.0), render(cone, size=64, shading=0.0)
    rows = np.nonzero((upright[..., 0] > 200) & (upright[..., 1] < 80))[0]
    assert rows.size and rows.max() < 64 * 0.45
    rows = np.nonzero((lying[..., 0] > 200) & (lying[..., 1] < 80))[0]
    assert rows.size and rows.max() > 64 * 0.45


def test_a_closed_elongated_object_is_seen_three_quarter_on_its_broad_side(sphere):
    """A box long along x: the broad side faces +-y; the first view is 30 deg off it, the second opposite.
    A round object keeps the fixed views."""
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-1, 1, (6000, 3)) * [2.0, 0.5, 0.5]
    face = np.argmax(np.abs(xyz) / [2.0, 0.5, 0.5], axis=1)  # push each point onto its nearest face
    xyz[np.arange(6000), face] = np.sign(xyz[np.arange(6000), face]) * np.array([2.0, 0.5, 0.5])[face]
    nrm = np.zeros_like(xyz)
    nrm[np.arange(6000), face] = np.sign(xyz[np.arange(6000), face])
    box = PointCloud.create(xyz, nrm, np.full_like(xyz, 0.5))
    (az1, el1), (az2, el2) = auto_views(box)
    assert abs(az1 - 120.0) < 3 and abs(az2 - 300.0) < 3 and el1 == el2 == 20.0
    assert auto_views(sphere) == list(DEFAULT_VIEWS)


def test_a_surface_facing_up_is_seen_from_above():
    yy, xx = np.mgrid[-1:1:60j, -1:1:60j]
    xyz = np.stack([xx, yy, 0.1 * np.sin(3 * xx)], -1).reshape(-1, 3)
    nrm = np.stack([-0.3 * np.cos(3 * xx), 0 * xx, np.ones_like(xx)], -1).reshape(-1, 3)
    terrain = PointCloud.create(xyz, nrm)
    assert not is_flat(terrain)
    assert [el for _, el in auto_views(terrain)] == [60.0, 60.0]
    assert [el for _, el in auto_views(terrain, "-z")] == [-60.0, -60.0]  # upside down: seen from below


def test_stray_points_do_not_shrink_the_object(sphere):
    """A sparse reconstruction's outliers: a few points far away leave the frame (and the views) to the object."""
    rng = np.random.default_rng(1)
    far = rng.uniform(-40, 40, (8, 3))
    xyz = np.concatenate([sphere.xyz.numpy(), far])
    strays = PointCloud.create(xyz, np.concatenate([sphere.normals.numpy(), np.tile([0, 0, 1.0], (8, 1))]),
                               np.concatenate([sphere.rgb.numpy(), np.zeros((8, 3))]))
    a, b = _foreground(render(sphere, size=64)), _foreground(render(strays, size=64))
    assert b.mean() > 0.3 and (a == b).mean() > 0.97
    assert auto_views(strays) == auto_views(sphere)


@pytest.mark.parametrize("up, want", [("z", (0, 0, 1)), ("+Y", (0, 1, 0)), (" -x ", (-1, 0, 0)), ("-z", (0, 0, -1)),
                                      ((0, 0, 5), (0, 0, 1)), ("0,-2,0", (0, -1, 0)), (None, (0, 0, 1))])
def test_parse_up_and_its_frame(up, want):
    u = parse_up(up)
    np.testing.assert_allclose(u, want)
    R = up_frame(up)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_array_equal(R[:, 2], u)  # exact: an axis up gives a matrix of 0 and +-1
    assert set(np.unique(R)) <= {-1.0, 0.0, 1.0}


def test_up_frame_of_any_vector_is_a_rotation_onto_it():
    for v in np.random.default_rng(0).normal(size=(20, 3)):
        R = up_frame(v)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(R[:, 2], v / np.linalg.norm(v), atol=1e-12)
    np.testing.assert_array_equal(up_frame("+y"), [[1, 0, 0], [0, 0, 1], [0, -1, 0]])  # x stays, y becomes -z


@pytest.mark.parametrize("bad", ["w", "", "+", "up", "0,0,0", (0, 0, 0), (1, 2), "1,2,x", (np.nan, 0, 1), [[1, 0]],
                                 object()])
def test_a_bad_up_is_a_config_error_naming_it(sphere, bad):
    for call in (lambda: render(sphere, up=bad), lambda: render_views(sphere, up=bad), lambda: auto_views(sphere, bad),
                 lambda: sheet([("a", sphere)], up=bad), lambda: sheet([("a", sphere, bad)])):
        with pytest.raises(ConfigError, match="up must be"):
            call()
    with pytest.raises(ConfigError, match="--up must be"):
        parse_up(bad, "--up")


def test_up_for_file():
    assert [up_for_file(p) for p in ("a.glb", "B.GLTF", "c.obj", "d.ply", "e.pcd", "f.stl", "g.off", "h.png", None)] \
        == ["+y", "+y", "+y", "+z", "+z", "+z", "+z", "+z", "+z"]
    assert up_for_file("sparse/0/points3D.txt") == "-y" and up_for_file("points3D.bin") == "-y"


def test_up_from_cameras():
    from pointstyle.capture import Camera

    def cam(yaw, pitch, roll=0.0):  # a level camera (world up is -y here), turned and tilted down at the object
        cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
        Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])  # about the world's (down) y axis
        Rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])  # tilted
        Rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])  # rolled
        return Camera(K=np.eye(3), R=Rz @ Rx @ Ry.T, t=np.zeros(3), width=4, height=4)

    orbit = [cam(y, 0.3) for y in np.linspace(0, 2 * np.pi, 12, endpoint=False)]
    np.testing.assert_allclose(up_from_cameras(orbit), [0, -1, 0], atol=1e-9)
    arc = [cam(y, 0.3 + 0.1 * (i % 2)) for i, y in enumerate(np.radians(np.linspace(-35, 35, 8)))]
    assert -np.asarray(arc[0].R)[1] @ [0, -1, 0] < 0.96  # each photo's up leans towards the object ...
    np.testing.assert_allclose(up_from_cameras(arc), [0, -1, 0], atol=1e-9)  # ... the level rights do not
    ahead = [cam(0.0, 0.3), cam(0.0, 0.3, roll=0.02), cam(0.0, 0.3, roll=-0.02)]  # all one way: the mean up
    np.testing.assert_allclose(up_from_cameras(ahead), -np.asarray(ahead[0].R)[1], atol=1e-3)
    flipped = orbit + [Camera(K=np.eye(3), R=np.diag([1.0, -1, -1]) @ c.R, t=np.zeros(3), width=4, height=4)
                       for c in orbit]
    with pytest.raises(ConfigError, match="up"):
        up_from_cameras(flipped)
    with pytest.raises(ConfigError, match="up"):
        up_from_cameras([])


def test_sheet_columns_take_their_own_up_and_views(sphere):
    cone = _y_up_cone(1500)
    views = [(10.0, 5.0), (100.0, 40.0)]
    img = sheet([("a", cone, "+y", views), ("b", sphere)], size=40)
    np.testing.assert_array_equal(img[22:62, 0:40], render(cone, views[0], up="+y", size=40))
    np.testing.assert_array_equal(img[62:102, 0:40], render(cone, views[1], up="+y", size=40))
    np.testing.assert_array_equal(img[22:62, 40:80], render(sphere, size=40))
    with pytest.raises(ConfigError, match="views"):
        sheet([("a", cone, None, views[:1]), ("b", sphere)], size=40)


def test_sheet_columns_share_the_first_objects_views(sphere):
    """By default every column with the same up is seen from the first 3-D column's views (a content and
    its results alike; an image column is seen from above); a column with another up takes its own."""
    facade, cone = _facade(120.0, n=2000), _y_up_cone(1500)
    image = image_to_cloud(_quadrant_image())
    img = sheet([("img", image), ("facade", facade), ("sphere", sphere), ("cone", cone, "+y")], size=40)
    v = auto_views(facade)
    assert v != auto_views(sphere)
    np.testing.assert_array_equal(img[22:62, 0:40], render(image, size=40))
    for j, (c, u, vs) in enumerate([(facade, None, v), (sphere, None, v), (cone, "+y", auto_views(cone, "+y"))], 1):
        np.testing.assert_array_equal(img[22:62, 40 * j:40 * j + 40], render(c, vs[0], up=u, size=40))
        np.testing.assert_array_equal(img[62:102, 40 * j:40 * j + 40], render(c, vs[1], up=u, size=40))
