"""Train a feature network on the library's own procedural data (:mod:`.data`).

Multi-task: small heads on the globally pooled features (mean and max over
the points) of the network's deepest taps predict the texture family, the
texture scale bin and the shape family of a sample; the loss is the sum of
the three cross-entropies, minimised with Adam. A held-out set drawn from
another seed is scored during training and at the end.

Inputs reach the network exactly as :func:`pointstyle.stylize` gives them:
positions centred and scaled to unit bounding-box diagonal
(:func:`pointstyle.ops.geometry.normalise`), neighbourhoods built with the
cloud's own :func:`~pointstyle.ops.geometry.point_spacing`, and
``net(xyz, normals, rgb, nbh)``, so the saved weights mean the same thing
when ``stylize`` loads them (``weights="trained"``).

Training samples come from a pool of prepared geometries (neighbourhoods and
kernel weights depend on positions only and cost far more than a step): each
sample is a pool geometry with a freshly drawn texture, and one pool geometry
is replaced by a new one every ``refresh_every`` steps.

>>> from pointstyle.networks.train import train
>>> result = train("local", minutes=10, seed=0)   # writes networks/weights/local.pt + local.json  # doctest: +SKIP
"""

from __future__ import annotations

import datetime
import hashlib
import io
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..cloud import PointCloud
from ..errors import ConfigError, OutputError, OutputExistsError
from ..ops import geometry
from ..ops.geometry import Neighbourhoods
from . import _REGISTRY, trainable
from . import data as D
from .base import TapNetwork
from .local import LocalNet

__all__ = ["MAX_BYTES", "Prepared", "Heads", "TrainResult", "prepare_input", "features", "pooled", "head_taps",
           "tap_channels", "flops_per_point", "default_weights_dir", "train"]

#: Largest weights file ``train`` writes (bytes).
MAX_BYTES = 5_000_000
#: Offset of the default held-out seed from the training seed.
HELDOUT_OFFSET = 1_000_000


def default_weights_dir() -> Path:
    """The package's ``weights`` folder (where shipped weights live)."""
    return Path(__file__).resolve().parent / "weights"


# ---------------------------------------------------------------------------- inputs
@dataclass
class Prepared:
    """A cloud made ready for a network, as :func:`pointstyle.stylize` would.

    Attributes:
        xyz, normals: ``(N, 3)`` float32 tensors (xyz normalised to unit diagonal).
        rgb: ``(N, 3)`` colours, or ``None`` for a geometry that is textured per step.
        nbh: neighbourhoods (``None`` for networks that need none).
        kernel: cached kernel weights (``None``: computed on each forward).
        raw_xyz: the positions before normalisation (where textures are evaluated).
        unit: the point spacing ``sqrt(area / N)`` in ``raw_xyz`` units, or ``None``.
        labels: the sample's labels.
    """

    xyz: torch.Tensor
    normals: torch.Tensor
    rgb: Optional[torch.Tensor]
    nbh: Optional[Neighbourhoods]
    kernel: Optional[list[torch.Tensor]]
    raw_xyz: np.ndarray
    unit: Optional[float]
    labels: dict[str, int] = field(default_factory=dict)


def prepare_input(net: TapNetwork, cloud: PointCloud, labels: Optional[dict[str, int]] = None, *,
                  unit: Optional[float] = None, cache_kernels: bool = False) -> Prepared:
    """Normalise a cloud and build what ``net`` needs, the way ``stylize`` does.

    Args:
        net: the network.
        cloud: the cloud (any dtype; used as float32).
        labels: its labels (kept on the result).
        unit: the texture length unit (see :func:`.data.make_shape`).
        cache_kernels: also compute the kernel weights once (faster steps, more memory).

    Returns:
        A :class:`Prepared`.
    """
    c = cloud.to(dtype=torch.float32)
    xyz, _, _ = geometry.normalise(c.xyz)  # as stylize._normalised
    c = PointCloud(xyz, c.normals, c.rgb)
    nbh = net.prepare(c, spacing=geometry.point_spacing(c.xyz))
    kernel = None
    if cache_kernels and nbh is not None and hasattr(net, "kernel_weights_all"):
        with torch.no_grad():
            kernel = net.kernel_weights_all(c.xyz, nbh)
    return Prepared(c.xyz, c.normals, c.rgb, nbh, kernel, cloud.xyz.detach().double().cpu().numpy(), unit,
                    dict(labels or {}))


