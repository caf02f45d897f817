"""Exact nearest-neighbour search between point (or feature) sets, without an N x M matrix.

The search finds *indices* under ``torch.no_grad()``; distances are then
recomputed from the gathered neighbours (``x - y[idx]``), so autograd sees an
O((N + M) k D) graph and the memory of a search is O((N + M) k) plus one tile.

Two exact back ends:

- ``"kdtree"``: :class:`scipy.spatial.cKDTree` on float64 copies of the points
  (CPU, all cores). Chosen by ``method="auto"`` for CPU tensors with
  ``D <= KDTREE_MAX_DIM`` (8).
- ``"bruteforce"``: a chunked exhaustive search. ``y`` is cut into tiles; each
  tile's scores ``2 x.y - |y|^2`` (Euclidean, after centring both sets on the
  mean of ``y``) or ``x.y`` (cosine, on unit vectors) come from one matmul and
  are reduced to a running best (``k = 1``) or a running top-k. Only one
  ``(chunk_size, 2 * chunk_size)`` tile of scores per worker thread exists at a
  time. Chosen by ``"auto"`` for ``D > 8`` or tensors not on the CPU. On the
  CPU, blocks of query rows go to ``torch.get_num_threads()`` Python threads
  that run single-threaded ops (see :func:`_chunked_idx`). Chamfer's two
  directions share one pass of tiles (row and column maxima of the same tile).

Exactness: the KD-tree is exact in float64. The chunked search ranks by the
expanded score, which in the input dtype can misorder two candidates whose
squared distances differ by less than about ``eps * (|x|^2 + |y|^2)`` (after
centring); the returned distances are always recomputed from differences.

Ties and duplicates (one rule for every back end and device, whatever the
installed scipy or BLAS does with ties):

- ``k = 1``: among candidates at equal distance the smallest index in ``y``
  wins.

  * Exact duplicate rows (common in scans: a point written twice) are
    collapsed onto their first occurrence before any search, in both back
    ends and, for Chamfer's shared pass, in both directions. Duplicates are
    found exactly (an integer hash of the float64 bits, then a lexicographic
    sort), never by a float projection that BLAS may round per row.
  * Distinct points at exactly equal float64 distance: the KD-tree asks for
    a second neighbour and, where the two distances are equal, returns the
    smallest index among every point at that distance. The chunked search
    keeps the first maximum of its scores, so it returns the smallest index
    wherever the tied scores are bit-equal too (always for inputs whose
    scores are exact, such as small integer grids); otherwise its winner is
    the higher computed score, within rounding of the tie.

  scipy's own order of tied neighbours is not specified (scipy 1.17 returns
  the later of two copies), and a BLAS may round a dot product differently
  for the same column at another place in a tile (MKL's AVX2 kernels do):
  neither is relied on.
- ``k > 1``: each row is returned sorted by (distance, index). Which of several
  points tied at the k-th distance is included is deterministic but not
  specified.

Batched input ``(B, N, D)`` takes optional ``lengths: (B,)``; rows of ``x`` past
``x_lengths[b]`` are padding and get ``idx = 0`` and ``dist = 0``; points of
``y`` past ``y_lengths[b]`` are never returned.
"""

from __future__ import annotations

from typing import Any, Callable, Iterator, NamedTuple, Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..errors import ConfigError, InputError, InputTypeError, NonFiniteError
from ..ops.determinism import run_single_threaded

__all__ = [
    "KDTREE_MAX_DIM",
    "NearestNeighbors",
    "nearest",
    "NearestNeighborSearch",
    "gather_points",
]

#: ``method="auto"`` uses the KD-tree for CPU tensors with at most this many columns.
KDTREE_MAX_DIM = 8
#: Default number of query rows per tile of the chunked search (tiles are
#: ``chunk_size x 2 * chunk_size`` scores: 8 MiB in float32).
DEFAULT_CHUNK_SIZE = 1024

_METHODS = ("auto", "kdtree", "bruteforce")
_METRICS = ("euclidean", "cosine")
_NORMALIZE_EPS = 1e-12

#: optional ``(B,)`` real point counts of a batched cloud
Lengths = torch.Tensor | Sequence[int] | None


class NearestNeighbors(NamedTuple):
    """Result of :func:`nearest`.

    Attributes:
        dists: ``(N, k)`` or ``(B, N, k)`` distances in the dtype of the input,
            differentiable with respect to ``x`` and ``y`` (through a gather).
            Euclidean (or squared Euclidean) or cosine distance ``1 - cos``.
            Padded rows are 0.
        idx: ``(N, k)`` or ``(B, N, k)`` int64 indices into ``y`` (along its
            point dimension), sorted by distance. Padded rows are 0.
    """

    dists: torch.Tensor
    idx: torch.Tensor


