"""NNFM vs a dense cosine-matrix brute force (values and gradients), gradcheck, properties, errors."""

from __future__ import annotations

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from pointstyle.errors import InputError, InputTypeError, NonFiniteError
from pointstyle.losses import NNFMLoss, nnfm_loss

import _pointstyle_tests_losses_reference as ref  # registered by conftest.py


@pytest.mark.parametrize("n,m", [(1, 1), (3, 8), (60, 45), (200, 310)])
@pytest.mark.parametrize(
    "c,method,chunk",
    [(c, "auto", None) for c in (3, 16, 64)]
    + [(c, "bruteforce", 8) for c in (3, 16, 64)]
    + [(c, "kdtree", None) for c in (3, 16)],  # a 64-D KD-tree is exact but slow
)
def test_values_and_gradients(n, m, c, method, chunk):
    x = ref.rand(n, c, seed=n + m + c, grad=True)
    y = ref.rand(m, c, seed=2 * n + m + c, grad=True)
    ref.assert_same(lambda: nnfm_loss(x, y, method=method, chunk_size=chunk), lambda: ref.ref_nnfm(x, y), x, y)


def test_batched_uneven_lengths():
    x = ref.rand(3, 20, 16, seed=1, grad=True)
    y = ref.rand(3, 30, 16, seed=2, grad=True)
    xl, yl = torch.tensor([20, 4, 1]), torch.tensor([30, 2, 17])
    ref.assert_same(lambda: nnfm_loss(x, y, x_lengths=xl, y_lengths=yl), lambda: ref.ref_nnfm(x, y, xl, yl), x, y)


def test_module_matches_function_and_stores_normalised_style():
    style = ref.rand(40, 16, seed=3) * 7
    x = ref.rand(25, 16, seed=4, grad=True)
    mod = NNFMLoss(style)
    torch.testing.assert_close(mod.style.norm(dim=1), torch.ones(40, dtype=torch.float64))
    assert "style" in dict(mod.named_buffers())
    v = mod(x)
    torch.testing.assert_close(v, nnfm_loss(x, style))
    v.backward()
    assert x.grad is not None and torch.isfinite(x.grad).all()
    style[:] = 0  # the module holds its own copy
    torch.testing.assert_close(mod(x), v.detach())


def test_float32_and_zero_vectors():
    x = torch.zeros(4, 8)
    y = ref.rand(5, 8, seed=5, dtype=torch.float32)
    v = nnfm_loss(x, y)
    assert v.dtype == torch.float32 and v.item() == pytest.approx(1.0)
    assert nnfm_loss(y, y).item() == pytest.approx(0.0, abs=1e-6)


def test_gradcheck():
    x = ref.separated(6, 5, seed=6).requires_grad_()
    y = ref.separated(9, 5, seed=7).requires_grad_()
    assert torch.autograd.gradcheck(lambda a, b: nnfm_loss(a, b), (x, y))
    assert torch.autograd.gradcheck(lambda a, b: nnfm_loss(a, b, method="bruteforce", chunk_size=2), (x, y))


PROP = settings(max_examples=30, deadline=None)


@PROP
@given(
    n=st.integers(1, 15),
    m=st.integers(1, 15),
    c=st.sampled_from([2, 3, 12]),
    seed=st.integers(0, 10_000),
    sx=st.floats(0.01, 100),
    sy=st.floats(0.01, 100),
)
def test_property_scale_permutation_range(n, m, c, seed, sx, sy):
    x = ref.rand(n, c, seed=seed)
    y = ref.rand(m, c, seed=seed + 1)
    v = nnfm_loss(x, y)
    assert -1e-12 <= v.item() <= 2 + 1e-12
    torch.testing.assert_close(nnfm_loss(x * sx, y * sy), v)  # cosine ignores positive scale
    g = torch.Generator().manual_seed(seed)
    torch.testing.assert_close(nnfm_loss(x[torch.randperm(n, generator=g)], y[torch.randperm(m, generator=g)]), v)
    assert nnfm_loss(x, x).item() == pytest.approx(0.0, abs=1e-12)
    # adding style features can only lower the loss
    assert nnfm_loss(x, torch.cat([y, x[:1]])).item() <= v.item() + 1e-12


@pytest.mark.parametrize(
    "call,exc,msg",
    [
        (lambda: nnfm_loss(torch.zeros(4, 3), torch.zeros(5, 4)), InputError, "y must have 3 columns to match x, got 4"),
        (lambda: nnfm_loss(torch.zeros(0, 3), torch.zeros(5, 3)), InputError, "x is empty"),
        (lambda: nnfm_loss(torch.zeros(4, 3), torch.zeros(0, 3)), InputError, "y is empty"),
        (lambda: nnfm_loss(torch.full((4, 3), float("inf")), torch.zeros(5, 3)), NonFiniteError, "x contains NaN or inf"),
        (lambda: nnfm_loss(torch.zeros(4, 3, dtype=torch.int32), torch.zeros(5, 3)), InputTypeError,
         "x must be a floating-point tensor, got dtype torch.int32"),
        (lambda: nnfm_loss(torch.zeros(4, 3), torch.zeros(5, 3, device="meta")), InputError,
         "y must be on device cpu to match x, got meta"),
        (lambda: NNFMLoss(torch.zeros(5, 3))(torch.zeros(4, 2)), InputError,
         "features must have 3 columns to match the style features, got 2"),
        (lambda: NNFMLoss(torch.zeros(5, 3))(torch.zeros(4, 3, dtype=torch.float64)), InputTypeError,
         "features must have dtype torch.float32 to match the style features, got torch.float64"),
        (lambda: NNFMLoss(torch.zeros(5, 3))(torch.zeros(2, 4, 3)), InputError,
         r"features must have shape \(N, D\), got \(2, 4, 3\)"),
        (lambda: NNFMLoss(torch.zeros(0, 3)), InputError, "style_features is empty"),
        (lambda: NNFMLoss(torch.full((2, 3), float("nan"))), NonFiniteError, "style_features contains NaN or inf"),
    ],
)
def test_errors(call, exc, msg):
    with pytest.raises(exc, match=msg):
        call()
