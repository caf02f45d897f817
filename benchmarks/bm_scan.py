"""A scan as scanners write it: xyz + rgb, no normals, uneven density, an open boundary (issue 23, item 1).

    python benchmarks/bm_scan.py [--points 1000000] [--out out/scan] [--full] [--cli STYLE] [--quality STYLE] [--open3d N]

Makes a scan-like cloud from the library's synthetic facade
(:func:`pointstyle.reconstruct.synthetic.make_scene`, a brick block with recessed
windows; its underside left out, as a scan of a building has none, so the scan
has an open boundary all round its foot), sampled with a density that falls off
by 8x from the middle of the facade to its ends,
and writes it as a binary PLY with xyz and rgb only. Then, each in a fresh
measurement:

- reading (open3d) and the library's normal estimation timed apart, then
  ``ps.load(scan.ply)`` end to end; the estimated
  normals against the true ones: the angle between the unoriented planes
  (median, 99th percentile) and the fraction of points whose normal points into
  the surface (flipped);
- ``--full``: the same with the orientation run on every point (``ORIENT_POINTS``
  raised past the point count): what the subset saves and what it changes;
- ``--cli STYLE``: the whole ``pointstyle transfer scan.ply STYLE --output ...``
  in a child process, wall time and peak memory (run first, so the peak of the
  children is its own).

``--quality STYLE``: the default stylisation with the estimated normals and with
the true ones, scored (palette, structure, pattern, texture) on one common seeded
sample of 25,000 points carrying the true normals.

``--open3d N``: open3d's own orientation, which the library called before, on a
seeded N-point subset (it is far from linear on flat scans).

Writes ``results/scan.json`` (``--name``: another record, e.g. ``scan_10m`` for ``--points 10000000``).
Run alone on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import machine, write_json  # noqa: E402


def make_scan(path: Path, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Write the scan; returns its points and true normals."""
    import trimesh

    from pointstyle.reconstruct.synthetic import make_scene

    sc = make_scene("facade", resolution=0.02)
    mesh = trimesh.Trimesh(sc.vertices, sc.faces, process=False)
    fn = mesh.face_normals
    front = fn[:, 1] < 0.2  # every face but the underside (y points down in the scene's frame)
    area = mesh.area_faces * front
    # density falls off from the facade's centre to its sides (8x): a scanner standing in front
    cx = mesh.triangles_center[:, 0]
    area = area * (1.0 / (1.0 + 7.0 * (np.abs(cx - cx.mean()) / np.abs(cx - cx.mean()).max())))
    rng = np.random.default_rng(seed)
    face = rng.choice(len(area), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s1 = np.sqrt(r1)
    bary = np.stack([1 - s1, s1 * (1 - r2), s1 * r2], 1)
    tri = mesh.triangles[face]
    xyz = np.einsum("nk,nkd->nd", bary, tri)
    normals = fn[face]
    rgb = sc.colour(xyz, normals)
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    pcd.colors = o3d.utility.Vector3dVector(rgb)
    o3d.io.write_point_cloud(str(path), pcd, write_ascii=False)
    return xyz, normals


def score(est: np.ndarray, truth: np.ndarray) -> dict:
    cos = np.einsum("nd,nd->n", est, truth)
    ang = np.degrees(np.arccos(np.clip(np.abs(cos), 0, 1)))
    return {"angle_median_deg": round(float(np.median(ang)), 2), "angle_p99_deg": round(float(np.percentile(ang, 99)), 2),
            "flipped": round(float((cos < 0).mean()), 5)}


def timed_load(path: Path, truth: np.ndarray, full: bool) -> dict:
    """Read the file (open3d), estimate its normals (the library's), score them; ``ps.load`` end to end."""
    import open3d as o3d

    from pointstyle.ops import geometry

    if full:
        geometry.ORIENT_POINTS = 10 ** 12
    t = time.perf_counter()
    xyz = np.asarray(o3d.io.read_point_cloud(str(path)).points)
    read_s = time.perf_counter() - t
    t = time.perf_counter()
    est = geometry.estimate_normals(xyz)
    row = {"orientation": "every point" if full else f"seeded subset of {geometry.ORIENT_POINTS:,}",
           "read_s": round(read_s, 1), "normals_s": round(time.perf_counter() - t, 1), **score(est, truth)}
    if not full:
        import pointstyle as ps

        t = time.perf_counter()
        ps.load(path)
        row["ps_load_s"] = round(time.perf_counter() - t, 1)
    return row


def open3d_orientation(path: Path, truth: np.ndarray, n: int) -> dict:
    """open3d's PCA and tangent-plane orientation (what ``estimate_normals`` called before) on ``n`` points."""
    import open3d as o3d

    xyz = np.asarray(o3d.io.read_point_cloud(str(path)).points)
    pick = np.sort(np.random.default_rng(0).choice(len(xyz), n, replace=False))
    x = xyz[pick] - xyz[pick].mean(0)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(x / np.ptp(x, axis=0).max()))
    t = time.perf_counter()
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=16))
    pcd.orient_normals_consistent_tangent_plane(10)
    est = np.asarray(pcd.normals)
    if np.sum(np.einsum("nd,nd->n", est, x)) < 0:
        est = -est
    return {"points": n, "normals_s": round(time.perf_counter() - t, 1), **score(est, truth[pick])}