# --------------------------------------------------------------------------- checks


def _check_points(name: str, t: object, *, allow_batched: bool = True) -> torch.Tensor:
    """Type / dtype / rank checks shared by the losses (not finiteness)."""
    if not isinstance(t, torch.Tensor):
        raise InputTypeError(f"{name} must be a torch.Tensor, got {type(t).__name__}")
    if not t.is_floating_point():
        raise InputTypeError(f"{name} must be a floating-point tensor, got dtype {t.dtype}")
    if allow_batched:
        if t.dim() not in (2, 3):
            raise InputError(f"{name} must have shape (N, D) or (B, N, D), got {tuple(t.shape)}")
    elif t.dim() != 2:
        raise InputError(f"{name} must have shape (N, D), got {tuple(t.shape)}")
    if t.dim() == 3 and t.shape[0] == 0:
        raise InputError(f"{name} is empty: batch size 0, got shape {tuple(t.shape)}")
    if t.shape[-2] == 0:
        raise InputError(f"{name} is empty: expected at least one point, got shape {tuple(t.shape)}")
    if t.shape[-1] == 0:
        raise InputError(f"{name} must have at least one column, got shape {tuple(t.shape)}")
    return t


def _check_pair(
    x: object, y: object, *, xname: str = "x", yname: str = "y", allow_batched: bool = True
) -> tuple[torch.Tensor, torch.Tensor]:
    x = _check_points(xname, x, allow_batched=allow_batched)
    y = _check_points(yname, y, allow_batched=allow_batched)
    if y.dim() != x.dim():
        want = "(B, M, D)" if x.dim() == 3 else "(M, D)"
        raise InputError(f"{yname} must have shape {want} to match {xname} {tuple(x.shape)}, got {tuple(y.shape)}")
    if y.shape[-1] != x.shape[-1]:
        raise InputError(f"{yname} must have {x.shape[-1]} columns to match {xname}, got {y.shape[-1]}")
    if x.dim() == 3 and y.shape[0] != x.shape[0]:
        raise InputError(f"{yname} must have batch size {x.shape[0]} to match {xname}, got {y.shape[0]}")
    if y.dtype != x.dtype:
        raise InputTypeError(f"{yname} must have dtype {x.dtype} to match {xname}, got {y.dtype}")
    if y.device != x.device:
        raise InputError(f"{yname} must be on device {x.device} to match {xname}, got {y.device}")
    return x, y


def _check_features_like(name: str, f: object, ref: torch.Tensor, refname: str) -> None:
    """Check ``f: (N, C)`` against a stored ``ref: (M, C)``, naming ``f`` in the messages."""
    f = _check_points(name, f, allow_batched=False)
    if f.shape[-1] != ref.shape[-1]:
        raise InputError(f"{name} must have {ref.shape[-1]} columns to match {refname}, got {f.shape[-1]}")
    if f.dtype != ref.dtype:
        raise InputTypeError(f"{name} must have dtype {ref.dtype} to match {refname}, got {f.dtype}")
    if f.device != ref.device:
        raise InputError(f"{name} must be on device {ref.device} to match {refname}, got {f.device}")


def _check_lengths(name: str, lengths: object, points: torch.Tensor, pname: str) -> torch.Tensor | None:
    """Validate ``lengths: (B,)`` for ``points: (B, N, D)``; returns an int64 CPU tensor or None."""
    if lengths is None:
        return None
    if points.dim() != 3:
        raise ConfigError(f"{name} is only valid for batched (B, N, D) {pname}, got {pname} of shape {tuple(points.shape)}")
    if isinstance(lengths, torch.Tensor):
        if lengths.is_floating_point() or lengths.is_complex() or lengths.dtype == torch.bool:
            raise InputTypeError(f"{name} must be an integer tensor, got dtype {lengths.dtype}")
        lt = lengths.detach().to("cpu", torch.int64)
    else:
        try:
            lt = torch.as_tensor(lengths)
        except (TypeError, ValueError, RuntimeError) as err:
            raise InputTypeError(f"{name} must be a (B,) integer tensor or sequence, got {type(lengths).__name__}") from err
        if lt.is_floating_point() or lt.dtype == torch.bool:
            raise InputTypeError(f"{name} must contain integers, got dtype {lt.dtype}")
        lt = lt.to(torch.int64)
    b, n = points.shape[0], points.shape[1]
    if lt.shape != (b,):
        raise InputError(f"{name} must have shape ({b},) to match {pname}, got {tuple(lt.shape)}")
    if int(lt.max()) > n:
        i = int(lt.argmax())
        raise InputError(f"{name} must be at most {n} (the padded size of {pname}), got {int(lt[i])} at index {i}")
    if int(lt.min()) < 1:
        i = int(lt.argmin())
        raise InputError(f"{name}[{i}] is {int(lt[i])}: {pname}[{i}] is empty, expected at least one point")
    return lt


