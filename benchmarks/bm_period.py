"""Is the pattern laid at the scale asked for? The brick courses' period on a cylinder (issue 21).

    python benchmarks/bm_period.py [--points 20000] [--set KEY=VALUE ...]

The brick wall of :mod:`pointstyle.data.calibration` (courses of 16 px) on the side of a
cylinder, stylised with today's default (or ``--set`` fields of
:class:`~pointstyle.StyleConfig`), against the style laid by the cylinder's own angles
(``ideal``) and the period ``style_scale`` asks for (16 px at the style's pixel pitch).
The period: for 24 narrow strips around the axis, the luminance profile along the height
(180 bins), the lag of its autocorrelation's highest peak between 5 and 60 bins; the
median over the strips. Writes ``results/period.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, parse_fields  # noqa: E402


def course_period(rgb: np.ndarray, angle: np.ndarray, z: np.ndarray) -> float:
    """Median over strips of the height's autocorrelation peak lag of the luminance, in z units."""
    lum = rgb.mean(1)
    bins = np.linspace(z.min(), z.max(), 181)
    out = []
    for a0 in np.linspace(0, angle.max(), 24, endpoint=False):
        m = (angle >= a0) & (angle < a0 + 0.03)
        idx = np.clip(np.digitize(z[m], bins) - 1, 0, 179)
        cnt = np.bincount(idx, None, 180)
        prof = np.bincount(idx, lum[m], 180) / np.maximum(cnt, 1)
        prof = np.where(cnt > 0, prof, prof[cnt > 0].mean())
        prof = prof - prof.mean()
        ac = np.correlate(prof, prof, "full")[179:]
        out.append((np.argmax(ac[5:60]) + 5) * (bins[1] - bins[0]))
    return float(np.median(out))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=20000)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(2)
    import pointstyle
    from pointstyle.data import calibration as cal
    from pointstyle.data.pairs import smooth_colours
    from pointstyle.io import image_to_cloud

    fields = parse_fields(args.set)
    shape, style = cal.cylinder(args.points), cal.bricks_image()
    content = smooth_colours(shape.cloud)
    z = shape.cloud.xyz[:, 2].numpy()
    cfg = pointstyle.StyleConfig(**fields)
    h, w = style.image.shape[:2]
    asked = 16 * cfg.style_scale / np.hypot(w - 1, h - 1)
    t0 = time.perf_counter()
    res = pointstyle.stylize(content.to(torch.float32), image_to_cloud(style.image), cfg, progress=False)
    seconds = time.perf_counter() - t0
    ideal = course_period(cal.lay(shape, style, style_scale=cfg.style_scale), shape.a, z)
    got = course_period(res.cloud.rgb.double().numpy(), shape.a, z)
    data = {"machine": machine(), "points": args.points, "fields": fields, "asked": asked, "ideal": ideal,
            "result": got, "result_over_asked": got / asked, "seconds": seconds}
    print(json.dumps({k: v for k, v in data.items() if k != "machine"}, indent=1))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "period.json").write_text(json.dumps(data, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
