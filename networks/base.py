"""What every point network of pointstyle provides: named layer taps."""

from __future__ import annotations

import abc
from typing import Any, Optional, Sequence

import torch
from torch import nn

from ..cloud import PointCloud
from ..errors import ConfigError
from ..ops.geometry import Neighbourhoods

__all__ = ["TapNetwork"]


class TapNetwork(nn.Module, abc.ABC):
    """A point network whose forward returns ``{tap name: (N_tap, C_tap) features}``.

    This is everything :func:`pointstyle.stylize` (and the baselines, metrics and
    sweeps) use of a network; a new network subclasses this, sets the class
    attributes below and implements :meth:`forward` (and :meth:`prepare` /
    :meth:`precompute` if it has neighbourhoods).

    Attributes:
        taps: tap names in order of depth; ``"global"`` (one row for the whole
            cloud) may be among them, every other tap is per point (or per point
            of a pyramid level).
        default_layers: the taps the style is matched at by default (``None``:
            every per-point tap).
        k: neighbours per point that :meth:`prepare` needs; a cloud needs at
            least ``max(k, 3)`` points.
        weights_options: the values of ``weights`` it can honour (of
            :data:`pointstyle.networks.WEIGHTS`: ``"pretrained"``, ``"trained"``,
            ``"random"``, ``"none"``); :func:`pointstyle.networks.load` refuses the others.
        default_weights: what ``weights=None`` means for it.
        init: the weights it holds, set by :func:`pointstyle.networks.load`: ``"pretrained"``
            (made elsewhere, e.g. VGG19's), ``"trained"`` (the library's, shipped or given),
            ``"random"`` (seeded, untrained) or ``"none"`` (nothing to learn).
        weights_sha256: hash of the weights file it read, else ``None``.
        config: the architecture's arguments (recorded with every result).
        moves_positions: whether gradients reach ``xyz`` (offsets need it).
        default_loss: the style loss used when ``StyleConfig.style_loss`` is ``None``.
        thread_deterministic: the same bytes at any torch thread count (else pointstyle runs the
            network on one thread).
        reads_style_grid: the network reads an image style on its own pixel grid
            (one stencil step = one style pixel at ``style_scale``) rather than
            resampled to the content's spacing and sampling pattern.
    """

    taps: tuple[str, ...] = ()
    default_layers: Optional[tuple[str, ...]] = None
    k: int = 16
    weights_options: tuple[str, ...] = ("random",)
    default_weights: str = "random"
    init: str = "random"
    weights_sha256: Optional[str] = None
    config: dict = {}
    moves_positions: bool = True
    default_loss: str = "swd"
    thread_deterministic: bool = True
    reads_style_grid: bool = False

    def per_point_taps(self) -> tuple[str, ...]:
        """Every tap but ``"global"``."""
        return tuple(t for t in self.taps if t != "global")

    def style_layers(self, layers: Optional[Sequence[str]] = None) -> list[str]:
        """``layers`` checked against :attr:`taps`, or the default ones.

        Raises:
            ConfigError: a name that is not a tap (the message lists the taps).
        """
        if layers is None:
            return list(self.default_layers or self.per_point_taps())
        for name in layers:
            if name not in self.taps:
                raise ConfigError(f"layers: {name!r} is not a tap of {type(self).__name__}; taps are "
                                  f"{list(self.taps)}")
        return list(layers)

    def prepare(self, cloud: PointCloud, *, spacing: Optional[float] = None,
                direction: Any = None) -> Optional[Neighbourhoods]:
        """What the network needs that depends on positions only (neighbourhoods, pyramid),
        computed once for a cloud whose points do not move. ``spacing`` is the length
        of one kernel unit at level 0 (default: the cloud's point spacing); ``direction``
        the global direction its tangent frames follow (``None``: "up", see
        :func:`pointstyle.ops.geometry.parse_direction`)."""
        return None

    def precompute(self, xyz: torch.Tensor, nbh: Any) -> dict[str, Any]:
        """Keyword arguments of :meth:`forward` that depend on positions only (e.g. kernel
        weights), valid while ``xyz`` does not change; ``{}`` if there are none."""
        return {}

    @abc.abstractmethod
    def forward(
        self,
        xyz: torch.Tensor,
        normals: torch.Tensor,
        rgb: torch.Tensor,
        nbh: Optional[Neighbourhoods] = None,
    ) -> dict[str, torch.Tensor]:
        """Features at every tap for a cloud given as ``(N, 3)`` tensors."""
