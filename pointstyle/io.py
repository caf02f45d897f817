"""Reading and writing clouds.

``load`` reads point clouds (ply / pcd / xyz / xyzn / xyzrgb / pts) through open3d,
meshes (obj / off / stl / glb / gltf, and ply files with faces) through trimesh,
sampled to ``points``, and images (png / jpg / jpeg / bmp / tif) as a flat
coloured cloud: one point per pixel on the z = 0 plane, normal +z, x to the
right, y up. ``save`` writes a cloud as PLY (or PCD) with normals and colours,
and a mesh as PLY, OBJ (+ MTL and PNG texture), GLB, GLTF or OFF with its
colours, atomically. :func:`load_mesh` reads a mesh keeping its faces and
vertex order; :func:`as_cloud` and :func:`as_mesh` turn the objects users hold
(arrays, tensors, open3d and trimesh clouds and meshes) into pointstyle's.

What is read, exactly:

- **PLY colours** are read by the type the header declares: ``uchar`` as 0-255,
  ``ushort`` as 0-65535, ``float``/``double`` as 0-1, or as 0-255 when some value
  exceeds 1 (open3d alone divides every colour property by 255, which reads
  0-1 float colours almost black).
- **Images**: 8-bit modes as 0-255; 16-bit greyscale (``I;16``, and 32-bit ``I``,
  read as 16-bit samples) as 0-65535; float ``F`` as 0-1 (0-255 when some value
  exceeds 1). 16-bit RGB PNGs are given by pillow at 8 bits per channel (the
  high byte), which is right to 1/255. Palette images use their palette.
  **Transparency is composited over white** (the renderer's background), so a
  transparent backdrop adds white, never the arbitrary colour stored under
  alpha 0.
- **Huge images** are reduced by area averaging before they become points: an
  image of more than ``max_pixels`` pixels (default :data:`MAX_IMAGE_PIXELS`,
  2**20 = 1024 x 1024) is resized, keeping its aspect ratio, to the largest
  size with at most that many pixels, with a warning. A style is resampled to
  the content's spacing and cropped to ``StyleConfig.max_style_points``
  (120 000) anyway, anti-aliased at a third of that spacing, so about 9 x
  120 000 pixels is the most that ever reaches the network; the limit keeps a
  6000 x 6000 photo from becoming 36M points (several GiB in the spacing
  estimate). Pass ``max_pixels=None`` to keep every pixel.
- **Coordinates** stay float32 unless float32 would move them by more than
  1e-6 of the cloud's diagonal (a cloud far from the origin, e.g. survey
  coordinates offset by 1e6): those are kept in float64.
- Empty, truncated and garbage files raise :class:`~pointstyle.errors.FileFormatError`
  naming the file; a file whose points all coincide raises
  :class:`~pointstyle.errors.InputError`.
"""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
import torch

from .capture import COLMAP_POINT_FILES
from .cloud import PointCloud, numeric_array, precise_dtype
from .errors import (FileFormatError, InputError, InputFileNotFoundError, InputTypeError, NonFiniteError,
                     OutputError, PointstyleError)
from .grid import MAX_IMAGE_PIXELS, check_max_pixels, image_to_cloud, target_size, unit_float, warn_reduced
from .ops.files import write_with

__all__ = ["load", "load_mesh", "save", "image_to_cloud", "as_cloud", "as_mesh", "is_mesh_input", "array_to_cloud",
           "CLOUD_EXTS", "MESH_EXTS", "IMAGE_EXTS", "SAVE_EXTS", "MESH_SAVE_EXTS", "MAX_IMAGE_PIXELS"]

CLOUD_EXTS = (".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts")
MESH_EXTS = (".obj", ".off", ".stl", ".glb", ".gltf")
IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
SAVE_EXTS = (".ply", ".pcd")
#: what :func:`save` writes a mesh to (with its colours, through trimesh; OFF as COFF)
MESH_SAVE_EXTS = (".ply", ".obj", ".glb", ".gltf", ".off")


