"""pointstyle's own method: give a content cloud the look of a style.

:func:`transfer` optimises the content's colours (a multi-resolution colour
field, kept in [0, 1] by a penalty) and, with ``offsets=True``, per-point
offsets, so that the distributions of a point network's features at selected
taps (by default the library's trained ``local`` network; sliced Wasserstein,
Gram or nearest-neighbour losses) match the style's, optionally keeping the
content's own features at one tap.

Both clouds are first brought to a common scale (:mod:`pointstyle.prepare`):
each to unit bounding-box diagonal, the style then multiplied by
``style_scale`` and resampled to the content's point spacing, so one kernel unit
means the same length on both. Neighbourhoods and kernel weights depend on
positions only and are computed once when only colours move. The loop is
:func:`pointstyle.optim.minimise`.

A dense content is not optimised point by point: :mod:`pointstyle.pyramid`
plans a working sample of about one point per style pixel and coarse-to-fine
stages over it; each stage (:func:`_run_stage`) prepares its own geometry and
style, and its colours are carried over the surface to the next stage and, at
the end, to every content point.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
import torch

from .ops import determinism, geometry
from ._version import __version__
from .cloud import PointCloud
from .colour_field import ColourField
from .config import LOSSES, StyleConfig, StyleResult
from .ops.determinism import det_mean, gather_rows
from .errors import ConfigError, InputError
from .optim import minimise
from .grid import is_flat
from .prepare import normalise_cloud, prepare_image_style, prepare_style, sampling_regularity

__all__ = ["transfer", "style_term", "bounded_offsets"]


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
        from .losses import chamfer_distance, hausdorff_distance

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
        from .losses import content_loss

        return content_loss(features, self.target)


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
    """
    from .losses import GramLoss, NNFMLoss, SlicedWassersteinLoss, SlicedWassersteinToSize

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
        return _Normalised(NNFMLoss(style_features), 1.0)
    if kind == "gram+swd":
        return _Sum(style_term("gram", style_features, cfg, round_, n), style_term("swd", style_features, cfg, round_, n))
    if kind in ("chamfer", "hausdorff"):  # distances: divided by a length, the rms feature-row norm
        return _Normalised(_SetDistance(style_features, kind), _rms_row_norm(style_features))
    if kind == "sum":
        rows = len(style_features) if n is None else n
        return _Normalised(_Corresponding(style_features, rows, cfg.seed), float(det_mean(style_features ** 2)))
    raise ConfigError(f"style_loss must be one of {LOSSES}, got {kind!r}")


def bounded_offsets(raw: torch.Tensor, limit: float) -> torch.Tensor:
    """Offsets whose length is ``limit * tanh(|raw| / limit)`` < ``limit``, along ``raw``
    (smooth at 0: ``|raw|`` is computed with a tiny floor)."""
    length = torch.sqrt((raw ** 2).sum(-1, keepdim=True) + (1e-6 * limit) ** 2)
    return raw * (limit * torch.tanh(length / limit) / length)


