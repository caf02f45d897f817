"""Ops whose CPU results do not depend on the thread count, nor change from run to run.

Torch on the CPU is deterministic only at a fixed thread count, and not even
then for a few ops. On the path of a stylisation these were found (by
comparing every intermediate tensor and gradient of one step at 1 and 2
threads, and over repeated runs at 2):

- **Backward of advanced indexing** (``x[idx]`` with a tensor ``idx``): it is
  ``index_put_(accumulate=True)``, which for float32 on more than one thread
  adds with atomics, so the order of the sums, and the result, change from run
  to run. ``x.index_select(0, idx.reshape(-1))`` computes the same forward; its
  backward is ``index_add_``, which adds serially in index order.
  :func:`gather_rows` is that form.
- **Full reductions** (``t.sum()``, ``t.mean()`` to one number) of 32768
  elements or more are split into one partial sum per thread. A reduction with
  many outputs (``t.sum(-1)`` of a ``(rows, n)`` tensor) is split by rows, each
  row summed whole by one thread, so it does not depend on the thread count.
  :func:`det_sum` and :func:`det_mean` sum fixed blocks of :data:`BLOCK`
  elements as rows, then the row sums.
- **Elementwise ops with a transcendental function** (``silu``, ``sigmoid``,
  ``pow``): the vectorised kernel handles groups of 2 SIMD vectors and a scalar
  loop the rest; each thread's chunk ends in such a rest, and the scalar and
  vector ``exp`` differ in the last bit. :func:`det_silu` runs SiLU (forward and
  backward) over fixed chunks of :data:`CHUNK` elements (a multiple of every SIMD
  group, below torch's grain size, so each chunk runs on one thread): the result
  is bitwise that of ``torch.nn.functional.silu`` on one thread.
- **BLAS reductions over a long dimension**: MKL's ``dot`` splits above about
  8192 elements and ``gemm`` splits the inner dimension of ``F^T F`` when it is
  the point count. :func:`det_dot` is ``det_sum(a * b)``; :func:`det_gram` sums
  fixed blocks of rows (``bmm`` over the blocks, then :func:`det_sum`).

Ops found thread-count independent (checked at 1 to 4 threads): gathers and
``index_select``/``index_add_``, ``scatter_add`` along a permutation (the
backward of a sort's gather), matmuls whose inner dimension is a channel count
(at most a few hundred), ``bmm``, reductions to many outputs, elementwise
arithmetic, ``sqrt``, ``tanh``, ``exp``, ``lerp``, ``addcmul``/``addcdiv``.

``torch.use_deterministic_algorithms(True)`` makes the indexing backward serial,
but covers none of the other three.
"""

from __future__ import annotations

from typing import Optional

import torch
import torch.nn.functional as F

__all__ = ["BLOCK", "CHUNK", "det_sum", "det_mean", "det_dot", "det_gram", "det_silu", "gather_rows"]

#: elements per block of a thread-count independent reduction
BLOCK = 8192
#: elements per chunk of a thread-count independent elementwise op (a multiple of
#: 2 x 64 bytes of any dtype, and below torch's parallel grain size of 32768)
CHUNK = 16384
#: rows per block of :func:`det_gram`
GRAM_ROWS = 512


def det_sum(x: torch.Tensor, dim: Optional[int] = None) -> torch.Tensor:
    """``x.sum()`` (``dim=None``) or ``x.sum(dim)``, the same bytes at any thread count.

    The reduced dimension is cut into blocks of :data:`BLOCK` elements (the last
    one padded with zeros); each block is summed whole by one thread, then the
    block sums are summed. Differentiable.
    """
    if dim is None:
        x = x.reshape(-1)
        dim = 0
    x = x.movedim(dim, -1)
    n = x.shape[-1]
    if n <= BLOCK:
        return x.contiguous().sum(-1)
    m = -(-n // BLOCK)
    x = F.pad(x, (0, m * BLOCK - n)).contiguous()
    return x.reshape(*x.shape[:-1], m, BLOCK).sum(-1).sum(-1)


def det_mean(x: torch.Tensor, dim: Optional[int] = None) -> torch.Tensor:
    """``x.mean()`` or ``x.mean(dim)``, the same bytes at any thread count (see :func:`det_sum`)."""
    n = x.numel() if dim is None else x.shape[dim]
    return det_sum(x, dim) / n


def det_dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``a.dot(b)`` of 1-D tensors, the same bytes at any thread count."""
    return det_sum(a * b)


def det_gram(f: torch.Tensor) -> torch.Tensor:
    """``f^T f`` of ``f: (..., N, C)``, shape ``(..., C, C)``, the same bytes at any thread count.

    The ``N`` rows are cut into blocks of :data:`GRAM_ROWS` (zero rows pad the
    last); each block's ``(C, C)`` product is one ``bmm`` entry, and the blocks
    are summed with :func:`det_sum`. Differentiable.
    """
    n, c = f.shape[-2], f.shape[-1]
    lead = f.shape[:-2]
    m = max(1, -(-n // GRAM_ROWS))
    fp = F.pad(f, (0, 0, 0, m * GRAM_ROWS - n)).reshape(-1, GRAM_ROWS, c)
    blocks = torch.bmm(fp.transpose(1, 2), fp).reshape(*lead, m, c, c)
    return det_sum(blocks, dim=-3)


def gather_rows(x: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``x[index]`` for a long tensor ``index`` of any shape: ``(*index.shape, *x.shape[1:])``.

    The backward adds serially in index order (``index_add_``) instead of with
    the atomics of ``x[index]``'s backward, so gradients are the same bytes from
    run to run and at any thread count.
    """
    return x.index_select(0, index.reshape(-1)).reshape(*index.shape, *x.shape[1:])


def _chunked(fn, *xs: torch.Tensor) -> torch.Tensor:
    shape = xs[0].shape
    flat = [x.contiguous().view(-1) for x in xs]
    n = flat[0].numel()
    if n <= CHUNK:
        return fn(*flat).view(shape)
    out = torch.empty_like(flat[0])
    for s in range(0, n, CHUNK):
        out[s:s + CHUNK] = fn(*(t[s:s + CHUNK] for t in flat))
    return out.view(shape)


class _SiLU(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        ctx.save_for_backward(x)
        return _chunked(F.silu, x)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        (x,) = ctx.saved_tensors
        return _chunked(torch.ops.aten.silu_backward, grad, x)


def det_silu(x: torch.Tensor) -> torch.Tensor:
    """``torch.nn.functional.silu(x)`` with the bytes, value and gradient, it gives on one thread,
    at any thread count. (First derivatives only.)"""
    if not (x.requires_grad and torch.is_grad_enabled()):
        return _chunked(F.silu, x)
    return _SiLU.apply(x)
