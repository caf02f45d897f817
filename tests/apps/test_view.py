"""apps/view: ``pointstyle view`` pages, checked in a real browser.

Every page test loads the page in headless Chromium (software WebGL: SwiftShader),
takes a screenshot and counts the result's colours in it: a cloud and a mesh
coloured half one colour, half another (mid-range values, so a colour-space
conversion on the way would show: a stored 200 must show as 200), a textured GLB
whose texture holds the two colours (no vertex colours: a broken texture path
shows white), and the page served over http. Without Chromium these tests skip,
unless ``POINTSTYLE_REQUIRE_BROWSER=1`` (CI sets it), where they fail.
"""

from __future__ import annotations

import base64
import io
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

import pointstyle
from pointstyle import PointCloud
from pointstyle.apps import view
from pointstyle.apps.cli import main
from pointstyle.errors import ConfigError, InputFileNotFoundError, OutputExistsError
from pointstyle.mesh import Mesh

ROOT = Path(__file__).resolve().parents[2]

RED = (200, 40, 40)  # the result's two colours, away from 0 and 255
BLUE = (40, 60, 200)
GREEN = (60, 170, 70)  # the style image's
WHITE = (255, 255, 255)
SIZE = (800, 600)  # the browser window; the style panel takes min(32vw, 420px) = 256 px of it
PANEL = 256

# ---------------------------------------------------------------------------- the browser
#: what makes headless Chromium draw WebGL on a machine without a GPU, and fetch nothing
CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--hide-scrollbars", "--force-device-scale-factor=1", "--no-first-run", "--no-default-browser-check",
                  "--disable-extensions", "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
                  "--virtual-time-budget=20000")


@pytest.fixture(scope="session")
def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        exe = shutil.which(name)
        if exe:
            return exe
    why = "headless Chromium is not installed (Debian: apt-get install chromium)"
    if os.environ.get("POINTSTYLE_REQUIRE_BROWSER", "") == "1":
        pytest.fail(f"{why}, and POINTSTYLE_REQUIRE_BROWSER=1 requires it")
    pytest.skip(why)


def screenshot(chromium: str, url: str, png: Path, size=SIZE) -> np.ndarray:
    """The page at ``url`` as an ``(H, W, 3)`` uint8 screenshot (also written to ``png``)."""
    profile = png.parent / f"{png.stem}-profile"
    cmd = [chromium, *CHROMIUM_FLAGS, f"--window-size={size[0]},{size[1]}", f"--user-data-dir={profile}",
           f"--screenshot={png}", url]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0 and png.is_file(), f"chromium failed ({proc.returncode}): {proc.stderr[-2000:]}"
    shutil.rmtree(profile, ignore_errors=True)
    return np.asarray(Image.open(png).convert("RGB"))


def near(img: np.ndarray, colour, tol: int = 10) -> np.ndarray:
    return (np.abs(img.astype(np.int64) - np.asarray(colour)) <= tol).all(-1)


def check_view(img: np.ndarray, colours=(RED, BLUE), style: bool = True) -> dict:
    """Assert that the 3-D view shows the object centred, filling the view, in exactly ``colours``
    (each on at least 5 % of the view; together at least 85 % of the object's pixels), and, with
    ``style``, the style image beside it. Returns the counts."""
    h, w = img.shape[:2]
    vw = w - PANEL if style else w
    canvas = img[40:h - 40, :vw]  # between the heading and the tools
    obj = ~near(canvas, WHITE, 12)
    counts = {c: int(near(canvas, c).sum()) for c in colours}
    n = int(obj.sum())
    area = canvas.shape[0] * canvas.shape[1]
    assert n > 0.15 * area, f"the object covers {n} of {area} pixels: blank?"
    for c, k in counts.items():
        assert k > 0.05 * area, f"colour {c}: {k} pixels of {area} ({counts}, object {n})"
    assert sum(counts.values()) > 0.85 * n, f"the object's pixels are not its colours: {counts} of {n} (grey?)"
    ys, xs = np.nonzero(obj)
    cx, cy = xs.mean() / canvas.shape[1], ys.mean() / canvas.shape[0]
    assert abs(cx - 0.5) < 0.1 and abs(cy - 0.5) < 0.1, f"object centred at {cx:.2f}, {cy:.2f} of the view"
    fill = max((xs.max() - xs.min()) / canvas.shape[1], (ys.max() - ys.min()) / canvas.shape[0])
    assert fill > 0.7, f"the object spans {fill:.2f} of the view"
    if style:
        side = int(near(img[:, vw:], GREEN, 3).sum())
        assert side > 0.5 * PANEL * PANEL * 0.8, f"the style image: {side} green pixels beside the view"
    return counts


