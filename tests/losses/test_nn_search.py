"""Exact nearest-neighbour search vs a dense brute force: indices, distances, gradients, ties, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from pointstyle.errors import ConfigError, InputError, InputTypeError, NonFiniteError
from pointstyle.losses import NearestNeighborSearch, chamfer_distance, gather_points, nearest

import _pointstyle_tests_losses_reference as ref  # registered by conftest.py


SIZES = [(1, 1), (1, 6), (7, 3), (40, 65), (130, 257)]
DIMS = [3, 16, 64]
# small chunk sizes exercise the tile merging (several row and column tiles)
METHODS = [("kdtree", None), ("bruteforce", None), ("bruteforce", 4), ("bruteforce", 33)]


@pytest.mark.parametrize("n,m", SIZES)
@pytest.mark.parametrize("d", DIMS)
@pytest.mark.parametrize("method,chunk", METHODS)
def test_matches_dense_reference(n, m, d, method, chunk):
    x = ref.rand(n, d, seed=n * 1000 + m + d)
    y = ref.rand(m, d, seed=n + m * 1000 + d)
    for k in sorted({1, min(3, m)}):
        got = nearest(x, y, k, method=method, chunk_size=chunk)
        want_d, want_i = ref.ref_nearest(x, y, k)
        assert got.idx.shape == (n, k) and got.idx.dtype == torch.int64
        assert torch.equal(got.idx, want_i)
        torch.testing.assert_close(got.dists, want_d)


@pytest.mark.parametrize("d", DIMS)
@pytest.mark.parametrize("method", ["kdtree", "bruteforce"])
def test_gradients_match_reference(d, method):
    x = ref.rand(37, d, seed=1).requires_grad_()
    y = ref.rand(29, d, seed=2).requires_grad_()
    w = ref.rand(37, 2, seed=3)
    (nearest(x, y, 2, method=method, chunk_size=8).dists * w).sum().backward()
    gx, gy = x.grad.clone(), y.grad.clone()
    x.grad = y.grad = None
    (ref.ref_nearest(x, y, 2)[0] * w).sum().backward()
    torch.testing.assert_close(gx, x.grad)
    torch.testing.assert_close(gy, y.grad)


@pytest.mark.parametrize("method", ["auto", "bruteforce"])
def test_batched_uneven_lengths(method):
    b, n, m, d = 3, 20, 17, 3
    x = ref.rand(b, n, d, seed=4)
    y = ref.rand(b, m, d, seed=5)
    xl = torch.tensor([20, 5, 1])
    yl = torch.tensor([3, 17, 9])
    x[1, 5:] = 1e6  # padding must never be searched or returned
    y[0, 3:] = -1e6
    got = nearest(x, y, 2, x_lengths=xl, y_lengths=yl, method=method, chunk_size=4)
    assert got.idx.shape == (b, n, 2)
    for i in range(b):
        nx, my = int(xl[i]), int(yl[i])
        want_d, want_i = ref.ref_nearest(x[i, :nx], y[i, :my], 2)
        assert torch.equal(got.idx[i, :nx], want_i)
        torch.testing.assert_close(got.dists[i, :nx], want_d)
        assert (got.idx[i, nx:] == 0).all() and (got.dists[i, nx:] == 0).all()


def test_lengths_as_list_and_full():
    x = ref.rand(2, 6, 3, seed=6)
    y = ref.rand(2, 5, 3, seed=7)
    a = nearest(x, y, x_lengths=[6, 6], y_lengths=[5, 5])
    b = nearest(x, y)
    assert torch.equal(a.idx, b.idx)


@pytest.mark.parametrize("method", ["kdtree", "bruteforce"])
@pytest.mark.parametrize("d", [3, 16])
def test_duplicates_resolve_to_smallest_index(method, d):
    base = ref.rand(25, d, seed=8)
    y = torch.cat([base, base, base])  # every point three times
    x = torch.cat([ref.rand(30, d, seed=9), base])
    got = nearest(x, y, 1, method=method, chunk_size=4)
    assert (got.idx < 25).all()
    torch.testing.assert_close(got.idx[30:, 0], torch.arange(25))
    got3 = nearest(base, y, 3, method=method, chunk_size=4)
    want = torch.stack([torch.arange(25), torch.arange(25) + 25, torch.arange(25) + 50], dim=1)
    assert torch.equal(got3.idx, want)
    assert (got3.dists == 0).all()


def test_equidistant_ties_bruteforce_first_index():
    x = torch.zeros(1, 3, dtype=torch.float64)
    y = torch.tensor([[0.0, 0, 2], [1.0, 0, 0], [-1.0, 0, 0], [0.0, 1, 0]], dtype=torch.float64)
    assert nearest(x, y, method="bruteforce").idx.item() == 1
    assert nearest(x, y, 3, method="bruteforce").idx.tolist() == [[1, 2, 3]]
    assert nearest(x, y, 3, method="kdtree").idx.tolist() == [[1, 2, 3]]


def _shuffled_copies(n: int, d: int, copies: int, *, seed: int) -> torch.Tensor:
    """``n`` separated points, each ``copies`` times, in a seeded random order."""
    base = ref.separated(n, d, seed=seed)
    y = torch.cat([base] * copies)
    return y[torch.randperm(y.shape[0], generator=torch.Generator().manual_seed(seed))]


def _first_copy(y: torch.Tensor, idx: torch.Tensor) -> list[int]:
    return [int((y == y[j]).all(dim=1).nonzero()[0]) for j in idx.tolist()]


def _pair_indices(x: torch.Tensor, y: torch.Tensor, method: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Which point each side of a Chamfer distance uses, read from the gradients of one-hot weights."""
    xg, yg = x.clone().requires_grad_(), y.clone().requires_grad_()
    dx, dy = chamfer_distance(xg, yg, reduction="none", method=method, squared=True, chunk_size=4)
    # d/dy of sum_i |x_i - y_j(i)|^2 weighted by w_i: only y_j(i) gets -2 w_i (x_i - y_j)
    wx = torch.arange(1, x.shape[0] + 1, dtype=x.dtype)
    wy = torch.arange(1, y.shape[0] + 1, dtype=y.dtype)
    gy = torch.autograd.grad((dx * wx).sum(), yg)[0]
    gx = torch.autograd.grad((dy * wy).sum(), xg)[0]
    return gy, gx


