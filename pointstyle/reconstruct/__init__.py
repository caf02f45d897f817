"""Photos in: a coloured surface (mesh and dense cloud) from masked, calibrated photos, on a CPU in a minute or two.

The route, each step in its own module:

1. :mod:`~pointstyle.reconstruct.hull`: the visual hull of the masks, the
   outer bound of the object (exact at the silhouettes, bulged at concavities
   and wherever the cameras all stand on one side).
2. :mod:`~pointstyle.reconstruct.stereo`: a depth map per view by plane sweep
   and normalised cross-correlation against its neighbouring views, over the
   depth range the hull leaves open, coarse (64 planes at half resolution)
   then fine (12 hypotheses around the coarse depth); depths the neighbours'
   depth maps do not confirm are dropped.
3. :mod:`~pointstyle.reconstruct.fuse`: the depth maps fused into one
   surface (TSDF, marching cubes), then what no confirmed depth covers filled
   from each view's smoothed depth; pieces outside the masks removed.
4. :mod:`~pointstyle.reconstruct.colour`: colours from the full photos,
   each point blended from the views that see it best (occlusion by ray
   casting).

What no camera sees is not invented: a facade photographed from the front
comes out as an open shell (its back and underside are not there), and a
surface point no view sees is flagged (``Reconstruction.seen == 0``) and left
grey. Everything is computed in the capture's unit frame (its sphere) and
written in world coordinates, the frame of the cameras.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Optional, Sequence, Union

import numpy as np

from ..capture import Camera, Capture, read_capture
from ..errors import ConfigError, InputError

__all__ = ["ReconstructConfig", "Reconstruction", "ReconstructionError", "reconstruct"]


class ReconstructionError(InputError):
    """A capture that reads well but from which no surface could be reconstructed (the message says why)."""



@dataclass(frozen=True)
class ReconstructConfig:
    """Settings of :func:`reconstruct` (every field checked on construction)."""

    resolution: int = 320
    """Voxels of the fused surface across the object's sphere (its diameter)."""
    hull_resolution: int = 128
    """Voxels of the visual hull across the sphere (it only bounds the depth search)."""
    image_size: int = 480
    """Longest side, in pixels, of the photos the depth maps are computed on (the fine level;
    the coarse level is half). Colours always come from the photos at ``colour_scale``."""
    planes: int = 64
    """Depth planes of the coarse sweep."""
    refine: int = 12
    """Depth hypotheses per pixel of the fine sweep (around the coarse depth)."""
    neighbours: int = 4
    """Views each depth map is matched against."""
    window: int = 3
    """Half-size of the correlation window, in pixels of the fine level."""
    colour_scale: float = 1.0
    """Scale of the photos colours are read from (1: full size)."""
    point_spacing: float = 1.5
    """Spacing of the dense cloud's points, in pixels of the nearest view at ``colour_scale``."""
    max_points: int = 600_000
    """Upper bound on the dense cloud's size."""
    fill: bool = True
    """Fill the mask pixels the confirmed depths leave uncovered (from each view's smoothed depth)."""
    smooth: int = 0
    """Taubin smoothing iterations of the fused mesh (0: none): removes stereo noise, keeps the volume."""
    blend: int = 3
    """How many of the views that see a point best its colour is blended from."""

    def __post_init__(self) -> None:
        def check_int(name: str, lo: int, hi: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
                raise ConfigError(f"{name} must be an integer from {lo} to {hi}, got {v!r}")

        check_int("resolution", 32, 2048)
        check_int("hull_resolution", 16, 1024)
        check_int("image_size", 32, 8192)
        check_int("planes", 3, 1024)
        check_int("refine", 3, 256)
        check_int("neighbours", 1, 16)
        check_int("window", 1, 15)
        check_int("max_points", 100, 100_000_000)
        check_int("smooth", 0, 1000)
        check_int("blend", 1, 16)
        for name, lo, hi in (("colour_scale", 0.05, 1.0), ("point_spacing", 0.25, 100.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not lo <= float(v) <= hi:
                raise ConfigError(f"{name} must be a number from {lo} to {hi}, got {v!r}")


@dataclass
class Reconstruction:
    """A reconstructed coloured surface, in world coordinates (the cameras' frame).

    Attributes:
        vertices, faces, vertex_rgb: the mesh; ``vertex_seen``: how many views see each vertex.
        cloud: a dense :class:`~pointstyle.PointCloud` on the mesh (normals towards the cameras,
            colours from the photos).
        seen: ``(N,)`` how many views see each point of ``cloud`` (0: no view; grey).
        capture: the capture it was made from.
        config: the settings.
        info: timings per stage (seconds), sizes, and what the depth maps covered.
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_rgb: np.ndarray
    vertex_seen: np.ndarray
    cloud: Any
    seen: np.ndarray
    capture: Capture
    config: ReconstructConfig
    info: dict = field(default_factory=dict)

    def mesh(self) -> Any:
        """The mesh as a :class:`pointstyle.mesh.Mesh` (vertex colours; a trimesh when saved)."""
        from ..mesh import Mesh

        return Mesh(vertices=self.vertices, faces=self.faces, vertex_rgb=self.vertex_rgb, kind="trimesh")

    def unit_vertices(self) -> np.ndarray:
        """The mesh's vertices in the capture's unit frame."""
        return self.capture.to_unit(self.vertices)


def _scale_for(capture: Capture, size: int) -> float:
    w, h = capture.size
    return min(1.0, size / max(w, h))


def _transform_normals(to_world: np.ndarray, n: np.ndarray) -> np.ndarray:
    A = to_world[:3, :3]
    m = n @ np.linalg.inv(A)  # normals transform by the inverse transpose
    return m / np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-12)


def reconstruct(capture: Union[Capture, str, "os.PathLike[str]"], config: Optional[ReconstructConfig] = None,  # noqa: F821
                *, views: Optional[Sequence[int]] = None, progress: bool = False, **settings: Any) -> Reconstruction:
    """Reconstruct a coloured surface from a capture (a folder or a :class:`~pointstyle.capture.Capture`).

    Args:
        capture: the masked, calibrated photos (:func:`~pointstyle.capture.read_capture` reads a folder).
        config: a :class:`ReconstructConfig`; ``settings`` override its fields.
        views: reconstruct from these views only (e.g. ``capture.split()[0]``, to score the held-out ones).
        progress: print one line per stage.

    Returns:
        A :class:`Reconstruction` in world coordinates.

    Raises:
        ConfigError: a setting out of range or unknown.
        InputError, FileFormatError: the capture cannot be used (see :mod:`pointstyle.capture`).
    """
    from .colour import project_colours
    from .fuse import TSDF, clean_mesh
    from .hull import hull_mesh
    from .stereo import (consistent, fill_depth, grey, local_hypotheses, neighbours, plane_hypotheses, sweep,
                         upsample_depth)
    from .views import MeshScene

    cfg = config or ReconstructConfig()
    if settings:
        unknown = set(settings) - set(ReconstructConfig.__dataclass_fields__)
        if unknown:
            from ..errors import UnknownSettingError

            raise UnknownSettingError(f"unknown reconstruct setting(s): {', '.join(sorted(unknown))}; "
                                      f"known: {', '.join(ReconstructConfig.__dataclass_fields__)}")
        cfg = ReconstructConfig(**{**asdict(cfg), **settings})
    cap = capture if isinstance(capture, Capture) else read_capture(capture)
    if views is not None:
        cap = cap.subset(views)
    info: dict[str, Any] = {"views": len(cap), "seconds": {}}
    say = print if progress else (lambda *a, **k: None)
    t0 = time.perf_counter()

    def stage(name: str, t: float) -> float:
        now = time.perf_counter()
        info["seconds"][name] = round(now - t, 2)
        say(f"reconstruct: {name} {now - t:.1f} s")
        return now

    fine = _scale_for(cap, cfg.image_size)
    coarse = fine / 2
    n = len(cap)
    cams_f = cap.unit_cameras(fine)
    cams_c = cap.unit_cameras(coarse)
    photos = [cap.image(i, cfg.colour_scale) for i in range(n)]
    from PIL import Image

    def resized(img: np.ndarray, cam: Camera) -> np.ndarray:
        im = Image.fromarray(np.round(img * 255).astype(np.uint8))
        return np.asarray(im.resize((cam.width, cam.height), Image.Resampling.BOX), dtype=np.float32) / 255.0

    rgb_f = [resized(p, c) for p, c in zip(photos, cams_f)]
    grey_f = [grey(x) for x in rgb_f]
    grey_c = [grey(resized(p, c)) for p, c in zip(photos, cams_c)]
    masks_f = [cap.mask(i, fine) for i in range(n)]
    masks_c = [cap.mask(i, coarse) for i in range(n)]
    masks_full = [cap.mask(i, cfg.colour_scale) for i in range(n)]
    t = stage("read", t0)

    hv, hf, _ = hull_mesh(cams_c, masks_c, cfg.hull_resolution)
    hull = MeshScene(hv, hf)
    t = stage("hull", t)

    nb = neighbours(cams_f, cfg.neighbours)
    ranges = []
    depth_c = []
    for i, c in enumerate(cams_c):
        h1 = hull.cast(c)
        h2 = hull.cast(c, first_hit_after=h1.depth)
        near = h1.depth
        far = np.where(h2.mask, h2.depth, near + 4.0 / cfg.resolution)
        ranges.append((near, far))
        hyp = plane_hypotheses(near, far, cfg.planes)
        r = sweep(grey_c[i], masks_c[i], c, [(grey_c[j], masks_c[j], cams_c[j]) for j in nb[i]], hyp,
                  window=max(1, cfg.window // 2 + 1))
        depth_c.append(r.depth)
    depth_c = consistent(depth_c, cams_c, nb)
    t = stage("stereo coarse", t)

    depth_f = []
    for i, c in enumerate(cams_f):
        near, far = ranges[i]
        d0 = fill_depth(depth_c[i], masks_c[i], near, far)
        up = upsample_depth(d0, masks_f[i].shape)
        ok = np.isfinite(near) & np.isfinite(far) & (far > near)
        lo, hi = (float(near[ok].min()), float(far[ok].max())) if ok.any() else (1.0, 2.0)
        step = (1.0 / lo - 1.0 / hi) / max(1, cfg.planes - 1)
        hyp = local_hypotheses(np.where(masks_f[i], up, np.nan), 3.0 * step, cfg.refine)
        r = sweep(grey_f[i], masks_f[i], c, [(grey_f[j], masks_f[j], cams_f[j]) for j in nb[i]], hyp,
                  window=cfg.window)
        depth_f.append(r.depth)
    depth_f = consistent(depth_f, cams_f, nb)
    info["depth_coverage"] = round(float(np.mean([np.isfinite(d)[m].mean() for d, m in zip(depth_f, masks_f)])), 4)
    t = stage("stereo fine", t)

    voxel = 2.0 / cfg.resolution
    tsdf = TSDF(voxel)
    for c, d in zip(cams_f, depth_f):
        tsdf.integrate(c, d)
    v, f = tsdf.mesh()
    filled = 0
    if cfg.fill:
        first = MeshScene(v, f)
        hull_views = 0
        for i, c in enumerate(cams_f):
            seen_depth = first.cast(c).depth if len(f) else np.full(masks_f[i].shape, np.inf)
            known = masks_f[i] & np.isfinite(seen_depth)
            holes = masks_f[i] & ~known
            if not holes.any():
                continue
            hull_d = hull.cast(c).depth
            far_f = upsample_depth(ranges[i][1], masks_f[i].shape)
            # Where the hull lies on the confirmed surface (an object seen from all round), the hull is
            # the fill; where it bulges (a facade seen from the front), the first surface as this view
            # sees it, extended smoothly over the rest of the mask. Either way every view fills from
            # one surface, so the fills agree.
            both = known & np.isfinite(hull_d)
            gap = np.abs(seen_depth[both] - hull_d[both])
            if both.sum() < 50 or np.median(gap) <= 2.0 * voxel:
                full = np.where(np.isfinite(hull_d), hull_d, np.nan)
                hull_views += 1
            else:
                full = fill_depth(np.where(known, seen_depth, np.nan), masks_f[i], hull_d, far_f)
            tsdf.integrate(c, np.where(holes, full, np.nan))
            filled += int(holes.sum())
        v, f = tsdf.mesh()
        info["hull_filled_views"] = hull_views
    info["filled_pixels"] = filled
    if not len(f):
        raise ReconstructionError(f"{cap.root}: no surface could be matched between the photos (no view's depth "
                                  f"was confirmed by its neighbours): the photos may lack texture, overlap too "
                                  f"little, or the cameras may not fit them")
    keep = clean_mesh(v, f, cams_f, masks_f)
    f = f[keep]
    used = np.unique(f)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    v, f = v[used], remap[f]
    if cfg.smooth and len(f):
        import open3d as o3d

        om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f.astype(np.int32)))
        om = om.filter_smooth_taubin(number_of_iterations=cfg.smooth)
        v = np.asarray(om.vertices, dtype=np.float64)
    t = stage("fuse", t)

    # colours from the photos, for the vertices and for a dense cloud on the surface
    surface = MeshScene(v, f)
    cams_col = cap.unit_cameras(cfg.colour_scale)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = 0.5 * np.linalg.norm(fn, axis=1)
    vn = np.zeros_like(v)
    np.add.at(vn, f.ravel(), np.repeat(fn, 3, axis=0))
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
    tol = 2.0 * voxel
    # the dense cloud: spacing of point_spacing pixels of the closest view
    depth_min = min(float(np.min(z[z > 0])) for z in (c.project(v)[1] for c in cams_col)) if len(v) else 1.0
    pix = depth_min / cams_col[0].K[0, 0]
    spacing = cfg.point_spacing * pix
    total = float(area.sum())
    count = int(min(cfg.max_points, max(1000, total / spacing ** 2)))
    rng = np.random.default_rng(0)
    fi = rng.choice(len(f), size=count, p=area / area.sum()) if len(f) else np.zeros(0, np.int64)
    r1, r2 = rng.random(count), rng.random(count)
    s1 = np.sqrt(r1)
    bary = np.stack([1 - s1, s1 * (1 - r2), s1 * r2], axis=1)
    pts = np.einsum("nk,nkd->nd", bary, v[f[fi]])
    pn = fn[fi] / np.maximum(np.linalg.norm(fn[fi], axis=1, keepdims=True), 1e-12)
    prgb, pseen = project_colours(pts, pn, cams_col, photos, masks_full, surface, tolerance=tol, best=cfg.blend)
    grey_unseen = np.array([0.5, 0.5, 0.5])
    prgb[pseen == 0] = grey_unseen
    # the mesh's vertices take the mean of their 4 nearest cloud points (the cloud is the finer sampling)
    from scipy.spatial import cKDTree

    _, near_i = cKDTree(pts).query(v, k=min(4, len(pts)), workers=-1)
    near_i = near_i.reshape(len(v), -1)
    vrgb = prgb[near_i].mean(axis=1)
    vseen = pseen[near_i].max(axis=1)
    t = stage("colour", t)

    from ..cloud import PointCloud

    to_world = cap.to_world
    world_v = cap.from_unit(v)
    cloud = PointCloud.create(cap.from_unit(pts), _transform_normals(to_world, pn), prgb, dtype=None)
    info.update(vertices=int(len(v)), faces=int(len(f)), points=int(count), voxel_world=float(
        voxel * np.cbrt(abs(np.linalg.det(to_world[:3, :3])))), unseen_points=int((pseen == 0).sum()),
        image_scale=round(fine, 4))
    info["seconds"]["total"] = round(time.perf_counter() - t0, 2)
    return Reconstruction(vertices=world_v, faces=f, vertex_rgb=vrgb, vertex_seen=vseen, cloud=cloud, seen=pseen,
                          capture=cap, config=cfg, info=info)
