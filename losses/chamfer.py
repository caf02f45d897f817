"""Chamfer and Hausdorff distances between point sets, without an N x M matrix.

Definitions (Mazeika & Whitehead, "Towards 3D Neural Style Transfer"), with
``d(a, b) = |a - b|`` (or ``|a - b|^2`` when ``squared=True``) and the directed
nearest distances ``d_x(i) = min_j d(x_i, y_j)`` and ``d_y(j) = min_i d(x_i, y_j)``:

- Chamfer, ``reduction="sum"``: ``sum_i d_x(i) + sum_j d_y(j)``.
- Chamfer, ``reduction="mean"`` (the default, and the usual convention): the
  mean of each direction, summed: ``mean_i d_x(i) + mean_j d_y(j)``. Each
  direction is averaged over its own (real, non-padded) points, so clouds of
  different sizes weigh both directions equally.
- Chamfer, ``reduction="max"``: ``max_i d_x(i) + max_j d_y(j)`` (the sum of the
  two directed Hausdorff distances).
- Chamfer, ``reduction="none"``: the per-point distances ``(d_x, d_y)``.
- Hausdorff: ``max(max_i d_x(i), max_j d_y(j))``.
- ``one_sided=True`` keeps only the ``x -> y`` direction (``d_x``).

For batched input ``(B, N, D)`` each cloud is reduced on its own (respecting
``x_lengths`` / ``y_lengths``), then ``batch_reduction`` combines the ``B``
values: ``"mean"`` (default), ``"sum"``, ``"max"`` or ``"none"`` (a ``(B,)``
tensor). Unbatched input gives a scalar.

Nearest neighbours are found without gradient (:mod:`.nn_search`), and the
distances are recomputed through a gather, so gradients flow to both ``x`` and
``y`` (to the selected neighbour only) and memory is O(N + M). With the chunked
back end (``D > 8``) both directions come from one pass of score tiles; the
KD-tree (``D <= 8``) runs one search per direction. When you need both Chamfer
and Hausdorff, :func:`chamfer_hausdorff` gets them from one set of searches. Maxima use
``amax``: tied maxima share the gradient equally.
"""

from __future__ import annotations

import torch

from ..ops.determinism import det_mean, det_sum
from .nn_search import (
    Lengths,
    _batched_idx,
    _batched_pair_idx,
    _check_choice,
    _check_chunk_size,
    _distances,
    _METHODS,
    _PairModule,
    _prepare,
    _valid_mask,
)

__all__ = [
    "chamfer_distance",
    "hausdorff_distance",
    "chamfer_hausdorff",
    "ChamferLoss",
    "HausdorffLoss",
]

_REDUCTIONS = ("mean", "sum", "max", "none")
_BATCH_REDUCTIONS = ("mean", "sum", "max", "none")


def _directed_distances(
    a3: torch.Tensor, b3: torch.Tensor, al: torch.Tensor | None, idx: torch.Tensor, *, squared: bool
) -> torch.Tensor:
    """``(B, N)`` differentiable distances from ``a3`` to ``b3[idx]`` (padded entries 0)."""
    mask = _valid_mask(al, a3.shape[0], a3.shape[1], a3.device)
    return _distances(a3, b3, idx, mask, metric="euclidean", squared=squared)[..., 0]


def _point_reduce(d: torch.Tensor, lengths: torch.Tensor | None, reduction: str) -> torch.Tensor:
    """Reduce ``(B, N)`` per-point distances (padded = 0) to ``(B,)``."""
    if reduction == "sum":
        return det_sum(d, dim=1)  # det_*: the same bytes at any thread count
    if reduction == "max":
        return d.amax(dim=1)  # distances are >= 0 and padding is 0, so padding never wins
    # mean
    if lengths is None:
        return det_mean(d, dim=1)
    return det_sum(d, dim=1) / lengths.to(device=d.device, dtype=d.dtype)


def _batch_reduce(v: torch.Tensor, batch_reduction: str, batched: bool) -> torch.Tensor:
    if not batched:
        return v[0]
    if batch_reduction == "mean":
        return v.mean()
    if batch_reduction == "sum":
        return v.sum()
    if batch_reduction == "max":
        return v.amax()
    return v