def _valid_mask(lengths: torch.Tensor | None, b: int, n: int, device: torch.device) -> torch.Tensor | None:
    """``(B, N)`` bool mask of real (non-padded) points, or None when all are real."""
    if lengths is None or bool((lengths == n).all()):
        return None
    return torch.arange(n, device=device)[None, :] < lengths.to(device)[:, None]


def _real_sizes(
    xl: torch.Tensor | None, yl: torch.Tensor | None, b: int, n: int, m: int
) -> Iterator[tuple[int, int, int]]:
    """``(i, n_i, m_i)`` for each cloud ``i < b``: its real point counts in ``x`` and ``y``."""
    for i in range(b):
        yield i, (n if xl is None else int(xl[i])), (m if yl is None else int(yl[i]))


def _check_finite(name: str, t: torch.Tensor, mask: torch.Tensor | None) -> None:
    """Raise if any real (non-padded) entry of ``t`` is NaN or inf."""
    t = t.detach()
    # fast path: one reduction; a finite sum means every entry is finite
    if bool(torch.isfinite(t.sum())):
        return
    bad = ~torch.isfinite(t)
    if mask is not None:
        bad = bad & mask[..., None]
    count = int(bad.sum())
    if count:
        raise NonFiniteError(f"{name} contains NaN or inf: {count} non-finite entries, expected all finite")


def _check_choice(name: str, value: object, choices: Sequence[str]) -> str:
    if value not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(repr(c) for c in choices)}, got {value!r}")
    return value  # type: ignore[return-value]


def _check_chunk_size(chunk_size: int | None) -> int:
    if chunk_size is None:
        return DEFAULT_CHUNK_SIZE
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise ConfigError(f"chunk_size must be a positive int or None, got {chunk_size!r}")
    return chunk_size


def _prepare(
    x: object,
    y: object,
    x_lengths: object,
    y_lengths: object,
    *,
    xname: str = "x",
    yname: str = "y",
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None, torch.Tensor | None, bool]:
    """Validate a pair and lift it to batched form.

    Returns ``(x3, y3, x_lengths, y_lengths, batched)`` with ``x3: (B, N, D)``,
    ``y3: (B, M, D)`` and lengths as int64 CPU tensors (or None = full).
    """
    x, y = _check_pair(x, y, xname=xname, yname=yname)
    xl = _check_lengths(f"{xname}_lengths", x_lengths, x, xname)
    yl = _check_lengths(f"{yname}_lengths", y_lengths, y, yname)
    batched = x.dim() == 3
    x3 = x if batched else x.unsqueeze(0)
    y3 = y if batched else y.unsqueeze(0)
    _check_finite(xname, x3, _valid_mask(xl, x3.shape[0], x3.shape[1], x3.device))
    _check_finite(yname, y3, _valid_mask(yl, y3.shape[0], y3.shape[1], y3.device))
    return x3, y3, xl, yl, batched


# --------------------------------------------------------------------------- back ends


_HASH_MULTIPLIER = np.uint64(0x9E3779B97F4A7C15)  # odd 64-bit constant (golden ratio)


def _row_hash(p: np.ndarray) -> np.ndarray:
    """``(n,)`` uint64 hash of each row's float64 bits: equal rows always hash equal.

    Integer arithmetic only (no BLAS, no rounding); ``-0.0`` counts as ``0.0``.
    """
    bits = np.ascontiguousarray(p + 0.0, dtype=np.float64).view(np.uint64)
    h = np.zeros(p.shape[0], dtype=np.uint64)
    with np.errstate(over="ignore"):
        for j in range(bits.shape[1]):
            h = (h ^ bits[:, j]) * _HASH_MULTIPLIER
    return h


