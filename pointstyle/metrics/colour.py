"""Colour measures: palette, pattern and texture against the style, and neighbour differences.

Three questions, asked of colours only (no network, so a method cannot score
well by fooling its own features):

- **Palette**: are the result's colours distributed like the style's? Measured
  by :func:`palette_distance`, a sliced Wasserstein-2 distance between the two
  colour sets in CIE Lab (units: Lab, i.e. about one just-noticeable difference).
- **Pattern**: do the colours vary over the surface at the same length scales
  as in the style? Measured by :func:`variogram`, the normalised colour
  semivariance per distance class, and :func:`pattern_distance`, the mean
  absolute difference of two such variograms. A palette remap of a smooth
  gradient keeps the content's variogram (near 0 at short lags); noise has
  ``gamma = 1`` at every lag; stripes of period ``P`` rise towards ``P / 2`` and
  oscillate about 1 beyond it.
- **Texture**: palette and pattern together: :func:`texture_distance` compares
  the Lab mean and spread in balls of several radii (:func:`local_statistics`).

:func:`neighbour_difference` gives each point's colour difference to its
neighbours (the seam measures of :mod:`pointstyle.metrics.seams` build on it),
and :func:`evaluate` gathers palette, pattern and texture into one
JSON-friendly dict for a run.

Everything here runs on numpy / scipy in float64 whatever the input dtype;
torch tensors, numpy arrays and :class:`~pointstyle.PointCloud` are accepted.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence, Union

import numpy as np
import torch
from scipy.spatial import cKDTree

from ..cloud import PointCloud
from ..errors import InputError
from . import _checks as chk
from ._checks import ArrayLike

__all__ = ["lab", "palette_distance", "variogram", "pattern_distance", "local_statistics", "texture_distance",
           "neighbour_difference", "specks", "evaluate"]

# Pairs held in memory at once by the variogram search (24 bytes each + 24 for the colour difference).
_PAIR_BLOCK = 1_000_000
# Relative shift of the variogram's distance-class edges (see variogram).
_EDGE_TOL = 1e-6


def lab(rgb: ArrayLike) -> Union[np.ndarray, torch.Tensor]:
    """CIE Lab (D65, 2 degree observer) of sRGB colours, via ``skimage.color.rgb2lab``.

    Args:
        rgb: ``(N, 3)`` colours in ``[0, 1]`` (numpy array or torch tensor).

    Returns:
        ``(N, 3)`` Lab values: ``L`` in ``[0, 100]``, ``a`` and ``b`` roughly in
        ``[-128, 127]``. A tensor input gives a tensor of its dtype and device
        (no gradient); anything else gives a float64 numpy array.

    Raises:
        InputError: ``rgb`` is not ``(N, 3)``, is empty, not finite (NonFiniteError) or outside ``[0, 1]``.
    """
    out = chk.lab_array(chk.colours("rgb", rgb))
    if isinstance(rgb, torch.Tensor):
        return torch.from_numpy(out).to(dtype=rgb.dtype if rgb.is_floating_point() else torch.float64,
                                        device=rgb.device)
    return out


def _subsample(x: np.ndarray, max_points: int, seed: int) -> np.ndarray:
    """A random subset of ``max_points`` rows, fixed by ``seed`` and ``len(x)`` alone
    (so the two arguments of a distance are subsampled the same way whichever comes first)."""
    if len(x) <= max_points:
        return x
    rng = np.random.default_rng([seed, len(x)])
    return x[np.sort(rng.choice(len(x), size=max_points, replace=False))]


def _quantile_pairing(n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices into sorted samples of sizes ``n`` and ``m`` and weights such that
    ``sum(w * (a[ia] - b[ib]) ** 2)`` is the exact squared 1-D W2 distance.

    The quantile functions of both empirical measures are step functions on
    ``(0, 1]`` with breaks at ``i / n`` and ``j / m``; on each piece of the merged
    partition both are constant, so the integral is a finite weighted sum.
    """
    t = np.union1d(np.arange(1, n + 1) / n, np.arange(1, m + 1) / m)
    t[-1] = 1.0
    lo = np.concatenate([[0.0], t[:-1]])
    mid = 0.5 * (lo + t)
    ia = np.minimum((mid * n).astype(np.int64), n - 1)
    ib = np.minimum((mid * m).astype(np.int64), m - 1)
    return ia, ib, t - lo


