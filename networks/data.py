"""Procedural, seeded training data for the feature networks.

Every sample is made by the library itself from code, never downloaded:

- a **shape**: a trimesh primitive (icosphere, box, cylinder, capsule, torus,
  cone) or the union of two (concatenated meshes), optionally deformed
  (anisotropic scale, bend or twist of its vertices), scaled to unit
  bounding-box diagonal and rotated at random;
- sampled to ``N`` surface points with :meth:`PointCloud.from_trimesh` (face
  normals; ``N`` drawn from a range, so the density varies) and jittered;
- a **solid texture** evaluated at the 3-D points (no UV map): stripes,
  checkers, dots, Voronoi cells, band-limited noise, gradients, or a crop of a
  photograph from ``skimage.data`` projected along a random axis, in a random
  two- or three-colour palette (the photographs keep their own colours).

The texture's characteristic length (stripe or checker period, dot pitch, cell
size, noise wavelength, ramp length, photograph crop width / 4) is drawn in
units of the sample's point spacing, ``sqrt(area / N)`` (the unit
:func:`pointstyle.ops.geometry.point_spacing` estimates and the networks measure
their kernels in), log-uniformly inside one of the bins :data:`SCALE_EDGES`
(3 to 48 spacings: from just above the sampling limit to about the receptive
field of ``LocalNet``'s deepest layer). On a sparse sample the largest bin can
exceed the shape itself (a shape of ``N`` points is roughly ``sqrt(N)``
spacings across): the label is still the texture's scale.

Labels, one integer each: ``texture`` (index into :data:`TEXTURES`),
``scale`` (bin of :data:`SCALE_EDGES`) and ``shape`` (index into
:data:`SHAPES`); ``deform`` (index into :data:`DEFORMS`) and ``points`` are
recorded too but are not training targets.

>>> from pointstyle.networks import data
>>> cloud, labels = data.make_sample(0)
>>> sorted(labels)
['deform', 'points', 'scale', 'shape', 'texture']

The same seed gives the same sample, bit for bit; ``make_dataset(n, seed)``
gives sample ``i`` from the seed ``(seed, i)``, so a dataset's first samples do
not depend on ``n``.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, Optional, Sequence, Union

import numpy as np
import torch
from scipy import ndimage
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ..cloud import PointCloud
from ..errors import ConfigError
from ..ops.geometry import grid_subsample

__all__ = [
    "TEXTURES", "SHAPES", "DEFORMS", "SCALE_EDGES", "IMAGES", "TASKS", "n_classes",
    "stripes", "checkers", "dots", "voronoi", "noise", "gradient", "image_projection",
    "random_palette", "make_shape", "make_texture", "make_sample", "make_dataset", "recipe",
]

#: Texture families (the ``texture`` label is the index).
TEXTURES: tuple[str, ...] = ("stripes", "checkers", "dots", "voronoi", "noise", "gradient", "image")
#: Shape families (the ``shape`` label is the index); "union" is two primitives concatenated.
SHAPES: tuple[str, ...] = ("sphere", "box", "cylinder", "capsule", "torus", "cone", "union")
#: Vertex deformations (the ``deform`` entry; not a training target).
DEFORMS: tuple[str, ...] = ("none", "scale", "bend", "twist")
#: Edges of the texture scale bins, in point spacings (bin ``b``: ``[edges[b], edges[b + 1])``).
SCALE_EDGES: tuple[float, ...] = (3.0, 6.0, 12.0, 24.0, 48.0)
#: The ``skimage.data`` photographs the image texture crops.
IMAGES: tuple[str, ...] = ("coffee", "chelsea", "astronaut")
#: The training targets, in order.
TASKS: tuple[str, ...] = ("texture", "scale", "shape")

_PRIMITIVES = SHAPES[:-1]


def n_classes() -> dict[str, int]:
    """Number of classes of each training target: ``{"texture": 7, "scale": 4, "shape": 7}``."""
    return {"texture": len(TEXTURES), "scale": len(SCALE_EDGES) - 1, "shape": len(SHAPES)}


def recipe(points_range: Sequence[int] = (1024, 4096), jitter: float = 0.1) -> dict[str, Any]:
    """A JSON-able description of the data (written into a weights card)."""
    return {"generator": "pointstyle.networks.data", "textures": list(TEXTURES), "shapes": list(SHAPES),
            "deforms": list(DEFORMS), "scale_edges_spacings": list(SCALE_EDGES), "images": list(IMAGES),
            "points_range": [int(points_range[0]), int(points_range[1])], "jitter_spacings": float(jitter),
            "tasks": list(TASKS)}


# ---------------------------------------------------------------------------- textures (pure functions)
def _ramp(t: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """Colours at ``t`` in [0, 1] on the piecewise-linear ramp through ``colours`` ``(C, 3)``."""
    c = np.asarray(colours, dtype=np.float64)
    x = np.clip(t, 0.0, 1.0) * (len(c) - 1)
    i = np.minimum(np.floor(x).astype(int), len(c) - 2) if len(c) > 1 else np.zeros(len(x), int)
    if len(c) == 1:
        return np.repeat(c, len(x), axis=0)
    f = (x - i)[:, None]
    return c[i] * (1 - f) + c[i + 1] * f


def stripes(xyz: np.ndarray, direction: Sequence[float], period: float, colours: np.ndarray,
            phase: float = 0.0) -> np.ndarray:
    """Hard-edged stripes across ``direction``: planes ``x . d = const`` share a colour.

    Args:
        xyz: ``(N, 3)`` points.
        direction: the stripes' normal (colour changes along it, not across it).
        period: length of one repeat (all ``C`` colour bands).
        colours: ``(C, 3)`` band colours in [0, 1], in order.
        phase: offset of the pattern, in periods.

    Returns:
        ``(N, 3)`` colours.
    """
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    c = np.asarray(colours, dtype=np.float64)
    t = np.mod(xyz @ d / period + phase, 1.0)
    return c[np.minimum((t * len(c)).astype(int), len(c) - 1)]


def checkers(xyz: np.ndarray, rotation: np.ndarray, period: float, colours: np.ndarray,
             offset: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """A solid 3-D checkerboard (cubes of side ``period / 2``) in a rotated frame.

    Args:
        xyz: ``(N, 3)`` points.
        rotation: ``(3, 3)`` rotation of the cube lattice.
        period: two cube sides.
        colours: ``(C, 3)``; the cube with integer coordinates ``(i, j, k)`` gets
            colour ``(i + j + k) mod C``.
        offset: lattice offset, in periods.

    Returns:
        ``(N, 3)`` colours.
    """
    c = np.asarray(colours, dtype=np.float64)
    q = np.floor((xyz @ np.asarray(rotation).T) / (period / 2) + 2 * np.asarray(offset)).astype(np.int64)
    return c[np.mod(q.sum(1), len(c))]


def dots(xyz: np.ndarray, centres: np.ndarray, radius: float, background: Sequence[float],
         dot_colours: np.ndarray) -> np.ndarray:
    """Round dots of ``radius`` around ``centres`` (points on the surface) on a background.

    Args:
        xyz: ``(N, 3)`` points.
        centres: ``(M, 3)`` dot centres.
        radius: dot radius.
        background: background colour.
        dot_colours: ``(M, 3)`` colour of each dot.

    Returns:
        ``(N, 3)`` colours.
    """
    d, i = cKDTree(centres).query(xyz, k=1)
    out = np.tile(np.asarray(background, dtype=np.float64), (len(xyz), 1))
    inside = d < radius
    out[inside] = np.asarray(dot_colours, dtype=np.float64)[i[inside]]
    return out


def voronoi(xyz: np.ndarray, seeds: np.ndarray, cell_colours: np.ndarray, border: float = 0.0,
            border_colour: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Voronoi cells of ``seeds``, each in its own colour, with optional borders.

    Args:
        xyz: ``(N, 3)`` points.
        seeds: ``(M, 3)`` cell seeds, ``M >= 2``.
        cell_colours: ``(M, 3)``.
        border: a point whose second-nearest seed is less than this much farther
            than its nearest lies on a border.
        border_colour: colour of the borders.

    Returns:
        ``(N, 3)`` colours.
    """
    d, i = cKDTree(seeds).query(xyz, k=2)
    out = np.asarray(cell_colours, dtype=np.float64)[i[:, 0]].copy()
    if border > 0:
        out[(d[:, 1] - d[:, 0]) < border] = np.asarray(border_colour, dtype=np.float64)
    return out


