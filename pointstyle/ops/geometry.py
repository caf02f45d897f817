"""Geometry on point clouds: normals, spacing, neighbourhoods, tangent frames.

All of it depends on positions only, so when only colours are optimised it is
computed once (see :class:`Neighbourhoods`). Searches run on numpy with
scipy's KD-tree (indices carry no gradient); open3d estimates normals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence, Union

import numpy as np
import torch
from scipy.spatial import cKDTree

from ..errors import ConfigError, InputError

__all__ = [
    "estimate_normals",
    "point_spacing",
    "surface_interpolate",
    "grid_subsample",
    "knn",
    "normalise",
    "robust_core",
    "STRAY_SAMPLE",
    "tangent_field",
    "frame_smoothness",
    "default_up",
    "parse_direction",
    "Neighbourhoods",
    "build_neighbourhoods",
]


#: above this many points, :func:`estimate_normals` orients a seeded random subset of this size and carries
#: its signs to every point (open3d's tangent-plane orientation costs 91 s at 1M points, issue 23)
ORIENT_POINTS = 100_000
#: above this many points, :func:`estimate_normals` fits its planes on a seeded random subset of this size
#: and each point takes its nearest subset point's normal (open3d's plane fit took 150 s at 10M points, 8 s
#: at 1M: the cost grows faster than the count; benchmarks/bm_scan.py)
PCA_POINTS = 2_000_000


def estimate_normals(xyz: np.ndarray, k: int = 16) -> np.ndarray:
    """Unit normals of a point set, estimated by PCA over ``k`` neighbours (open3d)
    and oriented consistently over the surface (tangent-plane propagation), then
    flipped as a whole so that most point away from the centroid.

    The plane fit runs on every point up to :data:`PCA_POINTS`; above that, on a
    seeded random subset of that size (the scan's own density kept), each other
    point taking the normal of its nearest subset point: its plane is then fitted
    over a neighbourhood about ``sqrt(N / PCA_POINTS)`` times wider, the same on
    a smooth surface; within about a subset spacing of a sharp crease a point can
    take the other face's normal. The orientation (a minimum spanning tree
    over the kNN graph, the costly part) runs on at most :data:`ORIENT_POINTS`
    points, a seeded random subset, so it follows the scan's own density; every
    other point takes the sign that agrees with its nearest oriented point. This
    holds wherever the subset still samples the surface on both sides of a thin
    part: a sheet thinner than the subset's spacing (about ``sqrt(N / ORIENT_POINTS)``
    point spacings) can take its other side's signs, as the full orientation can
    at its own spacing. Open boundaries (a facade scan) are no different from
    the full orientation: the tree crosses no gap.

    Args:
        xyz: ``(N, 3)`` float array.
        k: neighbours for the local plane fit.

    Returns:
        ``(N, 3)`` float64 array of unit normals.
    """
    import open3d as o3d

    xyz = np.asarray(xyz, dtype=np.float64)
    n = len(xyz)
    if n < 3:
        raise InputError(f"cannot estimate normals from {n} point(s): at least 3 are needed (or pass normals)")
    xyz = xyz - xyz.mean(0)  # PCA far from the origin loses precision (normals wrong at an offset of 1e9)
    if n > PCA_POINTS:  # the planes of a subset, carried to every point (see above)
        sub = np.sort(np.random.default_rng(1).choice(n, PCA_POINTS, replace=False))
        normals_sub = estimate_normals(xyz[sub], k)
        _, near = cKDTree(xyz[sub]).query(xyz, k=1, workers=-1)
        return normals_sub[near]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    kk = int(min(k, n))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=kk))
    normals = np.asarray(pcd.normals).copy()
    if n > kk:
        if n > ORIENT_POINTS:
            sub = np.sort(np.random.default_rng(0).choice(n, ORIENT_POINTS, replace=False))
            oriented = _orient_tangent_plane(xyz[sub], normals[sub], kk)
            _, near = cKDTree(xyz[sub]).query(xyz, k=1, workers=-1)
            flip = np.einsum("nd,nd->n", normals, oriented[near]) < 0
            normals[flip] = -normals[flip]
            normals[sub] = oriented
        else:
            normals = _orient_tangent_plane(xyz, normals, kk)
    out = xyz - xyz.mean(0)
    if np.sum(np.einsum("nd,nd->n", normals, out)) < 0:
        normals = -normals
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    bad = length[:, 0] < 1e-12
    normals[bad] = (0.0, 0.0, 1.0)
    length[bad] = 1.0
    return normals / length


def _orient_tangent_plane(xyz: np.ndarray, normals: np.ndarray, k: int) -> np.ndarray:
    """Hoppe et al.'s orientation (1992): signs propagated over a minimum spanning tree of the
    symmetric ``k``-nearest-neighbour graph weighted ``1 - |n_i . n_j|``, so a sign crosses where the planes
    agree best; each connected piece is then turned to face away from the centroid as a whole.

    Written here rather than open3d's ``orient_normals_consistent_tangent_plane`` (the same method) because
    that one builds its graph with qhull, which on flat scans (a facade: coplanar points) takes minutes even
    at 30,000 points (``benchmarks/bm_scan.py``) and fails on cospherical input; this is a kNN query,
    scipy's spanning tree and a pointer-jumping parity pass: near linear, no degenerate case.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
    from scipy.spatial import cKDTree

    n = len(xyz)
    kk = int(min(k, 10, n - 1))
    if kk < 1:
        return normals.copy()
    _, nb = cKDTree(xyz).query(xyz, k=kk + 1)
    i = np.repeat(np.arange(n), kk)
    j = nb[:, 1:].ravel()
    keep = j < n  # (fewer neighbours than asked: the tree pads with n)
    i, j = i[keep], j[keep]
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    w = 1.0 - np.abs(np.einsum("nd,nd->n", normals[lo], normals[hi])) + 1e-9  # > 0: zero is no edge
    g = coo_matrix((w, (lo, hi)), shape=(n, n)).tocsr()  # duplicates (i~j both ways) summed: same order
    tree = minimum_spanning_tree(g)
    tree = (tree + tree.T).tocsr()
    pieces, label = connected_components(tree, directed=False)
    if pieces > 1:  # join the pieces as Hoppe's Euclidean tree does: each to its nearest other piece
        tree = tree + _joins(xyz, normals, label, pieces)
        pieces, label = connected_components(tree, directed=False)
    # one search from a virtual root joined to each piece's first point
    first = np.full(pieces, n, dtype=np.int64)
    np.minimum.at(first, label, np.arange(n))
    ti, tj = tree.nonzero()
    rows = np.concatenate([ti, np.full(pieces, n), first])
    cols = np.concatenate([tj, first, np.full(pieces, n)])
    full = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    _, pred = breadth_first_order(full, n, directed=False, return_predecessors=True)
    pred = pred[:n].astype(np.int64)
    # flip[i]: parity of sign changes from i up to its piece's first point (pointer jumping, log depth)
    up = np.where(pred == n, np.arange(n), pred)
    acc = np.zeros(n, dtype=bool)
    inner = up != np.arange(n)
    acc[inner] = np.einsum("nd,nd->n", normals[inner], normals[up[inner]]) < 0
    while True:
        nxt = up[up]
        if np.array_equal(nxt, up):
            break
        acc = acc ^ acc[up]
        up = nxt
    out = np.where(acc[:, None], -normals, normals)
    # each piece faces away from the centroid as a whole
    side = np.bincount(label, weights=np.einsum("nd,nd->n", out, xyz - xyz.mean(0)), minlength=pieces)
    return np.where((side[label] < 0)[:, None], -out, out)


