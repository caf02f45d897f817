"""Vanilla PointNet as Mazeika & Whitehead used it: a per-point MLP and a global max.

Laid out as the classification PointNet without its transform nets: shared
per-point layers 64, 64, 64, 128, 1024 ("conv1" .. "conv5", 1x1 convolutions),
then a max over the points ("global", shape ``(1, 1024)``). Input per point:
xyz, normal, rgb (9 channels). No layer sees a neighbourhood, which is why the
features carry no local pattern.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import torch
from torch import nn

from ..ops.geometry import Neighbourhoods
from .base import TapNetwork

__all__ = ["PointNetMW"]


class PointNetMW(TapNetwork):
    """Per-point MLP with a global max pool.

    Taps: ``conv1`` .. ``conv5`` ``(N, C)`` and ``global`` ``(1, 1024)``.

    Args:
        channels: widths of the shared per-point layers.
        seed: seed of the deterministic random initialisation.
    """

    #: weights trained by the library on its procedural data, or seeded random ones (the paper's
    #: ModelNet weights are not available)
    weights_options = ("trained", "random")
    default_weights = "trained"

    def __init__(self, channels: Sequence[int] = (64, 64, 64, 128, 1024), *, seed: int = 0) -> None:
        super().__init__()
        self.channels = tuple(int(c) for c in channels)
        dims = (9,) + self.channels
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))
        self.taps = tuple(f"conv{i + 1}" for i in range(len(self.layers))) + ("global",)
        self.config = {"channels": list(self.channels), "seed": seed}
        self.reset_parameters(seed)

    def reset_parameters(self, seed: int) -> None:
        g = torch.Generator().manual_seed(int(seed))
        with torch.no_grad():
            for layer in self.layers:
                layer.weight.copy_(torch.randn(layer.weight.shape, generator=g) * math.sqrt(2.0 / layer.in_features))
                layer.bias.zero_()

    def forward(
        self,
        xyz: torch.Tensor,
        normals: torch.Tensor,
        rgb: torch.Tensor,
        nbh: Optional[Neighbourhoods] = None,
        **_: object,
    ) -> dict[str, torch.Tensor]:
        """Args:
            xyz, normals, rgb: ``(N, 3)`` tensors (xyz normalised by the caller).

        Returns:
            ``{"conv1": (N, 64), ..., "conv5": (N, 1024), "global": (1, 1024)}``.
        """
        f = torch.cat([xyz, normals, (rgb - 0.5) * 2.0], dim=1)
        out = {}
        for name, layer in zip(self.taps, self.layers):
            f = torch.relu(layer(f))
            out[name] = f
        out["global"] = f.max(dim=0, keepdim=True).values
        return out

    def flops_per_point(self) -> dict[str, int]:
        return {name: layer.weight.numel() for name, layer in zip(self.taps, self.layers)}
