"""Sliced Wasserstein vs an lcm-expansion brute force and scipy, gradients, seeds, properties, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import wasserstein_distance

from pointstyle.errors import ConfigError, InputError, InputTypeError, NonFiniteError
from pointstyle.losses import (
    SlicedWassersteinLoss,
    SlicedWassersteinToSize,
    random_directions,
    sliced_wasserstein,
    sliced_wasserstein_to_size,
)

import _pointstyle_tests_losses_reference as ref  # registered by conftest.py


@pytest.mark.parametrize("n,m", [(1, 1), (1, 7), (6, 9), (12, 12), (40, 25), (64, 96)])
@pytest.mark.parametrize("c", [3, 16, 64])
@pytest.mark.parametrize("p", [1.0, 2.0, 3.0])
def test_values_and_gradients_vs_lcm_reference(n, m, c, p):
    x = ref.rand(n, c, seed=n + m + c, grad=True)
    y = ref.rand(m, c, seed=n * m + c, grad=True)
    d = random_directions(c, 8, seed=5, dtype=torch.float64)
    ref.assert_same(lambda: sliced_wasserstein(x, y, directions=d, p=p), lambda: ref.ref_sliced(x, y, d, p), x, y)


@pytest.mark.parametrize("n,m", [(5, 5), (7, 13), (100, 31)])
def test_p1_matches_scipy(n, m):
    x = ref.rand(n, 4, seed=1)
    y = ref.rand(m, 4, seed=2) + 0.5
    d = random_directions(4, 5, seed=3, dtype=torch.float64)
    want = np.mean([wasserstein_distance((x @ d[:, j]).numpy(), (y @ d[:, j]).numpy()) for j in range(5)])
    assert sliced_wasserstein(x, y, directions=d, p=1).item() == pytest.approx(want, rel=1e-10)


def test_equal_sizes_is_mean_of_sorted_differences():
    x = torch.tensor([[0.0], [2.0], [1.0]], dtype=torch.float64)
    y = torch.tensor([[3.0], [5.0], [4.0]], dtype=torch.float64)
    one = torch.ones(1, 1, dtype=torch.float64)
    assert sliced_wasserstein(x, y, directions=one).item() == pytest.approx(9.0)
    assert sliced_wasserstein(x, y, directions=one, root=True).item() == pytest.approx(3.0)
    # uneven sizes: {0, 1} vs {0}: W2^2 = 0.5 * 1^2
    assert sliced_wasserstein(x[[0, 2]], x[:1], directions=one).item() == pytest.approx(0.5)


def test_seed_generator_dtype_device():
    x = ref.rand(30, 8, seed=4, dtype=torch.float32)
    y = ref.rand(20, 8, seed=5, dtype=torch.float32)
    a = sliced_wasserstein(x, y, projections=16, seed=1)
    assert a.dtype == torch.float32
    assert torch.equal(a, sliced_wasserstein(x, y, projections=16, seed=1))
    assert not torch.equal(a, sliced_wasserstein(x, y, projections=16, seed=2))
    g = torch.Generator().manual_seed(1)
    assert torch.equal(a, sliced_wasserstein(x, y, projections=16, generator=g))
    d = random_directions(8, 16, seed=1, dtype=torch.float64)
    assert d.shape == (8, 16) and d.dtype == torch.float64
    torch.testing.assert_close(d.norm(dim=0), torch.ones(16, dtype=torch.float64))
    torch.testing.assert_close(d.float(), random_directions(8, 16, seed=1))  # same draws in any dtype
    assert random_directions(3, 4, device="meta").device.type == "meta"


def test_module_fixed_and_resampled():
    style = ref.rand(50, 6, seed=6)
    x = ref.rand(30, 6, seed=7, grad=True)
    fixed = SlicedWassersteinLoss(style, projections=12, seed=3)
    v = fixed(x)
    torch.testing.assert_close(v, sliced_wasserstein(x, style, projections=12, seed=3))
    torch.testing.assert_close(fixed(x), v)
    v.backward()
    assert torch.isfinite(x.grad).all()
    assert {"style", "directions", "style_sorted"} <= set(dict(fixed.named_buffers()))
    res = SlicedWassersteinLoss(style, projections=12, seed=3, resample=True)
    a, b = res(x), res(x)
    assert not torch.equal(a, b)  # fresh directions per call
    torch.testing.assert_close(a, v)  # first draw = the seed's directions
    res2 = SlicedWassersteinLoss(style, projections=12, seed=3, resample=True)
    assert torch.equal(res2(x), a) and torch.equal(res2(x), b)  # reproducible sequence


def test_gradcheck():
    x = ref.rand(5, 3, seed=8, grad=True)
    y = ref.rand(7, 3, seed=9, grad=True)
    for p in (1.5, 2.0):
        assert torch.autograd.gradcheck(lambda a, b: sliced_wasserstein(a, b, projections=4, p=p), (x, y))
    style = ref.rand(7, 3, seed=9)
    mod = SlicedWassersteinLoss(style, projections=4, seed=1)
    mod = mod.double()
    assert torch.autograd.gradcheck(mod, (x,))


PROP = settings(max_examples=30, deadline=None)


@PROP
@given(n=st.integers(1, 20), m=st.integers(1, 20), c=st.sampled_from([1, 3, 9]), seed=st.integers(0, 10_000))
def test_properties(n, m, c, seed):
    x = ref.rand(n, c, seed=seed)
    y = ref.rand(m, c, seed=seed + 1)
    v = sliced_wasserstein(x, y, projections=6, seed=seed)
    assert v.item() >= 0
    assert sliced_wasserstein(x, x, projections=6, seed=seed).item() == 0.0
    torch.testing.assert_close(sliced_wasserstein(y, x, projections=6, seed=seed), v)
    g = torch.Generator().manual_seed(seed)
    torch.testing.assert_close(
        sliced_wasserstein(x[torch.randperm(n, generator=g)], y[torch.randperm(m, generator=g)], projections=6,
                           seed=seed),
        v,
    )
    # duplicating every point does not change an empirical measure
    torch.testing.assert_close(sliced_wasserstein(torch.cat([x, x]), y, projections=6, seed=seed), v)
    # a translation t moves every 1-D projection by theta . t: W2^2 = mean((theta . t)^2) for y = x + t
    t = torch.full((c,), 0.5, dtype=torch.float64)
    d = random_directions(c, 6, seed=seed, dtype=torch.float64)
    torch.testing.assert_close(sliced_wasserstein(x, x + t, directions=d), ((t @ d) ** 2).mean())


@pytest.mark.parametrize(
    "call,exc,msg",
    [
        (lambda: sliced_wasserstein(torch.zeros(4, 3), torch.zeros(5, 4)), InputError,
         "y must have 3 columns to match x, got 4"),
        (lambda: sliced_wasserstein(torch.zeros(0, 3), torch.zeros(5, 3)), InputError, "x is empty"),
        (lambda: sliced_wasserstein(torch.zeros(4, 3), torch.full((5, 3), float("nan"))), NonFiniteError,
         "y contains NaN or inf"),
        (lambda: sliced_wasserstein(torch.zeros(4, 3).long(), torch.zeros(5, 3)), InputTypeError,
         "x must be a floating-point tensor"),
        (lambda: sliced_wasserstein(torch.zeros(4, 3), torch.zeros(5, 3, device="meta")), InputError,
         "y must be on device cpu to match x, got meta"),
        (lambda: sliced_wasserstein(torch.zeros(2, 4, 3), torch.zeros(2, 5, 3)), InputError,
         r"x must have shape \(N, D\), got \(2, 4, 3\)"),
        (lambda: sliced_wasserstein(torch.zeros(4, 3), torch.zeros(5, 3), projections=0), ConfigError,
         "projections must be a positive int, got 0"),
        (lambda: sliced_wasserstein(torch.zeros(4, 3), torch.zeros(5, 3), p=0.5), ConfigError,
         "p must be a finite number >= 1, got 0.5"),
        (lambda: sliced_wasserstein(torch.zeros(4, 3), torch.zeros(5, 3), directions=torch.zeros(4, 2)), InputError,
         r"directions must have shape \(3, P\)"),
        (lambda: sliced_wasserstein(torch.zeros(4, 3), torch.zeros(5, 3), directions=torch.zeros(3, 2).double()),
         InputTypeError, "directions must have dtype torch.float32 to match x"),
        (lambda: SlicedWassersteinLoss(torch.zeros(5, 3))(torch.zeros(4, 2)), InputError,
         "features must have 3 columns to match the style features, got 2"),
        (lambda: SlicedWassersteinLoss(torch.zeros(5, 3))(torch.full((4, 3), float("inf"))), NonFiniteError,
         "features contains NaN or inf"),
        (lambda: SlicedWassersteinLoss(torch.zeros(0, 3)), InputError, "style_features is empty"),
        # SlicedWassersteinToSize / sliced_wasserstein_to_size
        (lambda: SlicedWassersteinToSize(torch.zeros(5, 3), 4)(torch.zeros(6, 3)), InputError,
         r"features must have 4 rows \(the n this loss was built for\), got 6"),
        (lambda: SlicedWassersteinToSize(torch.zeros(5, 3), 4)(torch.zeros(4, 2)), InputError,
         "features must have 3 columns to match the style features, got 2"),
        (lambda: SlicedWassersteinToSize(torch.zeros(5, 3), 4)(torch.zeros(4, 3).double()), InputTypeError,
         "features must have dtype torch.float32 to match the style features, got torch.float64"),
        (lambda: SlicedWassersteinToSize(torch.zeros(5, 3), 4)(torch.zeros(4, 3, device="meta")), InputError,
         "features must be on device cpu to match the style features, got meta"),
        (lambda: SlicedWassersteinToSize(torch.zeros(5, 3), 4)(torch.zeros(2, 4, 3)), InputError,
         r"features must have shape \(N, D\), got \(2, 4, 3\)"),
        (lambda: SlicedWassersteinToSize(torch.zeros(5, 3), 0), ConfigError, "n must be a positive int, got 0"),
        (lambda: SlicedWassersteinToSize(torch.zeros(5, 3), 4.0), ConfigError, "n must be a positive int, got 4.0"),
        (lambda: SlicedWassersteinToSize(torch.zeros(5, 3), 4, projections=0), ConfigError,
         "projections must be a positive int, got 0"),
        (lambda: SlicedWassersteinToSize(torch.zeros(0, 3), 4), InputError, "style_features is empty"),
        (lambda: SlicedWassersteinToSize(torch.full((5, 3), float("inf")), 4), NonFiniteError,
         "style_features contains NaN or inf"),
        (lambda: sliced_wasserstein_to_size(torch.zeros(4, 3), torch.zeros(5, 4)), InputError,
         "y must have 3 columns to match x, got 4"),
        (lambda: sliced_wasserstein_to_size(torch.zeros(4, 3), torch.full((5, 3), float("nan"))), NonFiniteError,
         "y contains NaN or inf"),
        (lambda: sliced_wasserstein_to_size(torch.zeros(4, 3), torch.zeros(5, 3), directions=torch.zeros(4, 2)),
         InputError, r"directions must have shape \(3, P\)"),
        (lambda: sliced_wasserstein_to_size(torch.zeros(4, 3), torch.zeros(5, 3), projections=0), ConfigError,
         "projections must be a positive int, got 0"),
    ],
)
def test_errors(call, exc, msg):
    with pytest.raises(exc, match=msg):
        call()


# ---------------------------------------------------------------------------- resampled to a fixed size

TO_SIZE = [(1, 1), (1, 7), (7, 1), (6, 9), (9, 6), (12, 12), (40, 25), (64, 96)]


@pytest.mark.parametrize("n,m", TO_SIZE)
@pytest.mark.parametrize("c", [1, 3, 16])
def test_to_size_values_and_gradients_vs_reference(n, m, c):
    x = ref.rand(n, c, seed=3 * n + m + c, grad=True)
    y = ref.rand(m, c, seed=n + 5 * m + c, grad=True)
    d = random_directions(c, 8, seed=5, dtype=torch.float64)
    ref.assert_same(lambda: sliced_wasserstein_to_size(x, y, directions=d), lambda: ref.ref_sliced_to_size(x, y, d),
                    x, y)
    mod = SlicedWassersteinToSize(y, n, projections=8, seed=5)
    assert torch.equal(mod.directions, d)  # the same seed gives the same directions as the function
    ref.assert_same(lambda: mod(x), lambda: ref.ref_sliced_to_size(x, y.detach(), d), x)


@pytest.mark.parametrize("n", [1, 2, 7, 64, 301])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_to_size_equals_exact_when_sizes_match(n, dtype):
    x = ref.rand(n, 16, seed=n, dtype=dtype, grad=True)
    y = (ref.rand(n, 16, seed=n + 1, dtype=dtype) * 2 + 0.5).requires_grad_()
    fast, fast_grads = ref.value_and_grads(lambda: sliced_wasserstein_to_size(x, y, projections=12, seed=3), x, y)
    exact, exact_grads = ref.value_and_grads(lambda: sliced_wasserstein(x, y, projections=12, seed=3), x, y)
    assert torch.equal(fast, exact)
    assert all(torch.equal(a, b) for a, b in zip(fast_grads, exact_grads))
    mod = SlicedWassersteinToSize(y, n, projections=12, seed=3)
    full = SlicedWassersteinLoss(y, projections=12, seed=3)
    assert torch.equal(mod.target, full.style_sorted)
    v_mod, (g_mod,) = ref.value_and_grads(lambda: mod(x), x)
    v_full, (g_full,) = ref.value_and_grads(lambda: full(x), x)
    assert torch.equal(v_mod, v_full) and torch.equal(g_mod, g_full)


@pytest.mark.parametrize("n,m", [(64, 96), (96, 64), (300, 500), (500, 300)])
def test_to_size_close_to_exact_for_different_sizes(n, m):
    """Resampling at n midpoints vs the exact merged-breakpoint integral (different normals, W2^2 ~ 0.3)."""
    x = (ref.rand(n, 8, seed=n) * 1.5 + 0.3).requires_grad_()
    y = ref.rand(m, 8, seed=m)
    fast, (g_fast,) = ref.value_and_grads(lambda: sliced_wasserstein_to_size(x, y, projections=16, seed=2), x)
    exact, (g_exact,) = ref.value_and_grads(lambda: sliced_wasserstein(x, y, projections=16, seed=2), x)
    assert abs(fast / exact - 1) < 0.03
    assert (g_fast - g_exact).norm() / g_exact.norm() < 0.05
    mod = SlicedWassersteinToSize(y, n, projections=16, seed=2)
    torch.testing.assert_close(mod(x), fast)


def test_to_size_module_buffers_dtype_and_gradcheck():
    style = torch.randn(30, 5, generator=torch.Generator().manual_seed(0))
    mod = SlicedWassersteinToSize(style, 12, projections=7, seed=4)
    assert mod.directions.shape == (5, 7) and mod.target.shape == (7, 12)
    assert mod.target.dtype == torch.float32 and set(mod.state_dict()) == {"directions", "target"}
    assert bool((mod.target[:, 1:] >= mod.target[:, :-1]).all())  # each row sorted
    assert mod.n == 12 and mod.projections == 7 and mod.seed == 4
    x = torch.randn(12, 5, generator=torch.Generator().manual_seed(1))
    v = mod(x)
    assert v.dtype == torch.float32 and v.dim() == 0 and v.item() > 0
    assert torch.equal(SlicedWassersteinToSize(style, 12, projections=7, seed=4)(x), v)  # reproducible
    # non-finite features give a non-finite value (an optimiser rolls back), not an error
    assert not torch.isfinite(mod(torch.full((12, 5), float("nan")))) and not torch.isfinite(mod(x * float("inf")))
    assert not torch.equal(SlicedWassersteinToSize(style, 12, projections=7, seed=5)(x), v)
    xd = ref.rand(5, 3, seed=8, grad=True)
    yd = ref.rand(7, 3, seed=9, grad=True)
    assert torch.autograd.gradcheck(lambda a, b: sliced_wasserstein_to_size(a, b, projections=4), (xd, yd))
    assert torch.autograd.gradcheck(SlicedWassersteinToSize(yd.detach(), 5, projections=4, seed=1), (xd,))


@PROP
@given(n=st.integers(1, 20), m=st.integers(1, 20), c=st.sampled_from([1, 3, 9]), seed=st.integers(0, 10_000))
def test_to_size_properties(n, m, c, seed):
    x = ref.rand(n, c, seed=seed)
    y = ref.rand(m, c, seed=seed + 1)
    v = sliced_wasserstein_to_size(x, y, projections=6, seed=seed)
    assert v.item() >= 0
    assert sliced_wasserstein_to_size(x, x, projections=6, seed=seed).item() == 0.0
    g = torch.Generator().manual_seed(seed)
    perm_x, perm_y = x[torch.randperm(n, generator=g)], y[torch.randperm(m, generator=g)]
    torch.testing.assert_close(sliced_wasserstein_to_size(perm_x, perm_y, projections=6, seed=seed), v)
    torch.testing.assert_close(SlicedWassersteinToSize(perm_y, n, projections=6, seed=seed)(perm_x), v)


def _argsort_ties_reversed(a, axis=-1, kind=None, **kw):
    """``np.argsort`` that lists tied values last index first (a quicksort's tie order is unspecified)."""
    a = np.asarray(a)
    idx = np.broadcast_to(np.arange(a.shape[axis]), a.shape)
    return np.lexsort((-idx, a), axis=axis) if kind is None else _real_argsort(a, axis=axis, kind=kind, **kw)


_real_argsort = np.argsort


@pytest.mark.parametrize("to_size", [False, True])
def test_tied_projections_are_ordered_by_index_whatever_the_sort_does(monkeypatch, to_size):
    """A flat start (every colour equal) ties every projection: the gradient must not rest on tie order."""
    x = torch.cat([torch.full((6, 3), 0.5, dtype=torch.float64), ref.rand(4, 3, seed=3)]).requires_grad_()
    y = ref.rand(10, 3, seed=4)
    d = random_directions(3, 5, seed=6, dtype=torch.float64)

    def grad() -> torch.Tensor:
        v = sliced_wasserstein_to_size(x, y, directions=d) if to_size else sliced_wasserstein(x, y, directions=d)
        return torch.autograd.grad(v, x)[0]

    want = grad()
    # ties by index: the first copy is matched to the lowest target of the tied run in every slice
    proj = (x.detach() @ d)
    assert (proj[:6] == proj[0]).all()
    monkeypatch.setattr(np, "argsort", _argsort_ties_reversed)
    assert torch.equal(grad(), want)


def test_ties_by_index_equals_a_stable_sort():
    from pointstyle.losses.sliced import _ties_by_index

    rng = np.random.default_rng(0)
    p = rng.integers(0, 6, size=(7, 50)).astype(np.float64)  # many runs of ties in every row
    p[3] = 2.0  # one row all tied
    order = np.argsort(p, axis=-1)
    _ties_by_index(np.take_along_axis(p, order, axis=-1), order)
    np.testing.assert_array_equal(order, np.argsort(p, axis=-1, kind="stable"))
