"""The named content/style pairs of the benchmarks, sweeps and tests, made from shipped data.

    from pointstyle.data.pairs import pairs
    (name, content, style), = pairs(["blob-stripes"], points=4000)

Every pair is made from code or from data that ships inside a wheel pointstyle
depends on (the demo files of :mod:`pointstyle.data`, ``skimage.data``,
trimesh's primitives, pyvista's example meshes for ``ant-chelsea``): nothing is
downloaded. :func:`load_pair` reads a pair given by name or by files, as a sweep
names it.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Sequence

import numpy as np

from ..errors import ConfigError, MissingDependencyError

__all__ = ["PAIR_NAMES", "pairs", "load_pair", "smooth_colours", "cells_cloud"]


def smooth_colours(cloud):
    """The cloud with a smooth colour ramp over its bounding box (a content without texture)."""
    import torch

    xyz = cloud.xyz.double()
    t = (xyz - xyz.min(0).values) / (xyz.max(0).values - xyz.min(0).values).clamp_min(1e-12)
    rgb = torch.stack([0.35 + 0.45 * t[:, 0], 0.55 + 0.3 * t[:, 2], 0.8 - 0.4 * t[:, 1]], 1)
    return cloud.with_rgb(rgb.to(cloud.xyz.dtype))


def _pyvista_mesh(name: str):
    """A mesh shipped in pyvista's wheel, read with trimesh (pyvista itself is not imported)."""
    import importlib.util

    import trimesh

    spec = importlib.util.find_spec("pyvista")
    if spec is None or spec.origin is None:
        raise MissingDependencyError(f"pair needs pyvista's example mesh {name!r}: pip install pyvista "
                         "(or pip install 'pointstyle[bench]')")
    return trimesh.load(os.path.join(os.path.dirname(spec.origin), "examples", name), force="mesh")


PAIR_NAMES = ("blob-stripes", "blob-coffee", "torus-ihc", "ant-chelsea", "torus-cells", "capsule-bricks")


def cells_cloud(points: int = 20000, seed: int = 0):
    """A coloured *cloud* as a style: a sphere sampled at ``points`` points, painted with
    Voronoi cells (three colours, dark borders) by :func:`pointstyle.networks.data.voronoi`."""
    import trimesh

    from ..cloud import PointCloud
    from ..networks import data

    cloud = PointCloud.from_trimesh(trimesh.creation.icosphere(subdivisions=4), points, seed=seed)
    xyz = cloud.xyz.double().numpy()
    rng = np.random.default_rng(seed)
    seeds = xyz[rng.choice(len(xyz), 160, replace=False)]
    palette = np.array([[0.85, 0.25, 0.2], [0.95, 0.8, 0.3], [0.2, 0.45, 0.75]])
    rgb = data.voronoi(xyz, seeds, palette[rng.integers(0, 3, len(seeds))], border=0.015,
                       border_colour=(0.08, 0.06, 0.05))
    import torch

    return cloud.with_rgb(torch.as_tensor(rgb, dtype=cloud.xyz.dtype))


def pairs(names: Sequence[str] = PAIR_NAMES, points: int = 8000, seed: int = 0) -> list[tuple[str, Any, Any]]:
    """``(name, content, style)`` of benchmark pairs: smooth-coloured shapes, textured styles.

    - ``blob-stripes``: the demo blob and the demo stripes image (both shipped with pointstyle);
    - ``blob-coffee``: the demo blob and ``skimage.data.coffee()``, a photograph;
    - ``torus-ihc``: a trimesh torus with a colour ramp and ``skimage.data.immunohistochemistry()``;
    - ``ant-chelsea``: pyvista's ``ant.ply`` (a real mesh, 912 faces) with a colour ramp
      and ``skimage.data.chelsea()`` (needs ``pip install pyvista``);
    - ``torus-cells``: the ramped torus and a coloured *cloud* as the style (:func:`cells_cloud`);
    - ``capsule-bricks``: a trimesh capsule with a colour ramp and a regular brick wall
      (:func:`pointstyle.data.make_demo.bricks_image`): courses and mortar lines to keep.

    Args:
        names: which pairs.
        points: content points (sampled on the surface).
        seed: seed of the content's surface sample.
    """
    import skimage.data
    import trimesh

    from ..cloud import PointCloud
    from ..grid import image_to_cloud
    from .make_demo import bricks_image, demo_content, demo_style

    makers: dict[str, Callable[[], tuple[Any, Any]]] = {
        "blob-stripes": lambda: (demo_content(points, seed=seed), image_to_cloud(demo_style())),
        "blob-coffee": lambda: (demo_content(points, seed=seed), image_to_cloud(skimage.data.coffee())),
        "torus-ihc": lambda: (smooth_colours(PointCloud.from_trimesh(trimesh.creation.torus(1.0, 0.45), points,
                                                                      seed=seed)),
                              image_to_cloud(skimage.data.immunohistochemistry())),
        "ant-chelsea": lambda: (smooth_colours(PointCloud.from_trimesh(_pyvista_mesh("ant.ply"), points, seed=seed)),
                                image_to_cloud(skimage.data.chelsea())),
        "torus-cells": lambda: (smooth_colours(PointCloud.from_trimesh(trimesh.creation.torus(1.0, 0.45), points,
                                                                        seed=seed)), cells_cloud()),
        "capsule-bricks": lambda: (smooth_colours(PointCloud.from_trimesh(trimesh.creation.capsule(1.5, 0.5), points,
                                                                           seed=seed)),
                                   image_to_cloud(bricks_image())),
    }
    unknown = [n for n in names if n not in makers]
    if unknown:
        raise ConfigError(f"unknown pair(s) {unknown}; choose from {list(makers)}")
    return [(n, *makers[n]()) for n in names]


def load_pair(pair: dict[str, Any], points: int, seed: int):
    """``(content, style)`` of a pair as a sweep gives it: ``{"name": NAME}`` (one of :data:`PAIR_NAMES`,
    ``points`` content points, the sample drawn with ``seed``) or ``{"content": PATH, "style": PATH}``."""
    if "content" in pair:
        from ..io import load

        return load(pair["content"], points, seed=seed), load(pair["style"])
    (_, content, style), = pairs([pair["name"]], points, seed=seed)
    return content, style
