"""The ops of :mod:`pointstyle.ops.determinism` and :class:`pointstyle.optim.LBFGS`: each against
torch's own (value and gradient, within round-off) and, in subprocesses, the same
bytes at 1, 2 and 3 threads on sizes where torch's own op splits by thread."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

import pointstyle
from pointstyle.ops.determinism import (
    BLOCK,
    CHUNK,
    det_bmm,
    det_dot,
    det_gram,
    det_mean,
    det_silu,
    det_sum,
    gather_rows,
)
from pointstyle.optim import LBFGS

ROOT = Path(pointstyle.__file__).resolve().parents[1]


def _run_python(code: str, threads: int, **extra_env: str) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]), **extra_env}
    proc = subprocess.run([sys.executable, "-c", code, str(threads)], capture_output=True, text=True, timeout=300,
                          env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return proc.stdout


@pytest.mark.parametrize("n", [1, 7, BLOCK, BLOCK + 1, 3 * BLOCK + 5])
def test_det_sum_and_mean_match_torch(n):
    g = torch.Generator().manual_seed(n)
    x = torch.randn(n, generator=g, dtype=torch.float32, requires_grad=True)
    ref = x.detach().double().sum()
    s = det_sum(x)
    assert s.shape == () and s.dtype == torch.float32
    assert abs(s.item() - float(ref)) <= 1e-6 * float(x.detach().abs().sum()) + 1e-6
    s.backward()
    assert torch.equal(x.grad, torch.ones_like(x))
    x.grad = None
    m = det_mean(x)
    assert abs(m.item() - float(ref) / n) <= 1e-6 * float(x.detach().abs().mean()) + 1e-7
    m.backward()
    assert torch.allclose(x.grad, torch.full_like(x, 1.0 / n))


def test_det_sum_along_a_dim_matches_torch():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(3, BLOCK + 17, 2, generator=g, dtype=torch.float64, requires_grad=True)
    for dim in (0, 1, 2, -1, -2):
        got = det_sum(x, dim)
        assert torch.allclose(got, x.sum(dim), rtol=1e-12, atol=1e-10)
        assert torch.allclose(det_mean(x, dim), x.mean(dim), rtol=1e-12, atol=1e-12)
    w = torch.randn(3, 2, generator=g, dtype=torch.float64)
    (det_sum(x, 1) * w).sum().backward()
    assert torch.equal(x.grad, w[:, None, :].expand_as(x))


def test_det_dot_matches_torch():
    g = torch.Generator().manual_seed(1)
    a, b = torch.randn(2, 20001, generator=g, dtype=torch.float64)
    assert torch.allclose(det_dot(a, b), a.dot(b), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("shape", [(5, 3), (1500, 16), (2, 700, 4)])
def test_det_gram_matches_torch(shape):
    g = torch.Generator().manual_seed(2)
    f = torch.randn(*shape, generator=g, dtype=torch.float64, requires_grad=True)
    ref_f = f.detach().clone().requires_grad_(True)
    got = det_gram(f)
    ref = ref_f.transpose(-1, -2) @ ref_f
    assert got.shape == ref.shape
    assert torch.allclose(got, ref, rtol=1e-12, atol=1e-9)
    w = torch.randn(ref.shape, generator=g, dtype=torch.float64)
    (got * w).sum().backward()
    (ref * w).sum().backward()
    assert torch.allclose(f.grad, ref_f.grad, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("n", [5, CHUNK, 3 * CHUNK + 13])
def test_det_silu_is_torch_silu_bit_for_bit(n):
    # the tests run on one thread, where torch's own silu has no chunk seams
    g = torch.Generator().manual_seed(n)
    x = (3 * torch.randn(n, 3, generator=g)).requires_grad_(True)
    ref_x = x.detach().clone().requires_grad_(True)
    y = det_silu(x)
    ref = F.silu(ref_x)
    assert torch.equal(y, ref)
    w = torch.randn(n, 3, generator=g)
    (y * w).sum().backward()
    (ref * w).sum().backward()
    assert torch.equal(x.grad, ref_x.grad)
    with torch.no_grad():
        assert torch.equal(det_silu(x), ref)
    xt = x.detach().T  # not contiguous
    assert torch.equal(det_silu(xt), F.silu(xt))


def test_gather_rows_matches_indexing():
    g = torch.Generator().manual_seed(3)
    x = torch.randn(50, 4, generator=g, dtype=torch.float64, requires_grad=True)
    ref_x = x.detach().clone().requires_grad_(True)
    idx = torch.randint(0, 50, (30, 7), generator=g)
    y = gather_rows(x, idx)
    ref = ref_x[idx]
    assert y.shape == (30, 7, 4) and torch.equal(y, ref)
    w = torch.randn(30, 7, 4, generator=g, dtype=torch.float64)
    (y * w).sum().backward()
    (ref * w).sum().backward()
    assert torch.allclose(x.grad, ref_x.grad, rtol=1e-12, atol=1e-12)
    assert gather_rows(torch.arange(5.0), torch.tensor([4, 0])).tolist() == [4.0, 0.0]


def test_det_bmm_matches_torch_values_and_gradients():
    g = torch.Generator().manual_seed(1)
    for batch in (1, 6):  # one thread, and torch's own bmm
        a = torch.randn(batch, 70, 9, generator=g, dtype=torch.float64, requires_grad=True)
        b = torch.randn(batch, 9, 5, generator=g, dtype=torch.float64, requires_grad=True)
        w = torch.randn(batch, 70, 5, generator=g, dtype=torch.float64)
        got, want = det_bmm(a, b), torch.bmm(a, b)
        torch.testing.assert_close(got, want, rtol=1e-12, atol=1e-12)
        for x, y in zip(torch.autograd.grad((got * w).sum(), [a, b]), torch.autograd.grad((want * w).sum(), [a, b])):
            torch.testing.assert_close(x, y, rtol=1e-12, atol=1e-12)


def _rosenbrock(x: torch.Tensor) -> torch.Tensor:
    return (100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2).sum()


def test_lbfgs_follows_torch_lbfgs():
    kw = dict(lr=1.0, max_iter=1, max_eval=25, history_size=20, line_search_fn="strong_wolfe",
              tolerance_grad=0.0, tolerance_change=0.0)
    paths = []
    for cls in (torch.optim.LBFGS, LBFGS):
        x = torch.full((10,), -1.0, dtype=torch.float64, requires_grad=True)
        opt = cls([x], **kw)

        def closure():
            opt.zero_grad()
            loss = _rosenbrock(x)
            loss.backward()
            return loss

        values = []
        for _ in range(60):
            opt.step(closure)
            values.append(float(_rosenbrock(x)))
        paths.append(values)
    # the same algorithm: only the dot products' round-off differs
    np.testing.assert_allclose(paths[1], paths[0], rtol=1e-6, atol=1e-9)
    assert paths[1][-1] < 1e-3 * paths[1][0]


# ------------------------------------------------------ the ops at 1, 2 and 3 threads

_OPS = r"""
import sys, hashlib
import torch, torch.nn.functional as F
torch.set_num_threads(int(sys.argv[1]))
from pointstyle.ops.determinism import det_sum, det_mean, det_dot, det_gram, det_silu, gather_rows
from pointstyle.optim import LBFGS
g = torch.Generator().manual_seed(0)
out = {}
def h(name, t):
    out[name] = hashlib.sha256(t.detach().contiguous().numpy().tobytes()).hexdigest()[:16]
