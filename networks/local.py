"""The local network: direction-aware point convolutions in a tangent frame.

Each layer is a kernel-point convolution (after KPConv, Thomas et al. 2019)
laid in the surface's tangent plane: a neighbour's offset ``x_j - x_i`` is
measured in units of the input level's spacing and expressed in the point's
(tangent, bitangent) frame, so the kernel is a small 2-D stencil on the
surface. Kernel points sit on a centre and two hexagonal rings; each
neighbour's feature is spread to the kernel points by a linear hat
``max(0, 1 - |o - k_p| / sigma)`` and divided by the total weight at that
kernel point (an interpolated sample, so the features do not depend on the
local density). The first layer works at full resolution, each further one
pools to the next level of a surface pyramid (voxels twice as large), so the
receptive field doubles per layer.

Because the stencil is 2-D and oriented by a smooth tangent field, a stripe
image laid flat (normal +z) and a curved surface carrying the same stripes give
the same features: the network sees oriented patterns, which a per-point MLP
(PointNet) cannot.

This is hand-written because it is the heart of the library: no maintained
package offers a tangent-frame kernel-point convolution on CPU.
"""

from __future__ import annotations

import math
from typing import Any, Optional, Sequence

import torch
from torch import nn

from ..cloud import PointCloud
from ..errors import ConfigError, InputError
from ..ops.determinism import det_silu, gather_rows
from ..ops.geometry import Neighbourhoods, build_neighbourhoods, parse_direction
from .base import TapNetwork

__all__ = ["TangentConv", "LocalNet", "kernel_points"]


def kernel_points(rings: int = 2, per_ring: int = 6, step: float = 0.8) -> torch.Tensor:
    """2-D kernel point positions: the centre plus ``rings`` hexagonal rings at
    radius ``step``, ``2 * step``, ..., each rotated by half a step from the
    previous one.

    Returns:
        ``(1 + rings * per_ring, 2)`` float64 tensor.
    """
    pts = [(0.0, 0.0)]
    for r in range(1, rings + 1):
        offset = (r - 1) * math.pi / per_ring
        for j in range(per_ring):
            a = offset + 2 * math.pi * j / per_ring
            pts.append((step * r * math.cos(a), step * r * math.sin(a)))
    return torch.tensor(pts, dtype=torch.float64)


# det_silu: torch's silu, the same bytes at any thread count (pointstyle.ops.determinism)
_ACTIVATIONS = {"relu": torch.relu, "silu": det_silu}


class TangentConv(nn.Module):
    """One kernel-point convolution in the tangent plane, from the points of one
    level to those of the same or the next (coarser) level.

    Args:
        in_channels: C_in.
        out_channels: C_out.
        levels: (input level, output level). Offsets are measured in units of the
            input level's spacing, ``spacing * 2**input_level``.
        sigma: width of the linear hat, in the same units.
        rings: hexagonal rings of kernel points.
    """

    def __init__(self, in_channels: int, out_channels: int, levels: tuple[int, int] = (0, 0), *,
                 sigma: float = 0.8, rings: int = 2) -> None:
        super().__init__()
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.levels = (int(levels[0]), int(levels[1]))
        self.sigma = float(sigma)
        self.register_buffer("kernel", kernel_points(rings, step=sigma).float())
        p = self.kernel.shape[0]
        self.weight = nn.Parameter(torch.empty(p * in_channels, out_channels))
        self.bias = nn.Parameter(torch.zeros(out_channels))

    @property
    def n_kernel(self) -> int:
        return int(self.kernel.shape[0])

    def kernel_weights(self, xyz: torch.Tensor, nbh: Neighbourhoods) -> torch.Tensor:
        """``(N_out, K, P)`` hat weights of each neighbour at each kernel point,
        divided by the weight each kernel point receives in total (plus 0.1, so
        an empty kernel point reads as zero padding)."""
        a, b = self.levels
        idx = nbh.index[(a, b)]
        unit = nbh.spacing * 2 ** a
        # gather_rows, not x[i]: its backward (when positions move) is the same bytes at any thread count
        src = gather_rows(xyz, nbh.levels[a])
        dst = gather_rows(xyz, nbh.levels[b])
        off = (gather_rows(src, idx) - dst[:, None, :]) / unit  # (N_out, K, 3)
        frames = nbh.frames[nbh.levels[b]].to(xyz.dtype)
        uv = torch.einsum("nkd,ncd->nkc", off, frames[:, :2, :])  # (N_out, K, 2)
        kern = self.kernel.to(xyz.dtype)
        dist = (uv[:, :, None, :] - kern[None, None, :, :]).norm(dim=-1)  # (N_out, K, P)
        w = torch.relu(1.0 - dist / self.sigma)
        return w / (w.sum(dim=1, keepdim=True) + 0.1)

    def forward(self, features: torch.Tensor, weights: torch.Tensor, nbh: Neighbourhoods) -> torch.Tensor:
        """Args:
            features: ``(N_in, C_in)`` at the input level's points.
            weights: ``(N_out, K, P)`` from :meth:`kernel_weights`.
            nbh: the cloud's neighbourhoods.

        Returns:
            ``(N_out, C_out)`` pre-activation features at the output level's points.
        """
        idx = nbh.index[self.levels]
        # features[idx] would backpropagate with atomic adds: different bytes from run to run
        gathered = gather_rows(features, idx)  # (N_out, K, C)
        sampled = torch.einsum("nkp,nkc->npc", weights, gathered)  # (N_out, P, C)
        return sampled.reshape(idx.shape[0], -1) @ self.weight + self.bias


