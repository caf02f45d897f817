"""The whole route from photos: reconstruct, stylise, and show the stylised object from every photo's viewpoint.

:func:`photos` (``pointstyle photos CAPTURE STYLE --out DIR``) runs three
stages, each writing its outputs as it ends (atomically) with a ``stage.json``
that records the settings and a fingerprint of its inputs; a rerun with the
same settings and inputs reuses a finished stage, so a failure in a later stage
keeps the earlier ones and costs nothing to resume:

1. ``DIR/reconstruction/``: ``cloud.ply`` (dense, coloured, with normals),
   ``mesh.ply`` (vertex colours), ``stage.json`` (timings, coverage);
2. ``DIR/stylised/``: ``cloud.ply`` (the dense cloud with the style's
   colours, :func:`pointstyle.stylize` with the library's defaults),
   ``mesh.ply``, ``stage.json``;
3. ``DIR/previews/``: one PNG per photo, the stylised object rendered with
   that photo's own camera (depth-tested by ray casting) and composited over
   the photo inside its mask, ``sheet.png`` (photo, reconstruction, stylised
   for a few views) and ``stage.json``.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np

from ._version import __version__
from .capture import Capture, read_capture
from .errors import InputError, OutputError

__all__ = ["photos", "PhotosResult", "preview", "capture_fingerprint"]

PathLike = Union[str, "os.PathLike[str]"]  # noqa: F821


@dataclass
class PhotosResult:
    """What :func:`photos` made: the folders of each stage, and which stages it reused."""

    out: Path
    reconstruction: Path
    stylised: Path
    previews: Path
    reused: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)


def capture_fingerprint(cap: Capture) -> str:
    """A hash of what a capture's outputs depend on: its files (name, size, modification time) and cameras."""
    h = hashlib.sha256()
    for p in list(cap.image_paths) + [m for m in cap.mask_paths if m is not None]:
        st = Path(p).stat()
        h.update(f"{Path(p).name}:{st.st_size}:{st.st_mtime_ns};".encode())
    for c in cap.cameras:
        h.update(np.ascontiguousarray(c.P).tobytes())
    h.update(np.ascontiguousarray(cap.to_world).tobytes())
    return h.hexdigest()[:16]


def _file_fingerprint(p: Path) -> str:
    st = p.stat()
    return f"{p.name}:{st.st_size}:{st.st_mtime_ns}"


def _key(**parts: Any) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _stage_done(folder: Path, key: str, files: Sequence[str]) -> bool:
    meta = folder / "stage.json"
    if not meta.exists() or not all((folder / f).exists() for f in files):
        return False
    try:
        return json.loads(meta.read_text()).get("key") == key
    except (OSError, ValueError):
        return False


def _stage_key(folder: Path) -> Optional[str]:
    """The settings key a stage folder was made with (None: no finished stage there)."""
    try:
        return json.loads((folder / "stage.json").read_text()).get("key")
    except (OSError, ValueError, AttributeError):
        return None


def _write_stage(folder: Path, key: str, record: dict[str, Any]) -> None:
    from .ops.files import write_json

    write_json({"key": key, "version": __version__, **record}, folder / "stage.json", force=True)


def preview(capture: Capture, view: int, vertices_unit: np.ndarray, faces: np.ndarray, points_unit: np.ndarray,
            rgb: np.ndarray, *, scale: float = 1.0, scene: Any = None, tree: Any = None) -> np.ndarray:
    """The object with colours ``rgb`` (at ``points_unit``, on the mesh) seen from ``view``'s own camera,
    composited over its photo inside its mask: ``(H, W, 3)`` float in [0, 1]."""
    from .reconstruct.evaluate import render_reconstruction
    from .reconstruct.views import MeshScene

    scene = scene if scene is not None else MeshScene(vertices_unit, faces)
    cam = capture.unit_cameras(scale)[view]
    img, hit = render_reconstruction(scene, points_unit, rgb, cam, tree)
    photo = capture.image(view, scale).astype(np.float64)
    inside = hit & capture.mask(view, scale)
    return np.where(inside[..., None], img, photo)


