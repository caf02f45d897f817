"""Masked, calibrated photos of an object: cameras, images, masks, and the readers of two layouts.

A :class:`Capture` is what a photogrammetry or neural-reconstruction tool hands
over: ``N`` photos of one object, a mask per photo (white on the object) and a
calibrated pinhole camera per photo. Two layouts are read:

- **IDR / DTU** (``lioryariv/idr``, ``Fabisser/stylesdf``): ``images/`` (any
  image files, sorted by name), ``mask/`` or ``masks/`` (one per image, sorted
  the same way; JPEG masks are thresholded at 127), and ``cameras.npz`` with
  ``world_mat_i`` (``K [R | t]`` padded to 4x4: world to pixels, pixel (0, 0)
  the top-left corner) and optionally ``scale_mat_i`` (the same for every view:
  maps a unit sphere around the object to world coordinates).
- **COLMAP** (a sparse model: ``cameras``, ``images`` and ``points3D``, as
  ``.txt`` or ``.bin``, in the folder itself or in ``sparse/``, ``sparse/0/``),
  read with pycolmap, with the photos in ``images/`` and masks, if any, in
  ``masks/`` (``<image name>.png`` or ``<image stem>.png``). Without masks the
  whole photo counts as the object. Radial distortion must be negligible
  (``SIMPLE_RADIAL``/``RADIAL`` with ``|k| < 0.05`` is read as a pinhole, and
  said; stronger distortion is an error: undistort the photos first).

A COLMAP ``points3D.txt`` / ``.bin`` on its own loads as a coloured cloud
(:func:`read_colmap_points`; ``ps.load("points3D.txt")`` calls it).

Every check that can fail runs when the capture is read, before any work:
fewer than two views, a missing or unreadable mask, cameras that do not match
the images in number or size, an empty mask, a camera that looks away from
the masked object. The messages name the file and the problem.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

from .errors import FileFormatError, InputError, InputFileNotFoundError

__all__ = ["Camera", "Capture", "SparsePoints", "read_capture", "read_idr", "read_colmap", "read_colmap_points",
           "IMAGE_SUFFIXES", "COLMAP_POINT_FILES"]

PathLike = Union[str, "os.PathLike[str]"]  # noqa: F821

#: photo and mask files a capture folder may hold
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
#: file names that :func:`pointstyle.load` reads as a COLMAP point list
COLMAP_POINT_FILES = ("points3d.txt", "points3d.bin")
#: a COLMAP radial distortion below this is read as a pinhole (it moves a corner pixel by well under a pixel
#: at the sizes here only when smaller; the value is reported in ``Capture.notes``)
MAX_RADIAL = 0.05


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: ``x_pixel ~ K (R X + t)``.

    Pixel coordinates are those of OpenCV, IDR and open3d's ray casting: the pixel in column ``i``, row
    ``j`` (from the top-left) is centred at ``(u, v) = (i, j)``.

    Attributes:
        K: ``(3, 3)`` intrinsics (``K[2, 2] = 1``).
        R: ``(3, 3)`` world-to-camera rotation (``det = +1``).
        t: ``(3,)`` world-to-camera translation.
        width, height: the image size in pixels this camera is calibrated for.
    """

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int

    @classmethod
    def from_projection(cls, P: np.ndarray, width: int, height: int) -> "Camera":
        """Split a ``(3, 4)`` (or padded ``(4, 4)``) projection ``P = K [R | t]`` (RQ decomposition).

        Raises:
            InputError: ``P`` is not a finite projection with an invertible left ``3 x 3`` block.
        """
        from scipy.linalg import rq

        P = np.asarray(P, dtype=np.float64)[:3, :4]
        if P.shape != (3, 4) or not np.isfinite(P).all():
            raise InputError(f"a camera projection must be a finite 3 x 4 matrix, got shape {P.shape}")
        M = P[:, :3]
        if abs(np.linalg.det(M)) < 1e-12 * max(1.0, np.abs(M).max()) ** 3:
            raise InputError("a camera projection's left 3 x 3 block is singular")
        K, R = rq(M)
        fix = np.diag(np.sign(np.diag(K)))  # positive focal lengths and K[2, 2]
        K, R = K @ fix, fix @ R
        t = np.linalg.solve(K, P[:, 3])
        if np.linalg.det(R) < 0:  # P was given up to a negative scale
            R, t = -R, -t
        K = K / K[2, 2]
        return cls(K=K, R=R, t=t, width=int(width), height=int(height))

    @property
    def P(self) -> np.ndarray:
        """``(3, 4)`` projection ``K [R | t]``."""
        return self.K @ np.concatenate([self.R, self.t[:, None]], axis=1)

    @property
    def centre(self) -> np.ndarray:
        """``(3,)`` the camera centre in world coordinates."""
        return -self.R.T @ self.t

    @property
    def forward(self) -> np.ndarray:
        """``(3,)`` the unit viewing direction (the optical axis) in world coordinates."""
        return self.R[2]

    @property
    def extrinsic(self) -> np.ndarray:
        """``(4, 4)`` world-to-camera matrix."""
        e = np.eye(4)
        e[:3, :3], e[:3, 3] = self.R, self.t
        return e

    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates ``(n, 2)`` (``u = (P X)_0 / (P X)_2`` right, ``v`` down; pixel ``(i, j)`` centred
        at ``(i, j)``) and depths ``(n,)`` along the optical axis of world points ``X: (n, 3)``."""
        Xc = np.asarray(X, dtype=np.float64) @ self.R.T + self.t
        z = Xc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (Xc @ self.K.T)[:, :2] / z[:, None]
        return uv, z

    def scaled(self, s: float) -> "Camera":
        """The same camera for the image resized by ``s``: pixel centres move as ``u' = s (u + 1/2) - 1/2``."""
        S = np.array([[s, 0.0, 0.5 * s - 0.5], [0.0, s, 0.5 * s - 0.5], [0.0, 0.0, 1.0]])
        return Camera(K=S @ self.K, R=self.R, t=self.t, width=int(round(self.width * s)),
                      height=int(round(self.height * s)))

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """Unit world directions ``(n, 3)`` through pixel coordinates ``(n, 2)``."""
        uv1 = np.concatenate([np.asarray(pixels, dtype=np.float64), np.ones((len(pixels), 1))], axis=1)
        d = np.linalg.solve(self.K, uv1.T).T @ self.R
        return d / np.linalg.norm(d, axis=1, keepdims=True)