def _both_directions(
    x: torch.Tensor,
    y: torch.Tensor,
    x_lengths: Lengths,
    y_lengths: Lengths,
    *,
    batch_reduction: str,
    squared: bool,
    one_sided: bool,
    method: str,
    chunk_size: int | None,
) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None, torch.Tensor | None, bool]:
    """Validate, then ``(d_x, d_y or None, x_lengths, y_lengths, batched)`` with ``(B, N)`` / ``(B, M)`` distances."""
    _check_choice("batch_reduction", batch_reduction, _BATCH_REDUCTIONS)
    _check_choice("method", method, _METHODS)
    chunk = _check_chunk_size(chunk_size)
    x3, y3, xl, yl, batched = _prepare(x, y, x_lengths, y_lengths)
    if one_sided:
        ix = _batched_idx(x3, y3, xl, yl, 1, cosine=False, method=method, chunk_size=chunk)
        return _directed_distances(x3, y3, xl, ix, squared=squared), None, xl, yl, batched
    # both directions: the chunked back end shares one pass of score tiles between them
    ix, iy = _batched_pair_idx(x3, y3, xl, yl, method=method, chunk_size=chunk)
    dx = _directed_distances(x3, y3, xl, ix, squared=squared)
    dy = _directed_distances(y3, x3, yl, iy, squared=squared)
    return dx, dy, xl, yl, batched


def _chamfer_value(
    dx: torch.Tensor, dy: torch.Tensor | None, xl: torch.Tensor | None, yl: torch.Tensor | None, reduction: str
) -> torch.Tensor:
    """``(B,)`` Chamfer values from the directed distances (``dy`` None when one-sided)."""
    v = _point_reduce(dx, xl, reduction)
    if dy is not None:
        v = v + _point_reduce(dy, yl, reduction)
    return v


def _hausdorff_value(dx: torch.Tensor, dy: torch.Tensor | None) -> torch.Tensor:
    """``(B,)`` Hausdorff values from the directed distances (``dy`` None when one-sided)."""
    h = dx.amax(dim=1)
    if dy is not None:
        h = torch.stack([h, dy.amax(dim=1)], dim=0).amax(dim=0)
    return h


def chamfer_distance(
    x: torch.Tensor,
    y: torch.Tensor,
    *,
    x_lengths: Lengths = None,
    y_lengths: Lengths = None,
    reduction: str = "mean",
    batch_reduction: str = "mean",
    squared: bool = False,
    one_sided: bool = False,
    method: str = "auto",
    chunk_size: int | None = None,
) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
    """Chamfer distance between point sets (see the module docstring for the formulas).

    Args:
        x: ``(N, D)`` or ``(B, N, D)`` float tensor.
        y: ``(M, D)`` or ``(B, M, D)`` float tensor (same dtype, device, ``D``).
        x_lengths: optional ``(B,)`` int tensor of real point counts in ``x``.
        y_lengths: optional ``(B,)`` int tensor of real point counts in ``y``.
        reduction: over the points of each direction: ``"mean"`` (mean of each
            direction, then the two summed), ``"sum"``, ``"max"`` or ``"none"``.
        batch_reduction: over the clouds of a batch: ``"mean"``, ``"sum"``,
            ``"max"`` or ``"none"``; ignored for unbatched input and for
            ``reduction="none"``.
        squared: use squared Euclidean distances (the pytorch3d convention)
            instead of Euclidean distances (the paper's).
        one_sided: only the ``x -> y`` direction.
        method: nearest-neighbour back end: ``"auto"``, ``"kdtree"`` or
            ``"bruteforce"`` (chunked); see :mod:`.nn_search`.
        chunk_size: query rows per tile of the chunked search.

    Returns:
        A scalar (unbatched, or batched with a reducing ``batch_reduction``),
        a ``(B,)`` tensor (``batch_reduction="none"``), or for
        ``reduction="none"`` the per-point distances: ``(d_x, d_y)`` of shapes
        ``(N,)`` and ``(M,)`` (or ``(B, N)``, ``(B, M)`` with padding 0), or
        only ``d_x`` when ``one_sided``.
    """
    _check_choice("reduction", reduction, _REDUCTIONS)
    dx, dy, xl, yl, batched = _both_directions(x, y, x_lengths, y_lengths, batch_reduction=batch_reduction,
                                               squared=squared, one_sided=one_sided, method=method,
                                               chunk_size=chunk_size)
    if reduction == "none":
        if not batched:
            dx = dx[0]
            dy = None if dy is None else dy[0]
        return dx if dy is None else (dx, dy)
    return _batch_reduce(_chamfer_value(dx, dy, xl, yl, reduction), batch_reduction, batched)