# sizes where torch's own ops split by thread: reductions of 32768+ numbers, a 9103-row Gram,
# an elementwise op over 9103 x 16 (its chunk seams), dot products above 8192 entries
x = torch.randn(9103, 16, generator=g, requires_grad=True)
h("sum", det_sum(x)); h("mean", det_mean(x ** 2)); h("gram", det_gram(x))
v = torch.randn(2, 50001, generator=g)
h("dot", det_dot(v[0], v[1]))
y = det_silu(x); h("silu", y)
w = torch.randn(9103, 16, generator=g)
(y * w).sum().backward(); h("silu_grad", x.grad)
idx = torch.randint(0, 9103, (9103, 16), generator=g)
x.grad = None
(gather_rows(x, idx) * torch.randn(9103, 16, 16, generator=g)).sum().backward(); h("gather_grad", x.grad)
x.grad = None
(det_gram(x) * torch.randn(16, 16, generator=g)).sum().backward(); h("gram_grad", x.grad)
# a small Gram (one block: MKL's AVX2 gemm splits its inner dimension by thread)
f = torch.randn(400, 128, generator=g, requires_grad=True)
h("gram_one_block", det_gram(f))
# plain matmuls over a point dimension (MKL's AVX2 kernels give the edge rows or columns of each
# thread's share to another kernel): the same bytes only with MKL's strict CNR mode, which importing
# pointstyle turned on. Shapes of VGG19's first conv, its deep convs, a palette projection, forward
# and backward
for n, k, m in [(1500, 27, 64), (4624, 64, 27), (4624, 3, 64), (1181, 208, 32), (57, 256, 4608)]:
    a = torch.randn(n, k, generator=g, requires_grad=True)
    b = torch.randn(k, m, generator=g, requires_grad=True)
    c = torch.randn(m, generator=g, requires_grad=True)
    res = torch.addmm(c, a, b); h(f"mm{n}x{k}x{m}", res)
    (res * torch.randn(n, m, generator=g)).sum().backward()
    h(f"mm{n}x{k}x{m}_grad_a", a.grad); h(f"mm{n}x{k}x{m}_grad_b", b.grad); h(f"mm{n}x{k}x{m}_grad_c", c.grad)
