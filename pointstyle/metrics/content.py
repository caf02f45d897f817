"""Content measures: how much of the content a result keeps (lightness, Chamfer / Hausdorff, normals).

Network-free (numpy / scipy).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..cloud import PointCloud
from ..errors import InputError
from . import _checks as chk

__all__ = ["content_preservation"]


def content_preservation(content: PointCloud, result: PointCloud, *, k: int = 16, normals: bool = True) -> dict:
    """How much of the content a result keeps: luminance structure and, for moved points, geometry.

    Args:
        content: the input cloud.
        result: the output cloud, point for point (same ``N``).
        k: neighbours for the normals re-estimated on a moved result.
        normals: re-estimate them at all (``False``: ``normal_consistency`` is
            ``nan`` for a moved result; the costly part at 100k points and more).

    Returns:
        A dict of floats:

        - ``"luminance_corr"``: Pearson correlation of the Lab lightness of
          content and result per point (1: the content's light and dark kept;
          ``nan`` if either is constant);
        - ``"chamfer_rel"``, ``"hausdorff_rel"``: symmetric Chamfer (mean of the
          two mean nearest-neighbour distances) and Hausdorff distance of the
          result's points to the content's, over the content's bounding-box
          diagonal (0 when no point moved);
        - ``"normal_consistency"``: mean ``|n_result . n_content|`` with the
          result's normals re-estimated from its points (1 when no point moved).
    """
    content = chk.cloud("content", content)
    result = chk.cloud("result", result)
    if len(result) != len(content):
        raise InputError(f"result has {len(result)} points, content {len(content)}: they must correspond")
    lc = chk.lab_array(chk.colours("content.rgb", content.rgb))[:, 0]
    lr = chk.lab_array(chk.colours("result.rgb", result.rgb))[:, 0]
    corr = float(np.corrcoef(lc, lr)[0, 1]) if lc.std() > 1e-9 and lr.std() > 1e-9 else float("nan")
    xc = chk.points("content.xyz", content.xyz)
    xr = chk.points("result.xyz", result.xyz)
    diag = float(np.linalg.norm(xc.max(0) - xc.min(0))) or 1.0
    if np.abs(xc - xr).max() <= 1e-6 * diag:  # not moved (up to the round-off of a normalise / restore)
        return {"luminance_corr": corr, "chamfer_rel": 0.0, "hausdorff_rel": 0.0, "normal_consistency": 1.0}
    d_rc, _ = cKDTree(xc).query(xr)
    d_cr, _ = cKDTree(xr).query(xc)
    consistency = float("nan")
    if normals:
        from ..ops.geometry import estimate_normals

        n_r = estimate_normals(xr, k=min(k, len(xr) - 1))
        n_c = chk.to_numpy("content.normals", content.normals)
        n_c = n_c / np.linalg.norm(n_c, axis=1, keepdims=True).clip(1e-12)
        consistency = float(np.abs((n_r * n_c).sum(1)).mean())
    return {"luminance_corr": corr, "chamfer_rel": float(0.5 * (d_rc.mean() + d_cr.mean()) / diag),
            "hausdorff_rel": float(max(d_rc.max(), d_cr.max()) / diag), "normal_consistency": consistency}
