"""Photos in: reconstruction from masked, calibrated photos, and the whole photos-to-previews route.

    python benchmarks/bm_photos.py synthetic [--views 24,48] [--out out/photos]
    python benchmarks/bm_photos.py bk ../shared/data/bk-scan105 [--set resolution=512] [--out out/photos]
    python benchmarks/bm_photos.py route ../shared/data/bk-scan105 ../shared/data/styles/STYLE.jpg [--out out/photos]

``synthetic``: the library's own capture of the ``facade`` scene
(:func:`pointstyle.reconstruct.synthetic.synthetic_capture`, 640 x 384, an arc
of cameras), every fifth view held out; the reconstruction from the others is
scored against the known surface (Chamfer distance over the truth's
bounding-box diagonal and normal consistency, both on the part of the truth a
camera sees) and rendered into the held-out cameras against the true renders
(PSNR inside the mask). Writes ``results/photos_synthetic.json`` and a sheet of
held-out views (truth, reconstruction) ``results/photos_synthetic_<views>.png``.

``bk``: a real capture (the TU Delft BK building, IDR layout), every fifth view
held out: silhouette IoU of the reconstruction reprojected into every view (at
half size) against its mask, PSNR of its colours in the held-out photos inside
their masks, and COLMAP's sparse cloud splatted into the same views as a
reference. Time per stage and the process's peak memory right after the
reconstruction (``VmHWM``). Where the IoU is lost: per view the mask pixels missed, the pixels
drawn outside the mask, and the misses within 3 pixels of the mask's edge.
``results/photos_bk.json``, ``photos_bk.png``.

``route``: the command a user runs, ``pointstyle photos CAPTURE STYLE --out
DIR``, in a child process, timed end to end with its peak memory
(``RUSAGE_CHILDREN``); the sheet is copied to ``results/photos_route.png``, the
numbers to ``results/photos_route.json``.

Run one at a time on a quiet machine: two torch jobs on two cores slow each other.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, peak_rss_gib, write_json  # noqa: E402


def _sheet(rows, labels, caption, path: Path) -> None:
    from pointstyle.photos import _sheet as sheet
    from pointstyle.render import save_png

    save_png(sheet(rows, labels, caption), path, force=True)


def _held_out_rows(rec, cap, views, scale, truth=None):
    from scipy.spatial import cKDTree

    from pointstyle.reconstruct.evaluate import render_reconstruction
    from pointstyle.reconstruct.views import MeshScene

    pts = cap.to_unit(rec.cloud.xyz.double().numpy())
    scene = MeshScene(cap.to_unit(rec.vertices), rec.faces)
    tree = cKDTree(pts)
    rows = []
    for k, i in enumerate(views):
        img, hit = render_reconstruction(scene, pts, rec.cloud.rgb.double().numpy(), cap.unit_cameras(scale)[i], tree)
        photo = truth[k] if truth is not None else cap.image(i, scale)
        rows.append([photo, np.where(hit[..., None], img, 1.0)])
    return rows


def _misses(rec, cap, scale):
    """Per view, as fractions of the union of mask and reprojection: mask pixels the reconstruction misses,
    reprojected pixels outside the mask, and the misses within 3 pixels of the mask's edge."""
    from scipy.ndimage import distance_transform_edt

    from pointstyle.reconstruct.views import MeshScene

    scene = MeshScene(cap.to_unit(rec.vertices), rec.faces)
    out = []
    for i, cam in enumerate(cap.unit_cameras(scale)):
        m = cap.mask(i, scale)
        h = scene.cast(cam).mask
        u = max(1, int((m | h).sum()))
        miss = m & ~h
        out.append({"miss": miss.sum() / u, "excess": (h & ~m).sum() / u,
                    "edge": (miss & (distance_transform_edt(m) <= 3.5)).sum() / u})
    return out


