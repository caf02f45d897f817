"""The front door: :func:`stylize` runs any registered method, :func:`evaluate_result` scores a result.

The methods live in :mod:`pointstyle.methods` (pointstyle's own optimiser is
:func:`pointstyle.transfer.transfer`), their settings and results in
:mod:`pointstyle.config`, the optimiser loop in :mod:`pointstyle.optim`.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Optional

from . import geometry, methods
from .config import StyleConfig, StyleResult
from .errors import ConfigError, InputError, UnknownSettingError
from .io import as_cloud
from .prepare import normalise_cloud, prepare_style, sampling_regularity

__all__ = ["stylize", "evaluate_result"]


def stylize(
    content: Any,
    style: Any,
    config: Optional[StyleConfig] = None,
    *,
    method: str = "pointstyle",
    method_options: Optional[dict[str, Any]] = None,
    **settings: Any,
) -> StyleResult:
    """Give ``content`` the colours (and with offsets, the relief) of ``style``.

    Args:
        content: the cloud to stylise: a :class:`~pointstyle.PointCloud` or a path
            to a cloud or mesh.
        style: a coloured cloud, a mesh or image path, or an ``(H, W, 3)`` image.
        config: pointstyle's settings; keyword ``settings`` replace its fields
            (``stylize(c, s, steps=10)``). For a baseline, its ``steps``, ``seed``
            and ``progress`` are used.
        method: a name of :func:`pointstyle.methods.available`: ``"pointstyle"``
            (this library) or a baseline through the same interface:
            ``"reinhard"``, ``"mazeika"``, ``"psnet"``, ``"unwrap-equirect"``,
            ``"unwrap-tsne"``.
        method_options: a baseline's own keyword arguments (they may also be
            given as keywords).
        **settings: :class:`StyleConfig` fields for pointstyle, the baseline's
            keywords otherwise.

    Returns:
        A :class:`StyleResult`; ``result.cloud`` has every content point in order,
        at the content's positions (moved by the offsets when ``offsets=True``)
        with the new colours.

    Raises:
        ConfigError: an unknown method, setting or value (the message names it).
        InputError: an input that cannot be used (the message names it).
    """
    m = methods.get(method)
    if m.settings is None:  # pointstyle's own: StyleConfig fields, checked before any loading
        if method_options:
            raise ConfigError("method_options is only for baselines; pointstyle's settings are StyleConfig fields")
        known = {f.name for f in dataclasses.fields(StyleConfig)}
        unknown = sorted(set(settings) - known)
        if unknown:
            raise UnknownSettingError(f"unknown setting(s) {unknown} for method 'pointstyle': see StyleConfig's "
                                      "fields (a baseline's own options go with its method=)")
        cfg = (config.replace(**settings) if settings else config) if config is not None else StyleConfig(**settings)
        return m.run(as_cloud(content, "content"), as_cloud(style, "style"), cfg)
    kw = {**(method_options or {}), **settings}
    if config is not None:
        for name in methods.COMMON_SETTINGS:
            if name in m.settings:
                kw.setdefault(name, getattr(config, name))
    allowed = set(m.settings) if m.iterative else set(methods.COMMON_SETTINGS)  # a closed form ignores them
    unknown = sorted(set(kw) - allowed)
    if unknown:
        raise UnknownSettingError(f"method {method!r} takes {', '.join(m.settings) or 'no settings'} (as keywords or "
                                  f"method_options); got {unknown}")
    if not m.iterative:
        kw = {}
    return m.run(as_cloud(content, "content"), as_cloud(style, "style"), **kw)


def evaluate_result(content: Any, style: Any, result: Any, config: Optional[StyleConfig] = None) -> dict[str, Any]:
    """Score a result with the network-free metrics, in the frame ``stylize`` used.

    The content and result are normalised to unit diagonal; the style is laid
    out as :func:`stylize` lays it (``config.style_scale``, resampled to the
    content's spacing), so the pattern is compared at the size it was asked to
    appear. See :func:`pointstyle.metrics.evaluate` for the keys.
    """
    import torch

    from . import metrics
    from .cloud import PointCloud

    cfg = config if isinstance(config, StyleConfig) else StyleConfig()
    c, _, _ = normalise_cloud(as_cloud(content, "content"), torch.float64)
    h = geometry.point_spacing(c.xyz)
    s = prepare_style(as_cloud(style, "style"), h, cfg.style_scale, cfg.max_style_points, cfg.seed,
                      sampling_regularity(c.xyz))
    result_cloud = result.cloud if isinstance(result, StyleResult) else as_cloud(result, "result")
    if len(result_cloud) != len(c):
        raise InputError(f"result has {len(result_cloud)} points, the content {len(c)}: pass the result of this "
                         "content")
    r = PointCloud(c.xyz, c.normals, result_cloud.rgb.detach().double())
    return metrics.evaluate(c, s, r, result_unit=h, style_unit=h)
