"""Sliced Wasserstein distance between feature sets of different sizes.

For ``P`` random unit directions ``theta_p`` (columns of a ``(C, P)`` matrix),
both sets are projected onto each direction and sorted. For one direction the
1-D Wasserstein-p distance between the two empirical measures (uniform weights
``1/N`` and ``1/M``) is

    ``W_p^p = integral_0^1 |F^{-1}(t) - G^{-1}(t)|^p dt``,

where ``F^{-1}``, ``G^{-1}`` are the step quantile functions of the sorted
projections. It is computed *exactly* for ``N != M``: the quantile functions are
constant between the merged breakpoints ``{i/N} U {j/M}`` (at most ``N + M - 1``
segments, found with integer arithmetic), so the integral is a weighted sum over
those segments: no interpolation, no resampling. For ``N == M`` it reduces to
``mean_i |x_(i) - y_(i)|^p``.

The returned value is the Monte-Carlo estimate of ``SW_p^p``:
``mean_p W_p^p(theta_p . x, theta_p . y)`` (its p-th root with ``root=True``;
note the root has an infinite gradient at 0).

Directions are drawn from ``N(0, I)`` and normalised, in float64 on the CPU
from a :class:`torch.Generator` seeded with ``seed`` (or the ``generator`` you
pass), then cast to the inputs' dtype and device: the same seed gives the same
directions on every device. Cost: O((N + M) C P) for the projections plus
O((N + M) log(N + M) P) for the sorts; memory O((N + M) P).

For optimisations that evaluate the loss thousands of times against the same
style with the same number of rows ``N``, :class:`SlicedWassersteinToSize`
(and its one-shot form :func:`sliced_wasserstein_to_size`) trades exactness
for speed: the style's sorted projections are resampled once to the ``N``
quantiles ``(i + 0.5) / N``, so every call is one projection and one sort per
direction followed by ``mean((x_(i) - target_i)^2)``. It equals the exact
``SW_2^2`` when ``N == M`` and approximates it otherwise.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import torch
from torch import nn

from ..errors import ConfigError, InputError, InputTypeError
from .nn_search import _check_features_like, _check_finite, _check_pair, _check_points

__all__ = [
    "random_directions",
    "sliced_wasserstein",
    "SlicedWassersteinLoss",
    "sliced_wasserstein_to_size",
    "SlicedWassersteinToSize",
]


def _check_projections(projections: object) -> int:
    if isinstance(projections, bool) or not isinstance(projections, int) or projections < 1:
        raise ConfigError(f"projections must be a positive int, got {projections!r}")
    return projections


def _check_rows(n: object) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"n must be a positive int, got {n!r}")
    return n


def _check_p(p: object) -> float:
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not (p >= 1) or p == float("inf"):
        raise ConfigError(f"p must be a finite number >= 1, got {p!r}")
    return float(p)


def random_directions(
    dim: int,
    projections: int = 64,
    *,
    seed: int = 0,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    """Random unit directions for slicing.

    Args:
        dim: feature dimension ``C``.
        projections: number of directions ``P``.
        seed: seed of a fresh CPU generator (ignored when ``generator`` is given).
        generator: a CPU :class:`torch.Generator` to draw from (advances its state).
        dtype: dtype of the result.
        device: device of the result.

    Returns:
        ``(C, P)`` tensor whose columns have unit norm.
    """
    if isinstance(dim, bool) or not isinstance(dim, int) or dim < 1:
        raise ConfigError(f"dim must be a positive int, got {dim!r}")
    _check_projections(projections)
    if generator is None:
        generator = torch.Generator(device="cpu").manual_seed(seed)
    d = torch.randn(dim, projections, generator=generator, dtype=torch.float64)
    d = d / d.norm(dim=0, keepdim=True).clamp_min(1e-300)
    return d.to(dtype=dtype, device=device)


@lru_cache(maxsize=16)
def _segments_cpu(n: int, m: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    bx = np.arange(1, n + 1, dtype=np.int64) * m
    by = np.arange(1, m + 1, dtype=np.int64) * n
    ends = np.unique(np.concatenate([bx, by]))  # sorted, strictly increasing, last = n * m
    starts = np.concatenate([[0], ends[:-1]])
    return torch.from_numpy(starts // m), torch.from_numpy(starts // n), torch.from_numpy(ends - starts)


def _segments(n: int, m: int, device: torch.device) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Merged quantile breakpoints of sizes ``n`` and ``m``.

    Returns ``(ix, iy, w)``: for each segment of ``(0, 1]`` on which both step
    quantile functions are constant, the sorted-rank index into each set and
    the segment's width (as int64 numerators over ``n * m``). Exact integer
    arithmetic; cached per ``(n, m)``.
    """
    return tuple(t.to(device) for t in _segments_cpu(n, m))  # type: ignore[return-value]


