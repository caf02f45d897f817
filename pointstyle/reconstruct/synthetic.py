"""Captures the library makes itself: a known coloured mesh rendered from calibrated cameras, in IDR's layout.

Tests and benchmarks reconstruct these and compare with the truth: no
download, no GPU. Two scenes, built from code:

- ``"facade"``: a brick building block (1.2 x 0.5 x 0.4 in the unit frame)
  whose front has recessed windows (0.04 deep: concavities a visual hull
  cannot see), seen from an arc of cameras in front, as a building is
  photographed;
- ``"object"``: a smooth bumpy blob with a multi-scale coloured pattern, seen
  from cameras all around (a sphere).

Colours are a procedural 3-D texture of the surface point (sharp brick and
mortar edges, per-brick tints), lit by a fixed light (view-independent), so a
held-out view of the truth can be rendered exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np

from ..capture import Camera
from ..errors import InputError
from .views import MeshScene

__all__ = ["Scene", "make_scene", "arc_cameras", "sphere_cameras", "render_scene", "write_capture",
           "synthetic_capture", "SCENES"]

SCENES = ("facade", "object")
#: the world frame of the written captures: the unit frame scaled by 8 and moved (as BK's scale_mat)
WORLD = np.array([[8.0, 0, 0, 2.5], [0, 8.0, 0, -0.5], [0, 0, 8.0, 10.0], [0, 0, 0, 1.0]])
_LIGHT = np.array([-0.4, -0.6, -0.7]) / np.linalg.norm([-0.4, -0.6, -0.7])
_BACKGROUND = np.array([0.42, 0.42, 0.44])


@dataclass
class Scene:
    """A coloured mesh in the unit frame (y down, cameras on the -z side for the facade).

    Attributes:
        name: ``"facade"`` or ``"object"``.
        vertices, faces: the mesh.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray

    def colour(self, xyz: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """``(n, 3)`` colours in [0, 1] of surface points (texture times a fixed light)."""
        base = _bricks(xyz, self.name) if self.name == "facade" else _pattern(xyz)
        light = 0.72 + 0.28 * np.clip(-(normals @ _LIGHT), 0.0, 1.0)
        return np.clip(base * light[:, None], 0.0, 1.0)


def _hash(*ints: np.ndarray) -> np.ndarray:
    """A deterministic pseudo-random number in [0, 1) per integer tuple."""
    h = np.zeros(np.broadcast(*ints).shape, dtype=np.uint64)
    with np.errstate(over="ignore"):
        for a in ints:
            h = (h ^ np.asarray(a).astype(np.int64).astype(np.uint64)) * np.uint64(0x9E3779B97F4A7C15)
            h ^= h >> np.uint64(29)
    return (h % np.uint64(1 << 20)).astype(np.float64) / float(1 << 20)


# the facade's windows: columns and floors of recessed rectangles on the front (z = -0.2)
_W_COLS = np.linspace(-0.45, 0.45, 6)
_W_ROWS = np.array([-0.12, 0.07])
_W_HALF = np.array([0.045, 0.06])
_W_DEPTH = 0.04
_FRONT_Z = -0.2


def _in_window(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    dx = np.min(np.abs(x[:, None] - _W_COLS[None]), axis=1)
    dy = np.min(np.abs(y[:, None] - _W_ROWS[None]), axis=1)
    return (dx < _W_HALF[0]) & (dy < _W_HALF[1])


def _bricks(xyz: np.ndarray, _: str) -> np.ndarray:
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    course = 0.035
    brick = 0.08
    row = np.floor(y / course).astype(np.int64)
    # running bond; the horizontal coordinate wraps around the block (x on front/back, z on the sides)
    along = np.where(np.abs(np.abs(x) - 0.6) < 1e-3, z + 3.0 * np.sign(x), x)
    shift = (row % 2) * (brick / 2)
    col = np.floor((along + shift) / brick).astype(np.int64)
    fy = y / course - row
    fx = (along + shift) / brick - col
    mortar = (fy < 0.16) | (fx < 0.07)
    tint = _hash(row, col)
    red = np.stack([0.55 + 0.25 * tint, 0.22 + 0.12 * tint, 0.16 + 0.08 * (1 - tint)], axis=1)
    out = np.where(mortar[:, None], np.array([0.86, 0.84, 0.78]), red)
    # windows: dark glass with a light frame, on the recessed panes and their reveals
    win = _in_window(x, y) & (z > _FRONT_Z - 1e-3) & (z < _FRONT_Z + _W_DEPTH + 1e-3)
    dx = np.min(np.abs(x[:, None] - _W_COLS[None]), axis=1)
    dy = np.min(np.abs(y[:, None] - _W_ROWS[None]), axis=1)
    frame = win & ((np.abs(dx - _W_HALF[0]) < 0.008) | (np.abs(dy - _W_HALF[1]) < 0.008) | (dx < 0.004)
                   | (np.abs(dy) < 0.004))
    glass = np.stack([0.16 + 0.1 * _hash(np.floor(x * 40), np.floor(y * 40)), 0.22 + 0.05 * _hash(np.floor(y * 50)),
                      0.3 + 0.1 * _hash(np.floor(x * 30))], axis=1)
    out = np.where(win[:, None], glass, out)
    out = np.where(frame[:, None], np.array([0.93, 0.92, 0.88]), out)
    return out


def _pattern(xyz: np.ndarray) -> np.ndarray:
    """Multi-scale colour: stripes, a checker and cell tints (texture for stereo at several scales)."""
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    cells = _hash(np.floor(x * 9), np.floor(y * 9), np.floor(z * 9))
    fine = ((np.floor(x * 36) + np.floor(y * 36) + np.floor(z * 36)) % 2).astype(np.float64)
    stripe = 0.5 + 0.5 * np.sin(2 * np.pi * 5 * (x + 0.6 * y - 0.3 * z))
    r = 0.25 + 0.5 * cells + 0.15 * fine
    g = 0.2 + 0.45 * stripe + 0.1 * fine
    b = 0.25 + 0.4 * (1 - cells) * stripe + 0.15 * (1 - fine)
    return np.clip(np.stack([r, g, b], axis=1), 0, 1)


def make_scene(name: str = "facade", *, resolution: float = 0.02) -> Scene:
    """The scene's mesh, with edges about ``resolution`` long (unit frame)."""
    import trimesh

    if name == "facade":
        m = trimesh.creation.box(extents=(1.2, 0.5, 0.4))
        while np.max(m.edges_unique_length) > resolution:
            m = m.subdivide()
        v = m.vertices.copy()
        front = np.abs(v[:, 2] - _FRONT_Z) < 1e-9
        inside = front & _in_window(v[:, 0], v[:, 1])
        v[inside, 2] += _W_DEPTH  # recessed (away from the cameras on -z)
        return Scene(name, v, np.asarray(m.faces))
    if name == "object":
        m = trimesh.creation.icosphere(subdivisions=6, radius=0.5)
        v = m.vertices.copy()
        u = v / np.linalg.norm(v, axis=1, keepdims=True)
        bump = (0.06 * np.sin(3 * u[:, 0] + 1) * np.cos(2 * u[:, 1]) + 0.05 * np.sin(4 * u[:, 2] + 2 * u[:, 0])
                + 0.04 * np.cos(5 * u[:, 1] - u[:, 2]))
        v = u * (0.5 + bump)[:, None] * np.array([1.0, 0.8, 0.9])
        return Scene(name, v, np.asarray(m.faces))
    raise InputError(f"scene must be one of {', '.join(map(repr, SCENES))}, got {name!r}")


def _look_at(centre: np.ndarray, target: np.ndarray, K: np.ndarray, w: int, h: int,
             up: np.ndarray = np.array([0.0, -1.0, 0.0])) -> Camera:
    f = target - centre
    f /= np.linalg.norm(f)
    right = np.cross(f, up)  # image x
    right /= np.linalg.norm(right)
    down = np.cross(f, right)  # image y (down)
    R = np.stack([right, down, f])
    return Camera(K=K, R=R, t=-R @ centre, width=w, height=h)


def _intrinsics(w: int, h: int, fov_x_deg: float) -> np.ndarray:
    f = (w / 2) / np.tan(np.radians(fov_x_deg) / 2)
    return np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])


