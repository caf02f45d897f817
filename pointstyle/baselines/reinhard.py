"""Reinhard, Ashikhmin, Gooch & Shirley (2001), "Color Transfer between Images".

Each colour channel of the content is shifted and scaled so that its mean and
standard deviation match the style's. The paper works in Ruderman's
decorrelated l-alpha-beta space; here CIE Lab stands in for it (as in most
re-implementations), through ``skimage.color``. It moves the palette's first
two moments and nothing else: no spatial pattern is transferred, which is what
makes it the floor a pattern-aware method has to clear.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import torch

from ..cloud import PointCloud
from ..config import StyleResult
from ..errors import InputTypeError

__all__ = ["reinhard", "reinhard_transfer"]


def reinhard(content: PointCloud, style: PointCloud) -> PointCloud:
    """Reinhard et al. 2001 colour transfer from ``style`` to ``content``.

    In CIE Lab, each channel becomes ``(l - mean_c) * std_s / std_c + mean_s``
    (a channel the content holds constant is set to the style's mean). The
    result is converted back with ``skimage.color.lab2rgb`` and clipped to
    ``[0, 1]``, so where the mapped colours leave the sRGB gamut the output's
    moments fall slightly short of the style's.

    Args:
        content: ``N`` points whose colours are replaced.
        style: ``M`` points that give the target colour statistics.

    Returns:
        A cloud with the content's ``xyz`` and ``normals`` and new ``rgb``
        ``(N, 3)``, in the content's dtype and device.

    Raises:
        InputTypeError: ``content`` or ``style`` is not a :class:`~pointstyle.PointCloud` (a ``TypeError``).
    """
    from skimage.color import lab2rgb, rgb2lab

    for name, value in (("content", content), ("style", style)):
        if not isinstance(value, PointCloud):
            raise InputTypeError(f"{name} must be a PointCloud, got {type(value).__name__}")
    c = rgb2lab(content.rgb.detach().cpu().to(torch.float64).numpy())
    s = rgb2lab(style.rgb.detach().cpu().to(torch.float64).numpy())
    mu_c, sd_c = c.mean(axis=0), c.std(axis=0)
    mu_s, sd_s = s.mean(axis=0), s.std(axis=0)
    scale = np.where(sd_c > 1e-12, sd_s / np.maximum(sd_c, 1e-12), 0.0)
    out = (c - mu_c) * scale + mu_s
    with warnings.catch_warnings():  # out-of-gamut colours: clipped below anyway
        warnings.simplefilter("ignore", UserWarning)
        rgb = np.clip(lab2rgb(out), 0.0, 1.0)
    return content.with_rgb(torch.from_numpy(rgb))


def reinhard_transfer(content: PointCloud, style: PointCloud) -> StyleResult:
    """:func:`reinhard` as a method (``stylize(method="reinhard")``): a closed form, no settings.

    Returns:
        A :class:`~pointstyle.StyleResult` with no history, ``stop_reason="closed-form"``.
    """
    t0 = time.perf_counter()
    cloud = reinhard(content, style)
    return StyleResult(cloud, [], {}, time.perf_counter() - t0, 0.0, "closed-form", {},
                       {"method": "reinhard", "network_init": None}, method="reinhard")