class _BlasLikeRounding:
    """``torch.addmm`` that rounds each output column a little differently, as some BLAS kernels do.

    MKL's AVX2 kernels give bit-different dot products for the same column at
    another place in a tile; this makes that happen on every machine (one part
    in 1e12 per column position, far below any real distance gap here).
    """

    def __init__(self) -> None:
        self.orig = torch.addmm

    def __call__(self, bias, a, b, **kw):
        out = self.orig(bias, a, b, **kw)
        wobble = 1e-12 * (torch.arange(out.shape[1], dtype=out.dtype) % 5)
        return out + wobble * out.abs()


@pytest.mark.parametrize("d", [3, 16])
def test_duplicates_go_to_the_first_copy_whatever_the_blas_rounds(monkeypatch, d):
    y = _shuffled_copies(40, d, 3, seed=40 + d)
    x = torch.cat([ref.rand(60, d, seed=41) * 3, y[:20]])
    want = ref.ref_nearest(x, y)[1]
    gy_want, gx_want = _pair_indices(x, y, "kdtree")
    monkeypatch.setattr(torch, "addmm", _BlasLikeRounding())
    for method in ("bruteforce", "kdtree"):
        got = nearest(x, y, method=method, chunk_size=4)
        assert torch.equal(got.idx, want), method
        assert got.idx[:, 0].tolist() == _first_copy(y, got.idx[:, 0])
    # Chamfer's shared pass: both directions (duplicates in y, and in x: y's copies of x)
    xx = torch.cat([x, x[:7]])
    gy, gx = _pair_indices(xx, y, "bruteforce")
    gy_k, gx_k = _pair_indices(xx, y, "kdtree")
    torch.testing.assert_close(gy, gy_k, rtol=0, atol=0)
    torch.testing.assert_close(gx, gx_k, rtol=0, atol=0)
    # and the duplicate copies of x that are not first receive nothing from y's side
    assert (gx[x.shape[0]:] == 0).all()
    gy0, gx0 = _pair_indices(x, y, "bruteforce")
    torch.testing.assert_close(gy0, gy_want, rtol=0, atol=0)
    torch.testing.assert_close(gx0, gx_want, rtol=0, atol=0)