# ---------------------------------------------------------------------------- test objects
#: screen right in the viewer's first view (azimuth 30 degrees, z up; pointstyle.render's first view)
RIGHT = np.array([-np.sin(np.radians(30)), np.cos(np.radians(30)), 0.0])


def half_coloured(xyz: np.ndarray) -> np.ndarray:
    """RED on the left half of the first view, BLUE on the right, as 0-1 floats."""
    return np.where((xyz @ RIGHT < 0)[:, None], np.array(RED) / 255.0, np.array(BLUE) / 255.0)


@pytest.fixture()
def red_blue_cloud() -> PointCloud:
    import trimesh

    xyz, _ = trimesh.sample.sample_surface_even(trimesh.creation.icosphere(subdivisions=4), 6000, seed=0)
    xyz = np.asarray(xyz)
    return PointCloud.create(xyz, xyz / np.linalg.norm(xyz, axis=1, keepdims=True), half_coloured(xyz))


def sphere_grid(n_lat: int = 24, n_lon: int = 48) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A latitude-longitude unit sphere: vertices, faces and per-vertex UVs (u = longitude / 360,
    the seam's column doubled so each vertex has one UV)."""
    lat = np.linspace(0, np.pi, n_lat + 1)
    lon = np.linspace(0, 2 * np.pi, n_lon + 1)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    v = np.stack([np.sin(la) * np.cos(lo), np.sin(la) * np.sin(lo), np.cos(la)], -1).reshape(-1, 3)
    uv = np.stack([lo / (2 * np.pi), 1 - la / np.pi], -1).reshape(-1, 2)
    idx = np.arange(len(v)).reshape(n_lat + 1, n_lon + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    return v, faces, uv


def two_colour_texture() -> Image.Image:
    """BLUE, and RED on longitudes 30-210 degrees (u of :func:`sphere_grid`): the right half of the first
    view (azimuth 30) red, the left half blue."""
    tex = np.zeros((36, 72, 3), dtype=np.uint8)  # 5 degrees a column
    tex[:] = BLUE
    tex[:, 6:42] = RED
    return Image.fromarray(tex)


@pytest.fixture()
def style_png(tmp_path) -> Path:
    p = tmp_path / "style.png"
    Image.fromarray(np.full((48, 48, 3), GREEN, dtype=np.uint8)).save(p)
    return p


@pytest.fixture(params=["glb", "obj"])
def textured_file(request, tmp_path) -> Path:
    """The textured sphere as a GLB (the texture embedded) or an OBJ (its MTL and PNG beside it)."""
    import trimesh

    v, f, uv = sphere_grid()
    tex = two_colour_texture()
    tm = trimesh.Trimesh(v, f, visual=trimesh.visual.TextureVisuals(uv=uv, image=tex), process=False)
    p = tmp_path / f"textured.{request.param}"
    pointstyle.save(tm, p)
    return p


def page_data(html: str) -> dict:
    m = re.search(r'<script type="application/json" id="pointstyle-data">(.*?)</script>', html, re.S)
    return json.loads(m.group(1))


def decode(b64: str, dtype) -> np.ndarray:
    return np.frombuffer(base64.b64decode(b64), dtype=dtype)


# ---------------------------------------------------------------------------- in the browser
def test_a_cloud_shows_its_colours_beside_the_style(chromium, tmp_path, red_blue_cloud, style_png):
    out = view.write_html(red_blue_cloud, tmp_path / "cloud.html", style_png)
    img = screenshot(chromium, out.resolve().as_uri(), tmp_path / "cloud.png")
    check_view(img)


def test_a_mesh_file_shows_its_vertex_colours(chromium, tmp_path, style_png):
    import trimesh

    tm = trimesh.creation.icosphere(subdivisions=4)
    rgb = np.round(half_coloured(tm.vertices) * 255)
    tm.visual.vertex_colors = np.concatenate([rgb, np.full((len(rgb), 1), 255)], 1).astype(np.uint8)
    p = tmp_path / "mesh.ply"
    tm.export(p)
    assert main(["view", str(p), "--style", str(style_png), "--html", str(tmp_path / "mesh.html")]) == 0
    data = page_data((tmp_path / "mesh.html").read_text())
    assert data["kind"] == "mesh" and data["index"] is not None
    img = screenshot(chromium, (tmp_path / "mesh.html").resolve().as_uri(), tmp_path / "mesh.png")
    check_view(img)


def test_a_textured_mesh_shows_its_texture(chromium, tmp_path, textured_file, style_png, capsys):
    """The two colours come only from the mesh's texture (embedded in the GLB; the OBJ's PNG, inlined
    in the page): a texture that fails to load or a UV map read wrong shows white or one colour, and
    fails here."""
    assert main(["view", str(textured_file), "--style", str(style_png), "--html", str(tmp_path / "tex.html")]) == 0
    assert "wrote" in capsys.readouterr().out
    data = page_data((tmp_path / "tex.html").read_text())
    assert data["color"] is None and data["texture"].startswith("data:image/png;base64,")
    img = screenshot(chromium, (tmp_path / "tex.html").resolve().as_uri(), tmp_path / "tex.png")
    check_view(img)


def test_a_y_up_glb_stands_up_in_the_first_view_and_up_overrides_it(chromium, tmp_path):
    """A cone along +y (the glTF convention), its tip half RED, its base half BLUE: by default (the
    file's +y) the red stands above the blue; with ``--up z`` it lies on its side."""
    import trimesh

    tm = trimesh.creation.cone(radius=0.5, height=2.0, sections=48)
    tm.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # +z -> +y
    y = np.asarray(tm.vertices)[:, 1]
    tm = tm.subdivide().subdivide()
    top = np.asarray(tm.vertices)[:, 1] > (y.min() + y.max()) / 2
    rgb = np.where(top[:, None], RED, BLUE)
    tm.visual.vertex_colors = np.concatenate([rgb, np.full((len(rgb), 1), 255)], 1).astype(np.uint8)
    p = tmp_path / "cone.glb"
    pointstyle.save(tm, p)

    def offset(extra: list[str], name: str) -> tuple[float, float]:
        """(down, across): where the blue half lies from the red, in view sizes."""
        out = tmp_path / f"{name}.html"
        assert main(["view", str(p), "--html", str(out), *extra]) == 0
        img = screenshot(chromium, out.resolve().as_uri(), tmp_path / f"{name}.png")
        canvas = img[40:img.shape[0] - 40]
        red, blue = np.nonzero(near(canvas, RED, 40)), np.nonzero(near(canvas, BLUE, 40))
        assert len(red[0]) > 500 and len(blue[0]) > 500, (len(red[0]), len(blue[0]))
        return ((blue[0].mean() - red[0].mean()) / canvas.shape[0], abs(blue[1].mean() - red[1].mean()) / canvas.shape[1])

    down, across = offset([], "default")
    assert down > 0.15 and across < 0.05  # upright: the tip above the base
    down, across = offset(["--up", "z"], "zup")
    assert across > 0.2 and across > 2 * abs(down)  # on its side


def test_a_texture_with_a_seam_and_wrapped_uvs(chromium, tmp_path):
    """A mesh whose corners of one vertex have different UVs (a seam: drawn face by face), some of
    them one whole turn off (u + 1: the same texel, as pointstyle reads UVs, mod 1)."""
    v, f, uv = sphere_grid()
    corner = uv[f].copy()
    corner[::3, :, 0] += 1.0
    m = Mesh(v, f, corner_uv=corner, texture=np.asarray(two_colour_texture(), dtype=np.float64) / 255.0)
    assert m.vertex_uv() is None
    out = view.write_html(m, tmp_path / "seam.html")
    assert page_data(out.read_text())["index"] is None
    img = screenshot(chromium, out.resolve().as_uri(), tmp_path / "seam.png")
    check_view(img, style=False)


def test_the_served_page(chromium, tmp_path, red_blue_cloud, style_png):
    with view.serve(red_blue_cloud, style_png, port=0, open_browser=False, block=False, quiet=True) as server:
        assert re.fullmatch(r"http://127\.0\.0\.1:\d+/", server.url) and server.port > 0
        with urllib.request.urlopen(server.url, timeout=30) as r:
            assert r.status == 200 and r.headers["Content-Type"].startswith("text/html")
            assert r.read().decode() == view.page(red_blue_cloud, style_png).html  # the --html page, byte for byte
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(server.url + "three.js", timeout=30)
        assert err.value.code == 404  # one page, nothing else to fetch
        img = screenshot(chromium, server.url, tmp_path / "served.png")
    check_view(img)
    with pytest.raises(OSError):  # closed: the port is free, nothing answers
        urllib.request.urlopen(server.url, timeout=5)


# ---------------------------------------------------------------------------- the page itself
def test_the_page_is_self_contained(tmp_path, red_blue_cloud, style_png):
    html = view.page(red_blue_cloud, style_png).html
    assert not re.search(r"<(script|img|link|iframe)[^>]+(src|href)=", html, re.I)  # nothing loaded by URL
    imports = json.loads(re.search(r'<script type="importmap">(.*?)</script>', html, re.S).group(1))["imports"]
    vendored = ROOT / "pointstyle/apps/viewer/three"
    assert base64.b64decode(imports["three"].split(",", 1)[1]) == (vendored / "three.module.min.js").read_bytes()
    assert base64.b64decode(imports["three/addons/controls/OrbitControls.js"].split(",", 1)[1]) == \
        (vendored / "OrbitControls.js").read_bytes()
    data = page_data(html)
    assert data["style"]["src"].startswith("data:image/png;base64,")
    style = np.asarray(Image.open(io.BytesIO(base64.b64decode(data["style"]["src"].split(",", 1)[1]))))
    assert style.shape == (48, 48, 3) and (style == GREEN).all()
    xyz = decode(data["position"], np.float32).reshape(-1, 3)
    rgb = decode(data["color"], np.uint8).reshape(-1, 3)
    assert len(xyz) == len(red_blue_cloud)
    want = np.round(red_blue_cloud.rgb.numpy().astype(np.float64) * 255)
    assert (rgb == want).all()
    c = red_blue_cloud.xyz.numpy().astype(np.float64)
    np.testing.assert_allclose(xyz, c - (c.max(0) + c.min(0)) / 2, atol=1e-6)
    assert 0.01 < data["spacing"] < 0.1


def test_vendored_three_is_unmodified():
    """The files are the npm registry's three@0.170.0 (their sha256 in viewer/three/README.md)."""
    import hashlib

    folder = ROOT / "pointstyle/apps/viewer/three"
    table = (folder / "README.md").read_text()
    for name in ("three.module.min.js", "OrbitControls.js", "LICENSE"):
        digest = hashlib.sha256((folder / name).read_bytes()).hexdigest()
        assert re.search(rf"`{re.escape(name)}`.*{digest}", table), name
    assert "MIT" in (folder / "LICENSE").read_text()
    assert f"three@{view.THREE_VERSION}" in table
    revision = f'const t="{view.THREE_VERSION.split(".")[1]}"'.encode()  # three's REVISION, first in the file
    assert revision in (folder / "three.module.min.js").read_bytes()[:400]


def test_a_large_cloud_is_subsampled_and_says_so(tmp_path, capsys):
    g = torch.Generator().manual_seed(0)
    xyz = torch.randn(5000, 3, generator=g, dtype=torch.float64)
    cloud = PointCloud.create(xyz, xyz / xyz.norm(dim=1, keepdim=True), torch.rand(5000, 3, generator=g,
                                                                                     dtype=torch.float64))
    pointstyle.save(cloud, tmp_path / "big.ply")
    assert main(["view", str(tmp_path / "big.ply"), "--html", str(tmp_path / "big.html"), "--max-points", "1000"]) == 0
    out = capsys.readouterr().out
    assert "1,000 of 5,000 points shown" in out
    data = page_data((tmp_path / "big.html").read_text())
    assert len(decode(data["position"], np.float32)) == 3 * 1000
    assert any("1,000 of 5,000 points shown" in line for line in data["info"])  # on the page too
    assert "5,000 points" in data["title"]
    # the default cap, on the page of a small cloud: no note
    pg = view.page(cloud)
    assert pg.notes == [] and len(decode(page_data(pg.html)["position"], np.float32)) == 3 * 5000
    with pytest.raises(ConfigError, match="max_points"):
        view.page(cloud, max_points=0)


def test_mesh_colours_of_every_kind(tmp_path, monkeypatch, capsys):
    """Face colours (each face its own three vertices), no colours (grey, shaded from the start), and a
    mesh of more faces than a page holds (its surface samples, said on the page and on stdout)."""
    import trimesh

    tm = trimesh.creation.icosphere(subdivisions=2)
    face_rgb = np.round(half_coloured(tm.triangles_center) * 255).astype(np.uint8)
    tm.visual.face_colors = np.concatenate([face_rgb, np.full((len(face_rgb), 1), 255, np.uint8)], 1)
    data = page_data(view.page(tm).html)
    assert data["kind"] == "mesh" and data["index"] is None and "face colours" in data["title"]
    assert (decode(data["color"], np.uint8).reshape(-1, 3) == np.repeat(face_rgb, 3, axis=0)).all()
    corners = decode(data["position"], np.float32).reshape(-1, 3)
    np.testing.assert_allclose(corners, tm.vertices[tm.faces].reshape(-1, 3), atol=1e-6)  # its box is centred on 0
    bare = trimesh.creation.icosphere(subdivisions=2)
    bare.export(tmp_path / "bare.stl")
    data = page_data(view.page(tmp_path / "bare.stl").html)
    assert data["color"] is None and data["texture"] is None and data["shade"] is True
    monkeypatch.setattr(view, "MAX_FACES", 100)
    assert main(["view", str(tmp_path / "bare.stl"), "--html", str(tmp_path / "big.html"),
                 "--max-points", "500"]) == 0
    assert "320 faces, more than a page holds (100): shown as 500 surface samples" in capsys.readouterr().out
    data = page_data((tmp_path / "big.html").read_text())
    assert data["kind"] == "points" and len(decode(data["position"], np.float32)) == 3 * 500
    assert "shown as 500 surface samples" in data["title"] and data["info"]


def test_a_style_result_shows_its_mesh(tmp_path, style_png):
    import trimesh

    tm = trimesh.creation.icosphere(subdivisions=2)
    result = pointstyle.stylize(tm, str(style_png), method="reinhard")
    assert result.mesh is not None
    data = page_data(view.page(result, style_png).html)
    assert data["kind"] == "mesh"
    want = np.round(np.asarray(result.mesh.visual.vertex_colors)[:, :3]).astype(np.uint8)
    assert (decode(data["color"], np.uint8).reshape(-1, 3) == want).all()
    assert len(decode(data["index"], np.uint32)) == 3 * len(tm.faces)


def test_a_cloud_style_is_shown_rendered(tmp_path, red_blue_cloud):
    data = page_data(view.page(red_blue_cloud, red_blue_cloud).html)
    assert "rendered" in data["style"]["caption"]
    img = np.asarray(Image.open(io.BytesIO(base64.b64decode(data["style"]["src"].split(",", 1)[1]))))
    assert near(img, RED, 60).sum() > 1000 and near(img, BLUE, 60).sum() > 1000


def test_the_package_face(tmp_path, red_blue_cloud):
    assert pointstyle.view is view.view
    out = pointstyle.view(red_blue_cloud, html=tmp_path / "v.html")
    assert out == tmp_path / "v.html" and out.read_text().startswith("<!doctype html>")
    with pytest.raises(OutputExistsError):
        pointstyle.view(red_blue_cloud, html=tmp_path / "v.html")
    with pytest.raises(pointstyle.errors.UnknownSettingError, match="port"):
        pointstyle.view(red_blue_cloud, html=tmp_path / "w.html", port=1)


# ---------------------------------------------------------------------------- bad input (CLI)
def test_a_missing_result(tmp_path, capsys):
    assert main(["view", str(tmp_path / "nope.ply"), "--html", str(tmp_path / "v.html")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pointstyle: error: RESULT: ") and "nope.ply: no such file" in err
    assert not (tmp_path / "v.html").exists()
    with pytest.raises(InputFileNotFoundError):
        view.page(tmp_path / "nope.glb")


@pytest.mark.parametrize("name, content, says", [
    ("garbage.ply", b"this is not a ply file\n", "not a PLY file"),
    ("empty.glb", b"", "empty"),
    ("garbage.glb", b"glTF\x02\x00\x00\x00garbage", "cannot read mesh"),
    ("notes.txt", b"1 2 3\n", "unknown extension"),
])
def test_an_unreadable_result(tmp_path, capsys, name, content, says):
    (tmp_path / name).write_bytes(content)
    assert main(["view", str(tmp_path / name), "--html", str(tmp_path / "v.html")]) == 2
    err = capsys.readouterr().err
    assert says in err and name in err and err.count("\n") == 1
    assert not (tmp_path / "v.html").exists()


def test_a_missing_style(tmp_path, red_blue_cloud, capsys):
    pointstyle.save(red_blue_cloud, tmp_path / "c.ply")
    assert main(["view", str(tmp_path / "c.ply"), "--style", str(tmp_path / "s.png"),
                 "--html", str(tmp_path / "v.html")]) == 2
    err = capsys.readouterr().err
    assert "--style: " in err and "s.png: no such file" in err


def test_html_outputs_are_checked_first(tmp_path, red_blue_cloud, capsys):
    pointstyle.save(red_blue_cloud, tmp_path / "c.ply")
    target = tmp_path / "v.html"
    target.write_text("keep me")
    assert main(["view", str(tmp_path / "c.ply"), "--html", str(target)]) == 2
    assert "exists already" in capsys.readouterr().err and target.read_text() == "keep me"
    # checked before the input is read: a missing input is not the error reported
    assert main(["view", str(tmp_path / "missing.ply"), "--html", str(target)]) == 2
    assert "exists already" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "c.ply"), "--html", str(target), "--force"]) == 0
    assert target.read_text().startswith("<!doctype html>")
    assert main(["view", str(tmp_path / "c.ply"), "--html", str(tmp_path / "v.png")]) == 2
    assert "expected one of .html, .htm" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "c.ply"), "--html", str(tmp_path / "no" / "v.html")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "c.ply"), "--html", str(tmp_path / "w.html"), "--port", "9000"]) == 2
    assert "--port" in capsys.readouterr().err and not (tmp_path / "w.html").exists()
    assert main(["view", str(tmp_path / "c.ply"), "--html", str(tmp_path / "w.html"), "--max-points", "0"]) == 2
    assert "--max-points" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.ply", "v.html"]  # no temporary files left