def _sheet(rows: Sequence[Sequence[np.ndarray]], labels: Sequence[str], caption: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    h, w = rows[0][0].shape[:2]
    label_h, cap_h = 22, 22
    canvas = Image.new("RGB", (w * len(labels), label_h + h * len(rows) + cap_h), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for j, lab in enumerate(labels):
        draw.text((j * w + 6, 5), lab, fill=(0, 0, 0))
    for i, row in enumerate(rows):
        for j, tile in enumerate(row):
            canvas.paste(Image.fromarray(np.round(np.clip(tile, 0, 1) * 255).astype(np.uint8)),
                         (j * w, label_h + i * h))
    draw.text((6, label_h + h * len(rows) + 5), caption, fill=(0, 0, 0))
    return np.asarray(canvas)


def photos(capture: Union[Capture, PathLike], style: Any, out: PathLike, *, reconstruct_settings: Optional[dict] = None,
           style_settings: Optional[dict] = None, preview_scale: Optional[float] = None, sheet_views: int = 4,
           progress: bool = False, force: bool = False) -> PhotosResult:
    """Photos to stylised previews: reconstruct, stylise, render back into every photo (see the module docstring).

    Args:
        capture: a capture folder (IDR or COLMAP layout) or a :class:`~pointstyle.capture.Capture`.
        style: a style image path (or anything :func:`pointstyle.stylize` takes as a style).
        out: the output folder (created; its stage folders are reused when their settings match).
        reconstruct_settings: :class:`~pointstyle.reconstruct.ReconstructConfig` fields.
        style_settings: :class:`~pointstyle.StyleConfig` fields (default: the library's defaults, seed 0).
        preview_scale: size of the previews relative to the photos (default: at most 1024 px across).
        sheet_views: how many views the sheet shows (spread over the capture).
        progress: one line per stage (and the stylisation's progress bar).
        force: replace a stage's outputs in ``out`` that were made with other settings; without it such a
            stage is an :class:`~pointstyle.errors.OutputError` before any work (nothing is overwritten).

    Raises:
        InputError, FileFormatError: a bad capture or style, before any work.
        OutputError: ``out`` cannot be written, or holds stages of other settings (without ``force``).
    """
    from . import io as ps_io
    from .ops.files import check_folder
    from .reconstruct import ReconstructConfig, reconstruct
    from .render import save_png
    from .stylize import stylize

    say = print if progress else (lambda *a, **k: None)
    out = Path(out)
    check_folder(out, what="--out", create=True)
    cap = capture if isinstance(capture, Capture) else read_capture(capture)
    rcfg = ReconstructConfig(**(reconstruct_settings or {}))
    scfg = dict(style_settings or {})
    scfg.setdefault("seed", 0)
    style_obj = style
    style_id: Any = repr(style)
    style_name = type(style).__name__
    if isinstance(style, (str, Path)):
        sp = Path(style)
        style_obj = ps_io.load(sp)  # a bad style fails here, before the reconstruction
        style_id = _file_fingerprint(sp)
        style_name = sp.name
    from .config import StyleConfig

    StyleConfig().replace(**scfg)  # a bad style setting fails here, before the reconstruction
    if preview_scale is None:
        preview_scale = min(1.0, 1024 / max(cap.size))
    if not 0.05 <= float(preview_scale) <= 1.0:
        raise InputError(f"preview_scale must be from 0.05 to 1, got {preview_scale}")
    folders = {name: out / name for name in ("reconstruction", "stylised", "previews")}
    fp = capture_fingerprint(cap)
    rkey = _key(stage="reconstruction", capture=fp, settings=asdict(rcfg), version=__version__)
    skey = _key(stage="stylised", rec=rkey, style=style_id, settings=scfg, version=__version__)
    pkey = _key(stage="previews", styled=skey, scale=preview_scale, sheet=sheet_views, version=__version__)
    if not force:  # a stage made with other settings is a result the user has: not replaced without --force
        for (name, folder), key in zip(folders.items(), (rkey, skey, pkey)):
            made = _stage_key(folder)
            if made is not None and made != key:
                raise OutputError(f"--out {out}: {name}/ holds a result made with other settings (or another "
                                  f"capture or style); pass force=True (--force) to replace it, or choose another "
                                  f"--out")
    out.mkdir(parents=True, exist_ok=True)
    for f in folders.values():
        f.mkdir(exist_ok=True)
    result = PhotosResult(out, folders["reconstruction"], folders["stylised"], folders["previews"])

    # 1. reconstruction
    rdir = folders["reconstruction"]
    t = time.perf_counter()
    if _stage_done(rdir, rkey, ("cloud.ply", "mesh.ply", "arrays.npz")):
        result.reused.append("reconstruction")
        say("photos: reconstruction reused")
    else:
        rec = reconstruct(cap, rcfg, progress=progress)
        ps_io.save(rec.cloud, rdir / "cloud.ply", force=True)
        ps_io.save(rec.mesh(), rdir / "mesh.ply", force=True)
        _save_npz(rdir / "arrays.npz", vertices=rec.vertices, faces=rec.faces, seen=rec.seen,
                  vertex_seen=rec.vertex_seen)
        _write_stage(rdir, rkey, {"settings": asdict(rcfg), "info": rec.info, "capture": str(cap.root)})
    result.seconds["reconstruction"] = round(time.perf_counter() - t, 2)
    cloud = ps_io.load(rdir / "cloud.ply")
    arrays = np.load(rdir / "arrays.npz")
    vertices, faces = arrays["vertices"], arrays["faces"]

    # 2. stylisation of the dense cloud
    sdir = folders["stylised"]
    t = time.perf_counter()
    if _stage_done(sdir, skey, ("cloud.ply", "mesh.ply")):
        result.reused.append("stylised")
        say("photos: stylisation reused")
        styled = ps_io.load(sdir / "cloud.ply")
    else:
        r = stylize(cloud, style_obj, progress=progress, **scfg)
        styled = r.cloud
        ps_io.save(styled, sdir / "cloud.ply", force=True)
        from scipy.spatial import cKDTree

        from .mesh import Mesh

        _, nb = cKDTree(styled.xyz.double().numpy()).query(vertices, k=4, workers=-1)
        vrgb = styled.rgb.double().numpy()[nb].mean(axis=1)
        ps_io.save(Mesh(vertices=vertices, faces=faces, vertex_rgb=vrgb, kind="trimesh"), sdir / "mesh.ply", force=True)
        _write_stage(sdir, skey, {"settings": scfg, "style": style_id, "steps": r.steps, "stop_reason": r.stop_reason,
                                  "seconds": round(r.seconds, 2)})
    result.seconds["stylised"] = round(time.perf_counter() - t, 2)

    # 3. previews from every photo's own camera
    pdir = folders["previews"]
    t = time.perf_counter()
    names = [f"{n}.png" for n in cap.names]
    if _stage_done(pdir, pkey, names + ["sheet.png"]):
        result.reused.append("previews")
        say("photos: previews reused")
    else:
        from scipy.spatial import cKDTree

        from .reconstruct.evaluate import render_reconstruction
        from .reconstruct.views import MeshScene

        vu = cap.to_unit(vertices)
        pu = cap.to_unit(cloud.xyz.double().numpy())
        scene = MeshScene(vu, faces)
        tree = cKDTree(pu)
        rgb_rec = cloud.rgb.double().numpy()
        rgb_sty = styled.rgb.double().numpy()
        pick = sorted(set(np.linspace(0, len(cap) - 1, max(1, min(sheet_views, len(cap)))).round().astype(int)))
        rows = []
        for i in range(len(cap)):
            img = preview(cap, i, vu, faces, pu, rgb_sty, scale=preview_scale, scene=scene, tree=tree)
            save_png(np.round(img * 255).astype(np.uint8), pdir / names[i], force=True)
            if i in pick:
                cam = cap.unit_cameras(preview_scale)[i]
                rec_img, hit = render_reconstruction(scene, pu, rgb_rec, cam, tree)
                rows.append([cap.image(i, preview_scale), np.where(hit[..., None], rec_img, 1.0), img])
            say(f"photos: preview {i + 1}/{len(cap)}", end="\r")
        say("")
        caption = (f"{cap.root.name}: {len(cap)} photos -> reconstruction -> stylised with {style_name}, "
                   f"shown from the photos' own cameras (pointstyle {__version__})")
        save_png(_sheet(rows, ["photo", "reconstruction", "stylised, over the photo"], caption), pdir / "sheet.png",
                 force=True)
        _write_stage(pdir, pkey, {"views": len(cap), "scale": preview_scale, "sheet_views": [int(i) for i in pick]})
    result.seconds["previews"] = round(time.perf_counter() - t, 2)
    return result


def _save_npz(path: Path, **arrays: np.ndarray) -> None:
    from .ops.files import write_with

    write_with(lambda tmp: np.savez(tmp, **arrays), path, force=True, exts=(".npz",))
