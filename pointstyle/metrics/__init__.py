"""Measures of how well a result carries a style and keeps its content, by what they measure.

- :mod:`~pointstyle.metrics.colour`: palette, pattern (variogram) and texture
  (multi-scale local colour statistics) against the style, Lab conversion,
  per-point neighbour colour difference, and :func:`evaluate`, which gathers
  palette, pattern, texture and structure into one JSON-friendly dict for a run;
- :mod:`~pointstyle.metrics.structure`: the style's structure, as a
  bidirectional nearest-neighbour distance between rotation-normalised colour
  patches of the result and of the style (:func:`structure_distance`; the
  measure of structure that passes the calibration of
  :mod:`~pointstyle.data.calibration`, where the variogram fails);
- :mod:`~pointstyle.metrics.seams`: colour jumps across a suspected cut
  (:func:`cut_ratio`) or inside a band such as an unwrap's poles
  (:func:`seam_ratio`), and where an equirectangular unwrap cuts and squashes
  (:func:`equirect_cut_sides`, :func:`equirect_seam_bands`);
- :mod:`~pointstyle.metrics.content`: luminance kept, Chamfer / Hausdorff and
  normal consistency against the content (:func:`content_preservation`);
- :mod:`~pointstyle.metrics.views`: the literature's VGG19 Gram style and
  content losses on renders (:func:`view_losses`; the only one that uses a
  network).

All but the view losses are network-free (numpy / scipy, float64), so a method
cannot score well by fooling its own features. The measures are checked
against a corpus of results of known order (the style laid on a torus by its
angles, blotchy, noise, palette-only, near misses):
:mod:`pointstyle.data.calibration`. Every name is importable from
here (``pointstyle.metrics.palette_distance``) as well as from its module.
"""

from __future__ import annotations

from .colour import (evaluate, lab, local_statistics, neighbour_difference, palette_distance, pattern_distance, specks,
                     texture_distance, variogram)
from .content import content_preservation
from .seams import cut_ratio, equirect_cut_sides, equirect_seam_bands, seam_ratio
from .structure import structure_distance
from .views import view_losses

__all__ = ["lab", "palette_distance", "variogram", "pattern_distance", "local_statistics",
           "texture_distance", "structure_distance", "neighbour_difference", "specks", "seam_ratio", "cut_ratio",
           "equirect_cut_sides", "equirect_seam_bands",
           "content_preservation", "view_losses", "evaluate"]
