"""pointstyle's own method: give a content cloud the look of a style.

:func:`transfer` optimises the content's colours (a multi-resolution colour
field, kept in [0, 1] by a penalty) and, with ``offsets=True``, its positions,
so that the features of a network at selected taps (by default ``vgg19`` for an
image style, the trained ``local`` network for a cloud style; Gram, sliced
Wasserstein, nearest-neighbour and set losses) match the style's, optionally
keeping the content's own features at one tap.

Both clouds are first brought to a common scale (:mod:`pointstyle.prepare`):
each to unit bounding-box diagonal (the content's surface's: a few stray points
far off, a scan's outliers, are left out of its extent), the style then multiplied by
``style_scale`` and laid at the content's point spacing (an image on its own
pixel grid for ``vgg19``), so one kernel unit means the same length on both.
A dense content is not optimised point by point: :mod:`pointstyle.pyramid`
plans a working sample of about one point per style pixel and coarse-to-fine
stages over it.

One module per job:

- :mod:`~pointstyle.transfer.objective`: the loss terms (:func:`style_term` per
  tap, palette, content, smoothness) and :class:`~.objective.Objective`, which
  sums them for one stage;
- :mod:`~pointstyle.transfer.offsets`: how positions move (free per-point
  offsets, or a mesh's vertices along their normals with a fold barrier);
- :mod:`~pointstyle.transfer.stage`: one stage, prepared and optimised
  (:func:`~.stage.run_stage`, the loop is :func:`pointstyle.optim.minimise`);
- :mod:`~pointstyle.transfer.run`: the run (:func:`transfer`): the network, the
  stages, the colours carried between them and to every point, the result.
"""

from .objective import style_term
from .offsets import bounded_offsets
from .run import check_outlier_removal, transfer

__all__ = ["transfer", "check_outlier_removal", "style_term", "bounded_offsets"]
