"""One stage of the run: optimise the colours (and offsets) of one sample of the content.

:func:`run_stage` lays the style at the stage's spacing, prepares both clouds'
neighbourhoods once, evaluates the network on the style and on the stage's own
colours (the targets of :class:`~pointstyle.transfer.objective.Objective`), and
runs :func:`pointstyle.optim.minimise` over a
:class:`~pointstyle.colour_field.ColourField` (and the offsets).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Optional

import torch

from ..cloud import PointCloud
from ..colour_field import ColourField
from ..config import StyleConfig
from ..errors import InputError
from ..ops import geometry
from ..optim import OptimResult, minimise
from ..prepare import prepare_image_style, prepare_style, sampling_regularity
from .objective import Objective
from .offsets import MeshOffsets, PointOffsets, offsets_for

__all__ = ["RunContext", "StageResult", "run_stage"]


@dataclass(frozen=True)
class RunContext:
    """What every stage of one run shares."""

    net: Any
    """The network (on ``device``, in ``dtype``)."""
    style: PointCloud
    """The style as given (each stage lays it at its own spacing)."""
    cfg: StyleConfig
    dtype: torch.dtype
    device: torch.device
    layers: list[str]
    """The taps matched."""
    style_loss: str
    content_layer: str
    flat: bool
    """The style is an image (a flat grid cloud)."""


@dataclass
class StageResult:
    """What one stage hands back: its run, final colours (CPU), losses and what it was run on."""

    run: OptimResult
    rgb: torch.Tensor
    """``(N, 3)`` colours of the stage's points, on the CPU (not clamped)."""
    final: dict
    """The loss terms at the end (the last stage only)."""
    setup_seconds: float
    step: float
    """The level-0 kernel step on both clouds."""
    style_points: int
    regularity: float
    """The content's sampling regularity (:func:`pointstyle.prepare.sampling_regularity`)."""
    n_free: int
    """Free colour variables."""
    offsets: "PointOffsets | MeshOffsets | None"


def _to(nbh: Any, device: torch.device) -> Any:
    """A prepared neighbourhood / pyramid on ``device`` (prepare builds it on the CPU)."""
    if device.type == "cpu" or nbh is None:
        return nbh
    return nbh.to(device=device)


def run_stage(ctx: RunContext, c: PointCloud, init_rgb: torch.Tensor, h: float, field_h: float, steps: int,
              surface: Optional[Any], centre: torch.Tensor, scale: torch.Tensor, desc: str, last: bool = True
              ) -> StageResult:
    """Optimise the colours (and offsets) of ``c`` (normalised, on the CPU), starting from ``init_rgb``.

    Args:
        ctx: what the run's stages share.
        c: the stage's points; their own colours are what the content term keeps.
        init_rgb: ``(N, 3)`` colours to start from (carried from the stage before).
        h: the stage's point spacing (one kernel unit).
        field_h: the colour field's level-0 spacing.
        steps: optimiser steps at most.
        surface: a mesh content's samples (mesh offsets), else ``None``.
        centre, scale: the content's normalisation (mesh offsets work in the mesh's frame).
        desc: the progress bar's label.
        last: the run's last stage (the final loss terms are evaluated).

    Raises:
        InputError: the style has too few points at this spacing; ``surface`` does not match ``c``.
    """
    net, cfg, dtype, dev, layers = ctx.net, ctx.cfg, ctx.dtype, ctx.device, ctx.layers
    t_setup = time.perf_counter()
    regularity = sampling_regularity(c.xyz)
    step = h  # the level-0 kernel step on both clouds
    if net.reads_style_grid and ctx.flat:  # an image, kept on its pixel grid
        style, step = prepare_image_style(ctx.style, h, cfg.style_scale, cfg.max_style_points)
        style = style.to(dtype=dtype)
    else:
        style = prepare_style(ctx.style, h, cfg.style_scale, cfg.max_style_points, cfg.seed,
                              regularity).to(dtype=dtype)
    if len(style) < net.k:
        raise InputError(f"style has {len(style)} point(s) after resampling to the content's spacing; "
                         f"increase style_scale or use a larger style")
    content_nbh = _to(net.prepare(c, spacing=step, direction=cfg.direction), dev)
    style_nbh = _to(net.prepare(style, spacing=step), dev)  # a flat style's frames: its own image axes
    content_d, style_d = (c, style) if dev.type == "cpu" else (c.to(device=dev), style.to(device=dev))
    with torch.no_grad():
        style_features = net(style_d.xyz, style_d.normals, style_d.rgb, style_nbh)
        content_features = net(content_d.xyz, content_d.normals, content_d.rgb, content_nbh)

    objective = Objective(cfg, layers, ctx.style_loss, ctx.content_layer, style_features, content_features,
                          style_d.rgb, len(content_d), dev)
    cache = net.precompute(content_d.xyz, content_nbh) if not cfg.offsets else {}
    nbr = None
    if cfg.smooth_weight > 0 or cfg.offsets:
        x_np = c.xyz.double().numpy()
        nbr = torch.from_numpy(geometry.knn(x_np, x_np, 8, exclude_self=True)[1]).to(dev)

    field_ = ColourField(c.xyz, init_rgb.to(dtype=dtype, device=dev), field_h, cfg.colour_levels)  # on rgb's device
    offsets = offsets_for(cfg, c, content_d.xyz, surface, centre, scale, h, dtype, dev)
    params = list(field_.parameters()) + (offsets.params() if offsets is not None else [])
    xyz0 = content_d.xyz

    def terms() -> dict[str, torch.Tensor]:
        rgb = field_()
        xyz = xyz0 if offsets is None else offsets.positions(xyz0)
        feats = net(xyz, content_d.normals, rgb, content_nbh, **cache)
        if offsets is None:
            return objective(rgb, feats, nbr=nbr)
        return objective(rgb, feats, nbr=nbr, xyz=xyz, rest=xyz0, spacing=h, fold=offsets.fold_term)

    def refresh(step_: int) -> bool:
        # new random slices every resample_every steps (L-BFGS): the sliced Wasserstein
        # estimate stays unbiased over the run; the optimiser restarts on the new objective
        if not (cfg.optimizer == "lbfgs" and "swd" in ctx.style_loss and cfg.resample_every
                and step_ % cfg.resample_every == 0):
            return False
        objective.redraw()
        return True

    schedule = None
    if cfg.optimizer == "adam":  # cosine decay to a tenth: the stochastic slices then settle
        schedule = lambda i: 0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(i, steps) / steps))  # noqa: E731

    setup_seconds = time.perf_counter() - t_setup
    run = minimise(params, terms, steps=steps, optimizer=cfg.optimizer, lr=cfg.lr, lbfgs_iter=cfg.lbfgs_iter,
                   tol=cfg.tol, patience=cfg.patience, schedule=schedule, refresh=refresh, progress=cfg.progress,
                   desc=desc)
    with torch.no_grad():  # the loss terms at the end: of the last stage only (a forward pass each)
        final = {k: float(v) for k, v in terms().items()} if last else {}
        rgb = field_().detach().cpu()
    return StageResult(run=run, rgb=rgb, final=final, setup_seconds=setup_seconds, step=step,
                       style_points=len(style), regularity=regularity, n_free=field_.n_free, offsets=offsets)
