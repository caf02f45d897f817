"""The free colour variables: a multi-resolution colour field over the cloud.

Colours are ``base + sum_l interp_l(nodes_l)``: ``base`` holds the content's
colours; each level ``l`` has one free RGB logit per node of
a voxel grid of size ``spacing * 2**l`` (nodes are cloud points), spread to
every point by inverse-distance weights over its ``k`` nearest nodes. The
optimiser then builds coarse structure through few, well-conditioned variables
before fine detail, and the finest level bounds how much per-point freedom
(and speckle) a scene gets: "model no more than a scene needs".

The colours are not squashed through a sigmoid: a sigmoid saturates, its
gradient vanishes, and L-BFGS then stops on speckle of pure colours. Instead
:meth:`ColourField.range_penalty` pulls values back into [0, 1] and the result
is clamped at the end (as Gatys-style image optimisers do).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import nn

from .errors import ConfigError
from .ops.determinism import det_mean, gather_rows
from .ops.geometry import grid_subsample

__all__ = ["ColourField"]


class ColourField(nn.Module):
    """Multi-resolution colours over a fixed set of points.

    Args:
        xyz: ``(N, 3)`` positions (the interpolation is built once from them).
        rgb: ``(N, 3)`` initial colours in [0, 1].
        spacing: the cloud's point spacing.
        levels: the levels with free nodes; level 0 is one node per point.
        k: nodes each point interpolates from (levels above 0).
    """

    def __init__(self, xyz: torch.Tensor, rgb: torch.Tensor, spacing: float, levels: Sequence[int] = (0, 1, 2, 3),
                 k: int = 4) -> None:
        super().__init__()
        if len(levels) == 0:
            raise ConfigError("levels must name at least one level")
        if any(int(l_) < 0 for l_ in levels):
            raise ConfigError(f"levels must be non-negative, got {list(levels)}")
        self.levels = tuple(sorted(set(int(l_) for l_ in levels)))
        x = xyz.detach().cpu().double().numpy()
        n = len(x)
        self.register_buffer("base", rgb.detach().clone())
        self.nodes = nn.ParameterList()
        self._index: list[torch.Tensor] = []
        self._weight: list[torch.Tensor] = []
        for lv in self.levels:
            if lv == 0:
                self.nodes.append(nn.Parameter(torch.zeros_like(rgb)))
                self._index.append(torch.empty(0, dtype=torch.long))
                self._weight.append(torch.empty(0, dtype=rgb.dtype))
                continue
            sel = grid_subsample(x, spacing * 2 ** lv)
            kk = int(min(k, len(sel)))
            d, i = cKDTree(x[sel]).query(x, k=kk, workers=-1)
            d = np.asarray(d).reshape(n, kk)
            i = np.asarray(i).reshape(n, kk)
            w = 1.0 / np.maximum(d, 1e-9 * spacing)
            w = w / w.sum(1, keepdims=True)
            self.nodes.append(nn.Parameter(torch.zeros(len(sel), 3, dtype=rgb.dtype, device=rgb.device)))
            self._index.append(torch.from_numpy(i.astype(np.int64)).to(rgb.device))
            self._weight.append(torch.from_numpy(w).to(dtype=rgb.dtype, device=rgb.device))

    @property
    def n_free(self) -> int:
        """Number of free scalar variables."""
        return sum(p.numel() for p in self.nodes)

    def values(self) -> torch.Tensor:
        """``(N, 3)`` unclamped colours."""
        out = self.base
        for lv, p, idx, w in zip(self.levels, self.nodes, self._index, self._weight):
            if lv == 0:
                out = out + p
            else:
                # gather_rows, not p[idx]: the gradient is the same bytes at any thread count
                out = out + (gather_rows(p, idx) * w[..., None]).sum(1)
        return out

    def forward(self) -> torch.Tensor:
        """``(N, 3)`` unclamped colours (clamp them for output)."""
        return self.values()

    @staticmethod
    def range_penalty(rgb: torch.Tensor) -> torch.Tensor:
        """Mean squared distance of the colours outside [0, 1] to that range."""
        return det_mean((torch.relu(-rgb) ** 2 + torch.relu(rgb - 1) ** 2).sum(-1))