def synthetic(args) -> dict:
    from pointstyle.capture import read_capture
    from pointstyle.reconstruct import reconstruct
    from pointstyle.reconstruct.evaluate import surface_scores, view_scores
    from pointstyle.reconstruct.synthetic import synthetic_capture

    out = Path(args.out)
    record = {"machine": machine(), "date": time.strftime("%Y-%m-%d"), "scene": "facade", "runs": []}
    for n in [int(x) for x in args.views.split(",")]:
        t = time.perf_counter()
        root, scene, cams = synthetic_capture(out / f"facade{n}", "facade", views=n)
        t_render = time.perf_counter() - t
        cap = read_capture(root)
        train, test = cap.split(5)
        t = time.perf_counter()
        rec = reconstruct(cap, views=train)
        t_rec = time.perf_counter() - t
        s = surface_scores(rec.unit_vertices(), rec.faces, scene.vertices, scene.faces, [cams[i] for i in train])
        vs = view_scores(rec, cap, test)
        run = {"views": n, "train": len(train), "held_out": len(test), "size": list(cap.size),
               "render_s": round(t_render, 1), "reconstruct_s": round(t_rec, 1), "stages_s": rec.info["seconds"],
               "chamfer_pct_diag": round(100 * s["chamfer"], 3), "accuracy_pct": round(100 * s["accuracy"], 3),
               "completeness_pct": round(100 * s["completeness"], 3),
               "normal_consistency": round(s["normal_consistency"], 3), "seen_fraction": round(s["seen_fraction"], 3),
               "held_out_psnr": [round(x["psnr"], 2) for x in vs], "held_out_iou": [round(x["iou"], 4) for x in vs],
               "points": len(rec.cloud), "faces": int(len(rec.faces))}
        run["held_out_psnr_mean"] = round(float(np.mean(run["held_out_psnr"])), 2)
        record["runs"].append(run)
        print(json.dumps(run))
        pick = test[:: max(1, len(test) // 3)][:3]
        _sheet(_held_out_rows(rec, cap, pick, 1.0), ["true render (held out)", "reconstruction"],
               f"synthetic facade, {n} views ({len(train)} used): held-out views", RESULTS / f"photos_synthetic_{n}.png")
    write_json("photos_synthetic.json", record)
    return record


def bk(args) -> dict:
    from pointstyle.capture import read_capture
    from pointstyle.reconstruct import reconstruct
    from pointstyle.reconstruct.evaluate import sparse_scores, view_scores

    t = time.perf_counter()
    cap = read_capture(args.capture)
    t_read = time.perf_counter() - t
    train, test = cap.split(5)
    t = time.perf_counter()
    settings = {k: int(v) if v.isdigit() else float(v) for k, v in (kv.split("=", 1) for kv in args.set or [])}
    rec = reconstruct(cap, views=train, **settings)
    t_rec = time.perf_counter() - t
    peak = peak_rss_gib()
    allv = view_scores(rec, cap, list(range(len(cap))), scale=0.5)
    held = [x for x in allv if x["view"] in test]
    misses = _misses(rec, cap, 0.5)
    sp = sparse_scores(cap, test, scale=0.5)
    record = {"machine": machine(), "date": time.strftime("%Y-%m-%d"), "capture": str(Path(args.capture).name),
              "settings": settings, "views": len(cap), "train": len(train), "held_out": test, "size": list(cap.size),
              "read_s": round(t_read, 1), "reconstruct_s": round(t_rec, 1), "stages_s": rec.info["seconds"],
              "peak_rss_gib": round(peak, 2), "points": len(rec.cloud), "faces": int(len(rec.faces)),
              "iou_every_view": [round(x["iou"], 4) for x in allv],
              "iou_min": round(min(x["iou"] for x in allv), 4), "iou_mean": round(float(np.mean([x["iou"] for x in allv])), 4),
              "views_below_0.97": int(sum(x["iou"] < 0.97 for x in allv)),
              "miss_every_view": [round(m["miss"], 4) for m in misses],
              "excess_every_view": [round(m["excess"], 4) for m in misses],
              "miss_within_3px_of_mask_edge": [round(m["edge"], 4) for m in misses],
              "held_out_psnr": [round(x["psnr"], 2) for x in held],
              "held_out_psnr_mean": round(float(np.mean([x["psnr"] for x in held])), 2),
              "sparse_iou_mean": round(float(np.mean([x["iou"] for x in sp])), 4) if sp else None,
              "sparse_mask_covered": round(float(np.mean([x["mask_covered"] for x in sp])), 4) if sp else None,
              "sparse_psnr_at_points": round(float(np.mean([x["psnr_at_points"] for x in sp])), 2) if sp else None}
    print(json.dumps({k: v for k, v in record.items() if k != "machine"}))
    suffix = "".join(f"_{k}{v}" for k, v in settings.items())
    write_json(f"photos_bk{suffix}.json", record)
    if suffix:
        return record
    pick = test[1::3][:3] if len(test) > 3 else test
    _sheet(_held_out_rows(rec, cap, pick, 0.5), ["photo (held out)", "reconstruction"],
           f"{record['capture']}: {len(train)} of {len(cap)} photos reconstructed, shown in held-out views",
           RESULTS / "photos_bk.png")
    return record


def route(args) -> dict:
    out = Path(args.out) / "route"
    if out.exists():
        shutil.rmtree(out)
    cmd = [str(Path(sys.executable).parent / "pointstyle"), "photos", args.capture, args.style, "--out", str(out)]
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2 ** 20
    stages = {name: json.loads((out / name / "stage.json").read_text()) for name in ("reconstruction", "stylised",
                                                                                     "previews")}
    record = {"machine": machine(), "date": time.strftime("%Y-%m-%d"), "command": " ".join(cmd[1:]),
              "wall_s": round(wall, 1), "peak_rss_gib": round(peak, 2),
              "reconstruction_s": stages["reconstruction"]["info"]["seconds"],
              "stylise_s": stages["stylised"].get("seconds"), "steps": stages["stylised"].get("steps"),
              "stdout": proc.stdout.strip().splitlines()[-1:]}
    print(json.dumps({k: v for k, v in record.items() if k != "machine"}))
    shutil.copy(out / "previews" / "sheet.png", RESULTS / "photos_route.png")
    write_json("photos_route.json", record)
    return record


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    s = sub.add_parser("synthetic")
    s.add_argument("--views", default="24,48")
    s.add_argument("--out", default="out/photos")
    b = sub.add_parser("bk")
    b.add_argument("capture")
    b.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="a ReconstructConfig field (repeatable); results go to photos_bk_KEYVALUE.json")
    b.add_argument("--out", default="out/photos")
    r = sub.add_parser("route")
    r.add_argument("capture")
    r.add_argument("style")
    r.add_argument("--out", default="out/photos")
    args = ap.parse_args()
    {"synthetic": synthetic, "bk": bk, "route": route}[args.what](args)


if __name__ == "__main__":
    main()