# ---------------------------------------------------------------------------- ports
@pytest.fixture()
def busy_port():
    """A port something else listens on."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    yield s.getsockname()[1]
    s.close()


def test_a_named_port_in_use_is_an_error(red_blue_cloud, busy_port, tmp_path, capsys):
    with pytest.raises(ConfigError, match=f"--port {busy_port}: .*in use"):
        view.serve(red_blue_cloud, port=busy_port, open_browser=False, block=False, quiet=True)
    pointstyle.save(red_blue_cloud, tmp_path / "c.ply")
    assert main(["view", str(tmp_path / "c.ply"), "--port", str(busy_port), "--no-browser"]) == 2
    assert f"--port {busy_port}" in capsys.readouterr().err
    for bad in (-1, 70000):
        assert main(["view", str(tmp_path / "c.ply"), "--port", str(bad), "--no-browser"]) == 2
        assert "--port must be a port number" in capsys.readouterr().err


def test_the_default_port_in_use_takes_the_next(red_blue_cloud, busy_port, monkeypatch, capsys):
    monkeypatch.setattr(view, "DEFAULT_PORT", busy_port)
    with view.serve(red_blue_cloud, open_browser=False, block=False) as server:
        assert busy_port < server.port < busy_port + view.PORT_TRIES
        with urllib.request.urlopen(server.url, timeout=30) as r:
            assert r.status == 200
    out = capsys.readouterr().out
    assert f"port {busy_port} is in use; serving on port {server.port} instead" in out
    assert f"on {server.url}" in out
    monkeypatch.setattr(view, "PORT_TRIES", 1)
    with pytest.raises(ConfigError, match="all in use"):
        view.serve(red_blue_cloud, open_browser=False, block=False, quiet=True)


def test_the_browser_is_opened_on_the_page(red_blue_cloud, monkeypatch):
    import webbrowser

    opened = []
    monkeypatch.setattr(webbrowser, "open", lambda url, *a, **k: opened.append(url) or True)
    with view.serve(red_blue_cloud, port=0, block=False, quiet=True) as server:
        pass
    assert opened == [server.url]


def test_the_cli_serves_until_ctrl_c(tmp_path, red_blue_cloud, style_png):
    pointstyle.save(red_blue_cloud, tmp_path / "c.ply")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "pointstyle.apps.cli", "view", str(tmp_path / "c.ply"), "--style",
                             str(style_png), "--port", "0", "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        url = re.search(r"on (http://127\.0\.0\.1:\d+/) \(Ctrl-C to stop\)", line)
        assert url, line + proc.stderr.read() if proc.poll() is not None else line
        with urllib.request.urlopen(url.group(1), timeout=30) as r:
            body = r.read().decode()
        assert body == view.page(tmp_path / "c.ply", style_png, names=("RESULT", "--style")).html
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert out.strip().endswith("stopped")
