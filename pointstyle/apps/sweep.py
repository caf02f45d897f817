"""Sweeps: a grid of runs described in a TOML file, resumable, on a local process pool or a Ray cluster.

    pointstyle sweep examples/sweeps/smoke.toml --out DIR [--workers N] [--ray ADDRESS|local]
    pointstyle.apps.sweep.run_sweep("smoke.toml", "DIR", workers=2)

The TOML file (every table but ``[grid]`` optional)::

    [sweep]
    name = "smoke"                 # title of the contact sheet and heat map
    rows = "layers"                # grid key(s) laid out as the sheet's / heat map's rows ...
    cols = "style_loss"            # ... and columns; other varying keys give one panel each
    metric = "texture_ratio"       # runs.csv column of the heat map
    threads = 1                    # torch threads per run (see "Same table" below)
    score = true                   # metrics (pointstyle.evaluate_result) for each run
    render_size = 160              # pixels per view of each run's render
    up = "+z"                      # which way is up in the renders (default: +y for a glTF/OBJ content, else +z)

    [fixed]                        # settings of every run
    pair = "blob-stripes"          # a pointstyle.data.pairs name, or {name=, content=PATH, style=PATH}
    points = 1500
    steps = 20

    [grid]                         # every key a list: the runs are the product of the lists
    style_loss = ["swd", "chamfer"]
    layers = ["conv1", "conv3"]    # a string is one tap, a list a set of taps, "default" the network's own
    style_weight = ["2^-4", "2^8"] # a float setting may be written as a power "B^E"

``[[grid]]`` (an array of tables) gives the union of several products (e.g. the
``local`` network with its ``conv`` taps and ``patch`` with its ``patch`` taps).
The run keys are ``pair``, ``points`` (content points), ``method`` (a name of
:func:`pointstyle.methods.available`, default ``"pointstyle"``), and then the
method's settings: :class:`~pointstyle.StyleConfig` fields for pointstyle
(``network``, ``weights``, ``layers``, ``layer_weights``, ``style_loss``,
``style_weight``, ``offsets``, ``seed``, ``steps``, ...), the baseline's own
keywords otherwise (``mazeika``: ``layer``, ``loss``, ``init = "noise"``, ...).
``seed`` also draws the content's surface sample. An unknown key, a malformed
file or a bad ``[sweep]`` value is a :class:`~pointstyle.errors.ConfigError`
naming the key, raised before anything is written; a bad *setting value* (a
tap the network does not have, ``steps = 0``) fails that run only.

Outputs in ``DIR``:

- ``runs/<key>.ply``, ``runs/<key>.png`` (two views chosen from the object,
  :func:`pointstyle.render.auto_views`; ``render_size`` and ``up`` are not part
  of the key, so a resumed sweep keeps its finished renders), ``runs/<key>.json`` (the
  settings, the resolved config, seed, metrics, losses, seconds, peak memory,
  machine; or the error's type, message and traceback). ``<key>`` is a hash of
  the run's settings; the JSON is written last, so a run is finished exactly
  when its JSON exists.
- ``runs.csv``: one row per run of the plan that has a record, sorted by key.
- ``sheet.png``: the renders as a labelled grid (rows x columns, one panel per
  value of the other varying keys).
- ``heatmap.png``: the chosen metric over the same grid.
- ``sweep.json``: the parsed config, the plan and the machine.

Resumable: a run whose JSON exists is skipped (a recorded failure too, unless
``retry_failed``). A failed run (any exception) is recorded with its error and
the sweep goes on. Only the driver writes files, each atomically (temporary
file, then rename), after its run has ended, so Ctrl-C (or a killed worker)
never leaves a half-written run; an interrupted run is not recorded.

Same table from any executor: in-process, pool and Ray give bit-identical
``runs.csv`` rows apart from :data:`TIMING_COLUMNS`. pointstyle's own method
gives the same bytes at any thread count (``StyleConfig.deterministic``); each
run still sets ``torch.set_num_threads(threads)`` (``threads`` from the config,
default 1), so that the runs share the cores as planned and the baselines, whose
reductions are not all thread-count free, are compared at one setting.
``workers`` defaults to the cores divided by ``threads``, so the cores are not
oversubscribed.

The pieces a sweep shares with the bench (scoring, classifying, records, peak
memory, the machine, CSV and charts) are :mod:`pointstyle.apps.runs`; the named
pairs are :mod:`pointstyle.data.pairs`.
"""

from __future__ import annotations

import hashlib
import io
import itertools
import json
import math
import os
import platform
import re
import socket
import sys
import tempfile
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence, Union

from ..errors import ConfigError, MissingDependencyError
from .runs import (classify, machine_info, peak_rss_gib, pyplot, read_record, reset_peak_memory, save_figure,
                   score, write_csv)

__all__ = ["load_config", "plan", "run_sweep", "execute_run", "report", "SweepConfig", "Run", "TIMING_COLUMNS",
           "RUN_KEYS", "SWEEP_KEYS"]

#: keys of ``[sweep]``
SWEEP_KEYS = ("name", "rows", "cols", "metric", "threads", "score", "render_size", "up", "retry_failed",
              "description")
#: run keys that are not settings of the method
RUN_KEYS = ("pair", "points", "method")
#: runs.csv columns that depend on the machine, the worker or the moment, not on the settings
TIMING_COLUMNS = ("seconds", "setup_seconds", "optimise_seconds", "step_seconds", "peak_rss_gib", "worker")
#: result columns of runs.csv (after the settings)
#: the figures of a run's record (:func:`pointstyle.apps.runs.score`, content normals not re-estimated)
SCORE_COLUMNS = ("palette_ratio", "pattern", "texture", "texture_ratio", "luminance_corr", "chamfer_rel",
                 "hausdorff_rel")
