"""Content loss: mean squared difference of features at the same points."""

from __future__ import annotations

import torch
from torch import nn

from ..errors import InputError, InputTypeError
from ..ops.determinism import det_mean

__all__ = ["content_loss", "ContentLoss"]


def content_loss(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Feature mean squared error.

    Args:
        x: ``(N, C)`` features of the cloud being optimised.
        y: ``(N, C)`` features of the original content at the same points.

    Returns:
        Scalar ``mean((x - y)^2)``.
    """
    if not isinstance(x, torch.Tensor) or not isinstance(y, torch.Tensor):
        raise InputTypeError("x and y must be torch tensors")
    if x.shape != y.shape:
        raise InputError(f"x and y must have the same shape, got {tuple(x.shape)} and {tuple(y.shape)}")
    if x.numel() == 0:
        raise InputError("x is empty")
    return det_mean((x - y) ** 2)  # the same bytes at any thread count


class ContentLoss(nn.Module):
    """Content loss against fixed target features (stored as a buffer)."""

    def __init__(self, target: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("target", target.detach())

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return content_loss(features, self.target)
