"""Baselines a stylised cloud is compared against; each method returns a :class:`~pointstyle.StyleResult`.

The library reaches them only through the method registry
(:mod:`pointstyle.methods`, ``stylize(method=...)``).

- :func:`reinhard_transfer`: Reinhard et al. 2001 colour transfer (per-channel
  mean and standard deviation matching, :func:`reinhard`); a palette-only
  reference with no pattern.
- :func:`mazeika_transfer`: Mazeika & Whitehead 2018, PointNet features at one
  layer, squared / Gram / Chamfer / Hausdorff losses, positions optimised.
- :func:`psnet_transfer`: PSNet-like (Cao et al. 2020) colour transfer with a
  two-stream PointNet (:class:`PSNetTwoStream`, random weights).
- :func:`unwrap_transfer`: Visser's 2-D route: an equirectangular or t-SNE
  unwrap, Gatys on the image (:mod:`~pointstyle.baselines.gatys`), colours read back.
"""

from .mazeika import mazeika_transfer
from .psnet import PSNetTwoStream, psnet_transfer
from .reinhard import reinhard, reinhard_transfer
from .unwrap import unwrap_transfer

__all__ = ["reinhard", "reinhard_transfer", "mazeika_transfer", "psnet_transfer", "PSNetTwoStream", "unwrap_transfer"]
