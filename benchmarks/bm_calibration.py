"""Calibrate the measures: does each one rank a result of known quality where it belongs?

    python benchmarks/bm_calibration.py            # torus and cylinder, 8k points
    python benchmarks/bm_calibration.py --quick    # 5k points, stripes and bricks only
    python benchmarks/bm_calibration.py --sheet    # also renders benchmarks/results/calibration_sheet.png

For each shape (a torus, the side of a cylinder) and style (regular stripes, a
brick wall, ``skimage.data.coffee()`` for contrast) the corpus of
:mod:`pointstyle.data.calibration` gives the style laid on the shape by its
own angles at ``stylize``'s scale (``ideal``), the ideal's colours in blobs
(``blotchy``, ``blotchy-coarse``), shuffled (``noise``), Reinhard's recolour
(``palette-only``), and two near misses (``rotated`` 90 degrees, ``scaled``
2x); with ``--default-steps`` (150 unless 0) today's default ``stylize`` result
too (``default``). Styles: regular stripes, a brick wall, ``bm_quality``'s demo
stripes (wavy, with cream dots, not periodic: its ideal has a seam), and
``skimage.data.coffee()`` for contrast. Each is scored with :func:`pointstyle.evaluate_result` (the style laid out
as ``stylize`` lays it) and, beside its keys, the neighbour difference
(``|log(mean neighbour Lab difference of the result / of the laid-out style)|``).

The check, per measure and per shape x structured style (stripes, bricks):
``ideal`` scores better (lower) than ``blotchy``, ``blotchy-coarse``, ``noise``
and ``palette-only``; beside it, whether it scores better than ``default``. The photograph is reported, not checked (its ideal is a
wrapped photograph with seams, and blobs of a photo's colours are closer to a
photo than blobs of a wall's colours are to a wall).

Writes ``results/calibration.json`` and ``results/calibration.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine  # noqa: E402

MEASURES = ("palette", "pattern", "texture", "neighbour", "structure")
"""Lower is better for each. The ratios (``palette_ratio``, ``texture_ratio``, ``structure_ratio``)
divide by the content's value, the same for every result of a pair, so they rank as the distances do."""
STRUCTURED = ("stripes", "bricks", "demo")
WORSE = ("blotchy", "blotchy-coarse", "noise", "palette-only")
"""What the ideal must beat."""


def score_pair(shape, style, *, seed: int = 0, default_steps: int = 0) -> dict:
    import torch

    import pointstyle
    from pointstyle.ops import geometry
    from pointstyle.io import image_to_cloud
    from pointstyle.data import calibration as cal
    from pointstyle.metrics import neighbour_difference
    from pointstyle.prepare import prepare_style, sampling_regularity

    corpus = cal.corpus(shape, style, seed=seed)
    style_cloud = image_to_cloud(style.image)
    cfg = pointstyle.StyleConfig()
    content = corpus["content"]
    h = geometry.point_spacing(content.xyz)
    laid = prepare_style(style_cloud, h, cfg.style_scale, cfg.max_style_points, cfg.seed,
                         sampling_regularity(content.xyz))
    nd_style = float(neighbour_difference(laid.xyz, laid.rgb).mean())
    rows = {}
    kinds = list(cal.RESULT_KINDS)
    run_s = None
    if default_steps:
        # today's default result (pointstyle's default settings), for the claim
        t0 = time.time()
        corpus["default"] = pointstyle.stylize(content.to(torch.float32), style_cloud, steps=default_steps,
                                               progress=False, seed=seed).cloud
        run_s = time.time() - t0
        kinds.append("default")
    for kind in kinds:
        t0 = time.process_time()
        m = pointstyle.evaluate_result(content, style_cloud, corpus[kind])
        nd = float(neighbour_difference(content.xyz, corpus[kind].rgb.to(torch.float64)).mean())
        rows[kind] = {**{k: v for k, v in m.items() if not isinstance(v, list)},
                      "structure_scales": m["structure_scales"],
                      "neighbour": abs(math.log(max(nd, 1e-9) / max(nd_style, 1e-9))),
                      "neighbour_mean": nd, "cpu_s": time.process_time() - t0}
    return {"points": len(content), "spacing": h, "style_points": len(laid), "neighbour_style": nd_style,
            "default_steps": default_steps, "default_s": run_s, "results": rows, "corpus": corpus}


def ranking(rows: dict, measure: str) -> list[str]:
    return sorted(rows, key=lambda k: (rows[k][measure] if np.isfinite(rows[k][measure]) else np.inf))


def check(rows: dict, measure: str) -> str:
    """``"pass"``: the ideal below every result of :data:`WORSE`; ``"tie"``: below or equal to each
    (the palette of ``blotchy`` and ``noise`` is the ideal's by construction); else ``"FAIL"``."""
    ideal = rows["ideal"][measure]
    if all(ideal < rows[w][measure] for w in WORSE):
        return "pass"
    if all(ideal <= rows[w][measure] for w in WORSE):
        return "tie"
    return "FAIL"


