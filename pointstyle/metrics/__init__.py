"""Measures of how well a result carries a style and keeps its content, by what they measure.

- :mod:`~pointstyle.metrics.colour`: palette, pattern (variogram) and texture
  (multi-scale local colour statistics) against the style, Lab conversion,
  per-point neighbour colour difference, and :func:`evaluate`, which gathers
  palette, pattern, texture and structure into one JSON-friendly dict for a run;
- :mod:`~pointstyle.metrics.structure`: the style's structure, as a
  bidirectional nearest-neighbour distance between rotation-normalised colour
  patches of the result and of the style (:func:`structure_distance`; the
  measure of structure that passes the calibration of
  :mod:`~pointstyle.metrics.calibration`, where the variogram fails);
- :mod:`~pointstyle.metrics.calibration`: a corpus of results with a known
  order (the style laid on a torus or cylinder by its angles, blotchy, noise,
  palette-only, near misses) to check the measures against;
- :mod:`~pointstyle.metrics.seams`: colour jumps across a suspected cut
  (:func:`cut_ratio`) or inside a band such as an unwrap's poles
  (:func:`seam_ratio`);
- :mod:`~pointstyle.metrics.content`: luminance kept, Chamfer / Hausdorff and
  normal consistency against the content (:func:`content_preservation`);
- :mod:`~pointstyle.metrics.views`: the literature's VGG19 Gram style and
  content losses on renders (:func:`view_losses`; the only one that uses a
  network).

All but the view losses are network-free (numpy / scipy, float64), so a method
cannot score well by fooling its own features. Every name is importable from
here (``pointstyle.metrics.palette_distance``) as well as from its module.
"""

from __future__ import annotations

from .colour import (evaluate, lab, local_statistics, neighbour_difference, palette_distance, pattern_distance,
                     texture_distance, variogram)
from .content import content_preservation
from .seams import cut_ratio, seam_ratio
from .structure import structure_distance
from .views import view_losses

__all__ = ["lab", "palette_distance", "variogram", "pattern_distance", "local_statistics",
           "texture_distance", "structure_distance", "neighbour_difference", "seam_ratio", "cut_ratio",
           "content_preservation", "view_losses", "evaluate"]
