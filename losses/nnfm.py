"""Nearest-neighbour feature matching (NNFM), the style loss of ARF (Zhang et al. 2022).

``nnfm(x, y) = mean_i (1 - cos(x_i, y_{j(i)}))`` with
``j(i) = argmax_j cos(x_i, y_j)``: every feature of the cloud being stylised is
pulled towards its most similar style feature. The nearest style feature is
found without gradient by an exact search that never forms the ``N x M``
similarity matrix (chunked matmul for high dimensions, a KD-tree on the unit
vectors for ``C <= 8``; see :mod:`.nn_search`); the cosine is then recomputed
from the gathered feature, so the gradient flows to ``x`` (and to ``y`` if it
requires grad). Ties go to the smallest style index.

Vectors are normalised with ``eps = 1e-12`` (as :func:`torch.nn.functional.normalize`):
a zero feature has cosine 0 with every style feature, i.e. distance 1.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..ops.determinism import det_mean, det_sum
from .nn_search import (
    Lengths,
    _NORMALIZE_EPS,
    _METHODS,
    _batched_idx,
    _check_choice,
    _check_chunk_size,
    _check_features_like,
    _check_finite,
    _check_points,
    _distances,
    _prepare,
    _valid_mask,
)

__all__ = ["nnfm_loss", "NNFMLoss"]


def _nnfm(
    x: torch.Tensor,
    y: torch.Tensor,
    x_lengths: Lengths,
    y_lengths: Lengths,
    *,
    y_normalized: bool,
    method: str,
    chunk_size: int | None,
    xname: str = "x",
    yname: str = "y",
) -> torch.Tensor:
    _check_choice("method", method, _METHODS)
    chunk = _check_chunk_size(chunk_size)
    x3, y3, xl, yl, batched = _prepare(x, y, x_lengths, y_lengths, xname=xname, yname=yname)
    xn = F.normalize(x3, dim=-1, eps=_NORMALIZE_EPS)
    yn = y3 if y_normalized else F.normalize(y3, dim=-1, eps=_NORMALIZE_EPS)
    idx = _batched_idx(xn, yn, xl, yl, 1, cosine=True, method=method, chunk_size=chunk)
    mask = _valid_mask(xl, xn.shape[0], xn.shape[1], xn.device)
    d = _distances(xn, yn, idx, mask, metric="cosine", squared=False)[..., 0]  # (B, N)
    if xl is None:
        per_cloud = det_mean(d, dim=1)  # the same bytes at any thread count
    else:
        per_cloud = det_sum(d, dim=1) / xl.to(device=d.device, dtype=d.dtype)
    return per_cloud.mean() if batched else per_cloud[0]


def nnfm_loss(
    x: torch.Tensor,
    y: torch.Tensor,
    *,
    x_lengths: Lengths = None,
    y_lengths: Lengths = None,
    method: str = "auto",
    chunk_size: int | None = None,
) -> torch.Tensor:
    """NNFM loss: mean cosine distance of each feature of ``x`` to its nearest feature of ``y``.

    Args:
        x: ``(N, C)`` float tensor, features of the cloud being stylised (or
            batched ``(B, N, C)``).
        y: ``(M, C)`` float tensor of style features (or ``(B, M, C)``), same
            dtype, device and ``C``; ``M`` may differ from ``N``.
        x_lengths: optional ``(B,)`` int tensor of real rows in ``x``.
        y_lengths: optional ``(B,)`` int tensor of real rows in ``y``.
        method: nearest-neighbour back end: ``"auto"``, ``"kdtree"`` or
            ``"bruteforce"`` (chunked).
        chunk_size: query rows per tile of the chunked search.

    Returns:
        Scalar ``mean_i (1 - max_j cos(x_i, y_j))`` in ``[0, 2]``; for a batch,
        the mean over clouds of each cloud's mean over its real rows.
    """
    return _nnfm(x, y, x_lengths, y_lengths, y_normalized=False, method=method, chunk_size=chunk_size)


class NNFMLoss(nn.Module):
    """NNFM loss against fixed style features, normalised once and stored as a buffer.

    Args:
        style_features: ``(M, C)`` float tensor of style features (detached).
        method: nearest-neighbour back end.
        chunk_size: query rows per tile of the chunked search.
    """

    def __init__(
        self,
        style_features: torch.Tensor,
        *,
        method: str = "auto",
        chunk_size: int | None = None,
    ) -> None:
        super().__init__()
        _check_points("style_features", style_features, allow_batched=False)
        _check_finite("style_features", style_features, None)
        _check_choice("method", method, _METHODS)
        _check_chunk_size(chunk_size)
        self.method = method
        self.chunk_size = chunk_size
        self.register_buffer("style", F.normalize(style_features.detach(), dim=-1, eps=_NORMALIZE_EPS))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """NNFM loss of ``features: (N, C)`` against the stored style.

        Args:
            features: ``(N, C)`` float tensor, same dtype and device as the style.

        Returns:
            Scalar NNFM loss.
        """
        _check_features_like("features", features, self.style, "the style features")
        return _nnfm(
            features,
            self.style,
            None,
            None,
            y_normalized=True,
            method=self.method,
            chunk_size=self.chunk_size,
            xname="features",
            yname="style_features",
        )
