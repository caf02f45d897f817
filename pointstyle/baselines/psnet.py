"""PSNet-like colour transfer (Cao, Wang, Nagao & Nakamura, WACV 2020).

PSNet is a PointNet for coloured clouds with two separate streams ("late
fusion"): a **colour stream** that reads only the colours and an **xyz
stream** that reads only the positions, fused only after each stream's global
pooling. Each stream is a stack of feature-encoding (FE) layers: a shared
per-point dense layer to ``width // 2`` channels, batch norm, leaky ReLU
(slope 0.2), then the per-point features concatenated with their max over the
points (so the next layer's input has ``width`` channels). A stream ends in a
mean over the points; the classifier reads the concatenation of the two.

Colour transfer ("their colour transfer mode"): the colours (in ``[-1, 1]``,
free variables, clipped at the end) are optimised with Adam so that the colour
stream's first FE layer matches the style's Gram matrix and the content's own
features, with PSNet's formulas (``F`` the ``(N, C)`` per-point features of
that layer, ``tf.nn.l2_loss(x) = sum(x^2) / 2``)::

    content = l2_loss(F - F_content) / (N C)     = content_loss(F, F_c) / 2
    G       = F^T F / (N C)
    style   = l2_loss(G - G_style)              = gram_loss(F, F_s) / 2
    total   = content_weight * content + style_weight * style

(the right-hand sides are :mod:`pointstyle.losses`: ``gram_loss`` is
``mean((F^T F / N - S^T S / M)^2)``, which equals ``sum((G - G_s)^2)`` because
the mean runs over ``C^2`` entries). Because the colour stream never sees xyz,
its features, and so the whole objective, are a function of the colour
distribution only: PSNet transfers a palette, not a spatial pattern.

What differs from the paper: no trained weights ship (PSNet was trained on
ModelNet-style classification), so the network has seeded random weights
(He-normal, zero bias), recorded as ``info["network_init"] = "random"``; batch
norm at inference with its initial statistics (mean 0, variance 1) is the
identity up to ``1/sqrt(1 + eps)`` and is left out. The FE widths
``(64, 128, 256, 512)`` are this module's choice; only the first layer enters
the loss.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any, Optional, Sequence

import numpy as np
import torch
from torch import nn

from .._version import __version__
from ..cloud import PointCloud
from ..config import StyleResult
from ..errors import ConfigError, InputTypeError
from ..optim import minimise

__all__ = ["PSNetConfig", "PSNetTwoStream", "psnet_transfer", "psnet_losses"]


@dataclass(frozen=True)
class PSNetConfig:
    """Settings of one :func:`psnet_transfer` run (``result.config``); see its arguments."""

    steps: int = 2000
    lr: float = 0.01
    content_weight: float = 1.0
    style_weight: float = 1000.0
    seed: int = 0
    widths: tuple[int, ...] = (64, 128, 256, 512)
    tol: float = 1e-7
    layer: str = "color/fe1"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["widths"] = list(self.widths)
        return d


class _FEStream(nn.Module):
    """One PSNet stream: FE layers over a ``(N, in_channels)`` input."""

    def __init__(self, in_channels: int, widths: Sequence[int]) -> None:
        super().__init__()
        layers = []
        cin = in_channels
        for w in widths:
            if w < 2 or w % 2:
                raise ConfigError(f"widths must be even integers >= 2, got {list(widths)}")
            layers.append(nn.Linear(cin, w // 2))
            cin = w
        self.layers = nn.ModuleList(layers)

    def forward(self, x: torch.Tensor, depth: Optional[int] = None) -> tuple[list[torch.Tensor], torch.Tensor]:
        """``(taps, last)``: the per-point features after each FE layer's activation
        (before the global concat), and the last layer's concatenated output."""
        out = []
        f = x
        for i, layer in enumerate(self.layers):
            if depth is not None and i >= depth:
                break
            h = torch.nn.functional.leaky_relu(layer(f), 0.2)
            out.append(h)
            f = torch.cat([h, h.max(dim=0, keepdim=True).values.expand_as(h)], dim=1)
        return out, f


class PSNetTwoStream(nn.Module):
    """PSNet's late-fusion feature extractor: a colour stream and an xyz stream.

    Taps: ``color/fe1`` .. ``color/feK`` and ``xyz/fe1`` .. ``xyz/feK``, each
    ``(N, width_k // 2)``; ``global`` ``(1, 2 * width_K)``, the concatenated
    point means of the two streams' last layers (xyz first, as in PSNet).

    Args:
        widths: FE layer widths (each layer's per-point part has ``width // 2``
            channels).
        seed: seed of the deterministic random (He-normal) initialisation.
    """

    init = "random"

    def __init__(self, widths: Sequence[int] = (64, 128, 256, 512), *, seed: int = 0) -> None:
        super().__init__()
        self.widths = tuple(int(w) for w in widths)
        if not self.widths:
            raise ConfigError("widths must name at least one FE layer")
        self.color = _FEStream(3, self.widths)
        self.xyz = _FEStream(3, self.widths)
        k = len(self.widths)
        self.taps = tuple(f"color/fe{i + 1}" for i in range(k)) + tuple(f"xyz/fe{i + 1}" for i in range(k)) \
            + ("global",)
        self.config = {"widths": list(self.widths), "seed": seed, "leaky_relu_slope": 0.2}
        self.reset_parameters(seed)
        self.eval()
        for p in self.parameters():
            p.requires_grad_(False)

    def reset_parameters(self, seed: int) -> None:
        g = torch.Generator().manual_seed(int(seed))
        with torch.no_grad():
            for stream in (self.color, self.xyz):
                for layer in stream.layers:
                    layer.weight.copy_(torch.randn(layer.weight.shape, generator=g)
                                       * math.sqrt(2.0 / layer.in_features))
                    layer.bias.zero_()

    def colour_features(self, rgb: torch.Tensor, depth: Optional[int] = None) -> list[torch.Tensor]:
        """The colour stream alone. ``rgb``: ``(N, 3)`` in ``[0, 1]`` (mapped to ``[-1, 1]`` inside)."""
        return self.color(rgb * 2.0 - 1.0, depth)[0]

    def forward(self, xyz: torch.Tensor, normals: Optional[torch.Tensor], rgb: torch.Tensor,
                **_: object) -> dict[str, torch.Tensor]:
        """Args:
            xyz: ``(N, 3)`` positions (normalised by the caller).
            normals: ignored (PSNet reads xyz and colour only); may be ``None``.
            rgb: ``(N, 3)`` colours in ``[0, 1]``.

        Returns:
            ``{tap: features}`` (see the class docstring).
        """
        fc, last_c = self.color(rgb * 2.0 - 1.0)
        fx, last_x = self.xyz(xyz)
        out = {f"color/fe{i + 1}": f for i, f in enumerate(fc)}
        out.update({f"xyz/fe{i + 1}": f for i, f in enumerate(fx)})
        out["global"] = torch.cat([last_x.mean(0, keepdim=True), last_c.mean(0, keepdim=True)], dim=1)
        return out


