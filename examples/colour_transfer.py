"""Colour transfer from the Python API: a cloud or mesh takes the look of an image.

    python examples/colour_transfer.py CONTENT STYLE OUT_DIR [--steps N] [--style-scale X]

With no arguments it runs on the demo data shipped in the package, with
``skimage.data.coffee()`` as the style. Writes the result PLY, a sheet PNG
(content / style / result from two views) and the metrics as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pointstyle as ps
from pointstyle.stylize import evaluate_result
from pointstyle.render import save_png, sheet


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("content", nargs="?")
    ap.add_argument("style", nargs="?")
    ap.add_argument("out", nargs="?", default="out_colour_transfer")
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--style-scale", type=float, default=ps.StyleConfig().style_scale)
    ap.add_argument("--points", type=int, default=8000, help="points of the demo content (no CONTENT given)")
    args = ap.parse_args()

    if args.content:
        content = ps.load(args.content)
    else:
        from pointstyle.data.make_demo import demo_content

        content = demo_content(args.points)
    if args.style:
        style = ps.load(args.style)
    else:
        import skimage.data

        from pointstyle.io import image_to_cloud

        style = image_to_cloud(skimage.data.coffee())

    result = ps.stylize(content, style, steps=args.steps, style_scale=args.style_scale)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ps.save(result.cloud, out / "result.ply", force=True)
    save_png(sheet([("content", content), ("style", style), ("result", result.cloud)]), out / "sheet.png")
    scores = evaluate_result(content, style, result.cloud, result.config)
    (out / "metrics.json").write_text(json.dumps({"summary": result.summary(), "metrics": scores}, indent=2,
                                                 default=str))
    print(f"{result.steps - 1} steps in {result.seconds:.1f} s; palette ratio {scores['palette_ratio']:.3f}; "
          f"wrote {out}/result.ply, sheet.png, metrics.json")


if __name__ == "__main__":
    main()