def _unique_rows(p: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Collapse exact duplicate rows of ``p: (n, D)``; None if there are none.

    Returns ``(first, inverse)``: ``first: (u,)`` the index of each distinct
    row's first occurrence, increasing (so distinct rows keep their original
    order and "smallest index" means the same before and after), and
    ``inverse: (n,)`` the position in ``first`` of every row's copy.
    """
    if p.shape[0] < 2:
        return None
    h = np.sort(_row_hash(p))
    if not (h[1:] == h[:-1]).any():  # exact: duplicates would share a hash
        return None
    q = p + 0.0
    order = np.lexsort(q.T[::-1])  # stable: equal rows keep increasing original index
    s = q[order]
    same = np.all(s[1:] == s[:-1], axis=1)
    if not same.any():
        return None
    start = np.concatenate(([True], ~same))
    group = np.cumsum(start) - 1  # group id of each sorted row
    first_by_group = order[start]  # lexicographic group order
    rank = np.argsort(first_by_group, kind="stable")  # groups by first occurrence
    pos = np.empty_like(rank)
    pos[rank] = np.arange(rank.shape[0])
    inverse = np.empty(p.shape[0], dtype=np.int64)
    inverse[order] = pos[group]
    return first_by_group[rank], inverse


def _kdtree_idx(x: torch.Tensor, y: torch.Tensor, k: int) -> torch.Tensor:
    """``(n, k)`` int64 indices of the k nearest rows of ``y`` for each row of ``x`` (KD-tree)."""
    from scipy.spatial import cKDTree

    xn = x.detach().to("cpu", torch.float64).numpy()
    yn = y.detach().to("cpu", torch.float64).numpy()
    first = None
    if k == 1:
        dd = _unique_rows(yn)
        if dd is not None:
            first = dd[0]
            yn = yn[first]
    tree = cKDTree(yn, balanced_tree=False, compact_nodes=False)
    # threads only pay off for large queries (each call starts its own)
    workers = -1 if xn.shape[0] >= 20000 else 1
    if k == 1 and yn.shape[0] >= 2:
        ii = _kdtree_nearest_lowest(tree, xn, yn, workers)
    else:
        _, ii = tree.query(xn, k=k, workers=workers)
        ii = np.asarray(ii, dtype=np.int64).reshape(xn.shape[0], k)
    if first is not None:
        ii = first[ii]
    return torch.from_numpy(ii).to(x.device)


def _kdtree_nearest_lowest(tree: Any, xn: np.ndarray, yn: np.ndarray, workers: int) -> np.ndarray:
    """``(n, 1)`` nearest index, the smallest among distinct points at exactly the same distance.

    One query for two neighbours; only rows whose two distances are equal
    (recomputed here from differences, not trusted from the tree) look at
    every point within that distance.
    """
    _, ii = tree.query(xn, k=2, workers=workers)
    ii = np.asarray(ii, dtype=np.int64)
    d = ((xn[:, None, :] - yn[ii]) ** 2).sum(-1)  # (n, 2), float64 from differences
    out = np.where(d[:, 1] < d[:, 0], ii[:, 1], ii[:, 0])
    tied = np.flatnonzero(d[:, 0] == d[:, 1])
    if tied.size:
        dmin = d[tied, 0]
        # every candidate within the tied distance (a hair more, for the tree's own rounding)
        balls = tree.query_ball_point(xn[tied], np.sqrt(dmin) * (1 + 1e-12) + 1e-300, workers=workers)
        for row, cand, dm in zip(tied, balls, dmin):
            c = np.asarray(cand, dtype=np.int64)
            dc = ((xn[row] - yn[c]) ** 2).sum(-1)
            best = dc.min()
            out[row] = c[dc == best].min() if best <= dm else out[row]
    return out[:, None]


def _row_block(
    xi: torch.Tensor, y: torch.Tensor, bias: torch.Tensor, alpha: float, k: int, cy: int
) -> torch.Tensor:
    """Best ``k`` columns for one block of query rows, scanning ``y`` tile by tile; ``(rows, k)`` int64."""
    m = y.shape[0]
    if k == 1:
        best_v = torch.full((xi.shape[0],), -torch.inf, dtype=xi.dtype, device=xi.device)
        best_i = torch.zeros(xi.shape[0], dtype=torch.int64, device=xi.device)
        for j0 in range(0, m, cy):
            s = torch.addmm(bias[j0 : j0 + cy], xi, y[j0 : j0 + cy].T, alpha=alpha)
            v = s.amax(dim=1)  # values first (fast); indices only for the rows that improved
            # strict ">" keeps the earlier tile on ties; max(dim) returns the first maximum
            # (and is ~3x faster than argmax on the CPU)
            rows = (v > best_v).nonzero().squeeze(1)
            if rows.numel() == xi.shape[0]:
                best_v = v
                best_i = s.max(dim=1).indices + j0
            elif rows.numel():
                best_v[rows] = v[rows]
                best_i[rows] = s[rows].max(dim=1).indices + j0
        return best_i[:, None]
    best_v = torch.full((xi.shape[0], 0), -torch.inf, dtype=xi.dtype, device=xi.device)
    best_i = torch.zeros(xi.shape[0], 0, dtype=torch.int64, device=xi.device)
    for j0 in range(0, m, cy):
        s = torch.addmm(bias[j0 : j0 + cy], xi, y[j0 : j0 + cy].T, alpha=alpha)
        v, ii = s.topk(min(k, s.shape[1]), dim=1)
        cand_v = torch.cat([best_v, v], dim=1)
        cand_i = torch.cat([best_i, ii + j0], dim=1)
        best_v, sel = cand_v.topk(min(k, cand_v.shape[1]), dim=1)
        best_i = cand_i.gather(1, sel)
    return best_i


def _chunked_idx(x: torch.Tensor, y: torch.Tensor, k: int, *, inner: bool, chunk_size: int) -> torch.Tensor:
    """Exhaustive tiled search: ``(n, k)`` int64 indices maximising the score.

    Score is ``x.y`` when ``inner`` (unit vectors: cosine) else ``2 x.y - |y|^2``
    (the same order as ``-|x - y|^2``), computed on centred copies.

    On the CPU, blocks of query rows are shared among ``torch.get_num_threads()``
    Python threads, each running its (GIL-free) torch ops single-threaded for
    the duration of the search. Coarse-grained like this, a search does not
    stall at every op's thread barrier when the cores are shared with other
    work (measured 6x faster than intra-op threading on a busy 2-core machine).
    The thread setting is global in torch: other threads that run torch ops
    meanwhile see 1 thread until the search returns.
    """
    first = None
    if k == 1:  # duplicates of y: search the distinct rows, answer the first index (as the KD-tree path)
        dd = _unique_rows(y.detach().to("cpu", torch.float64).numpy())
        if dd is not None:
            first = torch.from_numpy(dd[0]).to(y.device)
            y = y[first]
    n, m = x.shape[0], y.shape[0]
    if inner:
        bias = torch.zeros(m, dtype=x.dtype, device=x.device)
        alpha = 1.0
    else:
        c = y.mean(dim=0)
        x = x - c
        y = y - c
        bias = -(y * y).sum(dim=1)
        alpha = 2.0
    cx = chunk_size
    cy = max(2 * chunk_size, k)
    starts = list(range(0, n, cx))
    out = torch.empty(n, k, dtype=torch.int64, device=x.device)

    def job(i0: int) -> None:
        out[i0 : i0 + cx] = _row_block(x[i0 : i0 + cx], y, bias, alpha, k, cy)

    if x.device.type != "cpu":
        for i0 in starts:
            job(i0)
    else:  # one thread per block of rows: the tiles' bytes (and near-tie choices) do not follow the thread count
        run_single_threaded([lambda i0=i0: job(i0) for i0 in starts])
    return out if first is None else first[out]


def _split(starts: list[int], parts: int) -> list[list[int]]:
    """Split ``starts`` into ``parts`` contiguous, ordered groups."""
    q, r = divmod(len(starts), parts)
    out, i = [], 0
    for p in range(parts):
        j = i + q + (1 if p < r else 0)
        out.append(starts[i:j])
        i = j
    return [g for g in out if g]


def _chunked_pair_idx(x: torch.Tensor, y: torch.Tensor, *, chunk_size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Euclidean 1-NN in both directions from one pass over the score tiles.

    Each tile holds ``-|x_i - y_j|^2`` (expanded, on centred copies); its row
    maxima update the ``x -> y`` search and its column maxima the ``y -> x``
    search, so a Chamfer distance costs one matmul pass instead of two. Ties go
    to the smallest index in both directions (strict improvement, first
    maximum, row blocks merged in order).

    Exact duplicate rows of either set are collapsed onto their first
    occurrence first (see the module docstring), so which copy wins never
    rests on the rounding of the tile's matmul.

    Returns:
        ``(idx_xy: (n,), idx_yx: (m,))`` int64.
    """
    ux = _unique_rows(x.detach().to("cpu", torch.float64).numpy())
    uy = _unique_rows(y.detach().to("cpu", torch.float64).numpy())
    if ux is None and uy is None:
        return _chunked_pair_idx_distinct(x, y, chunk_size=chunk_size)
    xs = x if ux is None else x[torch.from_numpy(ux[0]).to(x.device)]
    ys = y if uy is None else y[torch.from_numpy(uy[0]).to(y.device)]
    a, b = _chunked_pair_idx_distinct(xs, ys, chunk_size=chunk_size)
    # a: for each distinct x, an index into the distinct ys; b likewise the other way
    if uy is not None:
        a = torch.from_numpy(uy[0]).to(a.device)[a]
    if ux is not None:
        b = torch.from_numpy(ux[0]).to(b.device)[b]
        a = a[torch.from_numpy(ux[1]).to(a.device)]
    if uy is not None:
        b = b[torch.from_numpy(uy[1]).to(b.device)]
    return a, b