def features(net: TapNetwork, item: Prepared, rgb: Optional[torch.Tensor] = None) -> dict[str, torch.Tensor]:
    """The network's taps on a prepared cloud (with ``rgb``, or the item's own colours)."""
    colours = item.rgb if rgb is None else rgb
    if item.kernel is not None:
        return net(item.xyz, item.normals, colours, item.nbh, weights=item.kernel)
    return net(item.xyz, item.normals, colours, item.nbh)


def pooled(feats: dict[str, torch.Tensor], taps: Sequence[str]) -> torch.Tensor:
    """Mean and max over the points of each tap in ``taps``, concatenated: ``(sum 2 C,)``."""
    return torch.cat([torch.cat([feats[t].mean(0), feats[t].amax(0)]) for t in taps])


def tap_channels(net: TapNetwork) -> dict[str, int]:
    """Channels of each tap of a trainable network."""
    per_point = [t for t in net.taps if t != "global"]
    out = dict(zip(per_point, net.channels))
    if "global" in net.taps:
        out["global"] = net.channels[-1]
    return out


def head_taps(net: TapNetwork) -> tuple[str, ...]:
    """The default taps the heads read: the two deepest per-point taps (one if there is one)."""
    per_point = [t for t in net.taps if t != "global"]
    return tuple(per_point[-2:])


class Heads(nn.Module):
    """One small classifier per task on pooled features.

    ``LayerNorm`` of the pooled vector, then per task a linear layer
    (``hidden=0``) or a one-hidden-layer MLP with ReLU.

    Args:
        in_dim: length of the pooled feature vector.
        classes: ``{task: number of classes}``.
        hidden: width of the hidden layer (0: linear heads).
        seed: seed of the initialisation.
    """

    def __init__(self, in_dim: int, classes: dict[str, int], hidden: int = 64, seed: int = 0) -> None:
        super().__init__()
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(seed))
            self.norm = nn.LayerNorm(in_dim)
            self.heads = nn.ModuleDict({
                task: (nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(), nn.Linear(hidden, n)) if hidden
                       else nn.Linear(in_dim, n)) for task, n in classes.items()})

    def forward(self, z: torch.Tensor) -> dict[str, torch.Tensor]:
        """Args:
            z: ``(in_dim,)`` or ``(B, in_dim)`` pooled features.

        Returns:
            ``{task: logits}``, each ``(n,)`` or ``(B, n)``.
        """
        z = self.norm(z)
        return {task: head(z) for task, head in self.heads.items()}


def flops_per_point(net: TapNetwork, items: Sequence[Prepared] = ()) -> dict[str, Any]:
    """Multiply-adds per input point of each tap's layer, and cumulatively.

    For :class:`LocalNet`, a layer costs ``P * C_in * C_out`` (kernel mixing) plus
    ``k * P * C_in`` (spreading the neighbours to the ``P`` kernel points) per
    output point, times the fraction of the cloud's points at its output level,
    measured on ``items`` (else taken as ``4 ** -level``). Other networks report
    their own ``flops_per_point()``.

    Returns:
        ``{"per_tap": {tap: float}, "cumulative": {tap: float}, "level_fraction": {tap: float} or None}``.
    """
    fractions = None
    if isinstance(net, LocalNet):
        levels = net.tap_levels()
        if items and all(it.nbh is not None for it in items):
            frac = {t: float(np.mean([len(it.nbh.levels[lv]) / len(it.xyz) for it in items]))
                    for t, lv in levels.items()}
        else:
            frac = {t: 4.0 ** -lv for t, lv in levels.items()}
        per = {}
        for t, layer in zip(net.taps, net.layers):
            p, cin, cout = layer.n_kernel, layer.in_channels, layer.out_channels
            per[t] = float((p * cin * cout + net.k * p * cin) * frac[t])
        fractions = frac
    else:
        per = {t: float(v) for t, v in net.flops_per_point().items()}
    cum, total = {}, 0.0
    for t, v in per.items():
        total += v
        cum[t] = total
    return {"per_tap": per, "cumulative": cum, "level_fraction": fractions}


# ---------------------------------------------------------------------------- scoring
def _labels_tensor(labels: dict[str, int]) -> dict[str, torch.Tensor]:
    return {t: torch.tensor([int(labels[t])]) for t in D.TASKS}


