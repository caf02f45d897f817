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
- **Matmuls with a point dimension** (``(N, K) @ (K, M)``): which rows or
  columns a thread gets decides which of MKL's kernels (the main one or an edge
  one, with another order of adds) computes them. With MKL's AVX-512 kernels
  this happened not to matter for the shapes of a run; with its AVX2 kernels
  (an AVX2 CPU, or ``MKL_ENABLE_INSTRUCTIONS=AVX2``) ``(N, 27) @ (27, 64)``,
  ``(N, 3) @ (3, 64)`` or ``(57, 256) @ (256, 4608)`` change in the last bit
  between 1 and 2 threads. MKL's *strict CNR mode* (conditional numerical
  reproducibility) makes ``?gemm`` give the same bytes at any thread count on
  its AVX2 and AVX-512 branches (Intel's reproducibility conditions): importing
  pointstyle turns it on (:func:`enable_strict_cnr`). MKL takes the mode only
  before its first computation; if torch computed something first, deterministic
  runs fall back to one thread (:func:`blas_thread_deterministic`). Tried and
  dropped: one-thread tiles in Python threads (right after a multi-threaded op,
  OpenMP's idle team spins on the second core: 1.6x slower end to end).
- **A lone ``bmm`` entry** (a Gram of at most 512 rows): MKL's batched gemm is
  not among the strict-CNR routines and splits a lone entry's inner dimension
  by thread; :func:`det_bmm` runs a short batch on one thread.

Ops found thread-count independent (checked at 1 to 3 threads, with MKL's
AVX-512 and AVX2 kernels; the determinism tests run both): gathers and
``index_select``/``index_add_``, ``scatter_add`` along a permutation (the
backward of a sort's gather), sparse CSR times dense, ``bmm`` over four or more
blocks, reductions to many outputs, elementwise arithmetic, ``sqrt``, ``tanh``,
``exp``, ``lerp``, ``addcmul``/``addcdiv``.

``torch.use_deterministic_algorithms(True)`` makes the indexing backward serial,
but covers none of the other three.
"""

from __future__ import annotations

import ctypes
import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import Callable, Iterator, Optional, Sequence, TypeVar

import torch
import torch.nn.functional as F

__all__ = ["BLOCK", "CHUNK", "det_sum", "det_mean", "det_dot", "det_gram", "det_bmm", "det_silu",
           "gather_rows", "run_single_threaded", "single_threaded_ops",
           "enable_strict_cnr", "blas_thread_deterministic"]

#: elements per block of a thread-count independent reduction
BLOCK = 8192
#: elements per chunk of a thread-count independent elementwise op (a multiple of
#: 2 x 64 bytes of any dtype, and below torch's parallel grain size of 32768)
CHUNK = 16384
#: rows per block of :func:`det_gram`
GRAM_ROWS = 512
#: a batch this short runs :func:`det_bmm` on one thread
BMM_MIN_BATCH = 4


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
    last); each block's ``(C, C)`` product is one :func:`det_bmm` entry (a short
    batch runs on one thread: MKL's AVX2 kernels split the inner dimension of a
    lone entry), and the blocks are summed with :func:`det_sum`. Differentiable.
    """
    n, c = f.shape[-2], f.shape[-1]
    lead = f.shape[:-2]
    m = max(1, -(-n // GRAM_ROWS))
    fp = F.pad(f, (0, 0, 0, m * GRAM_ROWS - n)).reshape(-1, GRAM_ROWS, c)
    blocks = det_bmm(fp.transpose(1, 2), fp).reshape(*lead, m, c, c)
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


@contextmanager
def single_threaded_ops() -> Iterator[None]:
    """Run torch ops (and MKL) on one thread inside the block; the previous count is restored.

    The setting is global in torch: other threads running torch ops meanwhile see 1 thread too.
    """
    prev = torch.get_num_threads()
    if prev == 1:
        yield
        return
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(prev)


T = TypeVar("T")
_POOLS: dict[int, ThreadPoolExecutor] = {}


def _pool(workers: int) -> ThreadPoolExecutor:
    if workers not in _POOLS:
        _POOLS[workers] = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="pointstyle-det")
    return _POOLS[workers]


def run_single_threaded(jobs: Sequence[Callable[[], T]]) -> list[T]:
    """Run ``jobs`` with torch (and MKL) on one thread each; their results, in order.

    The jobs are cut into ``torch.get_num_threads()`` contiguous groups, one per
    Python thread (torch ops release the GIL), so the work still uses every
    core, but each job's bytes are those of a one-thread run, whatever the
    thread count and whichever group it falls in. Each worker sets its own
    thread count too: OpenMP's count is per OS thread, and a new thread starts
    from ``OMP_NUM_THREADS``.
    """
    workers = min(torch.get_num_threads(), len(jobs))
    with single_threaded_ops():
        if workers <= 1:
            return [job() for job in jobs]

        def group(part: Sequence[Callable[[], T]]) -> list[T]:
            # unconditionally: torch's own count is global (already 1 here), but OpenMP's and
            # MKL's are per OS thread, and a worker's start from OMP_NUM_THREADS and the cores
            torch.set_num_threads(1)
            return [job() for job in part]

        q, r = divmod(len(jobs), workers)
        bounds = [p * q + min(p, r) for p in range(workers + 1)]
        parts = [jobs[bounds[p]:bounds[p + 1]] for p in range(workers)]
        return [x for f in [_pool(workers).submit(group, part) for part in parts] for x in f.result()]


class _OneThreadBmm(torch.autograd.Function):
    @staticmethod
    def forward(ctx, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        ctx.save_for_backward(a, b)
        with single_threaded_ops():
            return torch.bmm(a, b)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad: torch.Tensor):  # type: ignore[override]
        a, b = ctx.saved_tensors
        with single_threaded_ops():
            ga = torch.bmm(grad, b.transpose(1, 2)) if ctx.needs_input_grad[0] else None
            gb = torch.bmm(a.transpose(1, 2), grad) if ctx.needs_input_grad[1] else None
        return ga, gb


def det_bmm(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``torch.bmm(a, b)`` of ``(B, N, K)`` and ``(B, K, M)``, the same bytes at any thread count.

    With fewer entries than :data:`BMM_MIN_BATCH` the product (and its gradient)
    runs on one thread (MKL's AVX2 gemm splits a lone entry's inner dimension by
    thread); a longer batch is torch's ``bmm``, which shares whole entries among
    the threads (checked at 1 to 3 threads with MKL's AVX-512 and AVX2 kernels).
    Differentiable.
    """
    if a.device.type != "cpu" or a.shape[0] >= BMM_MIN_BATCH:
        return torch.bmm(a, b)
    if torch.is_grad_enabled() and (a.requires_grad or b.requires_grad):
        return _OneThreadBmm.apply(a, b)
    with single_threaded_ops():
        return torch.bmm(a, b)


# ------------------------------------------------------------------ MKL's strict CNR mode

_MKL_CBWR_AUTO = 2
_MKL_CBWR_STRICT = 0x10000
_MKL_CBWR_ALL = -1
_STRICT: Optional[bool] = None


def _mkl_cbwr() -> Optional[tuple]:
    """MKL's ``cbwr`` getter and setter in torch's own (static) MKL, or None where torch has no MKL."""
    if not torch.backends.mkl.is_available():
        return None
    try:
        lib = ctypes.CDLL(os.path.join(os.path.dirname(torch.__file__), "lib", "libtorch_cpu.so"))
        get, put = lib.mkl_serv_cbwr_get, lib.mkl_serv_cbwr_set
    except (OSError, AttributeError):
        return None
    get.restype = put.restype = ctypes.c_int
    get.argtypes = put.argtypes = [ctypes.c_int]
    return get, put


def enable_strict_cnr() -> bool:
    """Ask torch's MKL for strict conditional numerical reproducibility; True if it is on.

    In strict CNR mode MKL's ``?gemm`` gives the same bytes at any thread count
    (on its AVX2 and AVX-512 branches, the ones it picks on x86-64 today), at
    about the same speed. MKL takes the mode only before its first computation
    in the process, so ``import pointstyle`` asks for it at once; a user's own
    ``MKL_CBWR`` setting is kept (and counts if it is strict). Without MKL (other
    builds of torch) this returns True: nothing to ask for.
    """
    global _STRICT
    if _STRICT is not None:
        return _STRICT
    api = _mkl_cbwr()
    if api is None:
        _STRICT = True
        return True
    get, put = api
    if get(_MKL_CBWR_ALL) & _MKL_CBWR_STRICT:
        _STRICT = True
    elif os.environ.get("MKL_CBWR"):  # the user chose a mode: do not override it
        _STRICT = False
    else:
        _STRICT = put(_MKL_CBWR_AUTO | _MKL_CBWR_STRICT) == 0
    return _STRICT


def blas_thread_deterministic() -> bool:
    """True where torch's matmuls give the same bytes at any thread count (strict CNR is on, or no MKL)."""
    return enable_strict_cnr()
