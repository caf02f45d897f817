"""Point sets the tests share (importable by name: ``from pointsets import sphere_points``;
``conftest`` is not, since tests/losses has a conftest of its own)."""

from __future__ import annotations

import numpy as np


def sphere_points(n: int, seed: int = 0) -> np.ndarray:
    """``n`` points uniformly at random on the unit sphere (float64)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def record_run_threads(monkeypatch) -> list:
    """Patch pointstyle's optimiser body to record the torch thread count each run starts with;
    returns the (growing) list."""
    import torch

    from pointstyle import transfer as T

    seen: list = []
    real = T.run._transfer

    def spy(*args, **kwargs):
        seen.append(torch.get_num_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(T.run, "_transfer", spy)
    return seen