RESULT_COLUMNS = ("status", "stop_reason", "steps_run", "final_loss", "palette_ratio", "pattern", "texture",
                  "texture_ratio", "luminance_corr", "chamfer_rel", "hausdorff_rel", "error_type", "error")
_FLOAT_FIELDS = ("style_weight", "content_weight", "palette_weight", "smooth_weight", "offset_smooth_weight", "lr",
                 "style_scale", "offset_limit", "tol")
_POWER = re.compile(r"^\s*(-?\d+(?:\.\d+)?)\s*(?:\^|\*\*)\s*(-?\d+(?:\.\d+)?)\s*$")

PathLike = Union[str, "os.PathLike[str]"]


# ----------------------------------------------------------------------------- config
@dataclass
class SweepConfig:
    """A parsed sweep file (see the module docstring)."""

    name: str
    grids: list[dict[str, list]]
    fixed: dict[str, Any]
    rows: tuple[str, ...] = ()
    cols: tuple[str, ...] = ()
    metric: str = "texture_ratio"
    threads: int = 1
    score: bool = True
    render_size: int = 160
    up: Any = None
    """Which way is up in the renders (:func:`pointstyle.render.parse_up`); ``None``: each run's content file's
    convention (:func:`pointstyle.render.up_for_file`: +y for glTF / OBJ), +z for a named pair."""
    retry_failed: bool = False
    description: str = ""
    base: Path = field(default_factory=Path.cwd)
    """Folder that relative paths (pair files, weights_dir) are read from: the TOML file's."""
    raw: dict = field(default_factory=dict)


def _up_value(v: Any, what: str) -> Any:
    """A render's up as the config keeps it (JSON-friendly: the string, or a list of three floats), checked."""
    from ..render import parse_up

    if v is None:
        return None
    parse_up(v, what)  # a ConfigError naming it
    return v if isinstance(v, str) else [float(x) for x in v]


def _method_keys(method: str) -> Optional[set[str]]:
    """The settings a method takes (``None``: pointstyle's StyleConfig fields)."""
    import dataclasses

    from .. import methods
    from ..config import StyleConfig

    m = methods.get(method)
    if m.settings is None:
        return {f.name for f in dataclasses.fields(StyleConfig)} - {"progress"}
    return set(m.settings) - {"progress"}


def _axis_names(v: Any, where: str) -> tuple[str, ...]:
    if v is None:
        return ()
    if isinstance(v, str):
        return (v,)
    if isinstance(v, list) and all(isinstance(x, str) for x in v):
        return tuple(v)
    raise ConfigError(f"{where} must be a grid key or a list of grid keys, got {v!r}")


def load_config(config: Union[PathLike, Mapping[str, Any]]) -> SweepConfig:
    """Parse and check a sweep file (a path to TOML, or the same as a dict).

    Raises:
        ConfigError: malformed TOML, an unknown table or key, a bad ``[sweep]``
            value, a grid entry that is not a non-empty list (the message names
            the key).
        InputFileNotFoundError: the file does not exist.
    """
    import tomllib

    from ..errors import InputFileNotFoundError

    if isinstance(config, Mapping):
        raw = dict(config)
        base = Path.cwd()
        where = "sweep config"
    else:
        p = Path(config)
        if not p.is_file():
            raise InputFileNotFoundError(f"sweep config {p}: no such file")
        try:
            raw = tomllib.loads(p.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"sweep config {p}: not valid TOML: {exc}") from None
        except UnicodeDecodeError as exc:
            raise ConfigError(f"sweep config {p}: not a text file ({exc})") from None
        base = p.resolve().parent
        where = str(p)
    unknown = sorted(set(raw) - {"sweep", "fixed", "grid"})
    if unknown:
        raise ConfigError(f"{where}: unknown table(s) {unknown}; expected [sweep], [fixed] and [grid] / [[grid]]")
    head = raw.get("sweep", {})
    fixed = raw.get("fixed", {})
    for name, t in (("[sweep]", head), ("[fixed]", fixed)):
        if not isinstance(t, dict):
            raise ConfigError(f"{where}: {name} must be a table")
    bad = sorted(set(head) - set(SWEEP_KEYS))
    if bad:
        raise ConfigError(f"{where}: unknown key(s) {bad} in [sweep]; known: {', '.join(SWEEP_KEYS)}")
    grid = raw.get("grid")
    if grid is None:
        grids: list[dict] = [{}]
    elif isinstance(grid, dict):
        grids = [grid]
    elif isinstance(grid, list) and grid and all(isinstance(g, dict) for g in grid):
        grids = list(grid)
    else:
        raise ConfigError(f"{where}: grid must be a table [grid] or an array of tables [[grid]]")
    for i, g in enumerate(grids):
        for k, v in g.items():
            if not isinstance(v, list) or not v:
                raise ConfigError(f"{where}: grid key {k!r} must be a non-empty list of values, got {v!r}")
            if k in fixed:
                raise ConfigError(f"{where}: key {k!r} is both in [fixed] and in [grid]")

    def get(name: str, kind: type, default: Any, check: Callable[[Any], bool] = lambda v: True,
            want: str = "") -> Any:
        v = head.get(name, default)
        if not isinstance(v, kind) or isinstance(v, bool) and kind is not bool or not check(v):
            raise ConfigError(f"{where}: [sweep] {name} must be {want or kind.__name__}, got {v!r}")
        return v

    cfg = SweepConfig(
        name=get("name", str, Path(where).stem if not isinstance(config, Mapping) else "sweep"),
        grids=grids, fixed=dict(fixed),
        rows=_axis_names(head.get("rows"), f"{where}: [sweep] rows"),
        cols=_axis_names(head.get("cols"), f"{where}: [sweep] cols"),
        metric=get("metric", str, "texture_ratio"),
        threads=get("threads", int, 1, lambda v: v >= 1, "an integer >= 1"),
        score=get("score", bool, True),
        render_size=get("render_size", int, 160, lambda v: 16 <= v <= 2048, "an integer in 16..2048"),
        up=_up_value(head.get("up"), f"{where}: [sweep] up"),
        retry_failed=get("retry_failed", bool, False),
        description=get("description", str, ""),
        base=base, raw=raw)
    # every key a setting of its method (checked per grid, since method may vary)
    grid_keys = set().union(*(g.keys() for g in grids))
    for axis in cfg.rows + cfg.cols:
        if axis not in grid_keys:
            raise ConfigError(f"{where}: [sweep] rows/cols name {axis!r}, which is not a [grid] key "
                              f"({sorted(grid_keys) or 'none'})")
    if set(cfg.rows) & set(cfg.cols):
        raise ConfigError(f"{where}: [sweep] rows and cols share {sorted(set(cfg.rows) & set(cfg.cols))}")
    for g in grids:
        method_values = g.get("method", [fixed.get("method", "pointstyle")])
        for method in method_values:
            if not isinstance(method, str):
                raise ConfigError(f"{where}: method must be a method name, got {method!r}")
            known = _method_keys(method)  # ConfigError for an unknown method
            keys = (set(fixed) | set(g)) - set(RUN_KEYS)
            bad = sorted(keys - known)
            if bad:
                hint = "StyleConfig fields" if method == "pointstyle" else f"{method}'s settings"
                raise ConfigError(f"{where}: unknown key(s) {bad} for method {method!r}; run keys are "
                                  f"{', '.join(RUN_KEYS)}, the others must be {hint}: {', '.join(sorted(known))}")
    for g in grids:
        for pair in g.get("pair", [fixed.get("pair", "blob-stripes")]):
            _pair_spec(pair, base, where)
    return cfg


