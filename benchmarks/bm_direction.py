"""Direction control: the same style laid along two directions on the same shape.

    python benchmarks/bm_direction.py            # demo blob + stripes and capsule + bricks, z and x

``StyleConfig.direction`` is where the style image's "up" points on the
surface (projected on each tangent plane and diffused into a smooth field), so
its rows — stripes, brick courses — run across it. Each pair is stylised with
the default settings twice, ``direction="z"`` and ``direction="x"``; writes
``results/direction.png`` (content, style, both results from two views, with
seconds) and ``results/direction.json`` (settings, seconds, structure measure).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, machine, write_json  # noqa: E402


def main() -> None:
    import numpy as np

    import pointstyle as ps
    from pointstyle.data.pairs import pairs
    from pointstyle.render import save_png, sheet

    rows, images = [], []
    for name, content, style in pairs(["blob-stripes", "capsule-bricks"]):
        columns = [("content", content), ("style", style)]
        for direction in ("z", "x"):
            t0 = time.perf_counter()
            r = ps.stylize(content, style, direction=direction, progress=False)
            seconds = time.perf_counter() - t0
            m = ps.evaluate_result(content, style, r)
            rows.append({"pair": name, "direction": direction, "seconds": seconds, "steps": r.steps - 1,
                         "structure": m["structure"], "structure_ratio": m["structure_ratio"],
                         "palette_ratio": m["palette_ratio"], "config": r.config.to_dict()})
            print(f"{name} direction={direction} {seconds:.1f}s structure={m['structure']:.2f}", flush=True)
            columns.append((f"direction {direction} ({seconds:.0f} s)", r.cloud))
        images.append(sheet(columns, size=256))
    width = max(im.shape[1] for im in images)
    padded = [np.pad(im, ((0, 0), (0, width - im.shape[1]), (0, 0)), constant_values=255) for im in images]
    save_png(np.concatenate(padded, axis=0), RESULTS / "direction.png")
    write_json("direction.json", {"machine": machine(), "rows": rows})


if __name__ == "__main__":
    main()