def _score(net: TapNetwork, heads: Heads, items: Sequence[Prepared], taps: Sequence[str]) -> dict[str, Any]:
    """Accuracy per task and mean summed loss of ``heads`` on prepared, coloured items."""
    correct = {t: 0 for t in D.TASKS}
    loss = 0.0
    with torch.no_grad():
        for it in items:
            logits = heads(pooled(features(net, it), taps))
            y = _labels_tensor(it.labels)
            for t in D.TASKS:
                correct[t] += int(int(logits[t].argmax()) == int(y[t]))
                loss += float(F.cross_entropy(logits[t][None], y[t]))
    n = max(len(items), 1)
    return {"accuracy": {t: correct[t] / n for t in D.TASKS}, "loss": loss / n}


# ---------------------------------------------------------------------------- saving
def _atomic_write(path: Path, blob: bytes) -> None:
    from ..ops.files import write_with

    write_with(lambda tmp: tmp.write_bytes(blob), path, force=True)  # the caller checked force already


def _state_bytes(module: nn.Module) -> bytes:
    buf = io.BytesIO()
    torch.save({k: v.detach().cpu().clone().contiguous() for k, v in module.state_dict().items()}, buf)
    return buf.getvalue()


@dataclass
class TrainResult:
    """What :func:`train` made.

    Attributes:
        net: the trained network (eval mode).
        heads: the trained heads.
        log: one dict per step (``step``, ``seconds``, ``loss``, ``loss_<task>``;
            ``heldout`` accuracies and ``heldout_loss`` where scored), and a last
            one with ``final: True``.
        card: the card written beside the weights.
        weights_path, heads_path, card_path, log_path: the files written.
    """

    net: TapNetwork
    heads: Heads
    log: list[dict[str, Any]]
    card: dict[str, Any]
    weights_path: Path
    heads_path: Path
    card_path: Path
    log_path: Path


