"""A mesh seen by a calibrated camera: ray casting (open3d's embree scene) with the capture's own intrinsics.

Used for the depth range of the stereo search, for visibility when colours are
read from the photos, for the silhouette and colour scores, and for the
previews composited over the photos.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..capture import Camera

__all__ = ["MeshScene", "Hits", "render_colours"]


@dataclass
class Hits:
    """What each pixel's ray hits: ``(H, W)`` arrays.

    Attributes:
        mask: a triangle was hit.
        depth: depth along the camera's optical axis (``inf`` where nothing is hit).
        face: triangle index (``-1`` where nothing is hit).
        bary: ``(H, W, 3)`` barycentric weights of the triangle's three corners.
        normal: ``(H, W, 3)`` the hit triangle's unit normal (world frame of the mesh).
    """

    mask: np.ndarray
    depth: np.ndarray
    face: np.ndarray
    bary: np.ndarray
    normal: np.ndarray


class MeshScene:
    """A triangle mesh ready for ray casting from any :class:`~pointstyle.capture.Camera`.

    Args:
        vertices: ``(V, 3)`` positions (the cameras' frame).
        faces: ``(F, 3)`` int triangles.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        import open3d as o3d

        self.vertices = np.ascontiguousarray(vertices, dtype=np.float32)
        self.faces = np.ascontiguousarray(faces, dtype=np.uint32)
        self._scene = o3d.t.geometry.RaycastingScene()
        if len(self.faces):
            self._scene.add_triangles(o3d.core.Tensor(self.vertices), o3d.core.Tensor(self.faces))

    def cast(self, cam: Camera, *, first_hit_after: Optional[np.ndarray] = None) -> Hits:
        """Cast one ray per pixel of ``cam``.

        Args:
            cam: the camera (its ``width`` x ``height`` pixels).
            first_hit_after: optional ``(H, W)`` depths: rays start just behind them (for the
                second, exit, hit of a closed surface); ``inf`` entries hit nothing.
        """
        import open3d as o3d

        h, w = cam.height, cam.width
        if not len(self.faces):
            return Hits(np.zeros((h, w), bool), np.full((h, w), np.inf), np.full((h, w), -1, np.int64),
                        np.zeros((h, w, 3)), np.zeros((h, w, 3)))
        jj, ii = np.mgrid[0:h, 0:w]
        pix = np.stack([ii.ravel(), jj.ravel()], axis=1).astype(np.float64)
        d = cam.rays(pix)  # unit directions
        cos = d @ cam.forward  # depth = t * cos
        o = np.broadcast_to(cam.centre, d.shape).copy()
        if first_hit_after is not None:
            t0 = np.asarray(first_hit_after, dtype=np.float64).ravel() / cos
            ok = np.isfinite(t0)
            o[ok] += d[ok] * (t0[ok] + 1e-5)[:, None]
        rays = np.concatenate([o, d], axis=1).astype(np.float32)
        r = self._scene.cast_rays(o3d.core.Tensor(rays))
        t = r["t_hit"].numpy().astype(np.float64)
        hit = np.isfinite(t)
        if first_hit_after is not None:
            t = np.where(ok, t + t0 + 1e-5, np.inf)
            hit &= ok
        face = np.where(hit, r["primitive_ids"].numpy().astype(np.int64), -1)
        uv = r["primitive_uvs"].numpy().astype(np.float64)
        bary = np.stack([1.0 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
        bary[~hit] = 0.0
        nrm = r["primitive_normals"].numpy().astype(np.float64)
        nrm[~hit] = 0.0
        depth = np.where(hit, t * cos, np.inf)
        return Hits(hit.reshape(h, w), depth.reshape(h, w), face.reshape(h, w), bary.reshape(h, w, 3),
                    nrm.reshape(h, w, 3))


def render_colours(scene: MeshScene, vertex_rgb: np.ndarray, cam: Camera, hits: Optional[Hits] = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The mesh's vertex colours as seen by ``cam``: ``(H, W, 3)`` float image (0 where nothing is hit)
    and the ``(H, W)`` hit mask. Colours are interpolated over each triangle (barycentric)."""
    hits = hits if hits is not None else scene.cast(cam)
    img = np.zeros((cam.height, cam.width, 3))
    m = hits.mask
    tri = scene.faces[hits.face[m]].astype(np.int64)
    img[m] = np.einsum("nk,nkc->nc", hits.bary[m], np.asarray(vertex_rgb, dtype=np.float64)[tri])
    return img, m