def _pair_spec(pair: Any, base: Path, where: str = "sweep config") -> dict[str, Any]:
    """``{"name": ...}`` for a bench pair, ``{"name", "content", "style"}`` (absolute paths) for files."""
    from ..data.pairs import PAIR_NAMES

    if isinstance(pair, str):
        if pair not in PAIR_NAMES:
            raise ConfigError(f"{where}: pair {pair!r} is not a pointstyle.data.pairs name ({', '.join(PAIR_NAMES)}); "
                              "give files as {name = ..., content = PATH, style = PATH}")
        return {"name": pair}
    if isinstance(pair, dict):
        bad = sorted(set(pair) - {"name", "content", "style"})
        if bad or "content" not in pair or "style" not in pair:
            raise ConfigError(f"{where}: a pair table needs content and style (paths) and may have a name; "
                              f"got keys {sorted(pair)}")
        spec = {}
        for k in ("content", "style"):
            if not isinstance(pair[k], str):
                raise ConfigError(f"{where}: pair {k} must be a path, got {pair[k]!r}")
            spec[k] = str((base / pair[k]).resolve())
        spec["name"] = str(pair.get("name") or f"{Path(spec['content']).stem}-{Path(spec['style']).stem}")
        return {"name": spec["name"], "content": spec["content"], "style": spec["style"]}
    raise ConfigError(f"{where}: pair must be a bench pair name or a table {{content=, style=}}, got {pair!r}")


# ----------------------------------------------------------------------------- plan
@dataclass
class Run:
    """One run of a sweep: its settings (JSON-ready), their labels and its key."""

    key: str
    settings: dict[str, Any]
    """``method``, ``pair`` (spec), ``points``, ``threads`` and the method's settings."""
    labels: dict[str, str]
    """Label of each grid key's value (``layers`` ``["conv1", "conv2"]`` -> ``"conv1+conv2"``)."""
    config: Optional[dict[str, Any]] = None
    """The resolved StyleConfig (pointstyle runs)."""
    plan_error: Optional[tuple[str, str]] = None
    """``(type, message)`` when the settings cannot make a config (the run fails without running)."""
    score: bool = True
    render_size: int = 160
    up: Any = None

    @property
    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.labels.items()) or self.key


def _value(key: str, v: Any) -> Any:
    """A grid / fixed value as the run takes it ("2^k" strings -> floats, one tap -> a list)."""
    if key in _FLOAT_FIELDS and isinstance(v, str):
        m = _POWER.match(v)
        if not m:
            raise ConfigError(f"{key}: {v!r} is neither a number nor a power written 'B^E' (e.g. '2^-4')")
        return float(m.group(1)) ** float(m.group(2))
    if key == "layers" and isinstance(v, str):
        return None if v == "default" else [v]
    return v


