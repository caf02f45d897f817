"""``pointstyle view``: a result in the browser, in 3-D, beside its style image.

    pointstyle view RESULT [--style STYLE] [--html OUT.html [--force]] [--port N] [--no-browser]
                    [--max-points N]

One page shows a cloud (anything :func:`pointstyle.load` reads) or a mesh (a
file :func:`pointstyle.io.load_mesh` reads: GLB / GLTF / OBJ / OFF / STL, a PLY
with faces; vertex colours, face colours or a texture through its UV map) with
orbit controls, and the style beside it. The page is drawn by three.js, which
ships inside the package (``pointstyle/apps/viewer/three/``: the npm registry's
three@0.170.0, unmodified, MIT); the page inlines it, the data and the style
image, so it opens from ``file://`` with no server and fetches nothing, and can
be sent to someone as one file.

- ``--html OUT.html`` writes that page (atomically; an existing file is kept
  unless ``--force``).
- Otherwise the same page is served on ``http://127.0.0.1:PORT/`` (python's
  ``http.server``) until Ctrl-C, and the user's browser is opened on it
  (``webbrowser``; ``--no-browser`` does not). ``PORT`` is :data:`DEFAULT_PORT`
  (8765) or, when that one is in use, the next free one of the
  :data:`PORT_TRIES` after it, which is said on stdout. A port named with
  ``--port`` is used or refused: one in use is an error (exit 2), never
  silently replaced. ``--port 0`` takes any free port.

What the page shows:

- **A cloud** as round splats ``3 x`` its point spacing across
  (:func:`pointstyle.ops.geometry.point_spacing`; a slider scales them), so a
  surface reads closed; each is a sphere in depth, so where splats overlap a
  pixel shows the nearest point's colour (as :func:`pointstyle.render.render`). A cloud of more than ``max_points`` points
  (:data:`MAX_POINTS`, 300 000; ``--max-points``) is shown as a seeded random
  subsample of that many: the page and stdout say so ("300,000 of 1,000,000
  points shown").
- **A mesh** with its faces, coloured by its texture (a GLB's embedded image,
  an OBJ's material), else its vertex colours, else its face colours, else
  light grey; unlit, so a colour on the screen is the colour in the file (the
  "shading" box adds a mild head light; on from the start for a mesh without
  colours). A texture over :data:`MAX_TEXTURE` pixels a side is shown reduced
  to it; a mesh of more than :data:`MAX_FACES` faces is shown as ``max_points``
  surface samples (both said on the page and on stdout).
- **The style** (``--style``: an image, shown as pointstyle reads it, at most
  :data:`MAX_STYLE_SIDE` pixels a side; a cloud or mesh style is shown as
  pointstyle's render of it) on the right.
- Colours pass through unchanged (three.js colour management off, linear
  output): a stored 200 shows as 200. The first view is the one of
  :func:`pointstyle.render.render` (z up, azimuth 30 degrees, elevation 20; a
  flat, image-like cloud from straight above), at the distance where every point
  is in the frame; R or "reset view" goes back to it.

The Python API: :func:`page` builds the page, :func:`write_html` writes it,
:func:`serve` serves it (``block=False`` gives back a running
:class:`ViewServer` to ``close()``), and :func:`view` (``pointstyle.view``) is
either, as the CLI.
"""

from __future__ import annotations

import argparse
import base64
import errno
import io as _io
import json
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Union

__all__ = ["page", "write_html", "serve", "view", "Page", "ViewServer", "MAX_POINTS", "MAX_FACES", "MAX_TEXTURE",
           "MAX_STYLE_SIDE", "DEFAULT_PORT", "PORT_TRIES", "HTML_EXTS", "THREE_VERSION"]

#: a cloud of more points is shown as a seeded random subsample of this many (``max_points``, ``--max-points``)
MAX_POINTS = 300_000
#: a mesh of more faces is shown as ``max_points`` surface samples
MAX_FACES = 1_000_000
#: a texture is shown at most this many pixels a side (WebGL's usual limit is 4096 to 16384)
MAX_TEXTURE = 4096
#: the style image, at most this many pixels a side
MAX_STYLE_SIDE = 1024
#: where ``serve`` listens unless told (the next free one of :data:`PORT_TRIES` when it is in use)
DEFAULT_PORT = 8765
PORT_TRIES = 20
HTML_EXTS = (".html", ".htm")
#: the vendored three.js (``viewer/three/``: the npm registry's release, unmodified)
THREE_VERSION = "0.170.0"

