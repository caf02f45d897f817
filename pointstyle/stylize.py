"""The front door: :func:`stylize` runs any registered method, :func:`evaluate_result` scores a result.

The methods live in :mod:`pointstyle.methods` (pointstyle's own optimiser is
:func:`pointstyle.transfer.transfer`), their settings and results in
:mod:`pointstyle.config`, the optimiser loop in :mod:`pointstyle.optim`.
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any, Optional

import numpy as np

from . import methods
from .config import StyleConfig, StyleResult
from .errors import ConfigError, InputError, UnknownSettingError
from .grid import is_flat
from .io import as_cloud, as_mesh, is_mesh_input
from .ops import geometry
from .prepare import find_outliers, normalise_cloud, prepare_style, sampling_regularity
from .transfer import check_outlier_removal

__all__ = ["stylize", "evaluate_result", "mesh_samples"]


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
        content: what to stylise: a :class:`~pointstyle.PointCloud`, a file path, an
            ``(N, 3/6/9)`` numpy array or torch tensor (columns xyz, then rgb, then
            normals), an open3d or trimesh ``PointCloud``, or a **mesh**: a
            ``trimesh.Trimesh``, an ``open3d.geometry.TriangleMesh``, a
            :class:`~pointstyle.mesh.Mesh` or a mesh file (obj / off / stl / glb /
            gltf, a PLY with faces). A mesh is stylised on ``max(mesh_samples, V)``
            surface samples and comes back as ``result.mesh`` (see
            :mod:`pointstyle.mesh`).
        style: any of those (a mesh is sampled), an image path, or an ``(H, W, 3)`` image.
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
        with the new colours; with ``remove_outliers=True``, all but the content's
        stray points (a scan's outliers, far off its surface: their count is
        ``result.info["outliers"]``, and without it a ``UserWarning`` says it).
        For a mesh content, ``result.cloud`` is the surface samples and
        ``result.mesh`` the mesh, with the input's faces and vertex
        order, its colours carried back to the vertices (or baked into a texture,
        ``mesh_colours="texture"``), of the kind passed in (trimesh in, trimesh
        out; open3d in, open3d out; a path gives a trimesh). A baseline that moves
        points (``mazeika``) changes only the mesh's colours.

    Raises:
        ConfigError: an unknown method, setting or value (the message names it);
            ``remove_outliers`` for a mesh content (its vertices are never removed) or a baseline.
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
        if is_mesh_input(content):
            check_outlier_removal(cfg, mesh=True)  # before the mesh is read and sampled
            style_cloud = as_cloud(style, "style")
            return _stylize_mesh(content, style_cloud, lambda c, surface: m.run(c, style_cloud, cfg, surface=surface),
                                 cfg)
        return m.run(as_cloud(content, "content"), as_cloud(style, "style"), cfg)
    if config is not None and config.remove_outliers:
        raise ConfigError(f"remove_outliers is pointstyle's own setting; method {method!r} keeps every point")
    kw = {**(method_options or {}), **settings}
    mesh_kw = {name: kw.pop(name, getattr(config if config is not None else StyleConfig, name))
               for name in ("mesh_samples", "mesh_colours", "texture_size")}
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
    if is_mesh_input(content):
        mesh_cfg = StyleConfig(**mesh_kw, seed=int(kw.get("seed", 0)),  # checks them
                               **({"style_scale": kw["style_scale"]} if "style_scale" in kw else {}))
        style_cloud = as_cloud(style, "style")
        return _stylize_mesh(content, style_cloud, lambda c, surface: m.run(c, style_cloud, **kw), mesh_cfg)
    return m.run(as_cloud(content, "content"), as_cloud(style, "style"), **kw)


def mesh_samples(mesh: Any, style: Any, cfg: StyleConfig) -> Any:
    """The samples a mesh content is stylised on: ``max(mesh_samples, V)`` uniform samples (vertex
    colours), or one per texel of its atlas (``mesh_colours="texture"``: :mod:`pointstyle.texture`,
    the size from ``texture_size`` or from the style's detail at ``style_scale``)."""
    from . import mesh as mesh_
    from . import texture
    from .pyramid import detail_spacing

    mesh = mesh if isinstance(mesh, mesh_.Mesh) else as_mesh(mesh, "content")
    if cfg.mesh_colours != "texture":
        return mesh.sample(mesh_.sample_count(mesh, cfg.mesh_samples), seed=cfg.seed)
    v = mesh.vertices
    texel = None
    if cfg.texture_size is None:  # one texel per style pixel on the surface, and no fewer texel samples
        # than the uniform samples of mesh_colours="vertex" would be
        diagonal = float(np.linalg.norm(v.max(0) - v.min(0)))
        f = mesh.faces
        area = 0.5 * float(np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())
        least = mesh_.sample_count(mesh, cfg.mesh_samples)
        texel = min(detail_spacing(style, cfg.style_scale, is_flat(style)) * diagonal, np.sqrt(area / least))
        for _ in range(3):  # the charts cover less of the image than the first guess says: scale up
            samples = texture.texel_samples(mesh, texture.atlas_for(mesh, None, texel))
            if len(samples.cloud) >= 0.9 * least or max(samples.atlas.shape) >= texture.MAX_AUTO:
                return samples
            texel /= np.sqrt(least / len(samples.cloud)) * 1.02
        return samples
    return texture.texel_samples(mesh, texture.atlas_for(mesh, cfg.texture_size, texel))


def _stylize_mesh(content: Any, style: Any, run: Any, cfg: StyleConfig) -> StyleResult:
    """Sample a mesh content, run the method on the samples, carry the result back to the mesh."""
    import torch

    from . import mesh as mesh_
    from .cloud import PointCloud

    mesh = as_mesh(content, "content")
    samples = mesh_samples(mesh, style, cfg)
    n = len(samples.cloud)
    result = run(samples.cloud, samples)
    v0, faces = mesh.vertices, mesh.faces
    v1 = v0
    info: dict[str, Any] = {"kind": mesh.kind, "vertices": len(v0), "faces": len(faces), "samples": n,
                            "sample_rule": (f"one per texel of a {samples.atlas.shape[0]} x {samples.atlas.shape[1]} "
                                            f"atlas ({samples.atlas.source})" if cfg.mesh_colours == "texture" else
                                            f"max(mesh_samples={cfg.mesh_samples}, vertices={len(v0)}), uniform in "
                                            f"area, seed {cfg.seed}"),
                            "colours": cfg.mesh_colours}
    offsets = result.vertex_offsets
    if offsets is not None:  # back off until no face flips and no self-intersection is added
        kept = mesh_.back_off(v0, faces, offsets)
        v1 = kept.vertices
        if kept.scale != 1.0:
            moved = samples.matrix() @ (kept.scale * offsets)
            xyz = (samples.cloud.xyz.double() + torch.from_numpy(moved)).to(result.cloud.xyz.dtype)
            normals = torch.from_numpy(mesh_.face_normals(v1, faces)[samples.face]).to(xyz.dtype)
            result.cloud = PointCloud(xyz, normals, result.cloud.rgb.to(xyz.dtype))
        result.vertex_offsets = kept.scale * offsets
        info.update(kept.summary(v0, faces, result.vertex_offsets))
    rgb = result.cloud.rgb
    if cfg.mesh_colours == "texture":
        out = mesh.with_(vertices=v1, corner_uv=samples.atlas.corner_uv,
                         texture=samples.texture(rgb, xyz=samples.cloud.xyz.double().numpy()),
                         vertex_rgb=None, face_rgb=None)
        info.update(samples.atlas.summary())
        if samples.atlas.note:
            warnings.warn(f"content: {samples.atlas.note}", stacklevel=3)
    else:
        out = mesh.with_(vertices=v1, vertex_rgb=samples.carry_back(rgb), face_rgb=None, texture=None,
                         corner_uv=None)
    result.mesh = out.to_kind(mesh.kind)
    result.info["mesh"] = info
    return result


def evaluate_result(content: Any, style: Any, result: Any, config: Optional[StyleConfig] = None) -> dict[str, Any]:
    """Score a result with the network-free metrics, in the frame ``stylize`` used.

    The content and result are normalised to their surface's unit diagonal (as
    :func:`stylize` does: stray points left out of the extent, and out of the
    content with ``config.remove_outliers``, then the result's); the style is laid
    out as :func:`stylize` lays it (``config.style_scale``, resampled to the
    content's spacing), so the pattern is compared at the size it was asked to
    appear. See :func:`pointstyle.metrics.evaluate` for the keys.
    """
    import torch

    from . import metrics, texture
    from .cloud import PointCloud

    cfg = config if isinstance(config, StyleConfig) else (
        result.config if isinstance(result, StyleResult) and isinstance(result.config, StyleConfig) else StyleConfig())
    result_cloud = result.cloud if isinstance(result, StyleResult) else as_cloud(result, "result")
    if is_mesh_input(content):  # the samples stylize ran on: same rule, same seed
        mesh = as_mesh(content, "content")
        info = result.info.get("mesh", {}) if isinstance(result, StyleResult) else {}
        content_cloud = (texture.samples_like(mesh, info).cloud if info.get("colours") == "texture"
                         else mesh.sample(len(result_cloud), seed=cfg.seed).cloud)
    else:
        content_cloud = as_cloud(content, "content")
    content_cloud, core, _ = find_outliers(content_cloud, cfg.remove_outliers)
    c, _, _ = normalise_cloud(content_cloud, torch.float64, core)
    h = geometry.point_spacing(c.xyz)
    s = prepare_style(as_cloud(style, "style"), h, cfg.style_scale, cfg.max_style_points, cfg.seed,
                      sampling_regularity(c.xyz))
    if len(result_cloud) != len(c):
        raise InputError(f"result has {len(result_cloud)} points, the content {len(c)}: pass the result of this "
                         "content (and for one made with remove_outliers=True, a config with it)")
    r = PointCloud(c.xyz, c.normals, result_cloud.rgb.detach().double())
    return metrics.evaluate(c, s, r, result_unit=h, style_unit=h)
