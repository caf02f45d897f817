"""Structure: do the result's local colour patches look like the style's?

The variogram (:func:`~pointstyle.metrics.colour.pattern_distance`) summarises
a pattern in five numbers averaged over all directions, and is blind to
colour; the texture statistics (:func:`~pointstyle.metrics.colour.texture_distance`)
keep a mean and a spread per ball. Neither looks at *shape*. This module
compares the patches themselves. (Measured in ``benchmarks/bm_calibration.py``:
on its corpus the variogram and the texture statistics do rank the ideal above
blotchy, noise and palette-only results for stripes, bricks and the demo
stripes; the neighbour difference fails on the demo stripes; on the photograph the texture
statistics put a Reinhard recolour above the ideal.)

**Patches** (:func:`surface_patches`). Around each of 1000 (by default) random
anchors, the neighbours within reach are laid in the anchor's tangent plane by
an approximate exponential map (each neighbour at its chord length from the
anchor, in the direction of its projection on the plane, so a curved surface is
unrolled rather than squashed), and their Lab colours are splatted bilinearly
into a ``grid x grid`` raster of cells of ``cell`` length (a box filter at the
cell size, the same on a random surface sample and on an image's pixel grid).
Each patch is then turned to a canonical orientation: the dominant gradient
direction of its colours (the structure tensor of the raster) along the
patch's x axis, and re-splatted. What is left of the orientation (a half turn,
a mirror) is removed by comparing each patch with the four flips of the other
side's. So the measure is invariant to rotation and mirroring of the pattern
(the direction stripes run is a choice of the user's, see ``StyleConfig``),
needs no tangent field and no network. Anchors whose raster is less than 90 %
covered (an image's border, a cylinder's rim) are left out.

**Distance** (:func:`structure_distance`). A bidirectional nearest-neighbour
patch distance (the "bidirectional similarity" of Simakov et al. 2008): each
result patch to its nearest style patch (is every part of the result something
the style contains?) and each style patch to its nearest result patch (is every
part of the style somewhere in the result?), the mean squared distances of the
two directions averaged, divided by the number of cells, square-rooted: an
RMS Lab difference per cell. Computed at three scales (cells of 1, 2 and 4
point spacings, 6 x 6 cells: patches 6, 12 and 24 spacings wide; at 4 the cloud
is voxel-averaged at 2 spacings first) and averaged. The finest scale is what
tells per-point noise from the style; the coarser two what tell blobs and
smooth recolours from bands and courses.

What it gives on the calibration corpus: per-point noise pays at both scales
(no style patch is noise); a smooth recolour pays the style's contrast (no style
patch of the striped style is uniform at the coarse scale); blobs in the right
colours pay because a blob's interior is a uniform patch and its boundary a
curve, where the style has bands or courses of a fixed width; the style itself
laid on a shape, distorted by the shape's metric, scores lowest.

Cost: linear in the anchors and in the points within a patch's reach, not in
the cloud's size (beyond building a k-d tree): 1000 anchors a side, three
scales, a 20k-point result against a 60k-point laid-out style: 1.5 s of CPU on
one core of the 2-core test machine.
Deterministic for a seed (anchors from ``numpy.random.default_rng``, no
randomised algorithms).
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
from scipy.spatial import cKDTree

from ..cloud import PointCloud
from ..errors import InputError
from . import _checks as chk

__all__ = ["surface_patches", "patch_sets", "patch_distance", "structure_distance", "STRUCTURE_SCALES"]

STRUCTURE_SCALES: tuple[float, ...] = (1.0, 2.0, 4.0)
"""Default cell sizes of :func:`structure_distance`, in point spacings (patches 6, 12 and 24 spacings wide)."""

_COVERAGE = 0.9  # fraction of a patch's cells that must hold samples
_NORMAL_AGREEMENT = 0.3  # neighbours whose normal turns further from the anchor's are another sheet
_PAIR_BLOCK = 2_000_000  # neighbour pairs held at once


def _frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Any tangent frame per normal (the patch orientation is canonicalised afterwards)."""
    helper = np.where(np.abs(normals[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(helper, normals)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t, np.cross(normals, t)


def _splat(ax: np.ndarray, x: np.ndarray, y: np.ndarray, colour: np.ndarray, n_anchor: int, grid: int,
           cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear splat of samples ``(x, y)`` (anchor index ``ax``) into ``grid x grid`` cells.

    Returns ``(sum of weight * colour (A, G, G, 3), sum of weight (A, G, G))``.
    """
    gx = x / cell + grid / 2 - 0.5
    gy = y / cell + grid / 2 - 0.5
    i0 = np.floor(gx).astype(np.int64)
    j0 = np.floor(gy).astype(np.int64)
    fx, fy = gx - i0, gy - j0
    size = n_anchor * grid * grid
    acc = np.zeros((size, 3))
    wsum = np.zeros(size)
    for di, dj, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        i, j = i0 + di, j0 + dj
        ok = (i >= 0) & (i < grid) & (j >= 0) & (j < grid)
        flat = (ax[ok] * grid + j[ok]) * grid + i[ok]
        wsum += np.bincount(flat, weights=w[ok], minlength=size)
        for c in range(3):
            acc[:, c] += np.bincount(flat, weights=w[ok] * colour[ok, c], minlength=size)
    return acc.reshape(n_anchor, grid, grid, 3), wsum.reshape(n_anchor, grid, grid)


def _bin(ax: np.ndarray, x: np.ndarray, y: np.ndarray, colour: np.ndarray, n_anchor: int, grid: int,
         cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Nearest-cell binning (cheaper than :func:`_splat`; used only to find the orientation)."""
    i = np.floor(x / cell + grid / 2).astype(np.int64)
    j = np.floor(y / cell + grid / 2).astype(np.int64)
    ok = (i >= 0) & (i < grid) & (j >= 0) & (j < grid)
    flat = (ax[ok] * grid + j[ok]) * grid + i[ok]
    size = n_anchor * grid * grid
    wsum = np.bincount(flat, minlength=size).astype(np.float64)
    acc = np.stack([np.bincount(flat, weights=colour[ok, c], minlength=size) for c in range(3)], 1)
    return acc.reshape(n_anchor, grid, grid, 3), wsum.reshape(n_anchor, grid, grid)


def _raster(acc: np.ndarray, wsum: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cell means, empty cells filled with the patch mean; and each patch's covered fraction."""
    filled = wsum > 1e-9
    mean_patch = acc.sum((1, 2)) / np.maximum(wsum.sum((1, 2)), 1e-12)[:, None]
    raster = np.where(filled[..., None], acc / np.maximum(wsum, 1e-12)[..., None], mean_patch[:, None, None, :])
    return raster, filled.mean((1, 2))


def _dominant_angle(raster: np.ndarray) -> np.ndarray:
    """The angle of each patch's dominant colour-gradient direction (structure tensor, all channels)."""
    gy, gx = np.gradient(raster, axis=(1, 2))
    jxx = (gx * gx).sum((1, 2, 3))
    jyy = (gy * gy).sum((1, 2, 3))
    jxy = (gx * gy).sum((1, 2, 3))
    return 0.5 * np.arctan2(2 * jxy, jxx - jyy)


def _voxel_average(xyz: np.ndarray, normals: np.ndarray, colour: np.ndarray, size: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One point per occupied voxel of side ``size``: the mean position, normal (sign-aligned) and colour."""
    key = np.floor((xyz - xyz.min(0)) / size).astype(np.int64)
    _, inv, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    m = len(count)

    def mean(v: np.ndarray) -> np.ndarray:
        return np.stack([np.bincount(inv, weights=v[:, c], minlength=m) for c in range(v.shape[1])], 1) / count[:, None]

    # normals of one voxel may come with either sign: align them with the voxel's first before averaging
    first = np.zeros(m, dtype=np.int64)
    first[inv[::-1]] = np.arange(len(inv))[::-1]
    sign = np.sign(np.einsum("pd,pd->p", normals, normals[first][inv]))
    n = mean(normals * np.where(sign == 0, 1.0, sign)[:, None])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return mean(xyz), n, mean(colour)


def surface_patches(
    xyz: np.ndarray,
    normals: np.ndarray,
    lab_colours: np.ndarray,
    cell: float,
    *,
    grid: int = 6,
    anchors: int = 1000,
    seed: int = 0,
    spacing: Optional[float] = None,
) -> np.ndarray:
    """Canonically oriented Lab patches around random anchors of a coloured surface cloud.

    Args:
        xyz: ``(N, 3)`` positions.
        normals: ``(N, 3)`` unit normals (their sign does not matter).
        lab_colours: ``(N, 3)`` Lab colours.
        cell: a cell's side, in ``xyz`` units (a patch is ``grid * cell`` wide).
        grid: cells along each side.
        anchors: how many random anchors (all points if fewer); anchors whose
            patch is less than 90 % covered are dropped.
        seed: fixes the anchors (together with ``N``).
        spacing: the cloud's point spacing; where ``cell`` is above 3 spacings the
            cloud is first voxel-averaged at ``cell / 2`` (a box filter that keeps
            about four samples a cell, so the cost does not grow with the scale).

    Returns:
        ``(A', grid, grid, 3)`` float64 patches, ``A' <= anchors``, the dominant
        gradient of each along its x axis (the second index).
    """
    n = len(xyz)
    rng = np.random.default_rng([seed, n])
    idx = np.arange(n) if anchors >= n else np.sort(rng.choice(n, size=anchors, replace=False))
    nrm = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    centres, centre_n = xyz[idx], nrm[idx]
    if spacing is not None and cell > 3.0 * spacing:
        xyz, nrm, lab_colours = _voxel_average(xyz, nrm, lab_colours, cell / 2)
    t, b = _frames(centre_n)
    half = cell * grid / 2
    reach = half * math.sqrt(2) + cell
    tree = cKDTree(xyz)
    per_anchor = max(1.0, float(np.mean(tree.query_ball_point(centres[:16], reach, return_length=True))))
    block = int(max(1, _PAIR_BLOCK // per_anchor))
    out, keep = [], []
    for s in range(0, len(idx), block):
        sel = slice(s, s + block)
        a = len(centres[sel])
        lists = tree.query_ball_point(centres[sel], reach)
        counts = np.fromiter((len(m) for m in lists), dtype=np.int64, count=a)
        ax = np.repeat(np.arange(a), counts)
        nb = np.concatenate([np.asarray(m, dtype=np.int64) for m in lists]) if counts.sum() else \
            np.zeros(0, dtype=np.int64)
        d = xyz[nb] - centres[sel][ax]
        na = centre_n[sel][ax]
        px = np.einsum("pd,pd->p", d, t[sel][ax])
        py = np.einsum("pd,pd->p", d, b[sel][ax])
        pn = np.einsum("pd,pd->p", d, na)
        proj = np.hypot(px, py)
        same_sheet = (np.abs(np.einsum("pd,pd->p", nrm[nb], na)) > _NORMAL_AGREEMENT) & (np.abs(pn) <= proj + 1e-12)
        # approximate exponential map: the chord length along the projected direction
        stretch = np.where(proj > 1e-12, np.sqrt(proj * proj + pn * pn) / np.maximum(proj, 1e-12), 1.0)
        ax, px, py, col = ax[same_sheet], (px * stretch)[same_sheet], (py * stretch)[same_sheet], \
            lab_colours[nb[same_sheet]]
        # orientation from a nearest-cell raster of the inscribed disc, then the bilinear raster turned to it
        disc = px * px + py * py < half * half
        theta = _dominant_angle(_raster(*_bin(ax[disc], px[disc], py[disc], col[disc], a, grid, cell))[0])
        c, s_ = np.cos(theta)[ax], np.sin(theta)[ax]
        rx, ry = px * c + py * s_, -px * s_ + py * c  # the dominant gradient onto +x
        raster, covered = _raster(*_splat(ax, rx, ry, col, a, grid, cell))
        out.append(raster)
        keep.append(covered >= _COVERAGE)
    patches = np.concatenate(out) if out else np.zeros((0, grid, grid, 3))
    return patches[np.concatenate(keep)] if keep else patches


def _flips(p: np.ndarray) -> np.ndarray:
    """The four patches left equivalent by the canonical orientation: identity, half turn, two mirrors."""
    return np.concatenate([p, p[:, ::-1, ::-1], p[:, ::-1, :], p[:, :, ::-1]])


def _nearest_sq(q: np.ndarray, ref: np.ndarray, chunk: int = 512) -> np.ndarray:
    """Squared distance of each row of ``q`` to its nearest row of ``ref`` (brute force; the nearest found
    by the ``|a|^2 + |b|^2 - 2ab`` expansion, its distance computed directly, so identical rows give 0)."""
    rr = np.einsum("ij,ij->i", ref, ref)
    out = np.empty(len(q))
    for s in range(0, len(q), chunk):
        a = q[s:s + chunk]
        d2 = np.einsum("ij,ij->i", a, a)[:, None] + rr[None, :] - 2.0 * (a @ ref.T)
        diff = a - ref[d2.argmin(1)]  # the nearest one's distance again, without the expansion's round-off
        out[s:s + chunk] = np.einsum("ij,ij->i", diff, diff)
    return out


def patch_sets(
    cloud: PointCloud,
    *,
    scales: Sequence[float] = STRUCTURE_SCALES,
    grid: int = 6,
    unit: Optional[float] = None,
    anchors: int = 1000,
    seed: int = 0,
    name: str = "cloud",
) -> list[np.ndarray]:
    """The patches :func:`structure_distance` compares: one ``(A', grid, grid, 3)`` array per scale.

    Computed once for a cloud they can be compared with several others
    (:func:`patch_distance`), as :func:`~pointstyle.metrics.evaluate` does with
    the style's.
    """
    from ..ops.geometry import point_spacing

    cloud = chk.cloud(name, cloud)
    grid = chk.count("grid", grid, 2)
    anchors = chk.count("anchors", anchors)
    scale = chk.lags(scales)
    x = chk.points(f"{name}.xyz", cloud.xyz, min_points=2)
    nrm = chk.points(f"{name}.normals", cloud.normals)
    colour = chk.lab_array(chk.colours(f"{name}.rgb", cloud.rgb))
    u = chk.positive(f"{name}_unit", point_spacing(x) if unit is None else unit)
    return [surface_patches(x, nrm, colour, sc * u, grid=grid, anchors=anchors, seed=seed + k, spacing=u)
            for k, sc in enumerate(scale)]


def patch_distance(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> list[float]:
    """Per scale, the bidirectional nearest-neighbour distance of two patch sets (:func:`patch_sets`),
    RMS Lab per cell; ``nan`` at a scale where either set is empty."""
    if len(a) != len(b):
        raise InputError(f"patch sets of {len(a)} and {len(b)} scales cannot be compared")
    values = []
    for pa, pb in zip(a, b):
        if len(pa) == 0 or len(pb) == 0:
            values.append(float("nan"))
            continue
        cells = pa.shape[1] * pa.shape[2]
        fa, fb = pa.reshape(len(pa), -1), pb.reshape(len(pb), -1)
        a_to_b = _nearest_sq(fa, _flips(pb).reshape(4 * len(pb), -1)).mean()
        b_to_a = _nearest_sq(fb, _flips(pa).reshape(4 * len(pa), -1)).mean()
        values.append(math.sqrt(0.5 * (a_to_b + b_to_a) / cells))
    return values


def structure_distance(
    result: PointCloud,
    style: PointCloud,
    *,
    scales: Sequence[float] = STRUCTURE_SCALES,
    grid: int = 6,
    result_unit: Optional[float] = None,
    style_unit: Optional[float] = None,
    anchors: int = 1000,
    seed: int = 0,
) -> float:
    """Bidirectional nearest-neighbour distance between the result's and the style's colour patches.

    See the module's docstring for the patches and the distance.

    Args:
        result: the cloud to judge (positions, normals, colours).
        style: the style cloud (an image read as a flat cloud, laid out at the
            result's spacing as :func:`pointstyle.evaluate_result` does).
        scales: cell sizes, in units (default: 1, 2 and 4).
        grid: cells along a patch's side.
        result_unit: one unit on ``result`` (default: its point spacing).
        style_unit: one unit on ``style`` (default: its point spacing); pass
            units so that one stands for the same length of the pattern on both.
        anchors: patches per cloud and scale.
        seed: fixes the anchors.

    Returns:
        A non-negative float, Lab units (RMS per cell), the mean over scales:
        0 for identical clouds; ``nan`` when a cloud has no fully covered patch
        at some scale.

    Raises:
        TypeError / ValueError: as the other measures (bad clouds, units).
    """
    kw = dict(scales=scales, grid=grid, anchors=anchors, seed=seed)
    pr = patch_sets(result, unit=result_unit, name="result", **kw)
    ps = patch_sets(style, unit=style_unit, name="style", **kw)
    return float(np.mean(patch_distance(pr, ps)))
