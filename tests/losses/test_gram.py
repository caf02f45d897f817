"""Gram matrix and Gram loss vs a double-loop brute force: values, gradients, invariances, PSD."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from pointstyle.errors import InputError, InputTypeError
from pointstyle.losses import GramLoss, gram_loss, gram_matrix

import _pointstyle_tests_losses_reference as ref  # registered by conftest.py


@pytest.mark.parametrize("n", [1, 5, 64])
@pytest.mark.parametrize("c", [1, 3, 16])
def test_gram_matrix_vs_double_loop(n, c):
    f = ref.rand(n, c, seed=n * 31 + c)
    torch.testing.assert_close(gram_matrix(f), ref.ref_gram(f))
    centred = f - f.mean(dim=0)
    torch.testing.assert_close(gram_matrix(f, center=True), ref.ref_gram(centred))


def test_batched_gram_matches_per_cloud():
    f = ref.rand(3, 10, 4, seed=1)
    g = gram_matrix(f)
    assert g.shape == (3, 4, 4)
    for b in range(3):
        torch.testing.assert_close(g[b], ref.ref_gram(f[b]))


@pytest.mark.parametrize("n,m,c", [(7, 7, 3), (12, 30, 8), (50, 9, 16)])
def test_gram_loss_values_and_gradients(n, m, c):
    x = ref.rand(n, c, seed=n + c, grad=True)
    y = ref.rand(m, c, seed=m + 2 * c, grad=True)
    v = gram_loss(x, y)
    v.backward()
    g1 = (x.grad.clone(), y.grad.clone())
    x.grad = y.grad = None
    w = ref.ref_gram_loss(x, y)
    w.backward()
    torch.testing.assert_close(v, w)
    torch.testing.assert_close(g1[0], x.grad)
    torch.testing.assert_close(g1[1], y.grad)


def test_gradcheck_and_module():
    x = ref.rand(6, 4, seed=2, grad=True)
    y = ref.rand(9, 4, seed=3, grad=True)
    assert torch.autograd.gradcheck(lambda a, b: gram_loss(a, b), (x, y))
    assert torch.autograd.gradcheck(lambda a, b: gram_loss(a, b, center=True), (x, y))
    mod = GramLoss(y.detach())
    torch.testing.assert_close(mod(x), gram_loss(x, y))
    assert torch.autograd.gradcheck(mod, (x,))


PROP = settings(max_examples=40, deadline=None)
features = st.tuples(st.integers(1, 20), st.integers(1, 8)).flatmap(
    lambda s: hnp.arrays(np.float64, s, elements=st.floats(-100, 100, allow_nan=False, allow_infinity=False))
)


@PROP
@given(f=features, center=st.booleans())
def test_property_symmetric_psd(f, center):
    g = gram_matrix(torch.from_numpy(f), center=center)
    torch.testing.assert_close(g, g.T)
    eig = torch.linalg.eigvalsh(g)
    scale = max(1.0, float(g.abs().max()))
    assert (eig >= -1e-10 * scale * g.shape[0]).all()


@PROP
@given(f=features, seed=st.integers(0, 10_000))
def test_property_permutation_invariance(f, seed):
    t = torch.from_numpy(f)
    perm = torch.randperm(t.shape[0], generator=torch.Generator().manual_seed(seed))
    torch.testing.assert_close(gram_matrix(t[perm]), gram_matrix(t))
    y = ref.rand(5, t.shape[1], seed=seed)
    torch.testing.assert_close(gram_loss(t[perm], y), gram_loss(t, y))
    assert gram_loss(t, t).item() == 0.0


@pytest.mark.parametrize(
    "call,exc,msg",
    [
        (lambda: gram_matrix(torch.zeros(0, 3)), InputError, "features is empty"),
        (lambda: gram_matrix(torch.zeros(4, 3, dtype=torch.int64)), InputTypeError, "features must be a float tensor"),
        (lambda: gram_matrix(torch.zeros(3)), InputError, r"features must have shape \(N, C\) or \(B, N, C\)"),
        (lambda: gram_loss(torch.zeros(4, 3), torch.zeros(4, 5)), InputError,
         "x and y must have the same number of channels, got 3 and 5"),
        (lambda: GramLoss(torch.zeros(4, 3))(torch.zeros(4, 2)), InputError, "features must have 3 channels, got 2"),
    ],
)
def test_errors(call, exc, msg):
    with pytest.raises(exc, match=msg):
        call()
