"""A network without learned weights: multi-scale oriented colour patches.

Each tap is the raw stencil of :class:`~pointstyle.networks.local.TangentConv`
(the colours interpolated at the kernel points in the tangent frame), at one
level of a surface colour pyramid: level ``l + 1`` carries the level-``l``
colours averaged over the kernel's centre. Matching these patch distributions
across scales is classical texture synthesis (Portilla-Simoncelli, Tartavel et
al. 2016); it is the weight-free reference the learned networks must beat.
"""

from __future__ import annotations

from typing import Any, Optional

import torch

from ..cloud import PointCloud
from ..errors import InputError
from ..ops.determinism import gather_rows
from ..ops.geometry import Neighbourhoods, build_neighbourhoods, parse_direction
from .base import TapNetwork
from .local import TangentConv

__all__ = ["PatchNet"]


class PatchNet(TapNetwork):
    """Oriented colour patches over a surface pyramid.

    Taps: ``patch1`` .. ``patchL``, ``(N_l, 3 * P)``.

    Args:
        levels: pyramid levels (taps).
        k: neighbours per output point.
        sigma: kernel hat width and ring step.
        rings: kernel rings.
        seed: unused (no weights); kept for a uniform interface.
    """

    #: nothing to learn: ``weights="none"`` (or ``None``)
    weights_options = ("none",)
    default_weights = "none"
    init = "none"

    def __init__(self, levels: int = 5, *, k: int = 16, sigma: float = 0.8, rings: int = 2, seed: int = 0) -> None:
        super().__init__()
        self.k = int(k)
        self.stencils = torch.nn.ModuleList(
            TangentConv(3, 1, (0, 0) if i == 0 else (i - 1, i), sigma=sigma, rings=rings) for i in range(levels))
        for st in self.stencils:  # only the stencil geometry is used: no weights
            del st.weight
            del st.bias
        self.taps = tuple(f"patch{i + 1}" for i in range(levels))
        self.default_layers = self.taps
        self.config = {"levels": levels, "k": self.k, "sigma": sigma, "rings": rings}

    def prepare(self, cloud: PointCloud, *, spacing: Optional[float] = None,
                direction: Any = None) -> Neighbourhoods:
        """Neighbourhoods and kernel frames; ``direction`` (None, an axis name or a 3-vector) is the
        global direction the smooth tangent field follows (see :func:`pointstyle.ops.geometry.parse_direction`)."""
        up = None if direction is None else parse_direction(direction)
        return build_neighbourhoods(cloud.xyz, cloud.normals, [st.levels for st in self.stencils], k=self.k,
                                    spacing=spacing, up=up)

    def precompute(self, xyz: torch.Tensor, nbh: Neighbourhoods) -> dict[str, list[torch.Tensor]]:
        """The kernel weights of every layer, as ``forward``'s ``weights``."""
        return {"weights": self.kernel_weights_all(xyz, nbh)}

    def kernel_weights_all(self, xyz: torch.Tensor, nbh: Neighbourhoods) -> list[torch.Tensor]:
        return [st.kernel_weights(xyz, nbh) for st in self.stencils]

    def forward(
        self,
        xyz: torch.Tensor,
        normals: torch.Tensor,
        rgb: torch.Tensor,
        nbh: Optional[Neighbourhoods] = None,
        *,
        weights: Optional[list[torch.Tensor]] = None,
    ) -> dict[str, torch.Tensor]:
        if nbh is None:
            raise InputError("nbh is required: call network.prepare(cloud) first")
        if weights is None:
            weights = self.kernel_weights_all(xyz, nbh)
        f = rgb
        out = {}
        for name, st, w in zip(self.taps, self.stencils, weights):
            idx = nbh.index[st.levels]
            sampled = torch.einsum("nkp,nkc->npc", w, gather_rows(f, idx))  # (N_out, P, 3)
            out[name] = sampled.reshape(idx.shape[0], -1)
            # next level's colours: a blurred sample at the centre of the kernel
            # (renormalised: the 0.1 padding of the hat weights shrinks it)
            centre_w = w[:, :, 0].sum(1, keepdim=True)
            f = sampled[:, 0, :] * (centre_w + 0.1) / centre_w.clamp_min(1e-6)
        return out