def markdown(data: dict) -> str:
    out = ["# Calibration of the measures", "",
           "Generated by `python benchmarks/bm_calibration.py` "
           f"({data['points']} points a shape; commit {data['machine'].get('commit')}). Lower is better for every "
           "measure; the ranking lists the results best first. **pass**: `ideal` beats `blotchy`, "
           "`blotchy-coarse`, `noise` and `palette-only` (checked on the structured styles; the photograph is "
           "shown for contrast); **tie**: it beats none of them but equals some (the palette of `blotchy` and "
           "`noise` is the ideal's by construction, so a palette measure cannot tell them apart).", ""]
    kinds = list(next(iter(data["pairs"].values()))["results"])
    out += ["## Pass / fail", "", "| measure | " + " | ".join(data["pairs"]) + " | all structured |",
            "|---|" + "---|" * (len(data["pairs"]) + 1)]
    for m in MEASURES:
        cells, verdicts = [], set()
        for name, pair in data["pairs"].items():
            verdict = check(pair["results"], m)
            structured = name.split("-")[1] in STRUCTURED
            if structured:
                verdicts.add(verdict)
            rows = pair["results"]
            beats = "" if "default" not in rows else \
                ("; beats default" if rows["ideal"][m] < rows["default"][m] else "; **loses to default**")
            cells.append(verdict + ("" if structured else " (not checked)") + beats)
        overall = "FAIL" if "FAIL" in verdicts else "tie" if "tie" in verdicts else "pass"
        out.append(f"| {m} | " + " | ".join(cells) + f" | **{overall}** |")
    out += ["", "## Values", ""]
    for name, pair in data["pairs"].items():
        rows = pair["results"]
        out += [f"### {name}", "", "| measure | " + " | ".join(kinds) + " | ranking (best first) |",
                "|---|" + "---|" * (len(kinds) + 1)]
        for m in MEASURES + ("palette_ratio", "texture_ratio", "structure_ratio"):
            best = ranking(rows, m)
            cells = [f"**{rows[k][m]:.3g}**" if k == "ideal" else f"{rows[k][m]:.3g}" for k in kinds]
            out.append(f"| {m} | " + " | ".join(cells) + " | " + " < ".join(best) + " |")
        out.append("")
    out += ["`structure` per scale (cells of 1, 2, 4 spacings), and the CPU seconds of one `evaluate_result`:", "",
            "| pair | result | scale 1 | scale 2 | scale 4 | cpu s |", "|---|---|---|---|---|---|"]
    for name, pair in data["pairs"].items():
        for k, r in pair["results"].items():
            out.append(f"| {name} | {k} | " + " | ".join(f"{v:.1f}" for v in r["structure_scales"]) +
                       f" | {r['cpu_s']:.1f} |")
    return "\n".join(out) + "\n"


def sheet(sheets, path: Path, names=("torus-stripes", "torus-bricks", "cylinder-bricks", "torus-demo")) -> None:
    """One row per pair of ``names``: the style, then the corpus's results (and today's default)."""
    from pointstyle.io import image_to_cloud
    from pointstyle.render import save_png, sheet as make_sheet

    rows = []
    for name, style, corpus in sheets:
        if name not in names:
            continue
        kinds = [k for k in ("ideal", "blotchy", "noise", "palette-only", "rotated", "scaled", "default")
                 if k in corpus]
        cols = [("style", image_to_cloud(style.image))] + [(k, corpus[k]) for k in kinds]
        rows.append(make_sheet(cols, views=((30.0, 25.0),), size=190, caption=name))
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    save_png(np.concatenate(rows, 0), path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=8000)
    ap.add_argument("--quick", action="store_true", help="5k points, stripes and bricks only")
    ap.add_argument("--sheet", action="store_true", help="render results/calibration_sheet.png too")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--default-steps", type=int, default=150,
                    help="also score today's default stylize result with this many steps (0: skip)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--report", action="store_true", help="only rewrite calibration.md from calibration.json")
    args = ap.parse_args(argv)
    if args.report:
        data = json.loads((args.out / "calibration.json").read_text())
        (args.out / "calibration.md").write_text(markdown(data))
        return 0
    import torch

    torch.set_num_threads(1)
    from pointstyle.data import calibration as cal

    from pointstyle.data.make_demo import demo_style

    points = 5000 if args.quick else args.points
    demo = cal.Style("demo", demo_style(), None, 28.0, 4)  # bm_quality's wavy stripes with dots (no repeat: seams)
    styles = [cal.stripes_image(), cal.bricks_image()] + ([] if args.quick else [demo, cal.photo_style("coffee")])
    sheets = []
    data = {"machine": machine(), "points": points, "seed": args.seed, "measures": MEASURES, "pairs": {}}
    t0 = time.time()
    for shape in (cal.torus(points, seed=args.seed), cal.cylinder(points, seed=args.seed)):
        for style in styles:
            name = f"{shape.name}-{style.name}"
            pair = score_pair(shape, style, seed=args.seed, default_steps=args.default_steps)
            corpus = pair.pop("corpus")
            if args.sheet:
                sheets.append((name, style, corpus))
            data["pairs"][name] = pair
            rows = pair["results"]
            print(f"{name} ({time.time() - t0:.0f} s)")
            for m in MEASURES:
                extra = "" if "default" not in rows else \
                    f" ideal<default: {rows['ideal'][m] < rows['default'][m]}"
                print(f"  {m:10s} {check(rows, m):4s}{extra}  " + " < ".join(ranking(rows, m)))
            sys.stdout.flush()
    data["wall_s"] = time.time() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    tag = "_quick" if args.quick else ""
    (args.out / f"calibration{tag}.json").write_text(json.dumps(data, indent=1))
    (args.out / f"calibration{tag}.md").write_text(markdown(data))
    if args.sheet:
        sheet(sheets, args.out / "calibration_sheet.png")
    print("wrote", args.out / f"calibration{tag}.json", args.out / f"calibration{tag}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
