"""Seam measures: does colour jump across a line where an unwrap cut the surface?

:func:`cut_ratio` compares neighbours across a suspected cut with neighbours
across control lines drawn the same way; :func:`seam_ratio` compares the
neighbour colour difference in a band (e.g. round an unwrap's poles) with that
elsewhere. Both are about 1 where nothing is cut. :func:`equirect_cut_sides` and
:func:`equirect_seam_bands` say where the equirectangular unwrap (Visser's
baseline) cuts and squashes a surface. Network-free (numpy / scipy).
"""

from __future__ import annotations

import math
from typing import Sequence, Union

import numpy as np
from scipy.spatial import cKDTree

from ..cloud import PointCloud
from ..errors import InputError
from . import _checks as chk
from ._checks import ArrayLike
from .colour import neighbour_difference

__all__ = ["seam_ratio", "cut_ratio", "equirect_cut_sides", "equirect_seam_bands"]


def seam_ratio(cloud: PointCloud, band: ArrayLike, *, k: int = 8) -> float:
    """Mean neighbour colour difference inside ``band`` over the mean outside it.

    Args:
        cloud: the coloured cloud.
        band: ``(N,)`` boolean mask of the points near a suspected seam (e.g.
            within two spacings of an equirectangular unwrap's cut meridian).
        k: neighbours per point (:func:`neighbour_difference`).

    Returns:
        About 1 where the band is like the rest of the surface; above 1 where
        colour jumps across it. ``nan`` if either side is empty or the outside
        is constant.
    """
    cloud = chk.cloud("cloud", cloud)
    mask = chk.to_numpy("band", band).astype(bool).reshape(-1)
    if mask.shape[0] != cloud.xyz.shape[0]:
        raise InputError(f"band must have {cloud.xyz.shape[0]} entries (one per point), got {mask.shape[0]}")
    if not mask.any() or mask.all():
        return float("nan")
    d = neighbour_difference(cloud.xyz, cloud.rgb, k=k)
    outside = float(d[~mask].mean())
    return float(d[mask].mean() / outside) if outside > 0 else float("nan")


def _crossing_difference(x: np.ndarray, colour: np.ndarray, nbr: np.ndarray, side: np.ndarray) -> float:
    i = np.repeat(np.arange(len(x)), nbr.shape[1])
    j = nbr.reshape(-1)
    cross = (side[i] >= 0) & (side[j] >= 0) & (side[i] != side[j])
    if not cross.any():
        return float("nan")
    return float(np.linalg.norm(colour[i[cross]] - colour[j[cross]], axis=1).mean())


def cut_ratio(cloud: PointCloud, side: ArrayLike, control: Union[ArrayLike, Sequence[ArrayLike]], *,
              k: int = 8) -> float:
    """Colour difference between neighbours across a suspected cut, over that across control lines.

    The sharp test of a seam: an unwrap that cuts the surface along a line
    gives the two sides colours made independently, so neighbours across that
    line differ more than neighbours across any other line drawn the same way
    (the same pair geometry, the same texture). Measured over the ``k``-nearest
    neighbour pairs ``(i, j)`` labelled on opposite sides: mean Delta E 1976 of
    such pairs for ``side`` over the mean of that figure over the ``control``
    lines. Use several control lines at several orientations: an oriented
    pattern (stripes) crossed at right angles differs more than one crossed
    along its bands, whatever the seams.

    Args:
        cloud: the coloured cloud.
        side: ``(N,)`` integers, ``0`` or ``1`` for the two sides of the suspected
            cut near it and ``-1`` elsewhere (e.g.
            :func:`equirect_cut_sides` at ``phi = pi``).
        control: the same for a line where nothing is cut (e.g. ``phi = 0``), or
            a sequence of such label arrays (e.g. seven other meridians).
        k: neighbours per point.

    Returns:
        About 1 where colour flows across the cut as across the control line;
        above 1 at a seam. ``nan`` if a line has no crossing pair or the control
        crossings have no colour difference.
    """
    cloud = chk.cloud("cloud", cloud)
    n = cloud.xyz.shape[0]
    side_arr = chk.to_numpy("side", side)
    controls = [chk.to_numpy("control", c) for c in control] if isinstance(control, (list, tuple)) else [
        chk.to_numpy("control", control)]
    controls = [row for c in controls for row in (c if c.ndim == 2 else c[None])]
    labels = []
    for name, arr in [("side", side_arr)] + [("control", c) for c in controls]:
        arr = arr.reshape(-1)
        if arr.shape[0] != n:
            raise InputError(f"{name} must have {n} entries (one per point), got {arr.shape[0]}")
        labels.append(arr.astype(np.int64))
    x = chk.points("xyz", cloud.xyz, min_points=2)
    colour = chk.lab_array(chk.colours("rgb", cloud.rgb))
    k = min(chk.count("k", k), len(x) - 1)
    _, nbr = cKDTree(x).query(x, k=k + 1)
    cut = _crossing_difference(x, colour, nbr[:, 1:], labels[0])
    refs = [_crossing_difference(x, colour, nbr[:, 1:], lab) for lab in labels[1:]]
    refs = [r for r in refs if math.isfinite(r)]
    ref = float(np.mean(refs)) if refs else float("nan")
    return float(cut / ref) if ref > 0 else float("nan")


# ----------------------------------------------------------------------------- where an equirectangular unwrap cuts
def equirect_cut_sides(xyz: ArrayLike, width: float, phi: float = math.pi) -> np.ndarray:
    """Which side of the meridian ``phi`` (about the centroid) each point near it lies on.

    For :func:`cut_ratio`: ``phi = pi`` is the equirectangular
    unwrap's cut (the image's left and right borders); any other meridian, such
    as ``phi = 0``, is a control where the image is continuous.

    Args:
        xyz: ``(P, 3)`` positions.
        width: how far from the meridian's half-plane a point may lie (e.g. three spacings).
        phi: the meridian's longitude in radians.

    Returns:
        ``(P,)`` int64: 0 or 1 for the two sides (longitude below / above ``phi``,
        modulo ``2 pi``) within ``width`` of the half-plane, -1 elsewhere.
    """
    p = chk.points("xyz", xyz)
    width = chk.positive("width", width)
    c = p - p.mean(axis=0)
    u = np.array([math.cos(phi), math.sin(phi)])  # along the half-plane
    w = np.array([-math.sin(phi), math.cos(phi)])  # across it, towards growing longitude
    along = c[:, :2] @ u
    across = c[:, :2] @ w
    out = np.where(across >= 0, 1, 0).astype(np.int64)
    out[(along <= 0) | (np.abs(across) >= width)] = -1
    return out


def equirect_seam_bands(xyz: ArrayLike, width: float) -> tuple[np.ndarray, np.ndarray]:
    """The points an equirectangular unwrap (:func:`pointstyle.baselines.unwrap.equirect_project`) cuts or squashes.

    Args:
        xyz: ``(P, 3)`` positions.
        width: half-width of each band, in the units of ``xyz`` (e.g. two point spacings).

    Returns:
        ``(seam, poles)``: boolean ``(P,)`` masks of the points within ``width`` of
        the cut half-plane (``phi = +-pi``: ``x < 0``, ``|y| < width`` about the
        centroid), and of the points within ``width`` of the polar axis (the
        ``z`` line through the centroid, where one pixel row holds a whole ring).
    """
    p = chk.points("xyz", xyz)
    width = chk.positive("width", width)
    c = p - p.mean(axis=0)
    seam = (c[:, 0] < 0) & (np.abs(c[:, 1]) < width)
    poles = np.hypot(c[:, 0], c[:, 1]) < width
    return seam, poles