def _label(key: str, v: Any) -> str:
    if key == "pair":
        return v if isinstance(v, str) else str(v.get("name") or Path(str(v.get("content"))).stem)
    if isinstance(v, list):
        return "+".join(_label(key, x) for x in v)
    if isinstance(v, dict):
        return ",".join(f"{k}:{_label(key, x)}" for k, x in v.items())
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def plan(cfg: SweepConfig) -> list[Run]:
    """Every run of the sweep, in grid order (duplicates, e.g. from overlapping [[grid]] tables, once)."""
    from ..config import StyleConfig

    runs: list[Run] = []
    seen: set[str] = set()
    for g in cfg.grids:
        keys = list(g)
        for combo in itertools.product(*(g[k] for k in keys)):
            given = dict(cfg.fixed)
            given.update(zip(keys, combo))
            labels = {k: _label(k, v) for k, v in zip(keys, combo)}
            method = given.pop("method", "pointstyle")
            pair = _pair_spec(given.pop("pair", "blob-stripes"), cfg.base)
            points = given.pop("points", 4000)
            settings: dict[str, Any] = {}
            plan_error = None
            try:
                settings = {k: _value(k, v) for k, v in given.items()}
            except ConfigError as exc:
                plan_error = (type(exc).__name__, str(exc))
                settings = dict(given)
            if isinstance(settings.get("weights_dir"), str):
                settings["weights_dir"] = str((cfg.base / settings["weights_dir"]).resolve())
            if not isinstance(points, int) or isinstance(points, bool) or points < 16:
                plan_error = plan_error or ("ConfigError", f"points must be an integer >= 16, got {points!r}")
            resolved = None
            if method == "pointstyle" and plan_error is None:
                try:
                    resolved = StyleConfig(**settings, progress=False).to_dict()
                except Exception as exc:  # a bad value: that run fails, the others go on
                    plan_error = (type(exc).__name__, str(exc))
            spec = {"method": method, "pair": pair, "points": points, "threads": cfg.threads,
                    "settings": resolved if resolved is not None else settings}
            key = hashlib.sha256(_canonical(spec).encode()).hexdigest()[:16]
            if key in seen:
                continue
            seen.add(key)
            runs.append(Run(key, {"method": method, "pair": pair, "points": points, "threads": cfg.threads,
                                  **settings}, labels, resolved, plan_error, cfg.score, cfg.render_size, cfg.up))
    return runs


def select(runs: Sequence[Run], only: Optional[Mapping[str, Sequence[str]]] = None,
           limit: Optional[int] = None) -> list[Run]:
    """The runs whose labels match ``only`` (``{key: [labels]}``, any label of a key), at most ``limit``."""
    out = list(runs)
    if only:
        keys = set().union(*(r.labels for r in runs)) if runs else set()
        bad = sorted(set(only) - keys)
        if bad:
            raise ConfigError(f"--only names {bad}, which are not grid keys ({sorted(keys)})")
        out = [r for r in out if all(r.labels.get(k) in set(map(str, vs)) for k, vs in only.items())]
    if limit is not None:
        if limit < 1:
            raise ConfigError(f"--limit must be >= 1, got {limit}")
        out = out[:limit]
    return out


# ----------------------------------------------------------------------------- one run (any process)
def _png_bytes(image) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return buf.getvalue()


def execute_run(task: dict[str, Any]) -> dict[str, Any]:
    """Run one task (``Run`` fields as a dict) in this process; writes nothing.

    Returns ``{"record": {...}, "ply": bytes or None, "png": bytes or None}``:
    the driver writes them. Any exception of the run is caught and recorded
    (``status = "error"``, ``error_type``, ``error``, ``traceback``); Ctrl-C
    (also when the optimiser stopped with ``"interrupted"``) raises
    :class:`KeyboardInterrupt`, so an interrupted run is never recorded.
    """
    import torch

    from .._version import __version__

    s = dict(task["settings"])
    threads = int(s.pop("threads", 1))
    old_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    scoped = reset_peak_memory()
    t0 = time.perf_counter()
    record: dict[str, Any] = {"key": task["key"], "label": Run(**{k: task[k] for k in ("key", "settings", "labels")}
                                                               ).label,
                              "labels": task["labels"], "settings": task["settings"], "config": task.get("config"),
                              "worker": f"{socket.gethostname()}:{os.getpid()}", "threads": threads,
                              "pointstyle": __version__, "torch": torch.__version__,
                              "python": platform.python_version()}
    try:
        if task.get("plan_error"):
            etype, msg = task["plan_error"]
            return {"record": {**record, "status": "error", "error_type": etype, "error": msg, "seconds": 0.0},
                    "ply": None, "png": None}
        try:
            return _execute(task, s, record, t0, scoped)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # a run that breaks is a result, not the end of the sweep
            tb = traceback.format_exc().strip().splitlines()
            return {"record": {**record, "status": "error", "error_type": type(exc).__name__,
                               "error": " ".join(str(exc).split()) or type(exc).__name__,
                               "traceback": "\n".join(tb[-12:]), "seconds": time.perf_counter() - t0,
                               "peak_rss_gib": peak_rss_gib()}, "ply": None, "png": None}
    finally:
        torch.set_num_threads(old_threads)