def _wasserstein_sorted(xs: torch.Tensor, ys: torch.Tensor, p: float) -> torch.Tensor:
    """Exact 1-D ``W_p^p`` per row between sorted ``xs: (P, N)`` and ``ys: (P, M)``; returns ``(P,)``."""
    n, m = xs.shape[-1], ys.shape[-1]
    if n == m:
        diff = xs - ys
        w = None
    else:
        ix, iy, width = _segments(n, m, xs.device)
        diff = xs.index_select(1, ix) - ys.index_select(1, iy)
        w = width.to(xs.dtype) / float(n * m)
    cost = diff * diff if p == 2.0 else diff.abs() ** p
    if w is None:
        return cost.mean(dim=-1)
    return (cost * w).sum(dim=-1)


def _sorted_projections(f: torch.Tensor, directions: torch.Tensor) -> torch.Tensor:
    """``(P, N)`` projections of ``f: (N, C)`` on ``directions: (C, P)``, sorted along the last dim.

    Tied projections (equal colours or features: flat regions, a flat start)
    are ordered by index, so which tied point receives which target, and so
    the gradient, never depends on a sort's unspecified tie order (numpy's
    SIMD quicksort orders ties differently on AVX2 and AVX-512 machines).

    On the CPU the order comes from numpy's (SIMD) argsort, several times faster
    than ``torch.sort`` there; then only the positions inside runs of equal
    values are put in index order (:func:`_ties_by_index`). Without a gradient
    the tie order cannot matter (the values are the same) and is left as it is.
    The values are then gathered, so autograd sees a gather.
    """
    proj = (f @ directions).T.contiguous()
    if proj.device.type == "cpu" and proj.dtype in (torch.float32, torch.float64):
        p = proj.detach().numpy()
        order = np.argsort(p, axis=-1)
        if proj.requires_grad:
            _ties_by_index(np.take_along_axis(p, order, axis=-1), order)
        return proj.gather(-1, torch.from_numpy(order))
    return proj.gather(-1, torch.sort(proj, dim=-1, stable=True).indices)


def _ties_by_index(s: np.ndarray, order: np.ndarray) -> None:
    """Reorder ``order: (P, N)`` in place so that within each run of equal sorted values ``s`` the
    indices increase (the order a stable sort gives); cost follows the number of tied entries."""
    eq = s[:, 1:] == s[:, :-1]
    if not eq.any():
        return
    tied = np.zeros(s.shape, dtype=bool)
    tied[:, 1:] |= eq
    tied[:, :-1] |= eq
    r, c = np.nonzero(tied)  # row-major: runs are contiguous in this enumeration
    starts = np.ones(r.shape[0], dtype=bool)
    inner = c > 0
    starts[inner] = ~eq[r[inner], c[inner] - 1]
    run = np.cumsum(starts)
    idx = order[r, c]
    order[r, c] = idx[np.lexsort((idx, run))]


def _check_directions(directions: object, c: int, ref: torch.Tensor) -> torch.Tensor:
    if not isinstance(directions, torch.Tensor):
        raise InputTypeError(f"directions must be a torch.Tensor, got {type(directions).__name__}")
    if directions.dim() != 2 or directions.shape[0] != c or directions.shape[1] < 1:
        raise InputError(f"directions must have shape ({c}, P) with P >= 1, got {tuple(directions.shape)}")
    if directions.dtype != ref.dtype:
        raise InputTypeError(f"directions must have dtype {ref.dtype} to match x, got {directions.dtype}")
    if directions.device != ref.device:
        raise InputError(f"directions must be on device {ref.device} to match x, got {directions.device}")
    _check_finite("directions", directions, None)
    return directions