def _joins(xyz: np.ndarray, normals: np.ndarray, label: np.ndarray, pieces: int, per_piece: int = 512,
           k: int = 64) -> Any:
    """Edges that join separate pieces of a kNN graph into one tree: the shortest edge between pieces found
    among up to ``per_piece`` seeded points of each (their ``k`` nearest), then a spanning tree over the
    pieces (pieces found no neighbour of another piece stay apart)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree
    from scipy.spatial import cKDTree

    n = len(xyz)
    rng = np.random.default_rng(0)
    order = rng.permutation(n)
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    # the first per_piece points of each piece in a seeded order
    by_piece = np.lexsort((rank, label))
    start = np.searchsorted(label[by_piece], np.arange(pieces))
    pos = np.arange(n) - start[label[by_piece]]
    pick = np.sort(by_piece[pos < per_piece])
    kq = int(min(k, len(pick) - 1))
    d, nb = cKDTree(xyz[pick]).query(xyz[pick], k=kq + 1)
    a = np.repeat(pick, kq)
    b = pick[np.minimum(nb[:, 1:], len(pick) - 1)].ravel()
    d = d[:, 1:].ravel()
    other = label[a] != label[b]
    a, b, d = a[other], b[other], d[other]
    if not len(a):
        return coo_matrix((n, n)).tocsr()
    # the shortest edge between each pair of pieces, then a spanning tree over the pieces
    la, lb = np.minimum(label[a], label[b]), np.maximum(label[a], label[b])
    best = np.lexsort((d, lb, la))
    first = np.ones(len(best), dtype=bool)
    first[1:] = (la[best][1:] != la[best][:-1]) | (lb[best][1:] != lb[best][:-1])
    e = best[first]
    pg = coo_matrix((d[e] + 1e-12, (la[e], lb[e])), shape=(pieces, pieces)).tocsr()
    t = minimum_spanning_tree(pg).tocoo()
    lookup = {(int(x), int(y)): int(i) for x, y, i in zip(la[e], lb[e], e)}
    use = np.array([lookup[(int(min(x, y)), int(max(x, y)))] for x, y in zip(t.row, t.col)], dtype=np.int64)
    if not len(use):
        return coo_matrix((n, n)).tocsr()
    ea, eb = a[use], b[use]
    w = 1.0 - np.abs(np.einsum("nd,nd->n", normals[ea], normals[eb])) + 1e-9
    j = coo_matrix((np.concatenate([w, w]), (np.concatenate([ea, eb]), np.concatenate([eb, ea]))), shape=(n, n))
    return j.tocsr()


#: above this many points, :func:`point_spacing` reads the density around a seeded subset of this size
_SPACING_QUERIES = 65_536
#: above this many points the spacing is measured on a seeded random thinning to this many (and scaled):
#: the k-d tree of every point of a 10M-point scan took 5 s a call
_SPACING_POINTS = 2_000_000


def point_spacing(xyz: np.ndarray | torch.Tensor, k: int = 16) -> float:
    """The sampling length of a surface cloud: ``sqrt(area per point)``.

    Estimated from the density around each point (``k`` neighbours lie within
    ``sqrt(k / (pi * density))``), so a regular pixel grid of pitch ``s`` and a
    random surface sample with ``s**2`` area per point both give about ``s``. The
    median nearest-neighbour distance would not: on a random sample it is about
    half of that, which would make a grid (an image) and a scan disagree on
    what one unit of length is.

    Args:
        xyz: ``(N, 3)`` positions, ``N >= 2``.
        k: neighbours for the density estimate (fewer if the cloud is smaller).
    """
    x = xyz.detach().cpu().numpy() if isinstance(xyz, torch.Tensor) else np.asarray(xyz)
    if len(x) < 2:
        raise InputError(f"point spacing needs at least 2 points, got {len(x)}")
    if len(x) > _SPACING_POINTS:  # a random thinning to m of n points spreads each point's area by n / m
        thin = x[np.sort(np.random.default_rng(0).choice(len(x), _SPACING_POINTS, replace=False))]
        return point_spacing(thin, k) * float(np.sqrt(_SPACING_POINTS / len(x)))
    kk = int(min(k, len(x) - 1))
    # the median density of a large cloud is well estimated around a seeded subset of its points
    q = x if len(x) <= _SPACING_QUERIES else x[np.random.default_rng(0).choice(len(x), _SPACING_QUERIES, replace=False)]
    d, _ = cKDTree(x).query(q, k=kk + 1, workers=-1)
    dk = d[:, kk]
    positive = dk[dk > 0]
    if len(positive) == 0:
        raise InputError("all points coincide: the point spacing is zero")
    return float(np.median(positive) * np.sqrt(np.pi / kk))


def grid_subsample(xyz: np.ndarray, voxel: float) -> np.ndarray:
    """Indices of one representative point per occupied voxel of size ``voxel``:
    the point nearest its voxel's centroid (deterministic, sorted)."""
    x = np.asarray(xyz, dtype=np.float64)
    keys = np.floor((x - x.min(0)) / voxel).astype(np.int64)
    span = keys.max(0) + 1
    if float(np.prod(span.astype(np.float64))) < 2.0 ** 62:  # one int64 per voxel: a 1-D unique, 10x faster
        _, inv = np.unique((keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2], return_inverse=True)
    else:
        _, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    m = int(inv.max()) + 1
    counts = np.bincount(inv, minlength=m).astype(np.float64)
    centroid = np.stack([np.bincount(inv, weights=x[:, j], minlength=m) for j in range(3)], 1) / counts[:, None]
    dist = np.linalg.norm(x - centroid[inv], axis=1)
    order = np.lexsort((np.arange(len(x)), dist, inv))
    first = np.ones(len(order), dtype=bool)
    first[1:] = inv[order][1:] != inv[order][:-1]
    return np.sort(order[first])