def _execute(task: dict, s: dict, record: dict, t0: float, scoped: bool) -> dict[str, Any]:
    import numpy as np

    from ..config import StyleConfig
    from ..data.pairs import load_pair
    from ..io import save
    from ..render import render_views, up_for_file
    from ..stylize import stylize

    method = s.pop("method")
    pair = s.pop("pair")
    points = s.pop("points")
    seed = int(s.get("seed", 0))
    content, style = load_pair(pair, points, seed)
    if method == "pointstyle":
        result = stylize(content, style, StyleConfig(**s, progress=False))
    else:
        result = stylize(content, style, method=method, **s, **({"progress": False}
                                                                 if "progress" in _method_settings(method) else {}))
    if result.stop_reason == "interrupted":
        raise KeyboardInterrupt
    seconds_run = time.perf_counter() - t0
    rec = {**record, "status": classify(content, result.cloud, result.history), "stop_reason": result.stop_reason,
           "steps_run": max(result.steps - 1, 0), "final_loss": result.history[-1] if result.history else None,
           "losses": result.losses, "optimise_seconds": result.seconds, "setup_seconds": result.setup_seconds,
           "step_seconds": result.info.get("step_seconds_median"), "history": result.history,
           "info": {k: v for k, v in result.info.items() if isinstance(v, (str, int, float, bool, list, dict))
                    or v is None}}
    if task.get("score", True) and rec["status"] != "nan":
        cfg = result.config if isinstance(result.config, StyleConfig) else None
        figures = score(content, style, result.cloud, cfg, normals=False)
        rec.update({k: figures[k] for k in SCORE_COLUMNS})
    size = int(task.get("render_size", 160))
    up = task.get("up")
    if up is None:
        up = up_for_file(pair["content"]) if "content" in pair else None
    png = _png_bytes(np.concatenate(render_views(result.cloud, up=up, size=size), axis=1))
    with tempfile.TemporaryDirectory(prefix="pointstyle-sweep-") as tmp:
        path = Path(tmp) / "result.ply"
        save(result.cloud, path)
        ply = path.read_bytes()
    rec["seconds"] = time.perf_counter() - t0
    rec["run_seconds"] = seconds_run
    rec["peak_rss_gib"] = peak_rss_gib()
    rec["peak_rss_scope"] = "run" if scoped else "process"
    return {"record": rec, "ply": ply, "png": png}


def _method_settings(method: str) -> tuple[str, ...]:
    from .. import methods

    return methods.get(method).settings or ()


def _task(run: Run) -> dict[str, Any]:
    return {"key": run.key, "settings": run.settings, "labels": run.labels, "config": run.config,
            "plan_error": run.plan_error, "score": run.score, "render_size": run.render_size, "up": run.up}


# ----------------------------------------------------------------------------- executors
def _init_worker(threads: int, path: list[str]) -> None:
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(threads)
    for p in reversed(path):
        if p not in sys.path:
            sys.path.insert(0, p)
    import torch

    torch.set_num_threads(threads)
    warnings.filterwarnings("ignore", category=UserWarning)


def _pool_results(tasks: list[dict], workers: int, threads: int):
    """Yield each task's result from a spawn process pool (a dead worker is recorded as an error)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    pending = list(tasks)
    while pending:
        ex = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_init_worker, initargs=(threads, list(sys.path)))
        broken = False
        try:
            futures = {ex.submit(execute_run, t): t for t in pending}
            done_keys: set[str] = set()
            for fut in as_completed(futures):
                t = futures[fut]
                try:
                    res = fut.result()
                except BrokenProcessPool:
                    broken = True
                    res = {"record": {"key": t["key"], "labels": t["labels"], "settings": t["settings"],
                                      "config": t.get("config"), "status": "error", "error_type": "WorkerDied",
                                      "error": "the worker process died during this run (killed; out of memory?)",
                                      "seconds": None}, "ply": None, "png": None}
                done_keys.add(t["key"])
                yield res
                if broken:
                    break
            pending = [t for t in pending if t["key"] not in done_keys]
        except BaseException:
            for p in list(getattr(ex, "_processes", {}).values()):  # workers write nothing: stopping them is safe
                p.terminate()
            ex.shutdown(wait=False, cancel_futures=True)
            raise
        finally:
            if broken:
                for p in list(getattr(ex, "_processes", {}).values()):
                    p.terminate()
            ex.shutdown(wait=not broken, cancel_futures=True)


def _ray_results(tasks: list[dict], address: str, workers: int, threads: int):
    """Yield each task's result from Ray tasks (``address="local"`` starts a local cluster)."""
    try:
        import ray
    except ImportError:
        raise MissingDependencyError("--ray needs Ray: pip install 'pointstyle[ray]' (or pip install ray)") from None
    started = False
    if not ray.is_initialized():
        env = {k: os.environ[k] for k in ("PYTHONPATH",) if k in os.environ}
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": "error"}
        if env:
            kw["runtime_env"] = {"env_vars": env}
        if address == "local":
            ray.init(num_cpus=workers * threads, **kw)
        else:
            ray.init(address=address, **kw)
        started = True
    remote = ray.remote(num_cpus=threads, max_retries=0)(_ray_task)
    refs = {remote.remote(t, threads): t for t in tasks}
    try:
        waiting = list(refs)
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            t = refs[ready[0]]
            try:
                res = ray.get(ready[0])
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # the task's worker died, or Ray could not run it
                res = {"record": {"key": t["key"], "labels": t["labels"], "settings": t["settings"],
                                  "config": t.get("config"), "status": "error", "error_type": type(exc).__name__,
                                  "error": " ".join(str(exc).split())[:2000], "seconds": None},
                       "ply": None, "png": None}
            yield res
    except BaseException:
        for r in refs:
            try:
                ray.cancel(r, force=True)
            except Exception:
                pass
        raise
    finally:
        if started:
            ray.shutdown()


def _ray_task(task: dict, threads: int) -> dict:
    _init_worker(threads, [])
    return execute_run(task)


def _local_results(tasks: list[dict]):
    for t in tasks:
        yield execute_run(t)


# ----------------------------------------------------------------------------- the sweep
def _commit(out: Path, res: dict[str, Any]) -> None:
    """Write one run's files, the JSON last; on any failure (Ctrl-C included) remove what was written."""
    from ..ops.files import atomic_write, write_json

    rec = res["record"]
    runs = out / "runs"
    written = []
    try:
        for ext in ("ply", "png"):
            data = res.get(ext)
            target = runs / f"{rec['key']}.{ext}"
            if data is None:
                if target.exists():  # a stale file of an earlier try of this run
                    target.unlink()
                continue
            with atomic_write(target, force=True) as tmp:
                tmp.write_bytes(data)
            written.append(target)
            rec[f"{ext}_file"] = f"runs/{target.name}"
        write_json(rec, runs / f"{rec['key']}.json", force=True)
    except BaseException:
        for p in written:
            p.unlink(missing_ok=True)
        raise


