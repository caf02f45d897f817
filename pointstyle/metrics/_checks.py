"""Input checks and conversions shared by the metrics modules (not public API).

Every metric converts its inputs here: torch tensors, numpy arrays and
sequences become float64 numpy arrays, checked for shape, finiteness and (for
colours) the ``[0, 1]`` range, with messages that name the argument.
"""

from __future__ import annotations

import math
from typing import Any, Sequence, Union

import numpy as np
import torch

from ..cloud import PointCloud, numeric_array
from ..errors import ConfigError, InputError, InputTypeError, NonFiniteError

ArrayLike = Union[np.ndarray, torch.Tensor, Sequence]

# Colours may overshoot [0, 1] by float round-off (e.g. a float32 sigmoid); more is an error.
RGB_TOL = 1e-5


def to_numpy(name: str, value: Any) -> np.ndarray:
    """A float64 numpy copy of an array-like or tensor (a PointCloud is refused: pass its field)."""
    if isinstance(value, PointCloud):
        raise InputTypeError(f"{name} must be an (N, 3) array, got a PointCloud (pass cloud.rgb or cloud.xyz)")
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().to(torch.float64).numpy()
    return numeric_array(value, name, "an (N, 3) numeric array").astype(np.float64)


def points(name: str, value: Any, *, min_points: int = 1) -> np.ndarray:
    """An ``(N, 3)`` finite float64 array with at least ``min_points`` rows."""
    arr = to_numpy(name, value)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name} must have shape (N, 3), got {tuple(arr.shape)}")
    if arr.shape[0] == 0:
        raise InputError(f"{name} is empty: at least {min_points} point(s) are needed")
    if arr.shape[0] < min_points:
        raise InputError(f"{name} must have at least {min_points} points, got {arr.shape[0]}")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).any(axis=1).sum())
        raise NonFiniteError(f"{name} has {bad} row(s) with NaN or infinite values")
    return arr


def colours(name: str, value: Any, *, min_points: int = 1) -> np.ndarray:
    """``(N, 3)`` rgb in ``[0, 1]`` as float64 (a PointCloud gives its ``rgb``)."""
    if isinstance(value, PointCloud):
        value = value.rgb
    arr = points(name, value, min_points=min_points)
    lo, hi = float(arr.min()), float(arr.max())
    if lo < -RGB_TOL or hi > 1 + RGB_TOL:
        raise InputError(f"{name} must lie in [0, 1], got range [{lo:.4g}, {hi:.4g}]")
    return np.clip(arr, 0.0, 1.0)


def positive(name: str, value: Any) -> float:
    """A positive finite float."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InputTypeError(f"{name} must be a positive number, got {type(value).__name__}") from exc
    if not math.isfinite(v) or v <= 0:
        raise ConfigError(f"{name} must be a positive finite number, got {value}")
    return v


def count(name: str, value: Any, minimum: int = 1) -> int:
    """An integer (not a bool) of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputTypeError(f"{name} must be an integer, got {type(value).__name__}")
    if value < minimum:
        raise ConfigError(f"{name} must be at least {minimum}, got {value}")
    return int(value)


def lags(value: Any) -> np.ndarray:
    """A non-empty 1-D float64 array of positive finite lags (a scalar is one lag)."""
    arr = np.asarray(value, dtype=np.float64) if not isinstance(value, torch.Tensor) else to_numpy("lags", value)
    if arr.ndim == 0:
        arr = arr[None]
    if arr.ndim != 1 or arr.size == 0:
        raise ConfigError(f"lags must be a non-empty 1-D sequence of positive numbers, got shape {tuple(arr.shape)}")
    if not np.isfinite(arr).all() or (arr <= 0).any():
        raise ConfigError(f"lags must be positive and finite, got {arr.tolist()}")
    return arr


def cloud(name: str, value: Any) -> PointCloud:
    """``value`` itself if it is a :class:`~pointstyle.PointCloud`, else what
    :func:`pointstyle.io.as_cloud` makes of it (a path, an ``(N, 3/6/9)`` array or tensor,
    an open3d or trimesh cloud or mesh); anything else is an ``InputTypeError`` (a ``TypeError``)."""
    if isinstance(value, PointCloud):
        return value
    if getattr(value, "ndim", 0) == 2 and getattr(value, "shape", (0, 0))[1] == 3:
        # a colourless (N, 3) array here is most likely a cloud's field passed by mistake
        raise InputTypeError(f"{name} must be a PointCloud, got {type(value).__name__} of shape {tuple(value.shape)} "
                        "(pass an (N, 6) xyz + rgb array, a PointCloud, a path or an open3d / trimesh object)")
    from ..io import as_cloud

    return as_cloud(value, name)


def lab_array(rgb: np.ndarray) -> np.ndarray:
    """CIE Lab of already checked ``(N, 3)`` rgb, float64 (``skimage.color.rgb2lab``)."""
    from skimage.color import rgb2lab

    return np.asarray(rgb2lab(rgb), dtype=np.float64)

