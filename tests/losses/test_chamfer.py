"""Chamfer / Hausdorff vs dense brute force (values and gradients), gradcheck, properties, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from pointstyle.errors import ConfigError, InputError, InputTypeError, NonFiniteError
from pointstyle.losses import ChamferLoss, HausdorffLoss, chamfer_distance, chamfer_hausdorff, hausdorff_distance

import _pointstyle_tests_losses_reference as ref  # registered by conftest.py


SIZES = [(1, 1), (5, 9), (40, 33), (150, 210)]
DIMS = [3, 16, 64]
REDUCTIONS = ["mean", "sum", "max"]


@pytest.mark.parametrize("n,m", SIZES)
@pytest.mark.parametrize("d", DIMS)
@pytest.mark.parametrize("method", ["auto", "bruteforce"])
def test_chamfer_values_and_gradients(n, m, d, method):
    x = ref.rand(n, d, seed=n + 7 * m + d, grad=True)
    y = ref.rand(m, d, seed=3 * n + m + d, grad=True)
    for reduction in REDUCTIONS:
        for squared in (False, True):
            for one_sided in (False, True):
                kw = dict(reduction=reduction, squared=squared, one_sided=one_sided)
                ref.assert_same(lambda: chamfer_distance(x, y, method=method, chunk_size=16, **kw),
                             lambda: ref.ref_chamfer(x, y, **kw), x, y)


@pytest.mark.parametrize("n,m", SIZES)
@pytest.mark.parametrize("d", DIMS)
def test_hausdorff_values_and_gradients(n, m, d):
    x = ref.rand(n, d, seed=11 * n + m + d, grad=True)
    y = ref.rand(m, d, seed=n + 13 * m + d, grad=True)
    for squared in (False, True):
        for one_sided in (False, True):
            kw = dict(squared=squared, one_sided=one_sided)
            ref.assert_same(lambda: hausdorff_distance(x, y, **kw), lambda: ref.ref_hausdorff(x, y, **kw), x, y)


def test_paper_formulas_small_example():
    x = torch.tensor([[0.0, 0, 0], [1.0, 0, 0]])
    y = torch.tensor([[0.0, 0, 0], [0.0, 3, 0], [1.0, 1, 0]])
    # x -> y: 0, 1 ; y -> x: 0, 3, 1
    assert chamfer_distance(x, y, reduction="sum").item() == pytest.approx(5.0)
    assert chamfer_distance(x, y, reduction="mean").item() == pytest.approx(0.5 + 4.0 / 3.0)
    assert chamfer_distance(x, y, reduction="max").item() == pytest.approx(4.0)
    assert chamfer_distance(x, y, reduction="sum", squared=True).item() == pytest.approx(11.0)
    assert chamfer_distance(x, y, reduction="sum", one_sided=True).item() == pytest.approx(1.0)
    assert hausdorff_distance(x, y).item() == pytest.approx(3.0)
    assert hausdorff_distance(x, y, one_sided=True).item() == pytest.approx(1.0)
    dx, dy = chamfer_distance(x, y, reduction="none")
    torch.testing.assert_close(dx, torch.tensor([0.0, 1.0]))
    torch.testing.assert_close(dy, torch.tensor([0.0, 3.0, 1.0]))


@pytest.mark.parametrize("d", [3, 16])
@pytest.mark.parametrize("batch_reduction", ["mean", "sum", "max", "none"])
def test_batched_uneven_lengths(d, batch_reduction):
    b, n, m = 3, 30, 25
    x = ref.rand(b, n, d, seed=21, grad=True)
    y = ref.rand(b, m, d, seed=22, grad=True)
    xl, yl = torch.tensor([30, 7, 1]), torch.tensor([2, 25, 11])
    w = torch.arange(1.0, b + 1, dtype=torch.float64) if batch_reduction == "none" else torch.tensor(1.0)
    for reduction in REDUCTIONS:
        kw = dict(reduction=reduction, batch_reduction=batch_reduction)
        torch.testing.assert_close(chamfer_distance(x, y, x_lengths=xl, y_lengths=yl, **kw),
                                   ref.ref_chamfer(x, y, xl, yl, **kw))
        ref.assert_same(lambda: (chamfer_distance(x, y, x_lengths=xl, y_lengths=yl, **kw) * w).sum(),
                     lambda: (ref.ref_chamfer(x, y, xl, yl, **kw) * w).sum(), x, y)
    hk = dict(batch_reduction=batch_reduction)
    torch.testing.assert_close(
        hausdorff_distance(x, y, x_lengths=xl, y_lengths=yl, **hk), ref.ref_hausdorff(x, y, xl, yl, **hk)
    )
    g1 = ref.assert_same(lambda: (hausdorff_distance(x, y, x_lengths=xl, y_lengths=yl, **hk) * w).sum(),
                      lambda: (ref.ref_hausdorff(x, y, xl, yl, **hk) * w).sum(), x, y)
    # padded points get no gradient
    assert (g1[0][1, 7:] == 0).all() and (g1[1][0, 2:] == 0).all()


def test_reduction_none_shapes_batched():
    x = ref.rand(2, 6, 3, seed=23)
    y = ref.rand(2, 4, 3, seed=24)
    dx, dy = chamfer_distance(x, y, x_lengths=[6, 2], reduction="none")
    assert dx.shape == (2, 6) and dy.shape == (2, 4)
    assert (dx[1, 2:] == 0).all()
    assert chamfer_distance(x, y, reduction="none", one_sided=True).shape == (2, 6)
    assert chamfer_distance(x, y, batch_reduction="none").shape == (2,)
    assert hausdorff_distance(x, y, batch_reduction="none").shape == (2,)


def test_chamfer_hausdorff_matches_separate_calls():
    x = ref.rand(2, 50, 3, seed=25)
    y = ref.rand(2, 40, 3, seed=26)
    for reduction in REDUCTIONS:
        c, h = chamfer_hausdorff(x, y, x_lengths=[50, 9], reduction=reduction, batch_reduction="none")
        torch.testing.assert_close(
            c, chamfer_distance(x, y, x_lengths=[50, 9], reduction=reduction, batch_reduction="none")
        )
        torch.testing.assert_close(h, hausdorff_distance(x, y, x_lengths=[50, 9], batch_reduction="none"))


def test_modules_call_functions():
    x = ref.rand(20, 3, seed=27)
    y = ref.rand(15, 3, seed=28)
    torch.testing.assert_close(ChamferLoss(reduction="sum", squared=True)(x, y),
                               chamfer_distance(x, y, reduction="sum", squared=True))
    torch.testing.assert_close(HausdorffLoss(one_sided=True)(x, y), hausdorff_distance(x, y, one_sided=True))


def test_float32_follows_dtype():
    x = ref.rand(30, 3, seed=29, dtype=torch.float32, grad=True)
    y = ref.rand(20, 3, seed=30, dtype=torch.float32)
    c = chamfer_distance(x, y)
    assert c.dtype == torch.float32
    c.backward()
    assert x.grad.dtype == torch.float32


@pytest.mark.parametrize("d", [3, 16])
def test_gradcheck(d):
    x = ref.separated(6, d, seed=31).requires_grad_()
    y = (ref.separated(7, d, seed=32) + 0.1).requires_grad_()
    for kw in (dict(reduction="mean"), dict(reduction="sum", squared=True), dict(reduction="max"),
               dict(one_sided=True)):
        assert torch.autograd.gradcheck(lambda a, b: chamfer_distance(a, b, **kw), (x, y))
    assert torch.autograd.gradcheck(lambda a, b: hausdorff_distance(a, b), (x, y))
    xb = torch.stack([x.detach(), x.detach() * 0.5]).requires_grad_()
    yb = torch.stack([y.detach(), y.detach() * 2.0]).requires_grad_()
    assert torch.autograd.gradcheck(
        lambda a, b: chamfer_distance(a, b, x_lengths=[6, 4], y_lengths=[3, 7], batch_reduction="sum"), (xb, yb)
    )


# --------------------------------------------------------------------------- properties


def clouds(min_n=1, max_n=12):
    return st.integers(1, 4).flatmap(
        lambda d: st.tuples(
            hnp.arrays(np.float64, st.tuples(st.integers(min_n, max_n), st.just(d)),
                       elements=st.floats(-10, 10, allow_nan=False, allow_infinity=False)),
            hnp.arrays(np.float64, st.tuples(st.integers(min_n, max_n), st.just(d)),
                       elements=st.floats(-10, 10, allow_nan=False, allow_infinity=False)),
        )
    )


PROP = settings(max_examples=30, deadline=None)


@PROP
@given(xy=clouds(), method=st.sampled_from(["kdtree", "bruteforce"]))
def test_property_self_distance_zero(xy, method):
    x = torch.from_numpy(xy[0])
    for reduction in REDUCTIONS:
        v = chamfer_distance(x, x, reduction=reduction, method=method)
        if method == "kdtree":
            assert v.item() == 0.0
        else:  # the matmul expansion may pick a near-duplicate within rounding
            assert v.item() <= 1e-5
    assert hausdorff_distance(x, x, method=method).item() <= (0.0 if method == "kdtree" else 1e-5)


@PROP
@given(xy=clouds())
def test_property_symmetry_and_nonnegativity(xy):
    x, y = torch.from_numpy(xy[0]), torch.from_numpy(xy[1])
    for reduction in REDUCTIONS:
        a = chamfer_distance(x, y, reduction=reduction)
        b = chamfer_distance(y, x, reduction=reduction)
        torch.testing.assert_close(a, b)
        assert a.item() >= 0
    torch.testing.assert_close(hausdorff_distance(x, y), hausdorff_distance(y, x))


@PROP
@given(xy=clouds(), seed=st.integers(0, 1000))
def test_property_permutation_invariance(xy, seed):
    x, y = torch.from_numpy(xy[0]), torch.from_numpy(xy[1])
    g = torch.Generator().manual_seed(seed)
    px = x[torch.randperm(x.shape[0], generator=g)]
    py = y[torch.randperm(y.shape[0], generator=g)]
    for reduction in REDUCTIONS:
        torch.testing.assert_close(chamfer_distance(x, y, reduction=reduction),
                                   chamfer_distance(px, py, reduction=reduction))
    torch.testing.assert_close(hausdorff_distance(x, y), hausdorff_distance(px, py))


@PROP
@given(xy=clouds())
def test_property_hausdorff_bounds(xy):
    x, y = torch.from_numpy(xy[0]), torch.from_numpy(xy[1])
    h = hausdorff_distance(x, y).item()
    tol = 1e-12
    assert h >= chamfer_distance(x, y, one_sided=True).item() - tol
    assert h >= chamfer_distance(y, x, one_sided=True).item() - tol
    assert h >= hausdorff_distance(x, y, one_sided=True).item() - tol
    assert h <= chamfer_distance(x, y, reduction="max").item() + tol
    torch.testing.assert_close(hausdorff_distance(x, y, squared=True), torch.tensor(h * h, dtype=torch.float64))


@PROP
@given(xy=clouds(), frac=st.floats(0, 1))
def test_property_padding_does_not_matter(xy, frac):
    """A padded batch gives the per-cloud values, whatever the padding holds."""
    x, y = torch.from_numpy(xy[0]), torch.from_numpy(xy[1])
    n, d = x.shape
    nl = max(1, int(round(frac * n)))
    xb = torch.full((2, n, d), 123.0, dtype=torch.float64)
    xb[0] = x
    xb[1, :nl] = x[:nl]
    yb = torch.stack([y, y])
    got = chamfer_distance(xb, yb, x_lengths=[n, nl], batch_reduction="none")
    torch.testing.assert_close(got[0], chamfer_distance(x, y))
    torch.testing.assert_close(got[1], chamfer_distance(x[:nl], y))
    got_h = hausdorff_distance(xb, yb, x_lengths=[n, nl], batch_reduction="none")
    torch.testing.assert_close(got_h[1], hausdorff_distance(x[:nl], y))


# --------------------------------------------------------------------------- errors

X = torch.zeros(4, 3)


@pytest.mark.parametrize(
    "call,exc,msg",
    [
        (lambda: chamfer_distance(X, torch.zeros(4, 4)), InputError, "y must have 3 columns to match x, got 4"),
        (lambda: chamfer_distance(torch.zeros(0, 3), X), InputError, "x is empty"),
        (lambda: chamfer_distance(X, torch.full((2, 3), float("nan"))), NonFiniteError, "y contains NaN or inf"),
        (lambda: chamfer_distance(X.long(), X), InputTypeError, "x must be a floating-point tensor, got dtype torch.int64"),
        (lambda: chamfer_distance(X, X.to("meta")), InputError, "y must be on device cpu to match x, got meta"),
        (lambda: chamfer_distance(X, X, reduction="avg"), ConfigError,
         "reduction must be one of 'mean', 'sum', 'max', 'none', got 'avg'"),
        (lambda: chamfer_distance(X, X, batch_reduction="median"), ConfigError, "batch_reduction must be one of"),
        (lambda: hausdorff_distance(X, torch.zeros(4, 2)), InputError, "y must have 3 columns to match x, got 2"),
        (lambda: hausdorff_distance(torch.zeros(2, 4, 3), torch.zeros(2, 4, 3), y_lengths=[4, 0]), InputError,
         r"y_lengths\[1\] is 0"),
        (lambda: chamfer_hausdorff(X, X, reduction="none"), ConfigError, "reduction must be one of 'mean', 'sum', 'max'"),
        (lambda: ChamferLoss(reduction="bad"), ConfigError, "reduction must be one of"),
        (lambda: HausdorffLoss(method="fast"), ConfigError, "method must be one of"),
    ],
)
def test_errors(call, exc, msg):
    with pytest.raises(exc, match=msg):
        call()


def test_shared_pass_bruteforce_matches_kdtree():
    """The chunked back end finds both directions in one pass of tiles (threaded at this size)."""
    x = ref.rand(2100, 5, seed=33)
    y = torch.cat([ref.rand(1000, 5, seed=34)] * 2)  # duplicates: ties must go to the first copy both ways
    y = torch.cat([y, x[:50]])
    a = chamfer_distance(x, y, reduction="none", method="bruteforce", chunk_size=128)
    b = chamfer_distance(x, y, reduction="none", method="kdtree")
    for p, q in zip(a, b):
        torch.testing.assert_close(p, q)
    xg = x.clone().requires_grad_()
    yg = y.clone().requires_grad_()
    prev = torch.get_num_threads()
    torch.set_num_threads(2)  # row blocks shared by 2 Python threads
    try:
        ref.assert_same(lambda: chamfer_distance(xg, yg, method="bruteforce", chunk_size=128),
                     lambda: chamfer_distance(xg, yg, method="kdtree"), xg, yg)
    finally:
        torch.set_num_threads(prev)