def noise(xyz: np.ndarray, directions: np.ndarray, frequencies: np.ndarray, phases: np.ndarray,
          colours: np.ndarray, contrast: float = 1.0) -> np.ndarray:
    """Band-limited noise: a sum of plane waves, mapped through a colour ramp.

    ``s(x) = sum_j cos(2 pi f_j d_j . x + phi_j) / sqrt(M / 2)`` is about unit
    variance; the colour is the ramp at ``0.5 + 0.5 tanh(contrast * s)``.

    Args:
        xyz: ``(N, 3)`` points.
        directions: ``(M, 3)`` unit wave directions.
        frequencies: ``(M,)`` spatial frequencies (1 / wavelength).
        phases: ``(M,)`` phases in radians.
        colours: ``(C, 3)`` ramp colours.
        contrast: steepness of the mapping (large: nearly two-tone blobs).

    Returns:
        ``(N, 3)`` colours.
    """
    arg = 2 * np.pi * (xyz @ np.asarray(directions).T) * np.asarray(frequencies)[None, :] + np.asarray(phases)
    s = np.cos(arg).sum(1) / math.sqrt(len(frequencies) / 2)
    return _ramp(0.5 + 0.5 * np.tanh(contrast * s), colours)


def gradient(xyz: np.ndarray, origin: Sequence[float], length: float, colours: np.ndarray,
             direction: Optional[Sequence[float]] = None) -> np.ndarray:
    """A colour ramp over ``length``, mirrored beyond it (a triangle wave).

    Linear along ``direction`` when given, else radial around ``origin``.

    Args:
        xyz: ``(N, 3)`` points.
        origin: where the ramp starts.
        length: distance from the first to the last colour.
        colours: ``(C, 3)`` ramp colours.
        direction: the ramp's direction, or ``None`` for a radial gradient.

    Returns:
        ``(N, 3)`` colours.
    """
    rel = xyz - np.asarray(origin, dtype=np.float64)
    if direction is None:
        t = np.linalg.norm(rel, axis=1) / length
    else:
        d = np.asarray(direction, dtype=np.float64)
        t = rel @ (d / np.linalg.norm(d)) / length
    tri = 1.0 - np.abs(np.mod(t, 2.0) - 1.0)  # 0 -> 1 -> 0 every 2 lengths
    return _ramp(tri, colours)


