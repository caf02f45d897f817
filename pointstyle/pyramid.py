"""Which points a run optimises, and in what stages: coarse to fine on a detail-sized sample.

The detail a result can show is set by the style, not by the content's point
count: one style pixel (at ``style_scale``) is the finest thing the style says
on the surface. So pointstyle does not optimise every point of a dense cloud:

- **The working sample.** The *detail spacing* ``d`` is one style pixel on the
  surface (:func:`detail_spacing`; for a cloud style, its point spacing at
  ``style_scale``). When the content's spacing ``h`` is finer than ``d`` (by
  more than :data:`DENSER`), the run works on a voxel subsample of the content
  with about one point per ``d x d`` of surface (:func:`subsample_to`), and
  the colours are carried to every point at the end
  (:func:`pointstyle.ops.geometry.surface_interpolate`: over the surface, not across
  thin parts). ``StyleConfig(detail_sample=False)`` optimises every point.
- **Coarse to fine.** The steps run over a pyramid of samples of the working
  sample: the default ``pyramid=(16, 4, 1)`` is 1/16, 1/4 and all of it, with
  stencil steps ``4 s``, ``2 s`` and ``s`` (``s = max(h, d)``), so each coarse
  stage sees the style reduced by the same factor, as in 2-D coarse-to-fine
  texture optimisation. Each stage starts from the previous stage's colours
  carried over the surface; ``pyramid_steps`` shares ``steps`` between the
  stages, most of them on the cheap coarse ones. A stage of fewer than
  :data:`MIN_STAGE_POINTS` points is dropped and its steps go to the finest one.

Offsets (positions that move) always run on every point in one stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from .cloud import PointCloud
from .config import StyleConfig
from .ops.geometry import grid_subsample, point_spacing

__all__ = ["Stage", "detail_spacing", "subsample_to", "plan_stages", "DENSER", "MIN_STAGE_POINTS", "MIN_PYRAMID_STEPS"]

#: the content counts as denser than the style's detail when ``h < d / DENSER``
DENSER = 1.25
#: the smallest sample a coarse stage runs on (measured on the demo and brick pairs at 100k points:
#: a 1/16 stage of about 1,300 points cut a run from 41 to 30 s at the same texture and structure;
#: benchmarks/CHANGELOG.md, "Cost follows the style's detail")
MIN_STAGE_POINTS = 1000
#: fewer steps than this run in one stage (a pyramid needs a budget to share)
MIN_PYRAMID_STEPS = 10
#: a cloud of more points is thinned at random to this many before :func:`subsample_to` grids it (for a
#: target well below it): six voxel passes over a 10M-point scan took 25 s; over the thinning, the
#: voxels still hold several points each, and the point nearest each centroid is as good a pick
THIN_POINTS = 2_000_000
#: the working sample holds this many times ``N (h / d)^2`` points, so its spacing is just under ``d``
#: (a sample a little sparser than a pixel would have the image box-reduced by a few per cent)
_MARGIN = 1.0


@dataclass(frozen=True)
class Stage:
    """One stage of a run.

    Attributes:
        index: ``(M,)`` sorted indices into the content of the points this stage optimises.
        spacing: the stage's point spacing and level-0 stencil step (content diagonal = 1).
        steps: optimiser steps of the stage.
        sample: the stage runs on a sample of the content (not on every point): its colour field
            then has free colours down to one point spacing (one style pixel), as a dense content
            had at its level 1; on every point of a content it keeps its levels as given.
    """

    index: np.ndarray
    spacing: float
    steps: int
    sample: bool = False

    @property
    def field_spacing(self) -> float:
        """The length unit of the stage's colour field levels (``StyleConfig.colour_levels``)."""
        return self.spacing / 2 if self.sample else self.spacing


def detail_spacing(style: PointCloud, style_scale: float, flat: bool) -> float:
    """The style's finest detail on the surface, in content diagonals: one pixel of an image
    style at ``style_scale`` (``flat``: the style is an image read as a cloud, on its pixel
    grid), else the style's own point spacing at ``style_scale``."""
    x = style.xyz.detach().cpu().double().numpy()
    diag = float(np.linalg.norm(x.max(0) - x.min(0)))
    if flat:  # the grid's pitch from its extent and pixel count
        from .grid import flat_cloud_to_image
        from .prepare import image_pitch

        h, w = flat_cloud_to_image(style).shape[:2]
        return image_pitch(h, w, style_scale)
    return point_spacing(x) / max(diag, 1e-300) * float(style_scale)


