"""The method registry: pointstyle's own optimiser and every baseline, through one signature.

Every method is a function ``run(content, style, **settings) -> StyleResult``
with ``content`` and ``style`` already :class:`~pointstyle.PointCloud` s (an image
style is a flat cloud). :func:`pointstyle.stylize` (``method=...``), the CLI's
``--method`` choices and help, and the bench's method table all read this
registry, so a method registered here is available everywhere::

    from pointstyle import methods
    methods.available()          # ['pointstyle', 'reinhard', 'mazeika', ...]
    methods.get("mazeika").summary

A new method: ``methods.register(Method("mine", run_mine, "one line", settings=(...)))``.

Every registered function returns a :class:`~pointstyle.StyleResult` itself, so
nothing here adapts a result. This is the one module of the library that
imports the baselines (``tests/test_layers.py``); they import the layers below
them (data types, networks, losses, the optimiser), never this module or
:mod:`pointstyle.stylize`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable, Optional

from . import baselines
from .cloud import PointCloud
from .config import StyleConfig, StyleResult
from .errors import ConfigError
from .transfer import transfer

__all__ = ["Method", "register", "get", "available", "describe", "COMMON_SETTINGS"]

#: settings every iterative method takes by keyword
COMMON_SETTINGS = ("steps", "seed", "progress")


@dataclass(frozen=True)
class Method:
    """One registered method.

    Attributes:
        name: what ``stylize(method=...)`` and ``--method`` call it.
        run: ``run(content, style, **settings) -> StyleResult``.
        summary: one line for help texts and tables.
        settings: the keyword settings ``run`` takes (``None``: the fields of
            :class:`StyleConfig`, for pointstyle's own method).
        iterative: whether it optimises (has steps and a loss history).
        image_style: the style must be an image (a flat cloud on a pixel grid).
        reference: the paper or source it reproduces.
    """

    name: str
    run: Callable[..., StyleResult]
    summary: str
    settings: Optional[tuple[str, ...]] = None
    iterative: bool = True
    image_style: bool = False
    reference: str = ""


_REGISTRY: dict[str, Method] = {}


def register(method: Method, *, replace: bool = False) -> Method:
    """Add a method (``replace=True`` to redefine a name)."""
    if method.name in _REGISTRY and not replace:
        raise ConfigError(f"a method named {method.name!r} is registered already")
    _REGISTRY[method.name] = method
    return method


def available() -> list[str]:
    """Registered method names, pointstyle's own first."""
    return list(_REGISTRY)


def get(name: str) -> Method:
    """The registered method ``name``.

    Raises:
        ConfigError: no such method (the message lists them).
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError(f"method must be one of {', '.join(available())}; got {name!r}") from None


def describe() -> str:
    """One line per method, for help texts."""
    return "; ".join(f"{m.name}: {m.summary}" for m in _REGISTRY.values())


# ----------------------------------------------------------------------------- the methods
def _run_pointstyle(content: PointCloud, style: PointCloud, config: Optional[StyleConfig] = None,
                    surface: Any = None, **fields: Any) -> StyleResult:
    if config is None:
        config = StyleConfig(**fields)
    elif fields:
        config = config.replace(**fields)
    return transfer(content, style, config, surface=surface)


register(Method("pointstyle", _run_pointstyle,
                "this library: a point network's features matched on the surface (StyleConfig fields)",
                settings=None, reference="this library"))
register(Method("reinhard", baselines.reinhard_transfer, "Lab mean/std recolour (palette only, closed form)",
                settings=(), iterative=False, reference="Reinhard et al. 2001"))
register(Method("mazeika", baselines.mazeika_transfer,
                "PointNet, one layer, Gram/squared/Chamfer/Hausdorff, positions optimised",
                settings=("layer", "loss", "style_weight", "content_weight", "init", "optimise", "steps", "lr",
                          "optimizer", "seed", "network_seed", "progress"),
                reference="Mazeika & Whitehead 2018"))
register(Method("psnet", baselines.psnet_transfer, "two-stream PointNet, Gram on the colour stream",
                settings=("steps", "lr", "content_weight", "style_weight", "seed", "progress", "widths", "tol"),
                reference="Cao et al., WACV 2020"))
_UNWRAP_SETTINGS = ("size", "steps", "content_weight", "style_weight", "use_normals", "perplexity", "seed", "init",
                    "pooling", "progress")
register(Method("unwrap-equirect", functools.partial(baselines.unwrap_transfer, projection="equirect"),
                "equirectangular unwrap + Gatys VGG19, colours read back", settings=_UNWRAP_SETTINGS,
                image_style=True, reference="Visser"))
register(Method("unwrap-tsne", functools.partial(baselines.unwrap_transfer, projection="tsne"),
                "t-SNE unwrap + Gatys VGG19, colours read back", settings=_UNWRAP_SETTINGS, image_style=True,
                reference="Visser"))
