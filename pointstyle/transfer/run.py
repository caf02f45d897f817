"""The run: plan the stages, run each, carry the colours between them and to every point.

:func:`transfer` is pointstyle's own method (``stylize(method="pointstyle")``):
it picks the network, sets the threads the run may use (the same bytes at any
thread count), normalises the content by its surface's extent (a few stray points far off,
a scan's outliers, are counted, said and, with ``remove_outliers``, dropped), plans the coarse-to-fine stages over a
working sample sized by the style's detail (:mod:`pointstyle.pyramid`), runs
each (:func:`~pointstyle.transfer.stage.run_stage`), carries each stage's
colours over the surface to the next and, at the end, to every content point,
and gathers the :class:`~pointstyle.StyleResult`.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Any, Optional

import numpy as np
import torch

from .._version import __version__
from ..cloud import PointCloud
from ..config import StyleConfig, StyleResult
from ..errors import ConfigError, InputError
from ..grid import is_flat
from ..ops import determinism, geometry
from ..prepare import find_outliers, normalise_cloud
from .stage import RunContext, StageResult, run_stage

__all__ = ["transfer", "check_outlier_removal"]

_WARNED_CNR = False


def _warn_no_strict_cnr() -> None:
    global _WARNED_CNR
    if not _WARNED_CNR:
        _WARNED_CNR = True
        warnings.warn("MKL's strict reproducibility mode could not be turned on (torch computed before pointstyle "
                      "was imported, or MKL_CBWR is set to a non-strict mode), so deterministic runs use one "
                      "thread. Import pointstyle before running torch code, or set MKL_CBWR=AUTO,STRICT, or pass "
                      "deterministic=False", RuntimeWarning, stacklevel=3)


def check_outlier_removal(cfg: StyleConfig, mesh: bool) -> None:
    """Refuse ``remove_outliers`` for a mesh content (``mesh``): its vertices are never removed.

    Raises:
        ConfigError: ``cfg.remove_outliers`` for a mesh.
    """
    if mesh and cfg.remove_outliers:
        raise ConfigError("remove_outliers=True (--remove-outliers) is for a point cloud content: a mesh's vertices "
                          "are never removed (its faces hold them); run without it")


def transfer(content: PointCloud, style: PointCloud, cfg: StyleConfig, surface: Optional[Any] = None
             ) -> StyleResult:
    """Run pointstyle's optimiser (see :mod:`pointstyle.transfer`); ``stylize(method="pointstyle")``.

    Args:
        content: the cloud to stylise.
        style: the style as a cloud (an image already read as a flat cloud).
        cfg: the settings.
        surface: for a mesh content, the :class:`~pointstyle.mesh.MeshSamples` that ``content``
            is (``surface.cloud``). With ``offsets=True`` the mesh's *vertices* then move, each
            along its (smoothed) normal, the samples with them, regularised as a cloud's samples
            are, with a fold barrier (:class:`~pointstyle.transfer.offsets.MeshOffsets`);
            ``result.vertex_offsets`` is their ``(V, 3)`` displacement. Without a surface the
            offsets are free 3-D vectors per point, regularised on the kNN graph.

    Returns:
        A :class:`StyleResult` with every content point, in order (but the strays with
        ``cfg.remove_outliers``: :func:`pointstyle.prepare.find_outliers`). When only colours move,
        ``result.cloud.xyz`` *is* the content's positions, bit for bit.

    Raises:
        InputError: too few points, a style with too few points at this scale.
        ConfigError: a layer or content layer that is not a tap of the network; ``remove_outliers``
            for a mesh content (:func:`check_outlier_removal`).
    """
    from .. import networks

    check_outlier_removal(cfg, surface is not None)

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
    from .. import networks
    from ..pyramid import detail_spacing, plan_stages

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

    n_content = len(content)
    content, core, outliers = find_outliers(content, cfg.remove_outliers)
    if outliers and not cfg.remove_outliers and surface is None:  # said at the caller of stylize()
        warnings.warn(f"content: {outliers} of its {n_content} points lie outside its surface's extent (stray points "
                      f"far off, as a scan's outliers): the scale, the pyramid and the renders follow the other "
                      f"{n_content - outliers}; remove_outliers=True (--remove-outliers) drops them from the result",
                      stacklevel=5)
    elif outliers and surface is not None:
        warnings.warn(f"content: {outliers} of the mesh's {n_content} surface samples lie outside its surface's extent "
                      f"(a part far off): the scale and the pyramid follow the other {n_content - outliers}",
                      stacklevel=7)
    c, centre, scale = normalise_cloud(content, dtype, core)  # on the CPU: geometry is prepared there
    x_np = c.xyz.double().numpy()
    h = geometry.point_spacing(x_np)
    flat = is_flat(style)
    detail = detail_spacing(style, cfg.style_scale, flat) if cfg.detail_sample and not cfg.offsets else None
    if cfg.offsets:  # positions move: every point, one stage
        stages, working, _ = plan_stages(x_np, h, None, cfg.steps, (1,), (1.0,))
    else:
        stages, working, _ = plan_stages(x_np, h, detail, cfg.steps, cfg.pyramid, cfg.pyramid_steps)
    plan_seconds = time.perf_counter() - t_setup

    ctx = RunContext(net, style, cfg, dtype, device, layers, style_loss, content_layer, flat)
    history: list[float] = []
    stage_info: list[dict[str, Any]] = []
    setup_seconds, seconds = plan_seconds, 0.0
    out: Optional[StageResult] = None
    prev: Optional[PointCloud] = None
    resets = evaluations = 0
    for i, st in enumerate(stages):
        t0 = time.perf_counter()
        sub = c if len(st.index) == len(c) else c.take(st.index)
        rgb = sub.rgb if prev is None else _carry(prev, out.rgb, sub)
        last = i == len(stages) - 1
        ctx_i = ctx if not (last and i > 0 and cfg.final_style_loss) else \
            dataclasses.replace(ctx, style_loss=cfg.final_style_loss)
        out = run_stage(ctx_i, sub, rgb, st.spacing, st.field_spacing, st.steps, surface if last else None, centre,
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
        if out.offsets is None:
            xyz, normals = content.xyz.to(out_dtype), content.normals.to(out_dtype)
        else:
            xyz, normals, vertex_offsets = out.offsets.to_result(content, scale, out_dtype)
    setup_seconds += time.perf_counter() - t_end
    result_cloud = PointCloud(xyz.detach(), normals.detach(), rgb.detach())
    if run.stop_reason == "non-finite" and len(history) <= 1:
        warnings.warn("the loss was not finite at the first step; the content is returned unchanged", stacklevel=3)
    info: dict[str, Any] = {
        "content_points": n_content,
        "outliers": outliers,
        "outliers_removed": bool(outliers and cfg.remove_outliers),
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
        "final_style_loss": cfg.final_style_loss if len(stages) > 1 else None,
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
