"""A corpus of results with a known order, to calibrate the measures against.

Before a measure decides anything it must rank results whose quality is known
by construction. For a shape with its own angles (a torus: ``(u, v)``; a
cylinder: the angle around the axis and the height) and a style image, this
module builds, on the content's points:

- ``ideal``: the style laid on the shape by those angles, at the scale
  :func:`pointstyle.stylize` asks for (the style's bounding-box diagonal is
  ``style_scale`` times the content's, as :func:`pointstyle.prepare.prepare_style`
  lays it), its colours box-filtered to the point spacing (each point gets the
  mean of the style pixels in its ``h x h`` footprint). The scale along each
  angle is rounded (by a few percent at most) so that the style's repeat fits
  the circumference a whole number of times and the periodic styles close
  without a seam;
- ``blotchy``: the ideal's own colours rearranged into blobs: a low-frequency
  random field on the surface is cut at its quantiles into the ideal's colour
  clusters (k-means in Lab, in luminance order), each point getting a colour of
  its cluster (the look of a result that moved the palette but drew blobs
  instead of the style's structure); ``blotchy-coarse`` has blobs three times
  larger;
- ``noise``: the ideal's colours shuffled over the points (the right palette,
  no structure);
- ``palette-only``: Reinhard's colour transfer of the content's smooth colours
  to the style (:func:`pointstyle.baselines.reinhard`);
- near misses: ``rotated`` (the ideal laid at 90 degrees) and ``scaled`` (the
  ideal at twice the style's period).

The first three differ from the ideal only in where the colours go (their
palette is the ideal's, exactly for ``blotchy`` and ``noise``), so a measure of
*structure* must rank ``ideal`` above them; every measure should rank it above
``palette-only``.

Styles: :func:`stripes_image` (regular two-colour stripes), :func:`bricks_image`
(courses of red-brown bricks with light mortar, offset every other course),
:func:`tiling_image` (hexagonal tiles in three flat colours with dark grout) and,
for contrast, any photograph. Shapes: :func:`torus` and :func:`cylinder`, sampled
uniformly by area with exact normals, already normalised (centred, unit
bounding-box diagonal) as :func:`pointstyle.evaluate_result` normalises them.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional

import numpy as np
import torch

from ..cloud import PointCloud

__all__ = ["Shape", "Style", "torus", "cylinder", "stripes_image", "bricks_image", "tiling_image", "photo_style",
           "corpus",
           "RESULT_KINDS"]

RESULT_KINDS = ("ideal", "blotchy", "blotchy-coarse", "noise", "palette-only", "rotated", "scaled")
"""The results :func:`corpus` makes, in this order."""


@dataclasses.dataclass(frozen=True)
class Shape:
    """A content cloud with its own angle coordinates.

    ``a`` and ``b`` are arc lengths (in the normalised cloud's units) along the
    shape's two angles, periodic with ``period_a`` and ``period_b`` (``None``:
    not periodic, e.g. a cylinder's height).
    """

    name: str
    cloud: PointCloud
    a: np.ndarray
    b: np.ndarray
    period_a: Optional[float]
    period_b: Optional[float]


@dataclasses.dataclass(frozen=True)
class Style:
    """A style image with what the corpus needs to know about it.

    ``repeat`` is the image's repeat in pixels ``(along x, along y)`` (``None``
    for a photograph, which is wrapped with a seam); ``period`` the length in
    pixels of its dominant structure (sets the blob size of the blotchy results);
    ``clusters`` how many colour clusters the blotchy results use.
    """

    name: str
    image: np.ndarray
    repeat: Optional[tuple[int, int]]
    period: float
    clusters: int


def _normalised(xyz: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, float]:
    lo, hi = xyz.min(0), xyz.max(0)
    diag = float(np.linalg.norm(hi - lo))
    return (xyz - (lo + hi) / 2) / diag, diag


def torus(points: int = 16000, *, major: float = 1.0, minor: float = 0.45, seed: int = 0) -> Shape:
    """A torus sampled uniformly by area (rejection on the area element ``R + r cos v``).

    ``a = u * major`` (arc length along the ring at the tube's centre line) and
    ``b = v * minor`` (arc length around the tube), both scaled to the normalised
    cloud; along ``u`` the metric varies by ``(R + r cos v) / R`` (0.55 to 1.45
    for the default torus), as it does for any map by angles.
    """
    rng = np.random.default_rng(seed)
    u_all, v_all = [], []
    while sum(len(u) for u in u_all) < points:
        u = rng.uniform(0, 2 * np.pi, 2 * points)
        v = rng.uniform(0, 2 * np.pi, 2 * points)
        keep = rng.uniform(0, major + minor, 2 * points) < major + minor * np.cos(v)
        u_all.append(u[keep])
        v_all.append(v[keep])
    u = np.concatenate(u_all)[:points]
    v = np.concatenate(v_all)[:points]
    ring = major + minor * np.cos(v)
    xyz = np.stack([ring * np.cos(u), ring * np.sin(u), minor * np.sin(v)], 1)
    normals = np.stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)], 1)
    xyz, diag = _normalised(xyz, normals)
    cloud = PointCloud.create(xyz, normals, np.full_like(xyz, 0.5), dtype=torch.float64)
    return Shape("torus", cloud, u * major / diag, v * minor / diag, 2 * np.pi * major / diag,
                 2 * np.pi * minor / diag)


def cylinder(points: int = 16000, *, radius: float = 0.5, height: float = 2.0, seed: int = 0) -> Shape:
    """The side of a cylinder (no caps) about z, sampled uniformly by area.

    ``a`` is the arc length around the axis, ``b`` the height, both in the
    normalised cloud's units; ``a`` is periodic, ``b`` is not.
    """
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 2 * np.pi, points)
    z = rng.uniform(-height / 2, height / 2, points)
    xyz = np.stack([radius * np.cos(t), radius * np.sin(t), z], 1)
    normals = np.stack([np.cos(t), np.sin(t), np.zeros(points)], 1)
    xyz, diag = _normalised(xyz, normals)
    cloud = PointCloud.create(xyz, normals, np.full_like(xyz, 0.5), dtype=torch.float64)
    return Shape("cylinder", cloud, t * radius / diag, (z + height / 2) / diag, 2 * np.pi * radius / diag, None)


def stripes_image(size: int = 384, period: int = 16, *, colours=((0.95, 0.55, 0.15), (0.10, 0.15, 0.40))
                  ) -> Style:
    """Regular two-colour stripes (varying along x, half a period each), ``size x size`` pixels."""
    xx = np.arange(size)[None, :].repeat(size, 0)
    on = (xx % period) < period // 2
    c = np.asarray(colours, dtype=np.float64)
    img = np.where(on[..., None], c[0], c[1])
    return Style("stripes", np.round(img * 255).astype(np.uint8), (period, period), float(period), 3)


def bricks_image(width: int = 360, height: int = 384, *, course: int = 16, brick: int = 36, mortar: int = 3,
                 seed: int = 0) -> Style:
    """Courses of red-brown bricks (each brick its own shade) with light mortar lines,
    offset by half a brick every other course."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width]
    row = yy // course
    shifted = xx + (row % 2) * (brick // 2)
    col = (shifted // brick) % (width // brick)
    in_mortar = ((yy % course) < mortar) | ((shifted % brick) < mortar)
    n_rows, n_cols = height // course, width // brick
    base = np.array([0.62, 0.26, 0.17])
    shade = base * rng.uniform(0.8, 1.15, (n_rows, n_cols, 1)) + rng.normal(0, 0.02, (n_rows, n_cols, 3))
    img = shade[row % n_rows, col]
    img[in_mortar] = (0.86, 0.84, 0.78)
    return Style("bricks", np.round(img.clip(0, 1) * 255).astype(np.uint8), (brick, 2 * course),
                 float(2 * course), 4)


def tiling_image(width: int = 336, height: int = 384, *, pitch: int = 28, grout: int = 3,
                 colours=((0.93, 0.88, 0.74), (0.72, 0.33, 0.20), (0.25, 0.36, 0.52)),
                 grout_colour=(0.12, 0.11, 0.10)) -> Style:
    """Hexagonal tiles in three flat colours (no two neighbours alike) with dark grout lines.

    The tiles are the cells of a triangular lattice with vectors ``(pitch, 0)`` and
    ``(pitch / 2, rows)``, ``rows = round(pitch * sqrt(3) / 2)`` (whole pixels, so the
    hexagons are regular to a pixel); tile ``i, j`` has colour ``(i + 2 j) mod 3``,
    which repeats every ``3 pitch`` along x and ``2 rows`` along y. A pixel is grout
    where it lies within ``grout / 2`` of the boundary between its two nearest
    lattice points. ``width`` and ``height`` should be multiples of the repeat.
    """
    rows = int(round(pitch * math.sqrt(3) / 2))
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64) + 0.5
    j0 = np.floor(yy / rows)
    i0 = np.floor((xx - j0 * pitch / 2) / pitch)
    best = np.full(xx.shape + (2,), np.inf)  # the two nearest lattice points' distances
    colour = np.zeros(xx.shape, dtype=np.int64)
    for dj in (-1, 0, 1, 2):
        for di in (-2, -1, 0, 1, 2):
            i, j = i0 + di, j0 + dj
            d = np.hypot(xx - (i * pitch + j * pitch / 2), yy - j * rows)
            nearer = d < best[..., 0]
            best[..., 1] = np.where(nearer, best[..., 0], np.minimum(best[..., 1], d))
            best[..., 0] = np.where(nearer, d, best[..., 0])
            colour = np.where(nearer, (i + 2 * j).astype(np.int64) % 3, colour)
    # distance to the bisector of the two nearest points (at spacing about pitch): (d2^2 - d1^2) / (2 pitch)
    to_edge = (best[..., 1] ** 2 - best[..., 0] ** 2) / (2.0 * pitch)
    img = np.asarray(colours, dtype=np.float64)[colour]
    img[to_edge < grout / 2] = grout_colour
    return Style("tiling", np.round(img * 255).astype(np.uint8), (3 * pitch, 2 * rows), float(pitch), 4)


def photo_style(name: str = "coffee", image: Optional[np.ndarray] = None, *, period: float = 24.0,
                clusters: int = 6) -> Style:
    """A photograph as a style (``skimage.data.<name>()`` unless ``image`` is given); not periodic."""
    if image is None:
        import skimage.data

        image = getattr(skimage.data, name)()
    return Style(name, np.asarray(image)[:, :, :3], None, period, clusters)


# ---------------------------------------------------------------------------- laying out
def _pixel_pitch(style: Style, style_scale: float) -> float:
    """The style pixel's length in the normalised content's units (content diagonal 1)."""
    h, w = style.image.shape[:2]
    # image_to_cloud: pitch 1 / max(h, w); the cloud's bbox spans (w - 1, h - 1) pixels
    extent = math.hypot(w - 1, h - 1)
    return style_scale / extent


def _fit(length: Optional[float], repeat_px: Optional[int], pitch: float) -> float:
    """Pixels per unit length along one angle: ``1 / pitch``, rounded so a whole number of
    repeats fits a periodic circumference."""
    per_unit = 1.0 / pitch
    if length is None or repeat_px is None:
        return per_unit
    n = max(1, round(length * per_unit / repeat_px))
    return n * repeat_px / length


def _box_sample(img: np.ndarray, x: np.ndarray, y: np.ndarray, footprint: float) -> np.ndarray:
    """The mean of the image's pixels in a ``footprint``-pixel square around each (x, y), periodic."""
    from scipy.ndimage import uniform_filter

    f = img.astype(np.float64) / 255.0
    size = max(1, int(round(footprint)))
    if size > 1:
        f = np.stack([uniform_filter(f[..., c], size=size, mode="wrap") for c in range(3)], -1)
    h, w = f.shape[:2]
    # image_to_cloud puts row 0 at the top (largest y): pixel row = h - 1 - y
    xi = np.floor(x).astype(np.int64) % w
    yi = (h - 1 - np.floor(y).astype(np.int64)) % h
    return f[yi, xi].clip(0.0, 1.0)


def lay(shape: Shape, style: Style, *, style_scale: float = 2.5, spacing: Optional[float] = None,
        rotate: bool = False, stretch: float = 1.0) -> np.ndarray:
    """The style laid on the shape by its angles: ``(N, 3)`` rgb, box-filtered to the point spacing.

    Args:
        rotate: lay the image at 90 degrees (its x along the shape's second angle).
        stretch: the pattern ``stretch`` times larger (2: twice the period).
    """
    from ..ops.geometry import point_spacing

    pitch = _pixel_pitch(style, style_scale) * stretch
    h = point_spacing(shape.cloud.xyz) if spacing is None else spacing
    rep = style.repeat or (None, None)
    (a, pa), (b, pb) = ((shape.b, shape.period_b), (shape.a, shape.period_a)) if rotate else \
        ((shape.a, shape.period_a), (shape.b, shape.period_b))
    sx = _fit(pa, rep[0], pitch)
    sy = _fit(pb, rep[1], pitch)
    return _box_sample(style.image, a * sx, b * sy, h / pitch)


def _smooth_field(xyz: np.ndarray, wavelength: float, rng: np.random.Generator, modes: int = 48) -> np.ndarray:
    """A smooth random field: a sum of plane waves of one wavelength in random 3-D directions."""
    d = rng.normal(size=(modes, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    phase = rng.uniform(0, 2 * np.pi, modes)
    return np.cos(xyz @ d.T * (2 * np.pi / wavelength) + phase).sum(1)


def blotchy(xyz: np.ndarray, ideal_rgb: np.ndarray, clusters: int, wavelength: float, seed: int = 0
            ) -> np.ndarray:
    """The ideal's colours rearranged into blobs of about ``wavelength / 2`` (same multiset of colours)."""
    from scipy.cluster.vq import kmeans2

    from ..metrics.colour import lab

    rng = np.random.default_rng(seed)
    c = lab(ideal_rgb)
    _, label = kmeans2(c, clusters, seed=seed, minit="++")
    # clusters in luminance order, so the field's neighbouring levels are neighbouring colours
    means = np.array([c[label == k, 0].mean() if (label == k).any() else np.inf for k in range(clusters)])
    rank = np.argsort(np.argsort(means))
    order = np.lexsort((rng.random(len(c)), rank[label]))  # colours by cluster, shuffled inside each
    field = _smooth_field(xyz, wavelength, rng)
    out = np.empty_like(ideal_rgb)
    out[np.argsort(field, kind="stable")] = ideal_rgb[order]
    return out


def corpus(shape: Shape, style: Style, *, style_scale: float = 2.5, seed: int = 0
           ) -> dict[str, PointCloud]:
    """The results of :data:`RESULT_KINDS` for one shape and style, on the shape's points.

    Returns:
        ``{"content": the shape with smooth colours, kind: result cloud, ...}``.
    """
    from .. import methods
    from ..grid import image_to_cloud
    from .pairs import smooth_colours

    cloud = shape.cloud
    xyz = cloud.xyz.numpy()
    rng = np.random.default_rng(seed)
    ideal = lay(shape, style, style_scale=style_scale)
    period = style.period * _pixel_pitch(style, style_scale)  # in content units
    make: dict[str, Callable[[], np.ndarray]] = {
        "ideal": lambda: ideal,
        "blotchy": lambda: blotchy(xyz, ideal, style.clusters, period, seed),
        "blotchy-coarse": lambda: blotchy(xyz, ideal, style.clusters, 3 * period, seed),
        "noise": lambda: ideal[rng.permutation(len(ideal))],
        "rotated": lambda: lay(shape, style, style_scale=style_scale, rotate=True),
        "scaled": lambda: lay(shape, style, style_scale=style_scale, stretch=2.0),
    }
    content = smooth_colours(cloud)
    out = {"content": content}
    for kind in RESULT_KINDS:
        if kind == "palette-only":
            out[kind] = methods.get("reinhard").run(content, image_to_cloud(style.image).to(torch.float64)).cloud
        else:
            out[kind] = cloud.with_rgb(torch.as_tensor(make[kind](), dtype=torch.float64))
    return out