def arc_cameras(n: int, *, width: int = 400, height: int = 240, radius: float = 1.6, spread: float = 70.0,
                fov: float = 60.0) -> list[Camera]:
    """``n`` cameras on an arc in front of the object (on -z), ``spread`` degrees wide, at two heights."""
    K = _intrinsics(width, height, fov)
    cams = []
    for i in range(n):
        a = np.radians(-spread / 2 + spread * i / max(1, n - 1))
        el = np.radians(8.0 if i % 2 else 18.0)
        c = radius * np.array([np.sin(a) * np.cos(el), -np.sin(el), -np.cos(a) * np.cos(el)])
        cams.append(_look_at(c, np.zeros(3), K, width, height))
    return cams


def sphere_cameras(n: int, *, width: int = 320, height: int = 320, radius: float = 1.8, fov: float = 50.0
                   ) -> list[Camera]:
    """``n`` cameras spread evenly on a sphere around the object (a Fibonacci lattice)."""
    K = _intrinsics(width, height, fov)
    cams = []
    g = np.pi * (3 - np.sqrt(5))
    for i in range(n):
        yy = 1 - 2 * (i + 0.5) / n
        r = np.sqrt(1 - yy * yy)
        c = radius * np.array([np.cos(g * i) * r, yy, np.sin(g * i) * r])
        up = np.array([0.0, -1.0, 0.0]) if abs(yy) < 0.95 else np.array([1.0, 0.0, 0.0])
        cams.append(_look_at(c, np.zeros(3), K, width, height, up))
    return cams