def surface_interpolate(src_xyz: np.ndarray, src_normals: np.ndarray, values: np.ndarray, dst_xyz: np.ndarray,
                        dst_normals: np.ndarray, *, k: int = 8, min_cos: float = 0.5) -> np.ndarray:
    """Values carried from one sample of a surface to another, over the surface.

    Each destination point takes the inverse-squared-distance mean of its ``k``
    nearest source points *whose normals agree with its own* (``n_src . n_dst >=
    min_cos``), so the two sides of a thin part (a sheet, a finger, the wall of a
    vase: near in 3-D, opposite normals) do not bleed into each other, as a plain
    3-D nearest neighbour would. A destination point that coincides with a source
    point takes its value exactly; one with no agreeing neighbour takes its nearest.

    Args:
        src_xyz, src_normals: ``(M, 3)`` source positions and unit normals.
        values: ``(M, C)`` values at the sources.
        dst_xyz, dst_normals: ``(N, 3)`` destination positions and unit normals.
        k: source neighbours read per destination point.
        min_cos: the least cosine between normals for a neighbour to count.

    Returns:
        ``(N, C)`` float64 values.
    """
    src = np.asarray(src_xyz, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64)
    src_n = np.asarray(src_normals, dtype=np.float64)
    tree = cKDTree(src)
    kk = int(min(k, len(src)))
    n = len(dst_xyz)
    out = np.empty((n, vals.shape[1]), dtype=np.float64)
    for a in range(0, max(n, 1), _CARRY_CHUNK):  # in chunks: no (N, k, C) temporaries for a 10M-point cloud
        b = min(n, a + _CARRY_CHUNK)
        out[a:b] = _interpolate(tree, src_n, vals, np.asarray(dst_xyz[a:b], dtype=np.float64),
                                np.asarray(dst_normals[a:b], dtype=np.float64), kk, min_cos)
    return out


