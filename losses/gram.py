"""Gram matrices and the Gram style loss (Gatys et al.), for point features.

Features are ``(N, C)``: one C-vector per point. The Gram matrix is normalised
by the number of points, so clouds of different sizes compare:
``G = F^T F / N``, shape ``(C, C)``. The style loss is the mean squared
difference of two Gram matrices, ``mean((G_x - G_y)^2)``, i.e. the squared
Frobenius norm divided by ``C^2``.
"""

from __future__ import annotations

import torch
from torch import nn

from ..errors import InputError, InputTypeError
from ..ops.determinism import det_gram, det_mean

__all__ = ["gram_matrix", "gram_loss", "GramLoss"]


def _check_features(name: str, f: torch.Tensor) -> None:
    if not isinstance(f, torch.Tensor):
        raise InputTypeError(f"{name} must be a torch.Tensor, got {type(f).__name__}")
    if not f.is_floating_point():
        raise InputTypeError(f"{name} must be a float tensor, got dtype {f.dtype}")
    if f.dim() not in (2, 3):
        raise InputError(f"{name} must have shape (N, C) or (B, N, C), got {tuple(f.shape)}")
    if f.shape[-2] == 0:
        raise InputError(f"{name} is empty: it has no points")


def gram_matrix(features: torch.Tensor, *, center: bool = False) -> torch.Tensor:
    """Gram matrix of point features, normalised by the number of points.

    Args:
        features: ``(N, C)`` or batched ``(B, N, C)`` float tensor.
        center: subtract the per-channel mean first (a covariance matrix).

    Returns:
        ``(C, C)`` (or ``(B, C, C)``) tensor ``F^T F / N``, symmetric positive
        semi-definite, invariant to the order of the points.
    """
    _check_features("features", features)
    f = features
    if center:
        f = f - det_mean(f, dim=-2).unsqueeze(-2)
    # det_gram: F^T F summed over fixed blocks of rows, the same bytes at any thread count
    # (a plain matmul lets MKL split the point dimension by thread)
    return det_gram(f) / f.shape[-2]


def gram_loss(x: torch.Tensor, y: torch.Tensor, *, center: bool = False) -> torch.Tensor:
    """Gram style loss between two feature sets.

    Args:
        x: ``(N, C)`` features (e.g. of the cloud being stylised).
        y: ``(M, C)`` features of the style, or a precomputed ``(C, C)`` Gram
            matrix of the style when ``y.shape == (C, C)`` and ``M != C`` cannot
            be told apart: pass a Gram matrix through :class:`GramLoss` instead.
        center: use covariances instead of raw second moments.

    Returns:
        Scalar ``mean((G(x) - G(y))^2)``.
    """
    gx = gram_matrix(x, center=center)
    gy = gram_matrix(y, center=center)
    if gx.shape != gy.shape:
        raise InputError(f"x and y must have the same number of channels, got {x.shape[-1]} and {y.shape[-1]}")
    return det_mean((gx - gy) ** 2)  # 256^2 entries and more: a plain mean splits by thread


class GramLoss(nn.Module):
    """Gram style loss against a fixed style, whose Gram matrix is computed once.

    Args:
        style_features: ``(M, C)`` features of the style.
        center: use covariances instead of raw second moments.
    """

    def __init__(self, style_features: torch.Tensor, *, center: bool = False) -> None:
        super().__init__()
        self.center = center
        self.register_buffer("target", gram_matrix(style_features.detach(), center=center))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        g = gram_matrix(features, center=self.center)
        if g.shape != self.target.shape:
            raise InputError(f"features must have {self.target.shape[-1]} channels, got {features.shape[-1]}")
        return det_mean((g - self.target) ** 2)