def _read_record(out: Path, key: str) -> Optional[dict[str, Any]]:
    return read_record(out / "runs" / f"{key}.json")


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def run_sweep(config: Union[PathLike, Mapping[str, Any]], out_dir: PathLike, *, workers: Optional[int] = None,
              ray: Optional[str] = None, threads: Optional[int] = None,
              only: Optional[Mapping[str, Sequence[str]]] = None, limit: Optional[int] = None, retry_failed: Optional[bool] = None,
              log: Optional[Callable[[str], None]] = print, up: Any = None) -> dict[str, Any]:
    """Run (or resume) a sweep into ``out_dir``; returns a summary.

    Args:
        config: a TOML file, or the same tables as a dict (see the module docstring).
        out_dir: output folder (created; finished runs found there are skipped).
        workers: processes (or Ray tasks at a time, for ``ray="local"``); default
            the cores divided by ``threads``. ``1`` without ``ray`` runs in this process.
        ray: ``None`` (a local pool), ``"local"`` (start a local Ray cluster) or the
            address of an existing one (``"auto"``, ``"ray://host:10001"``, ``"host:6379"``).
        threads: torch threads per run (default the config's ``[sweep] threads``, 1).
        only: ``{grid key: [labels]}``: run only the matching runs.
        limit: run at most this many of the (selected) runs.
        retry_failed: rerun runs recorded as failed (default the config's, false).
        log: called with one line per run (``None``: quiet).
        up: which way is up in the renders (default the config's ``[sweep] up``; see :class:`SweepConfig`).

    Returns:
        ``{"runs": planned, "selected", "ran", "skipped", "failed", "seconds", "csv", "sheet", "heatmap"}``.

    Raises:
        ConfigError: the config (before anything is written).
        MissingDependencyError: ``ray`` given but Ray is not installed.
        OutputError: ``out_dir`` cannot be made or written.
    """
    from ..ops.files import check_folder

    cfg = load_config(config)
    if threads is not None:
        if not isinstance(threads, int) or isinstance(threads, bool) or threads < 1:
            raise ConfigError(f"threads must be an integer >= 1, got {threads!r}")
        cfg.threads = threads
    if retry_failed is not None:
        cfg.retry_failed = bool(retry_failed)
    if up is not None:
        cfg.up = _up_value(up, "up")
    cores = _cores()
    if workers is None:
        workers = max(1, cores // cfg.threads)
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    if ray is None and workers * cfg.threads > cores:
        warnings.warn(f"{workers} workers x {cfg.threads} thread(s) > {cores} cores: the runs will compete",
                      stacklevel=2)
    if ray is not None:
        import importlib.util

        if not isinstance(ray, str) or not ray:
            raise ConfigError(f"ray must be 'local' or a cluster address, got {ray!r}")
        if importlib.util.find_spec("ray") is None:
            raise MissingDependencyError("--ray needs Ray: pip install 'pointstyle[ray]' (or pip install ray)")
    runs = plan(cfg)
    chosen = select(runs, only, limit)
    out = Path(out_dir)
    check_folder(out, what=f"--out {out}:", create=True)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    _write_meta(out, cfg, runs)
    todo = []
    skipped = 0
    for r in chosen:
        rec = _read_record(out, r.key)
        if rec is not None and (rec.get("status") != "error" or not cfg.retry_failed):
            skipped += 1
            continue
        todo.append(r)
    say = log or (lambda _: None)
    say(f"sweep {cfg.name}: {len(runs)} run(s) planned, {len(chosen)} selected, {skipped} finished already, "
        f"{len(todo)} to run ({'ray ' + ray if ray else 'in this process' if workers == 1 else f'{workers} workers'}"
        f", {cfg.threads} thread(s) each)")
    tasks = [_task(r) for r in todo]
    if not tasks:  # nothing to run: start no executor (a local Ray cluster takes seconds to start)
        results = iter(())
    elif ray is not None:
        results = _ray_results(tasks, ray, workers, cfg.threads)
    elif workers == 1:
        results = _local_results(tasks)
    else:
        results = _pool_results(tasks, min(workers, max(len(tasks), 1)), cfg.threads)
    t0 = time.perf_counter()
    failed = 0
    for i, res in enumerate(results, 1):
        _commit(out, res)
        rec = res["record"]
        failed += rec.get("status") == "error"
        secs = rec.get("seconds")
        say(f"[{i}/{len(todo)} {time.perf_counter() - t0:6.0f}s] {rec['key']} {rec.get('status', '?'):12s} "
            f"{(f'{secs:6.1f}s' if isinstance(secs, (int, float)) else '      ')} {rec.get('label', '')}"
            + (f"  {rec.get('error_type')}: {rec.get('error', '')[:160]}" if rec.get("status") == "error" else ""))
    paths = report(out, cfg, runs)
    return {"runs": len(runs), "selected": len(chosen), "ran": len(todo), "skipped": skipped, "failed": failed,
            "seconds": time.perf_counter() - t0, **{k: str(v) if v else None for k, v in paths.items()}}


def _write_meta(out: Path, cfg: SweepConfig, runs: list[Run]) -> None:
    from ..ops.files import write_json

    write_json({"name": cfg.name, "description": cfg.description, "config": cfg.raw, "threads": cfg.threads,
                "machine": machine_info(),
                "plan": [{"key": r.key, "label": r.label, "settings": r.settings} for r in runs]},
               out / "sweep.json", force=True)


# ----------------------------------------------------------------------------- report
def _cell(v: Any) -> Any:
    if isinstance(v, (list, dict)):
        return _canonical(v)
    return v


def report(out: PathLike, cfg: SweepConfig, runs: Sequence[Run]) -> dict[str, Optional[Path]]:
    """Rewrite ``runs.csv``, ``sheet.png`` and ``heatmap.png`` from the records of ``runs`` found in ``out``."""
    out = Path(out)
    recs = [(r, _read_record(out, r.key)) for r in runs]
    recs = [(r, rec) for r, rec in recs if rec is not None]
    setting_keys: list[str] = []
    for r in runs:
        for k in r.settings:
            if k not in setting_keys and k not in ("method", "pair", "points", "threads"):
                setting_keys.append(k)
    columns = (["key", "label", "method", "pair", "points", "threads"] + setting_keys + list(RESULT_COLUMNS)
               + list(TIMING_COLUMNS))
    rows = []
    for r, rec in sorted(recs, key=lambda x: x[0].key):
        row = {"key": r.key, "label": r.label, "method": r.settings["method"], "pair": r.settings["pair"]["name"],
               "points": r.settings["points"], "threads": r.settings["threads"]}
        row.update({k: _cell(r.settings.get(k)) for k in setting_keys})
        row.update({k: _cell(rec.get(k)) for k in RESULT_COLUMNS + TIMING_COLUMNS})
        rows.append(row)
    csv_path = write_csv(out / "runs.csv", columns, rows)
    if not recs:
        return {"csv": csv_path, "sheet": None, "heatmap": None}
    layout = [p for p in _layout(cfg, runs)  # panels with no record (not selected yet) are left out
              if any(k in {r.key for r, _ in recs} for ks in p["cells"].values() for k in ks)]
    sheet = contact_sheet(out, layout, dict((r.key, rec) for r, rec in recs), cfg, out / "sheet.png")
    heat = heatmap(layout, dict((r.key, rec) for r, rec in recs), cfg, out / "heatmap.png")
    return {"csv": csv_path, "sheet": sheet, "heatmap": heat}


def _layout(cfg: SweepConfig, runs: Sequence[Run]) -> list[dict[str, Any]]:
    """Panels ``{"title", "rows": [labels], "cols": [labels], "cells": {(row, col): [keys]}}``."""
    varying: list[str] = []  # keys with more than one value among the runs that have them
    for r in runs:
        for k in r.labels:
            if k not in varying and len({x.labels[k] for x in runs if k in x.labels}) > 1:
                varying.append(k)
    rows_k = [k for k in cfg.rows if k in varying] or [k for k in varying[:1] if k not in cfg.cols]
    cols_k = [k for k in cfg.cols if k in varying] or [k for k in varying if k not in rows_k][:1]
    facet_k = [k for k in varying if k not in rows_k and k not in cols_k]

    def lab(r: Run, keys: Sequence[str]) -> str:
        return ", ".join(r.labels.get(k, "-") for k in keys) if keys else ""

    panels: dict[str, dict[str, Any]] = {}
    for r in runs:
        title = ", ".join(f"{k}={r.labels.get(k, '-')}" for k in facet_k)
        p = panels.setdefault(title, {"title": title, "rows": [], "cols": [], "cells": {},
                                      "row_keys": rows_k, "col_keys": cols_k})
        rl, cl = lab(r, rows_k), lab(r, cols_k)
        if rl not in p["rows"]:
            p["rows"].append(rl)
        if cl not in p["cols"]:
            p["cols"].append(cl)
        p["cells"].setdefault((rl, cl), []).append(r.key)
    return list(panels.values())


def _metric(rec: dict[str, Any], metric: str) -> float:
    v = rec.get(metric)
    if v is None and isinstance(rec.get("losses"), dict):
        v = rec["losses"].get(metric)
    try:
        v = float(v)
    except (TypeError, ValueError):
        return float("nan")
    return v if math.isfinite(v) else float("nan")


def _fit(d: Any, text: str, width: float) -> str:
    """``text`` cut to ``width`` pixels in ``d``'s font (a caption must not run into the next tile)."""
    while text and d.textlength(text) > width:
        text = text[:-1]
    return text


def contact_sheet(out: Path, layout: list[dict], recs: dict[str, dict], cfg: SweepConfig, path: Path) -> Path:
    """The first view of each run's render in a labelled rows x columns grid, one block per panel."""
    import numpy as np
    from PIL import Image, ImageDraw

    from ..render import save_png

    cs = cfg.render_size
    pad_left, head, cap = 120, 22, 16
    blocks = []
    for p in layout:
        nr, nc = len(p["rows"]), len(p["cols"])
        title_h = 20 if p["title"] else 0
        w, h = pad_left + nc * cs, title_h + head + nr * (cs + cap)
        img = Image.new("RGB", (w, h), (255, 255, 255))
        d = ImageDraw.Draw(img)
        if p["title"]:
            d.text((6, 4), p["title"], fill=(0, 0, 0))
        d.text((6, title_h + 5), f"{'/'.join(p['row_keys'])} \\ {'/'.join(p['col_keys'])}", fill=(90, 90, 90))
        for j, cl in enumerate(p["cols"]):
            d.text((pad_left + j * cs + 4, title_h + 5), cl[:cs // 6], fill=(0, 0, 0))
        for i, rl in enumerate(p["rows"]):
            y = title_h + head + i * (cs + cap)
            d.text((6, y + cs // 2), rl[:20], fill=(0, 0, 0))
            for j, cl in enumerate(p["cols"]):
                x = pad_left + j * cs
                keys = [k for k in p["cells"].get((rl, cl), []) if k in recs]
                if not keys:
                    d.rectangle([x + 2, y + 2, x + cs - 3, y + cs - 3], outline=(220, 220, 220))
                    d.text((x + 8, y + cs // 2), "not run", fill=(170, 170, 170))
                    continue
                rec = recs[keys[0]]
                png = out / "runs" / f"{keys[0]}.png"
                if rec.get("status") == "error":
                    d.rectangle([x + 2, y + 2, x + cs - 3, y + cs - 3], outline=(200, 60, 60))
                    d.text((x + 8, y + cs // 2 - 8), f"failed: {rec.get('error_type', '?')}"[:cs // 6],
                           fill=(200, 40, 40))
                    continue
                if not png.exists():  # a finished run whose render was deleted (the JSON is the resume key)
                    d.rectangle([x + 2, y + 2, x + cs - 3, y + cs - 3], outline=(170, 170, 170))
                    d.text((x + 8, y + cs // 2 - 8), "no render"[:cs // 6], fill=(120, 120, 120))
                    continue
                tile = Image.open(png).convert("RGB")
                tile = tile.crop((0, 0, tile.height, tile.height)).resize((cs, cs))
                img.paste(tile, (x, y))
                v = _metric(rec, cfg.metric)
                status = rec.get("status", "")
                value = f"{v:.3g}" if math.isfinite(v) else ""
                text = f"{cfg.metric} {value}".strip()
                if status not in ("ok", ""):  # the status, and the value without the metric's name if need be
                    text = f"{status} {text}"
                    if d.textlength(text) > cs - 6:
                        text = f"{status} {value}".strip()
                d.text((x + 4, y + cs + 2), _fit(d, text, cs - 6), fill=(0, 0, 0) if status == "ok" else (200, 40, 40))
        blocks.append(np.asarray(img))
    width = max(b.shape[1] for b in blocks)
    caption = Image.new("RGB", (width, 22), (255, 255, 255))
    ImageDraw.Draw(caption).text((6, 5), f"{cfg.name}: first view of each run; under it {cfg.metric}", fill=(0, 0, 0))
    blocks = [np.asarray(caption)] + blocks
    sheet = np.concatenate([np.pad(b, ((0, 4), (0, width - b.shape[1]), (0, 0)), constant_values=255)
                            for b in blocks], axis=0)
    save_png(sheet, path, force=True, what="sheet")
    return path


def heatmap(layout: list[dict], recs: dict[str, dict], cfg: SweepConfig, path: Path) -> Path:
    """The chosen metric (mean over the runs of a cell, e.g. seeds) over each panel's rows x columns."""
    import numpy as np

    plt = pyplot()
    n = len(layout)
    ncols = min(n, 4)
    nrows = math.ceil(n / ncols)
    shapes = [(len(p["rows"]), len(p["cols"])) for p in layout]
    cw = max(2.5, 0.9 * max(c for _, c in shapes) + 1.5)
    rh = max(2.0, 0.45 * max(r for r, _ in shapes) + 1.2)
    fig, axes = plt.subplots(nrows, ncols, figsize=(cw * ncols, rh * nrows + 0.6), squeeze=False)
    all_v = [_metric(recs[k], cfg.metric) for p in layout for ks in p["cells"].values() for k in ks if k in recs]
    finite = [v for v in all_v if math.isfinite(v)]
    vmin, vmax = (min(finite), max(finite)) if finite else (0.0, 1.0)
    im = None
    for ax, p in zip(axes.flat, layout):
        grid = np.full((len(p["rows"]), len(p["cols"])), np.nan)
        for i, rl in enumerate(p["rows"]):
            for j, cl in enumerate(p["cols"]):
                ks = [k for k in p["cells"].get((rl, cl), []) if k in recs]
                vals = [_metric(recs[k], cfg.metric) for k in ks]
                vals = [v for v in vals if math.isfinite(v)]
                if vals:
                    grid[i, j] = float(np.mean(vals))
                    ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=8,
                            color="w" if (grid[i, j] - vmin) < 0.5 * (vmax - vmin) else "k")
                elif ks:
                    ax.text(j, i, "failed" if any(recs[k].get("status") == "error" for k in ks) else "n/a",
                            ha="center", va="center", fontsize=7, color="tab:red")
        im = ax.imshow(grid, cmap="viridis", vmin=vmin, vmax=vmax, aspect="auto")
        ax.set_xticks(range(len(p["cols"])))
        ax.set_xticklabels(p["cols"], rotation=30, ha="right", fontsize=8)
        ax.set_yticks(range(len(p["rows"])))
        ax.set_yticklabels(p["rows"], fontsize=8)
        ax.set_xlabel("/".join(p["col_keys"]), fontsize=8)
        ax.set_ylabel("/".join(p["row_keys"]), fontsize=8)
        if p["title"]:
            ax.set_title(p["title"], fontsize=9)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    if im is not None:
        fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8, label=cfg.metric)
    fig.suptitle(f"{cfg.name}: {cfg.metric}", fontsize=10)
    return save_figure(fig, path, what="heatmap", dpi=110, format="png", bbox_inches="tight")


def parse_only(items: Optional[Sequence[str]]) -> Optional[dict[str, list[str]]]:
    """``["network=local", "layers=conv1,conv2"]`` -> ``{"network": ["local"], "layers": ["conv1", "conv2"]}``."""
    if not items:
        return None
    out: dict[str, list[str]] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--only wants KEY=LABEL[,LABEL...], got {item!r}")
        k, v = item.split("=", 1)
        out.setdefault(k.strip(), []).extend(x.strip() for x in v.split(",") if x.strip())
    return out