#: destination points per chunk of :func:`surface_interpolate`
_CARRY_CHUNK = 1_000_000


def _interpolate(tree: Any, src_normals: np.ndarray, vals: np.ndarray, dst: np.ndarray, dst_normals: np.ndarray,
                 kk: int, min_cos: float) -> np.ndarray:
    d, i = tree.query(dst, k=kk, workers=-1)
    d, i = d.reshape(len(d), kk), i.reshape(len(i), kk)
    cos = np.einsum("nkd,nd->nk", src_normals[i], dst_normals)
    ok = cos >= min_cos
    ok[~ok.any(1), 0] = True  # nothing agrees: the nearest
    scale = np.maximum(d[:, -1:], 1e-300)
    w = np.where(ok, 1.0 / np.maximum(d / scale, 1e-9) ** 2, 0.0)
    exact = d[:, 0] <= 1e-12 * scale[:, 0]
    w[exact] = 0.0
    w[exact, 0] = 1.0
    w /= w.sum(1, keepdims=True)
    return np.einsum("nk,nkc->nc", w, vals[i])


def knn(query: np.ndarray, points: np.ndarray, k: int, *, exclude_self: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Exact k nearest neighbours with a KD-tree (no gradient).

    Args:
        query: ``(Q, 3)`` array.
        points: ``(N, 3)`` array.
        k: neighbours per query; must not exceed the points available.
        exclude_self: drop the first neighbour (query == points case).

    Returns:
        ``(dist, idx)``, each ``(Q, k)``, sorted by distance.
    """
    n_avail = len(points) - (1 if exclude_self else 0)
    if k > n_avail:
        raise InputError(f"k={k} neighbours requested but the cloud has only {n_avail} other point(s)")
    kk = k + (1 if exclude_self else 0)
    d, i = cKDTree(points).query(query, k=kk, workers=-1)
    if kk == 1:
        d, i = d[:, None], i[:, None]
    if exclude_self:
        d, i = d[:, 1:], i[:, 1:]
    return d, i.astype(np.int64)


def normalise(xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Centre a cloud on its bounding-box centre and scale it to unit bounding-box diagonal.

    Returns:
        ``(xyz_normalised, centre (3,), scale ())`` with ``xyz = xyz_n * scale + centre``.
    """
    lo, hi = xyz.min(0).values, xyz.max(0).values
    centre = (lo + hi) / 2
    scale = (hi - lo).norm()
    if float(scale) <= 0:
        raise InputError("cloud has zero extent: all points coincide")
    return (xyz - centre) / scale, centre, scale


#: points :func:`robust_core` examines for strays (a seeded sample of a larger cloud)
STRAY_SAMPLE = 5_000


def robust_core(xyz: np.ndarray | torch.Tensor) -> np.ndarray:
    """Mask of the points that are not strays: the surface's own points, whose extent a run
    normalises by and a render frames and chooses its views from.

    A stray (a scan's outlier: a point tens of units off a facade) lies beyond the 1-99
    percentile box, per axis, of a seeded sample of at most :data:`STRAY_SAMPLE` points, grown on
    each side by the box's own size along that axis; the core is every point inside the box of
    the sample's other points, grown by 5 % of its longest side. A surface has no strays (its
    every part lies within its own size of its 1-99 percentile box), so all its points are kept;
    so are all of a cloud under 50 points. The boxes are along the axes of the frame ``xyz`` is
    given in.

    Args:
        xyz: ``(N, 3)`` positions (computed in float64).

    Returns:
        ``(N,)`` bool, ``True`` for the core's points (never all ``False``).
    """
    q = xyz.detach().cpu().double().numpy() if isinstance(xyz, torch.Tensor) else np.asarray(xyz, np.float64)
    n = len(q)
    if n < 50:
        return np.ones(n, dtype=bool)
    s = q if n <= STRAY_SAMPLE else q[np.random.default_rng(0).choice(n, STRAY_SAMPLE, replace=False)]
    lo, hi = np.percentile(s, [1.0, 99.0], axis=0)
    r = hi - lo
    ok = np.all((s >= lo - r) & (s <= hi + r), axis=1)
    a, b = s[ok].min(0), s[ok].max(0)
    grow = 0.05 * (b - a).max()
    keep = np.all((q >= a - grow) & (q <= b + grow), axis=1)
    return keep if keep.any() else np.ones(n, dtype=bool)


def tangent_field(
    xyz: np.ndarray,
    normals: np.ndarray,
    nbr: np.ndarray,
    *,
    up: Sequence[float] = (0.0, 0.0, 1.0),
    iterations: int = 60,
) -> np.ndarray:
    """A smooth unit tangent direction at every point.

    Starts from the projection of a global ``up`` vector onto each tangent plane,
    weighted by how well defined that projection is (zero where the surface faces
    straight up or down), then diffuses the directions over the neighbour graph:
    each step averages the neighbours' directions transported into the point's
    tangent plane, plus its own anchor. Where the projection is degenerate (a flat
    top, a pole) the field is filled in smoothly from around it instead of turning
    to noise; the only singularities left are the ones topology forces (two on a
    sphere).

    Args:
        xyz: ``(N, 3)`` positions.
        normals: ``(N, 3)`` unit normals.
        nbr: ``(N, k)`` neighbour indices.
        up: the global direction the field follows where it is well defined.
        iterations: diffusion steps.

    Returns:
        ``(N, 3)`` float64 unit tangents, orthogonal to the normals.
    """
    n_ = np.asarray(normals, dtype=np.float64)
    up_v = np.asarray(up, dtype=np.float64)
    up_v = up_v / np.linalg.norm(up_v)
    t0 = up_v[None, :] - (n_ @ up_v)[:, None] * n_
    w0 = np.linalg.norm(t0, axis=1)
    anchor = t0  # magnitude = confidence: ~0 where n is parallel to up
    t = t0 / np.maximum(w0, 1e-12)[:, None]
    # deterministic fallback where nothing is defined: project a second axis
    alt = np.array([1.0, 0.0, 0.0]) if abs(up_v[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t_alt = alt[None, :] - (n_ @ alt)[:, None] * n_
    weak = w0 < 1e-6
    t[weak] = t_alt[weak] / np.maximum(np.linalg.norm(t_alt[weak], axis=1), 1e-12)[:, None]
    if len(n_) and np.all(n_ == n_[:1]):  # a plane (an image read as a cloud): the projection is already uniform
        return t
    import scipy.sparse as sp

    nb = np.asarray(nbr)
    # the neighbours' mean as one sparse product: 5x faster than gathering t[nbr] every step
    mean = sp.csr_matrix((np.full(nb.size, 1.0 / nb.shape[1]), nb.reshape(-1),
                          np.arange(0, nb.size + 1, nb.shape[1])), shape=(len(t), len(t)))
    for _ in range(iterations):
        s = mean @ t + 0.5 * anchor
        s = s - np.einsum("nd,nd->n", s, n_)[:, None] * n_
        length = np.linalg.norm(s, axis=1)
        ok = length > 1e-9
        t[ok] = s[ok] / length[ok, None]
    t = t - np.einsum("nd,nd->n", t, n_)[:, None] * n_
    return t / np.maximum(np.linalg.norm(t, axis=1), 1e-12)[:, None]


def default_up(normals: np.ndarray | torch.Tensor) -> tuple[float, float, float]:
    """The "up" a tangent field follows: +z, except for a plane facing +-z (an
    image read as a cloud), where it is the image's up, +y. With both, the
    tangent is "up" on the surface and the bitangent ``n x t`` points to the
    viewer's left, so an image is laid on a surface the way it is seen: upright
    and not mirrored."""
    n = normals.detach().cpu().numpy() if isinstance(normals, torch.Tensor) else np.asarray(normals)
    if len(n) and np.abs(n[:, 2]).min() > 0.99:
        return (0.0, 1.0, 0.0)
    return (0.0, 0.0, 1.0)


def frame_smoothness(tangents: np.ndarray, nbr: np.ndarray) -> float:
    """Mean cosine between each tangent and its neighbours' (1 = perfectly smooth)."""
    return float(np.einsum("nd,nkd->nk", tangents, tangents[nbr]).mean())


@dataclass
class Neighbourhoods:
    """Everything a local network needs that depends on positions only.

    Level 0 is the whole cloud; level ``l`` keeps one point per voxel of size
    ``spacing * 2**l`` (a surface "pooling" by about 4 per level), always a subset
    of the original points, so positions stay differentiable.

    Attributes:
        spacing: the cloud's sampling length (see :func:`point_spacing`), or the
            common unit imposed by the caller.
        levels: per level, ``(N_l,)`` long tensor of indices into the cloud.
        index: per (input level, output level), ``(N_out, k)`` long tensor of
            each output point's ``k`` nearest input-level points (indices into
            that level's points).
        frames: ``(N, 3, 3)`` tensor whose rows are (tangent, bitangent, normal).
    """

    spacing: float
    levels: list[torch.Tensor]
    index: dict[tuple[int, int], torch.Tensor]
    frames: torch.Tensor

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> "Neighbourhoods":
        return Neighbourhoods(self.spacing, [lv.to(device) for lv in self.levels],
                              {key: i.to(device) for key, i in self.index.items()},
                              self.frames.to(device=device, dtype=dtype))


def build_neighbourhoods(
    xyz: torch.Tensor,
    normals: torch.Tensor,
    pairs: Sequence[tuple[int, int]],
    *,
    k: int = 16,
    spacing: float | None = None,
    up: Sequence[float] | None = None,
) -> Neighbourhoods:
    """Multi-level kNN neighbourhoods and a smooth tangent frame per point.

    Args:
        xyz: ``(N, 3)`` positions.
        normals: ``(N, 3)`` unit normals.
        pairs: the (input level, output level) pairs the network's layers use.
        k: neighbours per output point.
        spacing: the length unit; default the cloud's own :func:`point_spacing`.
        up: see :func:`tangent_field`; default :func:`default_up`.

    Raises:
        InputError: if the cloud has fewer than ``k`` points.
    """
    x = xyz.detach().cpu().double().numpy()
    if up is None:
        up = default_up(normals)
    nrm = normals.detach().cpu().double().numpy()
    n = len(x)
    if n < k:
        raise InputError(f"the cloud has {n} point(s), fewer than the k={k} neighbours the network needs")
    h = point_spacing(x) if spacing is None else float(spacing)
    top = max(max(a, b) for a, b in pairs) if pairs else 0
    sel = [np.arange(n)]
    for lv in range(1, top + 1):
        sub = grid_subsample(x[sel[-1]], h * 2 ** lv)
        sel.append(sel[-1][sub])
    index = {}
    for a, b in sorted(set((int(a), int(b)) for a, b in pairs)):
        src = x[sel[a]]
        kk = min(k, len(src))
        _, idx = cKDTree(src).query(x[sel[b]], k=kk)
        idx = np.asarray(idx).reshape(len(sel[b]), kk)
        if kk < k:  # a tiny coarse level: repeat the nearest to keep (N, k)
            idx = np.concatenate([idx, np.repeat(idx[:, :1], k - kk, axis=1)], axis=1)
        index[(a, b)] = torch.from_numpy(idx.astype(np.int64)).to(xyz.device)
    _, nbr = cKDTree(x).query(x, k=min(k, n), workers=-1)
    t = tangent_field(x, nrm, np.asarray(nbr).reshape(n, -1)[:, 1:], up=up)
    b = np.cross(nrm, t)
    frames = torch.from_numpy(np.stack([t, b, nrm], axis=1)).to(dtype=xyz.dtype, device=xyz.device)
    levels = [torch.from_numpy(s.astype(np.int64)).to(xyz.device) for s in sel]
    return Neighbourhoods(h, levels, index, frames)


_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def parse_direction(direction: Any, normals: Union[np.ndarray, torch.Tensor, None] = None) -> np.ndarray:
    """The global direction a frame field follows, as a unit 3-vector.

    Args:
        direction: ``None`` (:func:`pointstyle.ops.geometry.default_up` of ``normals``:
            +z, or +y for an image facing +-z), an axis name ``"x"``, ``"y"``,
            ``"z"`` (optionally signed: ``"-x"``, ``"+z"``), or a finite nonzero
            3-vector.
        normals: ``(N, 3)``, used only for ``None``.

    Raises:
        ConfigError: anything else (the message names ``direction``).
    """
    if direction is None:
        return np.asarray(default_up(normals if normals is not None else np.zeros((0, 3))), dtype=np.float64)
    if isinstance(direction, str):
        key = direction.strip().lower()
        sign = -1.0 if key.startswith("-") else 1.0
        key = key.lstrip("+-")
        if key not in _AXES:
            raise ConfigError(f"direction must be None, 'x', 'y', 'z' (optionally signed) or a 3-vector, "
                              f"got {direction!r}")
        return sign * np.asarray(_AXES[key])
    try:
        vec = np.asarray(direction, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        vec = None
    if vec is None or vec.shape != (3,) or not np.isfinite(vec).all() or np.linalg.norm(vec) < 1e-12:
        raise ConfigError(f"direction must be None, 'x', 'y', 'z' (optionally signed) or a finite nonzero "
                          f"3-vector, got {direction!r}")
    return vec / np.linalg.norm(vec)