class _TiesReversed:
    """A ``cKDTree`` stand-in that lists tied neighbours last index first (scipy's order is unspecified)."""

    from scipy.spatial import cKDTree as _real

    def __init__(self, data, **kw):
        self._tree = self._real(data, **kw)
        self._data = np.asarray(data)

    def query(self, x, k=1, **kw):
        d, i = self._tree.query(x, k=max(k, 8) if k > 1 else k, **kw)
        d, i = np.atleast_2d(d), np.atleast_2d(i)
        order = np.lexsort((-i, d), axis=1)  # by distance, then by *decreasing* index
        d, i = np.take_along_axis(d, order, 1)[:, :k], np.take_along_axis(i, order, 1)[:, :k]
        return (d, i) if k > 1 else (d[:, 0], i[:, 0])

    def query_ball_point(self, x, r, **kw):
        return [list(reversed(sorted(c))) for c in self._tree.query_ball_point(x, r, **kw)]


def _grid(n: int, d: int, *, seed: int) -> torch.Tensor:
    """Every point of the integer grid ``{0..n-1}^d``, in a seeded random order."""
    g = torch.stack(torch.meshgrid(*[torch.arange(n, dtype=torch.float64)] * d, indexing="ij"), -1).reshape(-1, d)
    return g[torch.randperm(g.shape[0], generator=torch.Generator().manual_seed(seed))]


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_equidistant_distinct_points_give_the_smallest_index_in_every_back_end(monkeypatch, dtype):
    """Half-integer queries on an integer grid are tied between 2, 4 or 8 grid points."""
    y = _grid(4, 3, seed=5).to(dtype)
    x = (_grid(3, 3, seed=6) + torch.tensor([0.5, 0.0, 0.5])).to(dtype)
    x = torch.cat([x, _grid(3, 3, seed=7).to(dtype) + 0.5, y[:9] + torch.tensor([0.5, 0, 0], dtype=dtype)])
    want = ref.ref_nearest(x, y)[1]
    dd = ref.pairwise(x, y).sort(dim=1).values
    assert (dd[:, 1] == dd[:, 0]).sum() >= 54  # the grid's midpoints and cell centres are ties
    for method in ("kdtree", "bruteforce"):
        assert torch.equal(nearest(x, y, method=method, chunk_size=4).idx, want), method
    import scipy.spatial

    monkeypatch.setattr(scipy.spatial, "cKDTree", _TiesReversed)
    assert torch.equal(nearest(x, y, method="kdtree").idx, want)
    gy, gx = _pair_indices(x, y, "bruteforce")
    gy_k, gx_k = _pair_indices(x, y, "kdtree")
    torch.testing.assert_close(gy, gy_k, rtol=0, atol=0)
    torch.testing.assert_close(gx, gx_k, rtol=0, atol=0)


def test_kdtree_duplicates_do_not_rest_on_scipy_order(monkeypatch):
    import scipy.spatial

    y = _shuffled_copies(30, 3, 4, seed=9)
    x = ref.rand(50, 3, seed=10) * 4
    want = ref.ref_nearest(x, y)[1]
    monkeypatch.setattr(scipy.spatial, "cKDTree", _TiesReversed)
    assert torch.equal(nearest(x, y, method="kdtree").idx, want)


def test_unique_rows_is_exact_and_keeps_first_occurrence_order():
    from pointstyle.losses.nn_search import _unique_rows

    p = np.array([[1.0, 2.0], [0.0, -0.0], [1.0, 2.0], [3.0, 1.0], [-0.0, 0.0], [1.0, 2.0 + 1e-16 * 4]])
    first, inverse = _unique_rows(p)
    assert first.tolist() == [0, 1, 3, 5]  # 2.0 + 4e-16 is another float: a distinct row
    assert inverse.tolist() == [0, 1, 0, 2, 1, 3]
    assert _unique_rows(np.eye(3)) is None