PathLike = Union[str, os.PathLike]

# the dependencies' parsers raise many kinds on malformed files
_PARSE_ERRORS = (ValueError, OSError, RuntimeError, EOFError, SyntaxError, IndexError, KeyError, struct.error,
                 zlib.error, UnicodeDecodeError)


# ---------------------------------------------------------------------------- PLY header
_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}
_PLY_FLOATS = ("float", "float32", "double", "float64")
_PLY_16BIT = ("ushort", "uint16")


def _ply_header(path: Path) -> tuple[str, list[tuple[str, int, list[tuple[str, Optional[str]]]]], bytes]:
    """``(format, elements, body)`` of a PLY file, elements as ``[(name, count, [(property, type or None
    for a list property)])]``. Raises :class:`FileFormatError` naming the file."""
    data = path.read_bytes()
    if not data:
        raise FileFormatError(f"{path}: the file is empty (0 bytes)")
    if not data.startswith(b"ply"):
        raise FileFormatError(f"{path}: not a PLY file (it does not start with 'ply')")
    end = data.find(b"end_header")
    if end < 0:
        raise FileFormatError(f"{path}: malformed or truncated PLY header (no 'end_header')")
    nl = data.find(b"\n", end)
    body = data[nl + 1:] if nl >= 0 else b""
    fmt = ""
    elements: list[tuple[str, int, list[tuple[str, Optional[str]]]]] = []
    for line in data[:end].decode("ascii", errors="replace").splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0] == "format":
            fmt = parts[1]
        elif parts and parts[0] == "element":
            count = int(parts[2]) if len(parts) == 3 and parts[2].isdigit() else -1
            if count < 0:
                raise FileFormatError(f"{path}: malformed PLY header line {line.strip()!r}")
            elements.append((parts[1], count, []))
        elif len(parts) >= 3 and parts[0] == "property" and elements:
            elements[-1][2].append((parts[-1], None if parts[1] == "list" else parts[1]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise FileFormatError(f"{path}: malformed PLY header (format {fmt or 'missing'!r})")
    return fmt, elements, body


def _ply_has_faces(path: Path) -> bool:
    _, elements, _ = _ply_header(path)
    return any(name == "face" and count > 0 for name, count, _ in elements)


def _check_ply_body(path: Path) -> None:
    """Raise if a PLY file holds less data than its header promises.

    open3d reads a truncated or malformed PLY without raising: it prints a
    warning and returns the points it allocated, filled with garbage. So the
    body is checked against the header here (binary: its byte size; ascii: its
    row count and the vertex rows' values).
    """
    fmt, elements, body = _ply_header(path)
    if fmt == "ascii":
        rows = [r for r in body.split(b"\n") if r.strip()]
        needed = sum(count for _, count, _ in elements)
        if len(rows) < needed:
            raise FileFormatError(f"{path}: truncated PLY: the header promises {needed} rows, the file has {len(rows)}")
        start = 0
        for name, count, props in elements:
            if name == "vertex" and all(t is not None for _, t in props):
                try:
                    values = np.array(b" ".join(rows[start:start + count]).split(), dtype=np.float64)
                except ValueError:
                    raise FileFormatError(f"{path}: malformed PLY: a vertex row holds a non-number") from None
                if values.size != count * len(props):
                    raise FileFormatError(f"{path}: malformed PLY: expected {count} vertex rows of {len(props)} "
                                          "values")
                table = values.reshape(count, len(props))
                for j, (prop, t) in enumerate(props):
                    if t not in _PLY_FLOATS and not np.array_equal(table[:, j], np.round(table[:, j])):
                        raise FileFormatError(f"{path}: malformed PLY: vertex property {prop!r} is declared {t} "
                                              "but holds non-integer values")
            start += count
    else:
        sizes = [_PLY_SIZES.get(t, 0) if t is not None else 0 for _, _, props in elements for _, t in props]
        if any(s == 0 for s in sizes):
            return  # list properties or unknown types: variable-size rows, cannot size the body cheaply
        needed = sum(count * sum(_PLY_SIZES[t] for _, t in props) for _, count, props in elements)  # type: ignore
        if len(body) < needed:
            raise FileFormatError(f"{path}: truncated PLY: the header promises {needed} bytes of data, "
                                  f"the file has {len(body)}")


def _ply_colour_type(path: Path) -> Optional[str]:
    """The type of the vertex ``red`` property of a PLY file (``None`` if it has no colours)."""
    _, elements, _ = _ply_header(path)
    for name, _, props in elements:
        if name == "vertex":
            types = dict(props)
            return types.get("red")
    return None


# ---------------------------------------------------------------------------- images
def _read_image(p: Path, max_pixels: Optional[int]) -> np.ndarray:
    """An image file as an ``(H, W, 3)`` array: uint8, or float64 in [0, 1] for deeper images."""
    from PIL import Image

    try:
        with Image.open(p) as im:
            im.load()
            mode = im.mode
            if mode in ("RGBA", "LA", "PA", "La", "RGBa") or (mode in ("P", "L", "RGB") and "transparency" in im.info):
                rgba = im.convert("RGBA")  # un-premultiplies La / RGBa, applies a palette's transparency
                white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
                im2 = Image.alpha_composite(white, rgba).convert("RGB")
            elif mode.startswith("I;16") or mode == "I":
                im2 = im.convert("I") if mode != "I" else im.copy()
            elif mode == "F":
                im2 = im.copy()
            else:
                im2 = im.convert("RGB")
    except Image.DecompressionBombError as exc:
        raise FileFormatError(f"{p}: image too large to open safely ({exc})") from exc
    except _PARSE_ERRORS as exc:
        raise FileFormatError(f"{p}: cannot read image ({type(exc).__name__}: {exc})") from exc
    w, h = im2.size
    if max_pixels is not None and w * h > max_pixels:
        nw, nh = target_size(w, h, max_pixels)
        warn_reduced(str(p), w, h, nw, nh, max_pixels)
        im2 = im2.resize((nw, nh), Image.BOX)  # area averaging ("I" and "F" resize as 32-bit samples)
    arr = np.asarray(im2)
    if im2.mode == "I":  # 16-bit samples (PNG / TIFF "I;16" and 32-bit "I")
        return np.clip(arr.astype(np.float64) / 65535.0, 0.0, 1.0)
    if im2.mode == "F":
        return unit_float(arr.astype(np.float64), str(p))
    return arr


def _input_file(path: PathLike) -> Path:
    """``path`` as a Path to an existing file, else the error a caller of :func:`load` expects."""
    p = Path(path)
    if not p.exists():
        raise InputFileNotFoundError(f"{p}: no such file")
    if p.is_dir():
        raise FileFormatError(f"{p}: is a directory, expected a file")
    return p


# ---------------------------------------------------------------------------- load
def load(path: PathLike, points: Optional[int] = None, *, seed: int = 0,
         max_pixels: Optional[int] = MAX_IMAGE_PIXELS) -> PointCloud:
    """Read a point cloud, a mesh (sampled) or an image (as a flat cloud).

    A mesh is read here as surface samples; :func:`load_mesh` keeps its faces,
    and :func:`pointstyle.stylize` given the path gives a mesh back.

    Args:
        path: the file. Its extension picks the reader.
        points: for a mesh, how many surface samples (default 10000); for an
            image, about how many pixels to keep (default: all, up to
            ``max_pixels``); for a point cloud, a random subset of this size
            (default: all).
        seed: fixes mesh sampling and subsetting.
        max_pixels: an image with more pixels is area-averaged down to at most
            this many before it becomes points, with a warning (``None``: no
            limit); see the module docstring.

    Returns:
        A :class:`PointCloud`, float32 (float64 where float32 would move the
        points, see the module docstring). Missing normals are estimated and
        oriented consistently; missing colours are mid grey.

    Raises:
        InputFileNotFoundError: the file does not exist (a ``FileNotFoundError``).
        FileFormatError: unknown extension, a folder, an empty, truncated or
            malformed file (a ``ValueError``; the message names the file).
        InputError: the file's points are unusable (all coincide, NaN).
    """
    p = _input_file(path)
    ext = p.suffix.lower()
    if p.name.lower() in COLMAP_POINT_FILES:  # COLMAP's sparse points: a coloured cloud
        from .capture import read_colmap_points

        cloud = read_colmap_points(p)
        return cloud.subsample(int(points), seed=seed) if points is not None else cloud
    known = (".ply",) + CLOUD_EXTS + MESH_EXTS + IMAGE_EXTS
    if ext not in known:
        raise FileFormatError(f"{p}: unknown extension {ext!r}; expected one of {', '.join(known)}")
    if points is not None and (isinstance(points, bool) or not isinstance(points, (int, np.integer))
                               or int(points) < 1):
        raise InputError(f"points must be a positive integer, got {points!r}")
    if ext in IMAGE_EXTS and points is not None and int(points) < 4:
        raise InputError(f"points must be at least 4 for an image, got {points}")
    check_max_pixels(max_pixels)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise FileFormatError(f"{p}: cannot read ({exc.strerror or exc})") from exc
    if size == 0:
        raise FileFormatError(f"{p}: the file is empty (0 bytes)")
    if not os.access(p, os.R_OK):
        raise FileFormatError(f"{p}: the file is not readable (permission denied)")
    try:
        if ext in IMAGE_EXTS:
            img = _read_image(p, max_pixels)
            return image_to_cloud(img, points=points, max_pixels=None)
        if ext in MESH_EXTS or (ext == ".ply" and _ply_has_faces(p)):
            cloud = _load_mesh(p, points, seed)
        else:
            cloud = _load_cloud(p)
            if points is not None:
                cloud = cloud.subsample(int(points), seed=seed)
    except PointstyleError as exc:
        if str(p) in str(exc):
            raise
        raise type(exc)(f"{p}: {exc}") from exc
    _check_extent(cloud, str(p))
    return cloud


def _check_extent(cloud: PointCloud, what: str) -> None:
    """Refuse a cloud of two or more points that all lie at one position."""
    if len(cloud) < 2:
        return
    x = cloud.xyz.detach()
    if bool((x.amax(0) == x.amin(0)).all()):
        hint = ""
        if x.dtype in (torch.float32, torch.float16, torch.bfloat16) and float(x.abs().max()) > 1e5:
            hint = f" (at {str(x.dtype).replace('torch.', '')} precision, so far from the origin; use float64)"
        raise InputError(f"{what}: all {len(cloud)} points coincide{hint}: a cloud needs an extent")


def _load_cloud(p: Path) -> PointCloud:
    import open3d as o3d

    colour_type = None
    if p.suffix.lower() == ".ply":
        _check_ply_body(p)
        colour_type = _ply_colour_type(p)
    try:
        pcd = o3d.io.read_point_cloud(str(p), format="auto", print_progress=False)
    except _PARSE_ERRORS as exc:
        raise FileFormatError(f"{p}: cannot read ({type(exc).__name__}: {exc})") from exc
    if len(pcd.points) == 0:
        raise FileFormatError(f"{p}: no points could be read (empty or malformed {p.suffix} file)")
    xyz = np.asarray(pcd.points)
    normals = np.asarray(pcd.normals) if pcd.has_normals() else None
    rgb = np.asarray(pcd.colors).copy() if pcd.has_colors() else None
    if rgb is not None and colour_type is not None:
        raw = rgb * 255.0  # what the file holds: open3d divides every colour property by 255
        if colour_type in _PLY_FLOATS:
            finite = raw[np.isfinite(raw)]
            if finite.size and finite.max() <= 1.0 + 1e-9:
                rgb = raw  # float colours in 0-1 (the usual float convention)
            # else 0-255 floats: open3d's division was right
        elif colour_type in _PLY_16BIT:
            rgb = raw / 65535.0
    return PointCloud.create(xyz, normals, rgb, dtype=precise_dtype(xyz))


def _read_trimesh(p: Path) -> Any:
    """``trimesh.load`` of a mesh file (faces and vertex order kept), its failures as clear errors."""
    import trimesh

    try:
        geom = trimesh.load(str(p), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds on malformed files
        raise FileFormatError(f"{p}: cannot read mesh ({type(exc).__name__}: {exc})") from exc
    if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
        raise FileFormatError(f"{p}: no triangles could be read (a mesh file needs faces)")
    if not np.isfinite(np.asarray(geom.vertices)).all():
        raise NonFiniteError(f"{p}: the mesh has NaN or infinite vertex coordinates")
    return geom


def _load_mesh(p: Path, points: Optional[int], seed: int) -> PointCloud:
    return PointCloud.from_trimesh(_read_trimesh(p), points, seed=seed)


# ---------------------------------------------------------------------------- meshes, kept as meshes
def load_mesh(path: PathLike) -> Any:
    """Read a mesh file as a ``trimesh.Trimesh`` with its faces and vertex order (``process=False``:
    nothing merged, nothing dropped) and its colours: vertex or face colours, a texture through
    its UV map, and COFF vertex colours (which trimesh's OFF reader skips).

    Raises:
        InputFileNotFoundError, FileFormatError: as :func:`load`; also a file with no triangles.
        NonFiniteError: NaN or infinite vertex coordinates.
    """
    p = _input_file(path)
    ext = p.suffix.lower()
    if ext not in MESH_EXTS + (".ply",):
        raise FileFormatError(f"{p}: unknown mesh extension {ext!r}; expected one of "
                              f"{', '.join(MESH_EXTS + ('.ply',))}")
    if p.stat().st_size == 0:
        raise FileFormatError(f"{p}: the file is empty (0 bytes)")
    if ext == ".ply":
        _ply_header(p)  # a clear error for a file that is not PLY
    geom = _read_trimesh(p)
    if ext == ".off":
        rgb = _coff_colours(p, len(geom.vertices))
        if rgb is not None:
            geom.visual.vertex_colors = rgb
    return geom


def _coff_colours(p: Path, n: int) -> Optional[np.ndarray]:
    """The ``(n, 4)`` uint8 vertex colours of a COFF file (``None`` for a plain OFF)."""
    lines = [ln.split("#")[0].strip() for ln in p.read_text(errors="replace").splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines or not lines[0].upper().startswith("COFF"):
        return None
    rows = lines[2:2 + n] if lines[0].upper() == "COFF" else None
    if rows is None or len(rows) < n:
        return None
    try:
        table = np.array([r.split()[3:7] for r in rows], dtype=np.float64)
    except ValueError:
        raise FileFormatError(f"{p}: malformed COFF vertex colours") from None
    if table.ndim != 2 or table.shape[1] < 3:
        return None
    if table.shape[1] == 3:
        table = np.concatenate([table, np.full((n, 1), 255.0 if table.max() > 1 else 1.0)], 1)
    if table.max() <= 1.0 and not np.array_equal(table, np.round(table)):
        table = table * 255.0
    return np.clip(np.round(table), 0, 255).astype(np.uint8)


def is_mesh_input(obj: Any) -> bool:
    """Whether ``obj`` is a mesh: a ``trimesh.Trimesh``, an open3d ``TriangleMesh``, a
    :class:`~pointstyle.mesh.Mesh`, or the path of a mesh file (obj / off / stl / glb / gltf, or a
    PLY whose header declares faces)."""
    from . import mesh as mesh_

    if mesh_.is_mesh(obj):
        return True
    if isinstance(obj, (str, os.PathLike)):
        p = Path(obj)
        ext = p.suffix.lower()
        if not p.is_file():
            return False
        if ext in MESH_EXTS:
            return True
        if ext == ".ply":
            try:
                return _ply_has_faces(p)
            except InputError:
                return False  # load says what is wrong with it
    return False


def as_mesh(obj: Any, name: str = "mesh") -> Any:
    """A checked :class:`~pointstyle.mesh.Mesh` from a mesh object or a mesh file
    (:func:`load_mesh`); ``kind`` says what to give back (a path gives a trimesh).
    Errors name ``name``."""
    from . import mesh as mesh_

    if isinstance(obj, (str, os.PathLike)):
        try:
            m = mesh_.Mesh.from_trimesh(load_mesh(obj), kind="trimesh")
        except PointstyleError as exc:
            raise type(exc)(f"{name}: {exc}") from exc
        return m.check(f"{name} ({obj})")
    return mesh_.as_mesh(obj, name)


# ---------------------------------------------------------------------------- save
def save(obj: Any, path: PathLike, *, force: bool = False) -> Path:
    """Write a cloud, or a mesh with its faces and colours, atomically.

    Everything is checked before anything is written (extension, folder,
    writability, an existing file), then the data go to a temporary file in the
    same folder, which is renamed, so a failure never leaves a partial file and
    an existing file is kept unless ``force`` (a folder is never replaced).

    - A :class:`PointCloud`: ``.ply`` (binary, double-precision coordinates,
      normals, 8-bit colours) or ``.pcd`` (open3d).
    - A mesh (``trimesh.Trimesh``, open3d ``TriangleMesh``, :class:`~pointstyle.mesh.Mesh`,
      or a :class:`~pointstyle.StyleResult`'s ``mesh``): ``.ply`` (binary, vertex
      colours), ``.obj`` (vertex colours as ``v x y z r g b``; a textured mesh
      writes ``NAME.mtl`` and ``NAME.png`` beside it, each atomically, the OBJ
      last), ``.glb`` / ``.gltf`` (vertex colours as ``COLOR_0``, or the texture;
      a .gltf embeds its buffers) or ``.off`` (COFF: ``x y z r g b a`` rows),
      through trimesh. Faces and vertex order are kept.

    Args:
        obj: the cloud or mesh.
        path: the file; its extension picks the format.
        force: overwrite existing files.

    Returns:
        The path written.

    Raises:
        OutputExistsError: ``path`` exists and ``force`` is false (a ``FileExistsError``).
        OutputFormatError: the extension is not one this kind of object can be written to
            (a cloud has no faces for .obj / .glb / .gltf / .off).
        OutputError: ``path`` is a folder, its folder is missing
            (:class:`~pointstyle.errors.OutputFolderNotFoundError`), not a folder
            or not writable, or the writer failed (an ``OSError``).
        InputTypeError: ``obj`` is neither a PointCloud nor a mesh (a ``TypeError``).
    """
    from . import mesh as mesh_

    p = Path(path)
    if isinstance(obj, PointCloud):
        import open3d as o3d

        def write(tmp: Path) -> None:
            ok = o3d.io.write_point_cloud(str(tmp), obj.to_open3d(), write_ascii=False, print_progress=False)
            if not ok:
                raise OutputError(f"{p}: open3d could not write the file")

        return write_with(write, p, force=force, exts=SAVE_EXTS, what="path")
    if not mesh_.is_mesh(obj):
        raise InputTypeError(f"cloud must be a PointCloud or a mesh (trimesh.Trimesh, open3d TriangleMesh, "
                             f"pointstyle Mesh), got {type(obj).__name__}")
    m = mesh_.as_mesh(obj, "mesh")
    return _save_mesh(m, p, force)


def _save_mesh(m: Any, p: Path, force: bool) -> Path:
    import trimesh

    from .ops.files import check_output

    ext = p.suffix.lower()
    check_output(p, force=force, exts=MESH_SAVE_EXTS, what="path")
    tm = m.to_trimesh()
    if ext == ".off":
        return write_with(lambda tmp: tmp.write_text(_coff_text(m)), p, force=force, exts=MESH_SAVE_EXTS,
                          what="path")
    if ext == ".obj":
        textured = isinstance(tm.visual, trimesh.visual.texture.TextureVisuals)
        if textured:
            text, files = trimesh.exchange.obj.export_obj(tm, include_texture=True, include_normals=False,
                                                          return_texture=True, mtl_name=f"{p.stem}.mtl")
            mtl = files.pop(f"{p.stem}.mtl").decode()
            extra: dict[str, bytes] = {}
            for k, (fname, data) in enumerate(sorted(files.items())):  # images, named after the OBJ
                new = f"{p.stem}{'' if k == 0 else f'_{k}'}{Path(fname).suffix.lower()}"
                mtl = mtl.replace(fname, new)
                extra[new] = data
            extra = {f"{p.stem}.mtl": mtl.encode(), **extra}
            for fname in extra:  # all checked before any is written
                check_output(p.parent / fname, force=force, what="path")
            for fname, data in extra.items():
                write_with(lambda tmp, d=data: tmp.write_bytes(d), p.parent / fname, force=force, what="path")
        else:
            text = trimesh.exchange.obj.export_obj(tm, include_texture=False, include_normals=False)
        return write_with(lambda tmp: tmp.write_text(text), p, force=force, exts=MESH_SAVE_EXTS, what="path")
    if ext == ".gltf":
        data = trimesh.exchange.gltf.export_gltf(trimesh.Scene(tm), embed_buffers=True)["model.gltf"]
        return write_with(lambda tmp: tmp.write_bytes(data), p, force=force, exts=MESH_SAVE_EXTS, what="path")
    file_type = ext[1:]
    data = tm.export(file_type=file_type)
    payload = data if isinstance(data, bytes) else data.encode()
    return write_with(lambda tmp: tmp.write_bytes(payload), p, force=force, exts=MESH_SAVE_EXTS, what="path")


def _coff_text(m: Any) -> str:
    rgb = m.vertex_rgb
    if rgb is None:
        rgb = m.colours_at(*_vertex_corners(m)) if (m.texture is not None or m.face_rgb is not None) else None
    rows = [f"{x:.17g} {y:.17g} {z:.17g}" for x, y, z in m.vertices]
    if rgb is not None:
        c = np.round(np.asarray(rgb).clip(0, 1) * 255).astype(int)
        rows = [f"{r} {cr} {cg} {cb} 255" for r, (cr, cg, cb) in zip(rows, c)]
    head = ["COFF" if rgb is not None else "OFF", f"{len(m.vertices)} {len(m.faces)} 0"]
    faces = [f"3 {a} {b} {c}" for a, b, c in m.faces]
    return "\n".join(head + rows + faces) + "\n"


def _vertex_corners(m: Any) -> tuple[np.ndarray, np.ndarray]:
    """A face and barycentric coordinates for each vertex (its first corner), to read a colour there."""
    face = np.zeros(len(m.vertices), dtype=np.int64)
    bary = np.zeros((len(m.vertices), 3))
    for k in (2, 1, 0):  # the first corner found wins
        face[m.faces[:, k]] = np.arange(len(m.faces))
    for k in range(3):
        hit = m.faces[face, k] == np.arange(len(m.vertices))
        bary[hit & (bary.sum(1) == 0), k] = 1.0
    return face, bary


# ---------------------------------------------------------------------------- objects users hold
def array_to_cloud(arr: Any, name: str = "cloud") -> PointCloud:
    """A cloud from an ``(N, 3)``, ``(N, 6)`` or ``(N, 9)`` numpy array or torch tensor.

    Columns: ``x y z``, then ``r g b`` (0-1, or 0-255 scaled with a warning), then
    ``nx ny nz``. Missing normals are estimated, missing colours mid grey. Float64
    input stays float64 where float32 would move the points (:func:`~pointstyle.cloud.precise_dtype`).

    Raises:
        InputError: another shape (the message names ``name`` and the shape).
        NonFiniteError: NaN or infinite values (naming ``name``).
    """
    a = numeric_array(arr, name, "a numeric (N, 3/6/9) array")
    if a.ndim != 2 or a.shape[1] not in (3, 6, 9) or a.shape[0] == 0:
        raise InputError(f"{name} must be an (N, 3), (N, 6) or (N, 9) array (columns x y z, then r g b, then "
                         f"nx ny nz), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise NonFiniteError(f"{name}: {int((~np.isfinite(a)).any(1).sum())} row(s) hold NaN or infinite values")
    if not np.issubdtype(a.dtype, np.floating):
        a = a.astype(np.float64)
    xyz = a[:, :3]
    rgb = a[:, 3:6] if a.shape[1] >= 6 else None
    normals = a[:, 6:9] if a.shape[1] == 9 else None
    dtype = precise_dtype(xyz) if a.dtype == np.float64 else torch.float32
    try:
        return PointCloud.create(xyz, normals, rgb, dtype=dtype)
    except InputError as exc:
        raise type(exc)(f"{name}: {exc}") from exc


def as_cloud(obj: Any, name: str, points: Optional[int] = None, *, seed: int = 0) -> PointCloud:
    """A PointCloud from whatever the user holds.

    Takes a :class:`PointCloud`; a file path (:func:`load`); an ``(N, 3/6/9)``
    numpy array or torch tensor (:func:`array_to_cloud`: xyz, rgb, normals); an
    ``(H, W, 3)`` / ``(H, W, 4)`` image array; an ``open3d.geometry.PointCloud``;
    a ``trimesh.PointCloud``; or a mesh (``trimesh.Trimesh``, open3d
    ``TriangleMesh``, :class:`~pointstyle.mesh.Mesh`), sampled uniformly over its
    area (``points`` samples, default 10 000, ``seed``) with its texture, vertex or
    face colours.

    Raises :class:`~pointstyle.errors.InputTypeError` for anything else and
    :class:`~pointstyle.errors.InputError` (naming ``name``) when the object is not
    usable (wrong shape, NaN, a mesh without faces, all points coincide).
    """
    from . import mesh as mesh_

    if isinstance(obj, PointCloud):
        cloud = obj
    elif isinstance(obj, (str, os.PathLike)):
        cloud = load(obj, points)
    elif mesh_.is_mesh(obj):
        m = mesh_.as_mesh(obj, name)
        cloud = m.sample(10000 if points is None else int(points), seed=seed).cloud
    elif mesh_._is_open3d(obj, "PointCloud"):
        if len(obj.points) == 0:
            raise InputError(f"{name}: the open3d PointCloud has no points")
        try:
            cloud = PointCloud.from_open3d(obj)
        except InputError as exc:
            raise type(exc)(f"{name}: {exc}") from exc
    elif type(obj).__name__ == "PointCloud" and type(obj).__module__.startswith("trimesh"):
        if len(obj.vertices) == 0:
            raise InputError(f"{name}: the trimesh PointCloud has no points")
        try:
            cloud = PointCloud.from_trimesh(obj)
        except InputError as exc:
            raise type(exc)(f"{name}: {exc}") from exc
    elif isinstance(obj, (np.ndarray, torch.Tensor)) and getattr(obj, "ndim", 0) == 2:
        cloud = array_to_cloud(obj, name)
    else:
        try:
            arr = np.asarray(obj.detach().cpu() if isinstance(obj, torch.Tensor) else obj)
        except Exception:  # pragma: no cover - numpy raises many kinds
            arr = None
        if arr is not None and arr.ndim == 3 and arr.shape[2] in (3, 4):
            try:
                cloud = image_to_cloud(arr, points=points)
            except InputError as exc:
                raise type(exc)(f"{name}: {exc}") from exc
        elif arr is not None and arr.ndim == 2 and arr.dtype != object:
            cloud = array_to_cloud(arr, name)
        else:
            raise InputTypeError(f"{name} must be a PointCloud, a file path, an (N, 3/6/9) array or tensor (xyz, rgb, "
                                 f"normals), an (H, W, 3) image array, an open3d or trimesh cloud or mesh; got "
                                 f"{type(obj).__name__}" + (f" of shape {arr.shape}" if arr is not None and
                                                            arr.dtype != object else ""))
    _check_extent(cloud, name)
    return cloud
