"""Score a network's features on freshly generated procedural data.

Two measures, for any weights (trained, seeded random, or none for ``patch``):

- **linear probes per tap** on the texture family: each tap's features are
  pooled per sample (mean and standard deviation over the points), a
  standardised logistic regression (scikit-learn) is fitted on a train split
  and scored on a test split;
- **head probes** per task (texture family, scale bin, shape family): the same
  kind of logistic regression on the pooled features the training heads read
  (mean and max of the deepest taps). With random weights this is "train
  only the heads" (linear heads, network frozen).

With trained weights the trained heads (``<name>.heads.pt``) are also scored
on all the fresh samples (``heads``): the held-out accuracy of the trained
model on data of a seed it never saw. ``chance`` gives the uniform and the
majority-class accuracy of the test split.

scikit-learn is needed (``pip install scikit-learn``; it is in the ``test`` extra).
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Any, Optional, Sequence, Union

import numpy as np
import torch

from ..errors import ConfigError
from . import card as _card
from . import load, read_weights
from . import data as D
from .train import Heads, features, head_taps, pooled, prepare_input

__all__ = ["EVAL_SEED", "evaluate", "probe_accuracy"]

#: Default seed of the evaluation data (neither a default training nor held-out seed).
EVAL_SEED = 7_000_000


def probe_accuracy(x: np.ndarray, y: np.ndarray, train_idx: np.ndarray, test_idx: np.ndarray) -> float:
    """Test accuracy of a standardised logistic regression fitted on ``train_idx``.

    Its L2 strength is chosen by 3-fold cross-validation on the train split
    (``C`` in 0.001 ... 10): with few samples and hundreds of feature
    dimensions a fixed ``C`` measures overfitting more than the features.

    Args:
        x: ``(n, d)`` features.
        y: ``(n,)`` integer labels.
        train_idx, test_idx: the split.

    Returns:
        Accuracy in ``[0, 1]`` (a train split with one class predicts that class).
    """
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import LogisticRegression, LogisticRegressionCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    y_tr = y[train_idx]
    if len(np.unique(y_tr)) < 2:
        return float(np.mean(y[test_idx] == y_tr[0]))
    counts = np.bincount(y_tr)
    counts = counts[counts > 0]
    folds = min(3, int(counts.max()))
    if 2 <= folds <= counts.min():
        clf = LogisticRegressionCV(Cs=[0.001, 0.01, 0.1, 1.0, 10.0], cv=folds, max_iter=2000)
    else:  # too few samples per class to cross-validate
        clf = LogisticRegression(max_iter=2000)
    model = make_pipeline(StandardScaler(), clf)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("ignore", FutureWarning)  # scikit-learn's notices of changing defaults
        model.fit(x[train_idx], y_tr)
    return float(model.score(x[test_idx], y[test_idx]))


def _split(y: np.ndarray, test_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    from sklearn.model_selection import train_test_split

    idx = np.arange(len(y))
    try:
        tr, te = train_test_split(idx, test_size=test_fraction, random_state=seed % 2**32, stratify=y)
    except ValueError:  # a class too rare to stratify
        tr, te = train_test_split(idx, test_size=test_fraction, random_state=seed % 2**32)
    return np.sort(tr), np.sort(te)


def evaluate(
    name: str,
    weights: str = "trained",
    *,
    seed: int = EVAL_SEED,
    samples: int = 420,
    points_range: Optional[Sequence[int]] = None,
    weights_dir: Union[str, os.PathLike, None] = None,
    test_fraction: float = 0.5,
    network_seed: int = 0,
    progress: bool = False,
    **arch: Any,
) -> dict[str, Any]:
    """Probe a network's features on fresh data.

    Args:
        name: a registered network.
        weights: ``"trained"`` (from ``weights_dir`` or the package) or ``"random"``.
        seed: seed of the evaluation data; must differ from the card's training and
            held-out seeds.
        samples: samples generated (texture families cycled, so all occur).
        points_range: points per sample; default the card's (trained) or ``(1024, 4096)``.
        weights_dir: folder of trained weights (see :func:`pointstyle.networks.load`).
        test_fraction: share of the samples in the test split.
        network_seed: seed of a random initialisation.
        progress: show a tqdm bar over the samples.
        **arch: architecture arguments (random weights; trained ones must match the card).

    Returns:
        ``{"network", "weights", "init", "seed", "samples", "train", "test",
        "probe": {tap: texture accuracy}, "head_probe": {task: accuracy},
        "heads": {task: accuracy} or None, "chance": {"uniform": {task: p},
        "majority": {task: p}}, "seconds", "notes"}``; every accuracy lies in [0, 1].

    Raises:
        ValueError: bad settings, a seed used in training, or missing / corrupt weights.
    """
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    if weights not in ("trained", "random"):
        raise ConfigError(f"weights must be 'trained' or 'random', got {weights!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 4:
        raise ConfigError(f"samples must be an integer >= 4, got {samples!r}")
    if not 0 < test_fraction < 1:
        raise ConfigError(f"test_fraction must lie in (0, 1), got {test_fraction}")
    net = load(name, weights=weights, seed=network_seed, weights_dir=weights_dir, **arch)
    info = _card(name, weights_dir=weights_dir) if weights == "trained" else None
    if info is not None:
        used = {info["data"].get("train_seed"), info["data"].get("heldout_seed")}
        if seed in used:
            raise ConfigError(f"seed {seed} was used to train {name!r} (card seeds {sorted(used)}): pick another")
        if points_range is None:
            points_range = tuple(info["data"]["points_range"])
    points_range = (1024, 4096) if points_range is None else tuple(points_range)

    taps = tuple(info["head"]["taps"]) if info is not None else head_taps(net)
    heads = None
    if info is not None:
        h = info["head"]
        heads = Heads(int(h["in_dim"]), {t: int(n) for t, n in h["tasks"].items()}, int(h["hidden"]))
        heads.load_state_dict(read_weights(name, "heads", weights_dir=weights_dir))
        heads.eval()

    stats: dict[str, list[np.ndarray]] = {t: [] for t in net.taps}
    head_x, labels = [], {t: [] for t in D.TASKS}
    head_correct = {t: 0 for t in D.TASKS}
    data = D.make_dataset(samples, seed, points_range)
    with torch.no_grad():
        for cloud, lab in tqdm(data, disable=not progress, desc=f"eval {name}", unit="sample"):
            item = prepare_input(net, cloud, lab)
            f = features(net, item)
            for t in net.taps:
                v = f[t].double()
                stats[t].append(torch.cat([v.mean(0), v.std(0, unbiased=False)]).numpy())
            z = pooled(f, taps)
            head_x.append(z.double().numpy())
            for t in D.TASKS:
                labels[t].append(lab[t])
            if heads is not None:
                logits = heads(z.float())
                for t in D.TASKS:
                    head_correct[t] += int(int(logits[t].argmax()) == lab[t])
    y = {t: np.asarray(v) for t, v in labels.items()}
    tr, te = _split(y["texture"], test_fraction, seed)
    probe = {t: probe_accuracy(np.stack(v), y["texture"], tr, te) for t, v in stats.items()}
    hx = np.stack(head_x)
    head_probe = {t: probe_accuracy(hx, y[t], tr, te) for t in D.TASKS}
    classes = D.n_classes()
    chance = {"uniform": {t: 1.0 / n for t, n in classes.items()},
              "majority": {t: float(np.bincount(y[t][te], minlength=n).max() / len(te)) for t, n in classes.items()}}
    return {
        "network": name, "weights": weights, "init": net.init, "seed": int(seed), "samples": samples,
        "points_range": list(points_range), "train": int(len(tr)), "test": int(len(te)),
        "probe": probe, "head_probe": head_probe,
        "heads": {t: head_correct[t] / samples for t in D.TASKS} if heads is not None else None,
        "head_taps": list(taps), "chance": chance, "seconds": round(time.perf_counter() - t0, 3),
        "notes": {
            "probe": "texture family; per tap mean+std over points; standardised logistic regression (L2 by "
                     "3-fold CV), fit on the train split, scored on the test split",
            "head_probe": "per task; mean+max of the head taps; logistic regression on the frozen network "
                          "(for random weights: only the heads trained)",
            "heads": "trained heads shipped with the weights, scored on every fresh sample" if heads is not None
                     else "random weights have no trained heads: see head_probe and chance",
        },
    }
