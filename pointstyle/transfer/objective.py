"""The objective of one stage: its loss terms, each a small module, summed in a fixed order.

:func:`style_term` makes the style loss at one tap (Gram, sliced Wasserstein,
NNFM, Chamfer, Hausdorff or a squared sum), divided by the style's own scale so
that taps weigh alike; :class:`Objective` gathers a stage's terms (colour range,
style per tap, palette, content, colour smoothness, offset smoothness, fold) and
evaluates them on the network's features of the current colours and positions.
"""

from __future__ import annotations

from typing import Callable, Optional

import torch

from ..colour_field import ColourField
from ..config import LOSSES, StyleConfig
from ..errors import ConfigError
from ..ops.determinism import det_mean, gather_rows

__all__ = ["style_term", "Objective", "laplacian_sq", "neighbour_mean_sq", "NNFM_STYLE_ROWS"]


class _Normalised(torch.nn.Module):
    def __init__(self, loss: torch.nn.Module, scale: float) -> None:
        super().__init__()
        self.loss = loss
        self.scale = max(scale, 1e-12)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.loss(features) / self.scale


class _Sum(torch.nn.Module):
    def __init__(self, *losses: torch.nn.Module) -> None:
        super().__init__()
        self.losses = torch.nn.ModuleList(losses)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        out = self.losses[0](features)
        for loss in self.losses[1:]:
            out = out + loss(features)
        return out


class _SetDistance(torch.nn.Module):
    """Chamfer or Hausdorff distance (Euclidean) from the result's feature set to fixed style features."""

    def __init__(self, style_features: torch.Tensor, kind: str) -> None:
        super().__init__()
        self.kind = kind
        self.register_buffer("style", style_features.detach())

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        from ..losses import chamfer_distance, hausdorff_distance

        f = chamfer_distance if self.kind == "chamfer" else hausdorff_distance
        return f(features, self.style)


class _Corresponding(torch.nn.Module):
    """Mean squared difference of row ``i`` of the result to row ``i`` of the style, whose rows were
    resampled to ``n`` (a seeded draw: without replacement from a larger style, with extra draws
    with replacement for a smaller one, as :mod:`pointstyle.baselines.mazeika` does)."""

    def __init__(self, style_features: torch.Tensor, n: int, seed: int) -> None:
        super().__init__()
        m = len(style_features)
        if m == n:
            target = style_features
        else:
            g = torch.Generator().manual_seed(int(seed) + 1)
            idx = torch.randperm(m, generator=g)[:n] if m >= n else torch.cat(
                [torch.randperm(m, generator=g), torch.randint(m, (n - m,), generator=g)])
            target = style_features[idx.to(style_features.device)]
        self.register_buffer("target", target.detach())

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        from ..losses import content_loss

        return content_loss(features, self.target)


#: style feature rows an NNFM term searches at most (a seeded subset of a larger tap): the search is
#: (result rows x style rows) a step, and a random subset of a stationary texture's features holds its
#: nearest neighbours nearly as well (bm_structure.py)
NNFM_STYLE_ROWS = 4096


def _rows_at_most(features: torch.Tensor, rows: int, seed: int) -> torch.Tensor:
    """``features``, or a seeded random subset of ``rows`` of its rows (in their order) when it has more."""
    if len(features) <= rows:
        return features
    g = torch.Generator().manual_seed(int(seed) + 2)
    keep = torch.randperm(len(features), generator=g)[:rows].sort().values
    return features[keep.to(features.device)]


def _rms_row_norm(features: torch.Tensor) -> float:
    return float(torch.sqrt(det_mean((features.double() ** 2).sum(-1))))