def train(
    name: str,
    *,
    minutes: float = 10.0,
    seed: int = 0,
    out_dir: Union[str, os.PathLike, None] = None,
    progress: bool = True,
    max_steps: Optional[int] = None,
    batch: int = 8,
    lr: float = 1e-3,
    points_range: Sequence[int] = (1024, 4096),
    jitter: float = 0.1,
    heldout: int = 128,
    heldout_seed: Optional[int] = None,
    pool: int = 64,
    refresh_every: int = 2,
    recolour: bool = True,
    eval_every: int = 100,
    head_hidden: int = 64,
    heads_on: Optional[Sequence[str]] = None,
    force: bool = False,
    **arch: Any,
) -> TrainResult:
    """Train a registered network multi-task on procedural data and save it.

    Args:
        name: ``"local"`` or ``"pointnet-mw"`` (see :func:`pointstyle.networks.trainable`).
        minutes: wall-clock budget, setup (pool and held-out set) included; at
            least one step is taken. The final held-out scoring comes after it.
        seed: seed of the network's initialisation, the heads and the training data.
        out_dir: where ``<name>.pt``, ``<name>.heads.pt``, ``<name>.json`` (the card)
            and ``<name>.log.jsonl`` go (created if absent); default the package's
            ``weights`` folder, where ``networks.load(name, weights="trained")`` looks.
        progress: show a tqdm progress bar.
        max_steps: stop after this many optimiser steps (``None``: only the budget).
        batch: samples per step (gradients accumulated one cloud at a time).
        lr: Adam learning rate.
        points_range: ``(lo, hi)`` points per sample.
        jitter: largest point jitter, in point spacings.
        heldout: samples of the held-out set.
        heldout_seed: its seed; default ``seed + 1_000_000``.
        pool: prepared geometries training samples are drawn from.
        refresh_every: replace one pool geometry every this many steps (0: never).
        recolour: draw a fresh texture for every training sample (``False``: each
            pool entry keeps the texture it was made with: a fixed training set).
        eval_every: score the held-out set every this many steps (0: only at the end).
        head_hidden: hidden width of the heads (0: linear heads).
        heads_on: taps the heads read; default :func:`head_taps`.
        force: overwrite existing outputs.
        **arch: architecture arguments of the network (e.g. ``channels=(16, 32)``).

    Returns:
        A :class:`TrainResult`.

    Raises:
        ConfigError: a network without weights, bad settings, or weights larger
            than :data:`MAX_BYTES`.
        OutputExistsError: outputs exist and ``force`` is false (a ``FileExistsError``).
    """
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    if name not in trainable():
        raise ConfigError(f"network must be one of {trainable()} to train, got {name!r}")
    if not (minutes > 0 and math.isfinite(minutes)):
        raise ConfigError(f"minutes must be a positive number, got {minutes}")
    for label, v, least in (("batch", batch, 1), ("heldout", heldout, 1), ("pool", pool, 1),
                            ("refresh_every", refresh_every, 0), ("eval_every", eval_every, 0),
                            ("head_hidden", head_hidden, 0)):
        if isinstance(v, bool) or not isinstance(v, int) or v < least:
            raise ConfigError(f"{label} must be an integer >= {least}, got {v!r}")
    if max_steps is not None and (not isinstance(max_steps, int) or max_steps < 1):
        raise ConfigError(f"max_steps must be a positive integer or None, got {max_steps!r}")
    if not (lr > 0 and math.isfinite(lr)):
        raise ConfigError(f"lr must be a positive number, got {lr}")
    heldout_seed = seed + HELDOUT_OFFSET if heldout_seed is None else int(heldout_seed)
    if heldout_seed == seed:
        raise ConfigError("heldout_seed must differ from seed")

    net = _REGISTRY[name](seed=seed, **arch)
    n_params = sum(p.numel() for p in net.parameters())
    if 4 * n_params > MAX_BYTES:
        raise ConfigError(f"{name} with {arch} has {n_params} parameters ({4 * n_params / 1e6:.1f} MB as float32), "
                         f"more than the {MAX_BYTES / 1e6:.0f} MB a weights file may take")
    taps = tuple(heads_on) if heads_on else head_taps(net)
    channels = tap_channels(net)
    for t in taps:
        if t not in channels:
            raise ConfigError(f"heads_on: {t!r} is not a tap of {name!r}; taps are {list(net.taps)}")
    classes = D.n_classes()
    heads = Heads(sum(2 * channels[t] for t in taps), classes, head_hidden, seed)

    out = default_weights_dir() if out_dir is None else Path(out_dir)
    paths = {"weights": out / f"{name}.pt", "heads": out / f"{name}.heads.pt", "card": out / f"{name}.json",
             "log": out / f"{name}.log.jsonl"}
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    for p in paths.values():
        if p.exists() and not force:
            raise OutputExistsError(f"{p}: exists already (pass force=True / --force to overwrite)")
    out.mkdir(parents=True, exist_ok=True)

    deadline = t0 + 60.0 * minutes
    net.train()
    heads.train()
    # ------------------------------------------------------------------ data
    held = [prepare_input(net, c, lab) for c, lab in
            D.make_dataset(heldout, heldout_seed, points_range, jitter=jitter)]
    made = 0

    def new_entry() -> Prepared:
        nonlocal made
        g = np.random.default_rng([int(seed), 1, made])
        made += 1
        cloud, labels, unit = D.make_shape(g, points_range, jitter=jitter)
        if not recolour:
            rgb, tex = D.make_texture(g, cloud.xyz, unit)
            cloud, labels = cloud.with_rgb(torch.from_numpy(rgb).float()), {**labels, **tex}
        return prepare_input(net, cloud, labels, unit=unit, cache_kernels=True)

    entries = [new_entry() for _ in range(pool)]
    rng = np.random.default_rng([int(seed), 2])
    setup_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ loop
    opt = torch.optim.Adam(list(net.parameters()) + list(heads.parameters()), lr=lr)
    log: list[dict[str, Any]] = []
    step = 0
    stop = "minutes"
    bar = tqdm(total=max_steps, disable=not progress, unit="step", desc=f"train {name}")
    with open(paths["log"], "w") as log_file:
        def emit(record: dict[str, Any]) -> None:
            log.append(record)
            log_file.write(json.dumps(record) + "\n")
            log_file.flush()

        while True:
            if max_steps is not None and step >= max_steps:
                stop = "max_steps"
                break
            if step >= 1 and time.perf_counter() >= deadline:
                break
            opt.zero_grad()
            task_loss = {t: 0.0 for t in D.TASKS}
            for _ in range(batch):
                item = entries[int(rng.integers(len(entries)))]
                if recolour:
                    rgb_np, tex = D.make_texture(rng, item.raw_xyz, item.unit)
                    rgb, labels = torch.from_numpy(rgb_np).float(), {**item.labels, **tex}
                else:
                    rgb, labels = item.rgb, item.labels
                logits = heads(pooled(features(net, item, rgb), taps))
                y = _labels_tensor(labels)
                per = {t: F.cross_entropy(logits[t][None], y[t]) for t in D.TASKS}
                (sum(per.values()) / batch).backward()
                for t in D.TASKS:
                    task_loss[t] += float(per[t].detach()) / batch
            opt.step()
            step += 1
            record: dict[str, Any] = {"step": step, "seconds": round(time.perf_counter() - t0, 3),
                                      "loss": sum(task_loss.values()),
                                      **{f"loss_{t}": v for t, v in task_loss.items()}}
            if refresh_every and step % refresh_every == 0:
                entries[(step // refresh_every - 1) % len(entries)] = new_entry()
            if eval_every and step % eval_every == 0:
                net.eval()
                s = _score(net, heads, held, taps)
                net.train()
                record["heldout"], record["heldout_loss"] = s["accuracy"], s["loss"]
            emit(record)
            bar.update(1)
            post = {"loss": f"{record['loss']:.3f}"}
            if "heldout" in record:
                post["acc"] = "/".join(f"{v:.2f}" for v in record["heldout"].values())
            bar.set_postfix(post)
        train_s = time.perf_counter() - t0
        net.eval()
        heads.eval()
        final = _score(net, heads, held, taps)
        emit({"step": step, "seconds": round(time.perf_counter() - t0, 3), "final": True,
              "heldout": final["accuracy"], "heldout_loss": final["loss"]})
    bar.close()
    for p in list(net.parameters()) + list(heads.parameters()):
        p.requires_grad_(False)

    # ------------------------------------------------------------------ save
    blob, head_blob = _state_bytes(net), _state_bytes(heads)
    if len(blob) > MAX_BYTES:  # pragma: no cover - guarded by the parameter count above
        raise ConfigError(f"{paths['weights']}: {len(blob)} bytes, more than {MAX_BYTES}")
    from .._version import __version__

    majority = {t: float(np.bincount([it.labels[t] for it in held], minlength=n).max() / len(held))
                for t, n in classes.items()}
    kwargs = {k: v for k, v in net.config.items() if k != "seed"}
    card = {
        "name": name,
        "architecture": {"name": name, "class": type(net).__name__, "kwargs": kwargs},
        "init_seed": int(seed),
        "parameters": int(n_params),
        "taps": list(net.taps),
        "flops_per_point": flops_per_point(net, held),
        "head": {"taps": list(taps), "pool": "mean+max", "norm": "layernorm", "hidden": head_hidden,
                 "tasks": classes, "in_dim": int(heads.norm.normalized_shape[0])},
        "data": {**D.recipe(points_range, jitter), "train_seed": int(seed), "heldout_seed": heldout_seed,
                 "heldout_samples": heldout, "pool": pool, "refresh_every": refresh_every, "recolour": recolour,
                 "geometries_made": made},
        "training": {"optimizer": "adam", "lr": lr, "batch": batch, "loss": "sum of cross-entropies",
                     "minutes_budget": minutes, "minutes": round(train_s / 60, 3),
                     "setup_minutes": round(setup_s / 60, 3), "steps": step, "samples_seen": step * batch,
                     "stop_reason": stop, "final_train_loss": log[-2]["loss"] if len(log) > 1 else None},
        "heldout_accuracy": final["accuracy"],
        "heldout_loss": final["loss"],
        "chance": {"uniform": {t: 1.0 / n for t, n in classes.items()}, "majority": majority},
        "file": paths["weights"].name,
        "bytes": len(blob),
        "sha256": hashlib.sha256(blob).hexdigest(),
        "heads_file": paths["heads"].name,
        "heads_sha256": hashlib.sha256(head_blob).hexdigest(),
        "torch": torch.__version__,
        "pointstyle": __version__,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    _atomic_write(paths["weights"], blob)
    _atomic_write(paths["heads"], head_blob)
    _atomic_write(paths["card"], (json.dumps(card, indent=2) + "\n").encode())
    return TrainResult(net, heads, log, card, paths["weights"], paths["heads"], paths["card"], paths["log"])