def subsample_to(xyz: np.ndarray, target: int, spacing: Optional[float] = None) -> np.ndarray:
    """Sorted indices of about ``target`` points of ``xyz`` spread evenly over the surface: one
    per voxel (the point nearest the voxel's centroid, :func:`pointstyle.ops.geometry.grid_subsample`),
    the voxel size found by a few secant steps on the count (within 5 %). ``spacing``: the cloud's
    :func:`~pointstyle.ops.geometry.point_spacing`, if known."""
    n = len(xyz)
    if target >= n:
        return np.arange(n)
    x = np.asarray(xyz, dtype=np.float64)
    if n > THIN_POINTS and target < THIN_POINTS // 4:  # voxels over a seeded random thinning (see THIN_POINTS)
        keep = np.sort(np.random.default_rng(0).choice(n, THIN_POINTS, replace=False))
        sp = None if spacing is None else spacing * math.sqrt(n / THIN_POINTS)
        return keep[subsample_to(x[keep], target, sp)]
    # a surface's voxel count goes as 1 / size^2: start from that and correct
    area = (point_spacing(x) if spacing is None else spacing) ** 2 * n
    size = math.sqrt(area / max(target, 1))
    best = None
    for _ in range(6):
        sel = grid_subsample(x, size)
        if best is None or abs(len(sel) - target) < abs(len(best) - target):
            best = sel
        if abs(len(sel) - target) <= 0.05 * target:
            break
        size *= math.sqrt(len(sel) / target)
    return best


def plan_stages(xyz: np.ndarray, spacing: float, detail: Optional[float], steps: int,
                pyramid: Sequence[int] = StyleConfig.pyramid,
                pyramid_steps: Sequence[float] = StyleConfig.pyramid_steps,
                min_points: Optional[int] = None) -> tuple[list[Stage], np.ndarray, float]:
    """The stages of a run over a content of positions ``xyz`` (normalised, unit diagonal).

    Args:
        xyz: ``(N, 3)`` content positions.
        spacing: the content's point spacing ``h``.
        detail: the style's detail spacing ``d`` (:func:`detail_spacing`), or ``None`` to work on every
            point.
        steps: all the optimiser steps, shared by the stages.
        pyramid: each stage's share of the working sample's points, as ``1 / f``, coarse to fine,
            ending in 1 (checked by :class:`~pointstyle.config.StyleConfig`). Fewer than
            :data:`MIN_PYRAMID_STEPS` steps run in one stage.
        pyramid_steps: each stage's share of ``steps`` (normalised to sum to 1).
        min_points: a coarse stage with fewer points is dropped and its steps go to the finest
            stage (a content no denser than the style's detail then gets most of its steps on
            every point: at 10k points, pattern 0.019 against 0.050 when they went to the 1/4
            stage); default :data:`MIN_STAGE_POINTS`.

    Returns:
        ``(stages, working, s)``: the stages, coarse to fine (the last one is the working sample);
        ``working``, the working sample's indices into ``xyz``; ``s``, its spacing.
    """
    n = len(xyz)
    min_points = MIN_STAGE_POINTS if min_points is None else min_points
    if detail is not None and detail > DENSER * spacing:
        s = detail
        working = subsample_to(xyz, int(round(_MARGIN * n * (spacing / detail) ** 2)), spacing)
    else:
        s, working = spacing, np.arange(n)
    sampled = len(working) < n
    if steps < MIN_PYRAMID_STEPS or len(pyramid) == 1:
        return [Stage(working, s, int(steps), sampled)], working, s
    share = np.asarray(pyramid_steps, dtype=np.float64)
    share = share / share.sum()
    raw = [int(round(steps * a)) for a in share]
    raw[-1] = max(1, steps - sum(raw[:-1]))
    while sum(raw) > steps:  # the finest stage's step came from the largest coarse share
        raw[int(np.argmax(raw[:-1]))] -= 1
    stages: list[Stage] = []
    left = 0  # the steps of coarse stages too small to run: they go to the finest stage
    for f, k in zip(pyramid[:-1], raw[:-1]):
        m = int(round(len(working) / f))
        if m < min_points or k <= 0:
            left += k
            continue
        stages.append(Stage(working[subsample_to(xyz[working], m, s / math.sqrt(_MARGIN))], s * math.sqrt(f),
                            int(k), True))
    stages.append(Stage(working, s, int(raw[-1] + left), sampled))  # the finest stage always runs
    return stages, working, s
