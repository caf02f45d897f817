"""Clean structure (issue 21): today's default against the style laid by the shape's own angles.

    python benchmarks/bm_structure.py                       # every pair, 20k points, the default
    python benchmarks/bm_structure.py --pairs cylinder-tiling --variant sharp:palette_weight=64
    python benchmarks/bm_structure.py --sheet               # also results/structure_sheet.png
    python benchmarks/bm_structure.py --report              # only rewrite structure.md from structure.json

For each pair (a shape of :mod:`pointstyle.data.calibration` x a style: regular
stripes, a brick wall, a tiling of hexagons in three flat colours with dark grout,
bm_quality's demo stripes, and the photographs coffee, immunohistochemistry and
chelsea for contrast) it scores, with :func:`pointstyle.evaluate_result` (the style
laid out as ``stylize`` lays it):

- ``ideal``: the style laid on the shape by its angles at ``stylize``'s scale,
  box-filtered to the point spacing (:func:`pointstyle.data.calibration.lay`);
- ``default``: today's ``stylize`` with its default settings;
- each ``--variant NAME:KEY=VALUE[,KEY=VALUE...]``: ``stylize`` with those
  :class:`~pointstyle.StyleConfig` fields changed (values read as Python literals).

Measures (lower is better): ``palette``, ``structure``, ``texture_ratio``, and
:func:`pointstyle.metrics.specks` (``specks``: isolated points off the style's
palette; ``off_palette``: any point off it), each also as a ratio to the ideal's.
The issue's aims, per regular pair: structure within 1.15x of the ideal's, palette
within 1.5x, specks near the ideal's.

Runs one at a time, 2 torch threads. Writes ``results/structure[_TAG].json`` and
``.md`` (``--tag``), and with ``--sheet`` one row per pair: the style, the ideal,
each result, and a close view of each (a quarter of the frame, enlarged).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, parse_fields, peak_rss_gib  # noqa: E402

REGULAR = ("stripes", "bricks", "tiling", "demo")
PHOTOS = ("coffee", "immunohistochemistry", "chelsea")
PAIRS = ("cylinder-stripes", "cylinder-bricks", "cylinder-tiling", "torus-tiling", "torus-bricks", "torus-demo",
         "cylinder-coffee", "torus-immunohistochemistry", "cylinder-chelsea")
MEASURES = ("palette", "structure", "texture_ratio", "specks", "off_palette")
VIEW = (30.0, 20.0)


def styles() -> dict:
    from pointstyle.data import calibration as cal
    from pointstyle.data.make_demo import demo_style

    out = {s.name: s for s in (cal.stripes_image(), cal.bricks_image(), cal.tiling_image())}
    out["demo"] = cal.Style("demo", demo_style(), None, 28.0, 4)
    for name in PHOTOS:
        out[name] = cal.photo_style(name)
    return out


def parse_variant(text: str) -> tuple[str, dict]:
    name, _, body = text.partition(":")
    return name, parse_fields(filter(None, body.split(",")))


def run_pair(name: str, points: int, variants: list, seed: int = 0) -> tuple[dict, dict]:
    import torch

    import pointstyle
    from pointstyle.data import calibration as cal
    from pointstyle.data.pairs import smooth_colours
    from pointstyle.io import image_to_cloud

    shape_name, style_name = name.split("-", 1)
    shape = getattr(cal, shape_name)(points, seed=seed)
    style = styles()[style_name]
    style_cloud = image_to_cloud(style.image)
    content = smooth_colours(shape.cloud)
    clouds = {"ideal": shape.cloud.with_rgb(torch.as_tensor(cal.lay(shape, style), dtype=torch.float64))}
    rows = {"ideal": {}}
    for label, fields in [("default", {})] + variants:
        t0 = time.perf_counter()
        res = pointstyle.stylize(content.to(torch.float32), style_cloud, progress=False, seed=seed, **fields)
        clouds[label] = res.cloud
        rows[label] = {"seconds": time.perf_counter() - t0, "fields": fields,
                       "working_points": res.info.get("working_points"), "loss": res.history[-1]}
    for label, cloud in clouds.items():
        m = pointstyle.evaluate_result(content, style_cloud, cloud)
        rows[label].update({k: v for k, v in m.items() if not isinstance(v, list)})
    for label in rows:
        for k in MEASURES:
            ideal = rows["ideal"][k]
            rows[label][f"{k}_x_ideal"] = rows[label][k] / ideal if ideal > 0 else float("nan")
    return {"points": points, "style": style_name, "regular": style_name in REGULAR, "results": rows}, \
        {"style": style_cloud, "clouds": clouds}


def close_view(tile: np.ndarray) -> np.ndarray:
    """The centre quarter of a tile, enlarged twice (nearest): flat regions and lines at a glance."""
    h, w = tile.shape[:2]
    crop = tile[h // 4: h // 4 + h // 2, w // 4: w // 4 + w // 2]
    return crop.repeat(2, 0).repeat(2, 1)


def sheet(rendered: list, path: Path, size: int = 240) -> None:
    from PIL import Image, ImageDraw

    from pointstyle.render import render, save_png

    rows = []
    for name, data in rendered:
        tiles = [("style", render(data["style"], size=size))]
        for label, cloud in data["clouds"].items():
            t = render(cloud, VIEW, size=size)
            tiles += [(label, t), (f"{label}, close", close_view(t))]
        canvas = Image.new("RGB", (size * len(tiles), size + 22), (255, 255, 255))
        draw = ImageDraw.Draw(canvas)
        for j, (label, t) in enumerate(tiles):
            canvas.paste(Image.fromarray(t), (j * size, 22))
            draw.text((j * size + 5, 5), f"{name}: {label}" if j == 0 else label, fill=(0, 0, 0))
        rows.append(np.asarray(canvas))
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    save_png(np.concatenate(rows, 0), path)


def markdown(data: dict) -> str:
    out = ["# Clean structure", "", f"Generated by `python benchmarks/bm_structure.py {data['argv']}` "
           f"(commit {data['machine'].get('commit')}, {data['points']} points, {data['threads']} torch threads). "
           "Each measure beside its ratio to the ideal's (x ideal); aims on the regular pairs: structure "
           "<= 1.15x, palette <= 1.5x, specks near the ideal's.", ""]
    for name, pair in data["pairs"].items():
        rows = pair["results"]
        out += [f"## {name}" + ("" if pair["regular"] else " (photograph)"), "",
                "| result | s | " + " | ".join(MEASURES) + " |", "|---|---|" + "---|" * len(MEASURES)]
        for label, r in rows.items():
            cells = [f"{r[k]:.3g} ({r[f'{k}_x_ideal']:.2f}x)" if label != "ideal" and np.isfinite(r[f"{k}_x_ideal"])
                     else f"{r[k]:.3g}" for k in MEASURES]
            secs = f"{r['seconds']:.1f}" if "seconds" in r else ""
            out.append(f"| {label} | {secs} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=20000)
    ap.add_argument("--pairs", default=",".join(PAIRS), help="comma-separated SHAPE-STYLE names")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME:KEY=VALUE,...")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--sheet", action="store_true")
    ap.add_argument("--tag", default="")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--report", action="store_true", help="only rewrite the .md from the .json")
    args = ap.parse_args(argv)
    stem = "structure" + (f"_{args.tag}" if args.tag else "")
    if args.report:
        (args.out / f"{stem}.md").write_text(markdown(json.loads((args.out / f"{stem}.json").read_text())))
        return 0
    import torch

    torch.set_num_threads(args.threads)
    variants = [parse_variant(v) for v in args.variant]
    data = {"machine": machine(), "points": args.points, "threads": args.threads,
            "argv": " ".join(argv if argv is not None else sys.argv[1:]), "pairs": {}}
    rendered = []
    t0 = time.time()
    for name in filter(None, args.pairs.split(",")):
        pair, clouds = run_pair(name, args.points, variants)
        data["pairs"][name] = pair
        if args.sheet:
            rendered.append((name, clouds))
        print(f"{name} ({time.time() - t0:.0f} s)")
        for label, r in pair["results"].items():
            print(f"  {label:12s} " + "  ".join(f"{k} {r[k]:.3g} ({r[f'{k}_x_ideal']:.2f}x)" for k in MEASURES)
                  + (f"  {r['seconds']:.1f} s" if "seconds" in r else ""))
        sys.stdout.flush()
    data["wall_s"], data["peak_rss_gib"] = time.time() - t0, peak_rss_gib()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{stem}.json").write_text(json.dumps(data, indent=1))
    (args.out / f"{stem}.md").write_text(markdown(data))
    if args.sheet:
        sheet(rendered, args.out / f"{stem}_sheet.png")
    print("wrote", args.out / f"{stem}.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