def _chunked_pair_idx_distinct(x: torch.Tensor, y: torch.Tensor, *, chunk_size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`_chunked_pair_idx` on sets without duplicate rows (ties: first maximum)."""
    n, m = x.shape[0], y.shape[0]
    c = y.mean(dim=0)
    x = x - c
    y = y - c
    xb = -(x * x).sum(dim=1)
    yb = -(y * y).sum(dim=1)
    cx = chunk_size
    cy = 2 * chunk_size
    starts = list(range(0, n, cx))
    idx_xy = torch.empty(n, dtype=torch.int64, device=x.device)

    def job(group: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
        col_v = torch.full((m,), -torch.inf, dtype=x.dtype, device=x.device)
        col_i = torch.zeros(m, dtype=torch.int64, device=x.device)
        for i0 in group:
            xi = x[i0 : i0 + cx]
            bx = xb[i0 : i0 + cx, None]
            best_v = torch.full((xi.shape[0],), -torch.inf, dtype=x.dtype, device=x.device)
            best_i = torch.zeros(xi.shape[0], dtype=torch.int64, device=x.device)
            for j0 in range(0, m, cy):
                s = torch.addmm(yb[j0 : j0 + cy], xi, y[j0 : j0 + cy].T, alpha=2.0).add_(bx)
                v = s.amax(dim=1)
                rows = (v > best_v).nonzero().squeeze(1)
                if rows.numel() == xi.shape[0]:
                    best_v = v
                    best_i = s.max(dim=1).indices + j0
                elif rows.numel():
                    best_v[rows] = v[rows]
                    best_i[rows] = s[rows].max(dim=1).indices + j0
                w = s.amax(dim=0)
                cv = col_v[j0 : j0 + cy]
                ci = col_i[j0 : j0 + cy]
                cols = (w > cv).nonzero().squeeze(1)
                if cols.numel() == s.shape[1]:
                    cv.copy_(w)
                    ci.copy_(s.T.contiguous().max(dim=1).indices + i0)
                elif cols.numel():
                    cv[cols] = w[cols]
                    ci[cols] = s.T[cols].max(dim=1).indices + i0
            idx_xy[i0 : i0 + cx] = best_i
        return col_v, col_i

    # each tile's scores are the same bytes in any group (one thread per group), and the merge keeps
    # the first maximum: the grouping (by thread count) does not change the result
    groups = _split(starts, min(torch.get_num_threads(), len(starts)))
    if x.device.type != "cpu":
        parts = [job(g) for g in groups]
    else:
        parts = run_single_threaded([lambda g=g: job(g) for g in groups])
    col_v, col_i = parts[0]
    for v, i in parts[1:]:  # later groups hold larger row indices: they win only when strictly better
        upd = v > col_v
        col_v = torch.where(upd, v, col_v)
        col_i = torch.where(upd, i, col_i)
    return idx_xy, col_i


def _resolve_method(method: str, x: torch.Tensor) -> str:
    if method != "auto":
        return method
    return "kdtree" if (x.device.type == "cpu" and x.shape[-1] <= KDTREE_MAX_DIM) else "bruteforce"


def _batched_pair_idx(
    x3: torch.Tensor,
    y3: torch.Tensor,
    xl: torch.Tensor | None,
    yl: torch.Tensor | None,
    *,
    method: str,
    chunk_size: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Euclidean 1-NN indices both ways for batched, validated inputs: ``(B, N, 1)`` and ``(B, M, 1)``.

    The chunked back end shares one pass of tiles between the two directions;
    the KD-tree runs one search per direction.
    """
    method = _resolve_method(method, x3)
    if method == "kdtree":
        return (
            _batched_idx(x3, y3, xl, yl, 1, cosine=False, method=method, chunk_size=chunk_size),
            _batched_idx(y3, x3, yl, xl, 1, cosine=False, method=method, chunk_size=chunk_size),
        )
    b, n, m = x3.shape[0], x3.shape[1], y3.shape[1]
    ix = torch.zeros(b, n, 1, dtype=torch.int64, device=x3.device)
    iy = torch.zeros(b, m, 1, dtype=torch.int64, device=x3.device)
    with torch.no_grad():
        for i, ni, mi in _real_sizes(xl, yl, b, n, m):
            a, c = _chunked_pair_idx(x3[i, :ni].detach(), y3[i, :mi].detach(), chunk_size=chunk_size)
            ix[i, :ni, 0] = a
            iy[i, :mi, 0] = c
    return ix, iy


def _search_idx(
    x: torch.Tensor,
    y: torch.Tensor,
    k: int,
    *,
    cosine: bool,
    method: str,
    chunk_size: int,
) -> torch.Tensor:
    """Indices (no grad) of the k nearest rows of ``y: (m, D)`` for ``x: (n, D)``; both unbatched, real rows only.

    For ``cosine`` the inputs must already be unit vectors (or zero).
    """
    with torch.no_grad():
        x = x.detach()
        y = y.detach()
        method = _resolve_method(method, x)
        if method == "kdtree":
            # on unit vectors the Euclidean nearest is the cosine nearest
            idx = _kdtree_idx(x, y, k)
        else:
            idx = _chunked_idx(x, y, k, inner=cosine, chunk_size=chunk_size)
        if k > 1:
            idx = _canonical_order(x, y, idx, cosine=cosine)
    return idx


def _canonical_order(x: torch.Tensor, y: torch.Tensor, idx: torch.Tensor, *, cosine: bool) -> torch.Tensor:
    """Sort each row of candidate indices by (exact distance, index)."""
    idx, _ = idx.sort(dim=1)
    nb = y[idx]  # (n, k, D)
    if cosine:
        d = 1.0 - (x[:, None, :] * nb).sum(-1)
    else:
        d = ((x[:, None, :] - nb) ** 2).sum(-1)
    order = d.argsort(dim=1, stable=True)
    return idx.gather(1, order)


def _safe_norm(sq: torch.Tensor) -> torch.Tensor:
    """``sqrt`` with a zero (sub)gradient at 0 instead of inf / NaN."""
    pos = sq > 0
    return torch.where(pos, torch.sqrt(torch.where(pos, sq, torch.ones_like(sq))), torch.zeros_like(sq))


def gather_points(y: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Differentiable gather of neighbours.

    Args:
        y: ``(B, M, D)`` points.
        idx: ``(B, N, k)`` int64 indices into ``y``'s point dimension.

    Returns:
        ``(B, N, k, D)`` tensor ``y[b, idx[b, i, j]]``; its backward is a
        scatter-add into ``y``'s gradient.
    """
    b, n, k = idx.shape
    d = y.shape[-1]
    flat = idx.reshape(b, n * k, 1).expand(b, n * k, d)
    return torch.gather(y, 1, flat).reshape(b, n, k, d)


def _batched_idx(
    x3: torch.Tensor,
    y3: torch.Tensor,
    xl: torch.Tensor | None,
    yl: torch.Tensor | None,
    k: int,
    *,
    cosine: bool,
    method: str,
    chunk_size: int,
) -> torch.Tensor:
    """``(B, N, k)`` indices for batched, validated inputs (padded rows get 0)."""
    b, n = x3.shape[0], x3.shape[1]
    m = y3.shape[1]
    idx = torch.zeros(b, n, k, dtype=torch.int64, device=x3.device)
    for i, ni, mi in _real_sizes(xl, yl, b, n, m):
        if k > mi:
            raise InputError(f"k must be at most the number of points in y[{i}] ({mi}), got {k}")
        idx[i, :ni] = _search_idx(x3[i, :ni], y3[i, :mi], k, cosine=cosine, method=method, chunk_size=chunk_size)
    return idx


def _distances(
    x3: torch.Tensor,
    y3: torch.Tensor,
    idx: torch.Tensor,
    mask: torch.Tensor | None,
    *,
    metric: str,
    squared: bool,
) -> torch.Tensor:
    """Differentiable ``(B, N, k)`` distances of ``x3`` to ``y3[idx]`` (padded rows 0).

    For ``metric="cosine"`` the inputs must already be normalised.
    """
    nb = gather_points(y3, idx)  # (B, N, k, D)
    if metric == "cosine":
        d = 1.0 - (x3[:, :, None, :] * nb).sum(-1)
    else:
        sq = ((x3[:, :, None, :] - nb) ** 2).sum(-1)
        d = sq if squared else _safe_norm(sq)
    if mask is not None:
        d = torch.where(mask[..., None], d, torch.zeros_like(d))
    return d


# --------------------------------------------------------------------------- public API


def nearest(
    x: torch.Tensor,
    y: torch.Tensor,
    k: int = 1,
    *,
    x_lengths: Lengths = None,
    y_lengths: Lengths = None,
    metric: str = "euclidean",
    squared: bool = False,
    method: str = "auto",
    chunk_size: int | None = None,
) -> NearestNeighbors:
    """Exact k nearest neighbours of each point of ``x`` among the points of ``y``.

    No ``N x M`` matrix is formed: the search (KD-tree or chunked exhaustive
    search, see the module docstring) runs without gradient, and the returned
    distances are recomputed by gathering the neighbours, so they are
    differentiable with respect to ``x`` and ``y``.

    Args:
        x: ``(N, D)`` or ``(B, N, D)`` float tensor of query points.
        y: ``(M, D)`` or ``(B, M, D)`` float tensor of reference points, same
            dtype, device and ``D`` as ``x``.
        k: number of neighbours, ``1 <= k <= M`` (per cloud).
        x_lengths: optional ``(B,)`` int tensor: the number of real points of
            each cloud of ``x`` (the rest is padding). Batched input only.
        y_lengths: optional ``(B,)`` int tensor, likewise for ``y``.
        metric: ``"euclidean"`` or ``"cosine"`` (nearest by cosine similarity;
            vectors are normalised with ``eps = 1e-12``, so a zero vector has
            cosine 0 with everything).
        squared: return squared Euclidean distances (``metric="euclidean"`` only).
        method: ``"auto"``, ``"kdtree"`` or ``"bruteforce"`` (chunked).
        chunk_size: query rows per tile of the chunked search (tiles are
            ``chunk_size x 2 * chunk_size``); default 1024.

    Returns:
        :class:`NearestNeighbors` ``(dists, idx)``, each ``(N, k)`` (or
        ``(B, N, k)``), sorted by increasing distance. ``dists`` is the
        Euclidean distance (squared if ``squared``) or ``1 - cos``.

    Raises:
        InputTypeError: non-tensor input, non-float dtype, or dtypes that differ (a ``TypeError``).
        InputError: bad shapes, mismatched ``D`` or batch size, empty sets,
            NaN / inf, different devices, bad lengths, ``k`` out of range.
    """
    _check_choice("metric", metric, _METRICS)
    _check_choice("method", method, _METHODS)
    chunk = _check_chunk_size(chunk_size)
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ConfigError(f"k must be a positive int, got {k!r}")
    if squared and metric != "euclidean":
        raise ConfigError(f"squared=True needs metric='euclidean', got metric={metric!r}")
    x3, y3, xl, yl, batched = _prepare(x, y, x_lengths, y_lengths)
    if k > y3.shape[1]:
        raise InputError(f"k must be at most the number of points in y ({y3.shape[1]}), got {k}")
    cosine = metric == "cosine"
    if cosine:
        x3 = F.normalize(x3, dim=-1, eps=_NORMALIZE_EPS)
        y3 = F.normalize(y3, dim=-1, eps=_NORMALIZE_EPS)
    idx = _batched_idx(x3, y3, xl, yl, k, cosine=cosine, method=method, chunk_size=chunk)
    mask = _valid_mask(xl, x3.shape[0], x3.shape[1], x3.device)
    d = _distances(x3, y3, idx, mask, metric=metric, squared=squared)
    if not batched:
        d, idx = d[0], idx[0]
    return NearestNeighbors(d, idx)


class _PairModule(nn.Module):
    """Base of the thin modules around a function ``f(x, y, *, x_lengths, y_lengths, **options)``.

    A subclass sets ``_function`` (a ``staticmethod``) and ``_choices``: the
    options with a fixed set of allowed values, as ``(name, allowed)`` pairs.
    ``__init__`` checks those (in that order), then ``method`` and
    ``chunk_size``, and keeps every option as an attribute; :meth:`forward`
    passes their current values on.
    """

    _function: Callable[..., Any]
    _choices: tuple[tuple[str, Sequence[str]], ...] = ()

    def __init__(self, **options: Any) -> None:
        super().__init__()
        for name, allowed in self._choices:
            _check_choice(name, options[name], allowed)
        _check_choice("method", options["method"], _METHODS)
        _check_chunk_size(options["chunk_size"])
        self._option_names = tuple(options)
        for name, value in options.items():
            setattr(self, name, value)

    def forward(self, x: torch.Tensor, y: torch.Tensor, x_lengths: Lengths = None, y_lengths: Lengths = None) -> Any:
        """Args / Returns as the function named in the class docstring."""
        options = {name: getattr(self, name) for name in self._option_names}
        return self._function(x, y, x_lengths=x_lengths, y_lengths=y_lengths, **options)


class NearestNeighborSearch(_PairModule):
    """Thin module around :func:`nearest` (holds the search options).

    Args:
        k: number of neighbours.
        metric: ``"euclidean"`` or ``"cosine"``.
        squared: squared Euclidean distances.
        method: ``"auto"``, ``"kdtree"`` or ``"bruteforce"``.
        chunk_size: query rows per tile of the chunked search.
    """

    _function = staticmethod(nearest)
    _choices = (("metric", _METRICS),)

    def __init__(
        self,
        k: int = 1,
        *,
        metric: str = "euclidean",
        squared: bool = False,
        method: str = "auto",
        chunk_size: int | None = None,
    ) -> None:
        super().__init__(k=k, metric=metric, squared=squared, method=method, chunk_size=chunk_size)