@pytest.mark.parametrize("method", ["kdtree", "bruteforce"])
def test_deterministic_and_dtype(method):
    for dtype in (torch.float32, torch.float64):
        x = ref.rand(200, 8, seed=10, dtype=dtype)
        y = torch.cat([ref.rand(100, 8, seed=11, dtype=dtype)] * 2)
        a = nearest(x, y, 4, method=method)
        b = nearest(x, y, 4, method=method)
        assert torch.equal(a.idx, b.idx) and torch.equal(a.dists, b.dists)
        assert a.dists.dtype == dtype


def test_float32_far_from_origin():
    """Centring keeps the matmul expansion accurate for xyz far from the origin."""
    x = ref.rand(300, 3, seed=12, dtype=torch.float32) + 1000.0
    y = ref.rand(400, 3, seed=13, dtype=torch.float32) + 1000.0
    a = nearest(x, y, method="bruteforce")
    b = nearest(x, y, method="kdtree")
    torch.testing.assert_close(a.dists, b.dists, rtol=0, atol=1e-3)


@pytest.mark.parametrize("method", ["kdtree", "bruteforce"])
def test_cosine_metric(method):
    x = ref.rand(50, 6, seed=14)
    y = ref.rand(70, 6, seed=15) * 5
    got = nearest(x, y, 2, metric="cosine", method=method, chunk_size=8)
    cos = ref._unit(x) @ ref._unit(y).T
    v, i = torch.sort(1 - cos, dim=1, stable=True)
    assert torch.equal(got.idx, i[:, :2])
    torch.testing.assert_close(got.dists, v[:, :2])


def test_squared_and_module_and_gather():
    x = ref.rand(10, 3, seed=16)
    y = ref.rand(12, 3, seed=17)
    a = nearest(x, y, 2)
    s = nearest(x, y, 2, squared=True)
    torch.testing.assert_close(s.dists, a.dists**2)
    m = NearestNeighborSearch(2)(x, y)
    assert torch.equal(m.idx, a.idx)
    g = gather_points(y[None], a.idx[None])[0]
    torch.testing.assert_close((x[:, None] - g).norm(dim=-1), a.dists)


def test_zero_distance_gradient_is_finite():
    x = ref.rand(5, 3, seed=18).requires_grad_()
    nearest(x, x.detach()).dists.sum().backward()
    assert torch.isfinite(x.grad).all() and (x.grad == 0).all()


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(1, 12),
    m=st.integers(1, 12),
    d=st.sampled_from([1, 2, 3, 9]),
    seed=st.integers(0, 2**16),
    grid=st.booleans(),
)
def test_property_kdtree_equals_bruteforce(n, m, d, seed, grid):
    x = ref.rand(n, d, seed=seed)
    y = ref.rand(m, d, seed=seed + 1)
    if grid:  # small integer grid: many exact ties and duplicates
        x, y = x.round(), y.round()
    a = nearest(x, y, method="kdtree")
    b = nearest(x, y, method="bruteforce", chunk_size=2)
    torch.testing.assert_close(a.dists, b.dists)
    # duplicates of y always resolve to the first occurrence
    for idx in (a.idx[:, 0], b.idx[:, 0]):
        first = [int((y == y[j]).all(dim=1).nonzero()[0]) for j in idx.tolist()]
        assert idx.tolist() == first


# --------------------------------------------------------------------------- errors


def _e(x, y, **kw):
    return lambda: nearest(x, y, **kw)