def _neighbour_mean_sq(values: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
    return det_mean(((values[:, None, :] - gather_rows(values, nbr)) ** 2).sum(-1))


def _laplacian_sq(values: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
    """Mean squared kNN graph Laplacian: each row minus its neighbours' mean (the offsets' regulariser)."""
    return det_mean(((values - gather_rows(values, nbr).mean(1)) ** 2).sum(-1))


def _sparse(matrix: Any, dtype: torch.dtype) -> torch.Tensor:
    coo = matrix.tocoo()
    index = torch.from_numpy(np.stack([coo.row, coo.col]).astype(np.int64))
    return torch.sparse_coo_tensor(index, torch.from_numpy(coo.data).to(dtype), coo.shape,
                                   check_invariants=False).coalesce()


class _MeshOffsets:
    """Offsets of a mesh content: one height per vertex along its libigl vertex normal (bounded by
    ``limit`` through a tanh), that normal displacement smoothed over the vertices within a few
    sample spacings, samples moved barycentrically with their face's vertices.

    Why this shape (issue 14; ``benchmarks/results/mesh.md``): the first version regularised the
    heights with the cotangent-Laplacian energy ``sum(m * |S d / h|^2)``
    (:func:`pointstyle.mesh.smoothness_operator`). In units of the sample spacing ``h`` that energy
    is ``~16 (l / h)^4`` times the cloud's kNN term for the same smooth field (``l``: the mean
    edge; 270-400x on pyvista's nut), and on a mesh with slivers and tiny faces (pyvista's ant:
    face areas over six decades, 10 % of faces of quality < 0.04, cotangent weights to 280)
    its ``M^-1 L`` reaches 1e5: the heights' curvature was ~1e4 times the style's, and the joint
    L-BFGS stalled, colours included. Measured there, the regulariser is now:

    - the cloud's own term on the *samples'* displacement (``_laplacian_sq``, same weight and
      units as for a cloud with free offsets, which converges);
    - the normal displacement smoothed with a Gaussian of radius ``smooth_radius`` sample spacings
      (:attr:`K`, row-normalised, so a length stays < ``limit``): on the ant even a uniform
      inflation along the raw vertex normals by 0.002 of the diagonal flips 12 faces, the
      smoothed one none up to 0.01; detail finer than the samples is invisible to the style
      anyway;
    - a fold barrier (:meth:`fold`): zero unless a face's normal shrinks below ``tau`` of its
      rest length along its rest direction; near-degenerate faces would flip under any sizable
      non-linear displacement.
    """

    smooth_radius = 4.0  # in sample spacings
    fold_weight = 100.0
    # heights are 0.3 x the variable: the colour / height balance of the joint L-BFGS. On the ant,
    # 30 steps: 0.1 -> loss 0.275, max height 0.0063 of the diagonal; 0.2 -> 0.296, 0.0086; 0.3 -> 0.346,
    # 0.0122; 1 -> 4.38 (colours slowed); colours only 0.237. Per-vertex gains by sample count were worse.
    gain = 0.3

    def __init__(self, surface: Any, centre: torch.Tensor, scale: torch.Tensor, h: float, dtype: torch.dtype
                 ) -> None:
        import scipy.sparse as sp
        from scipy.spatial import cKDTree

        from . import mesh as mesh_

        v = (surface.mesh.vertices - centre.numpy()) / float(scale)  # the normalised frame of the run
        f = np.ascontiguousarray(surface.mesh.faces, dtype=np.int64)
        self.normals = torch.from_numpy(mesh_.vertex_normals(v, f)).to(dtype)
        self.bary = _sparse(surface.matrix(), dtype)
        r = self.smooth_radius * h
        tree = cKDTree(v)
        near = tree.sparse_distance_matrix(tree, 2.0 * r, output_type="coo_matrix")  # no zero distances
        W = sp.coo_matrix((np.exp(-(near.data / r) ** 2), (near.row, near.col)), shape=(len(v), len(v))).tocsr()
        W = W + sp.identity(len(v), format="csr")
        self.K = _sparse(sp.diags(1.0 / np.asarray(W.sum(1)).ravel()) @ W, dtype)
        self.v = torch.from_numpy(np.ascontiguousarray(v)).to(dtype)
        self.faces = torch.from_numpy(f)
        c0 = self._cross(self.v)
        self.rest = c0 / (c0 ** 2).sum(-1, keepdim=True).clamp_min(1e-300)  # c0 / |c0|^2
        self.raw = torch.zeros(len(v), 1, dtype=dtype, requires_grad=True)

    def _cross(self, v: torch.Tensor) -> torch.Tensor:
        a, b, c = v[self.faces[:, 0]], v[self.faces[:, 1]], v[self.faces[:, 2]]
        return torch.cross(b - a, c - a, dim=-1)

    def vertex_displacement(self, limit: float) -> torch.Tensor:
        heights = limit * torch.tanh(self.raw * self.gain / limit)
        return torch.sparse.mm(self.K, heights * self.normals)

    def sample_displacement(self, d: torch.Tensor) -> torch.Tensor:
        return torch.sparse.mm(self.bary, d)

    def fold(self, d: torch.Tensor, tau: float = 0.5) -> torch.Tensor:
        """Mean over faces of ``relu(tau - c1 . c0 / |c0|^2)^2 / tau^2`` (``c``: the cross product of
        two edges at rest and displaced): 0 until a face shrinks or turns to ``tau``."""
        s = (self._cross(self.v + d) * self.rest).sum(-1)
        return det_mean(torch.relu(tau - s) ** 2) / tau ** 2


_WARNED_CNR = False


def _warn_no_strict_cnr() -> None:
    global _WARNED_CNR
    if not _WARNED_CNR:
        _WARNED_CNR = True
        warnings.warn("MKL's strict reproducibility mode could not be turned on (torch computed before pointstyle "
                      "was imported, or MKL_CBWR is set to a non-strict mode), so deterministic runs use one "
                      "thread. Import pointstyle before running torch code, or set MKL_CBWR=AUTO,STRICT, or pass "
                      "deterministic=False", RuntimeWarning, stacklevel=3)


def transfer(content: PointCloud, style: PointCloud, cfg: StyleConfig, surface: Optional[Any] = None
             ) -> StyleResult:
    """Run pointstyle's optimiser (see the module docstring); ``stylize(method="pointstyle")``.

    Args:
        content: the cloud to stylise.
        style: the style as a cloud (an image already read as a flat cloud).
        cfg: the settings.
        surface: for a mesh content, the :class:`~pointstyle.mesh.MeshSamples` that ``content``
            is (``surface.cloud``). With ``offsets=True`` the mesh's *vertices* then move, each
            along its (smoothed) normal, the samples with them, regularised as a cloud's samples
            are, with a fold barrier (see ``_MeshOffsets``); ``result.vertex_offsets`` is their
            ``(V, 3)`` displacement. Without a
            surface the offsets are free 3-D vectors per point, regularised on the kNN graph.

    Returns:
        A :class:`StyleResult` with every content point, in order. When only colours move,
        ``result.cloud.xyz`` *is* the content's positions, bit for bit.

    Raises:
        InputError: too few points, a style with too few points at this scale.
        ConfigError: a layer or content layer that is not a tap of the network.
    """
    from . import networks

    if cfg.network is None:  # the default: vgg19 for an image style, local for a cloud style
        cfg = cfg.replace(network=cfg.resolved_network(image_style=is_flat(style)))
    threads = torch.get_num_threads()
    run_threads = cfg.threads or threads
    if cfg.deterministic and run_threads > 1 and not (networks.thread_deterministic(cfg.network)
                                                       and determinism.blas_thread_deterministic()):
        # a network whose backward reduces in thread-dependent order (none of the built-in ones), or
        # MKL without strict CNR (torch computed before pointstyle was imported): one thread, so the
        # same seed gives the same bytes at any thread count
        if not determinism.blas_thread_deterministic():
            _warn_no_strict_cnr()
        run_threads = 1
    if run_threads == threads:
        return _transfer(content, style, cfg, surface)
    torch.set_num_threads(run_threads)
    try:
        return _transfer(content, style, cfg, surface)
    finally:
        torch.set_num_threads(threads)


def _carry(src: PointCloud, rgb: torch.Tensor, dst: PointCloud, k: int = 8) -> torch.Tensor:
    """Colours of ``src`` carried over the surface to ``dst``'s points (CPU tensors), from ``k`` samples."""
    out = geometry.surface_interpolate(src.xyz.double().numpy(), src.normals.double().numpy(),
                                       rgb.detach().double().numpy(), dst.xyz.double().numpy(),
                                       dst.normals.double().numpy(), k=k)
    return torch.from_numpy(out).to(rgb.dtype)


def _transfer(content: PointCloud, style: PointCloud, cfg: StyleConfig, surface: Optional[Any] = None
              ) -> StyleResult:
    from . import networks
    from .pyramid import detail_spacing, plan_stages

    dtype = torch.float64 if cfg.dtype == "float64" else torch.float32
    device = cfg.resolved_device()
    t_setup = time.perf_counter()
    # geometry is prepared on the CPU whatever device the inputs are on (the result comes back there)
    content, style = (x.to(device="cpu") if x.xyz.device.type != "cpu" else x for x in (content, style))
    torch.manual_seed(cfg.seed)
    net = networks.load(cfg.network, weights=cfg.resolved_weights(), seed=cfg.network_seed,
                        weights_dir=cfg.weights_dir, **(cfg.network_options or {})).to(dtype=dtype, device=device)
    least = max(net.k, 3)
    for name, cloud in (("content", content), ("style", style)):
        if len(cloud) < least:
            raise InputError(f"{name} has {len(cloud)} point(s); the {cfg.network!r} network needs at least {least}")
    if cfg.offsets and not net.moves_positions:
        raise ConfigError(f"offsets=True needs a network whose features answer to positions; {cfg.network!r} "
                          "reads colours only")
    layers = net.style_layers(cfg.layers)
    style_loss = cfg.resolved_style_loss()
    content_layer = cfg.content_layer or net.per_point_taps()[-1]
    if content_layer not in net.taps:
        raise ConfigError(f"content_layer: {content_layer!r} is not a tap of {cfg.network!r}; taps are "
                          f"{list(net.taps)}")

    c, centre, scale = normalise_cloud(content, dtype)  # on the CPU: geometry is prepared there
    x_np = c.xyz.double().numpy()
    h = geometry.point_spacing(x_np)
    flat = is_flat(style)
    detail = detail_spacing(style, cfg.style_scale, flat) if cfg.detail_sample and not cfg.offsets else None
    if cfg.offsets:  # positions move: every point, one stage
        stages, working, _ = plan_stages(x_np, h, None, cfg.steps, (1,), (1.0,))
    else:
        stages, working, _ = plan_stages(x_np, h, detail, cfg.steps, cfg.pyramid, cfg.pyramid_steps)
    plan_seconds = time.perf_counter() - t_setup

    ctx = _Context(net, style, cfg, dtype, device, layers, style_loss, content_layer, flat)
    history: list[float] = []
    stage_info: list[dict[str, Any]] = []
    setup_seconds, seconds = plan_seconds, 0.0
    out: Optional[_StageOut] = None
    prev: Optional[PointCloud] = None
    resets = evaluations = 0
    for i, st in enumerate(stages):
        t0 = time.perf_counter()
        sub = c if len(st.index) == len(c) else c.take(st.index)
        rgb = sub.rgb if prev is None else _carry(prev, out.rgb, sub)
        last = i == len(stages) - 1
        out = _run_stage(ctx, sub, rgb, st.spacing, st.field_spacing, st.steps, surface if last else None, centre,
                         scale, desc="stylize" if len(stages) == 1 else f"stylize {i + 1}/{len(stages)}", last=last)
        history.extend(out.run.history if not history else out.run.history[1:])
        setup_seconds += time.perf_counter() - t0 - out.run.seconds  # its preparation and the carry
        seconds += out.run.seconds
        resets += out.run.resets
        evaluations += out.run.evaluations
        stage_info.append({"points": len(sub), "spacing": st.spacing, "steps": st.steps,
                           "steps_run": len(out.run.history) - 1, "evaluations": out.run.evaluations,
                           "stop_reason": out.run.stop_reason,
                           "setup_seconds": out.setup_seconds, "seconds": out.run.seconds,
                           "kernel_step": out.step, "style_points": out.style_points})
        prev = sub
        if out.run.stop_reason == "interrupted":
            break
    run = out.run
    t_end = time.perf_counter()
    # the result's dtype: the wider of the content's and the run's, so positions that did not
    # move come back bit for bit
    out_dtype = torch.float64 if torch.float64 in (dtype, content.xyz.dtype) else content.xyz.dtype
    vertex_offsets = None
    with torch.no_grad():
        rgb = out.rgb.clamp(0, 1)
        if len(prev) < len(c):  # carried from the working sample (or a stage cut short) to every point
            # from the 4 nearest: the result keeps the sample's edges (8 blurred them by about a pixel:
            # pattern 0.032 against 0.027 on the demo at 100k points, texture and structure alike)
            rgb = _carry(prev, rgb, c, k=4).clamp(0, 1)
        rgb = rgb.to(out_dtype)
        if out.mesh_offsets is not None:  # the samples follow the displaced mesh; normals: its face normals
            from .mesh import _face_normals

            vertex_offsets = (out.mesh_offsets.vertex_displacement(cfg.offset_limit).double().cpu() * scale).numpy()
            moved_v = surface.mesh.vertices + vertex_offsets
            xyz = (content.xyz.double() + torch.from_numpy(surface.matrix() @ vertex_offsets)).to(out_dtype)
            normals = torch.from_numpy(_face_normals(moved_v, surface.mesh.faces)[surface.face]).to(out_dtype)
        elif out.raw_offsets is None:
            xyz, normals = content.xyz.to(out_dtype), content.normals.to(out_dtype)
        else:  # in float64: large coordinates keep their precision
            moved = bounded_offsets(out.raw_offsets, cfg.offset_limit).double().cpu() * scale
            xyz = (content.xyz.double() + moved).to(out_dtype)
            normals = torch.from_numpy(geometry.estimate_normals(xyz.double().numpy())).to(out_dtype)
            flip = (normals * content.normals.to(out_dtype)).sum(1) < 0
            normals[flip] = -normals[flip]
    setup_seconds += time.perf_counter() - t_end
    result_cloud = PointCloud(xyz.detach(), normals.detach(), rgb.detach())
    if run.stop_reason == "non-finite" and len(history) <= 1:
        warnings.warn("the loss was not finite at the first step; the content is returned unchanged", stacklevel=3)
    info: dict[str, Any] = {
        "content_points": len(c),
        "working_points": len(working),
        "detail_spacing": detail,
        "style_points": out.style_points,
        "spacing": h,
        "kernel_step": out.step,
        "stages": stage_info,
        "content_regularity": out.regularity,
        "network": cfg.network,
        "network_init": net.init,
        "network_config": net.config,
        "weights_sha256": net.weights_sha256,
        "layers": layers,
        "style_loss": style_loss,
        "layer_weights": cfg.tap_weights(layers),
        "content_layer": content_layer,
        "optimizer_resets": resets,
        "evaluations": evaluations,
        "step_seconds_median": float(np.median(run.step_seconds)) if run.step_seconds else None,
        "free_colour_variables": out.n_free,
        "device": str(device),
        "threads": torch.get_num_threads(),
        "pointstyle": __version__,
        "torch": torch.__version__,
    }
    return StyleResult(result_cloud, history, cfg, seconds, setup_seconds, run.stop_reason, out.final, info,
                       method="pointstyle", vertex_offsets=vertex_offsets)


class _Context:
    """What every stage of one run shares."""

    def __init__(self, net: Any, style: PointCloud, cfg: StyleConfig, dtype: torch.dtype, device: torch.device,
                 layers: list[str], style_loss: str, content_layer: str, flat: bool) -> None:
        self.net, self.style, self.cfg, self.dtype, self.device = net, style, cfg, dtype, device
        self.layers, self.style_loss, self.content_layer, self.flat = layers, style_loss, content_layer, flat


@dataclass
class _StageOut:
    """What one stage hands back: its run, final colours (CPU), losses and what it was run on."""

    run: Any
    rgb: torch.Tensor
    final: dict
    setup_seconds: float
    step: float
    style_points: int
    regularity: float
    n_free: int
    raw_offsets: Optional[torch.Tensor]
    mesh_offsets: Optional[Any]


def _run_stage(ctx: _Context, c: PointCloud, init_rgb: torch.Tensor, h: float, field_h: float, steps: int,
               surface: Optional[Any], centre: torch.Tensor, scale: torch.Tensor, desc: str, last: bool = True
               ) -> _StageOut:
    """Optimise the colours (and offsets) of ``c`` (normalised, on the CPU), starting from
    ``init_rgb``; its own colours are the content the content loss keeps."""
    net, cfg, dtype, dev, layers = ctx.net, ctx.cfg, ctx.dtype, ctx.device, ctx.layers
    t_setup = time.perf_counter()
    regularity = sampling_regularity(c.xyz)
    step = h  # the level-0 kernel step on both clouds
    if net.reads_style_grid and ctx.flat:  # an image, kept on its pixel grid
        s, step = prepare_image_style(ctx.style, h, cfg.style_scale, cfg.max_style_points)
        s = s.to(dtype=dtype)
    else:
        s = prepare_style(ctx.style, h, cfg.style_scale, cfg.max_style_points, cfg.seed, regularity).to(dtype=dtype)
    if len(s) < net.k:
        raise InputError(f"style has {len(s)} point(s) after resampling to the content's spacing; "
                         f"increase style_scale or use a larger style")
    nb_c = _to(net.prepare(c, spacing=step, direction=cfg.direction), dev)
    nb_s = _to(net.prepare(s, spacing=step), dev)  # a flat style's frames: its own image axes
    cd, sd = (c, s) if dev.type == "cpu" else (c.to(device=dev), s.to(device=dev))
    with torch.no_grad():
        f_s = net(sd.xyz, sd.normals, sd.rgb, nb_s)
        f_c = net(cd.xyz, cd.normals, cd.rgb, nb_c)

    def make_terms(round_: int) -> tuple[dict[str, torch.nn.Module], Optional[torch.nn.Module]]:
        st = {name: style_term(ctx.style_loss, f_s[name], cfg, round_, len(f_c[name])).to(dev) for name in layers}
        pal = style_term("swd", sd.rgb, cfg, round_, len(cd)).to(dev) if cfg.palette_weight > 0 else None
        return st, pal

    state = {"round": 0}
    style_terms, palette = make_terms(0)
    content_target = f_c[ctx.content_layer]
    content_norm = float(det_mean(content_target ** 2).clamp_min(1e-12))
    content_set = (style_term(cfg.content_loss, content_target, cfg).to(dev)  # chamfer / hausdorff to the content
                   if cfg.content_loss != "mse" and cfg.content_weight > 0 else None)
    tap_weights = cfg.tap_weights(layers)  # style_weight * layer weight * normalised loss, per tap
    cache = net.precompute(cd.xyz, nb_c) if not cfg.offsets else {}
    nbr = None
    if cfg.smooth_weight > 0 or cfg.offsets:
        x_np = c.xyz.double().numpy()
        nbr = torch.from_numpy(geometry.knn(x_np, x_np, 8, exclude_self=True)[1]).to(dev)

    field_ = ColourField(c.xyz, init_rgb.to(dtype=dtype, device=dev), field_h, cfg.colour_levels)  # on rgb's device
    params = list(field_.parameters())
    raw_offsets = None
    mesh_offsets = None
    limit = cfg.offset_limit  # content diagonal is 1 after normalising
    if cfg.offsets and surface is not None:  # a mesh: vertices move along their normals
        if len(surface.face) != len(c):
            raise InputError(f"surface has {len(surface.face)} samples, the content {len(c)} points")
        mesh_offsets = _MeshOffsets(surface, centre, scale, h, dtype)
        if dev.type != "cpu":
            for name in ("normals", "bary", "K", "v", "faces", "rest"):
                setattr(mesh_offsets, name, getattr(mesh_offsets, name).to(dev))
            mesh_offsets.raw = mesh_offsets.raw.detach().to(dev).requires_grad_(True)
        params.append(mesh_offsets.raw)
    elif cfg.offsets:
        raw_offsets = torch.zeros_like(cd.xyz, requires_grad=True)
        params.append(raw_offsets)

    def terms() -> dict[str, torch.Tensor]:
        rgb = field_()
        xyz = cd.xyz if raw_offsets is None else cd.xyz + bounded_offsets(raw_offsets, limit)
        if mesh_offsets is not None:
            d = mesh_offsets.vertex_displacement(limit)
            xyz = cd.xyz + mesh_offsets.sample_displacement(d)
        feats = net(xyz, cd.normals, rgb, nb_c, **cache)
        out = {"range": 100.0 * ColourField.range_penalty(rgb)}
        for name in layers:
            if tap_weights[name] > 0:
                out[f"style/{name}"] = cfg.style_weight * tap_weights[name] * style_terms[name](feats[name])
        if palette is not None:
            out["palette"] = cfg.palette_weight * palette(rgb)
        if cfg.content_weight > 0:
            if content_set is not None:
                out["content"] = cfg.content_weight * content_set(feats[ctx.content_layer])
            else:
                out["content"] = cfg.content_weight * det_mean((feats[ctx.content_layer] - content_target) ** 2) \
                    / content_norm
        if cfg.smooth_weight > 0 and nbr is not None:
            out["smooth"] = cfg.smooth_weight * _neighbour_mean_sq(rgb, nbr)
        if cfg.offsets and nbr is not None:  # a cloud's points or a mesh's samples: the same kNN term
            out["offset_smooth"] = cfg.offset_smooth_weight * _laplacian_sq((xyz - cd.xyz) / h, nbr)
        if mesh_offsets is not None:  # and no fold (see _MeshOffsets)
            out["fold"] = mesh_offsets.fold_weight * mesh_offsets.fold(d)
        return out

    def refresh(step_: int) -> bool:
        # new random slices every resample_every steps (L-BFGS): the sliced Wasserstein
        # estimate stays unbiased over the run; the optimiser restarts on the new objective
        nonlocal style_terms, palette
        if not (cfg.optimizer == "lbfgs" and "swd" in ctx.style_loss and cfg.resample_every
                and step_ % cfg.resample_every == 0):
            return False
        state["round"] += 1
        style_terms, palette = make_terms(state["round"])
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
    return _StageOut(run=run, rgb=rgb, final=final, setup_seconds=setup_seconds, step=step, style_points=len(s),
                     regularity=regularity, n_free=field_.n_free,
                     raw_offsets=None if raw_offsets is None else raw_offsets.detach().cpu(),
                     mesh_offsets=mesh_offsets)


def _to(nbh: Any, device: torch.device) -> Any:
    """A prepared neighbourhood / pyramid on ``device`` (prepare builds it on the CPU)."""
    if device.type == "cpu" or nbh is None:
        return nbh
    return nbh.to(device=device)