def image_projection(xyz: np.ndarray, image: np.ndarray, axis: Sequence[float], width: float,
                     centre: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """An image projected along ``axis`` onto the points (mirror-tiled beyond its edges).

    Args:
        xyz: ``(N, 3)`` points.
        image: ``(H, W, 3)`` float image in [0, 1].
        axis: projection direction; the image lies in the plane perpendicular to it.
        width: the length the image's width spans.
        centre: image coordinates (in widths) that the origin maps to, relative to
            the image's corner.

    Returns:
        ``(N, 3)`` colours (bilinear).
    """
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    h, w = image.shape[:2]
    px = w / width
    cols = (xyz @ e1) * px + centre[0] * w
    rows = (xyz @ e2) * px + centre[1] * w
    out = np.empty((len(xyz), 3))
    for ch in range(3):
        out[:, ch] = ndimage.map_coordinates(image[..., ch], [rows, cols], order=1, mode="mirror")
    return out.clip(0.0, 1.0)


@lru_cache(maxsize=None)
def _image(name: str) -> np.ndarray:
    import skimage.data

    img = np.asarray(getattr(skimage.data, name)(), dtype=np.float64)[..., :3] / 255.0
    img.setflags(write=False)
    return img


def random_palette(rng: np.random.Generator, n: Optional[int] = None, min_distance: float = 0.35) -> np.ndarray:
    """Two or three random colours at least ``min_distance`` apart (RGB, Euclidean).

    Returns:
        ``(n, 3)`` float64 colours in [0, 1].
    """
    n = int(rng.integers(2, 4)) if n is None else int(n)
    for _ in range(100):
        c = rng.uniform(0.0, 1.0, (n, 3))
        d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(n) * 9
        if d.min() >= min_distance:
            return c
    return c  # pragma: no cover - 100 rejections are vanishingly rare


def _unit(rng: np.random.Generator, m: Optional[int] = None) -> np.ndarray:
    v = rng.normal(size=(3,) if m is None else (m, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ---------------------------------------------------------------------------- shapes
@lru_cache(maxsize=None)
def _primitive(family: str, variant: int):
    """A canonical primitive (about unit size, +z its long axis), finely subdivided so
    that vertex deformations bend it smoothly. Cached: treat as read-only."""
    import trimesh

    c = trimesh.creation
    if family == "sphere":
        mesh = c.icosphere(subdivisions=3, radius=0.5)
    elif family == "box":
        mesh = c.box(extents=[(1.0, 1.0, 1.0), (1.0, 0.6, 1.4), (0.4, 0.8, 1.6)][variant])
    elif family == "cylinder":
        r, hgt = [(0.5, 1.0), (0.3, 1.6), (0.6, 0.5)][variant]
        mesh = c.cylinder(radius=r, height=hgt, sections=40)
    elif family == "capsule":
        r, hgt = [(0.35, 0.8), (0.25, 1.4), (0.45, 0.3)][variant]
        mesh = c.capsule(height=hgt, radius=r, count=[24, 24])
    elif family == "torus":
        minor = [0.12, 0.22, 0.32][variant]
        mesh = c.torus(major_radius=0.5, minor_radius=minor, major_sections=48, minor_sections=20)
    elif family == "cone":
        r, hgt = [(0.5, 1.0), (0.3, 1.4), (0.6, 0.6)][variant]
        mesh = c.cone(radius=r, height=hgt, sections=40)
    else:  # pragma: no cover - guarded by the callers
        raise ConfigError(f"unknown primitive {family!r}")
    mesh = mesh.subdivide_to_size(0.08, max_iter=12)
    return np.ascontiguousarray(mesh.vertices, dtype=np.float64), np.ascontiguousarray(mesh.faces)


def _deform(v: np.ndarray, kind: str, rng: np.random.Generator) -> np.ndarray:
    """Deform vertices ``v`` (about unit size, centred): anisotropic scale, bend about
    the y axis or twist about the z axis, with random strength."""
    v = v - (v.min(0) + v.max(0)) / 2
    if kind == "scale":
        return v * np.exp(rng.uniform(-0.5, 0.5, 3))
    if kind == "bend":
        kappa = rng.uniform(0.6, 2.0) * rng.choice([-1.0, 1.0])  # curvature, per unit length
        r = 1.0 / kappa
        ang = kappa * v[:, 2]
        x = r - (r - v[:, 0]) * np.cos(ang)
        z = (r - v[:, 0]) * np.sin(ang)
        return np.stack([x, v[:, 1], z], 1)
    if kind == "twist":
        tau = rng.uniform(1.0, 3.0) * rng.choice([-1.0, 1.0])  # radians per unit length
        ang = tau * v[:, 2]
        ca, sa = np.cos(ang), np.sin(ang)
        return np.stack([ca * v[:, 0] - sa * v[:, 1], sa * v[:, 0] + ca * v[:, 1], v[:, 2]], 1)
    return v


def _shape_mesh(rng: np.random.Generator, family: str):
    """A random mesh of one shape family: (vertices, faces) before normalisation."""
    if family == "union":
        parts = []
        for j in range(2):
            sub = _PRIMITIVES[int(rng.integers(len(_PRIMITIVES)))]
            v, f = _primitive(sub, int(rng.integers(3)))
            v = Rotation.random(rng=rng).apply(v * rng.uniform(0.5, 1.0))
            if j == 1:
                v = v + _unit(rng) * rng.uniform(0.3, 0.6)
            parts.append((v, f))
        off = len(parts[0][0])
        return np.concatenate([parts[0][0], parts[1][0]]), np.concatenate([parts[0][1], parts[1][1] + off])
    v, f = _primitive(family, int(rng.integers(3)))
    return v.copy(), f


def make_shape(
    rng: np.random.Generator,
    points_range: Sequence[int] = (1024, 4096),
    *,
    jitter: float = 0.1,
    shape: Optional[int] = None,
    deform: Optional[int] = None,
) -> tuple[PointCloud, dict[str, int], float]:
    """A random grey surface sample: the geometry half of :func:`make_sample`.

    Args:
        rng: the source of randomness (consumed).
        points_range: ``(lo, hi)``; the number of points is drawn uniformly in ``[lo, hi]``.
        jitter: largest point jitter (normal, per axis), in point spacings; the
            amount is drawn uniformly in ``[0, jitter]``.
        shape: force this shape family (index into :data:`SHAPES`).
        deform: force this deformation (index into :data:`DEFORMS`).

    Returns:
        ``(cloud, labels, unit)``: the cloud (float32, mid-grey, about unit
        bounding-box diagonal, centred), ``{"shape", "deform", "points"}`` and the
        point spacing ``sqrt(area / N)`` in the cloud's units.
    """
    import trimesh

    lo, hi = int(points_range[0]), int(points_range[1])
    if not 16 <= lo <= hi:
        raise ConfigError(f"points_range must be (lo, hi) with 16 <= lo <= hi, got {tuple(points_range)}")
    s = int(rng.integers(len(SHAPES))) if shape is None else int(shape)
    dk = int(rng.integers(len(DEFORMS))) if deform is None else int(deform)
    if not (0 <= s < len(SHAPES) and 0 <= dk < len(DEFORMS)):
        raise ConfigError(f"shape must be in [0, {len(SHAPES)}) and deform in [0, {len(DEFORMS)})")
    v, f = _shape_mesh(rng, SHAPES[s])
    v = _deform(v, DEFORMS[dk], rng)
    v = Rotation.random(rng=rng).apply(v)
    lo_v, hi_v = v.min(0), v.max(0)
    v = (v - (lo_v + hi_v) / 2) / np.linalg.norm(hi_v - lo_v)
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
    n = int(rng.integers(lo, hi + 1))
    cloud = PointCloud.from_trimesh(mesh, n, seed=int(rng.integers(2**31 - 1)))
    unit = math.sqrt(float(mesh.area) / n)
    xyz = cloud.xyz.double().numpy() + rng.normal(size=(n, 3)) * rng.uniform(0.0, jitter) * unit
    cloud = PointCloud(torch.from_numpy(xyz).float(), cloud.normals, cloud.rgb)
    return cloud, {"shape": s, "deform": dk, "points": n}, unit


# ---------------------------------------------------------------------------- random textures
def make_texture(
    rng: np.random.Generator,
    xyz: Union[np.ndarray, torch.Tensor],
    unit: float,
    *,
    texture: Optional[int] = None,
    scale: Optional[int] = None,
) -> tuple[np.ndarray, dict[str, int]]:
    """A random solid texture at the points: the colour half of :func:`make_sample`.

    Args:
        rng: the source of randomness (consumed).
        xyz: ``(N, 3)`` points.
        unit: the point spacing (lengths are drawn in these units).
        texture: force this family (index into :data:`TEXTURES`).
        scale: force this scale bin (index of :data:`SCALE_EDGES`).

    Returns:
        ``(rgb, labels)``: ``(N, 3)`` float64 colours in [0, 1] and
        ``{"texture", "scale"}``.
    """
    x = xyz.detach().cpu().double().numpy() if isinstance(xyz, torch.Tensor) else np.asarray(xyz, np.float64)
    n_scales = len(SCALE_EDGES) - 1
    t = int(rng.integers(len(TEXTURES))) if texture is None else int(texture)
    b = int(rng.integers(n_scales)) if scale is None else int(scale)
    if not (0 <= t < len(TEXTURES) and 0 <= b < n_scales):
        raise ConfigError(f"texture must be in [0, {len(TEXTURES)}) and scale in [0, {n_scales})")
    length = unit * math.exp(rng.uniform(math.log(SCALE_EDGES[b]), math.log(SCALE_EDGES[b + 1])))
    pal = random_palette(rng)
    name = TEXTURES[t]
    if name == "stripes":
        rgb = stripes(x, _unit(rng), length, pal, rng.uniform())
    elif name == "checkers":
        rgb = checkers(x, Rotation.random(rng=rng).as_matrix(), length, pal[:2], rng.uniform(size=3))
    elif name == "dots":
        # centres: one point per voxel of ``length`` (in a random frame), so the dots
        # are about evenly spread and rarely touch
        turned = Rotation.random(rng=rng).apply(x) + rng.uniform(0, length, 3)
        centres = x[grid_subsample(turned, length)]
        cols = pal[1:][rng.integers(len(pal) - 1, size=len(centres))]
        rgb = dots(x, centres, rng.uniform(0.2, 0.32) * length, pal[0], cols)
    elif name == "voronoi":
        # seeds: a random subset of the points (they lie on the surface), one per length**2 of area
        m = int(np.clip(round(len(x) * unit ** 2 / length ** 2), 2, len(x)))
        seeds = x[rng.choice(len(x), size=m, replace=False)]
        cols = pal[rng.integers(len(pal), size=m)] * rng.uniform(0.75, 1.0, (m, 1))
        border = rng.choice([0.0, rng.uniform(0.08, 0.15) * length])
        rgb = voronoi(x, seeds, cols.clip(0, 1), border, pal.min(0) * 0.3)
    elif name == "noise":
        m = 16
        freqs = np.exp(rng.uniform(-0.35, 0.35, m)) / length
        rgb = noise(x, _unit(rng, m), freqs, rng.uniform(0, 2 * np.pi, m), pal, rng.uniform(0.7, 3.0))
    elif name == "gradient":
        radial = rng.uniform() < 0.3
        origin = x[rng.integers(len(x))]
        rgb = gradient(x, origin, 2.0 * length, pal, None if radial else _unit(rng))
    else:  # image: a crop of a photograph, 4 lengths wide
        img = _image(IMAGES[int(rng.integers(len(IMAGES)))])
        h, w = img.shape[:2]
        for _ in range(10):  # skip nearly flat crops (sky, a wall): they carry no texture
            side = int(rng.integers(min(h, w) // 4, min(h, w) // 2 + 1))
            r0, c0 = int(rng.integers(0, h - side + 1)), int(rng.integers(0, w - side + 1))
            crop = img[r0:r0 + side, c0:c0 + side]
            if crop.std(axis=(0, 1)).max() > 0.08:
                break
        rgb = image_projection(x, crop, _unit(rng), 4.0 * length, rng.uniform(0, 1, 2))
    return np.asarray(rgb, dtype=np.float64).clip(0.0, 1.0), {"texture": t, "scale": b}


# ---------------------------------------------------------------------------- samples
def _rng(rng_or_seed: Union[int, Sequence[int], np.random.Generator]) -> np.random.Generator:
    if isinstance(rng_or_seed, np.random.Generator):
        return rng_or_seed
    return np.random.default_rng(rng_or_seed)


def make_sample(
    rng_or_seed: Union[int, Sequence[int], np.random.Generator],
    points_range: Sequence[int] = (1024, 4096),
    *,
    jitter: float = 0.1,
    texture: Optional[int] = None,
    scale: Optional[int] = None,
    shape: Optional[int] = None,
) -> tuple[PointCloud, dict[str, int]]:
    """One random coloured surface sample and its labels.

    Args:
        rng_or_seed: a ``numpy.random.Generator`` (consumed) or a seed for one.
        points_range: ``(lo, hi)``: the number of points is drawn in ``[lo, hi]``.
        jitter: largest point jitter, in point spacings.
        texture, scale, shape: force these labels (indices), else drawn uniformly.

    Returns:
        ``(cloud, labels)``: a float32 :class:`PointCloud` with face normals (about
        unit bounding-box diagonal) and ``{"texture", "scale", "shape", "deform",
        "points"}`` (ints).
    """
    rng = _rng(rng_or_seed)
    cloud, labels, unit = make_shape(rng, points_range, jitter=jitter, shape=shape)
    rgb, tex = make_texture(rng, cloud.xyz, unit, texture=texture, scale=scale)
    return cloud.with_rgb(torch.from_numpy(rgb).float()), {**tex, **labels}


def make_dataset(
    n: int,
    seed: int,
    points_range: Sequence[int] = (1024, 4096),
    *,
    jitter: float = 0.1,
    balanced: bool = True,
) -> list[tuple[PointCloud, dict[str, int]]]:
    """``n`` samples; sample ``i`` is drawn from the seed ``(seed, i)``.

    Args:
        n: number of samples.
        seed: the dataset's seed (the same seed gives identical data).
        points_range: see :func:`make_sample`.
        jitter: see :func:`make_sample`.
        balanced: cycle the texture family (sample ``i`` has family ``i mod 7``),
            so every family occurs once ``n >= 7``; the other labels stay random.

    Returns:
        A list of ``(cloud, labels)``.
    """
    if n < 0:
        raise ConfigError(f"n must be non-negative, got {n}")
    return [make_sample(np.random.default_rng([int(seed), i]), points_range, jitter=jitter,
                        texture=(i % len(TEXTURES)) if balanced else None) for i in range(int(n))]