# L-BFGS over 60k variables
p = torch.zeros(60000, requires_grad=True)
target = torch.randn(60000, generator=g)
scale = torch.rand(60000, generator=g) + 0.5
opt = LBFGS([p], lr=1.0, max_iter=1, max_eval=25, history_size=20, line_search_fn="strong_wolfe",
            tolerance_grad=0.0, tolerance_change=0.0)
def closure():
    opt.zero_grad()
    loss = det_sum(scale * (p - target) ** 2 + 0.1 * torch.cos(3 * p))
    loss.backward()
    return loss
for _ in range(6):
    opt.step(closure)
h("lbfgs", p)
print(" ".join(f"{k}={v}" for k, v in sorted(out.items())))
"""


#: MKL picks its kernels by CPU; ``MKL_ENABLE_INSTRUCTIONS=AVX2`` runs an AVX2 CPU's on a newer one,
#: whose own kernels happen to hide the thread dependence of most matmuls (issue 24)
MKL_KERNELS = [pytest.param({}, id="mkl-native"), pytest.param({"MKL_ENABLE_INSTRUCTIONS": "AVX2"}, id="mkl-avx2")]


@pytest.mark.parametrize("mkl", MKL_KERNELS)
def test_ops_same_bytes_at_1_2_and_3_threads(mkl):
    runs = {t: _run_python(_OPS, t, **mkl).strip().splitlines()[-1] for t in (1, 2, 3)}
    assert runs[1] == runs[2] == runs[3], runs


def test_strict_cnr_is_on_after_import_and_its_absence_is_said():
    env = {"PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")])}
    code = r"""
import sys, warnings
import torch
if sys.argv[2] == "compute-first":  # MKL computes before pointstyle is imported: too late for strict CNR
    torch.randn(8, 8) @ torch.randn(8, 8)
import numpy as np
import pointstyle
from pointstyle.ops.determinism import blas_thread_deterministic
torch.set_num_threads(2)
seen = []
orig = torch.set_num_threads
content = pointstyle.PointCloud.create(np.random.default_rng(0).normal(size=(400, 3)))
image = (np.random.default_rng(0).random((24, 24, 3)) * 255).astype(np.uint8)
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    import pointstyle.transfer as T
    real = T.run._transfer
    T.run._transfer = lambda *a, **k: (seen.append(torch.get_num_threads()), real(*a, **k))[1]
    pointstyle.stylize(content, image, steps=1, progress=False)
print(blas_thread_deterministic(), seen, any("strict reproducibility" in str(x.message) for x in w))
"""
    out = {}
    for mode in ("import-first", "compute-first"):
        proc = subprocess.run([sys.executable, "-c", code, "2", mode], capture_output=True, text=True, timeout=300,
                              env={**os.environ, **env, "OMP_NUM_THREADS": "2"})
        assert proc.returncode == 0, proc.stderr[-3000:]
        out[mode] = proc.stdout.strip().splitlines()[-1]
    assert out["import-first"] == "True [2] False"  # strict CNR on: the run keeps its 2 threads, no warning
    assert out["compute-first"] == "False [1] True"  # too late: one thread, and a warning that says why