def _checked_pair_and_directions(
    x: object,
    y: object,
    projections: int,
    seed: int,
    generator: torch.Generator | None,
    directions: torch.Tensor | None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Validate ``x: (N, C)`` and ``y: (M, C)``, then draw (or check) the ``(C, P)`` directions."""
    x, y = _check_pair(x, y, allow_batched=False)
    _check_finite("x", x, None)
    _check_finite("y", y, None)
    c = x.shape[-1]
    if directions is None:
        directions = random_directions(c, _check_projections(projections), seed=seed, generator=generator,
                                       dtype=x.dtype, device=x.device)
    else:
        _check_directions(directions, c, x)
    return x, y, directions


def _quantile_targets(ys: torch.Tensor, n: int) -> torch.Tensor:
    """Resample sorted ``ys: (P, M)`` to the ``n`` quantiles ``(i + 0.5) / n``; returns ``(P, n)``.

    ``ys[:, j]`` stands at the quantile ``(j + 0.5) / M``; in between the
    quantile function is linear, beyond the first and last it is constant. The
    fractional position ``(i + 0.5) M / n - 0.5 = ((2i + 1) M - n) / (2n)`` is
    split into index and weight in integer arithmetic, so ``n == M`` gives
    ``ys`` back exactly.
    """
    m = ys.shape[-1]
    num = (2 * torch.arange(n, dtype=torch.int64) + 1) * m - n  # 2n times the fractional position
    i0 = torch.div(num, 2 * n, rounding_mode="floor").clamp(0, m - 1)
    i1 = (i0 + 1).clamp(max=m - 1)
    w = ((num - 2 * n * i0).to(torch.float64) / (2 * n)).clamp(0, 1).to(dtype=ys.dtype, device=ys.device)
    i0, i1 = i0.to(ys.device), i1.to(ys.device)
    return ys.index_select(-1, i0) * (1 - w) + ys.index_select(-1, i1) * w


def sliced_wasserstein(
    x: torch.Tensor,
    y: torch.Tensor,
    *,
    projections: int = 64,
    seed: int = 0,
    generator: torch.Generator | None = None,
    directions: torch.Tensor | None = None,
    p: float = 2.0,
    root: bool = False,
) -> torch.Tensor:
    """Sliced Wasserstein-p between feature sets ``x: (N, C)`` and ``y: (M, C)``, ``N != M`` allowed.

    Args:
        x: ``(N, C)`` float tensor.
        y: ``(M, C)`` float tensor, same dtype, device and ``C``.
        projections: number of random directions ``P`` (ignored when
            ``directions`` is given).
        seed: seed for the directions (ignored when ``generator`` or
            ``directions`` is given).
        generator: CPU generator to draw the directions from (advances it).
        directions: explicit ``(C, P)`` directions (used as given; unit
            columns expected).
        p: the Wasserstein order, ``>= 1``.
        root: return ``SW_p`` instead of ``SW_p^p``.

    Returns:
        Scalar ``mean_p W_p^p`` over the directions (exact 1-D distances between
        the empirical measures, see the module docstring), or its p-th root.
    """
    x, y, directions = _checked_pair_and_directions(x, y, projections, seed, generator, directions)
    pf = _check_p(p)
    w = _wasserstein_sorted(_sorted_projections(x, directions), _sorted_projections(y, directions), pf).mean()
    return w ** (1.0 / pf) if root else w


class SlicedWassersteinLoss(nn.Module):
    """Sliced Wasserstein loss against fixed style features.

    With ``resample=False`` (default) the directions are drawn once from
    ``seed`` and the sorted style projections are cached: every call sees the
    same slices. With ``resample=True`` a generator seeded with ``seed`` draws
    fresh directions at every call (a less biased estimate over an optimisation;
    the sequence is reproducible from the seed).

    Args:
        style_features: ``(M, C)`` float tensor of style features (detached).
        projections: number of directions per call.
        seed: seed of the directions.
        p: the Wasserstein order, ``>= 1``.
        resample: redraw the directions at every call.
        root: return ``SW_p`` instead of ``SW_p^p``.
    """

    def __init__(
        self,
        style_features: torch.Tensor,
        *,
        projections: int = 64,
        seed: int = 0,
        p: float = 2.0,
        resample: bool = False,
        root: bool = False,
    ) -> None:
        super().__init__()
        _check_points("style_features", style_features, allow_batched=False)
        _check_finite("style_features", style_features, None)
        self.projections = _check_projections(projections)
        self.p = _check_p(p)
        self.seed = seed
        self.resample = resample
        self.root = root
        style = style_features.detach()
        self.register_buffer("style", style)
        self._generator: torch.Generator | None = None
        if resample:
            self._generator = torch.Generator(device="cpu").manual_seed(seed)
            self.register_buffer("directions", None)
            self.register_buffer("style_sorted", None)
        else:
            d = random_directions(style.shape[-1], projections, seed=seed, dtype=style.dtype, device=style.device)
            self.register_buffer("directions", d)
            self.register_buffer("style_sorted", _sorted_projections(style, d))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Sliced Wasserstein loss of ``features`` against the stored style.

        Args:
            features: ``(N, C)`` float tensor, same dtype and device as the style.

        Returns:
            Scalar ``SW_p^p`` estimate (or ``SW_p`` with ``root``).
        """
        _check_features_like("features", features, self.style, "the style features")
        _check_finite("features", features, None)
        if self.resample:
            d = random_directions(self.style.shape[-1], self.projections, generator=self._generator,
                                  dtype=features.dtype, device=features.device)
            ys = _sorted_projections(self.style, d)
        else:
            d = self.directions
            ys = self.style_sorted
        w = _wasserstein_sorted(_sorted_projections(features, d), ys, self.p).mean()
        return w ** (1.0 / self.p) if self.root else w


def sliced_wasserstein_to_size(
    x: torch.Tensor,
    y: torch.Tensor,
    *,
    projections: int = 64,
    seed: int = 0,
    generator: torch.Generator | None = None,
    directions: torch.Tensor | None = None,
) -> torch.Tensor:
    """Sliced Wasserstein-2 with ``y``'s quantiles resampled to the ``N`` rows of ``x`` (fast, approximate).

    For each direction ``theta_p`` the sorted projections of ``y`` are
    resampled to the ``N`` quantiles ``(i + 0.5) / N`` by linear interpolation
    (``y``'s ``j``-th smallest projection standing at ``(j + 0.5) / M``, constant
    beyond the ends), giving ``t_p: (N,)``; the value is
    ``mean_p mean_i ((theta_p . x)_(i) - t_p[i])^2``. For ``N == M`` this is
    exactly ``sliced_wasserstein(x, y, p=2)`` with the same directions; for
    ``N != M`` it approximates it (the exact value integrates the step quantile
    functions over the merged breakpoints). Use :class:`SlicedWassersteinToSize`
    to resample a fixed style once and call it many times.

    Args:
        x: ``(N, C)`` float tensor.
        y: ``(M, C)`` float tensor, same dtype, device and ``C``.
        projections, seed, generator, directions: how the ``(C, P)``
            directions are drawn or given, as in :func:`sliced_wasserstein`.

    Returns:
        Scalar estimate of ``SW_2^2``, differentiable with respect to ``x`` and
        ``y`` (through the sort and the interpolation).
    """
    x, y, directions = _checked_pair_and_directions(x, y, projections, seed, generator, directions)
    target = _quantile_targets(_sorted_projections(y, directions), x.shape[0])
    return _wasserstein_sorted(_sorted_projections(x, directions), target, 2.0).mean()


class SlicedWassersteinToSize(nn.Module):
    """Sliced Wasserstein-2 loss against fixed style features, for features of a fixed number of rows ``n``.

    Made for optimisations that call the loss thousands of times: the
    directions are drawn once from ``seed`` (the same ones as
    ``SlicedWassersteinLoss(style_features, projections=projections, seed=seed)``)
    and the style's sorted projections are resampled once to the ``n``
    quantiles ``(i + 0.5) / n`` (see :func:`sliced_wasserstein_to_size`), so a
    call is one projection and one sort per direction:
    ``mean_p mean_i (sort(features @ theta_p)_i - target[p, i])^2``. Equal to
    :class:`SlicedWassersteinLoss` (``p=2``) when ``n == M``; an approximation
    of it, much cheaper per call, when ``n != M``.

    Args:
        style_features: ``(M, C)`` float tensor of style features (detached).
        n: the number of rows of the features the loss will be called with.
        projections: number of directions ``P``.
        seed: seed of the directions.

    Buffers:
        directions: ``(C, P)`` unit directions, dtype and device of the style.
        target: ``(P, n)`` resampled sorted style projections.
    """

    def __init__(self, style_features: torch.Tensor, n: int, *, projections: int = 64, seed: int = 0) -> None:
        super().__init__()
        _check_points("style_features", style_features, allow_batched=False)
        _check_finite("style_features", style_features, None)
        self.n = _check_rows(n)
        self.projections = _check_projections(projections)
        self.seed = seed
        style = style_features.detach()
        d = random_directions(style.shape[-1], projections, seed=seed, dtype=style.dtype, device=style.device)
        self.register_buffer("directions", d)
        self.register_buffer("target", _quantile_targets(_sorted_projections(style, d), n))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Sliced Wasserstein-2 loss of ``features`` against the resampled style.

        Args:
            features: ``(n, C)`` float tensor, same dtype and device as the style.

        Returns:
            Scalar ``SW_2^2`` estimate. Unlike the other losses, non-finite
            ``features`` are not rejected (that would cost a pass per call):
            they give a non-finite value, which an optimiser can notice and
            roll back from.
        """
        # directions.T is (P, C): its columns, dtype and device are the style's
        _check_features_like("features", features, self.directions.T, "the style features")
        if features.shape[0] != self.target.shape[-1]:
            raise InputError(f"features must have {self.target.shape[-1]} rows (the n this loss was built for), "
                             f"got {features.shape[0]}")
        return _wasserstein_sorted(_sorted_projections(features, self.directions), self.target, 2.0).mean()
