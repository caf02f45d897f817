"""The front door: :func:`stylize` runs any registered method, :func:`evaluate_result` scores a result.

The methods live in :mod:`pointstyle.methods` (pointstyle's own optimiser is
:func:`pointstyle.transfer.transfer`), their settings and results in
:mod:`pointstyle.config`, the optimiser loop in :mod:`pointstyle.optim`.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Optional

from . import methods
from .config import StyleConfig, StyleResult
from .errors import ConfigError, InputError, UnknownSettingError
from .io import as_cloud, as_mesh, is_mesh_input
from .ops import geometry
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
        with the new colours. For a mesh content, ``result.cloud`` is the surface
        samples and ``result.mesh`` the mesh, with the input's faces and vertex
        order, its colours carried back to the vertices (or baked into a texture,
        ``mesh_colours="texture"``), of the kind passed in (trimesh in, trimesh
        out; open3d in, open3d out; a path gives a trimesh). A baseline that moves
        points (``mazeika``) changes only the mesh's colours.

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
        if is_mesh_input(content):
            style_cloud = as_cloud(style, "style")
            return _stylize_mesh(content, lambda c, surface: m.run(c, style_cloud, cfg, surface=surface),
                                 cfg.mesh_samples, cfg.mesh_colours, cfg.seed)
        return m.run(as_cloud(content, "content"), as_cloud(style, "style"), cfg)
    kw = {**(method_options or {}), **settings}
    mesh_kw = {name: kw.pop(name, getattr(config if config is not None else StyleConfig, name))
               for name in ("mesh_samples", "mesh_colours")}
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
        StyleConfig(**mesh_kw)  # checks them
        style_cloud = as_cloud(style, "style")
        return _stylize_mesh(content, lambda c, surface: m.run(c, style_cloud, **kw), mesh_kw["mesh_samples"],
                             mesh_kw["mesh_colours"], int(kw.get("seed", 0)))
    return m.run(as_cloud(content, "content"), as_cloud(style, "style"), **kw)


def _stylize_mesh(content: Any, run: Any, mesh_samples: int, mesh_colours: str, seed: int) -> StyleResult:
    """Sample a mesh content, run the method on the samples, carry the result back to the mesh."""
    import torch

    from . import mesh as mesh_
    from .cloud import PointCloud

    mesh = as_mesh(content, "content")
    if mesh_colours == "texture" and mesh.corner_uv is None:
        raise InputError("content: mesh_colours='texture' needs a mesh with a UV map; this one has none "
                         "(use the default mesh_colours='vertex')")
    n = mesh_.sample_count(mesh, mesh_samples)
    samples = mesh.sample(n, seed=seed)
    result = run(samples.cloud, samples)
    v0, faces = mesh.vertices, mesh.faces
    v1 = v0
    info: dict[str, Any] = {"kind": mesh.kind, "vertices": len(v0), "faces": len(faces), "samples": n,
                            "sample_rule": f"max(mesh_samples={mesh_samples}, vertices={len(v0)}), uniform in area, "
                                           f"seed {seed}",
                            "colours": mesh_colours}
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
    if mesh_colours == "texture":
        out = mesh.with_(vertices=v1, texture=samples.bake(rgb, xyz=samples.cloud.xyz.double().numpy()),
                         vertex_rgb=None, face_rgb=None)
        info["texture"] = list(out.texture.shape[:2])
    else:
        out = mesh.with_(vertices=v1, vertex_rgb=samples.carry_back(rgb), face_rgb=None, texture=None,
                         corner_uv=None)
    result.mesh = out.to_kind(mesh.kind)
    result.info["mesh"] = info
    return result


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

    cfg = config if isinstance(config, StyleConfig) else (
        result.config if isinstance(result, StyleResult) and isinstance(result.config, StyleConfig) else StyleConfig())
    result_cloud = result.cloud if isinstance(result, StyleResult) else as_cloud(result, "result")
    if is_mesh_input(content):  # the samples stylize ran on: same count, same seed
        content_cloud = as_mesh(content, "content").sample(len(result_cloud), seed=cfg.seed).cloud
    else:
        content_cloud = as_cloud(content, "content")
    c, _, _ = normalise_cloud(content_cloud, torch.float64)
    h = geometry.point_spacing(c.xyz)
    s = prepare_style(as_cloud(style, "style"), h, cfg.style_scale, cfg.max_style_points, cfg.seed,
                      sampling_regularity(c.xyz))
    if len(result_cloud) != len(c):
        raise InputError(f"result has {len(result_cloud)} points, the content {len(c)}: pass the result of this "
                         "content")
    r = PointCloud(c.xyz, c.normals, result_cloud.rgb.detach().double())
    return metrics.evaluate(c, s, r, result_unit=h, style_unit=h)