def psnet_losses(features: torch.Tensor, content_features: torch.Tensor,
                 style_features: torch.Tensor) -> dict[str, torch.Tensor]:
    """PSNet's unweighted content and style terms at one layer (formulas in the module docstring).

    Args:
        features: ``(N, C)`` features of the colours being optimised.
        content_features: ``(N, C)`` features of the original content.
        style_features: ``(M, C)`` features of the style.
    """
    from .. import losses as L

    return {"content": 0.5 * L.content_loss(features, content_features),
            "style": 0.5 * L.gram_loss(features, style_features)}


def psnet_transfer(
    content: PointCloud,
    style: PointCloud,
    *,
    steps: int = 2000,
    lr: float = 0.01,
    content_weight: float = 1.0,
    style_weight: float = 1000.0,
    seed: int = 0,
    progress: bool = False,
    widths: Sequence[int] = (64, 128, 256, 512),
    tol: float = 1e-7,
) -> "StyleResult":
    """PSNet colour transfer: the content's colours take the style's palette.

    Args:
        content: ``N`` points whose colours are optimised (positions untouched).
        style: ``M`` points (a cloud, or an image read as a flat cloud).
        steps: Adam steps at most (PSNet: 2000).
        lr: Adam learning rate on colours in ``[-1, 1]``.
        content_weight: weight of the content term.
        style_weight: weight of the Gram term (PSNet's ``beta_color``).
        seed: seed of the network's random initialisation.
        progress: show a progress bar.
        widths: FE widths of :class:`PSNetTwoStream`.
        tol: PSNet's stopping rule: stop when the loss changes by less than this
            between two steps (``stop_reason = "plateau"``); 0 disables it.

    Returns:
        A :class:`pointstyle.StyleResult` with the content's xyz and
        normals and the new colours; ``info["network_init"] == "random"``.
    """
    t_setup = time.perf_counter()
    for name, value in (("content", content), ("style", style)):
        if not isinstance(value, PointCloud):
            raise InputTypeError(f"{name} must be a PointCloud, got {type(value).__name__}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ConfigError(f"steps must be a positive integer, got {steps!r}")
    for name, v, positive in (("lr", lr, True), ("content_weight", content_weight, False),
                              ("style_weight", style_weight, False), ("tol", tol, False)):
        if not isinstance(v, (int, float)) or not math.isfinite(v) or (v <= 0 if positive else v < 0):
            raise ConfigError(f"{name} must be a {'positive' if positive else 'non-negative'} finite number, got {v!r}")
    dtype, device = content.xyz.dtype, content.xyz.device
    net = PSNetTwoStream(widths, seed=seed).to(dtype=dtype, device=device)
    s = style.to(dtype=dtype, device=device)
    with torch.no_grad():
        f_style = net.colour_features(s.rgb, 1)[0]
        f_content = net.colour_features(content.rgb, 1)[0]
    colour = (content.rgb * 2.0 - 1.0).clone().requires_grad_(True)  # PSNet's colour variable, in [-1, 1]

    def terms() -> dict[str, torch.Tensor]:
        f = net.color(colour, 1)[0][0]
        t = psnet_losses(f, f_content, f_style)
        return {"content": content_weight * t["content"], "style": style_weight * t["style"]}

    setup_seconds = time.perf_counter() - t_setup
    # PSNet's stopping rule: the loss changed by less than tol between two steps
    run = minimise([colour], terms, steps=steps, optimizer="adam", lr=lr, tol=tol, patience=1,
                   tol_mode="absolute", progress=progress, desc="psnet")
    history, stop_reason, seconds = run.history, run.stop_reason, run.seconds
    with torch.no_grad():
        final = {k: float(v) for k, v in terms().items()}
        rgb = ((colour.clamp(-1, 1) + 1) / 2).clamp(0, 1)
    result = content.with_rgb(rgb)
    config = PSNetConfig(steps=steps, lr=lr, content_weight=content_weight, style_weight=style_weight, seed=seed,
                         widths=tuple(net.widths), tol=tol)
    info = {
        "method": "psnet-cao-2020 (colour transfer)",
        "content_points": len(content),
        "style_points": len(style),
        "network": "psnet-two-stream",
        "network_init": net.init,
        "network_config": net.config,
        "layer": "color/fe1",
        "pointstyle": __version__,
        "torch": torch.__version__,
    }
    return StyleResult(result, history, config, seconds, setup_seconds, stop_reason, final, info, method="psnet")