def hausdorff_distance(
    x: torch.Tensor,
    y: torch.Tensor,
    *,
    x_lengths: Lengths = None,
    y_lengths: Lengths = None,
    batch_reduction: str = "mean",
    squared: bool = False,
    one_sided: bool = False,
    method: str = "auto",
    chunk_size: int | None = None,
) -> torch.Tensor:
    """Hausdorff distance ``max(max_i min_j d(x_i, y_j), max_j min_i d(x_i, y_j))``.

    Args:
        x: ``(N, D)`` or ``(B, N, D)`` float tensor.
        y: ``(M, D)`` or ``(B, M, D)`` float tensor (same dtype, device, ``D``).
        x_lengths: optional ``(B,)`` int tensor of real point counts in ``x``.
        y_lengths: optional ``(B,)`` int tensor of real point counts in ``y``.
        batch_reduction: ``"mean"``, ``"sum"``, ``"max"`` or ``"none"`` over a
            batch; ignored for unbatched input.
        squared: use squared Euclidean distances.
        one_sided: the directed distance ``max_i min_j d(x_i, y_j)`` only.
        method: nearest-neighbour back end (see :mod:`.nn_search`).
        chunk_size: query rows per tile of the chunked search.

    Returns:
        A scalar, or ``(B,)`` for batched input with ``batch_reduction="none"``.
        The gradient goes to the point(s) realising the maximum and their
        nearest neighbours.
    """
    dx, dy, _, _, batched = _both_directions(x, y, x_lengths, y_lengths, batch_reduction=batch_reduction,
                                             squared=squared, one_sided=one_sided, method=method,
                                             chunk_size=chunk_size)
    return _batch_reduce(_hausdorff_value(dx, dy), batch_reduction, batched)


def chamfer_hausdorff(
    x: torch.Tensor,
    y: torch.Tensor,
    *,
    x_lengths: Lengths = None,
    y_lengths: Lengths = None,
    reduction: str = "mean",
    batch_reduction: str = "mean",
    squared: bool = False,
    one_sided: bool = False,
    method: str = "auto",
    chunk_size: int | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Chamfer and Hausdorff distances from one pair of nearest-neighbour searches.

    Equal to ``(chamfer_distance(...), hausdorff_distance(...))`` with the same
    arguments, at the cost of one search per direction instead of two.

    Args:
        x, y, x_lengths, y_lengths, squared, one_sided, method, chunk_size: as
            :func:`chamfer_distance`.
        reduction: Chamfer's point reduction: ``"mean"``, ``"sum"`` or ``"max"``.
        batch_reduction: applied to both values.

    Returns:
        ``(chamfer, hausdorff)``, each a scalar or ``(B,)``.
    """
    _check_choice("reduction", reduction, ("mean", "sum", "max"))
    dx, dy, xl, yl, batched = _both_directions(x, y, x_lengths, y_lengths, batch_reduction=batch_reduction,
                                               squared=squared, one_sided=one_sided, method=method,
                                               chunk_size=chunk_size)
    c = _chamfer_value(dx, dy, xl, yl, reduction)
    return _batch_reduce(c, batch_reduction, batched), _batch_reduce(_hausdorff_value(dx, dy), batch_reduction, batched)


class ChamferLoss(_PairModule):
    """Thin module around :func:`chamfer_distance`: ``forward(x, y, x_lengths=None, y_lengths=None)``.

    Args:
        reduction: ``"mean"``, ``"sum"``, ``"max"`` or ``"none"``.
        batch_reduction: ``"mean"``, ``"sum"``, ``"max"`` or ``"none"``.
        squared: squared Euclidean distances.
        one_sided: only ``x -> y``.
        method: nearest-neighbour back end.
        chunk_size: query rows per tile of the chunked search.
    """

    _function = staticmethod(chamfer_distance)
    _choices = (("reduction", _REDUCTIONS), ("batch_reduction", _BATCH_REDUCTIONS))

    def __init__(
        self,
        *,
        reduction: str = "mean",
        batch_reduction: str = "mean",
        squared: bool = False,
        one_sided: bool = False,
        method: str = "auto",
        chunk_size: int | None = None,
    ) -> None:
        super().__init__(reduction=reduction, batch_reduction=batch_reduction, squared=squared,
                         one_sided=one_sided, method=method, chunk_size=chunk_size)


class HausdorffLoss(_PairModule):
    """Thin module around :func:`hausdorff_distance`: ``forward(x, y, x_lengths=None, y_lengths=None)``.

    Args:
        batch_reduction: ``"mean"``, ``"sum"``, ``"max"`` or ``"none"``.
        squared: squared Euclidean distances.
        one_sided: only ``x -> y``.
        method: nearest-neighbour back end.
        chunk_size: query rows per tile of the chunked search.
    """

    _function = staticmethod(hausdorff_distance)
    _choices = (("batch_reduction", _BATCH_REDUCTIONS),)

    def __init__(
        self,
        *,
        batch_reduction: str = "mean",
        squared: bool = False,
        one_sided: bool = False,
        method: str = "auto",
        chunk_size: int | None = None,
    ) -> None:
        super().__init__(batch_reduction=batch_reduction, squared=squared, one_sided=one_sided, method=method,
                         chunk_size=chunk_size)
