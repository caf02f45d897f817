"""The ``pointstyle`` command line.

    pointstyle transfer CONTENT STYLE --output OUT.ply [--steps N] [--seed S]
                        [--style-scale X] [--offsets] [--remove-outliers] [--render OUT.png] [--up AXIS] [--force]
    pointstyle demo --out DIR [--steps N] [--force]
    pointstyle render CLOUD --output X.png [--up AXIS] [--force]
    pointstyle reconstruct CAPTURE --output CLOUD.ply [--mesh MESH.glb] [--resolution N] [--force]
    pointstyle photos CAPTURE STYLE --out DIR [--steps N] [--resolution N] [--force]
    pointstyle bench --suite quick|full --out DIR
    pointstyle sweep CONFIG.toml --out DIR [--workers N] [--ray ADDRESS|local] [--only K=V] [--limit N] [--up AXIS]
    pointstyle networks train NAME [--minutes M] [--seed S] [--out DIR] [--force]
    pointstyle networks eval NAME [--random-weights] [--samples N] [--weights-dir DIR]
    pointstyle view RESULT [--style STYLE] [--html OUT.html] [--port N] [--no-browser]   (pointstyle.apps.view)

Every output is checked before any work starts: not a folder, a supported
extension (``--output`` .ply / .pcd for a cloud; for a mesh content .ply / .obj /
.glb / .gltf / .off, the mesh with its faces, or .pcd, its stylised surface
samples; ``--render`` and ``render --output`` .png,
``--json`` .json), its folder exists and is writable, and an existing file is
kept unless ``--force`` (a folder is never replaced). Outputs are written
atomically (:mod:`pointstyle.ops.files`), so a failed run leaves nothing
half-written behind.

Exit status and what is printed:

- ``0``: done.
- ``2``, one line ``pointstyle: error: ...``: the input or the request is wrong
  and the user can fix it: every :class:`~pointstyle.errors.PointstyleError`
  (pointstyle's own, raised on purpose with a message naming the file or
  option; files the dependencies cannot parse, and outputs the disk refuses,
  are raised as such). ``POINTSTYLE_TRACEBACK=1`` also prints where it came
  from. argparse's usage errors exit 2 too. Ctrl-C exits 2 with one line;
  nothing half-written is left.
- ``1``, the traceback and ``this is a bug in pointstyle; please report it``:
  anything else (a bare ``ValueError``, ``TypeError``, ``OSError``,
  ``RuntimeError``, ...): pointstyle raises none of these on purpose, so one
  reaching here is a bug, and hiding it behind one line would hide it. A
  ``MemoryError`` prints its traceback and a line suggesting fewer points.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from pathlib import Path
from typing import Optional, Sequence

__all__ = ["main"]


BUG_LINE = "this is a bug in pointstyle; please report it"

CLOUD_OUT_EXTS = (".ply", ".pcd")  # what pointstyle.save writes a cloud to
MESH_OUT_EXTS = (".ply", ".obj", ".glb", ".gltf", ".off")  # ... and a mesh to
TRANSFER_OUT_EXTS = (".ply", ".pcd", ".obj", ".glb", ".gltf", ".off")
TEXTURE_OUT_EXTS = (".glb", ".gltf", ".obj")  # ... and a textured mesh to
PNG_EXTS = (".png",)
JSON_EXTS = (".json",)


def _fail(msg: str) -> int:
    print(f"pointstyle: error: {' '.join(str(msg).split())}", file=sys.stderr)
    return 2


def _check(path: Optional[Path], what: str, force: bool, exts: Optional[Sequence[str]] = None) -> None:
    from ..ops.files import check_output

    if path is not None:
        check_output(path, force=force, exts=exts, what=what)


def _check_distinct(named: Sequence[tuple[str, Optional[Path]]]) -> None:
    from ..errors import ConfigError

    seen: dict[str, str] = {}
    for what, p in named:
        if p is None:
            continue
        key = os.path.abspath(p)
        if key in seen:
            raise ConfigError(f"{what} {p}: the same file as {seen[key]}")
        seen[key] = what


def _write_json(data: dict, path: Path, force: bool = True, what: str = "output") -> None:
    from ..ops.files import write_json

    write_json(data, path, force=force, what=what)


UP_HELP = ("which way is up in the renders: x, y, z (optionally signed: -y) or X,Y,Z (default: +y for .glb / "
           ".gltf / .obj, a COLMAP points3D file's capture cameras, else +z)")


def _render_up(given: Optional[str], path) -> object:
    """The up of a render: ``--up`` when given (a ConfigError naming ``--up`` if it is no axis), else the
    convention of the file (:func:`pointstyle.render.up_for_file`); for a COLMAP point list, the mean up of
    the photos of the capture it belongs to (its folder, or the one above ``sparse/``), where that reads."""
    from ..render import parse_up, up_for_file, up_from_cameras

    if given is not None:
        return parse_up(given, "--up")
    if path is None or not isinstance(path, (str, os.PathLike)):
        return None
    p = Path(path)
    up = up_for_file(p)
    if up == "-y":  # a COLMAP point list: its capture's cameras know better
        from ..capture import read_capture
        from ..errors import PointstyleError

        roots = [p.parent] + [d.parent for d in (p.parent, p.parent.parent) if d.name == "sparse"]
        for root in roots:
            try:
                return up_from_cameras(read_capture(root).cameras)
            except PointstyleError:
                continue
    return up


def _config_from_args(args: argparse.Namespace):
    from ..config import StyleConfig
    from ..errors import ConfigError

    kw = {"steps": args.steps, "seed": args.seed, "offsets": args.offsets, "progress": not args.quiet}
    if getattr(args, "texture", False) or getattr(args, "texture_size", None) is not None:
        kw["mesh_colours"] = "texture"
    if getattr(args, "texture_size", None) is not None:
        kw["texture_size"] = args.texture_size
    if args.style_scale is not None:
        kw["style_scale"] = args.style_scale
    if getattr(args, "random_weights", False):
        if getattr(args, "weights", None) not in (None, "random"):
            raise ConfigError(f"--random-weights is --weights random; it contradicts --weights {args.weights}")
        kw["weights"] = "random"
    for name in ("network", "style_loss", "final_style_loss", "optimizer", "weights", "weights_dir"):
        v = getattr(args, name, None)
        if v is not None:
            kw[name] = v
    if getattr(args, "layers", None):
        kw["layers"] = [x.strip() for x in args.layers.split(",") if x.strip()]
    if getattr(args, "content_weight", None) is not None:
        kw["content_weight"] = args.content_weight
    if getattr(args, "palette_weight", None) is not None:
        kw["palette_weight"] = args.palette_weight
    if getattr(args, "device", None) is not None:
        kw["device"] = args.device
    if getattr(args, "threads", None) is not None:
        kw["threads"] = args.threads
    if getattr(args, "all_points", False):
        kw["detail_sample"] = False
    if getattr(args, "remove_outliers", False):
        kw["remove_outliers"] = True
    for name, cast in (("pyramid", int), ("pyramid_steps", float)):
        v = getattr(args, name, None)
        if v is not None:
            try:
                kw[name] = tuple(cast(x) for x in v.split(",") if x.strip())
            except ValueError:
                raise ConfigError(f"--{name.replace('_', '-')} must be comma-separated numbers, got {v!r}") from None
    direction = getattr(args, "direction", None)
    if direction is not None:
        parts = [x.strip() for x in direction.split(",")]
        if len(parts) == 3:
            try:
                direction = tuple(float(x) for x in parts)
            except ValueError:
                raise ConfigError(f"--direction must be x, y, z (optionally signed) or X,Y,Z; got {args.direction!r}") \
                    from None
        kw["direction"] = direction
    return StyleConfig(**kw)


#: samples of a result mesh drawn in a sheet (the mesh as saved, through its texture or vertex colours)
SHEET_MESH_SAMPLES = 100_000


def _run_transfer(content, style, cfg, output: Path, render_path: Optional[Path], force: bool,
                  method: str = "pointstyle", make_folder: Optional[Path] = None, up=None, style_up=None) -> dict:
    from ..io import save
    from ..stylize import stylize
    from ..render import save_png, sheet

    if method == "pointstyle":
        result = stylize(content, style, cfg)
    else:
        result = stylize(content, style, method=method, steps=cfg.steps, seed=cfg.seed, progress=cfg.progress,
                         mesh_samples=cfg.mesh_samples, mesh_colours=cfg.mesh_colours, texture_size=cfg.texture_size)
    if result.mesh is not None and not hasattr(content, "xyz"):  # the sheet shows a mesh content sampled
        from ..io import as_cloud

        content = as_cloud(content, "content", len(result.cloud), seed=getattr(cfg, "seed", 0))
    summary = result.summary()
    summary["method"] = method
    img = None
    if render_path is not None:  # rendered before anything is written: a failure leaves no outputs
        if method == "pointstyle":
            init = result.info["network_init"]
            what = f"{result.config.network} ({'weight-free' if init == 'none' else init + ' weights'}), {result.info.get('style_loss', cfg.style_loss)}"
        else:
            what = f"baseline {method}"
        shown, label = result.cloud, "result"
        if result.mesh is not None:  # what is saved: the result mesh, densely resampled through its colours
            from ..io import as_cloud

            info = result.info.get("mesh", {})
            shown = as_cloud(result.mesh, "result", max(len(result.cloud), SHEET_MESH_SAMPLES), seed=0)
            label = (f"result ({info['texture'][0]} x {info['texture'][1]} texture)" if "texture" in info
                     else "result (vertex colours)")
        img = sheet([("content", content, up), ("style", style, style_up), (label, shown, up)],
                    caption=f"{what}, {max(result.steps - 1, 0)} steps, {result.seconds:.1f} s")
    if make_folder is not None:  # made only now that there is something to put in it
        make_folder.mkdir(parents=True, exist_ok=True)
    mesh_out = result.mesh is not None and output.suffix.lower() in MESH_OUT_EXTS
    save(result.mesh if mesh_out else result.cloud, output, force=force)
    _write_json(summary, output.with_suffix(".json"), force=force, what="--output's summary")
    if img is not None:
        save_png(img, render_path, force=force, what="--render")
    return summary


def _cmd_transfer(args: argparse.Namespace) -> int:
    from ..io import load

    from .. import methods

    from ..errors import ConfigError

    if args.method not in methods.available():
        raise ConfigError(f"--method must be one of {', '.join(methods.available())}, got {args.method!r}")
    if getattr(args, "remove_outliers", False) and args.method != "pointstyle":
        raise ConfigError(f"--remove-outliers is pointstyle's own option; --method {args.method} keeps every point")
    output = Path(args.output)
    render_path = Path(args.render) if args.render else None
    from ..errors import OutputFormatError
    from ..io import is_mesh_input

    _check(output, "--output", args.force, TRANSFER_OUT_EXTS)
    _check(output.with_suffix(".json"), "--output's summary", args.force, JSON_EXTS)
    _check(render_path, "--render", args.force, PNG_EXTS)
    _check_distinct([("--output", output), ("--render", render_path)])
    up, style_up = _render_up(args.up, args.content), _render_up(args.up, args.style)
    cfg = _config_from_args(args)
    if cfg.direction is None and up is not None:  # the style stands the way the content does (+y for glTF / OBJ)
        from ..render import parse_up

        u = parse_up(up)
        if abs(u[2] - 1.0) > 1e-9:
            cfg = cfg.replace(direction=tuple(float(x) for x in u))
    cfg.validate()
    if is_mesh_input(args.content):  # a mesh in gives a mesh out: stylize reads it, faces kept
        from ..transfer import check_outlier_removal

        check_outlier_removal(cfg, mesh=True)  # its vertices are never removed
        if args.points is not None:
            cfg = cfg.replace(mesh_samples=args.points)
        if cfg.mesh_colours == "texture" and output.suffix.lower() not in TEXTURE_OUT_EXTS:
            raise OutputFormatError(f"--output {output}: {output.suffix} holds no texture; with --texture write "
                                    f"{' / '.join(TEXTURE_OUT_EXTS)}")
        if output.suffix.lower() == ".obj" and cfg.mesh_colours == "texture":
            for extra in (output.with_suffix(".mtl"), output.with_suffix(".png")):
                _check(extra, "--output's texture", args.force)
        content = args.content
        _check_distinct([("--output", output), ("content", Path(args.content))])
    else:
        if output.suffix.lower() not in CLOUD_OUT_EXTS:
            raise OutputFormatError(f"--output {output}: the content {args.content} is a point cloud, which has no "
                                    f"faces for {output.suffix}; write {' or '.join(CLOUD_OUT_EXTS)}")
        if cfg.mesh_colours == "texture":
            raise ConfigError(f"--texture: the content {args.content} is a point cloud, not a mesh")
        content = load(args.content, args.points)
    style = load(args.style)
    summary = _run_transfer(content, style, cfg, output, render_path, args.force, args.method, up=up,
                            style_up=style_up)
    dropped = summary["info"].get("outliers") if summary["info"].get("outliers_removed") else None
    print(f"wrote {output} ({max(summary['steps'] - 1, 0)} steps, {summary['seconds']:.1f} s, "
          f"stop: {summary['stop_reason']}" + (f", {dropped} outliers removed" if dropped else "") + ")")
    if render_path:
        print(f"wrote {render_path}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from importlib import resources

    from ..io import load

    from ..errors import OutputError
    from ..ops.files import check_folder

    out = Path(args.out)
    data = resources.files("pointstyle") / "data"
    outputs = [out / "demo_result.ply", out / "demo_result.json", out / "demo_sheet.png"]
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out}: exists and is not a folder")
    check_folder(out, what=f"--out {out}:", create=True)  # writable, or can be made
    if out.is_dir():
        for p, exts in zip(outputs, (CLOUD_OUT_EXTS, JSON_EXTS, PNG_EXTS)):
            _check(p, "--out", args.force, exts)
    cfg = _config_from_args(args)
    cfg.validate()
    with resources.as_file(data / "demo_content.ply") as cp, resources.as_file(data / "demo_style.png") as sp:
        content = load(cp)
        style = load(sp)
    summary = _run_transfer(content, style, cfg, outputs[0], outputs[2], args.force,
                            make_folder=None if out.is_dir() else out)
    print(f"wrote {outputs[0]}, {outputs[1]} and {outputs[2]} ({summary['steps'] - 1} steps, "
          f"{summary['seconds']:.1f} s)")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from ..io import load
    from ..render import render_views, save_png

    from ..errors import ConfigError

    output = Path(args.output)
    _check(output, "--output", args.force, PNG_EXTS)
    if args.size < 8 or args.size > 8192:
        raise ConfigError(f"--size must be between 8 and 8192 pixels, got {args.size}")
    up = _render_up(args.up, args.cloud)
    cloud = load(args.cloud)
    import numpy as np

    views = render_views(cloud, up=up, size=args.size)
    save_png(np.concatenate(views, axis=1), output, force=args.force, what="--output")
    print(f"wrote {output}")
    return 0


def _cmd_reconstruct(args: argparse.Namespace) -> int:
    from ..capture import read_capture
    from ..io import save
    from ..reconstruct import ReconstructConfig, reconstruct

    output = Path(args.output)
    mesh_path = Path(args.mesh) if args.mesh else None
    summary_path = output.with_suffix(".json")
    _check(output, "--output", args.force, CLOUD_OUT_EXTS)
    _check(mesh_path, "--mesh", args.force, MESH_OUT_EXTS)
    _check(summary_path, "--output's summary", args.force, JSON_EXTS)
    _check_distinct([("--output", output), ("--mesh", mesh_path), ("--output's summary", summary_path)])
    kw = {name: getattr(args, name) for name in ("resolution", "image_size") if getattr(args, name) is not None}
    cfg = ReconstructConfig(**kw)
    cap = read_capture(args.capture)  # a bad capture fails here, before any work
    rec = reconstruct(cap, cfg, progress=not args.quiet)
    mesh = rec.mesh() if mesh_path is not None else None
    save(rec.cloud, output, force=args.force)
    if mesh is not None:
        save(mesh, mesh_path, force=args.force)
    from dataclasses import asdict

    _write_json({"capture": str(cap.root), "views": len(cap), "points": len(rec.cloud), "faces": int(len(rec.faces)),
                 "settings": asdict(cfg), "info": rec.info}, summary_path, force=args.force, what="--output's summary")
    wrote = ", ".join(str(p) for p in (output, mesh_path, summary_path) if p is not None)
    print(f"wrote {wrote} ({len(rec.cloud)} points, {len(rec.faces)} faces, {rec.info.get('seconds', {}).get('total', 0):.1f} s)")
    return 0


def _cmd_photos(args: argparse.Namespace) -> int:
    from ..photos import photos

    rs = {name: getattr(args, name) for name in ("resolution", "image_size") if getattr(args, name) is not None}
    ss = {"steps": args.steps, "seed": args.seed}
    if args.style_scale is not None:
        ss["style_scale"] = args.style_scale
    if args.network is not None:
        ss["network"] = args.network
    res = photos(args.capture, args.style, args.out, reconstruct_settings=rs, style_settings=ss,
                 preview_scale=args.preview_scale, sheet_views=args.sheet_views, progress=not args.quiet,
                 force=args.force)
    took = ", ".join(f"{k} {v:.0f} s" for k, v in res.seconds.items())
    reused = f"; reused: {', '.join(res.reused)}" if res.reused else ""
    print(f"wrote {res.reconstruction}, {res.stylised} and {res.previews} (sheet: {res.previews / 'sheet.png'}; "
          f"{took}{reused})")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_suite

    from ..ops.files import check_folder

    out = Path(args.out)
    check_folder(out, what=f"--out {out}:", create=True)
    only = [x.strip() for x in args.only.split(",") if x.strip()] if args.only else None
    summary = run_suite(args.suite, out, **({"only": only} if only is not None else {}))
    front = [f"{a['method']} {a['points']}" for a in summary["accuracy"] if a["pareto"]]
    print(f"wrote {out / 'runs.csv'}, {out / 'summary.json'} and the charts speed_accuracy.png, scaling.png, "
          f"stability.png; Pareto front (seconds vs texture ratio): {', '.join(front) or 'empty'}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import parse_only, run_sweep

    if args.up is not None:
        _render_up(args.up, None)  # a ConfigError naming --up
    res = run_sweep(args.config, args.out, workers=args.workers, ray=args.ray, threads=args.threads,
                    only=parse_only(args.only), limit=args.limit, retry_failed=True if args.retry_failed else None,
                    log=None if args.quiet else print, up=args.up)
    print(f"{res['ran']} run(s) done ({res['failed']} failed), {res['skipped']} skipped as finished, "
          f"{res['seconds']:.0f} s; wrote {res['csv']}" + (f", {res['sheet']} and {res['heatmap']}" if res['sheet']
                                                            else ""))
    return 0


def _int_list(text: Optional[str], what: str, length: Optional[int] = None) -> Optional[tuple[int, ...]]:
    from ..errors import ConfigError

    if text is None:
        return None
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"{what} must be comma-separated integers, got {text!r}") from None
    if not values or (length is not None and len(values) != length):
        raise ConfigError(f"{what} must be {length or 'one or more'} comma-separated integers, got {text!r}")
    return values


def _cmd_networks_train(args: argparse.Namespace) -> int:
    from ..networks.train import train

    arch = {}
    channels = _int_list(args.channels, "--channels")
    if channels is not None:
        arch["channels"] = channels
    kw = {}
    points = _int_list(args.points, "--points", 2)
    if points is not None:
        kw["points_range"] = points
    for name in ("max_steps", "batch", "heldout", "pool", "eval_every"):
        v = getattr(args, name)
        if v is not None:
            kw[name] = v
    if args.out is not None:
        from ..ops.files import check_folder

        check_folder(Path(args.out), what=f"--out {args.out}:", create=True)
    result = train(args.name, minutes=args.minutes, seed=args.seed, out_dir=args.out, progress=not args.quiet,
                   force=args.force, **kw, **arch)
    acc = ", ".join(f"{t} {v:.3f}" for t, v in result.card["heldout_accuracy"].items())
    print(f"wrote {result.weights_path}, {result.heads_path}, {result.card_path} and {result.log_path} "
          f"({result.card['training']['steps']} steps, {result.card['training']['minutes']:.2f} min; "
          f"held-out accuracy: {acc})")
    return 0


def _cmd_networks_eval(args: argparse.Namespace) -> int:
    import importlib.util

    from ..errors import MissingDependencyError

    out = Path(args.json) if args.json else None
    _check(out, "--json", args.force, JSON_EXTS)  # before the evaluation, not after it
    if importlib.util.find_spec("sklearn") is None:
        raise MissingDependencyError("pointstyle networks eval needs scikit-learn: pip install scikit-learn")
    from ..networks.evaluate import EVAL_SEED, evaluate

    kw = {}
    points = _int_list(args.points, "--points", 2)
    if points is not None:
        kw["points_range"] = points
    channels = _int_list(args.channels, "--channels")
    if channels is not None:
        kw["channels"] = channels
    weights = "random" if args.random_weights else "trained"
    res = evaluate(args.name, weights, seed=EVAL_SEED if args.seed is None else args.seed, samples=args.samples,
                   weights_dir=args.weights_dir, progress=not args.quiet, **kw)
    init = "weight-free" if res["init"] == "none" else f"{res['init']} weights"
    print(f"{res['network']} ({init}), {res['samples']} fresh samples (seed {res['seed']}; "
          f"{res['train']} train / {res['test']} test), {res['seconds']:.1f} s")
    print("texture linear probe per tap: " + ", ".join(f"{t} {v:.3f}" for t, v in res["probe"].items()))
    print("head probe (logistic regression on the head taps): "
          + ", ".join(f"{t} {v:.3f}" for t, v in res["head_probe"].items()))
    if res["heads"] is not None:
        print("trained heads: " + ", ".join(f"{t} {v:.3f}" for t, v in res["heads"].items()))
    print("chance (majority of the test split): "
          + ", ".join(f"{t} {v:.3f}" for t, v in res["chance"]["majority"].items()))
    if out is not None:
        _write_json(res, out, force=args.force, what="--json")
        print(f"wrote {out}")
    return 0


def _add_style_options(p: argparse.ArgumentParser, steps_default: int) -> None:
    from ..config import StyleConfig  # the defaults the help names

    def _csv(values) -> str:
        return ",".join(str(v) for v in values)

    p.add_argument("--steps", type=int, default=steps_default, help="optimiser steps at most")
    p.add_argument("--seed", type=int, default=0, help="seed of everything random")
    p.add_argument("--style-scale", type=float, default=None,
                   help="size of the style pattern on the surface (style diagonal / content diagonal)")
    p.add_argument("--offsets", action="store_true", help="also optimise per-point offsets")
    from .. import methods, networks
    from ..config import LOSSES

    p.add_argument("--method", default="pointstyle", metavar="NAME",
                   help="a registered method (pointstyle.methods): " + methods.describe())
    p.add_argument("--network", default=None, metavar="NAME",
                   help=f"pointstyle's feature network: {', '.join(networks.available())} (default vgg19 for an "
                        "image style, local for a cloud style, patch with --offsets)")
    p.add_argument("--weights", default=None, choices=list(networks.WEIGHTS),
                   help="the network's weights: pretrained (vgg19's, the default there), trained (the library's: "
                        "local, pointnet-mw, the default there), random (the same architecture, seeded: untrained, "
                        "for ablations), none (patch, the default there)")
    p.add_argument("--weights-dir", dest="weights_dir", default=None,
                   help="folder of trained weights (from `pointstyle networks train NAME --out DIR`)")
    p.add_argument("--random-weights", dest="random_weights", action="store_true",
                   help="--weights random: the same architecture untrained (seeded random weights), for ablations")
    p.add_argument("--style-loss", dest="style_loss", default=None, metavar="LOSS",
                   help=f"loss between feature sets at each tap: {', '.join(LOSSES)} (default: the network's own, "
                        "gram for vgg19, swd for the point networks)")
    p.add_argument("--final-style-loss", dest="final_style_loss", default=None, metavar="LOSS",
                   help="the style loss of the last coarse-to-fine stage, a refinement at full density (one of "
                        "the --style-loss choices; default: --style-loss throughout)")
    p.add_argument("--palette-weight", dest="palette_weight", type=float, default=None,
                   help="weight of the palette term (default 16)")
    p.add_argument("--direction", default=None,
                   help="where the style's up points on the surface: x, y, z (optionally -x ...) or X,Y,Z "
                        "(default: the content's up: --up, else +y for .glb / .gltf / .obj, else +z)")
    p.add_argument("--device", default=None, help="auto (CUDA when torch sees it, else CPU; the default), cpu, "
                                                 "cuda or cuda:N")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads for the run (default: torch's choice); give each of several runs a share")
    p.add_argument("--all-points", dest="all_points", action="store_true",
                   help="optimise every point, not a sample sized by the style's detail")
    p.add_argument("--pyramid", default=None, metavar="F,F,1",
                   help="coarse-to-fine stages as fractions 1/F of the working sample "
                        f"(default {_csv(StyleConfig.pyramid)}; 1 = one stage)")
    p.add_argument("--pyramid-steps", dest="pyramid_steps", default=None, metavar="A,B,C",
                   help=f"each stage's share of --steps (default {_csv(StyleConfig.pyramid_steps)})")
    p.add_argument("--optimizer", default=None, help="lbfgs or adam")
    p.add_argument("--layers", default=None, help="comma-separated taps to match")
    p.add_argument("--content-weight", dest="content_weight", type=float, default=None)
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_reconstruct_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--resolution", type=int, default=None,
                   help="voxels of the fused surface across the object (default 320; more: finer, slower)")
    p.add_argument("--image-size", dest="image_size", type=int, default=None,
                   help="longest side, in pixels, of the photos the depth maps are matched on (default 480)")


def build_parser() -> argparse.ArgumentParser:
    from .._version import __version__

    parser = argparse.ArgumentParser(prog="pointstyle", description="Point-native neural style transfer.")
    parser.add_argument("--version", action="version", version=f"pointstyle {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    t = sub.add_parser("transfer", help="stylise a cloud with an image or another cloud/mesh")
    t.add_argument("content", help="content cloud or mesh (ply, pcd, xyz, pts, obj, off, stl, glb)")
    t.add_argument("style", help="style image (png, jpg) or coloured cloud / mesh")
    t.add_argument("--output", "-o", required=True,
                   help="result: .ply / .pcd for a cloud; for a mesh content the mesh (faces and vertex order kept, "
                        "vertex colours) as .ply / .obj / .glb / .gltf / .off, or .pcd for its stylised samples "
                        "(a .json summary is written beside it)")
    t.add_argument("--render", default=None, help="also write a content / style / result sheet PNG")
    t.add_argument("--up", default=None, metavar="AXIS",
                   help=UP_HELP + "; also where the style's up goes on the surface unless --direction says")
    t.add_argument("--points", type=int, default=None,
                   help="surface samples of a mesh content: at least this many and one per vertex (default 10000)")
    t.add_argument("--remove-outliers", dest="remove_outliers", action="store_true",
                   help="a point cloud content: leave its stray points (a scan's outliers, far off the surface, which "
                        "are counted and reported anyway) out of the result")
    t.add_argument("--texture", action="store_true",
                   help="mesh content: stylise it at texel resolution and write a textured mesh (its own UV map, or "
                        "a new xatlas atlas when it has none; .glb embeds the texture, .obj writes NAME.mtl and "
                        "NAME.png beside it) instead of vertex colours")
    t.add_argument("--texture-size", type=int, default=None, metavar="N",
                   help="with --texture (implied): the texture's longer side, 16 to 8192 texels (default: the mesh's "
                        "own texture's size, else about one texel per style pixel)")
    _add_style_options(t, 150)
    t.set_defaults(func=_cmd_transfer)

    d = sub.add_parser("demo", help="run on the demo data shipped in the package")
    d.add_argument("--out", required=True, help="output folder")
    _add_style_options(d, 150)
    d.set_defaults(func=_cmd_demo)

    r = sub.add_parser("render", help="render a cloud to PNG from two views chosen from the object")
    r.add_argument("cloud")
    r.add_argument("--output", "-o", required=True)
    r.add_argument("--size", type=int, default=384)
    r.add_argument("--up", default=None, metavar="AXIS", help=UP_HELP)
    r.add_argument("--force", action="store_true")
    r.set_defaults(func=_cmd_render)

    rc = sub.add_parser("reconstruct", help="masked, calibrated photos (IDR or COLMAP layout) -> a coloured cloud "
                                            "and mesh")
    rc.add_argument("capture", help="capture folder: images/, mask/ and cameras.npz (IDR), or a COLMAP model")
    rc.add_argument("--output", "-o", required=True,
                    help="the dense coloured cloud with normals, .ply / .pcd (a .json summary is written beside it)")
    rc.add_argument("--mesh", default=None, help="also write the surface mesh (vertex colours): .ply / .obj / .glb / "
                                                 ".gltf / .off")
    _add_reconstruct_options(rc)
    rc.add_argument("--force", action="store_true", help="replace existing outputs")
    rc.add_argument("--quiet", action="store_true", help="no line per stage")
    rc.set_defaults(func=_cmd_reconstruct)

    ph = sub.add_parser("photos", help="photos in, stylised previews out: reconstruct, stylise, show the result "
                                       "from every photo's own camera")
    ph.add_argument("capture", help="capture folder: images/, mask/ and cameras.npz (IDR), or a COLMAP model")
    ph.add_argument("style", help="style image (png, jpg) or coloured cloud / mesh")
    ph.add_argument("--out", required=True,
                    help="output folder: reconstruction/, stylised/, previews/ (one PNG per photo, sheet.png); "
                         "a rerun with the same settings reuses each stage")
    _add_reconstruct_options(ph)
    ph.add_argument("--steps", type=int, default=150, help="optimiser steps of the stylisation (default 150)")
    ph.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ph.add_argument("--style-scale", dest="style_scale", type=float, default=None,
                    help="size of the style's pattern on the surface (default: the library's)")
    ph.add_argument("--network", default=None, help="feature network (default: the library's, vgg19 for an image)")
    ph.add_argument("--preview-scale", dest="preview_scale", type=float, default=None,
                    help="size of the previews relative to the photos (default: at most 1024 px across)")
    ph.add_argument("--sheet-views", dest="sheet_views", type=int, default=4, help="views on the sheet (default 4)")
    ph.add_argument("--force", action="store_true",
                    help="replace stages in --out made with other settings (kept otherwise)")
    ph.add_argument("--quiet", action="store_true", help="no line per stage")
    ph.set_defaults(func=_cmd_photos)

    b = sub.add_parser("bench", help="run the benchmark suite: speed vs accuracy, scaling, stability")
    b.add_argument("--suite", default="quick", help="quick (under 10 minutes) or full (hours, resumable)")
    b.add_argument("--out", required=True, help="output folder (a rerun resumes from the runs found there)")
    b.add_argument("--only", default=None, help="comma-separated experiments: accuracy, scaling, stability")
    b.set_defaults(func=_cmd_bench)

    sw = sub.add_parser("sweep", help="run (or resume) a grid of runs described in a TOML file")
    sw.add_argument("config", help="sweep file (TOML: [sweep], [fixed], [grid]; see examples/sweeps/)")
    sw.add_argument("--out", required=True, help="output folder (a rerun skips the runs finished there)")
    sw.add_argument("--workers", type=int, default=None,
                    help="processes (default: cores / threads); 1 runs in this process")
    sw.add_argument("--threads", type=int, default=None, help="torch threads per run (default the config's, 1)")
    sw.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="run on a Ray cluster: its address, or 'local' to start one here (pip install 'pointstyle[ray]')")
    sw.add_argument("--only", action="append", default=None, metavar="KEY=LABEL[,LABEL]",
                    help="run only the runs with these labels (repeatable; e.g. --only network=local)")
    sw.add_argument("--limit", type=int, default=None, help="run at most this many of the selected runs")
    sw.add_argument("--retry-failed", dest="retry_failed", action="store_true", help="rerun runs recorded as failed")
    sw.add_argument("--up", default=None, metavar="AXIS",
                    help="which way is up in the run renders: x, y, z (optionally signed) or X,Y,Z (default: "
                         "the config's [sweep] up, else +y for a .glb / .gltf / .obj content, else +z)")
    sw.add_argument("--quiet", action="store_true", help="no line per run")
    sw.set_defaults(func=_cmd_sweep)

    n = sub.add_parser("networks", help="train or evaluate the feature networks")
    nsub = n.add_subparsers(dest="networks_command", required=True)
    nt = nsub.add_parser("train", help="train a network on procedural data; writes NAME.pt + NAME.json")
    nt.add_argument("name", help="local or pointnet-mw")
    nt.add_argument("--minutes", type=float, default=10.0, help="wall-clock budget (default 10)")
    nt.add_argument("--seed", type=int, default=0, help="seed of the initialisation and the data")
    nt.add_argument("--out", default=None, help="output folder (default: the package's weights folder)")
    nt.add_argument("--max-steps", dest="max_steps", type=int, default=None, help="optimiser steps at most")
    nt.add_argument("--batch", type=int, default=None, help="samples per step")
    nt.add_argument("--points", default=None, help="LO,HI points per sample")
    nt.add_argument("--heldout", type=int, default=None, help="held-out samples")
    nt.add_argument("--pool", type=int, default=None, help="prepared geometries to draw samples from")
    nt.add_argument("--eval-every", dest="eval_every", type=int, default=None, help="score held-out every N steps")
    nt.add_argument("--channels", default=None, help="comma-separated channels per layer (architecture)")
    nt.add_argument("--force", action="store_true", help="overwrite existing weights")
    nt.add_argument("--quiet", action="store_true", help="no progress bar")
    nt.set_defaults(func=_cmd_networks_train)
    ne = nsub.add_parser("eval", help="linear probes of a network's taps on fresh procedural data")
    ne.add_argument("name", help="a registered network")
    ne.add_argument("--random-weights", dest="random_weights", action="store_true",
                    help="score the seeded random initialisation instead of trained weights")
    ne.add_argument("--samples", type=int, default=420, help="fresh samples (default 420)")
    ne.add_argument("--weights-dir", dest="weights_dir", default=None, help="folder of trained weights")
    ne.add_argument("--seed", type=int, default=None, help="seed of the evaluation data")
    ne.add_argument("--points", default=None, help="LO,HI points per sample")
    ne.add_argument("--channels", default=None, help="architecture channels (random weights)")
    ne.add_argument("--json", default=None, help="also write the results to this JSON file")
    ne.add_argument("--force", action="store_true", help="overwrite --json")
    ne.add_argument("--quiet", action="store_true", help="no progress bar")
    ne.set_defaults(func=_cmd_networks_eval)
    from .view import add_parser as _add_view  # pointstyle view: its options and command live in view.py
    _add_view(sub)
    return parser


#: options whose value may be a negative axis, "-y", which argparse would read as an option
AXIS_OPTIONS = ("--up", "--direction")


def _glue_negative_axes(argv: Sequence[str]) -> list[str]:
    """``--up -y`` as ``--up=-y`` (and ``--direction -x``), so a negative axis reads as a value."""
    out: list[str] = []
    for a in argv:
        if out and out[-1] in AXIS_OPTIONS and len(a) == 2 and a[0] == "-" and a[1].lower() in "xyz":
            out[-1] = f"{out[-1]}={a}"
        else:
            out.append(a)
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the command line; returns the exit status (see the module docstring)."""
    from ..errors import PointstyleError

    parser = build_parser()
    args = parser.parse_args(_glue_negative_axes(sys.argv[1:] if argv is None else argv))
    show_traceback = os.environ.get("POINTSTYLE_TRACEBACK", "") not in ("", "0")
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return _fail("interrupted; no output was written for the unfinished step")
    except PointstyleError as exc:
        if show_traceback:
            traceback.print_exc()
        return _fail(str(exc))
    except MemoryError:
        traceback.print_exc()
        print("pointstyle: out of memory (try fewer --points or a smaller style)", file=sys.stderr)
        return 1
    except Exception:
        traceback.print_exc()
        print(f"pointstyle: {BUG_LINE}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