PathLike = Union[str, "os.PathLike[str]"]

_VIEWER = "viewer"  # beside this module: page.html, view.js, three/ (vendored)


@dataclass
class Page:
    """A viewer page: ``html`` (the whole self-contained page), ``title`` (what it shows, one line)
    and ``notes`` (what was reduced to fit the page, one line each; empty when nothing was)."""

    html: str
    title: str
    notes: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------- the page
def _asset(*parts: str) -> bytes:
    """A file of ``viewer/`` (shipped in the wheel: pyproject's package-data)."""
    return Path(__file__).resolve().parent.joinpath(_VIEWER, *parts).read_bytes()


def _data_url(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _b64(array: Any) -> str:
    import numpy as np

    return base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")


def _png(image: Any) -> bytes:
    from PIL import Image

    buf = _io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return buf.getvalue()


def _check_max_points(max_points: Any, what: str = "max_points") -> int:
    from ..errors import ConfigError

    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 1:
        raise ConfigError(f"{what} must be a positive number of points, got {max_points!r}")
    return max_points


def _named(fn: Callable[[], Any], name: str) -> Any:
    """``fn()``, a pointstyle error it raises prefixed with ``name`` (the argument or option)."""
    from ..errors import PointstyleError

    try:
        return fn()
    except PointstyleError as exc:
        raise type(exc)(f"{name}: {exc}") from exc


def _unwrap(obj: Any) -> Any:
    """A :class:`~pointstyle.StyleResult`'s mesh when it has one, else its cloud; anything else as given."""
    if all(hasattr(obj, a) for a in ("cloud", "mesh", "summary")):
        return obj.mesh if obj.mesh is not None else obj.cloud
    return obj


def _read(obj: Any, name: str) -> tuple[Any, Any, str]:
    """``(cloud, mesh, label)``: exactly one of cloud and mesh is set."""
    from .. import io
    from ..mesh import is_mesh

    obj = _unwrap(obj)
    if isinstance(obj, (str, os.PathLike)):
        p = Path(obj)
        label = p.name
        if io.is_mesh_input(p):
            return None, io.as_mesh(p, name), label
        return _named(lambda: io.load(p), name), None, label
    if is_mesh(obj):
        return None, io.as_mesh(obj, name), name
    return io.as_cloud(obj, name), None, name


def _cloud_data(cloud: Any, max_points: int, label: str, notes: list[str]) -> dict[str, Any]:
    import numpy as np

    from ..grid import is_flat
    from ..ops.geometry import point_spacing

    n = len(cloud)
    shown = cloud.subsample(max_points, seed=0) if n > max_points else cloud
    if n > max_points:
        notes.append(f"{label}: {len(shown):,} of {n:,} points shown (a seeded random subsample; "
                     f"at most {max_points:,}, --max-points)")
    xyz, _, rgb = shown.numpy()
    xyz = xyz.astype(np.float64)
    centre = (xyz.max(0) + xyz.min(0)) / 2  # in float64: a survey cloud far from the origin stays exact
    xyz = xyz - centre
    spacing = point_spacing(xyz) if len(xyz) > 2 else float(np.abs(xyz).max() or 1.0) / 10
    rgb8 = np.round(np.asarray(rgb, dtype=np.float64).clip(0, 1) * 255).astype(np.uint8)
    return {"kind": "points", "position": _b64(xyz.astype(np.float32)), "color": _b64(rgb8),
            "index": None, "uv": None, "texture": None, "spacing": float(spacing), "flat": bool(is_flat(shown)),
            "shade": False, "counts": {"points": n, "shown": len(shown)}}


def _mesh_data(m: Any, max_points: int, label: str, notes: list[str]) -> dict[str, Any]:
    import numpy as np
    from PIL import Image

    if len(m.faces) > MAX_FACES:
        notes.append(f"{label}: {len(m.faces):,} faces, more than a page holds ({MAX_FACES:,}): shown as "
                     f"{max_points:,} surface samples")
        data = _cloud_data(m.sample(max_points, seed=0).cloud, max_points, label, notes)
        data["counts"] = {"vertices": len(m.vertices), "faces": len(m.faces), "shown": max_points}
        return data
    v = m.vertices - (m.vertices.max(0) + m.vertices.min(0)) / 2
    f = m.faces
    data: dict[str, Any] = {"kind": "mesh", "index": None, "uv": None, "color": None, "texture": None,
                            "spacing": None, "flat": False, "shade": False,
                            "counts": {"vertices": len(m.vertices), "faces": len(f)}}
    if m.texture is not None and m.corner_uv is not None:
        uv = m.vertex_uv()
        if uv is None:  # a seam: each corner its own UV, so each face its own three vertices
            pos, uv = v[f].reshape(-1, 3), m.corner_uv.reshape(-1, 2)
        else:
            pos, data["index"] = v, _b64(f.astype(np.uint32))
        tex = np.round(np.asarray(m.texture, dtype=np.float64).clip(0, 1) * 255).astype(np.uint8)
        h, w = tex.shape[:2]
        if max(h, w) > MAX_TEXTURE:
            s = MAX_TEXTURE / max(h, w)
            size = (max(1, round(w * s)), max(1, round(h * s)))
            tex = np.asarray(Image.fromarray(tex).resize(size, Image.LANCZOS))
            notes.append(f"{label}: its {w} x {h} texture shown at {size[0]} x {size[1]} (at most {MAX_TEXTURE} "
                         "a side)")
        data["uv"] = _b64(np.asarray(uv, dtype=np.float32))
        data["texture"] = _data_url(_png(tex), "image/png")
        data["counts"]["texture"] = f"{w} x {h}"
    elif m.vertex_rgb is not None:
        pos, data["index"] = v, _b64(f.astype(np.uint32))
        data["color"] = _b64(np.round(m.vertex_rgb.clip(0, 1) * 255).astype(np.uint8))
    elif m.face_rgb is not None:
        pos = v[f].reshape(-1, 3)
        data["color"] = _b64(np.repeat(np.round(m.face_rgb.clip(0, 1) * 255).astype(np.uint8), 3, axis=0))
    else:
        pos, data["index"] = v, _b64(f.astype(np.uint32))
        data["shade"] = True  # one flat grey would show a silhouette only
    data["position"] = _b64(np.asarray(pos, dtype=np.float32))
    return data


def _style_data(style: Any, name: str) -> dict[str, str]:
    """The style as a PNG data URL: an image as pointstyle reads it, a cloud or mesh rendered."""
    import numpy as np
    from PIL import Image

    from .. import io
    from ..errors import InputError
    from ..grid import flat_cloud_to_image, is_flat
    from ..render import render

    label = Path(style).name if isinstance(style, (str, os.PathLike)) else type(style).__name__
    cloud = _named(lambda: io.load(style) if isinstance(style, (str, os.PathLike)) else io.as_cloud(style, name),
                   name)
    image = None
    if is_flat(cloud):  # an image (read as a grid of points): shown as that image
        try:
            image = np.round(flat_cloud_to_image(cloud) * 255).astype(np.uint8)
            caption = f"style: {label} ({image.shape[1]} x {image.shape[0]})"
        except InputError:  # a flat cloud that is no grid: rendered
            image = None
    if image is None:
        image = render(cloud, size=MAX_STYLE_SIDE // 2)
        caption = f"style: {label} ({len(cloud):,} points, rendered)"
    h, w = image.shape[:2]
    if max(h, w) > MAX_STYLE_SIDE:
        s = MAX_STYLE_SIDE / max(h, w)
        image = np.asarray(Image.fromarray(image).resize((max(1, round(w * s)), max(1, round(h * s))), Image.LANCZOS))
    return {"src": _data_url(_png(image), "image/png"), "caption": caption}


def _describe(data: dict[str, Any], label: str) -> str:
    c = data["counts"]
    if "faces" in c:
        colours = ("texture " + c["texture"]) if "texture" in c else (
            f"shown as {c['shown']:,} surface samples" if data["kind"] == "points" else
            "vertex colours" if data["color"] is not None and data["index"] is not None else
            "face colours" if data["color"] is not None else "no colours")
        return f"{label}: mesh, {c['vertices']:,} vertices, {c['faces']:,} faces, {colours}"
    return f"{label}: cloud, {c['points']:,} points"


def _home(cloud: Any, up: Any, name: str) -> dict[str, Any]:
    """The first view: ``towards`` (unit, from the centre to the camera) and ``up``, in the page's frame."""
    import numpy as np

    from ..grid import is_flat
    from ..render import auto_views, parse_up, up_frame

    u = parse_up(up, "up")
    if is_flat(cloud):
        return {"towards": [0.0, 0.0, 1.0], "up": [0.0, 1.0, 0.0]}
    az, el = (np.radians(a) for a in auto_views(cloud, u)[0])
    local = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return {"towards": [float(x) for x in up_frame(u) @ local], "up": [float(x) for x in u]}


def page(result: Any, style: Any = None, *, max_points: int = MAX_POINTS, title: Optional[str] = None,
         names: tuple[str, str] = ("result", "style"), up: Any = None) -> Page:
    """Build the self-contained viewer page of ``result`` (beside ``style``).

    Args:
        result: a path (a cloud :func:`pointstyle.load` reads, or a mesh file), a
            :class:`~pointstyle.StyleResult` (its mesh when it has one, else its cloud), a
            :class:`~pointstyle.PointCloud`, a mesh (trimesh, open3d, :class:`~pointstyle.mesh.Mesh`), or
            what :func:`pointstyle.io.as_cloud` takes.
        style: ``None``, or the style: an image path or array, a cloud or mesh (rendered).
        max_points: the most points the page holds (see the module docstring).
        title: the page's heading (default: what it shows).
        names: how errors name ``result`` and ``style`` (the CLI: ``RESULT``, ``--style``).
        up: which way is up in the first view (:func:`pointstyle.render.parse_up`); ``None``: the
            convention of ``result``'s file (:func:`pointstyle.render.up_for_file`: +y for glTF and
            OBJ), else +z. The first view is :func:`pointstyle.render.auto_views`' first, as in
            the library's renders.

    Returns:
        A :class:`Page`; ``notes`` says what was reduced.

    Raises:
        InputFileNotFoundError, FileFormatError, InputError: a missing or unreadable input (named).
        ConfigError: ``max_points`` is not a positive integer.
    """
    import html as _html
    import re

    from .._version import __version__
    from ..render import up_for_file

    max_points = _check_max_points(max_points)
    notes: list[str] = []
    cloud, mesh, label = _read(result, names[0])
    data = _cloud_data(cloud, max_points, label, notes) if cloud is not None else \
        _mesh_data(mesh, max_points, label, notes)
    style_data = None if style is None else _style_data(style, names[1])
    heading = title or _describe(data, label)
    data.update({"title": heading, "info": list(notes), "style": style_data,
                 "home": _home(cloud if cloud is not None else mesh.sample(20_000, seed=0).cloud,
                               up if up is not None else (up_for_file(result) if isinstance(result, (str, os.PathLike))
                                                          else None), names[0])})
    data.pop("counts")
    importmap = {"imports": {
        "three": _data_url(_asset("three", "three.module.min.js"), "text/javascript"),
        "three/addons/controls/OrbitControls.js": _data_url(_asset("three", "OrbitControls.js"), "text/javascript")}}

    def script(value: Any) -> str:  # JSON inside <script>: no "</" can end it early
        return json.dumps(value, separators=(",", ":")).replace("</", "<\\/")

    fill = {"VERSION": __version__, "THREE": THREE_VERSION, "TITLE": _html.escape(heading),
            "IMPORTMAP": script(importmap), "DATA": script(data), "VIEWER_JS": _asset("view.js").decode("utf-8")}
    html = re.sub(r"@([A-Z_]+)@", lambda m: fill[m.group(1)], _asset("page.html").decode("utf-8"))
    return Page(html=html, title=heading, notes=notes)


def write_html(result: Any, path: PathLike, style: Any = None, *, force: bool = False,
               max_points: int = MAX_POINTS, title: Optional[str] = None, up: Any = None) -> Path:
    """Write the viewer page of ``result`` (see :func:`page`) to ``path`` (.html / .htm), atomically.

    The page is one file: it opens from ``file://`` in a browser with WebGL, with no server and
    nothing fetched. ``path`` is checked before anything is read (an existing file is kept unless
    ``force``).

    Raises:
        OutputExistsError, OutputFormatError, OutputError: as :func:`pointstyle.ops.files.check_output`.
        And what :func:`page` raises.
    """
    from ..ops.files import check_output, write_text

    check_output(path, force=force, exts=HTML_EXTS, what="path")
    pg = page(result, style, max_points=max_points, title=title, up=up)
    return write_text(pg.html, path, force=force, what="path")


# ---------------------------------------------------------------------------- serving it
class ViewServer:
    """A running viewer server (:func:`serve` with ``block=False``): ``url``, ``port``, ``close()``;
    a context manager."""

    def __init__(self, httpd: Any, thread: threading.Thread, url: str, page: Page):
        self._httpd, self._thread = httpd, thread
        self.url, self.port, self.page = url, int(httpd.server_address[1]), page

    def close(self) -> None:
        """Stop serving and free the port."""
        if self._thread.is_alive():
            self._httpd.shutdown()
            self._thread.join()
        self._httpd.server_close()

    def wait(self) -> None:
        """Serve until Ctrl-C (or until :meth:`close` from another thread), then close."""
        try:
            while self._thread.is_alive():
                self._thread.join(0.5)
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def __enter__(self) -> "ViewServer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _handler(body: bytes) -> type:
    from http.server import BaseHTTPRequestHandler

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            if self.path.split("?")[0] not in ("/", "/index.html"):
                self.send_error(404, "pointstyle view serves one page, at /")
                return
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: Any) -> None:  # quiet: the page is one request
            pass

    return Handler


def _check_port(port: Any) -> int:
    from ..errors import ConfigError

    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ConfigError(f"--port must be a port number 0-65535 (0: any free port), got {port!r}")
    return port


def _bind(host: str, port: Optional[int], handler: type, say: Callable[[str], None]) -> Any:
    """An HTTP server bound to ``port`` (named: that one or an error), or to :data:`DEFAULT_PORT` or the next
    free one of the :data:`PORT_TRIES` after it (``port=None``)."""
    from http.server import ThreadingHTTPServer

    from ..errors import ConfigError

    busy = (errno.EADDRINUSE, errno.EACCES)
    if port is not None:
        _check_port(port)
        try:
            return ThreadingHTTPServer((host, port), handler)
        except OSError as exc:
            why = "in use (another program listens there)" if exc.errno == errno.EADDRINUSE else \
                (exc.strerror or str(exc))
            raise ConfigError(f"--port {port}: cannot serve on {host}:{port}: {why}; name another port, or leave "
                              f"--port out to take the first free one from {DEFAULT_PORT}") from None
    for p in range(DEFAULT_PORT, DEFAULT_PORT + PORT_TRIES):
        try:
            httpd = ThreadingHTTPServer((host, p), handler)
        except OSError as exc:
            if exc.errno in busy:
                continue
            raise ConfigError(f"cannot serve on {host}:{p}: {exc.strerror or exc}") from None
        if p != DEFAULT_PORT:
            say(f"port {DEFAULT_PORT} is in use; serving on port {p} instead")
        return httpd
    raise ConfigError(f"ports {DEFAULT_PORT}-{DEFAULT_PORT + PORT_TRIES - 1} are all in use; name a free one with "
                      "--port (0: any free port)")


def serve(result: Any, style: Any = None, *, port: Optional[int] = None, host: str = "127.0.0.1",
          open_browser: bool = True, block: bool = True, max_points: int = MAX_POINTS,
          title: Optional[str] = None, quiet: bool = False) -> ViewServer:
    """Serve the viewer page of ``result`` (see :func:`page`; a built :class:`Page` is served as it is) on
    ``http://HOST:PORT/`` and open the user's browser on it.

    Args:
        port: ``None``: :data:`DEFAULT_PORT`, or the next free one when it is in use (said on stdout);
            a number: that port or :class:`~pointstyle.errors.ConfigError` (``0``: any free port).
        host: the address to listen on (default: this machine only).
        open_browser: open the page in the user's browser (``webbrowser.open``).
        block: serve until Ctrl-C, then close and return; ``False``: return the running
            :class:`ViewServer` at once (``close()`` it).
        quiet: print nothing (else: what is served, where, and what was reduced).

    Raises:
        ConfigError: a named port that cannot be used, or no free port.
        And what :func:`page` raises, before any port is taken.
    """
    say: Callable[[str], None] = (lambda s: None) if quiet else (lambda s: print(s, flush=True))
    pg = result if isinstance(result, Page) else page(result, style, max_points=max_points, title=title)
    if not isinstance(result, Page):
        for note in pg.notes:
            say(note)
    httpd = _bind(host, port, _handler(pg.html.encode("utf-8")), say)
    shown_host = f"[{host}]" if ":" in host else host
    url = f"http://{shown_host}:{httpd.server_address[1]}/"
    thread = threading.Thread(target=httpd.serve_forever, name="pointstyle-view", daemon=True)
    thread.start()
    server = ViewServer(httpd, thread, url, pg)
    say(f"serving {pg.title} on {url}" + (" (Ctrl-C to stop)" if block else ""))
    if open_browser:
        import webbrowser

        if not webbrowser.open(url):
            say(f"no browser could be opened here; open {url} in one")
    if block:
        server.wait()
        say("stopped")
    return server


def view(result: Any, style: Any = None, *, html: Optional[PathLike] = None, force: bool = False,
         **serve_options: Any) -> Union[Path, ViewServer]:
    """``pointstyle view`` from Python: write the page to ``html`` (:func:`write_html`), or, without
    ``html``, serve it and open the browser (:func:`serve`, which takes ``serve_options``: ``port``,
    ``open_browser``, ``block``, ``max_points``, ...).

    >>> ps.view("demo/demo_result.ply", "style.png", html="result.html")      # doctest: +SKIP
    >>> server = ps.view(result, "style.png", block=False); server.close()   # doctest: +SKIP
    """
    if html is not None:
        from ..errors import UnknownSettingError

        extra = sorted(set(serve_options) - {"max_points", "title", "up"})
        if extra:
            raise UnknownSettingError(f"view(html=...) writes a file: {', '.join(extra)} are for serving")
        return write_html(result, html, style, force=force, **serve_options)
    return serve(result, style, **serve_options)


# ---------------------------------------------------------------------------- the command line
def _cmd_view(args: argparse.Namespace) -> int:
    from ..errors import ConfigError
    from ..ops.files import check_output, write_text
    from ..render import parse_up

    html = Path(args.html) if args.html else None
    up = None if args.up is None else parse_up(args.up, "--up")  # checked before anything is read
    _check_max_points(args.max_points, "--max-points")
    if html is not None:
        if args.port is not None:
            raise ConfigError("--port is for serving the page; --html writes it to a file instead (give one)")
        check_output(html, force=args.force, exts=HTML_EXTS, what="--html")
    elif args.port is not None:
        _check_port(args.port)
    pg = page(args.result, args.style, max_points=args.max_points, names=("RESULT", "--style"),
              up=up)
    for note in pg.notes:
        print(note)
    if html is not None:
        write_text(pg.html, html, force=args.force, what="--html")
        print(f"wrote {html} ({len(pg.html.encode('utf-8')) / 2 ** 20:.1f} MiB, one file: opens from file:// with "
              "no server)")
        return 0
    serve(pg, port=args.port, open_browser=not args.no_browser, block=True)
    return 0


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Declare ``pointstyle view`` on the CLI's subparsers."""
    v = sub.add_parser("view", help="look at a result in 3-D in the browser, beside its style (three.js, "
                                    "nothing fetched)")
    v.add_argument("result", help="a cloud (ply, pcd, xyz, pts) or a mesh (glb, gltf, obj, off, stl, ply with faces; "
                                  "vertex colours or a texture)")
    v.add_argument("--style", default=None, help="the style image (or cloud / mesh, shown rendered) beside it")
    v.add_argument("--up", default=None, help="which way is up in the first view: x, -y, +z ... or X,Y,Z (default: "
                                              "+y for .glb / .gltf / .obj, else +z)")
    v.add_argument("--html", default=None, metavar="OUT.html",
                   help="write the page to this file instead of serving it: one self-contained file (three.js, the "
                        "data and the style inlined) that opens from file:// with no server")
    v.add_argument("--force", action="store_true", help="overwrite --html")
    v.add_argument("--port", type=int, default=None,
                   help=f"serve on this port, or fail if it is in use (default: {DEFAULT_PORT}, or the next free one "
                        "after it, said on stdout; 0: any free port)")
    v.add_argument("--no-browser", dest="no_browser", action="store_true", help="serve without opening a browser")
    v.add_argument("--max-points", dest="max_points", type=int, default=MAX_POINTS,
                   help=f"show at most this many points, a seeded random subsample of a larger cloud "
                        f"(default {MAX_POINTS:,})")
    v.set_defaults(func=_cmd_view)
    return v