def quality(path: Path, truth: np.ndarray, style: str, n_eval: int = 25_000) -> dict:
    """The default stylisation of the scan as loaded (estimated normals) and of the same points with the true
    normals, scored on one common seeded sample (true normals) of ``n_eval`` points."""
    import pointstyle as ps
    from pointstyle import PointCloud

    est = ps.load(path)
    exact = PointCloud.create(est.xyz.double().numpy(), truth, est.rgb.double().numpy())
    pick = np.sort(np.random.default_rng(0).choice(len(exact), n_eval, replace=False))
    common = PointCloud.create(exact.xyz.double().numpy()[pick], truth[pick], exact.rgb.double().numpy()[pick])
    out = {"style": Path(style).name, "evaluation_points": n_eval}
    for name, content in (("estimated normals", est), ("true normals", exact)):
        t = time.perf_counter()
        r = ps.stylize(content, style, seed=0, progress=False)
        seconds = time.perf_counter() - t
        scored = PointCloud.create(common.xyz, common.normals, r.cloud.rgb.double().numpy()[pick])
        m = ps.evaluate_result(common, style, scored)
        out[name] = {"stylize_s": round(seconds, 1),
                     **{k: round(float(m[k]), 4) for k in ("palette_ratio", "structure", "pattern", "texture_ratio")
                        if k in m}}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--out", default="out/scan")
    ap.add_argument("--full", action="store_true", help="also orient on every point (no subset)")
    ap.add_argument("--cli", default=None, metavar="STYLE", help="also time the whole CLI transfer")
    ap.add_argument("--open3d", type=int, default=None, metavar="N",
                    help="also time open3d's orient_normals_consistent_tangent_plane (the library before) on a "
                         "seeded N-point subset of the scan")
    ap.add_argument("--quality", default=None, metavar="STYLE",
                    help="also stylise with estimated and with true normals and score both on one sample")
    ap.add_argument("--name", default="scan", help="the record: results/NAME.json (default scan)")
    ap.add_argument("--child", nargs=2, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    out = Path(args.out)
    if args.child:  # one measurement in a fresh process
        truth = np.load(out / "truth.npy")
        print(json.dumps(timed_load(out / "scan.ply", truth, args.child[0] == "full")))
        return
    out.mkdir(parents=True, exist_ok=True)
    scan = out / "scan.ply"
    t = time.perf_counter()
    _, normals = make_scan(scan, args.points)
    np.save(out / "truth.npy", normals)
    record = {"machine": machine(), "date": time.strftime("%Y-%m-%d"), "points": args.points,
              "make_s": round(time.perf_counter() - t, 1), "file_mib": round(scan.stat().st_size / 2 ** 20, 1),
              "loads": []}
    if args.cli:
        cmd = [str(Path(sys.executable).parent / "pointstyle"), "transfer", str(scan), args.cli, "--output",
               str(out / "styled.ply"), "--force", "--quiet"]
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        record["cli"] = {"command": " ".join(cmd[1:]), "wall_s": round(time.perf_counter() - t, 1),
                         "peak_rss_gib": round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2 ** 20, 2)}
        print(record["cli"])
    for mode in (["subset", "full"] if args.full else ["subset"]):
        p = subprocess.run([sys.executable, __file__, "--out", str(out), "--child", mode, "-"], capture_output=True,
                           text=True, check=True)
        row = json.loads(p.stdout.strip().splitlines()[-1])
        print(row)
        record["loads"].append(row)
    if args.quality:
        record["quality"] = quality(scan, normals, args.quality)
        print(record["quality"])
    if args.open3d:
        record["open3d_before"] = open3d_orientation(scan, normals, args.open3d)
        print(record["open3d_before"])
    write_json(f"{args.name}.json", record)


if __name__ == "__main__":
    main()
