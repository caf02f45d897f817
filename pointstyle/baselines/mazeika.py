"""Mazeika & Whitehead (2018), "Towards 3D Neural Style Transfer".

Gatys-style transfer moved to point clouds: a vanilla PointNet (per-point
MLP, global max; here ``pointstyle.networks`` ``"pointnet-mw"`` with seeded
random weights, since no trained weights ship), features read at **one layer
at a time**, and a loss between the features of the cloud being optimised and
those of the style cloud, plus a content loss against the content at the same
layer. The optimised variable is the **point positions** (optionally the
colours too, or only them), started from the content cloud or from a fixed
random noise cloud in the content's bounding box. Their mix-in experiment
transfers between two shapes with the style weight swept over powers of two
(``2^-4 .. 2^15``); see ``examples/mixin.py``.

The four losses of the paper, between result features ``F`` ``(N, C)`` and
style features ``S`` ``(N, C)`` at the chosen layer, all from
:mod:`pointstyle.losses`:

- ``"squared"``: squared feature differences of corresponding points,
  ``content_loss(F, S) = mean((F - S)^2)``. The paper writes the squared *sum*;
  the mean differs by the constant ``1 / (N C)`` and keeps the content and the
  style terms on one scale for any ``N`` (so a swept weight means the same thing
  on any cloud).
- ``"gram"``: ``gram_loss(F, S) = mean((F^T F / N - S^T S / N)^2)``.
- ``"chamfer"``: ``chamfer_distance(F, S)`` between the two feature *sets*
  (Euclidean; mean of each direction, summed: the paper's sum over points
  divided by ``N``).
- ``"hausdorff"``: ``hausdorff_distance(F, S)`` (Euclidean).

Content loss (every mode): ``content_loss(F, F_content) = mean((F - F_c)^2)``
at the same layer, point ``i`` of the result against point ``i`` of the
original content.

Details this module fixes (the paper leaves them open or its setting differs):

- Both clouds are normalised to unit bounding-box diagonal
  (:func:`pointstyle.ops.geometry.normalise`), as :func:`pointstyle.stylize` does;
  the result is returned in the content's original coordinates.
- Their PointNet took a fixed number of points, so the style is resampled to
  the content's ``N`` points (a seeded random subset; with replacement where the
  style is smaller). ``"squared"`` pairs result point ``i`` with resampled style
  point ``i``.
- The network reads xyz, normal and rgb (9 channels). While positions move, the
  normal input of point ``i`` stays the content's normal ``i`` (also from a noise
  start); the returned cloud gets normals re-estimated from its new positions
  (oriented to agree with those inputs).
- Colours, when optimised, are ``sigmoid`` of free logits (kept in ``[0, 1]``
  without clipping, which L-BFGS's line search needs).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any, Optional

import numpy as np
import torch

from .._version import __version__
from ..cloud import PointCloud
from ..config import StyleResult
from ..errors import ConfigError, InputError, InputTypeError
from ..ops import geometry
from ..optim import minimise

__all__ = ["MazeikaConfig", "mazeika_transfer", "mazeika_style_loss", "layer_features", "LOSSES", "INITS", "OPTIMISE"]

#: style losses of the paper
LOSSES = ("gram", "squared", "chamfer", "hausdorff")
#: starts of the optimised positions
INITS = ("content", "noise")
#: what is optimised
OPTIMISE = ("xyz", "rgb", "both")
_OPTIMIZERS = ("adam", "lbfgs")
_NETWORK = "pointnet-mw"


@dataclass
class MazeikaConfig:
    """Settings of one :func:`mazeika_transfer` run (``result.config``)."""

    layer: str = "conv3"
    """The one tap of ``pointnet-mw`` whose features are compared (``conv1`` .. ``conv5`` or ``global``)."""
    loss: str = "gram"
    """Style loss: ``"gram"``, ``"squared"``, ``"chamfer"`` or ``"hausdorff"``."""
    style_weight: float = 1.0
    """Weight of the style term (the paper sweeps powers of two)."""
    content_weight: float = 1.0
    """Weight of the content term (feature MSE to the content at ``layer``)."""
    init: str = "content"
    """Start of the positions: the content cloud, or uniform noise in its bounding box."""
    optimise: str = "xyz"
    """What moves: ``"xyz"`` (positions; the paper), ``"rgb"`` (colours only) or ``"both"``."""
    steps: int = 200
    """Optimiser steps (one Adam step, or one L-BFGS iteration, each)."""
    lr: float = 0.01
    """Learning rate (the resolved value: 0.01 for Adam, 1.0 for L-BFGS unless given)."""
    optimizer: str = "adam"
    """``"adam"`` or ``"lbfgs"`` (strong-Wolfe line search)."""
    seed: int = 0
    """Seed of the noise start and of the style resampling."""
    network_seed: int = 0
    """Seed of the network's random initialisation."""
    progress: bool = False
    """Show a tqdm progress bar."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def mazeika_style_loss(loss: str, features: torch.Tensor, style_features: torch.Tensor) -> torch.Tensor:
    """One of the paper's style losses between two feature sets.

    Args:
        loss: ``"gram"``, ``"squared"``, ``"chamfer"`` or ``"hausdorff"``.
        features: ``(N, C)`` features of the cloud being optimised.
        style_features: ``(M, C)`` features of the style (``M == N`` for ``"squared"``).

    Returns:
        A scalar tensor (see the module docstring for the formulas).
    """
    from .. import losses as L

    if loss == "gram":
        return L.gram_loss(features, style_features)
    if loss == "squared":
        if features.shape != style_features.shape:
            raise ConfigError(f"style_features must have shape {tuple(features.shape)} for loss='squared' "
                             f"(corresponding points), got {tuple(style_features.shape)}")
        return L.content_loss(features, style_features)
    if loss == "chamfer":
        return L.chamfer_distance(features, style_features)
    if loss == "hausdorff":
        return L.hausdorff_distance(features, style_features)
    raise ConfigError(f"loss must be one of {LOSSES}, got {loss!r}")


def _check_number(name: str, value: float, *, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {type(value).__name__}") from None
    ok = math.isfinite(v) and (v > 0 if positive else v >= 0)
    if not ok:
        raise ConfigError(f"{name} must be a {'positive' if positive else 'non-negative'} finite number, got {value}")
    return v


def _resample(cloud: PointCloud, n: int, seed: int) -> PointCloud:
    """``n`` points of ``cloud``: a seeded random subset, with extra draws (with replacement) if it is smaller."""
    g = torch.Generator().manual_seed(int(seed) + 1)
    m = len(cloud)
    if m >= n:
        idx = torch.randperm(m, generator=g)[:n]
    else:
        idx = torch.cat([torch.randperm(m, generator=g), torch.randint(m, (n - m,), generator=g)])
    return cloud.take(idx)


def layer_features(net: torch.nn.Module, xyz: torch.Tensor, normals: torch.Tensor, rgb: torch.Tensor,
                   layer: str) -> torch.Tensor:
    """Features of ``pointnet-mw`` at one tap, computing no deeper layer than needed.

    Equal to ``net(xyz, normals, rgb)[layer]`` (a test checks it); for ``conv1`` ..
    ``conv4`` the deeper layers and the max pool are skipped, so a baseline run
    does not pay for layers it does not read.
    """
    from ..networks import PointNetMW

    if isinstance(net, PointNetMW) and layer != "global":
        f = torch.cat([xyz, normals, (rgb - 0.5) * 2.0], dim=1)
        for name, lin in zip(net.taps, net.layers):
            f = torch.relu(lin(f))
            if name == layer:
                return f
    return net(xyz, normals, rgb)[layer]


def _logit(rgb: torch.Tensor) -> torch.Tensor:
    p = rgb.clamp(1e-3, 1 - 1e-3)
    return torch.log(p) - torch.log1p(-p)


def mazeika_transfer(
    content: PointCloud,
    style: PointCloud,
    *,
    layer: str = "conv3",
    loss: str = "gram",
    style_weight: float = 1.0,
    content_weight: float = 1.0,
    init: str = "content",
    optimise: str = "xyz",
    steps: int = 200,
    lr: Optional[float] = None,
    optimizer: str = "adam",
    seed: int = 0,
    network_seed: int = 0,
    progress: bool = False,
) -> "StyleResult":
    """Mazeika & Whitehead style transfer from ``style`` to ``content``.

    Args:
        content: ``N`` points; its features at ``layer`` are the content target.
        style: ``M`` points (another shape, with colours).
        layer: the one tap of ``pointnet-mw``: ``"conv1"`` .. ``"conv5"`` ``(N, C)``
            or ``"global"`` ``(1, 1024)``.
        loss: ``"gram"``, ``"squared"``, ``"chamfer"`` or ``"hausdorff"``.
        style_weight: weight of the style term.
        content_weight: weight of the content term.
        init: ``"content"`` (start at the content) or ``"noise"`` (uniform noise
            in the content's bounding box, fixed by ``seed``; positions only: needs
            ``optimise`` ``"xyz"`` or ``"both"``).
        optimise: ``"xyz"``, ``"rgb"`` or ``"both"``.
        steps: optimiser steps, at least 1.
        lr: learning rate (default 0.01 for Adam, 1.0 for L-BFGS). Positions are
            in units of the content's bounding-box diagonal; colours are logits.
        optimizer: ``"adam"`` or ``"lbfgs"``.
        seed: seed of the noise start and the style resampling.
        network_seed: seed of the network's random initialisation.
        progress: show a progress bar.

    Returns:
        A :class:`pointstyle.StyleResult`: ``cloud`` in the content's
        original coordinates (``N`` points); ``history`` the total loss before
        the first step and after each step; ``losses`` the final weighted terms
        ``{"content", "style"}``; ``config`` the :class:`MazeikaConfig` it ran
        with; ``stop_reason`` ``"steps"``, ``"plateau"`` (L-BFGS found no
        decrease twice), ``"interrupted"`` or ``"non-finite"`` (the last finite
        state is returned).

    Raises:
        InputTypeError: ``content`` or ``style`` is not a :class:`PointCloud`.
        ConfigError: an unknown ``layer``, ``loss``, ``init``, ``optimise`` or
            ``optimizer``, or a bad number; each message names the argument.
    """
    from .. import losses as L
    from .. import networks

    t_setup = time.perf_counter()
    for name, value in (("content", content), ("style", style)):
        if not isinstance(value, PointCloud):
            raise InputTypeError(f"{name} must be a PointCloud, got {type(value).__name__}")
    if loss not in LOSSES:
        raise ConfigError(f"loss must be one of {LOSSES}, got {loss!r}")
    if init not in INITS:
        raise ConfigError(f"init must be one of {INITS}, got {init!r}")
    if optimise not in OPTIMISE:
        raise ConfigError(f"optimise must be one of {OPTIMISE}, got {optimise!r}")
    if optimizer not in _OPTIMIZERS:
        raise ConfigError(f"optimizer must be one of {_OPTIMIZERS}, got {optimizer!r}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ConfigError(f"steps must be a positive integer, got {steps!r}")
    if init == "noise" and optimise == "rgb":
        raise ConfigError("init='noise' starts the positions from noise, so optimise must be 'xyz' or 'both', "
                         "got optimise='rgb'")
    style_weight = _check_number("style_weight", style_weight)
    content_weight = _check_number("content_weight", content_weight)
    lr = (0.01 if optimizer == "adam" else 1.0) if lr is None else _check_number("lr", lr, positive=True)
    net = networks.load(_NETWORK, weights="random", seed=network_seed)
    if layer not in net.taps:
        raise ConfigError(f"layer must be one of {list(net.taps)}, got {layer!r}")
    if len(content) < 3:
        raise InputError(f"content must have at least 3 points, got {len(content)}")
    if len(style) < 1:
        raise InputError("style is empty")

    dtype = content.xyz.dtype
    device = content.xyz.device
    net = net.to(dtype=dtype, device=device)
    cfg = MazeikaConfig(layer=layer, loss=loss, style_weight=style_weight, content_weight=content_weight,
                        init=init, optimise=optimise, steps=int(steps), lr=lr, optimizer=optimizer, seed=seed,
                        network_seed=network_seed, progress=progress)

    xyz_c, centre, scale = geometry.normalise(content.xyz)
    n = len(content)
    s_full = style.to(dtype=dtype, device=device)
    s_full = PointCloud(geometry.normalise(s_full.xyz)[0], s_full.normals, s_full.rgb)
    s = _resample(s_full, n, seed)

    with torch.no_grad():
        f_style = layer_features(net, s.xyz, s.normals, s.rgb, layer)
        f_content = layer_features(net, xyz_c, content.normals, content.rgb, layer)

    if init == "noise":
        g = torch.Generator().manual_seed(int(seed))
        lo, hi = xyz_c.min(0).values, xyz_c.max(0).values
        u = torch.rand(n, 3, generator=g, dtype=torch.float64).to(dtype=dtype, device=device)
        xyz0 = lo + u * (hi - lo)
    else:
        xyz0 = xyz_c.clone()
    move_xyz = optimise in ("xyz", "both")
    move_rgb = optimise in ("rgb", "both")
    xyz_var = xyz0.clone().requires_grad_(move_xyz)
    logits = _logit(content.rgb).requires_grad_(True) if move_rgb else None
    params = ([xyz_var] if move_xyz else []) + ([logits] if logits is not None else [])

    def current_rgb() -> torch.Tensor:
        return torch.sigmoid(logits) if logits is not None else content.rgb

    def terms() -> dict[str, torch.Tensor]:
        f = layer_features(net, xyz_var, content.normals, current_rgb(), layer)
        return {"content": content_weight * L.content_loss(f, f_content),
                "style": style_weight * mazeika_style_loss(loss, f, f_style)}

    setup_seconds = time.perf_counter() - t_setup
    run = minimise(params, terms, steps=cfg.steps, optimizer=optimizer, lr=lr, progress=progress, desc="mazeika")
    history, stop_reason, seconds, step_seconds = run.history, run.stop_reason, run.seconds, run.step_seconds

    with torch.no_grad():
        final = {k: float(v) for k, v in terms().items()}
        f_final = layer_features(net, xyz_var, content.normals, current_rgb(), layer)
        raw = {"content": float(L.content_loss(f_final, f_content)),
               "style": float(mazeika_style_loss(loss, f_final, f_style))}
        rgb = current_rgb().detach().clone() if move_rgb else content.rgb
        if move_xyz:
            xyz_out = xyz_var.detach() * scale + centre
            nrm = torch.from_numpy(geometry.estimate_normals(xyz_out.detach().cpu().double().numpy()))
            nrm = nrm.to(dtype=dtype, device=device)
            flip = (nrm * content.normals).sum(1) < 0
            nrm[flip] = -nrm[flip]
        else:
            xyz_out, nrm = content.xyz, content.normals
    result = PointCloud(xyz_out.detach(), nrm.detach(), rgb.detach())

    info = {
        "method": "mazeika-whitehead-2018",
        "content_points": n,
        "style_points": len(style),
        "style_points_used": len(s),
        "network": _NETWORK,
        "network_init": net.init,
        "network_config": getattr(net, "config", {}),
        "layer": layer,
        "layer_shape": list(f_content.shape),
        "loss": loss,
        "raw_losses": raw,
        "step_seconds_median": float(np.median(step_seconds)) if step_seconds else None,
        "pointstyle": __version__,
        "torch": torch.__version__,
    }
    return StyleResult(result, history, cfg, seconds, setup_seconds, stop_reason, final, info, method="mazeika")