class LocalNet(TapNetwork):
    """Tangent-frame point convolutions over a surface pyramid.

    The first layer works at full resolution; each further layer pools to the
    next level (voxels twice as large), so the receptive field doubles per layer
    while the cost falls, as in an image CNN.

    Taps: ``conv1`` .. ``convL`` (after the activation); ``conv{l}`` has one row per
    point of its output level: ``(N_l, C_l)``.

    Args:
        channels: output channels per layer. The default width is the smallest that
            held transfer quality when trained (``benchmarks/bm_network_size.py``: 101k
            parameters; twice as wide, 401k, did no better; half as wide lost 21 %
            of texture quality).
        k: neighbours per output point.
        sigma: kernel hat width and ring step (in units of the input level's spacing).
        rings: kernel rings.
        activation: ``"silu"`` (smooth, so L-BFGS line searches do not stall on
            kinks) or ``"relu"``.
        seed: seed of the deterministic random initialisation.
    """

    #: the library's own weights (``networks/weights/local.pt``) or seeded random ones
    weights_options = ("trained", "random")
    default_weights = "trained"

    def __init__(
        self,
        channels: Sequence[int] = (16, 32, 32, 64, 64),
        *,
        k: int = 16,
        sigma: float = 0.8,
        rings: int = 2,
        activation: str = "silu",
        seed: int = 0,
    ) -> None:
        super().__init__()
        if activation not in _ACTIVATIONS:
            raise ConfigError(f"activation must be one of {sorted(_ACTIVATIONS)}, got {activation!r}")
        self.activation = activation
        self._act = _ACTIVATIONS[activation]
        if len(channels) < 1:
            raise ConfigError("channels must name at least one layer")
        self.k = int(k)
        self.channels = tuple(int(c) for c in channels)
        layers = []
        c_in = 3
        for i, c_out in enumerate(self.channels):
            levels = (0, 0) if i == 0 else (i - 1, i)
            layers.append(TangentConv(c_in, c_out, levels, sigma=sigma, rings=rings))
            c_in = c_out
        self.layers = nn.ModuleList(layers)
        self.taps = tuple(f"conv{i + 1}" for i in range(len(layers)))
        # the coarsest level has too few points for stable statistics: not matched by default
        self.default_layers = self.taps[:-1] if len(self.taps) > 2 else self.taps
        self.config = {"channels": list(self.channels), "k": self.k, "sigma": sigma, "rings": rings,
                       "activation": activation, "seed": seed}
        self.reset_parameters(seed)

    def reset_parameters(self, seed: int) -> None:
        """Deterministic random initialisation (He-normal over the kernel fan-in)."""
        g = torch.Generator().manual_seed(int(seed))
        with torch.no_grad():
            for layer in self.layers:
                fan_in = layer.weight.shape[0]
                layer.weight.copy_(torch.randn(layer.weight.shape, generator=g) * math.sqrt(2.0 / fan_in))
                layer.bias.zero_()

    def tap_levels(self) -> dict[str, int]:
        """The pyramid level each tap's rows belong to."""
        return {name: layer.levels[1] for name, layer in zip(self.taps, self.layers)}

    def prepare(self, cloud: PointCloud, *, spacing: Optional[float] = None,
                direction: Any = None) -> Neighbourhoods:
        """Neighbourhoods and kernel frames; ``direction`` (None, an axis name or a 3-vector) is the
        global direction the smooth tangent field follows (see :func:`pointstyle.ops.geometry.parse_direction`)."""
        up = None if direction is None else parse_direction(direction)
        return build_neighbourhoods(cloud.xyz, cloud.normals, [layer.levels for layer in self.layers], k=self.k,
                                    spacing=spacing, up=up)

    def forward(
        self,
        xyz: torch.Tensor,
        normals: torch.Tensor,
        rgb: torch.Tensor,
        nbh: Optional[Neighbourhoods] = None,
        *,
        weights: Optional[list[torch.Tensor]] = None,
    ) -> dict[str, torch.Tensor]:
        """Args:
            xyz, normals, rgb: ``(N, 3)`` tensors.
            nbh: from :meth:`prepare` on the same points (required).
            weights: precomputed kernel weights per layer (see
                :meth:`kernel_weights_all`), valid while ``xyz`` is unchanged.

        Returns:
            ``{"conv1": (N, C_1), "conv2": (N_1, C_2), ...}``.
        """
        if nbh is None:
            raise InputError("nbh is required: call network.prepare(cloud) first")
        if weights is None:
            weights = self.kernel_weights_all(xyz, nbh)
        f = (rgb - 0.5) * 2.0
        out = {}
        for name, layer, w in zip(self.taps, self.layers, weights):
            f = self._act(layer(f, w, nbh))
            out[name] = f
        return out

    def precompute(self, xyz: torch.Tensor, nbh: Neighbourhoods) -> dict[str, list[torch.Tensor]]:
        """The kernel weights of every layer, as ``forward``'s ``weights``."""
        return {"weights": self.kernel_weights_all(xyz, nbh)}

    def kernel_weights_all(self, xyz: torch.Tensor, nbh: Neighbourhoods) -> list[torch.Tensor]:
        """Kernel weights for every layer (they depend on positions only)."""
        return [layer.kernel_weights(xyz, nbh) for layer in self.layers]

    def flops_per_point(self) -> dict[str, float]:
        """Multiply-adds per input point, per tap (kernel sampling + mixing),
        counting a pooled level as a quarter of the previous one's points."""
        out = {}
        for name, layer in zip(self.taps, self.layers):
            per_out = self.k * layer.n_kernel * layer.in_channels + layer.weight.numel()
            out[name] = per_out / 4 ** layer.levels[1]
        return out