def _orthonormal_directions(projections: int, seed: int) -> np.ndarray:
    """``(K, 3, 3)`` random rotations, ``K = ceil(projections / 3)``; rows are directions."""
    from scipy.spatial.transform import Rotation

    k = -(-projections // 3)
    return Rotation.random(k, random_state=seed).as_matrix()


def palette_distance(
    a_rgb: Union[ArrayLike, PointCloud],
    b_rgb: Union[ArrayLike, PointCloud],
    *,
    projections: int = 128,
    seed: int = 0,
    max_points: int = 50000,
) -> float:
    """Sliced Wasserstein-2 distance between two colour sets, in Lab units.

    Both sets are converted to CIE Lab and projected onto random directions.
    The directions come as ``ceil(projections / 3)`` random orthonormal bases
    (random rotations), and the result is

    ``sqrt(mean over bases of sum over its 3 axes of W2(a . u, b . u) ** 2)``,

    so that two sets that differ by a pure shift ``d`` in Lab are exactly
    ``|d|`` apart (two constant colours: their Lab distance), and in general the
    value lies at or below the full 3-D W2 distance. Each 1-D W2 is exact for
    sets of different sizes: the two empirical quantile functions are compared
    on the merged partition of their steps (no interpolation, no resampling of
    the smaller set).

    Args:
        a_rgb: ``(N, 3)`` colours in ``[0, 1]`` (array, tensor, or a PointCloud,
            whose ``rgb`` is used).
        b_rgb: ``(M, 3)`` colours in ``[0, 1]``; ``M`` may differ from ``N``.
        projections: number of directions (rounded up to a multiple of 3).
        seed: fixes the directions and the subsampling.
        max_points: a set larger than this is replaced by a random subset of
            this size (fixed by ``seed`` and the set's size, so the distance
            stays symmetric).

    Returns:
        The distance, a non-negative float (0 for identical sets; symmetric).

    Raises:
        InputError: a set is not ``(N, 3)``, is empty, or lies outside ``[0, 1]``;
            ``projections`` or ``max_points`` is below 1.
    """
    a = chk.colours("a_rgb", a_rgb)
    b = chk.colours("b_rgb", b_rgb)
    projections = chk.count("projections", projections)
    max_points = chk.count("max_points", max_points)
    a = chk.lab_array(_subsample(a, max_points, seed))
    b = chk.lab_array(_subsample(b, max_points, seed))
    dirs = _orthonormal_directions(projections, seed).reshape(-1, 3)  # (3K, 3)
    pa = np.sort(a @ dirs.T, axis=0)  # (n, 3K)
    pb = np.sort(b @ dirs.T, axis=0)  # (m, 3K)
    ia, ib, w = _quantile_pairing(len(a), len(b))
    total = 0.0
    chunk = max(1, 4_000_000 // len(w))
    for s in range(0, dirs.shape[0], chunk):
        diff = pa[ia, s:s + chunk] - pb[ib, s:s + chunk]  # (L, chunk)
        total += float((w @ (diff * diff)).sum())
    return float(math.sqrt(max(total, 0.0) * 3.0 / dirs.shape[0]))


# ---------------------------------------------------------------------------- pattern
def variogram(
    xyz: ArrayLike,
    rgb: ArrayLike,
    lags: Sequence[float],
    *,
    unit: float,
    anchors: int = 3000,
    seed: int = 0,
) -> np.ndarray:
    """Normalised colour variogram of a coloured cloud.

    For each lag ``r`` (in units of ``unit``, e.g. the point spacing), the pairs
    of points whose Euclidean distance lies in ``[r / sqrt2, r * sqrt2) * unit``
    give

    ``gamma(r) = 0.5 * mean |lab_i - lab_j|^2 / sum_c var(lab_c)``,

    so ``gamma`` tends to 1 at long range for a stationary colour field, is 1 at
    every lag for independent noise and is near 0 at short lags for a smooth
    field. Pairs are the ones between ``anchors`` random anchor points and all
    points (found with scipy's ``cKDTree``, in blocks, so memory stays bounded;
    time grows with ``anchors * (largest lag)^2``). With ``anchors >= N`` every
    point is an anchor and the value is the exact all-pairs mean.

    A distance that lies on a class edge to within a relative ``1e-6`` (a
    grid's diagonal neighbours, with ``unit`` equal to its pitch) is counted in
    the upper class, in float32 and float64 alike.

    On a curved surface the Euclidean distance stands in for the surface
    (geodesic) distance; the two agree at lags well below the radius of
    curvature, which is where a pattern's scale is measured.

    Args:
        xyz: ``(N, 3)`` positions, ``N >= 2``.
        rgb: ``(N, 3)`` colours in ``[0, 1]``.
        lags: ``(L,)`` positive lags, in units of ``unit``.
        unit: the length of one lag unit (positive).
        anchors: how many random anchor points (all points if ``N`` is smaller).
        seed: fixes the anchors.

    Returns:
        ``(L,)`` float64 array of ``gamma`` per lag; ``nan`` where a distance class
        holds no pair. A constant-colour cloud (zero variance) gives 0 wherever
        pairs exist.

    Raises:
        InputError: bad shapes, fewer than 2 points, colours outside ``[0, 1]``,
            non-positive lags or unit.
    """
    x = chk.points("xyz", xyz, min_points=2)
    c = chk.colours("rgb", rgb)
    if c.shape[0] != x.shape[0]:
        raise InputError(f"rgb must have shape ({x.shape[0]}, 3) to match xyz, got {tuple(c.shape)}")
    lag = chk.lags(lags)
    unit = chk.positive("unit", unit)
    anchors = chk.count("anchors", anchors)
    # Edges sit a relative _EDGE_TOL low, so a distance exactly on an edge (a grid's
    # diagonal at r * sqrt2 pitches, with unit = the pitch) falls in the upper class
    # whatever the round-off of its dtype.
    lo = lag / math.sqrt(2.0) * unit * (1.0 - _EDGE_TOL)
    hi = lag * math.sqrt(2.0) * unit * (1.0 - _EDGE_TOL)
    colour = chk.lab_array(c)
    variance = float(colour.var(axis=0).sum())

    n = len(x)
    if anchors >= n:
        anchor_idx = np.arange(n)
    else:
        anchor_idx = np.sort(np.random.default_rng(seed).choice(n, size=anchors, replace=False))
    tree = cKDTree(x)
    r_max = float(hi.max())  # sparse_distance_matrix keeps d <= r_max; d == r_max is masked out below
    sums = np.zeros(len(lag))
    counts = np.zeros(len(lag), dtype=np.int64)

    start, block = 0, min(len(anchor_idx), 32)
    while start < len(anchor_idx):
        idx = anchor_idx[start:start + block]
        pairs = cKDTree(x[idx]).sparse_distance_matrix(tree, r_max, output_type="ndarray")
        if len(pairs):
            d = pairs["v"]
            diff = colour[idx[pairs["i"]]] - colour[pairs["j"]]
            sq = np.einsum("pc,pc->p", diff, diff)
            for k in range(len(lag)):
                mask = (d >= lo[k]) & (d < hi[k])
                counts[k] += int(mask.sum())
                sums[k] += float(sq[mask].sum())
        start += len(idx)
        # size the next block so that it holds about _PAIR_BLOCK pairs
        per_anchor = max(len(pairs) / len(idx), 1.0)
        block = int(max(1, min(len(anchor_idx), _PAIR_BLOCK // per_anchor)))

    gamma = np.full(len(lag), np.nan)
    has = counts > 0
    if variance <= 1e-12:
        gamma[has] = 0.0
    else:
        gamma[has] = 0.5 * sums[has] / counts[has] / variance
    return gamma


def _cloud_variogram(cloud: PointCloud, lags: np.ndarray, unit: Optional[float], name: str,
                     anchors: int, seed: int) -> tuple[np.ndarray, float]:
    from ..ops.geometry import point_spacing

    if unit is None:
        unit = point_spacing(cloud.xyz)
    unit = chk.positive(f"{name}_unit", unit)
    return variogram(cloud.xyz, cloud.rgb, lags, unit=unit, anchors=anchors, seed=seed), unit


def _mean_abs(g1: np.ndarray, g2: np.ndarray) -> float:
    ok = np.isfinite(g1) & np.isfinite(g2)
    return float(np.abs(g1[ok] - g2[ok]).mean()) if ok.any() else float("nan")


def pattern_distance(
    result: PointCloud,
    style: PointCloud,
    *,
    lags: Sequence[float] = (1, 2, 4, 8, 16),
    result_unit: Optional[float] = None,
    style_unit: Optional[float] = None,
    anchors: int = 3000,
    seed: int = 0,
) -> float:
    """Mean absolute difference of two normalised colour variograms over ``lags``.

    Each cloud's variogram is measured in its own unit. Pass the units so that
    one unit stands for the same physical length of the pattern on both: e.g.
    when the style image was resampled to the content's point spacing before
    transfer (so one style pixel becomes one content spacing), ``result_unit``
    is the content's spacing and ``style_unit`` the style's pixel pitch, which
    is what the defaults give.

    Args:
        result: the cloud to judge.
        style: the style cloud (an image read as a flat cloud, a scan...).
        lags: ``(L,)`` positive lags in units.
        result_unit: length of one unit on ``result`` (default: its
            :func:`~pointstyle.ops.geometry.point_spacing`).
        style_unit: length of one unit on ``style`` (default: its point spacing).
        anchors: anchor points per variogram (see :func:`variogram`).
        seed: fixes the anchors.

    Returns:
        A non-negative float: 0 for identical patterns, about 1 between a
        smooth field and noise; ``nan`` if no lag has pairs on both clouds.
        Lags where either variogram is ``nan`` are left out of the mean.
    """
    result = chk.cloud("result", result)
    style = chk.cloud("style", style)
    lag = chk.lags(lags)
    g_r, _ = _cloud_variogram(result, lag, result_unit, "result", anchors, seed)
    g_s, _ = _cloud_variogram(style, lag, style_unit, "style", anchors, seed)
    return _mean_abs(g_r, g_s)


# ---------------------------------------------------------------------------- texture (palette-aware pattern)
def _sliced_w2(a: np.ndarray, b: np.ndarray, projections: int, seed: int) -> float:
    """Sliced W2 between two ``(n, D)`` / ``(m, D)`` sets on random unit directions
    (exact 1-D W2 per direction; for ``D = 3`` the same value as :func:`palette_distance`'s
    estimator up to the choice of directions)."""
    d = a.shape[1]
    dirs = np.random.default_rng(seed).normal(size=(projections, d))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    pa = np.sort(a @ dirs.T, axis=0)
    pb = np.sort(b @ dirs.T, axis=0)
    ia, ib, w = _quantile_pairing(len(a), len(b))
    diff = pa[ia] - pb[ib]
    return float(math.sqrt(max(float((w @ (diff * diff)).sum()) * d / projections, 0.0)))


def local_statistics(
    xyz: ArrayLike,
    rgb: ArrayLike,
    radius: float,
    *,
    anchors: int = 2000,
    seed: int = 0,
) -> np.ndarray:
    """Lab mean and standard deviation of the colours in a ball around random anchors.

    Args:
        xyz: ``(N, 3)`` positions.
        rgb: ``(N, 3)`` colours in ``[0, 1]``.
        radius: ball radius (same length unit as ``xyz``, positive).
        anchors: number of random anchor points (all points if ``N`` is smaller).
        seed: fixes the anchors.

    Returns:
        ``(A, 6)`` float64: ``L, a, b`` mean then ``L, a, b`` standard deviation of
        the points within ``radius`` of each anchor (the anchor included).
    """
    x = chk.points("xyz", xyz)
    c = chk.colours("rgb", rgb)
    if c.shape[0] != x.shape[0]:
        raise InputError(f"rgb must have shape ({x.shape[0]}, 3) to match xyz, got {tuple(c.shape)}")
    radius = chk.positive("radius", radius)
    anchors = chk.count("anchors", anchors)
    colour = chk.lab_array(c)
    n = len(x)
    idx = np.arange(n) if anchors >= n else np.sort(
        np.random.default_rng(seed).choice(n, size=anchors, replace=False))
    balls = cKDTree(x).query_ball_point(x[idx], r=radius)
    out = np.empty((len(idx), 6))
    for row, members in enumerate(balls):
        values = colour[members]
        out[row, :3] = values.mean(0)
        out[row, 3:] = values.std(0)
    return out


def texture_distance(
    result: PointCloud,
    style: PointCloud,
    *,
    lags: Sequence[float] = (1, 2, 4, 8, 16),
    result_unit: Optional[float] = None,
    style_unit: Optional[float] = None,
    anchors: int = 2000,
    projections: int = 64,
    seed: int = 0,
) -> float:
    """How far the result's multi-scale local colour statistics are from the style's, in Lab units.

    At each lag ``r`` the colours within a ball of radius ``r * unit`` around
    random anchors give a 6-vector (Lab mean and Lab standard deviation,
    :func:`local_statistics`); the distance at that scale is the sliced W2
    distance between the result's and the style's sets of such vectors, and the
    value returned is the mean over lags. Unlike the normalised variogram
    (:func:`pattern_distance`), which compares only the *shape* of colour
    variation and so scores a pattern in the wrong colours as well as the right
    one, this sees palette, contrast and scale together:

    - a palette remap without texture has the right local means but zero local
      spread: it pays the style's local standard deviation at every scale;
    - per-point noise in the style's palette has the right spread at the
      smallest scale, but its local means collapse to the global mean at larger
      balls while the style's stay spread out: it pays at large scales;
    - large blobs in colours the style lacks pay in the means at every scale.

    Units as in :func:`pattern_distance`: one unit stands for the same length of
    the pattern on both clouds.

    Returns:
        A non-negative float (0 for identical clouds), Lab units.
    """
    result = chk.cloud("result", result)
    style = chk.cloud("style", style)
    lag = chk.lags(lags)
    from ..ops.geometry import point_spacing

    ru = chk.positive("result_unit", point_spacing(result.xyz) if result_unit is None else result_unit)
    su = chk.positive("style_unit", point_spacing(style.xyz) if style_unit is None else style_unit)
    values = []
    for k, r in enumerate(lag):
        a = local_statistics(result.xyz, result.rgb, r * ru, anchors=anchors, seed=seed)
        b = local_statistics(style.xyz, style.rgb, r * su, anchors=anchors, seed=seed)
        values.append(_sliced_w2(a, b, projections, seed + k))
    return float(np.mean(values))


def neighbour_difference(xyz: ArrayLike, rgb: ArrayLike, *, k: int = 8) -> np.ndarray:
    """Mean Lab distance (Delta E 1976) from each point to its ``k`` nearest neighbours.

    A colour seam (an unwrap's cut, a texture atlas border) shows as a band of
    high values on an otherwise smooth field.

    Returns:
        ``(N,)`` float64, Lab units.
    """
    x = chk.points("xyz", xyz, min_points=2)
    c = chk.colours("rgb", rgb)
    if c.shape[0] != x.shape[0]:
        raise InputError(f"rgb must have shape ({x.shape[0]}, 3) to match xyz, got {tuple(c.shape)}")
    k = min(chk.count("k", k), len(x) - 1)
    colour = chk.lab_array(c)
    _, nbr = cKDTree(x).query(x, k=k + 1)
    return np.linalg.norm(colour[nbr[:, 1:]] - colour[:, None, :], axis=2).mean(1)


#: Lab distance (Delta E 1976) beyond which a colour is "far" in :func:`specks`: a difference anyone sees
SPECK_THRESHOLD = 12.0
_BLEND_STEPS = np.linspace(0.0, 1.0, 9)


def _blends(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Lab colours of the RGB blends ``(1 - t) a + t b`` at 9 steps of ``t``: ``(..., 9, 3)``
    (a box filter over an edge blends in RGB, so the segment is straight there, not in Lab)."""
    t = _BLEND_STEPS.reshape((1,) * (a.ndim - 1) + (-1, 1))
    return chk.lab_array((a[..., None, :] * (1 - t) + b[..., None, :] * t).reshape(-1, 3)).reshape(
        a.shape[:-1] + (len(_BLEND_STEPS), 3))


def specks(xyz: ArrayLike, rgb: ArrayLike, style_xyz: ArrayLike, style_rgb: ArrayLike, *, k: int = 8,
           threshold: float = SPECK_THRESHOLD, max_style_pairs: int = 20_000, seed: int = 0) -> dict:
    """How much of a result is off the style's palette, and how much of that is specks.

    A colour is *on the style's palette* when it lies within ``threshold`` (Lab)
    of a blend of two neighbouring style points' colours (each point and its 4
    nearest; a seeded sample of at most ``max_style_pairs`` distinct pairs): the
    style's own colours, and the blends that laying it out at a spacing makes
    along its edges, but not a mixture of two colours the style never puts side
    by side (pink-grey where the style has cream tiles next to dark grout). A
    point is a *speck* when it is off the palette and also more than
    ``threshold`` from every blend of two of its own ``k`` nearest neighbours'
    colours: an isolated dot that neither the style nor its surroundings explain
    (the magenta and cyan dots of a noisy result); a point on an edge between
    two colours is explained by them.

    Returns:
        ``{"specks": fraction of points, "off_palette": fraction of points}``.
    """
    x = chk.points("xyz", xyz, min_points=2)
    c = chk.colours("rgb", rgb)
    if c.shape[0] != x.shape[0]:
        raise InputError(f"rgb must have shape ({x.shape[0]}, 3) to match xyz, got {tuple(c.shape)}")
    sx = chk.points("style_xyz", style_xyz, min_points=2)
    sc = chk.colours("style_rgb", style_rgb)
    if sc.shape[0] != sx.shape[0]:
        raise InputError(f"style_rgb must have shape ({sx.shape[0]}, 3) to match style_xyz, got {tuple(sc.shape)}")
    if not threshold > 0:
        raise InputError(f"threshold must be positive, got {threshold}")
    k = min(chk.count("k", k), len(x) - 1)
    # the palette: blends of each style point with its 4 nearest, distinct pairs of 8-bit colours
    _, snbr = cKDTree(sx).query(sx, k=min(5, len(sx)))
    code = np.round(sc * 255).astype(np.int64) @ np.array([65536, 256, 1])
    pair = np.sort(np.stack([np.repeat(code, snbr.shape[1] - 1), code[snbr[:, 1:]].ravel()], 1), axis=1)
    pair = _subsample(np.unique(pair, axis=0), max_style_pairs, seed)
    rgb_of = lambda v: np.stack([v // 65536, (v // 256) % 256, v % 256], -1) / 255.0  # noqa: E731
    palette = _blends(rgb_of(pair[:, 0]), rgb_of(pair[:, 1])).reshape(-1, 3)
    colour = chk.lab_array(c)
    far = cKDTree(palette).query(colour, k=1)[0] > threshold
    # specks among the off-palette points: far from every blend of two of their neighbours
    idx = np.flatnonzero(far)
    odd = np.zeros(len(x), dtype=bool)
    if len(idx):
        _, nbr = cKDTree(x).query(x[idx], k=k + 1)
        nc = c[nbr[:, 1:]]  # (n, k, 3) neighbours' rgb
        ia, ib = np.triu_indices(k)  # every pair, each neighbour with itself included
        best = np.full(len(idx), np.inf)
        for lo in range(0, len(ia), 8):  # a few pairs at a time: (n, pairs, 9, 3) stays small
            b = _blends(nc[:, ia[lo:lo + 8]], nc[:, ib[lo:lo + 8]])
            best = np.minimum(best, np.linalg.norm(b - colour[idx, None, None, :], axis=-1).min(axis=(1, 2)))
        odd[idx] = best > threshold
    return {"specks": float(np.mean(odd)), "off_palette": float(np.mean(far))}


def evaluate(
    content: PointCloud,
    style: PointCloud,
    result: PointCloud,
    *,
    result_unit: Optional[float] = None,
    style_unit: Optional[float] = None,
    lags: Sequence[float] = (1, 2, 4, 8, 16),
    projections: int = 128,
    anchors: int = 3000,
    seed: int = 0,
) -> dict:
    """All metrics of one transfer, as a JSON-friendly dict.

    Args:
        content: the input cloud (its colours are the "do nothing" reference).
        style: the style cloud.
        result: the stylised cloud (normally the content's points, new colours).
        result_unit: one pattern unit on ``result`` and on ``content`` (which
            share their geometry); default: each one's point spacing.
        style_unit: one pattern unit on ``style``; default: its point spacing.
        lags: lags for the variograms, in units.
        projections: directions for the palette distances.
        anchors: anchor points per variogram.
        seed: fixes directions, subsampling and anchors.

    Returns:
        A dict with float values (``nan`` where undefined):

        - ``"palette"``: :func:`palette_distance` (result, style), Lab units.
        - ``"palette_content"``: the same for (content, style).
        - ``"palette_ratio"``: ``palette / palette_content``; below 1 means the
          result is nearer the style's palette than the content was (``nan`` if
          both are 0, ``inf`` if only the content matched it already).
        - ``"pattern"``: :func:`pattern_distance` (result, style).
        - ``"pattern_content"``: the same for (content, style).
        - ``"texture"``: :func:`texture_distance` (result, style), Lab units.
        - ``"texture_content"``: the same for (content, style).
        - ``"texture_ratio"``: ``texture / texture_content`` (below 1: nearer the
          style's multi-scale local colour statistics than the content was).
        - ``"structure"``: :func:`~pointstyle.metrics.structure.structure_distance`
          (result, style): bidirectional nearest-neighbour distance of
          rotation-normalised Lab patches at 1, 2 and 4 units, RMS Lab per cell.
          The measure of structure that passes the calibration
          (``benchmarks/bm_calibration.py``): ideal below blotchy, noise and
          palette-only results on every shape and structured style.
        - ``"structure_content"``: the same for (content, style).
        - ``"structure_ratio"``: ``structure / structure_content`` (below 1:
          nearer the style's patches than the content was).
        - ``"structure_scales"``: ``structure`` per scale, a list.
        - ``"specks"``, ``"off_palette"``: :func:`specks` of the result (fractions of points
          off the style's palette and isolated, and off it at all); ``"specks_content"`` the
          former for the content.
        - ``"variogram_result"``, ``"variogram_style"``: lists of ``gamma`` per lag.
        - ``"lags"``: the lags, as a list.

    Which decides what: ``palette`` / ``palette_ratio`` whether the colours
    moved; ``structure`` / ``structure_ratio`` whether the style's structure
    is there. ``pattern`` (the variogram, colour-blind) and ``texture`` (which
    on a photograph ranks a Reinhard recolour above the style laid on the
    shape) are kept for the benchmarks that read them; neither decides alone.
    """
    content = chk.cloud("content", content)
    style = chk.cloud("style", style)
    result = chk.cloud("result", result)
    lag = chk.lags(lags)
    palette = palette_distance(result.rgb, style.rgb, projections=projections, seed=seed)
    palette_content = palette_distance(content.rgb, style.rgb, projections=projections, seed=seed)
    if palette_content > 0:
        ratio = palette / palette_content
    else:
        ratio = float("nan") if palette == 0 else float("inf")
    g_s, _ = _cloud_variogram(style, lag, style_unit, "style", anchors, seed)
    g_r, _ = _cloud_variogram(result, lag, result_unit, "result", anchors, seed)
    g_c, _ = _cloud_variogram(content, lag, result_unit, "result", anchors, seed)
    tex_kw = dict(lags=lag, result_unit=result_unit, style_unit=style_unit, anchors=min(anchors, 2000), seed=seed)
    texture = texture_distance(result, style, **tex_kw)
    texture_content = texture_distance(content, style, **tex_kw)
    from .structure import patch_distance, patch_sets

    st_kw = dict(anchors=min(anchors, 1000), seed=seed)
    p_style = patch_sets(style, unit=style_unit, name="style", **st_kw)
    st_scales = patch_distance(patch_sets(result, unit=result_unit, name="result", **st_kw), p_style)
    structure = float(np.mean(st_scales))
    structure_content = float(np.mean(patch_distance(patch_sets(content, unit=result_unit, name="content",
                                                                **st_kw), p_style)))
    sp = specks(result.xyz, result.rgb, style.xyz, style.rgb, seed=seed)
    sp_content = specks(content.xyz, content.rgb, style.xyz, style.rgb, seed=seed)
    return {
        "palette": float(palette),
        "palette_content": float(palette_content),
        "palette_ratio": float(ratio),
        "pattern": _mean_abs(g_r, g_s),
        "pattern_content": _mean_abs(g_c, g_s),
        "texture": texture,
        "texture_content": texture_content,
        "texture_ratio": texture / texture_content if texture_content > 0 else float("nan"),
        "structure": structure,
        "structure_content": structure_content,
        "structure_ratio": structure / structure_content if structure_content > 0 else float("nan"),
        "structure_scales": [float(v) for v in st_scales],
        "specks": sp["specks"],
        "off_palette": sp["off_palette"],
        "specks_content": sp_content["specks"],
        "variogram_result": [float(v) for v in g_r],
        "variogram_style": [float(v) for v in g_s],
        "lags": [float(v) for v in lag],
    }