def render_scene(scene: Scene, cam: Camera, *, samples: int = 3, blur: float = 0.6,
                 ray_scene: Optional[MeshScene] = None) -> tuple[np.ndarray, np.ndarray]:
    """The true photo (``(H, W, 3)`` float, background grey) and exact mask of ``scene`` from ``cam``.

    ``samples`` x ``samples`` rays per pixel, averaged (a pixel integrates its area), then a Gaussian of
    ``blur`` pixels (a lens's blur), as a camera would; the mask is the pixel centre's hit. ``ray_scene``:
    the scene's :class:`MeshScene`, built once for many views.
    """
    ms = ray_scene if ray_scene is not None else MeshScene(scene.vertices, scene.faces)
    fine = Camera(K=np.array([[samples, 0, 0.5 * samples - 0.5], [0, samples, 0.5 * samples - 0.5], [0, 0, 1.0]])
                  @ cam.K, R=cam.R, t=cam.t, width=cam.width * samples, height=cam.height * samples)
    hits = ms.cast(fine)
    img = np.tile(_BACKGROUND, (fine.height, fine.width, 1))
    m = hits.mask
    tri = scene.faces[hits.face[m]]
    xyz = np.einsum("nk,nkd->nd", hits.bary[m], scene.vertices[tri])
    nrm = hits.normal[m]
    nrm = nrm * np.sign(-(nrm * (xyz - cam.centre)).sum(1, keepdims=True) + 1e-12)  # facing the camera
    img[m] = scene.colour(xyz, nrm)
    img = img.reshape(cam.height, samples, cam.width, samples, 3).mean(axis=(1, 3))
    if blur > 0:
        from scipy.ndimage import gaussian_filter

        img = gaussian_filter(img, sigma=(blur, blur, 0), mode="nearest")
    centre = ms.cast(cam).mask
    return img.astype(np.float32), centre


def write_capture(folder: Union[str, Path], images: Sequence[np.ndarray], masks: Sequence[np.ndarray],
                  cameras: Sequence[Camera], to_world: np.ndarray = WORLD) -> Path:
    """Write photos, masks and unit-frame cameras as an IDR capture (world frame ``to_world``).

    ``world_mat_i`` is the world-to-pixel projection, ``scale_mat_i`` is ``to_world``.
    """
    from PIL import Image

    root = Path(folder)
    (root / "images").mkdir(parents=True, exist_ok=True)
    (root / "mask").mkdir(parents=True, exist_ok=True)
    inv = np.linalg.inv(to_world)
    mats = {}
    for i, (img, m, c) in enumerate(zip(images, masks, cameras)):
        Image.fromarray(np.round(np.clip(img, 0, 1) * 255).astype(np.uint8)).save(root / "images" / f"{i:03d}.png")
        Image.fromarray(np.where(m, 255, 0).astype(np.uint8)).save(root / "mask" / f"{i:03d}.png")
        P = np.eye(4)
        P[:3] = c.P @ inv  # world -> unit -> pixels
        mats[f"world_mat_{i}"] = P
        mats[f"scale_mat_{i}"] = to_world
    np.savez(root / "cameras.npz", **mats)
    return root


def synthetic_capture(folder: Union[str, Path], scene: str = "facade", *, views: int = 24,
                      width: Optional[int] = None, height: Optional[int] = None, resolution: float = 0.02
                      ) -> tuple[Path, Scene, list[Camera]]:
    """Render ``scene`` from ``views`` cameras (an arc for the facade, a sphere for the object) into ``folder``.

    Returns:
        ``(folder, scene, cameras)``: the cameras in the unit frame (the truth to compare with).
    """
    sc = make_scene(scene, resolution=resolution)
    if scene == "facade":
        cams = arc_cameras(views, width=width or 640, height=height or 384)
    else:
        cams = sphere_cameras(views, width=width or 480, height=height or 480)
    ms = MeshScene(sc.vertices, sc.faces)
    shots = [render_scene(sc, c, ray_scene=ms) for c in cams]
    root = write_capture(folder, [s[0] for s in shots], [s[1] for s in shots], cams)
    return root, sc, cams