def style_term(kind: str, style_features: torch.Tensor, cfg: StyleConfig, round_: int = 0,
               n: Optional[int] = None) -> torch.nn.Module:
    """A style loss against fixed style features, divided by the style's own scale
    (mean squared Gram entry, or mean squared feature), so taps weigh alike.

    Args:
        kind: one of :data:`pointstyle.config.LOSSES` (see ``StyleConfig.style_loss``); ``"chamfer"``
            and ``"hausdorff"`` are divided by the style's rms feature-row norm (they are lengths),
            ``"sum"`` by its mean squared feature.
        style_features: ``(M, C)`` features of the style at one tap.
        cfg: the run's settings (projections, seed, optimizer).
        round_: index of the slice draw (sliced Wasserstein directions change with it).
        n: rows of the result's features (sliced Wasserstein to a size, with L-BFGS; the rows the
            style is resampled to for ``"sum"``).

    Raises:
        ConfigError: ``kind`` is not one of :data:`~pointstyle.config.LOSSES`.
    """
    from ..losses import GramLoss, NNFMLoss, SlicedWassersteinLoss, SlicedWassersteinToSize

    if kind == "gram":
        loss = GramLoss(style_features)
        return _Normalised(loss, float(det_mean(loss.target ** 2)))
    if kind == "swd":
        seed = cfg.seed + 7919 * round_
        if cfg.optimizer == "adam" or n is None:
            sw: torch.nn.Module = SlicedWassersteinLoss(style_features, projections=cfg.projections, seed=seed,
                                                        resample=cfg.optimizer == "adam")
        else:
            sw = SlicedWassersteinToSize(style_features, n, projections=cfg.projections, seed=seed)
        # det_mean: a plain .mean() of 32768+ numbers differs in the last bit between thread counts
        return _Normalised(sw, float(det_mean(style_features ** 2)))
    if kind == "nnfm":
        return _Normalised(NNFMLoss(_rows_at_most(style_features, NNFM_STYLE_ROWS, cfg.seed)), 1.0)
    if kind == "gram+swd":
        return _Sum(style_term("gram", style_features, cfg, round_, n), style_term("swd", style_features, cfg, round_, n))
    if kind in ("chamfer", "hausdorff"):  # distances: divided by a length, the rms feature-row norm
        return _Normalised(_SetDistance(style_features, kind), _rms_row_norm(style_features))
    if kind == "sum":
        rows = len(style_features) if n is None else n
        return _Normalised(_Corresponding(style_features, rows, cfg.seed), float(det_mean(style_features ** 2)))
    raise ConfigError(f"style_loss must be one of {LOSSES}, got {kind!r}")