@dataclass(frozen=True)
class SparsePoints:
    """A sparse reconstruction's points: ``xyz: (n, 3)`` world coordinates, ``rgb: (n, 3)`` in [0, 1]."""

    xyz: np.ndarray
    rgb: np.ndarray


@dataclass(frozen=True)
class Capture:
    """Calibrated photos of one object, their masks, and where the object lies.

    Attributes:
        root: the folder it was read from (or written to).
        names: one name per view (the image file's stem).
        image_paths: the photos.
        mask_paths: the masks (``None`` entries: no mask, the whole photo is the object).
        cameras: one :class:`Camera` per view.
        to_world: ``(4, 4)`` map from the *unit frame* (a unit sphere around the object, IDR's
            ``scale_mat``) to world coordinates. Reconstruction works in the unit frame and
            writes world coordinates.
        points: COLMAP's sparse cloud of the same views where the capture has one
            (:class:`SparsePoints`, world coordinates), else ``None``.
        layout: ``"idr"``, ``"colmap"`` or ``"synthetic"``.
        notes: what was assumed while reading (e.g. a small radial distortion ignored).
    """

    root: Path
    names: tuple[str, ...]
    image_paths: tuple[Path, ...]
    mask_paths: tuple[Optional[Path], ...]
    cameras: tuple[Camera, ...]
    to_world: np.ndarray
    points: Any = None
    layout: str = "idr"
    notes: tuple[str, ...] = field(default=())

    def __len__(self) -> int:
        return len(self.cameras)

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` of the photos (every view has the same)."""
        return self.cameras[0].width, self.cameras[0].height

    def image(self, i: int, scale: float = 1.0) -> np.ndarray:
        """View ``i``'s photo as ``(H, W, 3)`` float32 in [0, 1], area-resized by ``scale``."""
        return _read_rgb(self.image_paths[i], scale)

    def mask(self, i: int, scale: float = 1.0) -> np.ndarray:
        """View ``i``'s mask as ``(H, W)`` bool, area-resized by ``scale`` (then thresholded at one half)."""
        p = self.mask_paths[i]
        if p is None:
            w, h = self.cameras[i].scaled(scale).width, self.cameras[i].scaled(scale).height
            return np.ones((h, w), dtype=bool)
        return _read_mask(p, scale)

    def camera(self, i: int, scale: float = 1.0) -> Camera:
        """View ``i``'s camera for the photo resized by ``scale``."""
        return self.cameras[i] if scale == 1.0 else self.cameras[i].scaled(scale)

    def to_unit(self, X: np.ndarray) -> np.ndarray:
        """World points ``(n, 3)`` in the unit frame."""
        A = np.linalg.inv(self.to_world)
        return np.asarray(X, dtype=np.float64) @ A[:3, :3].T + A[:3, 3]

    def from_unit(self, X: np.ndarray) -> np.ndarray:
        """Unit-frame points ``(n, 3)`` in world coordinates."""
        return np.asarray(X, dtype=np.float64) @ self.to_world[:3, :3].T + self.to_world[:3, 3]

    def unit_cameras(self, scale: float = 1.0) -> list[Camera]:
        """The cameras in the unit frame (``x ~ K (R' X_unit + t')``), for the photos resized by ``scale``."""
        T = self.to_world
        s = np.cbrt(abs(np.linalg.det(T[:3, :3])))
        out = []
        for c in self.cameras:
            c = c.scaled(scale) if scale != 1.0 else c
            A = c.R @ T[:3, :3] / s  # a similarity: rotation times the frame's scale
            out.append(Camera(K=c.K, R=A, t=(c.R @ T[:3, 3] + c.t) / s, width=c.width, height=c.height))
        return out

    def split(self, every: int = 5) -> tuple[list[int], list[int]]:
        """Views for reconstruction and held-out views: every ``every``-th view (0, 5, 10...) is held out."""
        if every < 2:
            raise InputError(f"every must be at least 2, got {every}")
        test = [i for i in range(len(self)) if i % every == 0]
        return [i for i in range(len(self)) if i % every != 0], test

    def subset(self, views: Sequence[int]) -> "Capture":
        """The capture with only ``views`` (in that order)."""
        v = list(views)
        if len(v) < 2:
            raise InputError(f"a capture needs at least 2 views, got {len(v)}")
        return Capture(root=self.root, names=tuple(self.names[i] for i in v),
                       image_paths=tuple(self.image_paths[i] for i in v),
                       mask_paths=tuple(self.mask_paths[i] for i in v),
                       cameras=tuple(self.cameras[i] for i in v), to_world=self.to_world, points=self.points,
                       layout=self.layout, notes=self.notes)


# ----------------------------------------------------------------------------- images and masks


def _open_image(p: Path, what: str) -> Any:
    from PIL import Image, UnidentifiedImageError

    try:
        im = Image.open(p)
        im.load()
    except FileNotFoundError as exc:
        raise InputFileNotFoundError(f"{p}: {what} not found") from exc
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise FileFormatError(f"{p}: cannot read the {what} ({type(exc).__name__}: {exc})") from exc
    return im


def _resize(im: Any, scale: float) -> Any:
    if scale == 1.0:
        return im
    from PIL import Image

    w, h = im.size
    return im.resize((max(1, int(round(w * scale))), max(1, int(round(h * scale)))), Image.Resampling.BOX)


def _read_rgb(p: Path, scale: float = 1.0) -> np.ndarray:
    im = _open_image(Path(p), "photo").convert("RGB")
    return np.asarray(_resize(im, scale), dtype=np.float32) / 255.0


def _read_mask(p: Path, scale: float = 1.0) -> np.ndarray:
    im = _open_image(Path(p), "mask")
    if im.mode in ("RGBA", "LA") and np.asarray(im.getchannel("A")).min() < 255:
        a = im.getchannel("A")  # a cut-out: the alpha channel is the mask
    else:
        a = im.convert("L")
    return np.asarray(_resize(a, scale), dtype=np.float32) > 127.5 if scale != 1.0 else np.asarray(a) > 127


def _image_size(p: Path, what: str) -> tuple[int, int]:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(p) as im:
            return im.size
    except FileNotFoundError as exc:
        raise InputFileNotFoundError(f"{p}: {what} not found") from exc
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise FileFormatError(f"{p}: cannot read the {what} ({type(exc).__name__}: {exc})") from exc


def _image_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


# ----------------------------------------------------------------------------- readers


def read_capture(folder: PathLike) -> Capture:
    """Read a capture folder in IDR's layout (``cameras.npz``) or as a COLMAP model (see the module docstring).

    Raises:
        InputFileNotFoundError: the folder does not exist.
        FileFormatError: neither layout is there, or a file of it cannot be read.
        InputError: the capture cannot be used (see the module docstring); the message names the file.
    """
    root = Path(folder)
    if not root.exists():
        raise InputFileNotFoundError(f"{root}: capture folder not found")
    if not root.is_dir():
        raise FileFormatError(f"{root}: a capture is a folder (images/, mask/ and cameras.npz, or a COLMAP model)")
    if (root / "cameras.npz").exists():
        return read_idr(root)
    if _colmap_model_dir(root) is not None:
        return read_colmap(root)
    raise FileFormatError(f"{root}: not a capture folder: expected cameras.npz (IDR layout) or a COLMAP model "
                          f"(cameras, images and points3D .txt/.bin, here or in sparse/ or sparse/0/)")


def read_idr(folder: PathLike) -> Capture:
    """Read IDR's layout: ``images/``, ``mask/`` (or ``masks/``), ``cameras.npz`` (see the module docstring)."""
    root = Path(folder)
    img_dir = root / "images"
    if not img_dir.is_dir():
        raise FileFormatError(f"{img_dir}: the photos' folder is missing (IDR layout: images/, mask/, cameras.npz)")
    images = _image_files(img_dir)
    mask_dir = next((root / d for d in ("mask", "masks") if (root / d).is_dir()), None)
    if mask_dir is None:
        raise FileFormatError(f"{root}: no mask/ or masks/ folder (IDR layout: a mask per photo)")
    masks = _image_files(mask_dir)
    npz = root / "cameras.npz"
    try:
        cams = np.load(npz)
        keys = set(cams.files)
    except (OSError, ValueError, EOFError) as exc:
        raise FileFormatError(f"{npz}: cannot read ({type(exc).__name__}: {exc})") from exc
    n_mats = sum(1 for k in keys if k.startswith("world_mat_") and not k.startswith("world_mat_inv"))
    if "world_mat_0" not in keys:
        raise FileFormatError(f"{npz}: no world_mat_0 (IDR cameras: world_mat_i = K [R | t] for view i)")
    if len(images) < 2:
        raise InputError(f"{img_dir}: a capture needs at least 2 photos, found {len(images)}")
    if n_mats != len(images):
        raise InputError(f"{npz}: {n_mats} cameras (world_mat_i) for {len(images)} photos in {img_dir}")
    if len(masks) != len(images):
        missing = _unmatched(images, masks)
        raise InputError(f"{mask_dir}: {len(masks)} masks for {len(images)} photos"
                         + (f" (no mask for {missing})" if missing else ""))
    cameras = []
    for i, p in enumerate(images):
        key = f"world_mat_{i}"
        if key not in keys:
            raise FileFormatError(f"{npz}: no {key} for photo {p.name}")
        w, h = _image_size(p, "photo")
        try:
            cameras.append(Camera.from_projection(cams[key], w, h))
        except InputError as exc:
            raise InputError(f"{npz}: {key}: {exc}") from exc
    to_world = np.eye(4)
    if "scale_mat_0" in keys:
        to_world = np.asarray(cams["scale_mat_0"], dtype=np.float64)
        if to_world.shape != (4, 4) or not np.isfinite(to_world).all() or abs(np.linalg.det(to_world)) < 1e-12:
            raise FileFormatError(f"{npz}: scale_mat_0 must be an invertible 4 x 4 matrix")
    else:
        to_world = _frame_from_cameras(cameras)
    points = None
    if (root / "points3D.txt").exists():
        points = SparsePoints(*_points_txt(root / "points3D.txt"))
        points = SparsePoints(points.xyz, points.rgb / 255.0)
    cap = Capture(root=root, names=tuple(p.stem for p in images), image_paths=tuple(images),
                  mask_paths=tuple(masks), cameras=tuple(cameras), to_world=to_world, points=points,
                  layout="idr", notes=() if "scale_mat_0" in keys else (
                      "no scale_mat_0: the object's sphere was placed where the cameras look",))
    _check(cap)
    return cap


def _unmatched(images: list[Path], masks: list[Path]) -> str:
    stems = {m.stem.replace("_masked", "").replace("_mask", "") for m in masks}
    miss = [p.name for p in images if p.stem not in stems]
    return ", ".join(miss[:5]) + (" ..." if len(miss) > 5 else "")


def _frame_from_cameras(cameras: Sequence[Camera]) -> np.ndarray:
    """A unit frame when none is given: the point nearest to every optical axis, radius from the nearest camera."""
    C = np.stack([c.centre for c in cameras])
    D = np.stack([c.forward for c in cameras])
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for c, d in zip(C, D):
        M = np.eye(3) - np.outer(d, d)
        A += M
        b += M @ c
    centre = np.linalg.lstsq(A, b, rcond=None)[0]
    r = 0.6 * np.linalg.norm(C - centre, axis=1).min()
    T = np.eye(4)
    T[:3, :3] *= r
    T[:3, 3] = centre
    return T


def _colmap_model_dir(root: Path) -> Optional[Path]:
    for d in (root, root / "sparse", root / "sparse" / "0"):
        if all(any((d / f"{n}{e}").exists() for e in (".txt", ".bin")) for n in ("cameras", "images", "points3D")):
            return d
    return None


def read_colmap(folder: PathLike) -> Capture:
    """Read a COLMAP sparse model and its photos (see the module docstring); needs pycolmap."""
    root = Path(folder)
    model = _colmap_model_dir(root)
    if model is None:
        raise FileFormatError(f"{root}: no COLMAP model (cameras, images, points3D .txt/.bin)")
    try:
        import pycolmap
    except ImportError as exc:
        from .errors import MissingDependencyError

        raise MissingDependencyError("reading a COLMAP model needs pycolmap: pip install pycolmap") from exc
    try:
        rec = pycolmap.Reconstruction(str(model))
    except Exception as exc:  # pycolmap raises plain RuntimeError / ValueError on a bad model
        raise FileFormatError(f"{model}: cannot read the COLMAP model ({type(exc).__name__}: {exc})") from exc
    img_dir = root / "images"
    if not img_dir.is_dir():
        raise FileFormatError(f"{img_dir}: the photos' folder is missing (COLMAP layout: images/ beside the model)")
    mask_dir = next((root / d for d in ("masks", "mask") if (root / d).is_dir()), None)
    notes = []
    names, images, masks, cameras = [], [], [], []
    for image_id in sorted(rec.images):
        im = rec.images[image_id]
        cam = rec.cameras[im.camera_id]
        p = img_dir / im.name
        if not p.exists():
            raise InputFileNotFoundError(f"{p}: photo named by {model} not found")
        K, dist = _colmap_intrinsics(cam, model)
        if dist:
            notes.append(dist)
        pose = im.cam_from_world() if callable(getattr(im, "cam_from_world", None)) else im.cam_from_world
        M = np.asarray(pose.matrix(), dtype=np.float64)
        w, h = _image_size(p, "photo")
        if (w, h) != (int(cam.width), int(cam.height)):
            raise InputError(f"{p}: the photo is {w} x {h} px but {model} calibrates camera {im.camera_id} "
                             f"for {cam.width} x {cam.height}")
        cameras.append(Camera(K=K, R=M[:, :3], t=M[:, 3], width=w, height=h))
        names.append(Path(im.name).stem)
        images.append(p)
        m = None
        if mask_dir is not None:
            cands = [mask_dir / f"{im.name}.png", mask_dir / f"{Path(im.name).stem}.png", mask_dir / im.name]
            m = next((c for c in cands if c.exists()), None)
            if m is None:
                raise InputFileNotFoundError(f"{mask_dir}: no mask for photo {im.name} "
                                             f"(expected {cands[0].name} or {cands[1].name})")
        masks.append(m)
    if len(cameras) < 2:
        raise InputError(f"{model}: a capture needs at least 2 registered photos, found {len(cameras)}")
    xyz = np.array([p.xyz for p in rec.points3D.values()], dtype=np.float64).reshape(-1, 3)
    rgb = np.array([p.color for p in rec.points3D.values()], dtype=np.float64).reshape(-1, 3) / 255.0
    points = None
    to_world = _frame_from_cameras(cameras)
    if len(xyz) >= 10:
        points = SparsePoints(xyz, rgb)
        lo, hi = np.percentile(xyz, [2, 98], axis=0)
        r = 0.5 * np.linalg.norm(hi - lo) * 1.2
        to_world = np.diag([r, r, r, 1.0])
        to_world[:3, 3] = (lo + hi) / 2
        notes.append("unit frame from the sparse cloud's 2-98 % extent")
    if mask_dir is None:
        notes.append("no masks: the whole photo counts as the object")
    cap = Capture(root=root, names=tuple(names), image_paths=tuple(images), mask_paths=tuple(masks),
                  cameras=tuple(cameras), to_world=to_world, points=points, layout="colmap", notes=tuple(notes))
    _check(cap)
    return cap


def _colmap_intrinsics(cam: Any, model: Path) -> tuple[np.ndarray, str]:
    name = str(cam.model_name if hasattr(cam, "model_name") else cam.model).split(".")[-1].upper()
    p = np.asarray(cam.params, dtype=np.float64)
    if name in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL"):
        f, cx, cy = p[0], p[1], p[2]
        fx = fy = f
        k = p[3:]
    elif name in ("PINHOLE", "OPENCV", "FULL_OPENCV"):
        fx, fy, cx, cy = p[:4]
        k = p[4:]
    else:
        raise InputError(f"{model}: camera model {name} is not supported (pinhole, simple radial, radial, opencv)")
    note = ""
    if k.size and np.abs(k).max() > 0:
        if np.abs(k).max() > MAX_RADIAL:
            raise InputError(f"{model}: camera {cam.camera_id} has distortion {np.round(k, 4).tolist()}; "
                             f"undistort the photos first (colmap image_undistorter)")
        note = f"distortion {np.round(k, 4).tolist()} of camera {cam.camera_id} ignored (below {MAX_RADIAL})"
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return K, note


def read_colmap_points(path: PathLike) -> "PointCloud":  # noqa: F821
    """COLMAP's ``points3D.txt`` / ``.bin`` as a coloured cloud (normals estimated as for any cloud).

    Only positions and colours are read (not the reprojection errors or the tracks).

    Raises:
        FileFormatError: the file is not a COLMAP point list.
    """
    from .cloud import PointCloud

    p = Path(path)
    if not p.exists():
        raise InputFileNotFoundError(f"{p}: file not found")
    if p.suffix.lower() == ".bin":
        xyz, rgb = _points_bin(p)
    else:
        xyz, rgb = _points_txt(p)
    if len(xyz) < 3:
        raise FileFormatError(f"{p}: {len(xyz)} points; a cloud needs at least 3")
    return PointCloud.create(xyz, None, rgb / 255.0, dtype=None)


def _points_txt(p: Path) -> tuple[np.ndarray, np.ndarray]:
    rows = []
    try:
        with open(p, "r", encoding="utf-8", errors="strict") as f:
            for lineno, line in enumerate(f, 1):
                s = line.strip()
                if not s or s.startswith("#"):
                    continue
                parts = s.split()
                if len(parts) < 8:
                    raise FileFormatError(f"{p}: line {lineno}: expected POINT3D_ID X Y Z R G B ERROR [TRACK], "
                                          f"got {len(parts)} fields")
                try:
                    rows.append([float(v) for v in parts[1:7]])
                except ValueError as exc:
                    raise FileFormatError(f"{p}: line {lineno}: not a number ({exc})") from exc
    except UnicodeDecodeError as exc:
        raise FileFormatError(f"{p}: not a COLMAP points3D text file (not text)") from exc
    a = np.asarray(rows, dtype=np.float64).reshape(-1, 6)
    if not np.isfinite(a).all():
        raise FileFormatError(f"{p}: NaN or infinite coordinates")
    return a[:, :3], a[:, 3:6]


def _points_bin(p: Path) -> tuple[np.ndarray, np.ndarray]:
    data = p.read_bytes()
    try:
        (n,) = struct.unpack_from("<Q", data, 0)
        off = 8
        xyz = np.empty((n, 3))
        rgb = np.empty((n, 3))
        for i in range(n):
            _, x, y, z, r, g, b, _, tl = struct.unpack_from("<QdddBBBdQ", data, off)
            off += 8 + 24 + 3 + 8 + 8 + 8 * tl
            xyz[i] = (x, y, z)
            rgb[i] = (r, g, b)
    except struct.error as exc:
        raise FileFormatError(f"{p}: truncated or not a COLMAP points3D.bin ({exc})") from exc
    return xyz, rgb


# ----------------------------------------------------------------------------- checks


def _check(cap: Capture) -> None:
    """Every check of the module docstring, naming the file; before any work."""
    w0, h0 = cap.cameras[0].width, cap.cameras[0].height
    centre = cap.to_world[:3, 3]
    radius = np.cbrt(abs(np.linalg.det(cap.to_world[:3, :3])))
    for i, (cam, ip, mp) in enumerate(zip(cap.cameras, cap.image_paths, cap.mask_paths)):
        if (cam.width, cam.height) != (w0, h0):
            raise InputError(f"{ip}: the photo is {cam.width} x {cam.height} px, the first is {w0} x {h0}; "
                             f"every photo of a capture must have one size")
        cx, cy = cam.K[0, 2], cam.K[1, 2]
        if not (0 < cx < cam.width and 0 < cy < cam.height) or cam.K[0, 0] <= 0 or cam.K[1, 1] <= 0:
            raise InputError(f"{ip}: the camera expects another image size: its principal point "
                             f"({cx:.1f}, {cy:.1f}) lies outside the {cam.width} x {cam.height} photo")
        if mp is not None:
            mw, mh = _image_size(mp, "mask")
            if (mw, mh) != (cam.width, cam.height):
                raise InputError(f"{mp}: the mask is {mw} x {mh} px, its photo {ip.name} is "
                                 f"{cam.width} x {cam.height}")
            m = _read_mask(mp)
            if not m.any():
                raise InputError(f"{mp}: the mask is empty (no pixel above 127): nothing to reconstruct in {ip.name}")
        # the object must be in front of the camera and roughly in view
        uv, z = cam.project(centre[None])
        if z[0] <= radius * 0.05:
            raise InputError(f"{ip}: camera {i} looks away from the object (its centre is "
                             f"{'behind' if z[0] <= 0 else 'at'} the camera)")
        if mp is not None:
            ys, xs = np.nonzero(_read_mask(mp, 0.125 if max(cam.width, cam.height) > 512 else 1.0))
            s = 0.125 if max(cam.width, cam.height) > 512 else 1.0
            mx, my = (xs.mean() + 0.5) / s - 0.5, (ys.mean() + 0.5) / s - 0.5
            # the masked object and the sphere's centre must agree roughly: the ray through the
            # mask's centroid passes within the sphere
            d = cam.rays(np.array([[mx, my]]))[0]
            c = cam.centre
            dist = np.linalg.norm(np.cross(centre - c, d))
            if (centre - c) @ d <= 0 or dist > 1.5 * radius:
                raise InputError(f"{ip}: camera {i} looks away from the masked object (the ray through the "
                                 f"mask's centre misses the object's sphere by {dist / radius:.1f} radii)")
