"""Make the demo data shipped in the package (run once; the files are committed).

    python -m pointstyle.data.make_demo

- ``demo_content.ply``: 8000 points sampled from a bumpy blob with a flat-ish
  top (a surface facing straight up, where a naive tangent frame breaks), coloured
  by a smooth gradient.
- ``demo_style.png``: a 256 x 256 procedural texture: wavy diagonal stripes in
  two colours with small dots between them.

Both are made by this project from code (no third-party data).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def demo_mesh():
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=5)
    v = m.vertices.copy()
    d = v / np.linalg.norm(v, axis=1, keepdims=True)
    bump = 0.12 * np.sin(3 * d[:, 0] + 1.0) * np.cos(2 * d[:, 1]) + 0.08 * np.sin(4 * d[:, 2] + 0.5)
    v = d * (1.0 + bump)[:, None]
    v[:, 2] *= 0.8
    v[:, 2] = np.minimum(v[:, 2], 0.55)  # a flat top, facing straight up
    v[:, 0] *= 1.25
    return trimesh.Trimesh(v, m.faces, process=True)


def demo_content(points: int = 8000, seed: int = 0):
    import torch

    from ..cloud import PointCloud

    cloud = PointCloud.from_trimesh(demo_mesh(), points, seed=seed)
    xyz = cloud.xyz.numpy().astype(np.float64)
    t = (xyz - xyz.min(0)) / (xyz.max(0) - xyz.min(0))
    rgb = np.stack([0.35 + 0.45 * t[:, 0], 0.55 + 0.3 * t[:, 2], 0.8 - 0.4 * t[:, 1]], 1).clip(0, 1)
    return cloud.with_rgb(torch.from_numpy(rgb.astype(np.float32)))


def demo_style(size: int = 256, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    a = np.radians(30)
    u = xx * np.cos(a) + yy * np.sin(a)
    w = yy * np.cos(a) - xx * np.sin(a)
    phase = u + 6 * np.sin(w / 18.0)
    stripes = 0.5 + 0.5 * np.sin(2 * np.pi * phase / 28.0)
    navy = np.array([0.10, 0.15, 0.40])
    orange = np.array([0.95, 0.55, 0.15])
    img = navy * (1 - stripes[..., None] ** 3) + orange * stripes[..., None] ** 3
    # cream dots on the dark bands
    dots = np.zeros((size, size))
    for _ in range(140):
        cy, cx = rng.uniform(0, size, 2)
        dots = np.maximum(dots, ((yy - cy) ** 2 + (xx - cx) ** 2 < 3.5 ** 2) * (stripes < 0.3))
    img = img * (1 - dots[..., None]) + np.array([0.95, 0.92, 0.8]) * dots[..., None]
    img += rng.normal(0, 0.02, img.shape)
    return np.round(img.clip(0, 1) * 255).astype(np.uint8)


def bricks_image(size: int = 256, *, brick: tuple[int, int] = (32, 14), mortar: int = 3, seed: int = 0
                 ) -> np.ndarray:
    """A regular brick wall: courses of red-brown bricks (each its own shade, a little grain),
    every other course offset by half a brick, light mortar lines between them.

    Args:
        size: image side, pixels.
        brick: brick width and height in pixels, mortar included.
        mortar: mortar line width, pixels.
        seed: seed of the shades and grain.

    Returns:
        ``(size, size, 3)`` uint8 image.
    """
    rng = np.random.default_rng(seed)
    bw, bh = brick
    rows, cols = np.mgrid[0:size, 0:size]
    course = rows // bh
    shifted = cols + (course % 2) * (bw // 2)
    index = course * (size // bw + 2) + shifted // bw
    shades = np.array([0.62, 0.24, 0.17]) + rng.normal(0.0, 0.05, size=(int(index.max()) + 1, 1)) * [1.0, 0.6, 0.5]
    img = shades[index] + rng.normal(0.0, 0.02, size=(size, size, 1))
    is_mortar = (rows % bh < mortar) | (shifted % bw < mortar)
    img[is_mortar] = [0.84, 0.8, 0.72]
    return (np.clip(img, 0.0, 1.0) * 255).round().astype(np.uint8)


def main() -> None:
    from PIL import Image

    from ..io import save

    save(demo_content(), HERE / "demo_content.ply", force=True)
    Image.fromarray(demo_style()).save(HERE / "demo_style.png")
    print("wrote", HERE / "demo_content.ply", HERE / "demo_style.png")


if __name__ == "__main__":
    main()