def neighbour_mean_sq(values: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
    """Mean over points of the summed squared difference to each of the ``(N, k)`` neighbours ``nbr``
    (the colour smoothness term)."""
    return det_mean(((values[:, None, :] - gather_rows(values, nbr)) ** 2).sum(-1))


def laplacian_sq(values: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
    """Mean squared kNN graph Laplacian: each row minus its neighbours' mean (the offsets' regulariser)."""
    return det_mean(((values - gather_rows(values, nbr).mean(1)) ** 2).sum(-1))


class Objective:
    """The loss terms of one stage against fixed targets: the style's features at each matched tap,
    the style's colours (palette) and the stage content's own features (content term).

    Calling it gives ``{term: value}`` in the order the terms are summed: ``range``
    (colours kept in [0, 1]), ``style/<tap>`` for each tap of weight above 0,
    ``palette``, ``content``, ``smooth`` (colour smoothness), ``offset_smooth`` and
    ``fold`` (offsets). :meth:`redraw` draws new sliced Wasserstein directions.

    Args:
        cfg: the run's settings (each term's weight, the losses, seed, optimizer).
        layers: the taps matched.
        style_loss: the loss at each tap (``cfg.resolved_style_loss()``).
        content_layer: the tap of the content term.
        style_features: ``{tap: (M_tap, C)}`` of the style.
        content_features: ``{tap: (N_tap, C)}`` of the stage's content at its own colours.
        style_rgb: ``(M, 3)`` colours of the style (the palette term's target).
        points: the stage's points (rows of the palette term's result).
        device: where the terms live.
    """

    def __init__(self, cfg: StyleConfig, layers: list[str], style_loss: str, content_layer: str,
                 style_features: dict[str, torch.Tensor], content_features: dict[str, torch.Tensor],
                 style_rgb: torch.Tensor, points: int, device: torch.device) -> None:
        self.cfg, self.layers, self.style_loss, self.content_layer = cfg, layers, style_loss, content_layer
        self.device = device
        self._style_features, self._style_rgb, self._points = style_features, style_rgb, points
        self._rows = {name: len(content_features[name]) for name in layers}
        self.round = 0
        self.style_terms, self.palette = self._draw(0)
        self.content_target = content_features[content_layer]
        self.content_norm = float(det_mean(self.content_target ** 2).clamp_min(1e-12))
        self.content_set = (style_term(cfg.content_loss, self.content_target, cfg).to(device)  # chamfer / hausdorff
                            if cfg.content_loss != "mse" and cfg.content_weight > 0 else None)
        self.tap_weights = cfg.tap_weights(layers)  # style_weight * layer weight * normalised loss, per tap

    def _draw(self, round_: int) -> tuple[dict[str, torch.nn.Module], Optional[torch.nn.Module]]:
        cfg = self.cfg
        st = {name: style_term(self.style_loss, self._style_features[name], cfg, round_, self._rows[name])
              .to(self.device) for name in self.layers}
        pal = (style_term("swd", self._style_rgb, cfg, round_, self._points).to(self.device)
               if cfg.palette_weight > 0 else None)
        return st, pal

    def redraw(self) -> None:
        """New random slices for the sliced Wasserstein terms (the next round of directions)."""
        self.round += 1
        self.style_terms, self.palette = self._draw(self.round)

    def __call__(self, rgb: torch.Tensor, feats: dict[str, torch.Tensor], *, nbr: Optional[torch.Tensor] = None,
                 xyz: Optional[torch.Tensor] = None, rest: Optional[torch.Tensor] = None, spacing: float = 1.0,
                 fold: Optional[Callable[[], torch.Tensor]] = None) -> dict[str, torch.Tensor]:
        """The terms at colours ``rgb`` whose network features are ``feats``.

        Args:
            rgb: ``(N, 3)`` colours of the stage's points.
            feats: the network's taps for them.
            nbr: ``(N, k)`` neighbours (colour smoothness; offset smoothness with ``moved``).
            xyz, rest: ``(N, 3)`` moved and rest positions of the points (offsets): their difference
                is smoothed over ``nbr`` in units of ``spacing``, the stage's point spacing.
            fold: the weighted fold barrier of mesh offsets (evaluated last).
        """
        cfg = self.cfg
        out = {"range": 100.0 * ColourField.range_penalty(rgb)}
        for name in self.layers:
            if self.tap_weights[name] > 0:
                out[f"style/{name}"] = cfg.style_weight * self.tap_weights[name] * self.style_terms[name](feats[name])
        if self.palette is not None:
            out["palette"] = cfg.palette_weight * self.palette(rgb)
        if cfg.content_weight > 0:
            if self.content_set is not None:
                out["content"] = cfg.content_weight * self.content_set(feats[self.content_layer])
            else:
                out["content"] = cfg.content_weight * det_mean((feats[self.content_layer] - self.content_target) ** 2) \
                    / self.content_norm
        if cfg.smooth_weight > 0 and nbr is not None:
            out["smooth"] = cfg.smooth_weight * neighbour_mean_sq(rgb, nbr)
        if xyz is not None and nbr is not None:  # a cloud's points or a mesh's samples: the same kNN term
            out["offset_smooth"] = cfg.offset_smooth_weight * laplacian_sq((xyz - rest) / spacing, nbr)
        if fold is not None:  # and no fold (see offsets.MeshOffsets)
            out["fold"] = fold()
        return out