X3 = torch.zeros(4, 3)
ERRORS = [
    (_e([[0.0]], X3), InputTypeError, "x must be a torch.Tensor, got list"),
    (_e(torch.zeros(4, 3, dtype=torch.int64), X3), InputTypeError, "x must be a floating-point tensor, got dtype torch.int64"),
    (_e(X3, torch.zeros(4, 4)), InputError, "y must have 3 columns to match x, got 4"),
    (_e(X3, torch.zeros(4, 3, dtype=torch.float64)), InputTypeError, "y must have dtype torch.float32 to match x, got torch.float64"),
    (_e(torch.zeros(3), X3), InputError, r"x must have shape \(N, D\) or \(B, N, D\), got \(3,\)"),
    (_e(X3, torch.zeros(2, 4, 3)), InputError, r"y must have shape \(M, D\) to match x"),
    (_e(torch.zeros(2, 4, 3), torch.zeros(3, 4, 3)), InputError, "y must have batch size 2 to match x, got 3"),
    (_e(torch.zeros(0, 3), X3), InputError, r"x is empty: expected at least one point, got shape \(0, 3\)"),
    (_e(X3, torch.zeros(0, 3)), InputError, "y is empty"),
    (_e(torch.tensor([[0.0, float("nan"), 0]]), X3), NonFiniteError, "x contains NaN or inf: 1 non-finite entries"),
    (_e(X3, torch.tensor([[0.0, float("inf"), 0]])), NonFiniteError, "y contains NaN or inf"),
    (_e(X3, torch.zeros(4, 3, device="meta")), InputError, "y must be on device cpu to match x, got meta"),
    (_e(X3, X3, k=5), InputError, r"k must be at most the number of points in y \(4\), got 5"),
    (_e(X3, X3, k=0), ConfigError, "k must be a positive int, got 0"),
    (_e(X3, X3, method="ann"), ConfigError, "method must be one of 'auto', 'kdtree', 'bruteforce', got 'ann'"),
    (_e(X3, X3, metric="l1"), ConfigError, "metric must be one of"),
    (_e(X3, X3, metric="cosine", squared=True), ConfigError, "squared=True needs metric='euclidean'"),
    (_e(X3, X3, chunk_size=0), ConfigError, "chunk_size must be a positive int or None, got 0"),
    (_e(X3, X3, x_lengths=torch.tensor([4])), ConfigError, r"x_lengths is only valid for batched \(B, N, D\) x"),
    (_e(torch.zeros(2, 4, 3), torch.zeros(2, 4, 3), x_lengths=torch.tensor([4])), InputError,
     r"x_lengths must have shape \(2,\) to match x, got \(1,\)"),
    (_e(torch.zeros(2, 4, 3), torch.zeros(2, 4, 3), y_lengths=torch.tensor([4, 0])), InputError,
     r"y_lengths\[1\] is 0: y\[1\] is empty"),
    (_e(torch.zeros(2, 4, 3), torch.zeros(2, 4, 3), x_lengths=torch.tensor([5, 1])), InputError,
     r"x_lengths must be at most 4 \(the padded size of x\), got 5 at index 0"),
    (_e(torch.zeros(2, 4, 3), torch.zeros(2, 4, 3), x_lengths=torch.tensor([1.0, 2.0])), InputTypeError,
     "x_lengths must be an integer tensor"),
    (_e(torch.zeros(2, 4, 3), torch.zeros(2, 4, 3), y_lengths=torch.tensor([4, 2]), k=3), InputError,
     r"k must be at most the number of points in y\[1\] \(2\), got 3"),
]


@pytest.mark.parametrize("call,exc,msg", ERRORS)
def test_errors(call, exc, msg):
    with pytest.raises(exc, match=msg):
        call()


def test_nan_in_padding_is_ignored():
    x = torch.zeros(2, 4, 3)
    x[1, 2:] = float("nan")
    out = nearest(x, torch.zeros(2, 4, 3), x_lengths=torch.tensor([4, 2]))
    assert torch.isfinite(out.dists).all()


def test_threaded_row_blocks_match_kdtree_and_restore_threads():
    """Large enough (N * M >= 2^22) for the chunked search to share row blocks among threads."""
    x = ref.rand(2100, 5, seed=19)
    y = ref.rand(2050, 5, seed=20)
    prev = torch.get_num_threads()
    torch.set_num_threads(2)  # the row blocks go to 2 Python threads, each running single-threaded ops
    try:
        a = nearest(x, y, method="bruteforce", chunk_size=128)
        a3 = nearest(x, y, 3, method="bruteforce", chunk_size=128)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(prev)
    assert torch.equal(a.idx, nearest(x, y, method="kdtree").idx)
    assert torch.equal(a3.idx, nearest(x, y, 3, method="kdtree").idx)
